"""The rod model fitted to every view's centreline samples: the tip wrench in one fit.

The bundle adjustment of a rod, in three parts: the least-squares problem (unknowns, the
views' weighted residuals and their analytic Jacobian, the clamp prior:
`rodload.vision._image_fit_problem`), the solve (here), and the result with its covariance
(pixel noise, its correlation along the rod, the calibration's:
`rodload.vision._image_fit_result`). The given clamp pose enters as a prior of a stated
tolerance (a laboratory knows its clamp to about 0.5 mm and 1 degree), or is held fixed.
`scipy.optimize.least_squares` minimises the sum: a plain Levenberg-Marquardt pass over the
wrench alone, then trust-region-reflective passes with the soft-L1 loss over every unknown:
the first with the views weighed alike, the others with each view's noise and correlation
measured at its optimum and held (two-step weighted least squares, `_held_weights`). The
problem's and the result's names are importable from here too.

References
----------
Triggs, McLauchlan, Hartley and Fitzgibbon, Bundle adjustment - a modern synthesis (2000);
paper Eq. (4) (the balance the forward model integrates); Kay, Fundamentals of Statistical
Signal Processing I (1993), ch. 3 (the Cramer-Rao bound, `image_wrench_bound`).
"""

from __future__ import annotations

import math

import numpy as np
import numpy.typing as npt

from rodload._errors import DidNotConverge
from rodload._rod import Rod
from rodload.vision._cameras import CameraSet
from rodload.vision._centreline import Centreline2D
from rodload.vision._image_fit_problem import (  # noqa: F401
    LOSS_SIGMAS,
    _ImageProblem,
    _soft_l1_rows,
    bounded_ends,
)
from rodload.vision._image_fit_result import (  # noqa: F401
    ImageFit,
    ImageFitState,
    _calibration_sensitivity,
    _summarise,
    _tip_jacobian,
    _view_noise,
)
from rodload.vision._sample_correlation import variance_inflation  # noqa: F401

CLAMP_POSITION_STD = 0.5e-3
"""[m] default standard deviation of the given clamp position per coordinate (the prior)."""
CLAMP_ANGLE_STD = math.radians(1.0)
"""[rad] default standard deviation of the given clamp direction per tilt axis (the prior)."""
MAX_ROBUST_PASSES = 8
"""Robust passes of the fit at most, each from the last's optimum: the first with the views
weighed alike, the others at the weights measured after it (`_held_weights`)."""
PASS_MOVE = 0.1
"""A robust pass that moves every unknown by less than this many standard deviations ends
the fit."""


def fit_rod_to_centrelines(cameras: CameraSet, lines: list[Centreline2D], rod: Rod, *,
                           start: ImageFitState, gravity: npt.ArrayLike = (0, 0, -9.81),
                           clamp_position: npt.ArrayLike = (0, 0, 0),
                           clamp_direction: npt.ArrayLike = (1, 0, 0),
                           fix_clamp: bool = False,
                           clamp_std: tuple[float, float] = (CLAMP_POSITION_STD,
                                                             CLAMP_ANGLE_STD),
                           extensible: bool = True, n_points: int = 50) -> ImageFit:
    """Fit the rod model to the views' centreline samples (module docstring).

    Parameters
    ----------
    cameras : CameraSet
    lines : list of Centreline2D
        One per camera, in `cameras`' order (`centreline_from_image`).
    rod : Rod
    start : ImageFitState
        Where the fit starts (the two-stage estimate, or the previous frame's fit); its
        `sigma` are the views' first weights [px].
    gravity : array_like, shape (3,)
        [m/s^2], world frame.
    clamp_position, clamp_direction : array_like, shape (3,)
        The given clamp pose (world frame [m]; unit tangent): the prior's centre, or the
        pose itself with ``fix_clamp``.
    fix_clamp : bool
        Hold the clamp pose at the given one.
    clamp_std : (float, float)
        The prior's standard deviations: position per coordinate [m], direction per tilt
        axis [rad].
    extensible : bool
        The extensible, shearable rod (as `fit_rod_model`).
    n_points : int
        Points of `ImageFit.points`.

    Returns
    -------
    ImageFit

    Raises
    ------
    DidNotConverge
        When the fit stops without converging or ends beyond the load bound.
    """
    g = np.asarray(gravity, dtype=float)
    p_ref = np.asarray(clamp_position, dtype=float)
    d_ref = np.asarray(clamp_direction, dtype=float)
    d_ref = d_ref / np.linalg.norm(d_ref)
    sigma0 = np.array([start.sigma.get(c.name, 0.1) for c in cameras], dtype=float)
    # the first stage weighs every view alike (the start's median noise): its optimum
    # measures each view's noise and correlation, which are then held (`_held_weights`);
    # a fit's own state brings the weights it held
    held = bool(start.measured)
    pb = _ImageProblem(cameras, lines, rod, g, p_ref, d_ref, fix_clamp=fix_clamp,
                       prior=tuple(clamp_std), extensible=extensible,
                       sigma=sigma0 if held else np.full(len(sigma0), float(np.median(sigma0))))
    x = pb.pack(start.clamp_force, start.clamp_moment, start.clamp_position,
                start.clamp_direction)
    pb.set_tip_offsets(x)
    # the start pass: Levenberg-Marquardt over the wrench alone, the clamp held at the
    # start's pose (the rod's slide along itself is weakly fixed and the pose would wander
    # with the wrench), robust or, where that leaves the rod, plain (`_start_pass`); then
    # the robust passes over every unknown, the first with the views weighed alike, the
    # others with each view's weight measured after it and held
    passes = [("lm", True)] + [("trf", False)] * MAX_ROBUST_PASSES
    result = None
    for method, hold in passes:
        robust = method == "trf"
        x_before = x
        try:
            result = (pb.fit(x, hold_clamp=hold, method=method) if robust
                      else _start_pass(pb, x))
        except ValueError as exc:  # the forward model failed at a trial point
            raise DidNotConverge(f"image fit: {exc}") from exc
        if result.status <= 0 or pb.beyond_bound(result.x):
            raise DidNotConverge(f"image fit did not converge after {pb.nfev} evaluations "
                                 f"({result.message})")
        x = result.x
        if not robust:
            continue
        if not held:
            _, _, _, geometry = pb.evaluate(x, jacobian=False)
            pb.sigma = _held_weights(pb, geometry)
            held = True
            continue
        # done when a pass at the held weights moved no unknown by more than PASS_MOVE of
        # its standard deviation (a trust-region pass can stop early in the valley of the
        # rod's slide along itself; the next starts from where it stopped)
        moved = np.abs(x - x_before) / np.sqrt(np.maximum(np.diagonal(
            np.linalg.pinv(result.jac.T @ result.jac, hermitian=True)), 1e-300))
        if moved.max() < PASS_MOVE:
            settled = True
            break
    else:
        settled = False
    solve_flags = () if settled else (
        f"the image fit did not settle: its last robust pass (of {MAX_ROBUST_PASSES}) still "
        f"moved an unknown by {PASS_MOVE} of its standard deviation or more",)
    return _summarise(pb, x, result, n_points, solve_flags)


