"""The rows of a study's stored cases: one per case, one per estimate, and what they share.

The methods' order, colours and labels, the columns of a study's cases table, `StudyData`
(a study's scenario and rows) and `flat_rows`, which makes the rows from the stored results;
`values` and `flagged` read them.
"""

from __future__ import annotations

from dataclasses import dataclass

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
