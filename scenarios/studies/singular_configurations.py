"""Section VI's singular configurations: nearly straight rods and axial compression."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from scenarios.studies._common import (
    COLOURS,
    EFFICIENCY_NOTE,
    METHOD_ORDER,
    Study,
    StudyData,
    efficiency_by_method,
    efficiency_table_md,
    flagged,
    fmt,
    pyplot,
    save_figure,
    values,
)

PAPER_THRESHOLD_PCT = 0.2
"""The paper's deflection threshold below which it gives no estimate (Section VI) [% of L]."""
KINDS = ("exact", "noisy")
SUMMARY_KEYS = ("load", "kind", "method", "deflection_ratio_pct", "no_estimate_rate",
                "flagged_rate")
WITHIN_SIGMAS = 3.0
WITHIN_TARGET = 0.99
"""The target: at least this fraction of the unflagged estimates on the noisy cases
within `WITHIN_SIGMAS` of their own standard deviations (a goal, not a measurement); a
calibrated Gaussian error is within 3 sigma 99.73 % of the time, per component."""
COMPONENTS = ("fx", "fy", "fz", "mx", "my", "mz")


def no_estimate_table(rows: list[dict]) -> list[dict]:
    """Per configuration (load), kind and method: the "no estimate" and flagged rates.

    Flagged: estimates made but flagged unreliable by the estimator (`flagged`), as a
    fraction of the cases. Also the tip and chord deflections [% L], the mean force error
    of the estimates made [%] and the reasons given for the others.
    """
    table = []
    groups = list(dict.fromkeys((r["shape"], r["load"]) for r in rows))
    for shape, load in groups:
        for kind in KINDS:
            for method in METHOD_ORDER:
                cell = [r for r in rows if r["load"] == load and r["kind"] == kind
                        and r["method"] == method]
                if not cell:
                    continue
                ok = [r for r in cell if r["ok"]]
                n_flagged = sum(map(flagged, ok))
                f = values(ok, "force_pct")
                table.append({"shape": shape, "load": load, "kind": kind, "method": method,
                              "deflection_ratio_pct": 100 * cell[0]["deflection_ratio"],
                              "chord_deflection_pct": None
                              if cell[0]["chord_deflection_ratio"] is None
                              else 100 * cell[0]["chord_deflection_ratio"],
                              "cases": len(cell),
                              "no_estimate_rate": 1 - len(ok) / len(cell),
                              "flagged": n_flagged, "flagged_rate": n_flagged / len(cell),
                              "force_pct_mean": f.mean() if f.size else None,
                              "reasons": "; ".join(sorted({str(r["reason"]) for r in cell
                                                           if not r["ok"]}))[:200]})
    return table


def within_sigmas(rows: list[dict]) -> dict:
    """Per method, over the unflagged estimates of the noisy cases: errors within 3 std.

    An estimate's component is within when |estimate - truth| <= `WITHIN_SIGMAS` times the
    standard deviation the estimate gives itself. The target holds when every component's
    fraction is at least `WITHIN_TARGET`.

    Returns
    -------
    dict
        ``{method: {cases, estimates, flagged, unflagged, within (per component, of the
        unflagged), all_within (estimates with every component within), worst_fraction,
        met}}``; ``met`` and ``worst_fraction`` None without an unflagged estimate.
    """
    out = {}
    for method in METHOD_ORDER:
        cell = [r for r in rows if r["kind"] == "noisy" and r["method"] == method]
        if not cell:
            continue
        ok = [r for r in cell if r["ok"]]
        good = [r for r in ok if not flagged(r) and r["_est"].get("std") is not None]
        inside = np.zeros((len(good), 6), dtype=bool)
        for i, r in enumerate(good):
            err = np.abs(np.r_[r["_est"]["force"], r["_est"]["moment"]]
                         - np.r_[r["_truth"]["force"], r["_truth"]["moment"]])
            inside[i] = err <= WITHIN_SIGMAS * np.asarray(r["_est"]["std"], dtype=float)
        counts = inside.sum(axis=0)
        worst = float(counts.min() / len(good)) if good else None
        out[method] = {"cases": len(cell), "estimates": len(ok),
                       "flagged": sum(map(flagged, ok)), "unflagged": len(good),
                       "within": dict(zip(COMPONENTS, map(int, counts), strict=True)),
                       "all_within": int(inside.all(axis=1).sum()),
                       "worst_fraction": worst,
                       "met": None if worst is None else worst >= WITHIN_TARGET}
    return out


