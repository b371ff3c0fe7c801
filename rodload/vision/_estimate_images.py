"""The tip wrench from one image per camera: the rod model fitted to the images.

`estimate_from_images` runs, in order: the views' centreline samples
(`centreline_from_image`); the image fit (`fit_rod_to_centrelines`) from a start: the
previous frame's fit (`initial`), else the curve grown from the clamp and its quick first fit,
else the whole curve reconstruction (`curve_from_centrelines`), each start's wrench from the
two-stage `model` on its points (or `kirchhoff` where that fails), the next start tried only
where a fit failed, is incomplete or flagged; the result as a `TipWrench` of method "image"
whose `fit` is the `ImageFit`.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import numpy.typing as npt

from rodload._errors import DidNotConverge, PartialShapeError
from rodload._estimate import TipWrench, _frozen, _Problem, estimate_tip_wrench
from rodload._inputs import unit_vector3, vector3
from rodload._model_fit import _clamp_wrench_from_tip
from rodload._rod import REL_STD_KEYS, Rod
from rodload._rod_uncertainty import rod_wrench_covariance
from rodload.vision._cameras import CameraSet
from rodload.vision._centreline import centreline_from_image
from rodload.vision._curve import (
    GROW_TURN_DEG,
    CurveState,
    fit_curve,
    grow_curve,
    state_from_polyline,
)
from rodload.vision._image_fit import (
    CLAMP_ANGLE_STD,
    CLAMP_POSITION_STD,
    ImageFit,
    ImageFitState,
    fit_rod_to_centrelines,
)
from rodload.vision._multiview import (
    CalibrationMismatch,
    check_clamp_in_views,
    checked_views,
    curve_from_centrelines,
    not_seen_whole,
)

METHOD = "image"


def _start_from_points(points, rod, g, p0, d0, sigma) -> ImageFitState:
    """The image fit's start from a curve's points: the two-stage `model`, or `kirchhoff`."""
    est = None
    for method in ("model", "kirchhoff"):
        try:
            est = estimate_tip_wrench(points, rod, g, method=method, clamp_position=p0,
                                      clamp_direction=d0, allow_partial=True)
        except (ValueError, DidNotConverge):
            est = None
        if est:
            break
    if not est:
        raise DidNotConverge("image fit: no start (the two-stage model and kirchhoff "
                             "estimates on the reconstructed curve both declined)")
    n0, m0 = _clamp_wrench_from_tip(points, rod, g, p0, est.force, est.moment)
    return ImageFitState(n0, m0, p0, d0, sigma)


def _quick_start(lines, cameras, rod, g, p0, d0, n_points) -> ImageFitState:
    """A start from the curve grown from the clamp and its quick first fit (no checks).

    The curve reconstruction's first two steps (`grow_curve`, the coarse `fit_curve`); the
    image fit's own checks then say whether the rod was seen whole.
    """
    poly = grow_curve(cameras, lines, p0, d0, rod.length, cone=np.radians(40.0),
                      turn_deg=GROW_TURN_DEG)
    if len(poly) < 3:
        raise PartialShapeError("no curve could be grown from the clamp along the rod in "
                                "the views (the clamp is not on the rod in the images)")
    start = state_from_polyline(poly, 8)
    start.coefficients[0] = d0
    start = CurveState(start.coefficients, p0, rod.length)
    state, model, result, views = fit_curve(cameras, lines, start, fix_start=True,
                                            fix_direction=True, fix_length=True, coarse=True)
    nodes = model.nodes(result.x, jacobian=False)[0]
    s_nodes = np.linspace(0.0, rod.length, len(nodes))
    s = np.linspace(0.0, rod.length, n_points)
    points = np.column_stack([np.interp(s, s_nodes, nodes[:, a]) for a in range(3)])
    sigma = {}
    for cam, view in zip(cameras, views, strict=True):
        r = view.geometry(nodes)["r_n"]
        r = r[r != 0]
        sigma[cam.name] = max(1.4826 * float(np.median(np.abs(r))), 0.02) if len(r) else 0.1
    return _start_from_points(points, rod, g, p0, d0, sigma)


def _two_stage_start(lines, cameras, rod, g, p0, d0, n_points) -> ImageFitState:
    """The start from the whole curve reconstruction (`curve_from_centrelines`)."""
    rec = curve_from_centrelines(lines, cameras, length=rod.length, clamp_position=p0,
                                 clamp_direction=d0, n_points=n_points)
    if not rec.complete:
        raise PartialShapeError("the rod is not seen whole in the views: "
                                + "; ".join(rec.missing))
    sigma = {name: max(float(v), 0.02) for name, v in rec.view_rms.items()}
    return _start_from_points(rec.points, rod, g, p0, d0, sigma)


def estimate_from_images(images, cameras: CameraSet, rod: Rod,
                         gravity: npt.ArrayLike = (0, 0, -9.81), *,
                         clamp_position: npt.ArrayLike = (0.0, 0.0, 0.0),
                         clamp_direction: npt.ArrayLike = (1.0, 0.0, 0.0),
                         fix_clamp: bool = False,
                         clamp_position_std: float = CLAMP_POSITION_STD,
                         clamp_angle_std: float = CLAMP_ANGLE_STD,
                         masks=None, initial: ImageFit | ImageFitState | None = None,
                         extensible: bool = True, n_points: int = 50) -> TipWrench:
    """The tip wrench from one image per camera by the rod model fitted to all of them.

    Parameters
    ----------
    images : sequence of array_like, shape (height, width)
        One 8-bit grey image or binary silhouette per camera, in `cameras`' order.
    cameras : CameraSet
        The calibrated cameras (`load_calibration`); a calibration covariance
        (`CameraSet.covariance`) enters the wrench's covariance.
    rod : Rod
    gravity : array_like, shape (3,)
        [m/s^2] in the calibration's world frame.
    clamp_position : array_like, shape (3,)
        The clamp p(0) in the world frame [m] (default the origin, docs/conventions.md).
    clamp_direction : array_like, shape (3,)
        The rod's tangent at the clamp (default +x).
    fix_clamp : bool
        Hold the clamp at the given pose; by default it is fitted with the given pose as a
        prior of `clamp_position_std` [m] per coordinate and `clamp_angle_std` [rad] per
        tilt axis.
    masks : sequence of (array_like of bool or None), optional
        Per view, the region where the rod may be.
    initial : ImageFit or ImageFitState, optional
        The previous frame's fit: the start, instead of the two-stage chain.
    extensible : bool
        The extensible, shearable rod model (the default, as the `model` method).
    n_points : int
        Points of the fitted shape (`TipWrench.fit.points`).

    Returns
    -------
    TipWrench
        Of method "image"; `fit` is the `ImageFit` (points, per-view residuals, the clamp
        pose found, the covariance's parts); `flags` has the fit's doubts and the
        uncertainty checks of every estimate.

    Raises
    ------
    ValueError
        Bad input (the message says what was expected and what came).
    PartialShapeError
        The rod is not seen whole (from the start's reconstruction).
    DidNotConverge
        The fit did not converge.
    """
    if not isinstance(rod, Rod):
        raise ValueError(f"rod: expected a rodload.Rod, got {type(rod).__name__}")
    images, masks = checked_views(images, cameras, masks)
    g = vector3(gravity, "gravity")
    p0 = vector3(clamp_position, "clamp_position")
    d0 = unit_vector3(clamp_direction, "clamp_direction")
    for name, value in (("clamp_position_std", clamp_position_std),
                        ("clamp_angle_std", clamp_angle_std)):
        if not (np.isscalar(value) and np.isfinite(value) and value > 0):
            raise ValueError(f"{name}: expected a standard deviation > 0, got {value!r}")
    lines = [centreline_from_image(image, mask, view=cam.name)
             for cam, image, mask in zip(cameras, images, masks, strict=True)]
    # the rod nowhere near where the calibration puts the clamp: refused before the fit
    said, every = check_clamp_in_views(cameras, lines, p0)
    if isinstance(initial, ImageFit):
        initial = initial.state
    if initial is not None and not isinstance(initial, ImageFitState):
        raise ValueError(f"initial: expected an ImageFit or ImageFitState, got "
                         f"{type(initial).__name__}")
    kwargs = {"gravity": g, "clamp_position": p0, "clamp_direction": d0,
              "fix_clamp": fix_clamp, "clamp_std": (clamp_position_std, clamp_angle_std),
              "extensible": extensible, "n_points": n_points}
    # the starts in turn, the next only where the last fit failed, is incomplete or
    # flagged: the previous frame's fit, the quick curve, the whole curve reconstruction
    starts = ([("previous frame", lambda: initial)] if initial is not None else []) + [
        ("quick curve", lambda: _quick_start(lines, cameras, rod, g, p0, d0, n_points)),
        ("curve reconstruction", lambda: _two_stage_start(lines, cameras, rod, g, p0, d0,
                                                          n_points))]
    best, errors = None, []
    for name, make in starts:
        try:
            fit = fit_rod_to_centrelines(cameras, lines, rod, start=make(), **kwargs)
        except (PartialShapeError, DidNotConverge, CalibrationMismatch) as exc:
            errors.append((name, exc))
            continue
        if best is None or (fit.complete, not fit.flags) > (best.complete, not best.flags):
            best = fit
        if best.complete and not best.flags:
            break
    if best is None:
        kind = type(errors[-1][1])
        raise kind("; ".join(f"from the {name}: {exc}" for name, exc in errors))
    if not best.complete:
        raise not_seen_whole("the rod is not seen whole in the views: "
                             + "; ".join(best.missing), said, every)
    if said:
        best = dataclasses.replace(best, flags=(said, *best.flags))
    rod_covariance = np.zeros((6, 6))
    if any(getattr(rod, key) for key in REL_STD_KEYS):
        # the rod's stated uncertainty: the same fit with E, G, r scaled, from this optimum
        rod_covariance = rod_wrench_covariance(rod, lambda other: fit_rod_to_centrelines(
            cameras, lines, other, start=best.state, **kwargs).wrench)
    return tip_wrench_from_fit(best, rod, g, rod_covariance)


def tip_wrench_from_fit(fit: ImageFit, rod: Rod, gravity: np.ndarray,
                        rod_covariance: np.ndarray | None = None) -> TipWrench:
    """The `TipWrench` (method "image") of an image fit.

    Its `noise_covariance` is the fit's (pixels and calibration), `rod_covariance` the rod's
    stated uncertainty's (zeros by default); no smoothed-points test (no points were given).
    """
    sh = fit.shape
    m = sh.moments(fit.s)
    return _frozen(TipWrench, force=fit.tip_force, moment=fit.tip_moment,
                   residual=float(np.sqrt(np.mean([v**2 for v in fit.view_rms.values()]))),
                   condition=float("nan"), noise_covariance=fit.covariance,
                   rod_covariance=np.zeros((6, 6)) if rod_covariance is None
                   else rod_covariance,
                   residual_covariance=fit.covariance, smoothed_points=None,
                   point_covariance=None,
                   curvature=np.linalg.norm(np.cross(sh.tangents(fit.s), m), axis=1)
                   / rod.bending_stiffness_at(fit.s),
                   torsion=np.full(len(fit.s), np.nan), moments=m,
                   used=np.arange(len(fit.s)), method=METHOD, window=None, frames=None,
                   s_start=0.0, at_tip=True, noise=None, method_flags=tuple(fit.flags),
                   fit=fit,
                   _problem=_frozen(_Problem, points=fit.points, rod=rod,
                                    gravity=np.asarray(gravity, dtype=float),
                                    literal_frames=False))
