"""The report's markdown tables, CSV files and shared text, from a study's summary and rows.

`fmt` and `write_csv` print numbers to the digits that are stable; the tables of headline
numbers and of efficiency, the "Paper vs ours" rows and their verdicts; the notes under them
and the paragraphs several studies share.
"""

from __future__ import annotations

import csv
import math
from pathlib import Path

import numpy as np

from scenarios.studies._rows import DEFAULT_METHOD, METHOD_ORDER, values


def efficiency_cell(e: dict | None, what: str = "force") -> str:
    """A table cell "RMS error (ratio x)" of `efficiency` ("" without one)."""
    unit = "N" if what == "force" else "Nm"
    if not e or e[f"{what}_rms_{unit}"] is None:
        return ""
    return f"{e[f'{what}_rms_{unit}']:.3g} ({e[f'{what}_efficiency']:.3g}x)"


def efficiency_table_md(per_key: dict, key_header: str) -> list[str]:
    """Markdown lines: per row key, the bound and each method's RMS error and efficiency.

    Parameters
    ----------
    per_key : dict
        ``{row label: {method: efficiency}}`` (`efficiency_by_method`).
    key_header : str
        The header of the row label's column.
    """
    methods = [m for m in METHOD_ORDER if any(m in v for v in per_key.values())]
    head = [key_header, "cases", "bound: force [N]", "bound: moment [N m]"]
    head += [f"{m}: force RMS [N] (x bound)" for m in methods]
    head += [f"{m}: moment RMS [N m] (x bound)" for m in methods]
    lines = ["| " + " | ".join(head) + " |", "|" + " --- |" * len(head)]
    for label, per in per_key.items():
        if not per:
            continue
        first = next(iter(per.values()))
        bound_f = next((e["force_bound_N"] for e in per.values() if e["force_bound_N"]), None)
        bound_m = next((e["moment_bound_Nm"] for e in per.values() if e["moment_bound_Nm"]),
                       None)
        cells = [str(label), str(first["cases"]), fmt(bound_f, 3), fmt(bound_m, 3)]
        cells += [efficiency_cell(per.get(m), "force") for m in methods]
        cells += [efficiency_cell(per.get(m), "moment") for m in methods]
        lines.append("| " + " | ".join(cells) + " |")
    return lines


EFFICIENCY_NOTE = (
    "Bound: the Cramér-Rao bound of the tip wrench (`rodload.tip_wrench_bound`: the true rod "
    "and clamp, the points' arc lengths unknown), the least root mean square error |f_est - "
    "f| of any unbiased estimator with that noise and point count; RMS over the cases of the "
    "row (each method over the cases it estimated, flagged estimates included); in brackets "
    "the ratio to the bound (the efficiency: 1 is the best possible, below 1 only for a "
    "biased estimator or by chance over few cases).")


STEREO_EFFICIENCY_NOTE = (
    "The stereo row's bound is that of the images (`image_wrench_bound`: the true rod, wrench "
    "and clamp, the image fit's clamp prior, the calibration's covariance where the cameras "
    "carry one), the least RMS error of any unbiased estimate from those images, the "
    "two-stage methods' too.")


def point_error_sentence(stats: dict | None, failed: int = 0) -> str:
    """One sentence stating `point_error`'s numbers, or "" without stereo cases."""
    if not stats:
        return ""
    spread = (f"median {stats['median']:.3g} µm, {stats['min']:.3g} to {stats['max']:.3g} µm"
              if stats["cases"] > 1 else f"{stats['median']:.3g} µm")
    return (f"Measured point error of the stereo pipeline here (RMS distance of the "
            f"reconstructed points to the true centreline, per case): {spread} over "
            f"{stats['cases']} reconstructed case{'s' if stats['cases'] != 1 else ''}"
            + (f"; {failed} more gave no reconstruction" if failed else "") + ".")


def noise_against_stereo(summary: dict, rows: list[dict]) -> list[str]:
    """How the study's noisy cases' noise compares with its stereo cases' measured point error.

    Independent noise of sigma per coordinate puts a point about sqrt(2) sigma (RMS) from the
    centreline (two directions across the rod), the quantity `point_error` measures. Without
    both noisy and stereo cases, no paragraph.
    """
    stats = summary.get("stereo_point_rms_um")
    sigmas = sorted({r["noise"] for r in rows if r["kind"] == "noisy" and r["noise"]})
    if not stats or not sigmas:
        return []
    parts = []
    for sigma in sigmas:
        across = np.sqrt(2) * sigma * 1e6
        where = ("below every" if across < stats["min"] else "above every"
                 if across > stats["max"] else "within the range of the")
        parts.append(f"{sigma * 1e6:g} µm per coordinate is about {across:.3g} µm from the "
                     f"centreline, {where} stereo reconstruction{'s' * (stats['cases'] > 1)}")
    return ["Noise against the pipeline: " + "; ".join(parts) + f" of this study (median "
            f"{stats['median']:.3g} µm, {stats['min']:.3g} to {stats['max']:.3g} µm, "
            f"{stats['cases']} cases). The stereo errors are smooth along the rod, the noise "
            "independent from point to point, so equal sizes do not mean equal force errors."]


