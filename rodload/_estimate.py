"""Tip force and moment of a rod from its sampled shape: the estimator a robot would run.

Methods (paper Section III and docs/estimator.md):

- ``"kirchhoff"`` (default): robust frames (`frames_from_centerline`) and the moment balance
  (4) projected onto the plane normal to the tangent, with the bending moment EI kappa b only.
  Exact for an isotropic rod, whose twisting moment is constant; that constant comes out as the
  axial part of the tip moment.
- ``"paper"``: robust frames and the full balance (5) with Eq. (11), m = EI kappa b + GJ tau t.
- ``"bspline"``: smoothing B-spline frames (`frames_from_bspline`) and Eq. (11).
- ``"model"``: the Kirchhoff rod model fitted to the points by least squares
  (`rodload.fit_rod_model`); no frames, no window, a chi-square test on the residual.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field
from functools import cached_property

import numpy as np
import numpy.typing as npt

from rodload._bspline import SPLINE_DEGREE, _smoothing_fit, frames_from_bspline, noise_level
from rodload._correlated import (
    checked_covariance,
    correlated_noise,
    propagate,
    std_from_covariance,
)
from rodload._errors import PartialShapeError
from rodload._frames import DEFAULT_WINDOW, _RawFrames, _robust_frames
from rodload._plausibility import clamp_pose, coverage_of_points
from rodload._rod import REL_STD_KEYS, Rod
from rodload._rod_uncertainty import rod_wrench_covariance
from rodload._selfweight import _selfweight_cf, _selfweight_mass_cf
from rodload._smoothed_points import looks_smoothed, smoothing_statistic_cached
from rodload._wrench import MAX_CONDITION, _kirchhoff_system_cf, _paper_system_cf, _solve_augmented

METHODS = ("kirchhoff", "paper", "bspline", "model")
CHUNK = 256  # shapes per vectorised pass (the temporaries stay within the cache)
MIN_DEFLECTION = 0.002
"""Largest deflection from the base-tip chord, relative to the length, below which a rod is
straight (singular, paper VI: 0.2 %)."""

MODEL_MIN_DEFLECTION = 1e-9
"""Deflection ratio below which the `model` method declines: points on a line to within
1e-9 of the length (exact points of an unbent rod) hold nothing of the force along the rod,
and whether the fit's condition number then lands below `MAX_CONDITION` turns on rounding.
Measured shapes (any noise, any bend) lie decades above it."""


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
        fit = _smoothing_fit(pb.points, None if self.noise is None else float(
            np.sqrt(np.mean(sigma**2))))[0][0]
        rng = np.random.default_rng(BOOTSTRAP_SEED)
        n = bootstrap_replicates(len(fit))
        if self.point_covariance is None:
            shapes = fit + rng.normal(size=(n,) + fit.shape) * sigma[:, None]
        else:
            shapes = fit + correlated_noise(self.point_covariance, n, rng)
        P = shapes.transpose(2, 0, 1).copy()
        spline_noise = _spline_noise(self.method, [self.noise] * n)
        wrenches = []
        for start in range(0, n, CHUNK):
            part = None if spline_noise is None else spline_noise[start:start + CHUNK]
            wrenches.append(_solve_chunk(_checked(P[:, start:start + CHUNK]), pb.rod,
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


@dataclass(frozen=True)
class _Checked:
    """Checked points of a batch, component-first, with what the checks computed (internal)."""

    P: np.ndarray  # (3, B, n) points [m]
    ds: np.ndarray  # (B, n - 1) chord lengths [m]
    rel: np.ndarray  # (3, B, n) points relative to the first one [m]
    rel2: np.ndarray  # (B, n) |rel|^2 [m^2]

    def chunk(self, start: int, stop: int) -> _Checked:
        """Shapes start:stop of the batch."""
        return _Checked(self.P[:, start:stop], self.ds[start:stop], self.rel[:, start:stop],
                        self.rel2[start:stop])


def _check_inputs(points, rod, gravity, method, window, min_deflection, check_points=True):
    """Validate and normalise the inputs; returns (checked points, g, k)."""
    if not isinstance(rod, Rod):
        raise ValueError(f"rod: expected a rodload.Rod, got {type(rod).__name__}")
    if method not in METHODS:
        raise ValueError(f"method: expected one of {list(METHODS)}, got {method!r}")
    if rod.naturally_curved:
        curvature = [list(sec.natural_curvature) for sec in rod.sections]
        raise ValueError(f"rod: the {method} method models a rod that is straight when "
                         f"unloaded, got natural_curvature = "
                         f"{curvature[0] if rod.uniform else curvature} 1/m")
    p = np.asarray(points, dtype=float)
    if p.ndim < 2 or p.shape[-1] != 3:
        raise ValueError(f"points: expected an array of shape (n_points, 3), got shape {p.shape}")
    if not np.isfinite(p).all():
        bad = np.argwhere(~np.isfinite(p))[0]
        raise ValueError(f"points: expected finite values, got non-finite values "
                         f"(first at index {tuple(int(i) for i in bad[:-1])})")
    g = np.asarray(gravity, dtype=float)
    if g.shape != (3,) or not np.isfinite(g).all():
        raise ValueError(f"gravity: expected 3 finite numbers, got {np.asarray(gravity)!r}")
    if not (np.isfinite(min_deflection) and 0 <= min_deflection < 1):
        raise ValueError(f"min_deflection: expected a number in [0, 1), got {min_deflection!r}")
    n = p.shape[-2]
    if n == 0:
        raise ValueError("points: expected points along the rod, got none (0 rows)")
    if method == "model":  # its window and frames are checked by the fit
        k = None
    elif method == "bspline":
        if window is not None:
            raise ValueError(f"window: the bspline method has no window, got {window!r}")
        k = None
        need = SPLINE_DEGREE + 2
        if n < need:
            raise ValueError(f"points: too few points for the bspline method: expected at least "
                             f"{need}, got {n}")
    else:
        k = DEFAULT_WINDOW if window is None else window
        if isinstance(k, bool) or not isinstance(k, int | np.integer) or k < 1:
            raise ValueError(f"window: expected a whole number >= 1, got {window!r}")
        k = int(k)
        if 2 * k + 1 > n:
            raise ValueError(f"window: a window of 2k+1 = {2 * k + 1} points is wider than the "
                             f"rod's {n} points")
        if n < 2 * k + 3:
            raise ValueError(f"points: too few points for the window: k = {k} needs at least "
                             f"2k+3 = {2 * k + 3} points (3 with a full window), got {n}")
    if not check_points:
        return None, g, k
    # Component-first (3, B, n) from here, as the kernels take them.
    c = _checked(p.reshape(-1, n, 3).transpose(2, 0, 1).copy())
    P, ds, rel2 = c.P, c.ds, c.rel2
    seg = P[..., 1:] - P[..., :-1]
    tiny = 1e-9 * max(float(np.sqrt(rel2.max())), 1e-300)
    if (ds <= tiny).any():
        i = np.argwhere(ds <= tiny)[0][-1]
        raise ValueError(f"points: expected distinct consecutive points, got repeated points at "
                         f"indices {i} and {i + 1}")
    turn = np.add.reduce(seg[..., 1:] * seg[..., :-1], axis=0)
    if (turn <= 0).any():
        i = np.argwhere(turn <= 0)[0][-1]
        raise ValueError(f"points: expected points ordered along the rod (clamp to tip), got "
                         f"points out of order: the path turns back by more than 90 degrees at "
                         f"index {i + 1}")
    return c, g, k


def _checked(P: np.ndarray) -> _Checked:
    """The `_Checked` of component-first points (3, B, n), without the checks."""
    seg = P[..., 1:] - P[..., :-1]
    ds = np.sqrt(np.add.reduce(seg * seg, axis=0))
    rel = P - P[..., :1]
    return _Checked(P, ds, rel, np.add.reduce(rel * rel, axis=0))


def _spline_noise(method: str, noise: list) -> np.ndarray | None:
    """The B-spline's smoothing noise of a chunk: None (estimated) unless every shape has one.

    A per-point noise enters as its root mean square (the discrepancy principle's sigma).
    """
    if method != "bspline" or any(sigma is None for sigma in noise):
        return None
    return np.array([np.sqrt(np.mean(np.square(sigma))) for sigma in noise])


def _noise_per_shape(noise, point_std, shape: tuple) -> list:
    """The `noise` / `point_std` arguments, checked, as one value per shape.

    `shape` is (n_shapes, n_points). `noise` is one standard deviation for every coordinate;
    `point_std` one a point (n_points,) or, for a batch, one a point of each shape
    (n_shapes, n_points). Each shape gets None (estimate it), a float or an (n_points,) array.
    """
    B, n = shape
    if noise is not None and point_std is not None:
        raise ValueError("noise, point_std: expected one of them (one sigma for all points, or "
                         "one a point), got both")
    if noise is not None:
        if isinstance(noise, bool) or not isinstance(noise, int | float | np.floating) or not (
                math.isfinite(noise) and noise >= 0):
            raise ValueError(f"noise: expected one standard deviation >= 0 [m], got {noise!r}")
        return [float(noise)] * B
    if point_std is None:
        return [None] * B
    a = np.asarray(point_std, dtype=float)
    allowed = [(n,)] + ([(B, n)] if B > 1 else [])
    if a.shape not in allowed:
        raise ValueError(f"point_std: expected a standard deviation per point [m] of shape "
                         f"{' or '.join(str(x) for x in allowed)}, got shape {a.shape}")
    if not (np.isfinite(a).all() and (a >= 0).all()):
        raise ValueError(f"point_std: expected finite values >= 0 [m], got {point_std!r}")
    return [a.copy()] * B if a.ndim == 1 else list(a.copy())


def wrench_jacobian(points: npt.ArrayLike, rod: Rod, gravity: npt.ArrayLike = (0, 0, -9.81),
                    method: str = "kirchhoff", window: int | None = None, *,
                    frames: str | None = None,
                    literal_frames: bool | None = None, step: float | None = None,
                    s_start: float = 0.0
                    ) -> np.ndarray:
    """Derivative of the estimated tip wrench with respect to the measured points.

    Forward differences through the vectorised estimator: the shape and the 3 n shapes with
    one coordinate moved by `step` go through one batched estimate.

    Parameters
    ----------
    points : array_like, shape (n_points, 3)
        Centreline, clamp to tip [m].
    rod, gravity, method, window, frames
        As in `estimate_tip_wrench`. For "bspline" the derivative also follows the choice of
        the smoothing weight by generalised cross-validation (`TipWrench.covariance` uses a
        bootstrap instead).
    literal_frames : bool, optional
        Overrides `frames` (internal use: the flag the estimate ran with).
    step : float, optional
        Finite-difference step [m]; default 1e-7 of the rod length (on the paper's rods the
        derivative agrees with central differences of ten times the step to about 1e-6
        relative: the truncation error, of order step / point spacing).
    s_start : float
        The rod's arc length at the first point [m] (a rod of sections: where the points sit
        on it); default 0, the clamp.

    Returns
    -------
    ndarray, shape (6, n_points, 3)
        d(fx, fy, fz, mx, my, mz) / d(point i, coordinate j) [N/m, N m/m].
    """
    p = np.asarray(points, dtype=float)
    if p.ndim != 2:
        raise ValueError(f"points: expected an array of shape (n_points, 3), got shape {p.shape}")
    _, g, k = _check_inputs(p, rod, gravity, method, window, 0.0)
    literal = _literal(method, frames) if literal_frames is None else literal_frames
    h = 1e-7 * rod.length if step is None else float(step)
    n = len(p)
    # forward differences: the shape itself, then the 3 n shapes with one coordinate moved
    moves = np.zeros((3 * n + 1, 3 * n))
    moves[1:] = h * np.eye(3 * n)
    P = (p + moves.reshape(-1, n, 3)).transpose(2, 0, 1).copy()
    wrenches = np.empty((3 * n + 1, 6))
    for start in range(0, 3 * n + 1, CHUNK):
        c = _checked(P[:, start:start + CHUNK])
        wrenches[start:start + CHUNK] = _solve_chunk(c, rod, g, method, k, literal,
                                                     s_start=s_start)[1].wrench
    return ((wrenches[1:] - wrenches[0]) / h).T.reshape(6, n, 3)


def _deflection_ratio(c: _Checked, length: float) -> np.ndarray:
    """Largest distance from the base-tip chord over the length, shape (B,)."""
    chord = c.rel[..., -1]  # (3, B)
    norm2 = np.add.reduce(chord * chord, axis=0)
    unit = chord / np.sqrt(np.where(norm2 > 0, norm2, 1.0))  # a tip back on the base: |rel|
    along = np.add.reduce(c.rel * unit[..., None], axis=0)
    off2 = (c.rel2 - along * along).max(axis=-1)  # Pythagoras: |rel|^2 - (rel . unit)^2
    return np.sqrt(np.maximum(off2, 0.0)) / length


def estimate_tip_wrenches(points: npt.ArrayLike, rod: Rod, gravity: npt.ArrayLike = (0, 0, -9.81),
                          method: str = "kirchhoff", window: int | None = None, *,
                          min_deflection: float = MIN_DEFLECTION, frames: str | None = None,
                          clamp_position=None, clamp_direction=None, allow_partial: bool = False,
                          fit_clamp: bool = False,
                          point_std: npt.ArrayLike | None = None, noise: float | None = None
                          ) -> list[TipWrench | SingularEstimate]:
    """Tip force and moment of a batch of rod shapes (vectorised).

    Parameters
    ----------
    points : array_like, shape (n_shapes, n_points, 3)
        Centrelines ordered from the clamp to the tip, in one frame [m].
    rod, gravity, method, window, min_deflection, frames
        As in `estimate_tip_wrench`.
    clamp_position, clamp_direction, allow_partial, fit_clamp
        As in `estimate_tip_wrench`, the same for every shape; an implausible shape raises
        for the whole batch, its index in the message.
    point_std : array_like, shape (n_points,) or (n_shapes, n_points), optional
        Each point's noise standard deviation per coordinate [m], the same for every shape or
        one row a shape.
    noise : float, optional
        One standard deviation for every coordinate of every shape [m]. With neither, each
        shape's is estimated from its points.

    Returns
    -------
    list of TipWrench or SingularEstimate
        One per shape; equal to a loop of `estimate_tip_wrench` calls (an empty list for no
        shapes).
    """
    p = np.asarray(points, dtype=float)
    if p.ndim != 3:
        raise ValueError(f"points: expected shape (n_shapes, n_points, 3), got shape {p.shape}")
    if len(p) == 0:
        _check_inputs(p, rod, gravity, method, window, min_deflection, check_points=False)
        return []
    checked, g, k = _check_inputs(p, rod, gravity, method, window, min_deflection)
    cover = coverage_of_points(checked.P.transpose(1, 2, 0), rod.length,
                               clamp_pose(clamp_position, clamp_direction), allow_partial)
    if method == "model":  # one fit a shape (rodload._model_fit)
        _model_needs_tip(cover, clamp_position, clamp_direction)
        std = None if point_std is None else np.asarray(point_std, dtype=float)
        if std is not None and std.ndim == 1:
            std = np.broadcast_to(std, p.shape[:2])
        return [_model_estimate(p[i], rod, g, window=window, frames=frames,
                               clamp_position=clamp_position, clamp_direction=clamp_direction,
                               fit_clamp=fit_clamp, point_std=None if std is None else std[i],
                               noise=noise, s_start=float(cover.s_start[i]))
                for i in range(len(p))]
    literal = _literal(method, frames)
    sigmas = _noise_per_shape(noise, point_std, p.shape[:2])
    out = []
    for start in range(0, len(p), CHUNK):
        out.extend(_estimate_chunk(checked.chunk(start, start + CHUNK), rod, g, method, k,
                                   min_deflection, literal, cover.s_start[start:start + CHUNK],
                                   cover.at_tip[start:start + CHUNK], sigmas[start:start + CHUNK]))
    return out


def estimate_tip_wrench(points: npt.ArrayLike, rod: Rod, gravity: npt.ArrayLike = (0, 0, -9.81),
                        method: str = "kirchhoff", window: int | None = None, *,
                        min_deflection: float = MIN_DEFLECTION, frames: str | None = None,
                        clamp_position=None, clamp_direction=None,
                        allow_partial: bool = False, fit_clamp: bool = False,
                        point_std: npt.ArrayLike | None = None,
                        noise: float | None = None,
                        point_covariance: npt.ArrayLike | None = None
                        ) -> TipWrench | SingularEstimate:
    """Tip force and moment of a rod from its sampled shape.

    Parameters
    ----------
    points : array_like, shape (n_points, 3)
        Centreline ordered from the clamp to the tip, in any right-handed frame [m].
    rod : Rod
        Rod geometry and material (EI, GJ, rho a).
    gravity : array_like, shape (3,)
        Acceleration of gravity in the points' frame [m/s^2].
    method : {"kirchhoff", "paper", "bspline", "model"}
        See the module docstring and docs/estimator.md.
    window : int, optional
        Half-width k of the sliding window (2k+1 points); `DEFAULT_WINDOW` if None. Not used by
        "bspline" (must be None).
    min_deflection : float
        Deflection ratio (largest distance from the base-tip chord over the rod length) below
        which the rod counts as straight and no estimate is made.
    frames : {"literal", "corrected"}, optional
        The robust frames of "paper" and "kirchhoff": "literal" as the paper writes them
        (Eq. (13) axes, Taubin curvature, Eq. (14) torsion), "corrected" with this project's
        corrections of the window's bias and an exact torsion (docs/estimator.md). None takes
        the method's own: "literal" for "paper" (the paper as written), "corrected" for
        "kirchhoff". Must be None for "bspline" and "model".
    clamp_position : array_like, shape (3,), "unknown" or None
        Clamp position in the points' frame [m]; None: the origin (docs/conventions.md);
        "unknown" (`rodload.CLAMP_UNKNOWN`): not known. With it the points are checked for
        order and completeness (docs/conventions.md, "Plausibility of points").
    clamp_direction : array_like, shape (3,), "unknown" or None
        Tangent of the rod at the clamp; None: +x (unknown if the position is); "unknown".
    allow_partial : bool
        Accept points that lack the tip (or may, the clamp unknown): the result's `at_tip`
        is then False and its wrench the internal wrench at the last point.
    fit_clamp : bool
        "model" only: fit the clamp's position and direction too, from the given ones.
    point_std : array_like, shape (n_points,), optional
        Each point's standard deviation per coordinate [m] (a points file's std) of its
        independent Gaussian noise, for `TipWrench.covariance`.
    noise : float, optional
        One standard deviation for every coordinate [m], instead. With neither, it is
        estimated from the points when the covariance is first read (`noise_level`). The
        "bspline" method also chooses its smoothing for it (for `point_std`, its root mean
        square; with neither, estimated per shape). "model" weights its fit and its
        chi-square test with them; with neither, it estimates the noise from its residual.
        A zero `point_std` is an exact point, allowed at the clamp only ("model" leaves it
        out of its fit: the clamp pose carries it).
    point_covariance : array_like, shape (n_points, 3, n_points, 3) or (3 n, 3 n), optional
        The points' full covariance [m^2] (errors correlated along the rod, as a
        reconstruction's: `CurveReconstruction.covariance`, a points file's covariance
        block), instead of `point_std` or `noise`. "kirchhoff", "paper": J C J^T;
        "bspline": its bootstrap draws correlated errors; "model": generalised least squares
        (docs/estimator.md, "Correlated point errors").

    Returns
    -------
    TipWrench or SingularEstimate
        The tip wrench (force, moment about p(l), in the points' frame) with its quality (its
        `covariance`, `interval95` and `flags` computed when first read), or a falsy
        `SingularEstimate` for a straight rod or a rank-deficient system.

    Raises
    ------
    ValueError
        On bad input: the message says what was expected and what came (non-finite values, too
        few points for the window, repeated points, points out of order, window wider than the
        rod, unknown method; points longer than the rod, e.g. in millimetres; points reversed,
        tip to clamp; points that do not fit the rod from its clamp).
    PartialShapeError
        The tip missing (the points end short of the rod's length from the clamp), or, the
        clamp unknown, a shape shorter than the rod; unless `allow_partial`.
    DidNotConverge
        "model" only: the fit did not converge from any start.

    References
    ----------
    Paper Eqs. (4), (5), (11)-(14); docs/references.md, "The limit of Eq. (11) in 3D".
    """
    p = np.asarray(points, dtype=float)
    if p.ndim != 2:
        raise ValueError(f"points: expected an array of shape (n_points, 3), got shape {p.shape}")
    checked, g, k = _check_inputs(p, rod, gravity, method, window, min_deflection)
    cover = coverage_of_points(checked.P.transpose(1, 2, 0), rod.length,
                               clamp_pose(clamp_position, clamp_direction), allow_partial)
    cov = None
    if point_covariance is not None:
        if noise is not None or point_std is not None:
            raise ValueError("point_covariance: expected it alone, without noise or point_std, "
                             "got both")
        cov = checked_covariance(point_covariance, len(p))
    if method == "model":  # a least-squares fit of the rod model (rodload._model_fit)
        _model_needs_tip(cover, clamp_position, clamp_direction)
        return _model_estimate(p, rod, g, window=window, frames=frames,
                               clamp_position=clamp_position, clamp_direction=clamp_direction,
                               fit_clamp=fit_clamp, point_std=point_std, noise=noise,
                               s_start=float(cover.s_start[0]), point_covariance=cov)
    out = _estimate_chunk(checked, rod, g, method, k, min_deflection,
                          _literal(method, frames), cover.s_start, cover.at_tip,
                          _noise_per_shape(noise, point_std if cov is None else
                                           std_from_covariance(cov), (1, len(p))))[0]
    if out and cov is not None:
        out.__dict__["point_covariance"] = cov  # a frozen result, built by `_frozen`
    return out


def _model_needs_tip(cover, clamp_position, clamp_direction) -> None:
    """The model fit anchors the rod at its clamp and its last point at s = L: it needs both."""
    if not np.all(cover.at_tip):
        raise PartialShapeError("the model method needs the points up to the tip (it fits the "
                                "rod from its clamp to s = L); the tip may be missing")
    for name, value in (("clamp_position", clamp_position), ("clamp_direction", clamp_direction)):
        if isinstance(value, str):
            raise ValueError(f"{name}: the model method needs the clamp's pose (give it, and "
                             f"fit_clamp=True to refine it), got {value!r}")


FRAMES = ("literal", "corrected")


def _literal(method: str, frames: str | None) -> bool:
    """Whether `method` runs on the paper's literal robust frames."""
    if frames is None:
        return method == "paper"
    if method == "bspline" or frames not in FRAMES:
        allowed = "None" if method == "bspline" else f"one of {list(FRAMES)} or None"
        raise ValueError(f"frames: expected {allowed} for the {method} method, got {frames!r}")
    return frames == "literal"


def _solve_chunk(c, rod, g, method, k, literal_frames, spline_noise=None, s_start=0.0):
    """The frames, moments and solved system of checked shapes (component-first inside).

    `spline_noise` (None or one sigma a shape, (B,) [m]) is the noise the B-spline's
    smoothing is chosen for (`frames_from_bspline`: the unbiased risk estimate); None chooses
    it by generalised cross-validation. `s_start` (scalar or (B,) [m]) is the rod's arc length
    at the first point: on a rod of sections the points' material arc length is s_start plus
    their own (`_section_terms`).

    Returns (deflection ratios (B,), WrenchSolution of the batch, curvature (B, m),
    torsion (B, m), internal moments (3, B, m), used point indices (m,)).
    """
    P = c.P
    ratio = _deflection_ratio(c, rod.length)
    if method == "bspline":
        frames = _bspline_frames(P.transpose(1, 2, 0), spline_noise)
        s, used = frames.s, frames.used
        t, nrm, b = (a.transpose(2, 0, 1) for a in (frames.tangent, frames.normal,
                                                    frames.binormal))
        kappa, tau = frames.curvature, frames.torsion
    else:
        if rod.uniform or len(rod.sections) == 1:
            raw = _robust_frames(P, k, bias_correction=not literal_frames, ds=c.ds)
        else:
            raw = _sectioned_frames(P, c.ds, k, not literal_frames, rod, s_start)
        s, used, t, nrm, b = raw.s, raw.used, raw.tangent, raw.normal, raw.binormal
        kappa, tau = raw.curvature, raw.torsion
    first, last = int(used[0]), int(used[-1]) + 1
    pu = P[..., first:last] if last - first == len(used) else P[..., used]
    if rod.uniform:
        q = (rod.mass_per_length * g).reshape(3, 1, 1)
        w = _selfweight_cf(P, s, q)[..., first:last]
        ei, gj = rod.bending_stiffness, rod.torsional_stiffness
    else:
        ei, gj, w = _section_terms(rod, g, P, s, used, s_start)
    bend = ei * kappa
    if method == "kirchhoff":
        moments = bend * b
        Ay = _kirchhoff_system_cf(pu, P[..., -1], nrm, b, bend, w)
    else:
        moments = bend * b + (gj * tau) * t  # Eq. (11)
        Ay = _paper_system_cf(pu, P[..., -1], moments, w)
    return ratio, _solve_augmented(Ay, rod.length), kappa, tau, moments, used


def _material_s(rod, s, s_start):
    """The points' material arc length s_start + s (their chords' sum), clipped to [0, L]."""
    start = np.broadcast_to(np.asarray(s_start, dtype=float), s.shape[:-1])
    return np.clip(start[..., None] + s, 0.0, rod.length)


def _sectioned_frames(P, ds, k, bias_correction, rod, s_start):
    """`_robust_frames` section by section on a rod of sections.

    The curvature jumps at a section boundary (EI kappa is continuous, kappa is not), so a
    window of points that holds a boundary fits a blend of the two sections' curvatures, and
    the bias correction's divided differences of kappa spread the jump further. Each section's
    points (by their material arc length s_start + s, that of the batch's first shape) are
    taken as a curve of their own: its windows and corrections never cross a boundary, and its
    first and last k points get no frame, like a whole rod's ends. A section of fewer than
    2 k + 1 points contributes none.

    Returns a `_RawFrames` with `s` the chords' sum over all points and `used` the points
    with a frame (indices into all points).
    """
    s = np.zeros(P.shape[1:])
    np.cumsum(ds, axis=-1, out=s[..., 1:])
    index = rod.section_index(_material_s(rod, s, s_start)[(0,) * (s.ndim - 1)])
    parts = []
    for j in range(len(rod.sections)):
        idx = np.flatnonzero(index == j)
        if len(idx) < 2 * k + 1:
            continue
        raw = _robust_frames(P[..., idx[0]:idx[-1] + 1], k, bias_correction=bias_correction,
                             ds=ds[..., idx[0]:idx[-1]])
        parts.append((idx[0] + raw.used, raw))
    if not parts:
        raise ValueError(f"points: no section of the rod holds the {2 * k + 1} points of a "
                         f"window (window {k}); give more points or a smaller window")
    used = np.concatenate([u for u, _ in parts])
    join = {name: np.concatenate([getattr(r, name) for _, r in parts], axis=-1)
            for name in ("tangent", "normal", "binormal", "curvature", "torsion")}
    return _RawFrames(s=s, used=used, **join)


def _section_terms(rod, g, P, s, used, s_start):
    """EI and GJ at the used points and the weight's moments w on a rod of sections.

    The points' material arc length is s_start + s (their chords' sum); EI(s), GJ(s) at each
    used point; w(s) of paper Eq. (4) with each chord's mass M(s_{i+1}) - M(s_i) exact
    (`Rod.mass_from_clamp`), at its chord's midpoint.

    Returns EI (B, m), GJ (B, m), w (3, B, m).
    """
    sm = _material_s(rod, s, s_start)
    su = sm[..., used]
    ei, gj = rod.bending_stiffness_at(su), rod.torsional_stiffness_at(su)
    mass = np.diff(rod.mass_from_clamp(sm), axis=-1)  # (B, n - 1) [kg]
    w = _selfweight_mass_cf(P, mass, g)[..., used]
    return ei, gj, w


def _bspline_frames(points: np.ndarray, noise: np.ndarray | None):
    """`frames_from_bspline` of shapes (B, n, 3), each smoothed for its own noise (B,) or None.

    The smoother takes one noise level a call: the shapes are grouped by theirs.
    """
    if noise is None:
        return frames_from_bspline(points)
    levels, group = np.unique(noise, return_inverse=True)
    if len(levels) == 1:
        return frames_from_bspline(points, float(levels[0]))
    parts = [frames_from_bspline(points[group == i], float(v)) for i, v in enumerate(levels)]
    whole = {}
    for name in ("s", "tangent", "normal", "binormal", "curvature", "torsion"):
        a = np.empty((len(points),) + getattr(parts[0], name).shape[1:])
        for i, part in enumerate(parts):
            a[group == i] = getattr(part, name)
        whole[name] = a
    return dataclasses.replace(parts[0], **whole)


def _estimate_chunk(c, rod, g, method, k, min_deflection, literal_frames, s_start, at_tip,
                    noise):
    """One vectorised pass over checked shapes, as results (one per shape)."""
    ratio, sol, kappa, tau, moments, used = _solve_chunk(
        c, rod, g, method, k, literal_frames, _spline_noise(method, noise), s_start)
    frames_name = None if method == "bspline" else "literal" if literal_frames else "corrected"
    out = []
    rows = zip(ratio.tolist(), sol.condition.tolist(), sol.residual.tolist(), sol.wrench[:, :3],
               sol.wrench[:, 3:], sol.covariance, kappa, tau, moments.transpose(1, 2, 0),
               c.P.transpose(1, 2, 0), noise, s_start.tolist(), at_tip.tolist(), strict=True)
    for r, cond, res, force, moment, cov, kap, ta, mom, pts, sigma, s0, tip in rows:
        if r < min_deflection:
            out.append(SingularEstimate(
                reason=f"straight rod: largest deflection from the base-tip chord is "
                       f"{100 * r:.3g} % of the length, below {100 * min_deflection:.3g} %",
                deflection_ratio=r, method=method, window=k))
        elif not cond < MAX_CONDITION:
            out.append(SingularEstimate(
                reason=f"rank-deficient system: condition number {cond:.3g} above "
                       f"{MAX_CONDITION:.0e}", deflection_ratio=r, method=method, window=k))
        else:
            out.append(_frozen(TipWrench, force=force, moment=moment, residual=res,
                               condition=cond, residual_covariance=cov, curvature=kap,
                               torsion=ta, moments=mom, used=used, method=method, window=k,
                               frames=frames_name, s_start=s0, at_tip=tip, noise=sigma,
                               _problem=_frozen(_Problem, points=pts, rod=rod, gravity=g,
                                                literal_frames=literal_frames)))
    return out


def _frozen(cls, **fields):
    """An instance of the frozen dataclass `cls` with all its fields given.

    The same object as ``cls(**fields)``, without the generated __init__'s object.__setattr__
    per field (2 us a result, as much as the rest of a batched estimate's bookkeeping).
    """
    obj = object.__new__(cls)
    obj.__dict__.update(fields)
    return obj


def _model_estimate(points: np.ndarray, rod: Rod, gravity: npt.ArrayLike, *, window=None,
                    frames=None, clamp_position=None, clamp_direction=None, fit_clamp=False,
                    point_std=None, noise=None, s_start=0.0, point_covariance=None):
    """`estimate_tip_wrench(..., method="model")`: the fit as a `TipWrench`.

    Points on a line (deflection ratio below `MODEL_MIN_DEFLECTION`) and a rank-deficient
    fit (condition above `MAX_CONDITION`) are a `SingularEstimate`; a fit
    that fails the chi-square test is a `TipWrench` with that reason in its `method_flags`
    (and so in `flags`, beside the uncertainty checks every estimate gets). `s_start` is the
    arc length the points start at, from the plausibility check. The fit starts from this
    module's `kirchhoff` estimate when it gives one (`rodload._model_fit` itself knows only
    the continuation from no load).
    """
    from rodload._model_fit import MAX_CONDITION as FIT_MAX_CONDITION
    from rodload._model_fit import fit_rod_model

    if window is not None or frames is not None:
        raise ValueError(f"window, frames: the model method has neither, got window={window!r}, "
                         f"frames={frames!r}")
    P = np.asarray(points, dtype=float)
    chord = P[-1] - P[0]
    unit = chord / max(float(np.linalg.norm(chord)), 1e-300)
    rel = P - P[0]
    off = np.linalg.norm(rel - np.outer(rel @ unit, unit), axis=1).max() / rod.length
    if off < MODEL_MIN_DEFLECTION:
        return SingularEstimate(
            reason=f"straight rod: largest deflection from the base-tip chord is "
                   f"{100 * off:.3g} % of the length, below {100 * MODEL_MIN_DEFLECTION:.0e} "
                   f"%: an unbent shape holds nothing of the force along the rod",
            deflection_ratio=float(off), method="model", window=None)
    start = None
    try:
        est = estimate_tip_wrench(points, rod, gravity, method="kirchhoff",
                                  clamp_position=clamp_position,
                                  clamp_direction=clamp_direction, allow_partial=True)
        if est:
            start = est.wrench
    except ValueError:  # too few points for its window, a shape it rejects: no start
        pass
    fit = fit_rod_model(points, rod, gravity, clamp_position=clamp_position,
                        clamp_direction=clamp_direction, fit_clamp=fit_clamp,
                        point_std=point_std, noise=noise, start=start,
                        point_covariance=point_covariance,
                        start_name="kirchhoff")
    if not fit.condition < FIT_MAX_CONDITION:
        return SingularEstimate(reason=f"rank-deficient fit: condition number "
                                       f"{fit.condition:.3g} above {FIT_MAX_CONDITION:.0e}",
                                deflection_ratio=float(off), method="model", window=None)
    sh = fit.shape
    sc = np.clip(fit.s, 0.0, rod.length)
    d, m, n = sh.tangents(sc), sh.moments(sc), sh.forces(sc)
    ei = rod.bending_stiffness_at(sc)[:, None]
    # Frenet curvature and torsion of the model: p' = d, p'' = m x d / EI(s),
    # p''' = ((n x d) x d + m x p'') / EI
    p2 = np.cross(m, d) / ei
    p3 = (np.cross(np.cross(n, d), d) + np.cross(m, p2)) / ei
    b = np.cross(d, p2)
    b2 = np.sum(b * b, axis=1)
    kappa = np.sqrt(b2)
    bent = b2 > (1e-12 / rod.length) ** 2
    torsion = np.where(bent, np.sum(b * p3, axis=1) / np.where(bent, b2, 1.0), 0.0)
    if point_covariance is not None:
        point_std = std_from_covariance(point_covariance)
    given = None if noise is None and point_std is None else (
        float(noise) if point_std is None else np.asarray(point_std, dtype=float))
    return _frozen(TipWrench, force=fit.tip_force, moment=fit.tip_moment,
                   residual=float(np.sqrt(np.mean(np.sum(fit.residuals**2, axis=1)))),
                   condition=fit.condition, noise_covariance=fit.covariance,
                   residual_covariance=fit.covariance, curvature=kappa,
                   torsion=torsion, moments=m, used=fit.used, method="model",
                   window=None, frames=None, s_start=float(s_start), at_tip=True,
                   noise=given, method_flags=tuple(fit.flags), fit=fit,
                   point_covariance=point_covariance,
                   _problem=_frozen(_Problem, points=P, rod=rod,
                                    gravity=np.asarray(gravity, dtype=float),
                                    literal_frames=False))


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
