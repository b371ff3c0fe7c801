"""Sensitivity of the tip force to point noise, point count and window; the default window."""

from __future__ import annotations

from collections import defaultdict
from pathlib import Path

import numpy as np

from scenarios.studies._common import (
    DEFAULT_METHOD,
    EFFICIENCY_NOTE,
    METHOD_ORDER,
    WINDOWED_METHODS,
    WINDOWLESS_METHODS,
    Study,
    StudyData,
    case_counts,
    efficiency_by_method,
    efficiency_table_md,
    flagged,
    fmt,
    headline,
    values,
)
from scenarios.studies._figures import pyplot, save_figure

CASE_COLUMNS = ("load", "n_points", "noise", "seed", "method", "window", "ok", "reliable",
                "force_err", "force_pct", "force_angle", "moment_err", "moment_pct",
                "moment_angle", "bound_force_err", "bound_moment_err")
"""The columns that vary in this study (its cases table has an estimate per window)."""
RECOMMEND_NOISE_UM = (5.0, 10.0, 20.0)
"""Point noise sigma per coordinate [um] over which the default window is chosen: a span of
independent Gaussian noise, a choice of the rule and not a measurement (the report's table of
the stereo pipeline's measured point errors is beside it)."""
RECOMMEND_POINTS = 50
MODEL_TARGET = 1.3
"""The target for `model`: its RMS force error within this factor of the Cramer-Rao
bound in every sensitivity cell with noise (a goal set for the method, not a measurement)."""


def estimator_default_window() -> int | None:
    """The estimator's default window half-width (`rodload.DEFAULT_WINDOW`)."""
    import rodload

    default = getattr(rodload, "DEFAULT_WINDOW", None)
    if default is None:
        try:
            from rodload._frames import DEFAULT_WINDOW as default
        except ImportError:
            default = None
    return default


def cells_table(rows: list[dict]) -> list[dict]:
    """Per noise level, point count, method and window: cases, flagged and mean errors.

    The means are over every estimate, flagged ones included (``flagged`` counts those).
    """
    cells = defaultdict(list)
    for r in rows:
        cells[(r["noise"], r["n_points"], r["method"], r["window"])].append(r)
    table = []
    for (noise, n, method, window), sel in sorted(cells.items(), key=lambda kv: (
            kv[0][0], kv[0][1], kv[0][2], -1 if kv[0][3] is None else kv[0][3])):
        ok = [r for r in sel if r["ok"]]
        f = values(ok, "force_pct")
        mo = values(ok, "moment_err")
        table.append({"noise_um": noise * 1e6, "n_points": n, "method": method,
                      "window": window, "cases": len(sel), "no_estimate": len(sel) - len(ok),
                      "flagged": sum(map(flagged, ok)),
                      "force_pct_mean": f.mean() if f.size else None,
                      "force_pct_median": float(np.median(f)) if f.size else None,
                      "moment_Nm_mean": mo.mean() if mo.size else None})
    return table


def best_window_table(cells: list[dict]) -> list[dict]:
    """The best window per noise level, point count and windowed method.

    Best: the least mean force error among the windows that estimated every case; beside it
    each windowless method's error at that noise level and point count.
    """
    best = []
    for noise in sorted({t["noise_um"] for t in cells}):
        for n in sorted({t["n_points"] for t in cells}):
            for method in WINDOWED_METHODS:
                sel = [t for t in cells if t["noise_um"] == noise and t["n_points"] == n
                       and t["method"] == method and t["force_pct_mean"] is not None
                       and t["no_estimate"] == 0]
                if not sel:
                    continue
                b = min(sel, key=lambda t: t["force_pct_mean"])
                row = {"noise_um": noise, "n_points": n, "method": method,
                       "best_window": b["window"], "force_pct_mean": b["force_pct_mean"]}
                for other in WINDOWLESS_METHODS:
                    plain = [t for t in cells if t["noise_um"] == noise and t["n_points"] == n
                             and t["method"] == other]
                    row[f"{other}_force_pct_mean"] = plain[0]["force_pct_mean"] if plain else None
                best.append(row)
    return best


