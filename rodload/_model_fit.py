"""The "model" estimator: the rod model fitted to the measured points by least squares.

The model is the forward model of `rodload._kirchhoff_model`, by default with the rod's
axial and shear compliance (the extensible, shearable rod; ``extensible=False``: the
inextensible, unshearable Kirchhoff rod).

Unknowns: the clamp wrench (n(0), m(0)) (six numbers; optionally the clamp's position and
direction, five more) and the arc length s_i of every point but the last (a reconstruction's
arc lengths have an offset and noise, so they are fitted, not assumed); the last point is the
tip, s = L, as the curvature methods take it too (this is what fixes the clamp's position
along the rod when that is fitted: otherwise sliding the rod along itself would leave the
points where they are). The model points p(s_i) come from the forward model
(`kirchhoff_shape`), an initial-value problem from the clamp, with their Jacobian from its
variational equations; `scipy.optimize.least_squares` (Levenberg-Marquardt, MINPACK)
minimises sum_i |P_i - p(s_i)|^2 / sigma_i^2. At the optimum the residual of every point but
the tip is normal to the model curve: the fitted arc lengths make it a point-to-curve
distance. Before the clamp the curve continues along its tangent, so the residual stays
smooth for a point measured there.

The tip wrench is the model's end: f(L) = n(0) - rho A g L and m(L). Its covariance is the
delta method: the Fisher information J^T J of the weighted residuals, the arc lengths
eliminated by the Schur complement (each s_i touches only its own point), inverted, and
mapped to the tip by d(f(L), m(L)) / d(n(0), m(0), pose). With the noise known (`point_std`
or `noise`), the same J^T J / sigma^2 is the Cramer-Rao bound (`tip_wrench_bound`), and a
chi-square test on the residual says whether the model and the noise explain the points;
without it, sigma^2 is estimated as chi^2 / dof and no test is possible.

The start is the `kirchhoff` estimate turned into the clamp wrench by the balance (paper
Eq. (4) at s = 0). When that method declines, or the fit from it fails or does not pass the
chi-square test (with the noise given per point; a `point_covariance`'s scale is only a
lower bound, so its chi-square tests nothing and the converged fit is kept), the fit is run
again by continuation from no load: from the straight rod it
fits a quarter, a half, three quarters and all of the measured deflection, each from the last;
the better of the two fits is kept, and flagged if it still does not pass. A trial point
whose dimensionless clamp wrench |n(0)| L^2 / EI + |m(0)| L / EI exceeds the
shooting's `MAX_LOAD` is rejected without integrating it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt
from scipy import optimize, special, stats

from rodload._correlated import checked_covariance, exact_points, std_from_covariance, whitening
from rodload._errors import DidNotConverge
from rodload._kirchhoff_model import (
    KirchhoffShape,
    _unit,
    _vector3,
    kirchhoff_shape,
    perpendicular_axes,
)
from rodload._kirchhoff_shooting import MAX_LOAD
from rodload._rod import Rod

CHI2_P_MIN = 1e-3
"""A fit whose chi-square exceeds its upper 1e-3 quantile (the chance of so large a residual
from the stated noise alone) is flagged unreliable: the model or the noise level is wrong."""

MAX_NFEV = 60
"""Evaluations of the model per least-squares fit before it counts as not converged."""

CONTINUATION = (0.25, 0.5, 0.75, 1.0)
"""Fractions of the measured deflection (from the straight rod) that the fall-back start fits
in turn, each from the last."""

MAX_CONDITION = 1e8
"""Above this condition number of the (dimensionless) Jacobian of the wrench parameters, with
the arc lengths eliminated, the fit is rank-deficient (singular)."""

_TOL = 1e-10  # ftol, xtol, gtol of the fit
FIT_RTOL = 1e-9
"""DOP853 tolerance of the model inside the fit: a position error of the order of 1e-9 of L,
far below micrometres of point noise on a 0.26 m rod, in fewer steps than the forward model's
own default (1e-10)."""
_UNIT_SIGMA = 1e-6  # residual unit, as a fraction of L, when the noise is unknown


@dataclass(frozen=True)
class ModelFit:
    """A least-squares fit of the Kirchhoff rod model to measured points.

    Attributes
    ----------
    tip_force, tip_moment : ndarray, shape (3,)
        f(L) [N] and m(L) about p(L) [N m], in the points' frame.
    covariance : ndarray, shape (6, 6)
        Covariance of (tip_force, tip_moment) by the delta method [SI units squared].
    clamp_force, clamp_moment : ndarray, shape (3,)
        The fitted n(0) [N] and m(0) about p(0) [N m].
    clamp_position, clamp_direction : ndarray, shape (3,)
        p(0) [m] and d(0): given, or fitted with ``fit_clamp=True``.
    parameters : tuple of str
        Names of the fitted parameters other than the arc lengths.
    parameter_covariance : ndarray, shape (k, k)
        Their covariance, the arc lengths eliminated [SI units squared; the direction's two
        tilts in rad^2].
    s : ndarray, shape (n_points,)
        Fitted arc length of each point [m] (below 0 for a point before the clamp); the last
        point is the tip, s = L.
    residuals : ndarray, shape (n_points, 3)
        Measured minus model points [m].
    sigma : ndarray, shape (n_points,)
        Standard deviation per coordinate used for each point [m]: the given one, or the one
        estimated from the residual.
    chi2 : float
        Sum of squared residuals over sigma^2.
    dof : int
        3 n_points minus the number of fitted values (the parameters and n_points - 1 arc
        lengths).
    p_value : float or None
        Chance of a chi2 this large from the stated noise alone; None when the noise was not
        given (sigma estimated, chi2 = dof by construction).
    condition : float
        Condition number of the dimensionless Jacobian of the parameters (arc lengths
        eliminated).
    start : str
        Where the accepted fit started: "kirchhoff", "no load" or "given".
    nfev : int
        Model evaluations over all attempts.
    flags : tuple of str
        Why the fit is unreliable; empty when it passed.
    shape : KirchhoffShape
        The fitted model, evaluable at any arc length.
    used : ndarray of int, shape (n_fitted,)
        Indices of the given points that are fitted (all but the exact ones, of zero
        standard deviation: the clamp's); `s`, `residuals` and `sigma` are theirs.
    covariance_scale : float
        The factor the covariances carry over the one the given noise implies: 1 with
        `point_std` or `noise`, chi2 / dof with neither, max(1, chi2 / dof) with a
        `point_covariance` (its correlation known, its scale a lower bound).
    """

    tip_force: np.ndarray
    tip_moment: np.ndarray
    covariance: np.ndarray
    clamp_force: np.ndarray
    clamp_moment: np.ndarray
    clamp_position: np.ndarray
    clamp_direction: np.ndarray
    parameters: tuple
    parameter_covariance: np.ndarray
    s: np.ndarray
    residuals: np.ndarray
    sigma: np.ndarray
    chi2: float
    dof: int
    p_value: float | None
    condition: float
    start: str
    nfev: int
    flags: tuple
    shape: KirchhoffShape
    used: np.ndarray | None = None
    covariance_scale: float = 1.0

    @property
    def wrench(self) -> np.ndarray:
        """(fx, fy, fz, mx, my, mz) at the tip, shape (6,)."""
        return np.concatenate([self.tip_force, self.tip_moment])


class _Problem:
    """Residuals and Jacobian of the fit in dimensionless unknowns (internal).

    x = (n(0) L^2 / EI, m(0) L / EI, [(p(0) - p_ref) / L, a, b], s / L), the direction
    d(0) = (d_ref + a e_a + b e_b) / |...| with (e_a, e_b) = `perpendicular_axes(d_ref)`.
    Residuals are (P_i - p(s_i)) / sigma_i, flattened.
    """

    def __init__(self, points, sigma, rod, gravity, p_ref, d_ref, fit_clamp, extensible=False,
                 whitening=None):
        self.P, self.sigma = points, sigma
        self.W = whitening  # (3 m, 3 m) or None: the residuals W (P - p) (generalised LS)
        self.rod, self.g = rod, gravity
        self.L = rod.length
        self.force_unit = rod.mean_bending_stiffness / self.L**2
        self.moment_unit = rod.mean_bending_stiffness / self.L
        self.p_ref, self.d_ref = p_ref, d_ref
        self.axes = perpendicular_axes(d_ref)
        self.fit_clamp = fit_clamp
        self.extensible = extensible
        self.k = 11 if fit_clamp else 6
        self.names = (("force0_x", "force0_y", "force0_z", "moment0_x", "moment0_y",
                       "moment0_z")
                      + (("position0_x", "position0_y", "position0_z", "direction_a",
                          "direction_b") if fit_clamp else ()))
        self.units = np.array([self.force_unit] * 3 + [self.moment_unit] * 3
                              + ([self.L] * 3 + [1.0, 1.0] if fit_clamp else []))
        self.nfev = 0
        self.rejected = 0  # trial points beyond the load bound
        self.dof = 3 * len(points) - self.k - (len(points) - 1)  # the tip's s is L
        self._key = None

    def beyond_bound(self, theta: np.ndarray) -> bool:
        """Whether theta's clamp wrench is beyond the shooting's `MAX_LOAD`.

        The measure is |n(0)| L^2 / EI + |m(0)| L / EI; such trial points are rejected
        without integrating them.
        """
        return float(np.linalg.norm(theta[0:3]) + np.linalg.norm(theta[3:6])) > MAX_LOAD

    def set_points(self, points: np.ndarray) -> None:
        """Fit other points of the same count (the continuation's intermediate shapes)."""
        self.P = points
        self._key = None

    def pose(self, theta: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(p(0), d(0), dd(0)/d(a, b) in the shape's tilt axes, shape (2, 2))."""
        if not self.fit_clamp:
            return self.p_ref, self.d_ref, np.zeros((2, 2))
        p0 = self.p_ref + self.L * theta[6:9]
        v = self.d_ref + theta[9] * self.axes[0] + theta[10] * self.axes[1]
        norm = float(np.linalg.norm(v))
        d0 = v / norm
        dd = (self.axes - np.outer(self.axes @ d0, d0)) / norm  # rows: dd(0)/da, dd(0)/db
        tilt = perpendicular_axes(d0)  # the axes of the shape's direction sensitivities
        return p0, d0, dd @ tilt.T  # (2 params, 2 tilts)

    def shape(self, theta: np.ndarray, sensitivities: bool = True) -> KirchhoffShape:
        p0, d0, _ = self.pose(theta)
        self.nfev += 1
        return kirchhoff_shape(self.rod, theta[0:3] * self.force_unit,
                               theta[3:6] * self.moment_unit, self.g, clamp_position=p0,
                               clamp_direction=d0,
                               sensitivities=(("wrench+direction" if self.fit_clamp
                                               else "wrench") if sensitivities else None),
                               rtol=FIT_RTOL, extensible=self.extensible)

    def evaluate(self, x: np.ndarray):
        """Residuals (3 m,) and Jacobian (3 m, k + m - 1) at x; cached on x.

        The last point is the tip, s = L (as the curvature methods take it), so its arc
        length is not an unknown: x holds m - 1 of them.
        """
        key = x.tobytes()
        if key == self._key:
            return self._value
        P, sig = self.P, self.sigma
        m = len(P)
        theta, st = x[:self.k], np.append(x[self.k:], 1.0)
        if self.beyond_bound(theta):
            # a trial point far beyond any load the rod could carry (the rod would coil many
            # times, and integrating it take seconds): a residual so large that
            # Levenberg-Marquardt rejects the step and shortens it
            self.rejected += 1
            r = np.full(3 * m, 1e8)
            return r, np.zeros((3 * m, self.k + m - 1)), None, None
        sh = self.shape(theta)
        _, _, tilt = self.pose(theta)
        s = st * self.L
        sc = np.clip(s, 0.0, self.L)
        ext = (s - sc)[:, None]  # [m] past an end, along the end tangent
        kk = len(sh.parameters)
        Y = sh._states(sc)[:9 * (1 + kk)].T.reshape(m, 9, 1 + kk)
        d = Y[:, 3:6, 0]
        p = sh.clamp_position + self.L * Y[:, 0:3, 0] + ext * d
        raw = P - p
        r = raw / sig[:, None]
        dp = self.L * Y[:, 0:3, 1:] + ext[:, :, None] * Y[:, 3:6, 1:]  # (m, 3, kk)
        J = np.zeros((m, 3, self.k + m))
        J[:, :, 0:6] = dp[:, :, 0:6]
        if self.fit_clamp:
            J[:, :, 6:9] = self.L * np.eye(3)
            J[:, :, 9:11] = dp[:, :, 6:8] @ tilt.T
        J[np.arange(m), :, self.k + np.arange(m)] = self.L * d
        if self.W is None:
            J *= -1.0 / sig[:, None, None]
            J = J.reshape(3 * m, self.k + m)[:, :-1]
            r = r.ravel()
        else:  # generalised least squares: residuals whitened by the points' covariance
            J = -(self.W @ J.reshape(3 * m, self.k + m)[:, :-1])
            r = self.W @ raw.ravel()
        self._key = key
        self._value = (r, J, sh, tilt)
        self.raw = raw
        return self._value

    def fit(self, x0: np.ndarray, max_nfev: int = MAX_NFEV) -> optimize.OptimizeResult:
        """Levenberg-Marquardt from x0 (theta, then the arc lengths over L but the tip's)."""
        return optimize.least_squares(lambda x: self.evaluate(x)[0], x0,
                                      jac=lambda x: self.evaluate(x)[1], method="lm",
                                      ftol=_TOL, xtol=_TOL, gtol=_TOL, max_nfev=max_nfev)

    def chord_s(self) -> np.ndarray:
        """Arc lengths over L of the points by their chord lengths (the fit's first guess).

        The first point's is its distance from the clamp along the clamp direction, the last
        point's is L.
        """
        first = min(max(0.0, float((self.P[0] - self.p_ref) @ self.d_ref)), 0.5 * self.L)
        chords = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(self.P, axis=0),
                                                                 axis=1))])
        return (first + chords * (self.L - first) / chords[-1]) / self.L  # the last at L


