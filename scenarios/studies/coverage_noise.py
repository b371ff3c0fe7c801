"""Coverage of the estimators' 95 % intervals under independent point noise.

From the flat rows (one per case and estimator, the stored estimate as ``_est`` with its
``std``, ``reliable`` and ``calibrated``, the truth as ``_truth``) it counts, per method and
wrench component, the estimates whose 95 % interval (wrench -/+ 1.96 std, the
`TipWrench.interval95` stored by `scenarios._measure.uncertainty`) holds the applied wrench.

Coverage means something only where the interval claims to hold: independent Gaussian point
noise. Exact points are left out (their error is the method's bias alone); the stereo cases
are a group apart (their point errors are correlated along the rod, and their calibrations
vary from case to case), where the image fit runs beside the two-stage methods.
"""

from __future__ import annotations

import math
from collections import defaultdict
from pathlib import Path

import numpy as np

from rodload._estimate import Z95
from scenarios.studies._common import (
    COLOURS,
    METHOD_ORDER,
    StudyData,
    efficiency_sections,
)
from scenarios.studies._figures import pyplot, save_figure
from scenarios.studies._images import ImageFitStudy, image_sections

COMPONENTS = ("fx", "fy", "fz", "mx", "my", "mz")
GROUPS = ("independent noise", "stereo")
NOMINAL = 0.95
TABLE = "coverage"
"""Stem of the study's table and figure (``coverage.csv``, ``coverage.png``)."""


def _group(row: dict) -> str | None:
    if row["kind"] == "noisy" and (row.get("noise") or 0) > 0:
        return "independent noise"
    if row["kind"] == "stereo":
        return "stereo"
    return None  # exact points: no noise for an interval to cover


def _methods(rows) -> list[str]:
    present = {r["method"] for r in rows}
    return [m for m in METHOD_ORDER if m in present] + sorted(present - set(METHOD_ORDER))


def estimate_rows(rows: list[dict]) -> list[dict]:
    """One row per scored estimate with an uncertainty: where it lies against its interval.

    Returns
    -------
    list of dict
        group, method, load, noise, seed, calibration_seed (stereo; None otherwise),
        reliable, calibrated, inside (6 bools: the 95 % interval holds the true component),
        z (6: error / std).
    """
    out = []
    for r in rows:
        est, group = r.get("_est") or {}, _group(r)
        if group is None or not r["ok"] or est.get("std") is None:
            continue
        truth = np.r_[r["_truth"]["force"], r["_truth"]["moment"]]
        wrench = np.r_[est["force"], est["moment"]]
        std = np.asarray(est["std"], dtype=float)
        err = wrench - truth
        with np.errstate(divide="ignore", invalid="ignore"):
            z = np.where(std > 0, err / std, np.inf * np.sign(err))
        out.append({"group": group, "method": r["method"], "load": r["load"],
                    "noise": r.get("noise"), "seed": r["seed"],
                    "calibration_seed": r.get("calibration_seed"),
                    "reliable": bool(r.get("reliable", est.get("reliable"))),
                    "calibrated": est.get("calibrated"),
                    "inside": (np.abs(err) <= Z95 * std).tolist(), "z": z.tolist()})
    return out


def wilson_interval(hits: int, n: int, z: float = 1.96) -> tuple[float, float]:
    """Wilson score interval of a binomial proportion (95 % by default)."""
    if n == 0:
        return (math.nan, math.nan)
    p = hits / n
    centre = (p + z * z / (2 * n)) / (1 + z * z / n)
    half = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / (1 + z * z / n)
    return (centre - half, centre + half)