# ----------------------------------------------------------------------------- tables


ZERO_BELOW = 1e-12
"""A value below this fraction of the largest in its CSV column is rounding and prints as 0
(an exact point's out-of-plane force component, 3e-17 N beside 1 N)."""


PRINTED_DIGITS = 3
"""Significant digits of a number in study.md: the digits that are stable across machines.
Measured between two whole studies that rounded differently (another BLAS thread count for
the calibrations and some cases, another number of workers): of the 5,778 non-zero figures
of summary.json, 251 differ, by at most 2e-5 of their value (the two-stage `model` fits,
which stop at their tolerance); at 3 digits that moves about 0.4 printed figures of 5,778
(the sum of each figure's move over its printed quantum), at 4 digits about 4."""


def fmt(value, digits: int = PRINTED_DIGITS, zero_below: float = 0.0) -> str:
    """A table cell: floats with `digits` significant digits; None and non-finite empty.

    A float of magnitude below `zero_below` (or exactly zero) prints as ``0``.
    """
    if value is None or (isinstance(value, float) and not math.isfinite(value)):
        return ""
    if isinstance(value, float | np.floating):
        if abs(value) < zero_below or value == 0:
            return "0"
        return f"{value:.{digits}g}"
    return str(value)


def write_csv(path: Path, rows: list[dict], columns: list[str] | tuple | None = None,
              digits: int = 6) -> None:
    """Write rows (dicts) as CSV; floats with `digits` significant digits.

    In a column of floats a value below `ZERO_BELOW` of the column's largest magnitude
    prints as 0: its digits are the rounding of whatever machine computed it.
    """
    columns = columns or (list(rows[0]) if rows else [])
    floors = {}
    for c in columns:
        mags = [abs(v) for r in rows if isinstance(v := r.get(c), float | np.floating)
                and math.isfinite(v)]
        floors[c] = ZERO_BELOW * max(mags) if mags else 0.0
    with path.open("w", newline="") as f:
        w = csv.writer(f)
        w.writerow(columns)
        for row in rows:
            w.writerow([fmt(row.get(c), digits, floors[c]) for c in columns])


HEADLINE_SUBSET_NOTE = (
    "Estimates: cases with an estimate; flagged: those of them whose estimate says it is "
    "unreliable (its standard deviation is large against the rod's own scale, or its fit is "
    "inconsistent with the noise: docs/estimator.md); the mean and max errors are over every "
    "estimate, the flagged ones included, the columns \"unflagged\" over the others only.")


def headline_table_md(per_method: dict, pct: bool = True) -> str:
    """A markdown table of `headline` numbers per method (N and N m; in % with `pct`).

    The errors are over every estimate (flagged ones included), beside the largest force
    and moment errors of the unflagged; a sentence under the table says so.
    """
    unit_f, unit_m = ("%", "%") if pct else ("N", "N m")
    key_f, key_m = ("pct", "pct") if pct else ("N", "Nm")
    head = "| method | estimates | flagged | no estimate | force mean [N] | force max [N] |"
    sep = "| --- | --- | --- | --- | --- | --- |"
    if pct:
        head += " force mean [%] | force max [%] |"
        sep += " --- | --- |"
    head += " moment mean [N m] | moment max [N m] |"
    sep += " --- | --- |"
    if pct:
        head += " moment mean [%] | moment max [%] |"
        sep += " --- | --- |"
    head += (f" unflagged: force max [{unit_f}] | unflagged: moment max [{unit_m}] |")
    sep += " --- | --- |"
    lines = [head, sep]
    for method, h in per_method.items():
        cells = [method, str(h["estimates"]), str(h.get("flagged", "")), str(h["no_estimate"]),
                 fmt(h["force_mean_N"]), fmt(h["force_max_N"])]
        if pct:
            cells += [fmt(h["force_mean_pct"], 3), fmt(h["force_max_pct"], 3)]
        cells += [fmt(h["moment_mean_Nm"]), fmt(h["moment_max_Nm"])]
        if pct:
            cells += [fmt(h["moment_mean_pct"], 3), fmt(h["moment_max_pct"], 3)]
        cells += [fmt(h.get(f"force_max_{key_f}_unflagged"), 3),
                  fmt(h.get(f"moment_max_{key_m}_unflagged"), 3)]
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n\n" + HEADLINE_SUBSET_NOTE


