"""The curve reconstruction on random laboratory rigs: its outcomes by feature."""

from __future__ import annotations

from pathlib import Path

from scenarios._measure_rigs import OUTCOMES, outcome_table
from scenarios.studies._common import (
    Study,
    StudyData,
    case_counts,
)
from scenarios.studies._figures import pyplot, save_figure

OUTCOME_COLOURS = {"ok": "tab:green", "true alarm": "tab:blue", "false alarm": "tab:orange",
                   "false incomplete": "gold", "silent wrong": "tab:red"}


def rig_rows(data: StudyData) -> list[dict]:
    """Each stored case's reconstruction row (`scenarios._measure_rigs.measure_case`)."""
    return [r["_measurement"] for r in data.rows if r["method"] == "reconstruction"]


class RigRobustness(Study):
    """Outcome counts of the curve reconstruction per feature of random rigs and images."""

    name = "rig_robustness"

    def summarise(self, data: StudyData) -> dict:
        """The case counts and the outcome counts over all cases (``outcomes``).

        ``methods`` is empty: the study scores the reconstruction, no estimator.
        """
        out = {**case_counts(data), "methods": {}}
        rows = rig_rows(data)
        out["outcomes"] = {o: sum(r["outcome"] == o for r in rows) for o in OUTCOMES}
        out["reconstructions"] = len(rows)
        out["silent_wrong_seeds"] = [r["seed"] for r in rows if r["outcome"] == "silent wrong"]
        return out

    def tables(self, data: StudyData) -> dict[str, list[dict]]:
        """rig_robustness (`outcome_table`) and rig_robustness_rows (one per case)."""
        rows = rig_rows(data)
        keep = ("seed", "outcome", "cameras", "vergence_deg", "width_px", "size_px",
                "silhouette", "clamp", "clamp_shown", "shape", "rod", "aim", "epipolar_mm",
                "end_on_mm", "crossing", "depth_factor", "rms_px", "max_px", "z_max")
        cases = [{k: r.get(k) for k in keep}
                 | {"why": "; ".join(r.get("missing", []) + r.get("flags", [])
                                     + ([r["refused"]] if r.get("refused") else []))[:300]}
                 for r in rows]
        return {self.name: outcome_table(rows), f"{self.name}_rows": cases}

    def figures(self, data: StudyData, tables: dict[str, list[dict]], out: Path) -> list[str]:
        """The share of each outcome per feature value, as stacked bars."""
        table = tables[self.name]
        plt = pyplot()
        fig, ax = plt.subplots(figsize=(8, 0.28 * len(table) + 1.2))
        labels = [f"{t['feature']}: {t['value']} ({t['cases']})" for t in table]
        left = [0.0] * len(table)
        for o in OUTCOMES:
            share = [t[o] / t["cases"] if t["cases"] else 0.0 for t in table]
            ax.barh(range(len(table)), share, left=left, color=OUTCOME_COLOURS[o], label=o)
            left = [a + b for a, b in zip(left, share, strict=True)]
        ax.set_yticks(range(len(table)), labels, fontsize=7)
        ax.invert_yaxis()
        ax.set_xlim(0, 1)
        ax.set_xlabel("share of the cases")
        ax.legend(fontsize=7, ncol=5, loc="lower center", bbox_to_anchor=(0.5, 1.0),
                  frameon=False)
        fig.tight_layout()
        save_figure(fig, out / f"{self.name}.png")
        return [f"![rig robustness]({self.name}.png) ([table]({self.name}.csv), "
                f"[cases]({self.name}_rows.csv))"]

    def results(self, data: StudyData, summary: dict, tables: dict[str, list[dict]]
                ) -> list[str]:
        """The outcome table by feature."""
        table = tables[self.name]
        lines = ["| feature | value | cases | " + " | ".join(OUTCOMES) + " |",
                 "| --- | --- | --- |" + " --- |" * len(OUTCOMES)]
        for t in table:
            lines.append(f"| {t['feature']} | {t['value']} | {t['cases']} | "
                         + " | ".join(str(t[o]) for o in OUTCOMES) + " |")
        n = summary["reconstructions"]
        seeds = data.scenario.seeds
        return [f"Outcomes of the curve reconstruction on {n} random case"
                f"{'' if n == 1 else 's'} (seeds {seeds[0]} to {seeds[-1]}; a case counts "
                "once in each feature's rows):", "", *lines, ""]
