"""What every study of the report shares: the `Study` interface and its helpers.

The helpers: the flat rows of a study's stored cases, headline numbers, the CSV writer,
markdown tables and the methods' order, colours and labels (the figures' helpers:
`scenarios.studies._figures`).

A study (one module of `scenarios.studies`) subclasses `Study`; the report writer
(`scenarios._report`) calls, for each study of `scenarios.studies.STUDIES` in turn:

1. ``summarise(data)``: the study's entry of summary.json (a dict of plain values);
2. ``tables(data)``: the CSV tables behind its figures, ``{file stem: rows}``;
3. ``figures(data, tables, out)``: draws its PNGs into `out` from those tables and returns one
   markdown line per figure (the image and links to its tables);
4. ``results(data, summary, tables)`` and ``discussion(data, summary)``: the markdown lines
   before the figures and the paragraphs after them;
5. ``comparison(summary)`` and ``comparison_notes()``: its rows and notes of the report's
   "Paper vs ours" table.

None of these writes into `data` or `summary`: whatever the text states is computed in
`summarise` or `tables`.
"""

from __future__ import annotations

import csv
import math
from collections import defaultdict
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from scenarios._scenario import (
    IMAGE_METHODS,
    METHODS,
    WINDOWLESS_METHODS,
    Scenario,
    case_hash,
)

METHOD_ORDER = METHODS
"""The estimators, in the order of every table, legend and column of the report."""
WINDOWED_METHODS = tuple(m for m in METHOD_ORDER if m not in WINDOWLESS_METHODS)
DEFAULT_METHOD = "kirchhoff"
COLOURS = {"paper": "tab:orange", "bspline": "tab:green", "kirchhoff": "tab:blue",
           "model": "tab:purple", "image": "tab:red", "truth": "black"}
LABELS = {"paper": "paper (its robust Frenet frames + Eq. 11, as written)",
          "bspline": "bspline (B-spline + Eq. 11)",
          "kirchhoff": "kirchhoff (bias-corrected robust frames, bending-only balance)",
          "model": "model (the rod model fitted to the points by least squares)",
          "image": "image (the rod model fitted to every view's centreline samples)"}

MEASUREMENT_COLUMNS = ("noise", "rig", "pixel_noise", "blur", "resolution", "stereo_angle",
                       "calibration_error", "calibration_seed")
"""Measurement settings copied from each case into its rows (None where a kind has none)."""
CASE_COLUMNS = (
    "study", "case", "load", "shape", "kind", "label", "n_points", *MEASUREMENT_COLUMNS, "seed",
    "method", "window", "ok", "reason", "force_true", "moment_true", "moment_ref", "force_err",
    "force_pct", "force_angle", "moment_err", "moment_pct", "moment_angle", "condition",
    "reliable", "flags", "bound_force_err", "bound_moment_err", "point_rms", "tip_error",
    "length_error", "dropped_parallel", "dropped_unmatched", "deflection_ratio",
    "chord_deflection_ratio")
"""Columns of a study's ``<name>_cases.csv`` (one row per case and estimator).

No run time: a time changes with the machine's load, and every file of the report is the same
for the same store (speed is measured by ``rodload bench``, see `scenarios._report`)."""


# ----------------------------------------------------------------------------- study data


@dataclass(frozen=True)
class StudyData:
    """One study's stored results, flattened (see `flat_rows`).

    Attributes
    ----------
    scenario : Scenario
        The study's scenario (its cases, loads, title, description).
    rows : list of dict
        One per (stored case, estimator).
    failures : list of dict
        One per failed or missing case (status, reason and the case's settings).
    """

    scenario: Scenario
    rows: list
    failures: list


def case_label(measurement: dict) -> str:
    """The measurement's label in the tables, e.g. "exact", "stereo", "noisy 20 um"."""
    kind = measurement["kind"]
    return kind + (f" {measurement['noise'] * 1e6:g} um" if kind == "noisy" else "")


