"""Points whose errors are not independent: exact points, a full covariance, smoothed points.

Three things the estimators need when the points come from a reconstruction rather than
from independent noise (docs/estimator.md, "Correlated point errors"):

- exact points: a zero standard deviation is a point whose position is known, the clamp's
  (a reconstruction starts its curve there); the model fit leaves it out of its residuals,
  the clamp pose carries it (`exact_points`);
- a full covariance of the points (n_points, 3, n_points, 3), e.g. a reconstruction's
  D cov D^T: the model fit whitens its residuals with it (`whitening`), the curvature methods
  propagate it through their Jacobian, J C J^T;
- points that were smoothed (a fitted curve written as plain x, y, z) while nothing says so:
  their residuals from a local polynomial are correlated along the rod, and a noise level
  estimated from them is far too small (`smoothing_statistic`, `looks_smoothed`).
"""

from __future__ import annotations

import numpy as np
import numpy.typing as npt

EXACT_TOLERANCE = 1e-6
"""A point of zero standard deviation must lie within this fraction of the rod's length of
the clamp position (it is the clamp's point); elsewhere a zero is an error."""

COVARIANCE_FLOOR = 0.03
"""The model fit's whitening adds (COVARIANCE_FLOOR x the points' RMS standard deviation)^2
to the covariance's diagonal: a reconstruction's covariance has the rank of its curve's
parameters (fewer than 3 n_points), and the residual components it calls exact carry the
model's and the interpolation's small misfits, which an exact weight would make dominate."""


def exact_points(std: np.ndarray, points: np.ndarray, clamp_position: np.ndarray,
                 length: float) -> np.ndarray:
    """Indices of the points a fit keeps: all but those of zero standard deviation.

    Parameters
    ----------
    std : ndarray, shape (n_points,)
        Each point's standard deviation per coordinate [m], >= 0.
    points : ndarray, shape (n_points, 3)
        [m].
    clamp_position : ndarray, shape (3,)
        [m], the points' frame.
    length : float
        The rod's length [m].

    Returns
    -------
    ndarray of int, shape (n_kept,)

    Raises
    ------
    ValueError
        A zero standard deviation away from the clamp, or at the tip (the last point).
    """
    zero = np.nonzero(std == 0)[0]
    for i in zero:
        off = float(np.linalg.norm(points[i] - clamp_position))
        if i == len(points) - 1 or off > EXACT_TOLERANCE * length:
            raise ValueError(f"point_std: expected a standard deviation > 0 [m] except at the "
                             f"clamp (a point whose position the clamp fixes), got 0 at point "
                             f"{i} of {len(points)}, {off:.3g} m from the clamp position")
    return np.setdiff1d(np.arange(len(points)), zero)


def whitening(covariance: np.ndarray) -> np.ndarray:
    """W with W^T W = (C + f^2 I)^-1 for the points' covariance C (generalised least squares).

    Parameters
    ----------
    covariance : ndarray, shape (n_points, 3, n_points, 3)
        [m^2], no exact point among them.

    Returns
    -------
    ndarray, shape (3 n_points, 3 n_points)
        [1/m]: the inverse of the lower Cholesky factor of C + f^2 I, f = `COVARIANCE_FLOOR`
        times the root mean square of the diagonal's square roots; residuals W (P - p) are
        then independent with unit variance.
    """
    m = covariance.shape[0] * 3
    c = covariance.reshape(m, m)
    floor = COVARIANCE_FLOOR * float(np.sqrt(np.mean(np.diagonal(c))))
    chol = np.linalg.cholesky(c + floor**2 * np.eye(m))
    return np.linalg.solve(chol, np.eye(m))


def std_from_covariance(covariance: np.ndarray) -> np.ndarray:
    """Each point's standard deviation per coordinate (RMS of its three), shape (n_points,)."""
    return np.sqrt(np.maximum(np.einsum("iaia->i", covariance) / 3.0, 0.0))


def propagate(jacobian: np.ndarray, covariance: np.ndarray) -> np.ndarray:
    """J C J^T: the covariance (6, 6) of the wrench from the points' (n_points, 3, n_points, 3).

    `jacobian` is d wrench / d points, shape (6, n_points, 3).
    """
    J = jacobian.reshape(6, -1)
    return J @ covariance.reshape(J.shape[1], J.shape[1]) @ J.T


def correlated_noise(covariance: np.ndarray, size: int,
                     rng: np.random.Generator) -> np.ndarray:
    """`size` draws of point errors of the covariance, shape (size, n_points, 3) [m]."""
    n = covariance.shape[0]
    lam, vec = np.linalg.eigh(covariance.reshape(3 * n, 3 * n))
    factor = vec * np.sqrt(np.maximum(lam, 0.0))
    return (rng.normal(size=(size, 3 * n)) @ factor.T).reshape(size, n, 3)


def checked_covariance(point_covariance: npt.ArrayLike, n_points: int) -> np.ndarray:
    """The `point_covariance` argument as (n_points, 3, n_points, 3), checked."""
    from rodload._points_file import checked_point_covariance

    try:
        return checked_point_covariance(point_covariance, n_points)
    except ValueError as exc:
        raise ValueError(f"point_{exc}") from None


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