def _bent(points: np.ndarray, direction: np.ndarray, fraction: float) -> np.ndarray:
    """The measured polyline bent back towards the straight rod, for the continuation.

    Every segment is turned from the clamp direction by only `fraction` of its angle (a
    slerp), its length kept: an inextensible shape of about `fraction` of the measured
    curvature.
    """
    seg = np.diff(points, axis=0)
    h = np.linalg.norm(seg, axis=1)
    t = seg / h[:, None]
    cos = np.clip(t @ direction, -1.0, 1.0)
    angle = np.arccos(cos)
    normal = t - cos[:, None] * direction  # the turned-to direction, normal to `direction`
    norm = np.linalg.norm(normal, axis=1)
    normal = np.where(norm[:, None] > 1e-12, normal / np.where(norm > 1e-12, norm, 1.0)[:, None],
                      0.0)
    turned = (np.cos(fraction * angle)[:, None] * direction
              + np.sin(fraction * angle)[:, None] * normal)
    return points[0] + np.concatenate([np.zeros((1, 3)), np.cumsum(h[:, None] * turned, axis=0)])


def _clamp_wrench_from_tip(points, rod, gravity, p0, force, moment):
    """n(0), m(0) about p0 of a tip wrench on the measured shape (paper Eq. (4) at s = 0)."""
    s = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(points, axis=0), axis=1))])
    rho_a = rod.mass_per_length_at(np.clip(s, 0.0, rod.length))
    rel = points - p0
    weight_moment = np.cross(np.trapezoid(rel * rho_a[:, None], s, axis=0), gravity)
    return force + rod.mass * gravity, moment + np.cross(rel[-1], force) + weight_moment