def flat_rows(scenario: Scenario, stored: dict) -> tuple[list[dict], list[dict]]:
    """One row per (case, estimator) of a scenario, and one per failed or missing case.

    Parameters
    ----------
    scenario : Scenario
    stored : dict
        The store's rows by case hash (`ResultStore.get`).

    Returns
    -------
    rows : list of dict
        Columns `CASE_COLUMNS` [SI: N, N m, m, s], plus ``rod_length`` [m] and the stored
        ``_est``, ``_truth``, ``_measurement`` and ``_bound`` (None without one) dicts of the
        case. ``reliable`` is the estimate's own verdict, False too when the reconstruction
        behind it flagged its points unreliable (as `rodload estimate` does with such a points
        file; not for the image fit, which does not estimate from those points; None without an
        estimate); ``flags`` its flags and the points' joined by "; ";
        ``bound_force_err`` and ``bound_moment_err`` the case's Cramer-Rao bound
        (`scenarios._measure.wrench_bound` of a noisy case's points, or
        `scenarios._measure_images.image_bound` of a stereo case's images, for every
        estimator of the case; None where the case has none).
    failures : list of dict
        The case's settings with ``status`` ("missing", "failed", "error") and ``reason``.
    """
    rows, failures = [], []
    for case in scenario.cases:
        key = case_hash(case)
        m = case["measurement"]
        base = {"study": scenario.name, "case": key, "load": case["load"]["name"],
                "shape": case["load"]["shape"], "kind": m["kind"], "label": case_label(m),
                "n_points": m["n_points"],
                **{c: m.get(c) for c in MEASUREMENT_COLUMNS}, "seed": case["seed"]}
        if m["kind"] == "stereo":
            base["calibration_seed"] = m.get("calibration_seed", 0)
        row = stored.get(key)
        if row is None or row["status"] != "ok":
            status = "missing" if row is None else row["status"]
            failures.append({**base, "status": status,
                             "reason": None if row is None else row["reason"]})
            continue
        res = row["result"]
        truth = res["truth"]
        # a stereo case's bound is that of its images (any estimator from them, the
        # two-stage ones too); a noisy case's that of its points
        bound = res.get("bound") or res.get("image_bound") or {}
        points_flag = _points_flag(res["measurement"])
        for est in res["estimates"]:
            # the image fit estimates from the images, not from the reconstructed points
            own_flag = None if est["method"] in IMAGE_METHODS else points_flag
            est_flags = [*(est.get("flags") or ()), *([own_flag] if own_flag else [])]
            reliable = (bool(est["reliable"]) and not own_flag if est.get("ok")
                        and "reliable" in est else None)
            rows.append({
                **base, "method": est["method"], "window": est.get("window"),
                "ok": bool(est.get("ok")), "reason": est.get("reason"),
                "force_true": float(np.linalg.norm(truth["force"])),
                "moment_true": float(np.linalg.norm(truth["moment"])),
                "moment_ref": truth["moment_ref"],
                "force_err": est.get("force_err"), "force_pct": est.get("force_pct"),
                "force_angle": est.get("force_angle"), "moment_err": est.get("moment_err"),
                "moment_pct": est.get("moment_pct"), "moment_angle": est.get("moment_angle"),
                "condition": est.get("condition"),
                "reliable": reliable,
                "flags": "; ".join(est_flags) or None,
                "bound_force_err": bound.get("force_error"),
                "bound_moment_err": bound.get("moment_error"),
                "point_rms": res["measurement"].get("point_rms"),
                "shape_rms": res["measurement"].get("shape_rms"),
                "points_reliable": res["measurement"].get("reliable"),
                "tip_error": res["measurement"].get("tip_error"),
                "length_error": res["measurement"].get("length_error"),
                "dropped_parallel": res["measurement"].get("dropped", {}).get("parallel"),
                "dropped_unmatched": res["measurement"].get("dropped", {}).get("unmatched"),
                "deflection_ratio": truth["deflection_ratio"],
                "chord_deflection_ratio": truth.get("chord_deflection_ratio"),
                "rod_length": case["rod"]["length"],
                "_est": est, "_truth": truth, "_measurement": res["measurement"],
                "_bound": res.get("bound") or res.get("image_bound"),
                "model_holds": _model_holds(case, truth, est.get("model"))})
    return rows, failures


def _model_holds(case: dict, truth: dict, model_name: str | None) -> bool:
    """Whether the estimator's rod model is the truth's own.

    No imperfection of the truth (natural curvature, mid-length force, compliant clamp) and
    a `[[model]]` table, if any, that changes nothing (E, self-weight, clamp pose, a rod of
    sections kept).
    """
    if truth.get("imperfections"):
        return False
    model = next((m for m in case.get("models", ()) if m.get("name") == model_name), None)
    return model is None or (model.get("young_modulus_scale", 1.0) == 1.0
                             and model.get("self_weight", True)
                             and not model.get("clamp_angle") and not model.get("clamp_offset")
                             and not model.get("uniform"))


def values(rows: list[dict], key: str) -> np.ndarray:
    """The non-None values of column `key`, shape (n,), as floats."""
    return np.array([r[key] for r in rows if r.get(key) is not None], dtype=float)


HEADLINE_ERRORS = (("force_err", "force_%s_N"), ("force_pct", "force_%s_pct"),
                   ("moment_err", "moment_%s_Nm"), ("moment_pct", "moment_%s_pct"),
                   ("force_angle", "force_angle_%s_deg"),
                   ("moment_angle", "moment_angle_%s_deg"))
"""(column, summary key) of the errors `headline` takes the mean and max of."""