def within_lines(summary: dict) -> list[str]:
    """The table of `within_sigmas` and the target's verdict per method."""
    per = summary.get("within_3_std")
    if not per:
        return []
    lines = [f"**Target** (at least {100 * WITHIN_TARGET:g} % of the unflagged estimates on "
             f"the noisy cases within {WITHIN_SIGMAS:g} standard deviations, their own, in "
             "every component):", "",
             "| method | noisy cases | estimates | flagged | unflagged | within 3 std, worst "
             "component | every component within | target |", "| --- |" + " --- |" * 7]
    for m, w in per.items():
        worst = min(w["within"], key=w["within"].get) if w["unflagged"] else None
        lines.append(
            f"| {m} | {w['cases']} | {w['estimates']} | {w['flagged']} | {w['unflagged']} | "
            + (f"{w['within'][worst]} of {w['unflagged']} ({worst}) | "
               f"{w['all_within']} of {w['unflagged']} | "
               f"{'met' if w['met'] else 'not met'} |" if worst else "| | none to check |"))
    return lines + ["", "The standard deviations are the estimate's own (`TipWrench.std`); "
                    "\"every component within\" counts the estimates whose six components "
                    "all are (a calibrated Gaussian error does so 98.4 % of the time).", ""]


def _per_point(cells: list[dict]) -> str:
    """The case counts the rates of `cells` rest on, e.g. "10 cases" or "1 or 10 cases"."""
    counts = sorted({t["cases"] for t in cells})
    return " or ".join(str(c) for c in counts) + (" case" if counts == [1] else " cases")