def _check(points, rod, gravity, clamp_position, clamp_direction, fit_clamp, point_std, noise,
           point_covariance=None):
    if not isinstance(rod, Rod):
        raise ValueError(f"rod: expected a rodload.Rod, got {type(rod).__name__}")
    P = np.asarray(points, dtype=float)
    if P.ndim != 2 or P.shape[1] != 3:
        raise ValueError(f"points: expected an array of shape (n_points, 3), got shape {P.shape}")
    need = 11 if fit_clamp else 6
    if len(P) < need:
        raise ValueError(f"points: too few points for the model fit: expected at least {need} "
                         f"({'with' if fit_clamp else 'without'} the clamp pose fitted), got "
                         f"{len(P)}")
    if not np.isfinite(P).all():
        raise ValueError("points: expected finite values, got non-finite values")
    g = _vector3(gravity, "gravity")
    p0 = np.zeros(3) if clamp_position is None else _vector3(clamp_position, "clamp_position")
    d0 = np.array([1.0, 0.0, 0.0]) if clamp_direction is None else _unit(clamp_direction,
                                                                        "clamp_direction")
    given = [name for name, v in (("point_std", point_std), ("noise", noise),
                                  ("point_covariance", point_covariance)) if v is not None]
    if len(given) > 1:
        raise ValueError(f"{' and '.join(given)}: expected at most one of them, got both")
    sigma = None
    if point_covariance is not None:
        point_covariance = checked_covariance(point_covariance, len(P))
        sigma = std_from_covariance(point_covariance)
    elif point_std is not None:
        sigma = np.asarray(point_std, dtype=float)
        if sigma.shape != (len(P),) or not np.isfinite(sigma).all() or not (sigma >= 0).all():
            raise ValueError(f"point_std: expected {len(P)} finite values >= 0 [m], one a "
                             f"point, got shape {sigma.shape} {'' if sigma.ndim else sigma}")
    elif noise is not None:
        if isinstance(noise, bool) or not isinstance(noise, int | float | np.floating) \
                or not math.isfinite(noise) or noise <= 0:
            raise ValueError(f"noise: expected a standard deviation > 0 [m], got {noise!r}")
        sigma = np.full(len(P), float(noise))
    return P, g, p0, d0, sigma, point_covariance


