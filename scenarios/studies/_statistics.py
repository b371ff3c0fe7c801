"""Statistics of a study's rows: headline errors, efficiency against the bound, counts.

Every function reads rows of `scenarios.studies._rows.flat_rows` and returns plain values
(the entries of summary.json).
"""

from __future__ import annotations

from collections import defaultdict

import numpy as np

from scenarios.studies._rows import HEADLINE_ERRORS, METHOD_ORDER, StudyData, flagged, values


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