def coverage_table(rows: list[dict], by_noise: bool = False) -> list[dict]:
    """Coverage per group, method (and noise level) and component, from `estimate_rows`.

    Returns
    -------
    list of dict
        group, method, noise [m] (None unless `by_noise`), component, estimates, covered,
        coverage, coverage_low / coverage_high (Wilson 95 %), median_abs_z, unflagged,
        coverage_unflagged, calibrated (all of the method's estimates say so; False if
        one does not say).
    """
    cells = defaultdict(list)
    for r in rows:
        cells[(r["group"], r["method"], r["noise"] if by_noise else None)].append(r)
    order = {m: i for i, m in enumerate(_methods(rows))}
    table = []
    for (group, method, noise) in sorted(cells, key=lambda k: (GROUPS.index(k[0]),
                                                              order[k[1]], k[2] or 0)):
        sel = cells[(group, method, noise)]
        inside = np.array([r["inside"] for r in sel], dtype=bool)
        z = np.abs(np.array([r["z"] for r in sel], dtype=float))
        reliable = np.array([r["reliable"] for r in sel], dtype=bool)
        for c, name in enumerate(COMPONENTS):
            hits, n = int(inside[:, c].sum()), len(sel)
            lo, hi = wilson_interval(hits, n)
            un = inside[reliable, c]
            table.append({
                "group": group, "method": method, "noise": noise, "component": name,
                "estimates": n, "covered": hits, "coverage": hits / n,
                "coverage_low": lo, "coverage_high": hi,
                "median_abs_z": float(np.median(z[:, c])),
                "unflagged": int(reliable.sum()),
                "coverage_unflagged": float(un.mean()) if un.size else None,
                "calibrated": all(r["calibrated"] is True for r in sel)})
    return table


def coverage_summary(rows: list[dict]) -> dict:
    """JSON-able coverage of a study's flat rows: per group and method, per component.

    ``{group: {method: {"estimates": n, "unflagged": k, "calibrated": bool,
    "calibrations": c, "coverage": {component: fraction}, "coverage_unflagged": {...},
    "by_noise": {"5 um": {component: fraction}, ...}}}}``; ``calibrations`` is the number of
    distinct calibrations the group's estimates rest on (None for independent noise).
    """
    est = estimate_rows(rows)
    out: dict = {}
    for t in coverage_table(est):
        cell = out.setdefault(t["group"], {}).setdefault(t["method"], {
            "estimates": t["estimates"], "unflagged": t["unflagged"],
            "calibrated": t["calibrated"], "calibrations": None, "coverage": {},
            "coverage_unflagged": {}, "median_abs_z": {}, "by_noise": {}})
        cell["coverage"][t["component"]] = t["coverage"]
        cell["coverage_unflagged"][t["component"]] = t["coverage_unflagged"]
        cell["median_abs_z"][t["component"]] = t["median_abs_z"]
    for group, per in out.items():
        for method, cell in per.items():
            seeds = {r["calibration_seed"] for r in est if r["group"] == group
                     and r["method"] == method and r["calibration_seed"] is not None}
            cell["calibrations"] = len(seeds) or None
    for t in coverage_table(est, by_noise=True):
        if t["noise"] is None:
            continue
        label = f"{t['noise'] * 1e6:g} um"
        out[t["group"]][t["method"]]["by_noise"].setdefault(label, {})[t["component"]] = \
            t["coverage"]
    return out


def coverage_figure(table: list[dict], path: Path) -> None:
    """Bars of coverage per component and method, one panel per group, with Wilson intervals.

    The dashed line is the nominal 95 %; the shaded band is where a calibrated method's
    coverage falls 95 % of the time with this many estimates. Both are in the legend, which
    sits to the right of the panels, outside the bars.
    """
    plt = pyplot()
    groups = [g for g in GROUPS if any(t["group"] == g for t in table)] or [GROUPS[0]]
    fig, axes = plt.subplots(len(groups), 1, figsize=(10, 3.6 * len(groups)), squeeze=False)
    for ax, group in zip(axes[:, 0], groups, strict=True):
        _coverage_panel(ax, [t for t in table if t["group"] == group and t["noise"] is None],
                        group)
    fig.tight_layout()
    save_figure(fig, path)


