"""Scores of an estimate: its errors against the applied wrench, and what it says of itself.

`score` gives the force and moment errors (absolute, relative to the load, direction);
`uncertainty` the estimate's covariance, standard deviations, noise estimate and flags.
"""

from __future__ import annotations

import math
import time

import numpy as np


def _plain(value):
    if isinstance(value, dict):
        return {str(k): _plain(v) for k, v in value.items()}
    if isinstance(value, np.ndarray | list | tuple):
        return [_plain(v) for v in value]
    if isinstance(value, np.generic):
        return value.item()
    return value


def _angle_deg(a: np.ndarray, b: np.ndarray) -> float | None:
    na, nb = np.linalg.norm(a), np.linalg.norm(b)
    if na == 0 or nb == 0:
        return None
    return math.degrees(math.acos(float(np.clip(a @ b / (na * nb), -1.0, 1.0))))


def score(force_est, moment_est, force_true, moment_true, moment_ref: float) -> dict:
    """Errors of an estimated tip wrench against the applied one.

    Parameters
    ----------
    force_est, moment_est, force_true, moment_true : array_like, shape (3,)
        [N], [N m] (moments about the tip point).
    moment_ref : float
        The moment the relative error is taken against [N m] (|m_true|, or the applied
        load's moment about the clamp when the tip moment is zero).

    Returns
    -------
    dict
        force_err [N], force_pct [%] (None for a zero applied force), force_angle [deg]
        (None when a vector is zero), and moment_err [N m], moment_pct, moment_angle.
    """
    fe, me = np.asarray(force_est, float), np.asarray(moment_est, float)
    ft, mt = np.asarray(force_true, float), np.asarray(moment_true, float)
    f_err = float(np.linalg.norm(fe - ft))
    m_err = float(np.linalg.norm(me - mt))
    f_norm = float(np.linalg.norm(ft))
    return {
        "force_err": f_err,
        "force_pct": 100 * f_err / f_norm if f_norm > 0 else None,
        "force_angle": _angle_deg(fe, ft),
        "moment_err": m_err,
        "moment_pct": 100 * m_err / moment_ref if moment_ref > 0 else None,
        "moment_angle": _angle_deg(me, mt),
    }


def uncertainty(est) -> dict:
    """What an estimate says of its own uncertainty, for coverage and the unreliable counts.

    Returns
    -------
    dict
        covariance (6 x 6 list, [N^2, N^2 m, N^2 m^2]; point noise estimated from the points,
        as a user's estimate would), std (6,), noise_estimate [m] (median over the points;
        None if the estimator has none), calibrated (None if the estimator does not say),
        reliable, flags (list of str), time_uncertainty [s]. An estimator's result needs
        `covariance`, `reliable` and `flags`.
    """
    start = time.perf_counter()
    cov = np.asarray(est.covariance, dtype=float)
    noise = getattr(est, "point_noise", None)  # an estimator may not estimate it
    calibrated = getattr(est, "calibrated", None)  # None: the estimator does not say
    return {"covariance": cov.tolist(), "std": np.sqrt(np.diagonal(cov)).tolist(),
            "noise_estimate": None if noise is None else float(np.median(noise)),
            "calibrated": None if calibrated is None else bool(calibrated),
            "reliable": bool(est.reliable), "flags": list(est.flags),
            "time_uncertainty": time.perf_counter() - start}