def _held_weights(pb: _ImageProblem, geometry: list[dict]) -> np.ndarray:
    """Each view's effective noise [px] (n_views,) at the first stage's optimum, to be held.

    The noise (robust scale of the residuals) times the square root of the variance
    inflation (their correlation along the rod), measured once, at the optimum of the
    views weighed alike, and held through the later passes: two-step feasible weighted
    least squares. Re-measured after every pass (iterated to a joint fixed point of the
    wrench and the weights) a view's misfit of the model, smooth along the rod, enters its
    measured correlation as if it were noise; its weight falls, the fit lets it misfit
    further, and the fixed point runs off (on random rigs a view's inflation grew from 1.4
    to 39 and from 19 to 37 over the passes, one view abandoned at 10 px of sigma). Any
    held weights leave the fit consistent; these are near the inverse noise variances
    where the model fits, and the covariance takes the noise measured at the final optimum
    against them (`_image_fit_result._summarise`).
    """
    noise, inflation, _ = _view_noise(pb, geometry)
    sigma = noise * np.sqrt(inflation)
    if not np.all(np.isfinite(sigma) & (sigma > 0)):
        raise DidNotConverge("image fit: a view has no residuals to estimate its noise "
                             "from (the model curve lies off the rod in it)")
    return sigma


def _start_pass(pb: _ImageProblem, x: np.ndarray):
    """The start pass from x: Levenberg-Marquardt over the wrench, the pose held.

    Under the robust loss (a textured backdrop's few dozen weak ridges, tens of pixels off
    a start a pixel or two off, pull plain squares 20 to 40 px off the rod). From a start
    far off along much of the rod that loss is an L1 fit in which the stretches far off
    count as outliers, and it settles on a curve that fits part of the rod and leaves the
    rest (Fig. 6's 3d-4 through one calibration: a start 45 px off, the robust pass's curve
    off the rod in both views, 2 to 3 px median misfit at 0.05 px of noise). So where the
    robust pass leaves the bulk of the samples beyond the loss's scale (`_start_scale`
    above LOSS_SIGMAS noise standard deviations), plain squares run from the same start
    too, and the robust loss (the fit's own objective) picks the better of the two.
    `scipy.optimize.least_squares`'s result.
    """
    result = pb.fit(x, hold_clamp=True, method="lm")
    if result.status > 0 and not pb.beyond_bound(result.x) and (
            _start_scale(pb, result.x) <= LOSS_SIGMAS * float(np.max(pb.sigma))):
        return result
    plain = pb.fit(x, hold_clamp=True, method="lm", robust=False)
    if plain.status <= 0 or pb.beyond_bound(plain.x):
        return result
    if result.status <= 0 or pb.beyond_bound(result.x) or (
            _robust_cost(pb, plain.x) < _robust_cost(pb, result.x)):
        return plain
    return result


def _robust_cost(pb: _ImageProblem, x: np.ndarray) -> float:
    """The fit's objective at x (the robust loss's sum over every row, at pb.sigma)."""
    r = pb.evaluate(x, jacobian=False)[0]
    return float(np.sum(_soft_l1_rows(r, pb.robust_rows())[0] ** 2))


def _start_scale(pb: _ImageProblem, x: np.ndarray) -> float:
    """The pooled robust scale of every view's sample residuals at x [px] (1.4826 MAD)."""
    _, _, _, geometry = pb.evaluate(x, jacobian=False)
    if geometry is None:
        return float("inf")
    r = np.concatenate([g["r_n"][g["r_n"] != 0] for g in geometry])
    return 1.4826 * float(np.median(np.abs(r))) if len(r) else float("inf")