def _points_flag(measurement: dict) -> str | None:
    """The reconstruction's own verdict on its points, as an estimate's flag (None: none)."""
    if measurement.get("reliable") is not False:
        return None
    why = "; ".join(measurement.get("flags") or ()) or "no reason given"
    return f"the points are flagged unreliable by the reconstruction: {why}"


def flagged(row: dict) -> bool:
    """An estimate that says of itself that it is unreliable (its ``reliable`` is False)."""
    return bool(row["ok"]) and row.get("reliable") is False


def headline(rows: list[dict]) -> dict:
    """Mean and max errors of the estimated rows, over all of them and over the unflagged.

    Returns
    -------
    dict
        ``estimates`` (rows with an estimate, flagged ones included), ``flagged`` (those
        whose estimate is flagged unreliable, `flagged`), ``no_estimate``; the mean and max
        of every error of `HEADLINE_ERRORS` over all estimates (e.g. ``force_mean_pct``)
        and over the unflagged ones (``force_mean_pct_unflagged``; None when every estimate
        is flagged).
    """
    ok = [r for r in rows if r["ok"]]
    unflagged = [r for r in ok if not flagged(r)]
    out = {"estimates": len(ok), "flagged": len(ok) - len(unflagged),
           "no_estimate": len(rows) - len(ok)}
    for subset, suffix in ((ok, ""), (unflagged, "_unflagged")):
        for key, name in HEADLINE_ERRORS:
            v = values(subset, key)
            out[name % "mean" + suffix] = float(v.mean()) if v.size else None
            out[name % "max" + suffix] = float(v.max()) if v.size else None
    return out


def rms(v: np.ndarray) -> float | None:
    """Root mean square of the values, None for none."""
    return float(np.sqrt(np.mean(np.square(v)))) if v.size else None


def efficiency(rows: list[dict]) -> dict:
    """A method's errors against the Cramer-Rao bound, over the rows that have a bound.

    The bound of a case (`scenarios._measure.wrench_bound`) is the least root mean square
    error of any unbiased estimate there; over several cases the comparison is of the root
    mean squares: efficiency = sqrt(sum err^2 / sum bound^2) over the cases estimated
    (flagged estimates included: leaving them out would pick the lucky ones), 1 for an
    efficient estimator.

    Returns
    -------
    dict
        ``cases`` (rows with a bound), ``estimates``, ``flagged``; for force and moment: the
        RMS error (``force_rms_N``, ``moment_rms_Nm``), the RMS bound of the same cases
        (``force_bound_N``, ``moment_bound_Nm``) and their ratio (``force_efficiency``,
        ``moment_efficiency``; None without an estimate).
    """
    sel = [r for r in rows if r.get("bound_force_err") is not None]
    ok = [r for r in sel if r["ok"]]
    out = {"cases": len(sel), "estimates": len(ok), "flagged": sum(map(flagged, ok))}
    for what, unit in (("force", "N"), ("moment", "Nm")):
        err = rms(values(ok, f"{what}_err"))
        bound = rms(values(ok, f"bound_{what}_err"))
        out[f"{what}_rms_{unit}"] = err
        out[f"{what}_bound_{unit}"] = bound
        out[f"{what}_efficiency"] = err / bound if err is not None and bound else None
    return out


def efficiency_by_method(rows: list[dict], **where) -> dict:
    """`efficiency` per method of the rows matching `where` that have a bound."""
    sel = [r for r in rows if all(r.get(k) == v for k, v in where.items())
           and r.get("bound_force_err") is not None]
    return {m: efficiency([r for r in sel if r["method"] == m])
            for m in METHOD_ORDER if any(r["method"] == m for r in sel)}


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


def by_method(rows: list[dict], **where) -> dict:
    """Headline numbers per method of the rows matching `where` (column == value)."""
    sel = [r for r in rows if all(r.get(k) == v for k, v in where.items())]
    return {m: headline([r for r in sel if r["method"] == m])
            for m in METHOD_ORDER if any(r["method"] == m for r in sel)}


def short_reason(reason) -> str:
    """The first clause of a failure's reason (details stay in the *_failed.csv table)."""
    text = str(reason)
    return text.split(" (dropped rows")[0]


