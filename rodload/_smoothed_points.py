"""Do the points look smoothed? Their errors are smooth along the rod, not independent.

A reconstruction's or a tracker's points are often smoothed: their errors are correlated
along the rod, and a noise level estimated from them (the sixth differences, `noise_level`)
is far below their actual error. The test fits the rod model to the points (`fit_rod_model`)
and compares its residual with that noise level: independent noise leaves a residual near
the noise level; smoothed points leave a residual many times larger (the smooth error the
differences do not see). Used by `TipWrench.smoothed_points`.
"""

from __future__ import annotations

import numpy as np

MAX_POINTS = 200
"""Above this many points the smoothing statistic is taken on this many, about equally
spaced (the model fit's Jacobian grows with the square of the points)."""

SMOOTHED_RATIO = 3.0
"""Points are taken as smoothed when the rod model's residual (its standard deviation per
coordinate, from chi^2 / dof) exceeds this many times the noise their sixth differences show
(`noise_level`) ... Measured (docs/estimator.md, "Correlated point errors"): at most 1.7
over 384 shapes with independent noise of 5 to 100 um, at least 20 over 60 stereo
reconstructions."""

SMOOTHED_MIN_SIGMA = 4e-6
"""... and the model's residual exceeds this fraction of the rod's length (1 um on a 0.26 m
rod): exact points of a solver leave a smooth residual too (its discretisation against the
model: up to 1.3e-6 L over 48 exact shapes), reconstructions at least 1e-5 L."""


def smoothing_statistic(points: np.ndarray, rod, gravity: np.ndarray, start=None,
                        fit=None) -> tuple[float, float, float]:
    """How far a shape's points are from independent noise around a rod: (ratio, rho).

    The rod model (`fit_rod_model`, the clamp pose fitted from the first point and chord, the
    noise unknown) leaves residuals of standard deviation sigma_fit per coordinate; the
    points' sixth differences show sigma_d6 (`noise_level`). With independent noise both
    estimate the same sigma (ratio about 1); on exact points of a rod both are tiny, the
    model's no larger; on smoothed points (a fitted curve written as plain x, y, z) the sixth
    differences see almost nothing while the smoothing's error, smooth and not a rod's
    shape, stays in the model's residual: ratio >> 1, and those residuals are correlated
    along the rod (rho, their lag-1 autocorrelation, near 1).

    Parameters
    ----------
    points : ndarray, shape (n_points, 3)
        Clamp to tip [m].
    rod : Rod
    gravity : ndarray, shape (3,)
        [m/s^2].
    start : array_like, shape (6,), optional
        A first guess of the tip wrench for the fit.
    fit : ModelFit, optional
        A fit of the model with the noise unknown already made (the "model" method's).

    Returns
    -------
    ratio : float
        sigma_fit / sigma_d6; NaN when the model could not be fitted.
    rho : float
        Lag-1 autocorrelation of the model's residuals along the rod (over the three
        coordinates); NaN likewise.
    sigma : float
        sigma_fit [m]; NaN likewise.
    """
    from rodload._bspline import noise_level
    from rodload._errors import DidNotConverge
    from rodload._model_fit import fit_rod_model

    p = np.asarray(points, dtype=float)
    if len(p) > MAX_POINTS and fit is None:  # MAX_POINTS of them, the clamp's and the tip's
        p = p[np.unique(np.round(np.linspace(0, len(p) - 1, MAX_POINTS)).astype(int))]
    chord = p[1] - p[0]
    level = float(noise_level(p))
    # a large residual may be a fit stuck away from the optimum rather than smoothed points:
    # then the fit from another start (the continuation from no load, or the given fit's
    # wrench with the clamp pose fitted) is tried too, and the better one kept
    best = None if fit is None else _statistic(fit, level)
    guesses = (start, None) if fit is None else (fit.wrench,)
    for guess in guesses:
        if best is not None and not looks_smoothed(*best, rod.length):
            break
        try:
            stat = _statistic(fit_rod_model(p, rod, gravity, clamp_position=p[0],
                                            clamp_direction=chord / np.linalg.norm(chord),
                                            fit_clamp=True, start=guess), level)
        except (ValueError, DidNotConverge):
            continue
        if best is None or stat[2] < best[2]:
            best = stat
    return best if best is not None else (float("nan"), float("nan"), float("nan"))


def _statistic(fit, level: float) -> tuple[float, float, float]:
    """(ratio, rho, sigma) of a fit with the noise unknown, against the noise level [m]."""
    r = fit.residuals - fit.residuals.mean(axis=0)
    den = float(np.sum(r * r))
    rho = float(np.sum(r[1:] * r[:-1]) / den) if den > 0 else 0.0
    sigma = float(np.median(fit.sigma))
    return (sigma / level if level > 0 else float("inf")), rho, sigma


def looks_smoothed(ratio: float, rho: float, sigma: float, length: float) -> bool:
    """Whether `smoothing_statistic`'s values say the points were smoothed (NaN: no).

    The ratio and the residual's size decide; the correlation `rho` is reported, not
    tested: exact points are as smooth as smoothed ones (their residuals' lag-1
    autocorrelation up to 0.8), and 4 of 60 reconstructions had about 0 (-0.03 to -0.01).
    """
    return bool(ratio > SMOOTHED_RATIO and sigma > SMOOTHED_MIN_SIGMA * length)


_SMOOTHING_CACHE: dict = {}


def smoothing_statistic_cached(points, rod, gravity, start, fit):
    """`smoothing_statistic`, kept for the last few shapes (every method of one shape)."""
    key = (points.tobytes(), rod, gravity.tobytes(), fit is None)
    if key not in _SMOOTHING_CACHE:
        if len(_SMOOTHING_CACHE) > 8:
            _SMOOTHING_CACHE.pop(next(iter(_SMOOTHING_CACHE)))
        _SMOOTHING_CACHE[key] = smoothing_statistic(points, rod, gravity, start, fit)
    return _SMOOTHING_CACHE[key]
