"""The estimator's results: `TipWrench` (covariance, bootstrap, flags) and `SingularEstimate`."""

from __future__ import annotations

from dataclasses import dataclass, field
from functools import cached_property

import numpy as np

from rodload._bspline import noise_level
from rodload._correlated import correlated_noise, propagate
from rodload._estimate_checks import _checked, _spline_noise
from rodload._estimate_curvature import CHUNK, _solve_chunk, spline_fit, wrench_jacobian
from rodload._rod import REL_STD_KEYS, Rod
from rodload._rod_uncertainty import rod_wrench_covariance
from rodload._smoothed_points import looks_smoothed, smoothing_statistic_cached

Z95 = 1.959963984540054
"""Half-width of a two-sided 95 % interval of a normal variable, in standard deviations."""

BOOTSTRAP_REPLICATES = 256
"""Noisy shapes of the "bspline" covariance's parametric bootstrap (relative error of a
variance about sqrt(2 / 256) = 9 %) ..."""
BOOTSTRAP_POINTS = 512_000
"""... at most this many points in all (a replicate's cost grows with its points): fewer
replicates above 2,000 points, down to `BOOTSTRAP_MIN_REPLICATES` (a variance to about
sqrt(2 / 32) = 25 %) from 16,000 on."""
BOOTSTRAP_MIN_REPLICATES = 32
BOOTSTRAP_PASS_POINTS = 12_800
"""Most points of the replicates in one vectorised pass (256 shapes of 50 points): longer
shapes go through in fewer at a time, whose temporaries stay in the cache (one shape of
100,000 points a pass: the 32 replicates in 3.2 s instead of 7.1 s in passes of 256, on this
project's loaded 2-core machine; the same covariance to the rounding of the batched products)."""
BOOTSTRAP_SEED = 0
BOOTSTRAP_TRIM = 5.0
"""Replicates of the bootstrap further than this many robust standard deviations from the
median in a component are left out of its covariance (`TipWrench.covariance`)."""

def bootstrap_replicates(n_points: int) -> int:
    """Replicates of the "bspline" bootstrap for a shape of `n_points` points."""
    return int(np.clip(BOOTSTRAP_POINTS // max(n_points, 1), BOOTSTRAP_MIN_REPLICATES,
                       BOOTSTRAP_REPLICATES))


MAX_RELATIVE_STD = 0.25
"""An estimate is flagged unreliable when a force component's standard deviation exceeds this
fraction of the rod's characteristic force EI/L^2, or a moment component's exceeds it of the
characteristic moment EI/L (docs/estimator.md, "Uncertainty and the unreliable flag"). Set
where every noisy estimate of the singular study (20 um) is flagged and every unflagged one of
nearly straight rods holds the truth within 3 standard deviations (tests/test_uncertainty.py);
0.1 also meets that, but flags estimates of 1 % relative error on the paper's strongly bent
rods."""


@dataclass(frozen=True)
class _Problem:
    """What the propagation of point noise needs of one estimate (internal)."""

    points: np.ndarray  # (n, 3) the measured points [m]
    rod: Rod
    gravity: np.ndarray  # (3,)
    literal_frames: bool


