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

from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from rodload._bspline import SPLINE_DEGREE, frames_from_bspline
from rodload._frames import DEFAULT_WINDOW, _robust_frames
from rodload._rod import Rod
from rodload._selfweight import _selfweight_cf
from rodload._wrench import MAX_CONDITION, _kirchhoff_system_cf, _paper_system_cf, _solve_augmented

METHODS = ("kirchhoff", "paper", "bspline", "model")
CHUNK = 128  # shapes per vectorised pass (keeps the temporaries in cache)
MIN_DEFLECTION = 0.002
"""Largest deflection from the base-tip chord, relative to the length, below which a rod is
straight (singular, paper VI: 0.2 %)."""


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
    covariance : ndarray, shape (6, 6)
        Covariance of (force, moment) from the residual [SI units squared].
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
    flags : tuple of str
        Why the estimate is unreliable, one sentence a reason; empty when it is not flagged.
    fit : ModelFit or None
        The fit behind a "model" estimate (clamp wrench, arc lengths, chi-square); None for
        the curvature methods.
    """

    force: np.ndarray
    moment: np.ndarray
    residual: float
    condition: float
    covariance: np.ndarray
    curvature: np.ndarray
    torsion: np.ndarray
    moments: np.ndarray
    used: np.ndarray
    method: str
    window: int | None
    frames: str | None = None
    flags: tuple = ()
    fit: object | None = None

    def __bool__(self) -> bool:
        return True

    @property
    def reliable(self) -> bool:
        """Whether no flag was raised (see `flags`)."""
        return not self.flags

    @property
    def wrench(self) -> np.ndarray:
        """(fx, fy, fz, mx, my, mz), shape (6,)."""
        return np.concatenate([self.force, self.moment])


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


def _check_inputs(points, rod, gravity, method, window, min_deflection):
    """Validate and normalise the inputs; returns (checked points, g, k)."""
    if not isinstance(rod, Rod):
        raise ValueError(f"rod: expected a rodload.Rod, got {type(rod).__name__}")
    if method not in METHODS:
        raise ValueError(f"method: expected one of {list(METHODS)}, got {method!r}")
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
    # Component-first (3, B, n) from here, as the kernels take them.
    P = p.reshape(-1, n, 3).transpose(2, 0, 1).copy()
    seg = P[..., 1:] - P[..., :-1]
    ds = np.sqrt(np.add.reduce(seg * seg, axis=0))
    rel = P - P[..., :1]
    rel2 = np.add.reduce(rel * rel, axis=0)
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
    return _Checked(P, ds, rel, rel2), g, k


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
                          clamp_position: npt.ArrayLike | None = None,
                          clamp_direction: npt.ArrayLike | None = None, fit_clamp: bool = False,
                          point_std: npt.ArrayLike | None = None, noise: float | None = None
                          ) -> list[TipWrench | SingularEstimate]:
    """Tip force and moment of a batch of rod shapes (vectorised).

    Parameters
    ----------
    points : array_like, shape (n_shapes, n_points, 3)
        Centrelines ordered from the clamp to the tip, in one frame [m].
    rod, gravity, method, window, min_deflection, frames
        As in `estimate_tip_wrench`.
    clamp_position, clamp_direction, fit_clamp, noise
        As in `estimate_tip_wrench` ("model" only), the same for every shape.
    point_std : array_like, shape (n_points,) or (n_shapes, n_points), optional
        As in `estimate_tip_wrench`, one row for all shapes or one a shape.

    Returns
    -------
    list of TipWrench or SingularEstimate
        One per shape; equal to a loop of `estimate_tip_wrench` calls.
    """
    p = np.asarray(points, dtype=float)
    if p.ndim != 3:
        raise ValueError(f"points: expected shape (n_shapes, n_points, 3), got shape {p.shape}")
    checked, g, k = _check_inputs(p, rod, gravity, method, window, min_deflection)
    if method == "model":  # one fit a shape (rodload._model_fit)
        from rodload._model_fit import model_estimate

        std = None if point_std is None else np.asarray(point_std, dtype=float)
        if std is not None and std.ndim == 1:
            std = np.broadcast_to(std, p.shape[:2])
        return [model_estimate(p[i], rod, g, window=window, frames=frames,
                               clamp_position=clamp_position, clamp_direction=clamp_direction,
                               fit_clamp=fit_clamp, point_std=None if std is None else std[i],
                               noise=noise) for i in range(len(p))]
    literal = _literal(method, frames)
    out = []
    for start in range(0, len(p), CHUNK):
        out.extend(_estimate_chunk(checked.chunk(start, start + CHUNK), rod, g, method, k,
                                   min_deflection, literal))
    return out


def estimate_tip_wrench(points: npt.ArrayLike, rod: Rod, gravity: npt.ArrayLike = (0, 0, -9.81),
                        method: str = "kirchhoff", window: int | None = None, *,
                        min_deflection: float = MIN_DEFLECTION, frames: str | None = None,
                        clamp_position: npt.ArrayLike | None = None,
                        clamp_direction: npt.ArrayLike | None = None, fit_clamp: bool = False,
                        point_std: npt.ArrayLike | None = None,
                        noise: float | None = None) -> TipWrench | SingularEstimate:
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
    clamp_position, clamp_direction : array_like, shape (3,), optional
        "model" only: the clamp point p(0) [m] and the rod's tangent there, in the points'
        frame; default the frame of docs/conventions.md (the origin, +x).
    fit_clamp : bool
        "model" only: fit the clamp's position and direction too, from the given ones.
    point_std : array_like, shape (n_points,), optional
        "model" only: each point's standard deviation per coordinate [m] (the points file's
        std); it weights the fit and its chi-square test.
    noise : float, optional
        "model" only: one known standard deviation per coordinate for all points [m]. With
        neither this nor `point_std`, the model estimates it from its residual.

    Returns
    -------
    TipWrench or SingularEstimate
        The tip wrench (force, moment about p(l), in the points' frame) with its quality, or a
        falsy `SingularEstimate` for a straight rod or a rank-deficient system. A "model"
        estimate whose residual fails its chi-square test carries `flags`.

    Raises
    ------
    ValueError
        On bad input: the message says what was expected and what came (non-finite values, too
        few points for the window, repeated points, points out of order, window wider than the
        rod, unknown method).
    DidNotConverge
        "model" only: the fit did not converge from any start.

    References
    ----------
    Paper Eqs. (4), (5), (11)-(14); REFERENCES.md, "A known limit of the paper's moment model".
    """
    p = np.asarray(points, dtype=float)
    if p.ndim != 2:
        raise ValueError(f"points: expected an array of shape (n_points, 3), got shape {p.shape}")
    checked, g, k = _check_inputs(p, rod, gravity, method, window, min_deflection)
    if method == "model":  # a least-squares fit of the rod model (rodload._model_fit)
        from rodload._model_fit import model_estimate

        return model_estimate(p, rod, g, window=window, frames=frames,
                              clamp_position=clamp_position, clamp_direction=clamp_direction,
                              fit_clamp=fit_clamp, point_std=point_std, noise=noise)
    return _estimate_chunk(checked, rod, g, method, k, min_deflection,
                           _literal(method, frames))[0]


