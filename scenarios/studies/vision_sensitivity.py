"""Sensitivity of the estimate to the stereo pipeline: one vision factor at a time."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from scenarios.studies._common import (
    COLOURS,
    DEFAULT_METHOD,
    METHOD_ORDER,
    StudyData,
    fmt,
    headline_table_md,
    values,
)
from scenarios.studies._figures import decade_log_axis, pyplot, save_figure
from scenarios.studies._images import ImageFitStudy, image_sections

FACTORS = (("pixel_noise", "image noise sigma [grey levels]", None),
           ("blur", "blur sigma [px]", None),
           ("resolution", "resolution scale", 1.0),
           ("stereo_angle", "stereo angle [deg]", None),
           ("calibration_error", "calibration error [px]", 0.0),
           ("rig", "rig", "paper"))
"""The factors varied: row column, axis label and the scenario's value at the default (None:
the renderer's or the rig's own, see `values_at_default`; the rig's levels are names). A new
factor is one line here and its column in `scenarios.studies._common.MEASUREMENT_COLUMNS`."""


def values_at_default() -> dict:
    """Where the defaults sit on each factor's axis: the renderer's and the paper rig's own.

    Units: grey levels, px, scale, degrees, px; the rig by name.
    """
    import sim

    options = sim.RenderOptions()
    return {"pixel_noise": options.read_noise * 255.0 / options.full_well,
            "blur": options.blur_sigma, "resolution": 1.0,
            "stereo_angle": math.degrees(sim.load_rig("paper").vergence),
            "calibration_error": 0.0, "rig": "paper"}


def factor_table(rows: list[dict], failures: list[dict] = ()) -> list[dict]:
    """Per factor, level and method: cases, mean errors [%] and mean point RMS error [um].

    Of the cases that vary this factor alone (every other factor at its default). ``cases``
    counts every case of the level, ``failed`` those without a reconstruction (they have no
    row), ``no_estimate`` those the method declined; ``failed_loads`` names the loads of the
    failed ones.
    """
    defaults = {f: d for f, _, d in FACTORS}
    at_default = values_at_default()
    table = []
    for factor, _, default in FACTORS:
        def alone(r, factor=factor):
            return all(r[f] == d for f, d in defaults.items() if f != factor)

        sel = [r for r in rows if alone(r)]
        lost = [f for f in failures if alone(f)]
        levels = sorted({r[factor] for r in sel + lost}, key=lambda v: at_default[factor]
                        if v is None else v)
        for method in METHOD_ORDER:
            for lv in levels:
                cell = [r for r in sel if r[factor] == lv and r["method"] == method]
                failed = [f for f in lost if f[factor] == lv]
                ok = [r for r in cell if r["ok"]]
                f = values(ok, "force_pct")
                p = values(cell, "point_rms")
                table.append({"factor": factor,
                              "level": at_default[factor] if lv is None else lv,
                              "default": lv == default, "method": method,
                              "cases": len(cell) + len(failed), "failed": len(failed),
                              "failed_loads": " ".join(sorted({x["load"] for x in failed})),
                              "no_estimate": len(cell) - len(ok), "estimates": len(ok),
                              "force_pct_mean": f.mean() if f.size else math.nan,
                              "moment_pct_mean": float(values(ok, "moment_pct").mean())
                              if ok else None,
                              "point_rms_um": p.mean() * 1e6 if p.size else math.nan})
    return table


def fewer_cases(table: list[dict]) -> list[dict]:
    """The levels whose estimates (of the default method) are fewer than the most of any level.

    One entry per (factor, level): its table row of the default method.
    """
    own = [t for t in table if t["method"] == DEFAULT_METHOD]
    most = max((t["estimates"] for t in own), default=0)
    return [t for t in own if t["estimates"] < most]


class VisionSensitivity(ImageFitStudy):
    """Mean errors and point error per level of each vision factor (others at the default)."""

    name = "vision_sensitivity"

    def tables(self, data: StudyData) -> dict[str, list[dict]]:
        """vision_sensitivity (`factor_table`)."""
        return {self.name: factor_table(data.rows, data.failures)}

    def figures(self, data: StudyData, tables: dict[str, list[dict]], out: Path) -> list[str]:
        """Per factor: mean force error per method (top) and point RMS error (below it).

        The factors in two rows of three, each a force panel over a point panel; every force
        panel on one log scale, every point panel on another. A factor's levels sit evenly
        spaced in their order, labelled with their values (the default in bold); ordered
        levels are joined by lines, the rigs (names) are not. A level resting on fewer
        estimates than the most is drawn hollow and labelled "n/cases" in red.
        """
        table = tables[self.name]
        most = max((t["estimates"] for t in table), default=0)
        plt = pyplot()
        cols = 3
        pairs = math.ceil(len(FACTORS) / cols)
        # a pair of rows per line of factors (force over points), a thin spacer between pairs
        ratios = [1.0, 1.0, 0.42] * pairs
        fig = plt.figure(figsize=(12.5, 5.3 * pairs + 0.9))
        grid = fig.add_gridspec(3 * pairs - 1, cols, height_ratios=ratios[:-1], hspace=0.1,
                                wspace=0.25, left=0.08, right=0.87, top=0.9, bottom=0.1)
        axes = np.array([[fig.add_subplot(grid[r + r // 2, c]) for c in range(cols)]
                         for r in range(2 * pairs)])
        force_axes, point_axes, force_y, point_y = [], [], [], []
        for j, (factor, label, _) in enumerate(FACTORS):
            top, bottom = axes[2 * (j // cols), j % cols], axes[2 * (j // cols) + 1, j % cols]
            force_axes.append(top)
            point_axes.append(bottom)
            sel_all = [t for t in table if t["factor"] == factor]
            levels = list(dict.fromkeys(t["level"] for t in sel_all))
            x = np.arange(len(levels))
            joined = factor != "rig"
            for method in METHOD_ORDER:
                sel = {t["level"]: t for t in sel_all if t["method"] == method}
                panels = [(top, "force_pct_mean", COLOURS[method], method, force_y)]
                if method == DEFAULT_METHOD:
                    panels.append((bottom, "point_rms_um", "black", None, point_y))
                for ax, key, colour, name, ys in panels:
                    y = np.array([sel[lv][key] if lv in sel else math.nan for lv in levels],
                                 float)
                    ys += [v for v in y if math.isfinite(v) and v > 0]
                    if joined:
                        ax.plot(x, y, "-", color=colour, lw=1.2)
                    whole = np.array([lv in sel and sel[lv]["estimates"] == most
                                      for lv in levels], dtype=bool)
                    ax.plot(x[whole], y[whole], "o", ms=6, color=colour, label=name)
                    ax.plot(x[~whole], y[~whole], "o", ms=6, color=colour, mfc="white")
                    if method == DEFAULT_METHOD:
                        for xi, lv, yi in zip(x, levels, y, strict=True):
                            t = sel.get(lv)
                            if t and t["estimates"] != most and math.isfinite(yi):
                                ax.annotate(f"{t['estimates']}/{t['cases']}", (xi, yi),
                                            xytext=(0, 5), textcoords="offset points",
                                            ha="center", fontsize=7, color="red")
            defaults = [bool(t["default"]) or t["level"] == values_at_default()[factor]
                        for t in sel_all[:len(levels)]]
            for ax in (top, bottom):
                ax.set_xlim(-0.5, max(len(levels), 1) - 0.5)
                ax.grid(color="0.92", lw=0.6)
                ax.set_axisbelow(True)
            top.set_xticks(x, [""] * len(levels))
            bottom.set_xticks(x, [_shown(lv) for lv in levels])
            for tick, is_default in zip(bottom.get_xticklabels(), defaults, strict=True):
                if is_default:
                    tick.set_fontweight("bold")
            bottom.set_xlabel(label)
            cases = sorted({t["cases"] for t in sel_all})
            top.set_title(f"{factor.replace('_', ' ')}: "
                          + (f"{cases[0]}" + (f" to {cases[-1]}" if len(cases) > 1 else "")
                             + " cases per level" if cases else "not run"), fontsize=10)
            if j % cols == 0:
                top.set_ylabel("mean force\nerror [%]")
                bottom.set_ylabel("point RMS\nerror [µm]")
        for axs, ys in ((force_axes, force_y), (point_axes, point_y)):
            for ax in axs:
                decade_log_axis(ax, ys + ([2 * max(ys)] if ys else []))
        for ax in axes.ravel()[len(FACTORS) * 2:]:
            ax.set_visible(False)
        handles, labels = force_axes[0].get_legend_handles_labels()
        fig.legend(handles, labels, loc="upper left", fontsize=9, frameon=False,
                   bbox_to_anchor=(0.88, 0.9), title="method (force)")
        fig.suptitle("Vision sensitivity: one factor at a time around the paper's rig (bold: "
                     "the default level; levels evenly spaced)", fontsize=11, y=0.96)
        fig.text(0.47, 0.02, "Point RMS error: the reconstruction's points to the true "
                 f"centreline, over the {DEFAULT_METHOD} cases. Hollow, red n/cases: fewer "
                 "estimates than at the other levels (failed reconstructions).",
                 ha="center", va="bottom", fontsize=8)
        save_figure(fig, out / "vision_sensitivity.png")
        return ["![vision sensitivity](vision_sensitivity.png) "
                "([table](vision_sensitivity.csv))"]

    def results(self, data: StudyData, summary: dict, tables: dict[str, list[dict]]
                ) -> list[str]:
        """Mean errors per factor level; the levels on fewer cases; all cases per label."""
        table = tables[self.name]
        lines = ["| factor | level | cases | failed | "
                 + " | ".join(f"{m}: force [%]" for m in METHOD_ORDER)
                 + f" | {DEFAULT_METHOD}: moment [%] | point RMS [µm] |",
                 "| --- | --- | --- | --- |" + " --- |" * (len(METHOD_ORDER) + 2)]
        keys = list(dict.fromkeys((t["factor"], t["level"], t["default"]) for t in table))
        for factor, level, default in keys:
            per = {t["method"]: t for t in table
                   if t["factor"] == factor and t["level"] == level}
            k = per.get(DEFAULT_METHOD, next(iter(per.values())))
            shown = _shown(level)
            failed = (f"{k['failed']} ({k['failed_loads']})" if k["failed"] else "0")
            lines.append(f"| {factor} | {shown}{' (default)' if default else ''} | "
                         f"{k['cases']} | {failed} | "
                         + " | ".join(fmt(per[m]["force_pct_mean"], 3) if m in per else ""
                                      for m in METHOD_ORDER)
                         + f" | {fmt(k['moment_pct_mean'], 3)} | {fmt(k['point_rms_um'], 3)} |")
        at_default = values_at_default()
        text = ["Mean errors per factor level (every other factor at its default; the errors "
                "and point RMS are over the cases that were reconstructed):", "", *lines, ""]
        few = fewer_cases(table)
        if few:
            most = max(t["estimates"] for t in table if t["method"] == DEFAULT_METHOD)
            text += ["**Levels resting on fewer cases than the others** (" + str(most) +
                     f" estimates of `{DEFAULT_METHOD}` elsewhere): " + "; ".join(
                         f"{t['factor']} {_shown(t['level'])}: {t['estimates']} of "
                         f"{t['cases']}"
                         + (f" (failed: {t['failed_loads']})" if t["failed"] else "")
                         for t in few)
                     + ". Their means are over the cases that survived, so they are not "
                     "comparable with the other levels: a load whose reconstruction failed "
                     "drops out of the mean with whatever error it would have had.", ""]
        text += ["Where the defaults sit on the axes is read from `sim`'s renderer and rig "
                 "defaults, not from the store (the scenario leaves them to the renderer): "
                 + ", ".join(f"{label}: {_shown(at_default[f])}"
                             for f, label, _ in FACTORS) + ".", ""]
        for kind in summary.get("methods", {}):
            text += ["All vision-sensitivity cases together:", "",
                     headline_table_md(summary["methods"][kind]), ""]
        return text + image_sections(summary)


def _shown(level) -> str:
    """A factor's level as the tables print it (a rig by its name, a number to 3 digits)."""
    return level if isinstance(level, str) else f"{level:.3g}"