def worst_over_noise(cells: list[dict]) -> dict[int, float]:
    """Per window k: the worst mean force error [%] over the noise levels `RECOMMEND_NOISE_UM`.

    Of the default method at `RECOMMEND_POINTS` points; windows not run at every one of
    those levels are left out.
    """
    by_window = {}
    for t in cells:
        if (t["method"] == DEFAULT_METHOD and t["n_points"] == RECOMMEND_POINTS
                and t["window"] is not None and t["noise_um"] in RECOMMEND_NOISE_UM
                and t["force_pct_mean"] is not None):
            by_window.setdefault(int(t["window"]), {})[t["noise_um"]] = t["force_pct_mean"]
    return {k: max(v.values()) for k, v in by_window.items()
            if len(v) == len(RECOMMEND_NOISE_UM)}


def efficiency_window(rows: list[dict]) -> int | None:
    """The window the windowed methods are scored against the bound at.

    The estimator's default (`estimator_default_window`) when the study ran it, else the
    window run nearest to it (the larger of two as near); None without windowed rows.
    """
    run = sorted({int(r["window"]) for r in rows if r["method"] in WINDOWED_METHODS
                  and r["window"] is not None})
    if not run:
        return None
    default = estimator_default_window()
    if default is None or default in run:
        return default if default is not None else run[0]
    return min(run, key=lambda k: (abs(k - default), -k))


def efficiency_table(rows: list[dict], window: int | None) -> list[dict]:
    """Per noise level, point count and method: RMS errors against the bound.

    The windowed methods at `window` (the default), the windowless ones as run; the cases
    with a bound only (noise > 0). Columns of `scenarios.studies._common.efficiency`.
    """
    table = []
    for noise, n in sorted({(r["noise"], r["n_points"]) for r in rows
                            if r.get("bound_force_err") is not None}):
        sel = [r for r in rows if r["noise"] == noise and r["n_points"] == n
               and (r["window"] is None or r["window"] == window)]
        for method, e in efficiency_by_method(sel).items():
            table.append({"noise_um": noise * 1e6, "n_points": n, "method": method,
                          "window": window if method in WINDOWED_METHODS else None, **e})
    return table


def model_target(table: list[dict]) -> dict | None:
    """The `MODEL_TARGET` check on `efficiency_table`: `model`'s worst force efficiency."""
    own = [t for t in table if t["method"] == "model" and t["force_efficiency"] is not None]
    if not own:
        return None
    worst = max(own, key=lambda t: t["force_efficiency"])
    return {"target": MODEL_TARGET, "cells": len(own),
            "cells_met": sum(t["force_efficiency"] <= MODEL_TARGET for t in own),
            "worst_force_efficiency": worst["force_efficiency"],
            "worst_noise_um": worst["noise_um"], "worst_n_points": worst["n_points"],
            "met": all(t["force_efficiency"] <= MODEL_TARGET for t in own)}


def _cells_at(cells: list[dict], window: int) -> dict[float, float]:
    return {t["noise_um"]: t["force_pct_mean"] for t in cells
            if t["method"] == DEFAULT_METHOD and t["n_points"] == RECOMMEND_POINTS
            and t["window"] == window and t["noise_um"] in RECOMMEND_NOISE_UM
            and t["force_pct_mean"] is not None}