FRAMES = ("literal", "corrected")


def _literal(method: str, frames: str | None) -> bool:
    """Whether `method` runs on the paper's literal robust frames."""
    if frames is None:
        return method == "paper"
    if method == "bspline" or frames not in FRAMES:
        allowed = "None" if method == "bspline" else f"one of {list(FRAMES)} or None"
        raise ValueError(f"frames: expected {allowed} for the {method} method, got {frames!r}")
    return frames == "literal"


def _estimate_chunk(c, rod, g, method, k, min_deflection, literal_frames):
    """One vectorised pass over checked shapes; component-first arrays (3, B, ...) inside."""
    P = c.P
    ratio = _deflection_ratio(c, rod.length)
    if method == "bspline":
        frames = frames_from_bspline(P.transpose(1, 2, 0))
        s, used = frames.s, frames.used
        t, nrm, b = (a.transpose(2, 0, 1) for a in (frames.tangent, frames.normal,
                                                    frames.binormal))
        kappa, tau = frames.curvature, frames.torsion
    else:
        raw = _robust_frames(P, k, bias_correction=not literal_frames, ds=c.ds)
        s, used, t, nrm, b = raw.s, raw.used, raw.tangent, raw.normal, raw.binormal
        kappa, tau = raw.curvature, raw.torsion
    q = (rod.mass_per_length * g).reshape(3, 1, 1)
    first, last = int(used[0]), int(used[-1]) + 1
    w = _selfweight_cf(P, s, q)[..., first:last]
    pu = P[..., first:last]
    bend = rod.bending_stiffness * kappa
    if method == "kirchhoff":
        moments = bend * b
        Ay = _kirchhoff_system_cf(pu, P[..., -1], nrm, b, bend, w)
    else:
        moments = bend * b + (rod.torsional_stiffness * tau) * t  # Eq. (11)
        Ay = _paper_system_cf(pu, P[..., -1], moments, w)
    sol = _solve_augmented(Ay, rod.length)
    frames_name = None if method == "bspline" else "literal" if literal_frames else "corrected"
    out = []
    rows = zip(ratio.tolist(), sol.condition.tolist(), sol.residual.tolist(), sol.wrench[:, :3],
               sol.wrench[:, 3:], sol.covariance, kappa, tau, moments.transpose(1, 2, 0),
               strict=True)
    for r, cond, res, force, moment, cov, kap, ta, mom in rows:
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
                               condition=cond, covariance=cov, curvature=kap, torsion=ta,
                               moments=mom, used=used, method=method, window=k,
                               frames=frames_name, flags=(), fit=None))
    return out


def _frozen(cls, **fields):
    """An instance of the frozen dataclass `cls` with all its fields given.

    The same object as ``cls(**fields)``, without the generated __init__'s object.__setattr__
    per field (2 us a result, as much as the rest of a batched estimate's bookkeeping).
    """
    obj = object.__new__(cls)
    obj.__dict__.update(fields)
    return obj
