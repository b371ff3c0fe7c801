"""Sensitivity of the estimate to the stereo pipeline: one vision factor at a time."""

from __future__ import annotations

import math
from pathlib import Path

from scenarios.studies._common import (
    COLOURS,
    DEFAULT_METHOD,
    METHOD_ORDER,
    Study,
    StudyData,
    fmt,
    headline_table_md,
    log_scale,
    pyplot,
    save_figure,
    values,
)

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


def factor_table(rows: list[dict]) -> list[dict]:
    """Per factor, level and method: cases, mean errors [%] and mean point RMS error [um].

    Of the rows that vary this factor alone (every other factor at its default).
    """
    defaults = {f: d for f, _, d in FACTORS}
    at_default = values_at_default()
    table = []
    for factor, _, default in FACTORS:
        sel = [r for r in rows if all(r[f] == d for f, d in defaults.items() if f != factor)]
        levels = sorted({r[factor] for r in sel}, key=lambda v: at_default[factor]
                        if v is None else v)
        for method in METHOD_ORDER:
            for lv in levels:
                cell = [r for r in sel if r[factor] == lv and r["method"] == method]
                ok = [r for r in cell if r["ok"]]
                f = values(ok, "force_pct")
                p = values(cell, "point_rms")
                table.append({"factor": factor,
                              "level": at_default[factor] if lv is None else lv,
                              "default": lv == default, "method": method,
                              "cases": len(cell), "no_estimate": len(cell) - len(ok),
                              "force_pct_mean": f.mean() if f.size else math.nan,
                              "moment_pct_mean": float(values(ok, "moment_pct").mean())
                              if ok else None,
                              "point_rms_um": p.mean() * 1e6 if p.size else math.nan})
    return table


class VisionSensitivity(Study):
    """Mean errors and point error per level of each vision factor (others at the default)."""

    name = "vision_sensitivity"

    def tables(self, data: StudyData) -> dict[str, list[dict]]:
        """vision_sensitivity (`factor_table`)."""
        return {self.name: factor_table(data.rows)}

    def figures(self, data: StudyData, tables: dict[str, list[dict]], out: Path) -> list[str]:
        """Per factor: mean force error per method (top) and point RMS error (bottom)."""
        table = tables[self.name]
        at_default = values_at_default()
        plt = pyplot()
        fig, axes = plt.subplots(2, len(FACTORS), figsize=(4 * len(FACTORS), 7), squeeze=False)
        for j, (factor, label, _) in enumerate(FACTORS):
            for method in METHOD_ORDER:
                sel = [t for t in table if t["factor"] == factor and t["method"] == method]
                x = [t["level"] for t in sel]
                axes[0, j].plot(x, [t["force_pct_mean"] for t in sel], "o-",
                                color=COLOURS[method], label=method)
                if method == DEFAULT_METHOD:
                    axes[1, j].plot(x, [t["point_rms_um"] for t in sel], "o-", color="black")
            log_scale(axes[0, j])
            for ax in axes[:, j]:
                ax.axvline(at_default[factor], color="grey", ls=":", lw=0.8)
            axes[0, j].set_xlabel(label)
            axes[0, j].set_ylabel("mean force error [%]")
            axes[0, j].legend(fontsize=7)
            axes[1, j].set_xlabel(label)
            axes[1, j].set_ylabel("point RMS error [um]")
        fig.suptitle("Vision sensitivity (one factor at a time around the paper's rig; dotted: "
                     "the default)")
        fig.tight_layout()
        save_figure(fig, out / "vision_sensitivity.png")
        return ["![vision sensitivity](vision_sensitivity.png) "
                "([table](vision_sensitivity.csv))"]

    def results(self, data: StudyData, summary: dict, tables: dict[str, list[dict]]
                ) -> list[str]:
        """Mean errors per factor level; the headline table of all cases per label."""
        table = tables[self.name]
        lines = ["| factor | level | cases | "
                 + " | ".join(f"{m}: force [%]" for m in METHOD_ORDER)
                 + f" | {DEFAULT_METHOD}: moment [%] | point RMS [um] |",
                 "| --- | --- | --- |" + " --- |" * (len(METHOD_ORDER) + 2)]
        keys = list(dict.fromkeys((t["factor"], t["level"], t["default"]) for t in table))
        for factor, level, default in keys:
            per = {t["method"]: t for t in table
                   if t["factor"] == factor and t["level"] == level}
            k = per.get(DEFAULT_METHOD, next(iter(per.values())))
            shown = level if isinstance(level, str) else f"{level:.3g}"
            lines.append(f"| {factor} | {shown}{' (default)' if default else ''} | "
                         f"{k['cases']} | "
                         + " | ".join(fmt(per[m]["force_pct_mean"], 3) if m in per else ""
                                      for m in METHOD_ORDER)
                         + f" | {fmt(k['moment_pct_mean'], 3)} | {fmt(k['point_rms_um'], 3)} |")
        text = ["Mean errors per factor level (every other factor at its default):", "",
                *lines, ""]
        for kind in summary.get("methods", {}):
            text += ["All vision-sensitivity cases together:", "",
                     headline_table_md(summary["methods"][kind]), ""]
        return text