def point_error(rows: list[dict], kind: str = "stereo") -> dict | None:
    """The measured point error of a study's reconstructions, one value per case.

    Parameters
    ----------
    rows : list of dict
        Flat rows (`flat_rows`); the cases of measurement `kind` count once each.
    kind : str
        The measurement kind whose ``point_rms`` is summarised.

    Returns
    -------
    dict or None
        ``cases`` and the ``median``, ``min`` and ``max`` of the per-case RMS distance of the
        reconstructed points to the true centreline [um]; ``shape_median`` and ``shape_max``
        of the same after the best rigid motion of the points onto the truth (the shape's
        error without the world frame's); ``flagged``, the cases whose reconstruction
        flagged its points unreliable. None without such a case.
    """
    per_case = {r["case"]: r for r in rows
                if r["kind"] == kind and r.get("point_rms") is not None}
    if not per_case:
        return None
    cases = [per_case[k] for k in sorted(per_case)]
    v = 1e6 * np.array([r["point_rms"] for r in cases], dtype=float)
    shape = 1e6 * np.array([r["shape_rms"] for r in cases if r.get("shape_rms") is not None])
    return {"cases": int(v.size), "median": float(np.median(v)), "min": float(v.min()),
            "max": float(v.max()),
            "shape_median": float(np.median(shape)) if shape.size else None,
            "shape_max": float(shape.max()) if shape.size else None,
            "flagged": sum(r.get("points_reliable") is False for r in cases)}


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


def case_counts(data: StudyData) -> dict:
    """The summary entries every study has: title, case and failure counts, per label too.

    Also ``stereo_point_rms_um`` (`point_error` of its stereo cases, None without any).
    """
    scenario, rows, failures = data.scenario, data.rows, data.failures
    out = {"title": scenario.title, "reproduces": scenario.reproduces,
           "loads": len(scenario.loads), "cases": len(scenario.cases),
           "failed_cases": len(failures),
           "missing_cases": sum(f["status"] == "missing" for f in failures),
           "failures": sorted({f"{f['status']}: {short_reason(f['reason'])}"
                               for f in failures})[:10]}
    by_label = defaultdict(lambda: {"cases": 0, "failed": 0})
    for label, _ in {(r["label"], r["case"]) for r in rows}:
        by_label[label]["cases"] += 1
    for f in failures:
        by_label[f["label"]]["cases"] += 1
        by_label[f["label"]]["failed"] += 1
    out["cases_by_label"] = dict(by_label)
    out["stereo_point_rms_um"] = point_error(rows)
    return out


# ----------------------------------------------------------------------------- the interface


class Study:
    """One study of the report: its summary, tables, figures and text (see the module notes).

    A subclass sets `name` (its scenario file's stem) and overrides what it adds; the
    defaults give the case counts and the headline numbers per measurement label, and no
    table, figure or text. Every method is pure but `figures`, which only writes PNG files.
    """

    name: str = ""
    """The scenario it reads: ``scenarios/<name>.toml``; its outputs are named after it."""
    case_columns: tuple = CASE_COLUMNS
    """Columns of ``<name>_cases.csv``."""
    case_digits: int = 6
    """Significant digits of the floats in ``<name>_cases.csv``."""

    def summarise(self, data: StudyData) -> dict:
        """Return the study's entry of summary.json.

        The default: `case_counts` and, per measurement label, the `headline` numbers of
        each method (``methods[label][method]``) and, for the labels whose cases have a
        Cramer-Rao bound, each method's `efficiency` (``efficiency[label][method]``).
        """
        out = case_counts(data)
        labels = list(dict.fromkeys(r["label"] for r in data.rows))
        out["methods"] = {label: by_method(data.rows, label=label) for label in labels}
        bounded = [label for label in labels if any(r["label"] == label
                                                    and r.get("bound_force_err") is not None
                                                    for r in data.rows)]
        if bounded:
            out["efficiency"] = {label: efficiency_by_method(data.rows, label=label)
                                 for label in bounded}
        return out

    def tables(self, data: StudyData) -> dict[str, list[dict]]:
        """The tables behind the figures, ``{file stem: rows}``, written as ``<stem>.csv``."""
        return {}

    def figures(self, data: StudyData, tables: dict[str, list[dict]], out: Path) -> list[str]:
        """Draw the figures into `out` (PNG) and return one markdown line for each."""
        return []

    def results(self, data: StudyData, summary: dict, tables: dict[str, list[dict]]
                ) -> list[str]:
        """Markdown lines of the section's results, before its figures."""
        return []

    def discussion(self, data: StudyData, summary: dict) -> list[str]:
        """Paragraphs after the figures: how ours differs from the paper, from the numbers."""
        return []

    def comparison(self, summary: dict) -> list[dict]:
        """Rows of the "Paper vs ours" table from this study's summary (`comparison_row`)."""
        return []

    def comparison_notes(self) -> list[str]:
        """Notes (markdown list items) under the "Paper vs ours" table."""
        return []


# ----------------------------------------------------------------------------- tables


ZERO_BELOW = 1e-12
"""A value below this fraction of the largest in its CSV column is rounding and prints as 0
(an exact point's out-of-plane force component, 3e-17 N beside 1 N)."""


def fmt(value, digits: int = 4, zero_below: float = 0.0) -> str:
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