def label_heading(summary: dict, label: str) -> str:
    """A bold "<label> points" heading that says how many of its cases failed."""
    counts = summary.get("cases_by_label", {}).get(label)
    head = f"**{label} points**"
    if counts and counts["failed"]:
        head += (f" ({counts['failed']} of {counts['cases']} cases failed and have no estimate;"
                 " the errors below are over the others)")
    return head


def headline_sections(summary: dict, labels) -> list[str]:
    """Per label of `labels` present in the summary: its heading and `headline_table_md`."""
    text = []
    for label in labels:
        if label in summary["methods"]:
            text += [label_heading(summary, label), "",
                     headline_table_md(summary["methods"][label]), ""]
    return text


def efficiency_sections(summary: dict) -> list[str]:
    """The default summary's ``efficiency``: a table against the bound per label, or none."""
    if not summary.get("efficiency"):
        return []
    notes = [EFFICIENCY_NOTE] if set(summary["efficiency"]) - {"stereo"} else []
    if "stereo" in summary["efficiency"]:
        notes.append(STEREO_EFFICIENCY_NOTE)
    return ["Tip wrench against the Cramér-Rao bound, per measurement:", "",
            *efficiency_table_md(summary["efficiency"], "measurement"), "",
            " ".join(notes), ""]


def failed_note(summary: dict, label: str) -> str:
    """" (k of n cases failed, no estimate)" for a label with failed cases, else ""."""
    counts = summary.get("cases_by_label", {}).get(label)
    if not counts or not counts["failed"]:
        return ""
    return f" ({counts['failed']} of {counts['cases']} cases failed, no estimate)"


def label_cases(summary: dict, label: str) -> int | None:
    """How many cases a measurement label has (stored, failed and missing alike)."""
    counts = summary.get("cases_by_label", {}).get(label)
    return counts["cases"] if counts else None


def comparison_row(what: str, paper_value, ours: dict | None, key: str, unit: str,
                   cases: int | None = None, estimated: int | None = None) -> dict:
    """A "Paper vs ours" row: the paper's value and ``ours[method][key]`` per method.

    Parameters
    ----------
    what, unit : str
    paper_value : float
    ours : dict or None
        ``ours[method]``: the method's numbers (e.g. `headline`'s).
    key : str
        The number of ``ours[method]`` the row shows.
    cases : int, optional
        The cases the row is about, failed ones included: the verdict counts a case without
        an estimate of the default method against "at or below the paper".
    estimated : int, optional
        The cases with an estimate of the default method (default: its `headline`
        ``estimates``).
    """
    vals = {m: (None if ours is None or m not in ours else ours[m].get(key))
            for m in METHOD_ORDER}
    if estimated is None and ours is not None and DEFAULT_METHOD in ours:
        estimated = ours[DEFAULT_METHOD].get("estimates")
    return {"what": what, "paper_value": paper_value, "unit": unit, "ours": vals,
            "cases": cases, "estimated": estimated}


def headline_comparison_rows(label: str, paper: dict, ours: dict, force_unit: tuple,
                             moment_unit: tuple, cases: int | None = None) -> list[dict]:
    """Mean and max force and moment error rows; a unit is (key suffix, label).

    `cases`: the label's case count, failed ones included (`comparison_row`).
    """
    return [comparison_row(f"{label}: {what} error {stat}", paper[f"{what}_{stat}{suffix}"],
                           ours, f"{what}_{stat}{suffix}", unit, cases=cases)
            for what, (suffix, unit) in (("force", force_unit), ("moment", moment_unit))
            for stat in ("mean", "max")]


def verdict(row: dict) -> str:
    """The default method against the paper on a "Paper vs ours" row.

    A case without an estimate (failed, missing or declined) counts against "at or below
    the paper": the row then says how many, and what the estimated ones give.
    """
    paper, ours = row["paper_value"], row["ours"].get(DEFAULT_METHOD)
    if not isinstance(paper, float | int) or ours is None:
        return ""
    base = ("at or below the paper" if ours <= paper
            else f"above the paper ({ours / paper:.2g}x)")
    cases, estimated = row.get("cases"), row.get("estimated")
    if cases is None or estimated is None or estimated >= cases:
        return base
    lost = f"{cases - estimated} of {cases} cases without an estimate"
    if ours <= paper:
        return f"not shown: {lost} (the {estimated} estimated: {base})"
    return f"{base}; and {lost}"