def fit_rod_model(points: npt.ArrayLike, rod: Rod, gravity: npt.ArrayLike = (0, 0, -9.81), *,
                  clamp_position: npt.ArrayLike | None = None,
                  clamp_direction: npt.ArrayLike | None = None, fit_clamp: bool = False,
                  point_std: npt.ArrayLike | None = None, noise: float | None = None,
                  start: npt.ArrayLike | None = None, start_name: str = "given",
                  extensible: bool = True,
                  point_covariance: npt.ArrayLike | None = None) -> ModelFit:
    """Fit the Kirchhoff rod model to measured points: the clamp wrench, hence the tip wrench.

    Parameters
    ----------
    points : array_like, shape (n_points, 3)
        Centreline from the clamp to the tip, in the frame of the clamp pose [m].
    rod : Rod
    gravity : array_like, shape (3,)
        [m/s^2] in the points' frame.
    clamp_position : array_like, shape (3,), optional
        p(0) [m]; default the origin (docs/conventions.md).
    clamp_direction : array_like, shape (3,), optional
        The rod's tangent at the clamp; default +x.
    fit_clamp : bool
        Fit the clamp's position and direction too, starting from the given ones.
    point_std : array_like, shape (n_points,), optional
        Each point's standard deviation per coordinate [m] (a points file's std column). A
        zero is an exact point, allowed only at the clamp position (`rodload._correlated`,
        `EXACT_TOLERANCE`): it is left out of the residuals, the clamp pose carries it.
    noise : float, optional
        One standard deviation per coordinate for every point [m]. Give at most one of
        `point_std`, `noise` and `point_covariance`; with none, sigma is estimated from the
        residual.
    start : array_like, shape (6,), optional
        A first guess of the tip wrench (force, moment), tried before the continuation from
        no load; `estimate_tip_wrench(..., method="model")` gives the `kirchhoff` estimate.
    start_name : str
        What `start` is, as `ModelFit.start` reports it.
    extensible : bool
        Fit the extensible, shearable rod (`kirchhoff_shape(..., extensible=True)`, with the
        rod's EA and GA), the default; False fits the inextensible, unshearable Kirchhoff
        rod. The strains |n| / EA, |n| / GA are about 1e-5 at 1 N on the paper's rod: against
        Exudyn's shapes (which have them) the inextensible fit is biased by about the
        Cramer-Rao bound at a few micrometres of noise (docs/estimator.md, "The model
        estimator").
    point_covariance : array_like, shape (n_points, 3, n_points, 3) or (3 n, 3 n), optional
        The points' full covariance [m^2] (a reconstruction's, correlated along the rod):
        generalised least squares, the residuals whitened by `rodload._correlated.whitening`
        (exact points, of zero variance, left out as for `point_std`).

    Returns
    -------
    ModelFit
        `flags` non-empty when the residual is inconsistent with the given noise.

    Raises
    ------
    ValueError
        On bad input (the message says what was expected and what came).
    DidNotConverge
        If no attempt of the fit converged within `MAX_NFEV` model evaluations.

    References
    ----------
    Paper Eq. (4); Rucker and Webster, IROS 2011 (a model-based tip-load estimate); Kay,
    Fundamentals of Statistical Signal Processing I (1993), ch. 3 (the Cramer-Rao bound).
    """
    P, g, p0, d0, sigma, cov = _check(points, rod, gravity, clamp_position, clamp_direction,
                                      fit_clamp, point_std, noise, point_covariance)
    known = sigma is not None
    used = np.arange(len(P))
    if known:  # exact points (the clamp's) are not measurements: the clamp pose carries them
        used = exact_points(sigma, P, p0, rod.length)
        P, sigma = P[used], sigma[used]
        if len(P) < (11 if fit_clamp else 6):
            raise ValueError(f"points: too few points with a standard deviation > 0 for the "
                             f"model fit, got {len(P)}")
    W = None if cov is None else whitening(cov[used][:, :, used])
    sig = sigma if known else np.full(len(P), _UNIT_SIGMA * rod.length)
    pb = _Problem(P, sig, rod, g, p0, d0, fit_clamp, extensible, whitening=W)
    pb.used = used
    starts = []
    if start is not None:
        w = np.asarray(start, dtype=float)
        if w.shape != (6,) or not np.isfinite(w).all():
            raise ValueError(f"start: expected 6 finite numbers (force, moment), got {start!r}")
        starts.append((start_name, (w[:3], w[3:])))
    starts.append(("no load", None))
    attempts = []
    messages = []
    for name, tip in starts:
        theta = np.zeros(pb.k)
        s0 = pb.chord_s()
        try:
            x = np.concatenate([theta, s0[:-1]])
            if tip is None:  # continuation from no load: the straight rod bent to the points
                for t in CONTINUATION[:-1]:
                    pb.set_points(_bent(P, d0, t))
                    res = pb.fit(x, max_nfev=MAX_NFEV // 4)  # a start for the next only
                    if not pb.beyond_bound(res.x):
                        x = res.x
                pb.set_points(P)
            else:
                n0, m0 = _clamp_wrench_from_tip(P, rod, g, p0, *tip)
                x[0:3], x[3:6] = n0 / pb.force_unit, m0 / pb.moment_unit
            res = pb.fit(x)
        except ValueError as exc:  # the model could not be integrated at some trial point
            messages.append(f"{name}: {exc}")
            pb.set_points(P)
            continue
        if not res.success or pb.beyond_bound(res.x):
            messages.append(f"{name}: " + (res.message if res.success else
                                           f"ended beyond the load bound {MAX_LOAD:g}"))
            continue
        attempts.append((name, res))
        chi2 = 2 * res.cost
        dof = pb.dof
        if not known or pb.W is not None or _chi2_sf(chi2, dof) >= CHI2_P_MIN:
            break  # a point covariance's scale is a lower bound: its chi-square no test
    if not attempts:
        raise DidNotConverge("model fit did not converge from any start (" +
                             "; ".join(messages) + ")")
    name, res = min(attempts, key=lambda a: a[1].cost)
    return _summarise(pb, res, name, known)


def _covariances(pb: _Problem, J: np.ndarray, sh: KirchhoffShape, tilt: np.ndarray):
    """Covariances of the tip wrench and the parameters from the residuals' Jacobian J.

    Returns (tip wrench covariance (6, 6) [SI], parameter covariance (k, k) [dimensionless],
    condition), for residuals weighted by the assumed sigma: (J^T J)^-1 with the arc lengths
    eliminated by the Schur complement (each s_i has its own three rows), mapped to the tip by
    the delta method.
    """
    n, k = len(J) // 3, pb.k
    if pb.W is not None:  # the whitened rows mix points: the whole information, inverted
        info_all = J.T @ J
        scale = np.sqrt(np.maximum(np.diagonal(info_all), 1e-300))
        cov_all = np.linalg.pinv(info_all / np.outer(scale, scale), hermitian=True)
        cov_all /= np.outer(scale, scale)
        cov_theta = cov_all[:k, :k]
        eig = np.linalg.eigvalsh(np.linalg.pinv(cov_theta, hermitian=True))
        condition = float(np.sqrt(eig[-1] / eig[0])) if eig[0] > 0 else math.inf
        return _tip_covariance(pb, sh, tilt, cov_theta), cov_theta, condition
    free = J.shape[1] - k  # points with a fitted arc length: the first `free`
    Jt = J[:, :k].reshape(n, 3, k)
    js = J[np.arange(3 * free), k + np.repeat(np.arange(free), 3)].reshape(free, 3)
    b = np.einsum("nik,ni->nk", Jt[:free], js)
    info = np.einsum("nik,nil->kl", Jt, Jt) - (b.T / np.sum(js * js, axis=1)) @ b
    eig = np.linalg.eigvalsh(info)
    condition = float(np.sqrt(eig[-1] / eig[0])) if eig[0] > 0 else math.inf
    cov_theta = np.linalg.pinv(info, hermitian=True)
    return _tip_covariance(pb, sh, tilt, cov_theta), cov_theta, condition


def _tip_covariance(pb: _Problem, sh: KirchhoffShape, tilt: np.ndarray,
                    cov_theta: np.ndarray) -> np.ndarray:
    """The tip wrench's covariance (6, 6) [SI] from the parameters' (delta method)."""
    k = pb.k
    # tip wrench: f(L) = n(0) - q L, m(L) from the sensitivities; the clamp position moves
    # the whole rod and leaves the tip wrench as it is
    tj = sh.tip_wrench_jacobian()  # SI per SI unit of the shape's parameters
    G = np.zeros((6, k))
    G[:, 0:6] = tj[:, 0:6] * pb.units[0:6]
    if pb.fit_clamp:
        G[:, 9:11] = tj[:, 6:8] @ tilt.T
    return G @ cov_theta @ G.T


def _summarise(pb: _Problem, res, start: str, known: bool) -> ModelFit:
    """The fit's estimate and uncertainty at its optimum."""
    r, J, sh, tilt = pb.evaluate(res.x)
    n = len(pb.P)
    k = pb.k
    dof = pb.dof
    chi2 = float(r @ r)
    scale = 1.0 if known else chi2 / dof  # sigma^2 in units of the assumed sigma^2
    if pb.W is not None:
        # a given covariance (a reconstruction's) has its shape, correlated along the rod,
        # but not all of its scale (it holds the pixel noise, not the calibration's or the
        # curve's systematic errors): the residual says how much larger it is (the Birge
        # ratio chi^2 / dof), never smaller
        scale = max(1.0, chi2 / dof)
    covariance, cov_theta, condition = _covariances(pb, J, sh, tilt)
    covariance, cov_theta = covariance * scale, cov_theta * scale
    flags = []
    p_value = None
    if known and pb.W is None:
        p_value = _chi2_sf(chi2, dof)
        if p_value < CHI2_P_MIN:
            flags.append(f"residual inconsistent with the noise: chi-square {chi2:.4g} for "
                         f"{dof} degrees of freedom (p = {p_value:.2g} < {CHI2_P_MIN:g}); the "
                         f"model or the stated noise does not fit the points")
    if not condition < MAX_CONDITION:
        flags.append(f"rank-deficient fit: condition number {condition:.3g} above "
                     f"{MAX_CONDITION:.0e}")
    sigma = pb.sigma * (1.0 if known else math.sqrt(scale))
    units = pb.units
    return ModelFit(
        tip_force=sh.tip_force, tip_moment=sh.tip_moment, covariance=covariance,
        clamp_force=sh.clamp_force, clamp_moment=sh.clamp_moment,
        clamp_position=sh.clamp_position, clamp_direction=sh.clamp_direction,
        parameters=pb.names, parameter_covariance=cov_theta * np.outer(units, units),
        s=np.append(res.x[k:], 1.0) * pb.L, residuals=pb.raw.copy(),
        sigma=sigma,
        chi2=chi2 * (1.0 if known else 1.0 / scale), dof=dof, p_value=p_value,
        condition=condition, start=start, nfev=pb.nfev, flags=tuple(flags), shape=sh,
        used=getattr(pb, "used", np.arange(n)), covariance_scale=scale)


def _chi2_sf(x: float, dof: int) -> float:
    """P(chi-square with `dof` degrees of freedom > x): scipy.stats.chi2.sf's own function.

    `scipy.special.chdtrc` is what chi2.sf evaluates (the same value); without the
    distribution's argument handling it costs 8 us instead of 0.5 ms, 2 % of a model fit.
    Other arguments (dof <= 0, x < 0 or NaN) go through chi2.sf as they are.
    """
    if dof > 0 and x >= 0:
        return float(special.chdtrc(dof, x))
    return float(stats.chi2.sf(x, dof))