class NoiseWindow(Study):
    """Mean force error over point noise, point count and window; the recommended window."""

    name = "sensitivity_noise_window"
    case_columns = CASE_COLUMNS
    case_digits = 4

    def summarise(self, data: StudyData) -> dict:
        """Return case counts, the best windows and the recommended window.

        ``best_window_50_points[noise][method]``: the best window's headline numbers;
        ``recommended_window`` (least `worst_over_noise`), its worst error [%] and the
        estimator's ``default_window``.
        """
        out = case_counts(data)
        rows = data.rows
        out["best_window_50_points"] = {}
        for noise in sorted({r["noise"] for r in rows}):
            sel = [r for r in rows if r["noise"] == noise and r["n_points"] == RECOMMEND_POINTS]
            by = defaultdict(list)
            for r in sel:
                by[(r["method"], r["window"])].append(r)
            best = {}
            for method in METHOD_ORDER:
                cands = {w: headline(v) for (m, w), v in by.items() if m == method}
                cands = {w: h for w, h in cands.items() if h["force_mean_pct"] is not None
                         and h["no_estimate"] == 0}
                if cands:
                    w = min(cands, key=lambda w: cands[w]["force_mean_pct"])
                    best[method] = {"window": w, **cands[w]}
            out["best_window_50_points"][f"{noise * 1e6:g} um"] = best
        worst = worst_over_noise(cells_table(rows))
        if worst:
            rec = min(worst, key=worst.get)
            out["recommended_window"] = rec
            out["recommended_window_worst_force_pct"] = worst[rec]
            out["default_window"] = estimator_default_window()
        window = efficiency_window(rows)
        eff = efficiency_table(rows, window)
        out["efficiency_window"] = window
        out["efficiency"] = [{k: t[k] for k in ("noise_um", "n_points", "method", "cases",
                                                "estimates", "flagged", "force_efficiency",
                                                "moment_efficiency")} for t in eff]
        out["model_target"] = model_target(eff)
        return out

    def tables(self, data: StudyData) -> dict[str, list[dict]]:
        """The cells, best windows and efficiency tables.

        sensitivity_cells (`cells_table`), sensitivity_best_window (`best_window_table`),
        sensitivity_efficiency (`efficiency_table` at `efficiency_window`).
        """
        cells = cells_table(data.rows)
        return {"sensitivity_cells": cells, "sensitivity_best_window": best_window_table(cells),
                "sensitivity_efficiency": efficiency_table(data.rows,
                                                           efficiency_window(data.rows))}

    def figures(self, data: StudyData, tables: dict[str, list[dict]], out: Path) -> list[str]:
        """Mean force error over noise and window, per windowed method and point count.

        One row per method, on a logarithmic colour scale of its own shared by its panels
        (the methods' errors lie decades apart: one scale for both would leave the `paper`
        row one colour), each cell printed with its value so that the rows compare by
        number. A red box marks the best window; a dashed one the best at the grid's
        largest window, where the optimum may lie beyond the grid.
        """
        from matplotlib.colors import LogNorm
        from matplotlib.patches import Rectangle

        table, best = tables["sensitivity_cells"], tables["sensitivity_best_window"]
        plt = pyplot()
        noises = sorted({t["noise_um"] for t in table})
        counts = sorted({t["n_points"] for t in table})
        methods = [m for m in WINDOWED_METHODS if any(
            t["method"] == m and t["force_pct_mean"] for t in table)]
        if not methods:
            return []
        fig, axes = plt.subplots(len(methods), len(counts),
                                 figsize=(3.1 * len(counts) + 1.6, 3.2 * len(methods) + 1.0),
                                 squeeze=False, layout="constrained")
        per_cell, edge = set(), False
        for i, method in enumerate(methods):
            errors = [t["force_pct_mean"] for t in table if t["method"] == method
                      and t["force_pct_mean"] is not None and t["force_pct_mean"] > 0]
            norm = LogNorm(vmin=10.0 ** np.floor(np.log10(min(errors))),
                           vmax=10.0 ** np.ceil(np.log10(max(errors))))
            windows = sorted({t["window"] for t in table if t["method"] == method})
            im = None
            for j, n in enumerate(counts):
                ax = axes[i, j]
                grid = np.full((len(noises), len(windows)), np.nan)
                for t in table:
                    if t["method"] == method and t["n_points"] == n and t["force_pct_mean"]:
                        grid[noises.index(t["noise_um"]), windows.index(t["window"])] = \
                            t["force_pct_mean"]
                        per_cell.add(t["cases"])
                im = ax.imshow(grid, aspect="auto", origin="lower", cmap="viridis", norm=norm)
                for (r, c), v in np.ndenumerate(grid):
                    if np.isfinite(v):
                        light = norm(v) < 0.55
                        ax.text(c, r, _cell_value(v), ha="center", va="center", fontsize=6,
                                color="white" if light else "black")
                ax.set_xticks(range(len(windows)), windows, fontsize=8)
                ax.set_yticks(range(len(noises)), [f"{x:g}" for x in noises], fontsize=8)
                for b in best:
                    if b["method"] == method and b["n_points"] == n:
                        at_edge = b["best_window"] == windows[-1]
                        edge |= at_edge
                        ax.add_patch(Rectangle(
                            (windows.index(b["best_window"]) - 0.45,
                             noises.index(b["noise_um"]) - 0.42), 0.9, 0.84, fill=False,
                            ec="red", lw=1.6, ls="--" if at_edge else "-"))
                ax.set_title(f"{method}, {n} points", fontsize=9)
                if i == len(methods) - 1:
                    ax.set_xlabel("window half-width k")
                if j == 0:
                    ax.set_ylabel("noise sigma per\ncoordinate [µm]")
            fig.colorbar(im, ax=axes[i, :], label=f"{method}: mean force\nerror [% of applied]",
                         shrink=0.95, pad=0.01)
        fig.suptitle("Sensitivity: mean force error [% of applied] per cell, each the mean over "
                     + " or ".join(str(c) for c in sorted(per_cell))
                     + " cases; a colour scale per method.\nRed box: the best window at that "
                     "noise and point count"
                     + ("; dashed: best at the grid's largest window (the optimum may lie "
                        "beyond)" if edge else ""), fontsize=10)
        save_figure(fig, out / "sensitivity.png")
        windowless = ", ".join(f"`{m}`" for m in WINDOWLESS_METHODS)
        return ["![sensitivity](sensitivity.png) ([cells](sensitivity_cells.csv), "
                "[best windows](sensitivity_best_window.csv), "
                "[against the bound](sensitivity_efficiency.csv)). The panels are the windowed "
                f"methods; {windowless} take no window, their errors are in the tables."
                + (" A dashed box is a best window at the largest window the study ran: the "
                   "error still falls there, so the optimum may lie beyond the grid."
                   if edge else "")]

    def results(self, data: StudyData, summary: dict, tables: dict[str, list[dict]]
                ) -> list[str]:
        """The best window per noise level and point count; the recommendation."""
        best, cells = tables["sensitivity_best_window"], tables["sensitivity_cells"]
        header = ["noise [µm]", "n points", "cases a cell"]
        for m in WINDOWED_METHODS:
            header += [f"{m}: best k", f"{m}: error [%]"]
        header += [f"{m}: error [%]" for m in WINDOWLESS_METHODS]
        lines = ["Best window half-width k (least mean force error) per noise level and point "
                 "count:", "", "| " + " | ".join(header) + " |",
                 "|" + " --- |" * len(header)]
        for noise, n in sorted({(b["noise_um"], b["n_points"]) for b in best}):
            per = {b["method"]: b for b in best if b["noise_um"] == noise and b["n_points"] == n}
            ref = per.get(DEFAULT_METHOD) or next(
                (per[m] for m in WINDOWED_METHODS if m in per), None)
            cases = sorted({t["cases"] for t in cells if t["noise_um"] == noise
                            and t["n_points"] == n})
            cells_md = [f"{noise:g}", str(n), " or ".join(str(c) for c in cases)]
            for m in WINDOWED_METHODS:
                b = per.get(m)
                cells_md += [str(b["best_window"]) if b else "",
                             fmt(b["force_pct_mean"], 3) if b else ""]
            cells_md += [fmt(ref[f"{m}_force_pct_mean"], 3) if ref else ""
                         for m in WINDOWLESS_METHODS]
            lines.append("| " + " | ".join(cells_md) + " |")
        lines.append("")
        if "recommended_window" in summary:
            lines.append(self._recommendation(summary, cells))
        return lines + [""] + self._efficiency(summary, tables["sensitivity_efficiency"])

    def _efficiency(self, summary: dict, table: list[dict]) -> list[str]:
        """Each method's RMS errors beside the bound per cell; the target of `model`."""
        if not table:
            return []
        window, default = summary.get("efficiency_window"), estimator_default_window()
        at = (f"the default window k = {window}" if window == default else
              f"k = {window}, the window run nearest to the default k = {default}")
        per = {}
        for t in table:
            per.setdefault(f"{t['noise_um']:g} µm, {t['n_points']} points", {})[t["method"]] = t
        lines = [f"Against the Cramér-Rao bound, per noise level and point count (the windowed "
                 f"methods at {at}; cells with noise only):", "",
                 *efficiency_table_md(per, "cell"), "", EFFICIENCY_NOTE, ""]
        target = summary.get("model_target")
        if target:
            verdict = "met" if target["met"] else "not met"
            lines += [f"**Target** (`model`'s RMS force error within {target['target']:g} "
                      f"times the bound in every cell with noise): {verdict}, in "
                      f"{target['cells_met']} of {target['cells']} cells; the largest ratio "
                      f"is {target['worst_force_efficiency']:.3g} ({target['worst_noise_um']:g} "
                      f"µm, {target['worst_n_points']} points).", ""]
        return lines

    def _recommendation(self, summary: dict, cells: list[dict]) -> str:
        rec, default = summary["recommended_window"], summary["default_window"]
        worst = worst_over_noise(cells)
        levels = ", ".join(f"{v:g}" for v in RECOMMEND_NOISE_UM)
        lowest = min(RECOMMEND_NOISE_UM)
        at_one = summary["best_window_50_points"].get(f"{lowest:g} um", {}).get(DEFAULT_METHOD)
        per_cell = sorted({t["cases"] for t in cells if t["method"] == DEFAULT_METHOD
                           and t["n_points"] == RECOMMEND_POINTS
                           and t["noise_um"] in RECOMMEND_NOISE_UM})
        return (
            f"**Recommendation.** The default window is the one whose worst mean force error "
            f"over point noise of {levels} µm per coordinate is least, at "
            f"{RECOMMEND_POINTS} points, for the default method ({DEFAULT_METHOD}), each mean "
            f"over {' or '.join(str(c) for c in per_cell)} cases: k = {rec} (worst "
            f"{worst[rec]:.3g} %; k = " + ", k = ".join(
                f"{k}: {w:.3g} %" for k, w in sorted(worst.items()) if k != rec) + "). "
            + (f"At {lowest:g} µm, the lowest of these levels, the best is k = "
               f"{at_one['window']} ({at_one['force_mean_pct']:.3g} %, against "
               f"{_cells_at(cells, rec).get(lowest, float('nan')):.3g} % for k = {rec}). "
               if at_one else "")
            + f"The estimator's `DEFAULT_WINDOW` is {default}"
            + (": it comes from this study. " if default == rec else
               f"; this study recommends {rec}. ")
            + "What the rule rests on: these noise levels are a chosen span of independent "
            "Gaussian point noise, not a measurement. The stereo pipeline's measured point "
            "errors are in the table \"Measured point error of the stereo pipeline\" at the "
            "top of this report; they are distances to the true centreline, where independent "
            f"noise of sigma per coordinate gives about sqrt(2) sigma (so "
            f"{np.sqrt(2) * min(RECOMMEND_NOISE_UM):.2g} to "
            f"{np.sqrt(2) * max(RECOMMEND_NOISE_UM):.2g} µm for {min(RECOMMEND_NOISE_UM):g} to "
            f"{max(RECOMMEND_NOISE_UM):g} µm), and they are "
            "smooth along the rod rather than independent from point to "
            "point, which this study does not model. The best window grows with the noise and, "
            "roughly in proportion, with the point count (table above): pass a larger "
            "`window` for noisier or denser points.")


def _cell_value(v: float) -> str:
    """A heat-map cell's value in at most four characters [%]."""
    if v >= 9.95:
        return f"{v:.0f}"
    if v >= 0.995:
        return f"{v:.1f}"
    if v >= 0.00995:
        return f"{v:.2f}".lstrip("0")
    return f"{v:.0e}".replace("e-0", "e-")