# ----------------------------------------------------------------------------- shared text


def stereo_tip_paragraph(rows: list[dict]) -> list[str]:
    """Through the cameras: the default method's error and the reconstructions short of the tip.

    A reconstruction is short when it ends more than 5 % of the length from the true tip;
    without one there is no paragraph.
    """
    stereo = [r for r in rows if r["kind"] == "stereo" and r["method"] == DEFAULT_METHOD
              and r["ok"]]
    if not stereo:
        return []
    short = [r for r in stereo if r["_measurement"].get("tip_error", 0.0)
             > 0.05 * r["rod_length"]]
    if not short:
        return []
    f_all = values(stereo, "force_err").mean()
    rest = [r for r in stereo if r not in short]
    f_short = values(short, "force_err").mean()
    f_rest = values(rest, "force_err").mean() if rest else float("nan")
    return [
        f"Through the cameras the `{DEFAULT_METHOD}` force error is {f_all:.3g} N on "
        f"average. {len(short)} of {len(stereo)} reconstructions end more than 5 % of "
        "the rod's length away from the true tip ("
        + ", ".join(f"{r['load']}: {1e3 * r['_measurement']['tip_error']:.0f} mm"
                    for r in short)
        + f") although the pipeline reports them complete; their mean force error is "
        f"{f_short:.3g} N against {f_rest:.3g} N for the others. A reconstruction "
        "that stops short of the tip puts the tip, and so the lever arm of every "
        "balance, in the wrong place (a stretch missing at the clamp end costs "
        "little: the balance (4) at a point only uses the rod beyond it). This is a "
        "limit of the vision pipeline (the rows it dropped, by reason, are in the "
        "cases table: `dropped_parallel` are rows where the rod runs along the "
        "epipolar lines, `dropped_unmatched` rows without a match), not of the "
        "estimator, whose error on the exact points is in the table above."]


def exact_frames_paragraph(summary: dict, rows: list[dict]) -> list[str]:
    """On exact points: the `paper` method's error against the default method's, and why.

    Planar and non-planar rods apart; the reason is Eq. (11)'s Frenet torsion.
    """
    exact = summary.get("methods", {}).get("exact", {})
    if "paper" not in exact or DEFAULT_METHOD not in exact:
        return []
    p, k = exact["paper"], exact[DEFAULT_METHOD]
    if not (p["force_mean_N"] and k["force_mean_N"] and p["force_mean_N"] > k["force_mean_N"]):
        return []

    def mean_err(method, planar):
        v = values([r for r in rows if r["kind"] == "exact" and r["ok"]
                    and r["method"] == method and (r["shape"] == "planar") == planar],
                   "force_err")
        return v.mean() if v.size else None

    text = (f"On exact points the `paper` method's mean force error is "
            f"{p['force_mean_N'] / k['force_mean_N']:.0f} times the `kirchhoff` one "
            f"({p['force_mean_N']:.3g} N against {k['force_mean_N']:.3g} N), its "
            f"mean moment error {p['moment_mean_Nm']:.3g} N m against "
            f"{k['moment_mean_Nm']:.3g} N m. ")
    flat_p, flat_k = mean_err("paper", True), mean_err(DEFAULT_METHOD, True)
    bent_p, bent_k = mean_err("paper", False), mean_err(DEFAULT_METHOD, False)
    if flat_p is not None and bent_p is not None:
        text += (f"On the planar rods (zero torsion): {flat_p:.3g} N (`paper`) against "
                 f"{flat_k:.3g} N (`kirchhoff`), the difference there being the "
                 "frames (`paper` runs on the paper's literal robust frames, "
                 "`kirchhoff` on bias-corrected ones: docs/estimator.md, \"Literal or "
                 f"corrected frames\"); on the non-planar rods: {bent_p:.3g} N "
                 f"against {bent_k:.3g} N. ")
    text += ("Why: Eq. (11) takes the twisting moment as GJ times the Frenet torsion "
             "of the centreline, but for an isotropic rod the twisting moment is "
             "constant along the rod (the axial part of the tip moment) while the "
             "Frenet torsion varies and is undefined where the curvature vanishes "
             "(docs/references.md, \"The limit of Eq. (11) in 3D\"). On a "
             "planar shape the torsion is zero and Eq. (11) is exact; `kirchhoff` "
             "balances only the bending moment EI kappa b, normal to the tangent, and "
             "carries the constant twist in the unknown tip moment.")
    return [text]
