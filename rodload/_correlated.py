"""Points whose errors are not independent: exact points, a full covariance.

What the estimators need when the points come from a reconstruction rather than
from independent noise (docs/estimator.md, "Correlated point errors"):

- exact points: a zero standard deviation is a point whose position is known, the clamp's
  (a reconstruction starts its curve there); the model fit leaves it out of its residuals,
  the clamp pose carries it (`exact_points`);
- a full covariance of the points (n_points, 3, n_points, 3), e.g. a reconstruction's
  D cov D^T: the model fit whitens its residuals with it (`whitening`), the curvature methods
  propagate it through their Jacobian, J C J^T;
- (points that were smoothed while nothing says so: `rodload._smoothed_points`).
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
