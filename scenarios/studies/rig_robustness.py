"""Outcomes by feature on random laboratory rigs: the curve reconstruction, and the image fit.

The image fit runs where the clamp pose is given.
"""

from __future__ import annotations

import statistics
from pathlib import Path

from scenarios._measure_rigs import IMAGE_OFF_SIGMAS, IMAGE_OUTCOMES, OUTCOMES, outcome_table
from scenarios.studies._common import (
    Study,
    StudyData,
    case_counts,
)
from scenarios.studies._figures import pyplot, save_figure
from scenarios.studies._tables import fmt

OUTCOME_COLOURS = {"ok": "tab:green", "true alarm": "tab:blue", "false alarm": "tab:orange",
                   "false incomplete": "gold", "silent wrong": "tab:red"}


def rig_rows(data: StudyData) -> list[dict]:
    """Each stored case's reconstruction row (`scenarios._measure_rigs.measure_case`)."""
    return [r["_measurement"] for r in data.rows if r["method"] == "reconstruction"]


def image_outcome(row: dict) -> str:
    """The image fit's outcome of a reconstruction row that has one."""
    return row["image_fit"]["outcome"]


def image_summary(rows: list[dict]) -> dict:
    """The image fit's outcome counts, and the median errors [%] of its unflagged estimates."""
    fits = [r["image_fit"] for r in rows if r.get("image_fit")]
    unflagged = [f for f in fits if f["reliable"]]

    def median(key):
        v = [f[key] for f in unflagged if f[key] is not None]
        return statistics.median(v) if v else None

    return {"cases": len(fits), "outcomes": {o: sum(f["outcome"] == o for f in fits)
                                             for o in IMAGE_OUTCOMES},
            "force_pct_median_unflagged": median("force_pct"),
            "moment_pct_median_unflagged": median("moment_pct")}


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
        out["image_fit"] = image_summary(rows)
        return out

    def tables(self, data: StudyData) -> dict[str, list[dict]]:
        """The outcome tables and one row per case.

        rig_robustness (`outcome_table`), rig_robustness_rows (one per case) and
        rig_robustness_image_fit (the image fit's outcomes by feature).
        """
        rows = rig_rows(data)
        keep = ("seed", "outcome", "cameras", "vergence_deg", "width_px", "size_px",
                "silhouette", "clamp", "clamp_shown", "shape", "rod", "aim", "epipolar_mm",
                "end_on_mm", "crossing", "depth_factor", "rms_px", "max_px", "z_max")
        cases = [{k: r.get(k) for k in keep}
                 | {"why": "; ".join(r.get("missing", []) + r.get("flags", [])
                                     + ([r["refused"]] if r.get("refused") else []))[:300]}
                 for r in rows]
        for case, r in zip(cases, rows, strict=True):
            f = r.get("image_fit") or {}
            case.update({"image_fit": f.get("outcome"), "image_force_pct": f.get("force_pct"),
                         "image_moment_pct": f.get("moment_pct"), "image_z_max": f.get("z_max"),
                         "image_why": "; ".join(f.get("flags", [])
                                                + ([f["reason"]] if f.get("reason") else []))
                         [:300]})
        fitted = [r for r in rows if r.get("image_fit")]
        image = [t for t in outcome_table(fitted, IMAGE_OUTCOMES, image_outcome)
                 if t["feature"] not in ("clamp", "images x clamp")]
        return {self.name: outcome_table(rows), f"{self.name}_rows": cases,
                f"{self.name}_image_fit": image}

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
        out = [f"Outcomes of the curve reconstruction on {n} random case"
               f"{'' if n == 1 else 's'} (seeds {seeds[0]} to {seeds[-1]}; a case counts "
               "once in each feature's rows):", "", *lines, ""]
        return out + self._image_fit_results(summary["image_fit"],
                                             tables[f"{self.name}_image_fit"])

    @staticmethod
    def _image_fit_results(summary: dict, table: list[dict]) -> list[str]:
        """The image fit's outcome table on the cases whose clamp pose is given."""
        if not summary["cases"]:
            return []
        lines = ["| feature | value | cases | " + " | ".join(IMAGE_OUTCOMES) + " |",
                 "| --- | --- | --- |" + " --- |" * len(IMAGE_OUTCOMES)]
        for t in table:
            lines.append(f"| {t['feature']} | {t['value']} | {t['cases']} | "
                         + " | ".join(str(t[o]) for o in IMAGE_OUTCOMES) + " |")
        f, m = summary["force_pct_median_unflagged"], summary["moment_pct_median_unflagged"]
        medians = ("" if f is None and m is None else
                   f" The unflagged estimates' median force error is {fmt(f)} % and moment "
                   f"error {fmt(m)} % (the moment against the larger of |M| and |F| L).")
        return [f"The image fit (`estimate --image`) on the {summary['cases']} cases whose "
                "clamp pose is given, through the true cameras with the clamp's pose as its "
                "prior: *ok* an unflagged estimate whose every component lies within "
                f"{IMAGE_OFF_SIGMAS:g} std of the truth, *true* / *false alarm* flagged and "
                "beyond / within that, *silent wrong* unflagged and beyond, *no estimate* "
                f"refused, partial or not converged (the reasons in the cases CSV).{medians}",
                "", *lines, ""]
