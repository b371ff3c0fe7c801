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

import numpy as np
import numpy.typing as npt

from rodload._correlated import checked_covariance, std_from_covariance
from rodload._estimate_checks import (  # noqa: F401 (METHODS, FRAMES: rodload's names)
    FRAMES,
    METHODS,
    _check_inputs,
    _literal,
    _noise_per_shape,
    _spline_noise,
)
from rodload._estimate_curvature import CHUNK, _solve_chunk, wrench_jacobian  # noqa: F401
from rodload._estimate_model import (  # noqa: F401 (MODEL_MIN_DEFLECTION: the tests')
    MODEL_MIN_DEFLECTION,
    _model_estimate,
    _model_needs_tip,
)
from rodload._plausibility import clamp_pose, coverage_of_points
from rodload._rod import Rod
from rodload._tip_wrench import (  # noqa: F401 (the results and their constants, re-exported)
    MAX_RELATIVE_STD,
    Z95,
    SingularEstimate,
    TipWrench,
    _frozen,
    _Problem,
    bootstrap_replicates,
)
from rodload._wrench import MAX_CONDITION

MIN_DEFLECTION = 0.002
"""Largest deflection from the base-tip chord, relative to the length, below which a rod is
straight (singular, paper VI: 0.2 %)."""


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
                               noise=noise, s_start=float(cover.s_start[i]),
                               start=lambda q=p[i]: _kirchhoff_start(q, rod, g, clamp_position,
                                                                     clamp_direction))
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
                               s_start=float(cover.s_start[0]), point_covariance=cov,
                               start=lambda: _kirchhoff_start(p, rod, g, clamp_position,
                                                              clamp_direction))
    out = _estimate_chunk(checked, rod, g, method, k, min_deflection,
                          _literal(method, frames), cover.s_start, cover.at_tip,
                          _noise_per_shape(noise, point_std if cov is None else
                                           std_from_covariance(cov), (1, len(p))))[0]
    if out and cov is not None:
        out.__dict__["point_covariance"] = cov  # a frozen result, built by `_frozen`
    return out


def _kirchhoff_start(points, rod, g, clamp_position, clamp_direction):
    """The `kirchhoff` estimate's wrench (6,) as the model fit's start, or None without one."""
    try:
        est = estimate_tip_wrench(points, rod, g, method="kirchhoff",
                                  clamp_position=clamp_position,
                                  clamp_direction=clamp_direction, allow_partial=True)
    except ValueError:  # too few points for its window, a shape it rejects: no start
        return None
    return est.wrench if est else None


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
