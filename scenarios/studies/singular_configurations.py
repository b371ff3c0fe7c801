"""Section VI's singular configurations: nearly straight rods and axial compression."""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np

from scenarios.studies._common import (
    EFFICIENCY_NOTE,
    METHOD_ORDER,
    Study,
    StudyData,
    efficiency_by_method,
    efficiency_table_md,
    flagged,
    fmt,
    values,
)
from scenarios.studies._figures import pyplot, save_figure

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


def _config_label(row: dict) -> str:
    """A configuration's row label: a nearly straight rod by its tip deflection [% of L]."""
    if row["shape"] == "nearly straight":
        return f"straight, tip {row['deflection_ratio_pct']:.3g} % L"
    name = str(row["load"])
    m = re.fullmatch(r"compression-([\d.]+)(-imperfect)?", name)
    if m is None:
        return name
    return f"compressed, {m.group(1)} x Euler load" + (", imperfect" if m.group(2) else "")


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
        """The rates as three grids of configuration by method, on one colour scale (0 to 1).

        The "no estimate" rate on exact and on noisy points, and the flagged rate on noisy
        points; every cell printed with its value, the configurations (categories) one per
        row, a dashed line where the chord deflection passes the paper's threshold.
        """
        table = tables["singular"]
        plt = pyplot()
        loads = list(dict.fromkeys(t["load"] for t in table))
        methods = [m for m in METHOD_ORDER if any(t["method"] == m for t in table)]
        panels = [(kind, key, title) for kind, key, title in (
            ("exact", "no_estimate_rate", '"no estimate" rate, exact points'),
            ("noisy", "no_estimate_rate", '"no estimate" rate, noisy points'),
            ("noisy", "flagged_rate", "flagged rate (estimates made but flagged\n"
             "unreliable, of the cases), noisy points"))
            if any(t["kind"] == kind for t in table)]
        if not panels:
            return []
        fig, axes = plt.subplots(1, len(panels), figsize=(3.3 * len(panels) + 2.6,
                                                         0.32 * len(loads) + 2.2),
                                 squeeze=False, layout="constrained")
        image = None
        deflection = {t["load"]: t for t in table}
        threshold = next((i for i, ld in enumerate(loads)
                          if deflection[ld]["shape"] == "nearly straight"
                          and (deflection[ld]["chord_deflection_pct"] or 0.0)
                          >= PAPER_THRESHOLD_PCT), None)
        for j, (kind, key, title) in enumerate(panels):
            ax = axes[0, j]
            grid = np.full((len(loads), len(methods)), np.nan)
            cells = [t for t in table if t["kind"] == kind]
            for t in cells:
                grid[loads.index(t["load"]), methods.index(t["method"])] = t[key]
            image = ax.imshow(grid, cmap="Blues", vmin=0.0, vmax=1.0, aspect="auto")
            for (r, c), v in np.ndenumerate(grid):
                if np.isfinite(v):
                    ax.text(c, r, f"{v:.2g}", ha="center", va="center", fontsize=7,
                            color="white" if v > 0.6 else "black")
            ax.set_xticks(range(len(methods)), methods, fontsize=8)
            ax.set_yticks(range(len(loads)), [_config_label(deflection[ld]) for ld in loads]
                          if j == 0 else [""] * len(loads), fontsize=8)
            ax.tick_params(axis="x", top=True, labeltop=True, bottom=False, labelbottom=False)
            if threshold is not None:
                ax.axhline(threshold - 0.5, color="tab:red", ls="--", lw=1.5)
            straight = sum(deflection[ld]["shape"] == "nearly straight" for ld in loads)
            if 0 < straight < len(loads):
                ax.axhline(straight - 0.5, color="black", lw=1.2)
            ax.set_title(f"{title}\n({_per_point(cells)} a configuration)", fontsize=9)
        fig.colorbar(image, ax=axes[0, :], label="rate (of the cases)", shrink=0.8, pad=0.01)
        fig.suptitle("Singular configurations: how often each method declines or flags"
                     + (f"\n(red dashed: the straight rods below it bend their chord by at "
                        f"least the paper's {PAPER_THRESHOLD_PCT:g} % of the length, what the "
                        f"estimators test)"
                        if threshold is not None else ""), fontsize=10)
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