class SingularConfigurations(Study):
    """The "no estimate" rate of each method on nearly straight and compressed rods."""

    name = "singular_configurations"

    def summarise(self, data: StudyData) -> dict:
        """Return the default summary, the rates and the 3-sigma counts.

        ``no_estimate_rates`` (`no_estimate_table`'s main columns), ``within_3_std``
        (`within_sigmas`) and ``efficiency`` per configuration (the noisy cases against
        their Cramer-Rao bound; a configuration's cases share one).
        """
        out = super().summarise(data)
        if data.rows:
            out["no_estimate_rates"] = [{k: t[k] for k in SUMMARY_KEYS}
                                        for t in no_estimate_table(data.rows)]
            out["within_3_std"] = within_sigmas(data.rows)
            per_load = {r["load"]: efficiency_by_method(data.rows, load=r["load"])
                        for r in data.rows if r.get("bound_force_err") is not None}
            out["efficiency"] = {load: e for load, e in per_load.items() if e}
        return out

    def tables(self, data: StudyData) -> dict[str, list[dict]]:
        """Return the table "singular" (`no_estimate_table`)."""
        return {"singular": no_estimate_table(data.rows)}

    def figures(self, data: StudyData, tables: dict[str, list[dict]], out: Path) -> list[str]:
        """The rate against the deflection (straight rods), per compression level; flagged."""
        table = tables["singular"]
        plt = pyplot()
        fig, axes = plt.subplots(1, 3, figsize=(17, 4.4), width_ratios=(1, 1, 1.1))
        for kind, style in (("exact", "o-"), ("noisy", "s--")):
            for method in METHOD_ORDER:
                sel = [t for t in table if t["kind"] == kind and t["method"] == method
                       and t["shape"] == "nearly straight"]
                if sel:
                    axes[0].plot([t["deflection_ratio_pct"] for t in sel],
                                 [t["no_estimate_rate"] for t in sel], style,
                                 color=COLOURS[method],
                                 label=f"{method}, {kind} ({_per_point(sel)} a point)")
                comp = [t for t in table if t["kind"] == kind and t["method"] == method
                        and t["shape"] != "nearly straight"]
                if comp:
                    axes[1].plot(range(len(comp)), [t["no_estimate_rate"] for t in comp], style,
                                 color=COLOURS[method],
                                 label=f"{method}, {kind} ({_per_point(comp)} a point)")
                    axes[1].set_xticks(range(len(comp)), [t["load"] for t in comp],
                                       rotation=40, fontsize=7)
        axes[0].axvline(PAPER_THRESHOLD_PCT, color="grey", ls=":",
                        label="paper's 0.2 % threshold")
        axes[0].set_xscale("log")
        axes[0].set_xlabel("true deflection [% of length]")
        axes[0].set_ylabel('"no estimate" rate')
        axes[0].set_title("nearly straight rods")
        axes[0].legend(fontsize=7)
        loads = list(dict.fromkeys(t["load"] for t in table))
        width = 0.8 / len(METHOD_ORDER)
        for mi, method in enumerate(METHOD_ORDER):
            cell = {t["load"]: t for t in table if t["kind"] == "noisy" and t["method"] == method}
            if not cell:
                continue
            x = np.arange(len(loads)) + (mi - (len(METHOD_ORDER) - 1) / 2) * width
            axes[2].bar(x, [cell[ld]["flagged_rate"] if ld in cell else np.nan for ld in loads],
                        width, color=COLOURS[method],
                        label=f"{method} ({_per_point(list(cell.values()))} a configuration)")
        axes[2].set_xticks(range(len(loads)), loads, rotation=40, fontsize=7)
        axes[2].set_ylabel("flagged rate (estimates flagged unreliable / cases)")
        axes[2].set_title("noisy points: estimates made but flagged unreliable")
        for ax in axes:
            ax.set_ylim(-0.05, 1.05)
        axes[2].set_ylim(0.0, 1.4)  # head room for the legend above the bars
        axes[2].set_yticks(np.linspace(0.0, 1.0, 6))
        axes[2].legend(fontsize=7, loc="upper center", ncol=2)
        axes[1].set_ylabel('"no estimate" rate')
        axes[1].set_title("axial compression (fraction of the Euler load)")
        axes[1].legend(fontsize=7)
        fig.tight_layout()
        save_figure(fig, out / "singular.png")
        return ["![singular](singular.png) ([table](singular.csv))"]

    def results(self, data: StudyData, summary: dict, tables: dict[str, list[dict]]
                ) -> list[str]:
        """The rate per configuration, measurement and method."""
        table = tables["singular"]
        lines = ['"No estimate" rate per configuration (1 = the estimator always declined):',
                 "", "| configuration | measurement | cases | tip deflection [% L] | chord "
                 "deflection [% L] | " + " | ".join(METHOD_ORDER) + " |",
                 "| --- | --- | --- | --- | --- |" + " --- |" * len(METHOD_ORDER)]
        for load in dict.fromkeys(t["load"] for t in table):
            for kind in KINDS:
                sel = {t["method"]: t for t in table if t["load"] == load and t["kind"] == kind}
                if not sel:
                    continue
                first = next(iter(sel.values()))
                cells = []
                for m in METHOD_ORDER:
                    t = sel.get(m)
                    if t is None:
                        cells.append("")
                    else:
                        text = f"{t['no_estimate_rate']:.2f}"
                        if t["force_pct_mean"] is not None:
                            text += f" ({t['force_pct_mean']:.3g} %)"
                        if t["flagged"]:
                            text += f"; {t['flagged']} flagged"
                        cells.append(text)
                lines.append(f"| {load} | {kind} | {first['cases']} | "
                             f"{first['deflection_ratio_pct']:.3g} | "
                             f"{fmt(first['chord_deflection_pct'], 3)} | "
                             + " | ".join(cells) + " |")
        straight = [t for t in table if t["shape"] == "nearly straight"
                    and t["deflection_ratio_pct"] and t["chord_deflection_pct"] is not None]
        ratio = (float(np.median([t["chord_deflection_pct"] / t["deflection_ratio_pct"]
                                  for t in straight])) if straight else None)
        limit = PAPER_THRESHOLD_PCT / ratio if ratio else None
        return lines + [
            "", "In brackets: the mean force error of the estimates that were made (the "
            "flagged ones included); \"k flagged\": k of those estimates are flagged "
            "unreliable by the estimator. "
            "Tip deflection: the true rod's largest distance from the clamp's axis; "
            "chord deflection: its largest distance from the base-tip chord. The "
            "estimator declines when the chord deflection of the measured points is "
            f"below {PAPER_THRESHOLD_PCT:g} % of the length (the paper's threshold, Section "
            "VI)"
            + (f"; on these nearly straight rods the chord deflection is {ratio:.2g} of the "
               f"tip deflection (median over the {len({t['load'] for t in straight})} "
               "configurations), so tip deflections "
               f"up to about {limit:.2g} % get no estimate on exact points. " if ratio else
               ". ") + "Noise "
            "adds apparent deflection and lets estimates through, with large errors.", "",
            *within_lines(summary), *self._bound_lines(summary)]

    def _bound_lines(self, summary: dict) -> list[str]:
        """The noisy cases' errors against the bound, per configuration."""
        if not summary.get("efficiency"):
            return []
        return ["Noisy points against the Cramér-Rao bound, per configuration (a bound "
                "beyond the load itself says that no estimator can tell the load from these "
                "points):", "", *efficiency_table_md(summary["efficiency"], "configuration"),
                "", EFFICIENCY_NOTE, ""]