@dataclass(frozen=True)
class TipWrench:
    """An estimate of the tip force and moment (truthy).

    Attributes
    ----------
    force : ndarray, shape (3,)
        Tip force f(l) in the points' frame [N].
    moment : ndarray, shape (3,)
        Tip moment m(l) about the tip point p(l), in the points' frame [N m].
    residual : float
        Root mean square residual of the moment balance equations [N m]; for "model", root
        mean square distance of the points from the fitted model [m].
    condition : float
        2-norm condition number of the system with its force columns divided by the rod
        length (see `WrenchSolution`); for "model", of the fit's dimensionless Jacobian
        (`ModelFit.condition`).
    residual_covariance : ndarray, shape (6, 6)
        sigma^2 (A^T A)^-1 from the residual of the system (5) [SI units squared]. Not a
        calibrated uncertainty: the rows of neighbouring windows share points, so their
        residuals are correlated; see `covariance`.
    curvature, torsion : ndarray, shape (m,)
        Curvature and torsion at the points used [1/m].
    moments : ndarray, shape (m, 3)
        Internal moments at the points used, as the method models them [N m]: EI kappa b for
        "kirchhoff", EI kappa b + GJ tau t for "paper" and "bspline", the fitted model's m(s)
        for "model".
    used : ndarray of int, shape (m,)
        Indices of the points that entered the system (the others were trimmed).
    method : str
    window : int or None
        Half-width k of the sliding window (None for "bspline").
    frames : str or None
        "literal" (the paper's robust frames) or "corrected" (None for "bspline").
    s_start : float
        Arc length from the clamp at which the points start [m]: 0 with the base there, the
        missing base's length otherwise (the tip wrench needs only the distal part, paper
        Eq. (4)); NaN if unknown (the clamp unknown and the shape shorter than the rod).
    at_tip : bool
        True: `force` and `moment` are the tip's. False (a partial shape, allowed): they are
        the internal force and moment at the last point (about it), which equal the tip's
        only if the tip is there.
    noise : float, ndarray of shape (n_points,), or None
        The point noise standard deviation per coordinate given to the estimate (`noise`, or
        `point_std` per point) [m]; None: estimated from the points when `covariance` is
        first read (`noise_level`).
    method_flags : tuple of str
        Reasons for doubt that the method itself found (none for the curvature methods: a
        fit's failed residual test would go here); part of `flags`.
    fit : ModelFit or None
        The fit behind a "model" estimate (clamp wrench, arc lengths, chi-square); None for
        the curvature methods.
    point_covariance : ndarray, shape (n_points, 3, n_points, 3) or None
        The points' full covariance given to the estimate [m^2] (errors correlated along the
        rod); None: independent noise of `point_noise`.

    Notes
    -----
    `covariance`, `std`, `interval95`, `flags` and `reliable` are computed when first read
    (a finite-difference Jacobian through the vectorised estimator: 3 n + 1 shapes in one
    batched call, or a bootstrap of 256 for "bspline"), so an estimate that is not asked for
    its uncertainty costs nothing more. A "model" estimate carries its covariance from the
    fit (delta method) and its chi-square test's verdict in `method_flags`.
    """

    force: np.ndarray
    moment: np.ndarray
    residual: float
    condition: float
    residual_covariance: np.ndarray
    curvature: np.ndarray
    torsion: np.ndarray
    moments: np.ndarray
    used: np.ndarray
    method: str
    window: int | None
    frames: str | None = None
    s_start: float = 0.0
    at_tip: bool = True
    noise: float | np.ndarray | None = None
    method_flags: tuple = ()
    _problem: _Problem | None = field(default=None, repr=False, compare=False)
    fit: object | None = None
    point_covariance: np.ndarray | None = field(default=None, repr=False, compare=False)

    def __bool__(self) -> bool:
        return True

    @property
    def wrench(self) -> np.ndarray:
        """(fx, fy, fz, mx, my, mz), shape (6,)."""
        return np.concatenate([self.force, self.moment])

    @cached_property
    def point_noise(self) -> np.ndarray:
        """Noise standard deviation per coordinate of each point, shape (n_points,) [m].

        The given `noise`, or `noise_level` of the points (median absolute sixth difference).
        """
        pb = self._need_problem()
        n = len(pb.points)
        if self.noise is None:
            return np.full(n, float(noise_level(pb.points)))
        return np.broadcast_to(np.asarray(self.noise, dtype=float), (n,)).copy()

    @cached_property
    def jacobian(self) -> np.ndarray:
        """Derivative of (force, moment) with respect to the points, shape (6, n_points, 3).

        Forward differences through the vectorised estimator (`wrench_jacobian`) [N/m, N].
        """
        pb = self._need_problem()
        return wrench_jacobian(pb.points, pb.rod, pb.gravity, self.method, self.window,
                               literal_frames=pb.literal_frames, s_start=self.s_start)

    @cached_property
    def covariance(self) -> np.ndarray:
        """Covariance of (force, moment), shape (6, 6): `noise_covariance` + `rod_covariance`.

        [N^2, N^2 m, N^2 m^2]
        """
        return self.noise_covariance + self.rod_covariance

    @cached_property
    def rod_covariance(self) -> np.ndarray:
        """Covariance of (force, moment) from the rod's stated uncertainty, shape (6, 6).

        The rod's relative standard deviations of E, G and the radius through the method
        itself (`rodload._rod_uncertainty`); zeros when the rod states none.
        """
        rod = self._need_problem().rod
        if not any(getattr(rod, key) for key in REL_STD_KEYS):
            return np.zeros((6, 6))
        return rod_wrench_covariance(rod, lambda other: wrench_with_rod(self, other))

    @cached_property
    def noise_covariance(self) -> np.ndarray:
        """Covariance of (force, moment) from the point noise, shape (6, 6).

        "kirchhoff", "paper": J diag(sigma_i^2) J^T (the delta method), with J the `jacobian`
        and sigma_i the `point_noise` of each coordinate of point i. "bspline": a parametric
        bootstrap (`bootstrap_replicates` shapes: the fitted spline at the points plus seeded
        noise of `point_noise`, each smoothed as the points were: lambda by generalised
        cross-validation, or by the unbiased risk for a given noise), because its smoothing
        weight, chosen per shape, varies with the noise in a way no linearisation follows
        (docs/estimator.md). [N^2, N^2 m, N^2 m^2]

        It holds for independent noise small against the window's scale (measured by coverage
        on seeded noise: tests/test_uncertainty.py, scenarios/coverage_noise.toml). The
        estimator's bias on exact points (discretisation, the method's model) is not in it,
        and correlated errors (a stereo reconstruction's) are not independent noise.
        """
        if self.method == "bspline":
            return self._bootstrap_covariance()
        if self.point_covariance is not None:  # J C J^T (rodload._correlated)
            return propagate(self.jacobian, self.point_covariance)
        J = self.jacobian.reshape(6, -1)
        Js = J * np.repeat(self.point_noise, 3)[None, :]
        return Js @ Js.T

    def _bootstrap_covariance(self) -> np.ndarray:
        pb = self._need_problem()
        sigma = self.point_noise
        fit = spline_fit(pb.points, None if self.noise is None else float(
            np.sqrt(np.mean(sigma**2))), pb.rod, self.s_start)
        rng = np.random.default_rng(BOOTSTRAP_SEED)
        n = bootstrap_replicates(len(fit))
        if self.point_covariance is None:
            shapes = fit + rng.normal(size=(n,) + fit.shape) * sigma[:, None]
        else:
            shapes = fit + correlated_noise(self.point_covariance, n, rng)
        P = shapes.transpose(2, 0, 1).copy()
        spline_noise = _spline_noise(self.method, [self.noise] * n)
        wrenches = []
        step = max(1, min(CHUNK, BOOTSTRAP_PASS_POINTS // len(fit)))
        for start in range(0, n, step):
            part = None if spline_noise is None else spline_noise[start:start + step]
            wrenches.append(_solve_chunk(_checked(P[:, start:start + step]), pb.rod,
                                         pb.gravity, self.method, None, False, part,
                                         self.s_start)[1].wrench)
        w = np.concatenate(wrenches)
        w = w[np.isfinite(w).all(axis=1)]  # a replicate may be rank-deficient
        if len(w) < n // 2:  # no spread to speak of: unknown
            return np.full((6, 6), np.nan)
        # Generalised cross-validation now and then all but interpolates a replicate (about
        # one in 256), whose wrench lies tens of standard deviations out and would dominate
        # the sample covariance; replicates beyond BOOTSTRAP_TRIM robust standard deviations
        # (1.4826 median absolute deviations) in a component are left out, which removes
        # about 6e-7 of a normal sample a component.
        centre = np.median(w, axis=0)
        scale = 1.4826 * np.median(np.abs(w - centre), axis=0)
        w = w[(np.abs(w - centre) <= BOOTSTRAP_TRIM * scale).all(axis=1)]
        return np.cov(w, rowvar=False)

    @property
    def std(self) -> np.ndarray:
        """Standard deviation of (fx, fy, fz, mx, my, mz), shape (6,) [N, N m]."""
        return np.sqrt(np.diagonal(self.covariance))

    @property
    def interval95(self) -> np.ndarray:
        """95 % interval of each component, shape (6, 2): (lower, upper) [N, N m].

        wrench -/+ 1.96 std (normal approximation, from `covariance`).
        """
        half = Z95 * self.std
        return np.stack([self.wrench - half, self.wrench + half], axis=-1)

    @cached_property
    def flags(self) -> tuple[str, ...]:
        """Why the estimate is unreliable, one sentence a reason; empty when reliable.

        A force component whose standard deviation exceeds `MAX_RELATIVE_STD` of EI/L^2, or a
        moment component whose standard deviation exceeds it of EI/L: an uncertainty of a
        quarter of the load that bends the rod by about a radian (a tip force EI/L^2 turns a
        cantilever's tip by 1/2 rad, a tip moment EI/L by 1 rad), whatever the load's own
        size, so that a small force or a pure moment is not flagged for being small; and every
        estimate whose covariance is not `calibrated` ("bspline").
        """
        rod = self._need_problem().rod
        out = list(self.method_flags)
        ei = rod.mean_bending_stiffness
        scales = np.array([ei / rod.length**2] * 3 + [ei / rod.length] * 3)
        # the shape's information: the point noise's part (the rod's own uncertainty scales
        # the whole wrench, whatever the shape says)
        rel = np.sqrt(np.diagonal(self.noise_covariance)) / scales
        if not self.calibrated:
            out.append(f"uncalibrated: the {self.method} method's covariance understates its "
                       f"errors (its smoothing's bias and its smoothing weight's variation)")
        smoothed = self.smoothed_points
        if smoothed is not None:
            ratio, rho, sigma = smoothed
            out.append(f"smoothed points: the rod model leaves residuals of {sigma:.2g} m, "
                       f"{ratio:.3g} times the noise the points' sixth differences show "
                       f"(residuals' lag-1 autocorrelation along the rod {rho:.2f}): the "
                       f"points' errors are smooth, not independent (smoothed points, or a "
                       f"shape the rod model does not hold for), and the interval is a lower "
                       f"bound (give the points' covariance or their noise)")
        for name, part, unit in (("force", slice(0, 3), "EI/L^2"), ("moment", slice(3, 6),
                                                                    "EI/L")):
            worst = float(np.max(rel[part]))
            if not np.isfinite(worst):
                out.append(f"uncertain {name}: standard deviation unknown (the propagation "
                           f"met rank-deficient systems)")
            elif worst > MAX_RELATIVE_STD:
                out.append(f"uncertain {name}: standard deviation {worst:.3g} {unit}, above "
                           f"{MAX_RELATIVE_STD:g} {unit}")
        return tuple(out)

    @cached_property
    def smoothed_points(self) -> tuple[float, float, float] | None:
        """(ratio, rho, sigma [m]) when the points look smoothed, else None.

        Only for an estimate whose noise was estimated from the points (no `noise`,
        `point_std` or `point_covariance`) of a whole shape: `rodload._correlated`'s
        `smoothing_statistic` (the rod model's residual against the sixth differences' noise
        level, and its correlation along the rod) and `looks_smoothed`.
        """
        pb = self._need_problem()
        if self.noise is not None or self.point_covariance is not None or not self.at_tip \
                or self.s_start > 0.01 * pb.rod.length:
            return None
        stat = smoothing_statistic_cached(pb.points, pb.rod, pb.gravity, self.wrench,
                                           self.fit if self.method == "model" else None)
        return stat if looks_smoothed(*stat, pb.rod.length) else None

    @property
    def calibrated(self) -> bool:
        """Whether `covariance` is calibrated for independent Gaussian point noise.

        True for "kirchhoff" and "paper" (the spread of seeded-noise estimates matches it,
        tests/test_uncertainty.py); False for "bspline", whose bootstrap covariance
        understates the spread of some components (by up to 1.64 times in variance over 150
        seeded estimates of each of two 3D shapes at 20 um, tests/test_uncertainty.py).
        Neither includes the method's bias on exact points.
        """
        return self.method != "bspline"

    @property
    def reliable(self) -> bool:
        """Whether no flag was raised (see `flags`)."""
        return not self.flags

    def _need_problem(self) -> _Problem:
        if self._problem is None:
            raise ValueError("TipWrench: this estimate carries no points to propagate the "
                             "noise from (it was not made by estimate_tip_wrench)")
        return self._problem


@dataclass(frozen=True)
class SingularEstimate:
    """No estimate: the configuration is singular (falsy).

    Attributes
    ----------
    reason : str
        Why, in words.
    deflection_ratio : float
        Largest distance of a point from the base-tip chord divided by the rod length.
    method : str
    window : int or None
    """

    reason: str
    deflection_ratio: float
    method: str = "kirchhoff"
    window: int | None = None

    def __bool__(self) -> bool:
        return False


def _frozen(cls, **fields):
    """An instance of the frozen dataclass `cls` with all its fields given.

    The same object as ``cls(**fields)``, without the generated __init__'s object.__setattr__
    per field (2 us a result, as much as the rest of a batched estimate's bookkeeping).
    """
    obj = object.__new__(cls)
    obj.__dict__.update(fields)
    return obj


def wrench_with_rod(estimate, rod: Rod) -> np.ndarray:
    """The same method on the same points as `estimate` (a TipWrench), with another rod.

    "model" is refitted from the estimate's wrench with the same noise (or covariance), the
    clamp held at the fitted pose (fitted or given); the curvature methods rerun on the
    same frames' settings. Returns shape (6,) [N, N m].
    """
    pb = estimate._need_problem()
    if estimate.method == "model":
        from rodload._model_fit import fit_rod_model

        fit = estimate.fit
        if estimate.point_covariance is not None:
            given = {"point_covariance": estimate.point_covariance}
        elif estimate.noise is None:
            given = {}
        elif np.ndim(estimate.noise) == 0:
            given = {"noise": estimate.noise}
        else:
            given = {"point_std": estimate.noise}
        return fit_rod_model(pb.points, rod, pb.gravity, clamp_position=fit.clamp_position,
                             clamp_direction=fit.clamp_direction, start=estimate.wrench,
                             **given).wrench
    P = pb.points.T[:, None, :].copy()
    return _solve_chunk(_checked(P), rod, pb.gravity, estimate.method, estimate.window,
                        pb.literal_frames, _spline_noise(estimate.method, [estimate.noise]),
                        estimate.s_start)[1].wrench[0]
