"""The Cramer-Rao bound of the tip wrench: the best any unbiased estimator can do.

For points measured with independent Gaussian noise of standard deviation sigma per
coordinate on a Kirchhoff rod, the Fisher information of the unknowns (the clamp wrench,
optionally the clamp pose, and every point's arc length) is J^T J / sigma^2 with J the
Jacobian of the model points (the same one the `model` fit uses, from the forward model's
variational equations). The arc lengths (all but the tip's) are nuisance parameters,
eliminated by the Schur complement; the inverse, mapped to the tip by the delta method,
bounds the covariance of any unbiased estimate of the tip wrench. Its expected error norms
are the square roots of the traces of the force and moment blocks: no unbiased estimator's
root mean square error |f_est - f| is below `WrenchBound.force_error`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from rodload._inputs import unit_vector3 as _unit
from rodload._inputs import vector3 as _vector3
from rodload._kirchhoff_model import kirchhoff_shape
from rodload._kirchhoff_shooting import kirchhoff_shape_from_tip_wrench
from rodload._model_fit import _covariances, _Problem
from rodload._rod import Rod


@dataclass(frozen=True)
class WrenchBound:
    """The Cramer-Rao bound of the tip wrench for one rod, shape and measurement.

    Attributes
    ----------
    covariance : ndarray, shape (6, 6)
        Lower bound of the covariance of (force, moment) [SI units squared].
    force_error : float
        sqrt(trace) of the force block: the smallest root mean square error |f_est - f| [N].
    moment_error : float
        The same for the moment [N m].
    relative_force_error, relative_moment_error : float
        Those over |f(L)| and |m(L)| (inf for a zero force or moment).
    tip_force, tip_moment : ndarray, shape (3,)
        The shape's tip wrench [N, N m].
    s : ndarray, shape (n_points,)
        Arc lengths of the measured points [m].
    noise : ndarray, shape (n_points,)
        Standard deviation per coordinate of each point [m].
    condition : float
        Condition number of the dimensionless Jacobian (arc lengths eliminated).
    """

    covariance: np.ndarray
    force_error: float
    moment_error: float
    relative_force_error: float
    relative_moment_error: float
    tip_force: np.ndarray
    tip_moment: np.ndarray
    s: np.ndarray
    noise: np.ndarray
    condition: float

    @property
    def std(self) -> np.ndarray:
        """Bound on the standard deviation of each component, shape (6,) [N, N m]."""
        return np.sqrt(np.diagonal(self.covariance))


def tip_wrench_bound(rod: Rod, noise: npt.ArrayLike, force: npt.ArrayLike | None = None,
                     moment: npt.ArrayLike | None = None,
                     gravity: npt.ArrayLike = (0, 0, -9.81), *, n_points: int = 50,
                     s: npt.ArrayLike | None = None, clamp_force: npt.ArrayLike | None = None,
                     clamp_moment: npt.ArrayLike | None = None,
                     clamp_position: npt.ArrayLike = (0, 0, 0),
                     clamp_direction: npt.ArrayLike = (1, 0, 0),
                     fit_clamp: bool = False, extensible: bool = True) -> WrenchBound:
    """Cramer-Rao bound of the tip wrench estimated from noisy points of a Kirchhoff rod.

    Parameters
    ----------
    rod : Rod
    noise : float or array_like, shape (n_points,)
        Standard deviation per coordinate of the points [m], one for all or one a point.
    force, moment : array_like, shape (3,), optional
        The shape by its tip wrench (world frame [N], [N m] about the tip); solved by
        shooting. Give these or `clamp_force` and `clamp_moment`.
    gravity : array_like, shape (3,)
        [m/s^2].
    n_points : int
        Points equally spaced in arc length from the clamp to the tip (if `s` is None).
    s : array_like, shape (n_points,), optional
        Arc lengths of the points instead [m]; the last is the tip's, L (the estimator takes
        the last point as the tip and fits the others' arc lengths).
    clamp_force, clamp_moment : array_like, shape (3,), optional
        The shape by its clamp wrench n(0), m(0) about p(0) (as in `kirchhoff_shape`).
    clamp_position, clamp_direction : array_like, shape (3,)
        The clamp pose; default the frame of docs/conventions.md.
    fit_clamp : bool
        The bound for an estimator that does not know the clamp pose (it fits it too).
    extensible : bool
        The bound for the extensible, shearable rod model (as in `kirchhoff_shape`), the one
        `fit_rod_model` fits by default; False for the inextensible Kirchhoff rod.

    Returns
    -------
    WrenchBound

    Raises
    ------
    ValueError
        On bad input, or if neither or both ways of giving the shape are used.
    DidNotConverge
        If the shooting for a tip wrench does not converge.

    References
    ----------
    Kay, Fundamentals of Statistical Signal Processing I (1993), Sections 3.6-3.8 (the bound
    with nuisance parameters, and of a function of the parameters).
    """
    if not isinstance(rod, Rod):
        raise ValueError(f"rod: expected a rodload.Rod, got {type(rod).__name__}")
    by_tip = force is not None or moment is not None
    by_clamp = clamp_force is not None or clamp_moment is not None
    if by_tip == by_clamp:
        raise ValueError("shape: expected either force and moment (the tip wrench) or "
                         "clamp_force and clamp_moment, got "
                         + ("both" if by_tip else "neither"))
    g = _vector3(gravity, "gravity")
    p0 = _vector3(clamp_position, "clamp_position")
    d0 = _unit(clamp_direction, "clamp_direction")
    if s is None:
        if isinstance(n_points, bool) or not isinstance(n_points, int | np.integer) \
                or n_points < 6:
            raise ValueError(f"n_points: expected a whole number >= 6, got {n_points!r}")
        s = np.linspace(0.0, rod.length, int(n_points))
    s = np.asarray(s, dtype=float)
    if s.ndim != 1 or len(s) < 6 or not np.isfinite(s).all() or s.min() < 0 \
            or abs(s[-1] - rod.length) > 1e-12 * rod.length:
        raise ValueError(f"s: expected at least 6 arc lengths in [0, {rod.length}] m, the last "
                         f"the tip's ({rod.length} m), got {s!r}")
    sigma = np.broadcast_to(np.asarray(noise, dtype=float), s.shape).copy() \
        if np.ndim(noise) <= 1 and np.size(noise) in (1, len(s)) else None
    if sigma is None or not np.isfinite(sigma).all() or not (sigma > 0).all():
        raise ValueError(f"noise: expected a standard deviation > 0 [m] or one a point "
                         f"({len(s)}), got {noise!r}")
    if by_tip:
        zero = np.zeros(3)
        shape = kirchhoff_shape_from_tip_wrench(
            rod, zero if force is None else force, zero if moment is None else moment, g,
            clamp_position=p0, clamp_direction=d0, extensible=extensible)
        n0, m0 = shape.clamp_force, shape.clamp_moment
    else:
        zero = np.zeros(3)
        n0 = _vector3(zero if clamp_force is None else clamp_force, "clamp_force")
        m0 = _vector3(zero if clamp_moment is None else clamp_moment, "clamp_moment")
        shape = kirchhoff_shape(rod, n0, m0, g, clamp_position=p0, clamp_direction=d0,
                                extensible=extensible)
    points = shape.positions(s)
    pb = _Problem(points, sigma, rod, g, p0, d0, fit_clamp, extensible)
    theta = np.zeros(pb.k)
    theta[0:3], theta[3:6] = n0 / pb.force_unit, m0 / pb.moment_unit
    _, J, sh, tilt = pb.evaluate(np.concatenate([theta, s[:-1] / rod.length]))
    covariance, _, condition = _covariances(pb, J, sh, tilt)
    force_error = math.sqrt(max(float(np.trace(covariance[:3, :3])), 0.0))
    moment_error = math.sqrt(max(float(np.trace(covariance[3:, 3:])), 0.0))
    f_norm, m_norm = float(np.linalg.norm(sh.tip_force)), float(np.linalg.norm(sh.tip_moment))
    return WrenchBound(covariance=covariance, force_error=force_error, moment_error=moment_error,
                       relative_force_error=force_error / f_norm if f_norm > 0 else math.inf,
                       relative_moment_error=moment_error / m_norm if m_norm > 0 else math.inf,
                       tip_force=sh.tip_force, tip_moment=sh.tip_moment, s=s, noise=sigma,
                       condition=condition)