def _coverage_panel(ax, rows: list[dict], group: str) -> None:
    methods = _methods(rows)
    width = 0.8 / max(len(methods), 1)
    x = np.arange(len(COMPONENTS))
    for i, m in enumerate(methods):
        sel = {t["component"]: t for t in rows if t["method"] == m}
        cov = np.array([sel[c]["coverage"] for c in COMPONENTS])
        err = np.array([[sel[c]["coverage"] - sel[c]["coverage_low"] for c in COMPONENTS],
                        [sel[c]["coverage_high"] - sel[c]["coverage"] for c in COMPONENTS]])
        # a group without estimates has no interval (NaN), and the interval's ends may lie a
        # rounding inside the coverage: neither is a negative error bar
        err = np.clip(np.nan_to_num(err), 0.0, None)
        n = sel[COMPONENTS[0]]["estimates"]
        ax.bar(x + (i - (len(methods) - 1) / 2) * width, cov, width, yerr=err, capsize=2,
               color=COLOURS.get(m), label=f"{m} ({n} estimates)")
    if rows:
        n = min(t["estimates"] for t in rows)
        half = 1.96 * math.sqrt(NOMINAL * (1 - NOMINAL) / n)
        ax.axhspan(NOMINAL - half, NOMINAL + half, color="0.85", zorder=0,
                   label=f"95 % range of a calibrated\nmethod's coverage ({n} estimates)")
    ax.axhline(NOMINAL, ls="--", color="k", lw=1, label="nominal 95 %")
    ax.set_xticks(x, COMPONENTS)
    ax.set_xlabel("wrench component")
    ax.set_ylim(0, 1.02)
    ax.set_ylabel("fraction of 95 % intervals\nholding the truth")
    ax.set_title("Coverage, independent Gaussian point noise" if group == GROUPS[0] else
                 "Coverage, stereo: the calibration and the image noise vary")
    ax.legend(fontsize=8, loc="upper left", bbox_to_anchor=(1.01, 1.0), frameon=False)


def coverage_markdown(summary: dict) -> list[str]:
    """Markdown lines: the coverage per group, method and component, and what it means."""
    lines = ["| group | method | estimates | calibrations | unflagged | "
             + " | ".join(COMPONENTS) + " |",
             "| --- | --- | --- | --- | --- | " + " | ".join("---" for _ in COMPONENTS) + " |"]
    for group in GROUPS:
        for method, cell in summary.get(group, {}).items():
            mark = "" if cell["calibrated"] else " (not calibrated)"
            lines.append(f"| {group} | {method}{mark} | {cell['estimates']} | "
                         f"{cell.get('calibrations') or ''} | "
                         f"{cell['unflagged']} | " + " | ".join(
                             f"{100 * cell['coverage'][c]:.1f} %" for c in COMPONENTS) + " |")
    return lines + [
        "", "Coverage is the fraction of estimates whose 95 % interval (wrench -/+ 1.96 "
        "standard deviations, the point noise estimated from each shape's own points) holds "
        "the applied component. A calibrated interval covers 95 %; below it, the method's "
        "bias on exact points (its discretisation, its model) is comparable to the "
        "noise-driven spread. Stereo rows are not independent noise: each estimate rests on "
        "one of the group's calibrations (the column) and its own image noise; the two-stage "
        "methods' intervals come from the reconstruction's point covariance (its points "
        "file's), the image fit's from the pixel noise and its correlation along the rod, "
        "and from the calibration's covariance only where the cameras carry one. Estimates "
        "sharing a calibration share its error, so a stereo row's coverage rests on fewer "
        "independent draws than its estimate count.", ""]


class CoverageNoise(ImageFitStudy):
    """How often each method's 95 % intervals hold the applied wrench."""

    name = "coverage_noise"

    def summarise(self, data: StudyData) -> dict:
        """The default summary and ``coverage`` (`coverage_summary`)."""
        out = super().summarise(data)
        out["coverage"] = coverage_summary(data.rows)
        return out

    def tables(self, data: StudyData) -> dict[str, list[dict]]:
        """The table "coverage": `coverage_table` overall and per noise level."""
        est = estimate_rows(data.rows)
        return {TABLE: coverage_table(est) + coverage_table(est, by_noise=True)}

    def figures(self, data: StudyData, tables: dict[str, list[dict]], out: Path) -> list[str]:
        """The coverage bars (`coverage_figure`)."""
        coverage_figure(tables[TABLE], out / f"{TABLE}.png")
        return [f"![coverage]({TABLE}.png) ([table]({TABLE}.csv))"]

    def results(self, data: StudyData, summary: dict, tables: dict[str, list[dict]]
                ) -> list[str]:
        """The coverage table (`coverage_markdown`); the errors against the bound."""
        return (coverage_markdown(summary["coverage"]) + efficiency_sections(summary)
                + image_sections(summary))
