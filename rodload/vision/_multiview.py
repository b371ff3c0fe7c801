"""The rod's centreline from two or more calibrated views, by the curve or epipolar method.

`reconstruct_curve` runs: the centreline samples of each view (`centreline_from_image`), the
clamp (given, or the rod's ends found in the images), a starting curve grown from the clamp
through every view at once (`grow_curve`) or the previous frame's curve, the fit
(`fit_curve`), then the checks that decide ``complete`` and ``reliable``.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import numpy.typing as npt
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components, dijkstra

from rodload._errors import PartialShapeError
from rodload.vision._cameras import CameraSet
from rodload.vision._centreline import COARSE, Centreline2D, centreline_from_image
from rodload.vision._clamp_gap import clamp_gap
from rodload.vision._curve import (
    ASTRAY_FRACTION,
    GROW_TURN_COMPLIANT_DEG,
    GROW_TURN_DEG,
    MIN_GAP_FRACTION,
    MISFIT_FRACTION,
    MISFIT_PX,
    MISFIT_WINDOW,
    PRIOR_HELD_FRACTION,
    PRIOR_HELD_SHARE,
    SYSTEMATIC_MISFIT,
    UNRELIABLE_RMS_PX,
    CurveReconstruction,
    CurveState,
    fit_curve,
    grow_curve,
    initial_direction,
    metres_per_pixel,
    state_from_polyline,
    truncated_state,
)
from rodload.vision._point_covariance import point_covariance, slide_covariance, smooth_rows
from rodload.vision._view_coverage import (
    CLAMP_MISMATCH_PX,
    _hidden,
    _joined_to_curve,
    clamp_nodes,
    missing_in_view,
)
from rodload.vision._weak_stretches import epipolar_stretches, slide_flag

METHODS = ("curve", "epipolar")
FOLD_ANGLE = np.radians(90.0)  # a turn of more than this ...
FOLD_LENGTH = 0.002  # [m] ... within this arc length is a fold, not the rod
CLAMP_NOWHERE_PX = 100.0
"""... this far: the rod is nowhere near where the calibration puts it (refused before any
fit, `CalibrationMismatch`)."""


class CalibrationMismatch(ValueError):
    """The rod in the images is nowhere near where the calibration puts it (bad input)."""


def reconstruct(images, cameras: CameraSet, method: str = "curve", *, length=None,
                clamp_position=None, clamp_direction=None, masks=None, n_points: int = 50,
                initial: CurveReconstruction | None = None) -> CurveReconstruction:
    """The rod's centreline from one image per camera, by `method`.

    Parameters
    ----------
    images : sequence of array_like, shape (height, width)
        One 8-bit grey (or binary) image per camera, in the calibration's camera order.
    cameras : CameraSet
        The calibrated cameras (`load_calibration`).
    method : {"curve", "epipolar"}
        "curve": `reconstruct_curve` (any number of views). "epipolar": the paper's Section
        II pipeline `reconstruct_rod` on the first two cameras.
    length, clamp_position, clamp_direction, masks, n_points, initial
        As in `reconstruct_curve` (the epipolar method uses `length` and `n_points`).

    Returns
    -------
    CurveReconstruction
    """
    if method not in METHODS:
        raise ValueError(f"method: expected one of {list(METHODS)}, got {method!r}")
    if method == "curve":
        return reconstruct_curve(images, cameras, length=length, clamp_position=clamp_position,
                                 clamp_direction=clamp_direction, masks=masks,
                                 n_points=n_points, initial=initial)
    from rodload.vision._reconstruct import reconstruct_rod

    images = list(images)
    if len(images) != 2:
        raise ValueError(f"method 'epipolar': expected two images (a stereo pair), got "
                         f"{len(images)}")
    rec = reconstruct_rod(images[0], images[1], cameras.stereo_pair(0, 1), n_points=n_points,
                          length=length)
    return CurveReconstruction(points=rec.points, s=rec.s, std=None, view_rms={},
                               complete=rec.complete, missing=tuple(rec.missing),
                               method="epipolar")


def reconstruct_curve(images, cameras: CameraSet, *, length: float | None = None,
                      clamp_position: npt.ArrayLike | None = None,
                      clamp_direction: npt.ArrayLike | None = None,
                      masks=None, n_points: int = 50,
                      initial: CurveReconstruction | CurveState | None = None,
                      clamp_near: npt.ArrayLike = (0.0, 0.0, 0.0)) -> CurveReconstruction:
    """The rod's centreline as one inextensible curve fitted to every view at once.

    Parameters
    ----------
    images : sequence of array_like, shape (height, width)
        One 8-bit grey image or binary silhouette per camera, in `cameras`' order.
    cameras : CameraSet
        Two or more calibrated cameras in one world frame.
    length : float, optional
        The rod's length [m]: the curve has exactly this length. None: the length is fitted
        (the tip is where the rod ends in the views).
    clamp_position : array_like, shape (3,), optional
        The clamp (s = 0) in the world frame [m]; the curve starts there.
    clamp_direction : array_like, shape (3,), optional
        The rod's tangent at the clamp, world frame (needs `clamp_position`).
    masks : sequence of (array_like of bool or None), optional
        Per view, the region where the rod may be (True); None for the whole image.
    n_points : int
        Points of the result (>= 4).
    initial : CurveReconstruction or CurveState, optional
        A previous frame's curve to start from (no growth).
    clamp_near : array_like, shape (3,)
        Without `clamp_position`: the rod's two ends are found in the images and
        triangulated, and the clamp is the end nearer this point [m] (default the world
        origin, where the testbench's frame puts the clamp).

    Returns
    -------
    CurveReconstruction

    Raises
    ------
    ValueError
        Wrong number or size of images, no rod in a view, bad clamp pose or length.
    """
    images, masks = checked_views(images, cameras, masks)
    if not isinstance(n_points, int | np.integer) or n_points < 4:
        raise ValueError(f"n_points: expected a whole number >= 4, got {n_points!r}")
    if length is not None and not (np.isscalar(length) and np.isfinite(length) and length > 0):
        raise ValueError(f"length: expected a positive number of metres, got {length!r}")
    p0, d0 = _clamp_pose(clamp_position, clamp_direction)
    lines = [centreline_from_image(image, mask, view=cam.name)
             for cam, image, mask in zip(cameras, images, masks, strict=True)]
    return curve_from_centrelines(lines, cameras, length=length, clamp_position=p0,
                                  clamp_direction=d0, n_points=n_points, initial=initial,
                                  clamp_near=clamp_near)


def checked_views(images, cameras: CameraSet, masks) -> tuple[list, list]:
    """The images (one per camera, of its size) and masks (one per view, or None), checked.

    Raises ValueError naming what was expected and what came.
    """
    images = list(images)
    if not isinstance(cameras, CameraSet):
        raise ValueError(f"cameras: expected a CameraSet, got {type(cameras).__name__}")
    if len(images) != len(cameras):
        raise ValueError(f"images: expected one per camera ({len(cameras)}: "
                         f"{', '.join(cameras.names)}), got {len(images)}")
    masks = [None] * len(images) if masks is None else list(masks)
    if len(masks) != len(images):
        raise ValueError(f"masks: expected one per view ({len(images)}), got {len(masks)}")
    for cam, image in zip(cameras, images, strict=True):
        shape = np.shape(image)[:2]
        if len(shape) < 2 or (shape[1], shape[0]) != cam.image_size:
            raise ValueError(f"view {cam.name!r}: expected an image of {cam.image_size[0]} x "
                             f"{cam.image_size[1]} px (the calibration's), got shape "
                             f"{np.shape(image)}")
    return images, masks


def clamp_offsets(cameras: CameraSet, lines: list[Centreline2D], clamp: np.ndarray
                  ) -> dict[str, float]:
    """Per view, how far [px] the clamp projects from the rod in the image.

    The distance to its nearest centreline sample or rod pixel: the clamp is the rod's first
    point, so this is zero up to the samples' spacing when the calibration fits the images.
    A clamp hidden by a blob (the clamp's block, `Centreline2D.blob_pixels`) lies on it. A
    view that shows no rod over the first pixels from the clamp (a mount of the backdrop's
    brightness, a faint thin rod) has the clamp behind the rod's first seen samples on
    their line: there the distance across that line counts (`clamp_gap`).
    """
    out = {}
    for cam, line in zip(cameras, lines, strict=True):
        q = cam.project(np.asarray(clamp, float))
        rod = [a for a in (line.points, line.rod_pixels, line.blob_pixels) if len(a)]
        out[cam.name] = (float(min(np.min(np.linalg.norm(a - q, axis=1)) for a in rod))
                         if rod and np.all(np.isfinite(q)) else float("inf"))
        gap = clamp_gap(line.points, q)
        if gap is not None and gap.behind:
            out[cam.name] = min(out[cam.name], gap.across)
    return out


def check_clamp_in_views(cameras: CameraSet, lines: list[Centreline2D], clamp: np.ndarray,
                         limit: float = CLAMP_MISMATCH_PX) -> tuple[str, bool]:
    """Whether the rod lies where the calibration puts its clamp, in every view.

    Returns
    -------
    said : str
        "calibration mismatch: view ...: the rod lies N px from ..." for the views where
        the clamp projects more than `limit` px from the rod; empty when none does.
    every : bool
        Whether that holds in every view (a clamp hidden in one view looks the same in that
        view as a camera the calibration puts wrong; in every view it is the calibration).

    Raises
    ------
    CalibrationMismatch
        The rod is more than `CLAMP_NOWHERE_PX` from the clamp in every view: nowhere near
        where the calibration puts it (the check before a fit).
    """
    offsets = clamp_offsets(cameras, lines, clamp)
    far = {v: d for v, d in offsets.items() if not d <= limit}
    if not far:
        return "", False
    where = ", ".join(f"{x * 1e3:.1f}" for x in clamp)
    said = ("calibration mismatch: " + "; ".join(
        f"view {v!r}: the rod lies {d:.0f} px from where the calibration puts its clamp "
        f"({where}) mm" for v, d in far.items()))
    every = len(far) == len(offsets)
    if every and all(not d <= CLAMP_NOWHERE_PX for d in far.values()):
        raise CalibrationMismatch(
            f"{said} (more than {CLAMP_NOWHERE_PX:g} px in every view: the calibration does "
            "not fit these images, or the clamp position given is wrong; docs/conventions.md, "
            "\"Calibration mismatch\")")
    return said + f" (more than {limit:g} px)", every


def not_seen_whole(missing: str, said: str, every: bool) -> ValueError:
    """The error of a shape not seen whole, from what is missing and `check_clamp_in_views`.

    A calibration mismatch where every view has one, else a partial shape whose message
    names the mismatch as a possible cause.
    """
    if said and every:
        return CalibrationMismatch(f"{said}: the calibration does not fit the images (what "
                                   f"it then leaves unexplained: {missing})")
    if said:
        return PartialShapeError(f"{said}: the calibration may not fit that view, or the "
                                 f"clamp is hidden there; {missing}")
    return PartialShapeError(missing)


def curve_from_centrelines(lines: list[Centreline2D], cameras: CameraSet, *,
                           length: float | None = None, clamp_position=None,
                           clamp_direction=None, n_points: int = 50, initial=None,
                           clamp_near: npt.ArrayLike = (0.0, 0.0, 0.0)) -> CurveReconstruction:
    """`reconstruct_curve` from the views' centreline samples (checked arguments).

    The image fit (`rodload.vision.estimate_from_images`) starts from this curve and fits
    the same samples, so it finds them once.
    """
    p0, d0 = _clamp_pose(clamp_position, clamp_direction)
    said, every = ("", False) if p0 is None else check_clamp_in_views(cameras, lines, p0)
    if isinstance(initial, CurveReconstruction):
        initial = initial.state
    fixed = {"fix_start": clamp_position is not None,
             "fix_direction": clamp_direction is not None}
    args = (cameras, lines, p0, d0, length, fixed, clamp_near)
    try:
        fit = _fit_from(*args, initial=initial, turn_deg=GROW_TURN_DEG)
    except PartialShapeError as exc:  # what looks missing may be the calibration's error
        if said:
            raise not_seen_whole(str(exc), said, every) from None
        raise
    rec = _result(cameras, lines, *fit, n_points, clamp_given=clamp_position is not None)
    if initial is None and not (rec.complete and rec.reliable):
        # the growth is greedy: where the rod turns sharply in 3D (a hook that runs along
        # itself in one view), the stiff growth may take another branch; a growth whose
        # turns cost GROW_TURN_COMPLIANT_DEG per px^2 is fitted too. It is kept if it is
        # complete where the first is not, or reliable where the first is not, or, both
        # complete and as reliable, if its cost (the same objective) is lower; an
        # incomplete first stays (its message says what is missing)
        other = _fit_from(*args, initial=None, turn_deg=GROW_TURN_COMPLIANT_DEG)
        alt = _result(cameras, lines, *other, n_points, clamp_given=clamp_position is not None)
        status, alt_status = (rec.complete, rec.reliable), (alt.complete, alt.reliable)
        if alt_status > status or (alt_status == status and rec.complete
                                   and other[2].cost < fit[2].cost):
            rec = alt
    if said:
        if not rec.complete and every:
            raise not_seen_whole("; ".join(rec.missing), said, every)
        if not rec.complete:
            missing = (f"{said}: the calibration may not fit that view, or the clamp is "
                       f"hidden there", *rec.missing)
            return dataclasses.replace(rec, missing=missing, reliable=False,
                                       flags=(said, *rec.flags))
        rec = dataclasses.replace(rec, reliable=False, flags=(said, *rec.flags))
    return rec


def _fit_from(cameras, lines, p0, d0, length, fixed, clamp_near, initial, turn_deg):
    """The fitted curve from `initial` or from a curve grown with `turn_deg`.

    Returns (state, model, result, views) of `fit_curve`.
    """
    if initial is not None:
        start = initial
        if p0 is not None:
            start = CurveState(start.coefficients, p0, start.length)
        if length is not None:
            start = CurveState(start.coefficients, start.p0, float(length))
        if d0 is not None:
            c = start.coefficients.copy()
            c[0] = d0
            start = CurveState(c, start.p0, start.length)
    else:
        if p0 is None:
            p0 = _clamp_from_images(cameras, lines, np.asarray(clamp_near, float))
        guess = d0 if d0 is not None else initial_direction(cameras, lines, p0)
        poly = grow_curve(cameras, lines, p0, guess, length, cone=np.radians(40.0),
                          turn_deg=turn_deg)
        if len(poly) < 3:
            raise PartialShapeError("no curve could be grown from the clamp along the rod in "
                                    "the views (the clamp is not on the rod in the images)")
        start = state_from_polyline(poly, 8)
        if d0 is not None:
            start.coefficients[0] = d0
        if length is not None:
            start = CurveState(start.coefficients, start.p0, float(length))
    if initial is None:  # a quick pass from the grown curve, then the full fit
        start = fit_curve(cameras, lines, start, fix_length=length is not None, coarse=True,
                          **fixed)[0]
    state, model, result, views = fit_curve(cameras, lines, start, fix_length=length is not None,
                                            **fixed)
    if length is None:
        # a curve of free length may run on past the rod's end and fold back over the rod
        # (covering the same samples): it is cut where it turns back (FOLD_ANGLE within
        # FOLD_LENGTH, which no elastic rod does). The samples run on over the rod's
        # rounded tip: the rod ends one apparent radius before them. Refitted there.
        nodes = model.nodes(result.x, jacobian=False)[0]
        end = _fold(nodes, state.length)
        tip = nodes[end]
        radius = np.mean([c.half_width * metres_per_pixel(cameras.cameras[i:i + 1], tip)
                          for i, c in enumerate(lines)])
        state = truncated_state(state, end / model.n_nodes * state.length - float(radius))
        state, model, result, views = fit_curve(cameras, lines, state, fix_length=True,
                                                **fixed)
    return state, model, result, views


def _clamp_pose(position, direction):
    if position is None:
        if direction is not None:
            raise ValueError("clamp_direction: given without clamp_position; expected both or "
                             "clamp_position alone")
        return None, None
    p = np.asarray(position, dtype=float)
    if p.shape != (3,) or not np.isfinite(p).all():
        raise ValueError(f"clamp_position: expected 3 finite numbers [m], got {position!r}")
    if direction is None:
        return p, None
    d = np.asarray(direction, dtype=float)
    if d.shape != (3,) or not np.isfinite(d).all() or np.linalg.norm(d) == 0:
        raise ValueError(f"clamp_direction: expected 3 finite numbers, not all 0, got "
                         f"{direction!r}")
    return p, d / np.linalg.norm(d)


def image_ends(centreline: Centreline2D) -> np.ndarray:
    """The rod's two ends in one view (x, y) [px], from its coarse pixels.

    The ends are the two pixels farthest apart along the rod (geodesic distance through
    the rod's largest connected region: a self-crossing does not shorten it much).
    """
    mask = centreline.coarse_mask
    ys, xs = np.nonzero(mask)
    index = -np.ones(mask.shape, dtype=int)
    index[ys, xs] = np.arange(len(ys))
    rows, cols, w = [], [], []
    for dy, dx in ((0, 1), (1, 0), (1, 1), (1, -1)):
        y2, x2 = ys + dy, xs + dx
        ok = (y2 < mask.shape[0]) & (x2 >= 0) & (x2 < mask.shape[1])
        ok[ok] &= mask[y2[ok], x2[ok]]
        rows.append(np.nonzero(ok)[0])
        cols.append(index[y2[ok], x2[ok]])
        w.append(np.full(int(ok.sum()), np.hypot(dy, dx)))
    graph = coo_matrix((np.concatenate(w), (np.concatenate(rows), np.concatenate(cols))),
                       shape=(len(ys), len(ys))).tocsr()
    _, label = connected_components(graph, directed=False)
    main = np.argmax(np.bincount(label))
    seed = int(np.nonzero(label == main)[0][0])
    d = dijkstra(graph, directed=False, indices=seed)
    a = int(np.argmax(np.where(np.isfinite(d), d, -1)))
    d = dijkstra(graph, directed=False, indices=a)
    b = int(np.argmax(np.where(np.isfinite(d), d, -1)))
    pix = np.column_stack([xs, ys]).astype(float) * COARSE + 0.5 * (COARSE - 1)
    return pix[[a, b]]


def triangulate(cameras, pixels: list[np.ndarray]) -> tuple[np.ndarray, float]:
    """A world point from its pixel in each view, and its RMS reprojection error [px].

    Linear triangulation (distortion removed by `cv2.undistortPoints`).
    """
    import cv2

    rows = []
    for cam, px in zip(cameras, pixels, strict=True):
        xn = cv2.undistortPoints(np.asarray(px, float).reshape(1, 1, 2), cam.K, cam.dist)[0, 0]
        P = np.hstack([cam.R, cam.t[:, None]])
        rows.append(xn[0] * P[2] - P[0])
        rows.append(xn[1] * P[2] - P[1])
    a = np.array(rows)
    x = np.linalg.svd(a)[2][-1]
    p = x[:3] / x[3]
    err = [np.linalg.norm(cam.project(p) - px) for cam, px in zip(cameras, pixels, strict=True)]
    return p, float(np.sqrt(np.mean(np.square(err))))


def _clamp_from_images(cameras, lines, near):
    """Clamp: of the rod's two ends found in the images, the one nearer `near` [m]."""
    ends = [image_ends(c) for c in lines]
    best = None
    n = len(cameras)
    for code in range(2 ** (n - 1)):
        flip = [0] + [(code >> i) & 1 for i in range(n - 1)]
        a, ea = triangulate(cameras, [ends[v][flip[v]] for v in range(n)])
        b, eb = triangulate(cameras, [ends[v][1 - flip[v]] for v in range(n)])
        if best is None or ea + eb < best[0]:
            best = (ea + eb, a, b)
    _, a, b = best
    return b if np.linalg.norm(b - near) < np.linalg.norm(a - near) else a


def _fold(nodes: np.ndarray, length: float) -> int:
    """Index of the node where the curve first turns back (or the last node)."""
    h = length / (len(nodes) - 1)
    k = max(int(round(FOLD_LENGTH / h)), 1)
    t = np.diff(nodes, axis=0)
    t /= np.linalg.norm(t, axis=1)[:, None]
    if len(t) <= k:
        return len(nodes) - 1
    turned = np.einsum("ij,ij->i", t[:-k], t[k:]) < np.cos(FOLD_ANGLE)
    return int(np.argmax(turned) + k // 2 + 1) if np.any(turned) else len(nodes) - 1


def _runs(flag: np.ndarray) -> list[tuple[int, int]]:
    """Start and end (inclusive) indices of the runs of True."""
    f = np.concatenate([[False], flag, [False]]).astype(int)
    edges = np.diff(f)
    return list(zip(np.nonzero(edges == 1)[0], np.nonzero(edges == -1)[0] - 1, strict=True))


def _result(cameras, lines, state, model, result, views, n_points, clamp_given):
    nodes, dnodes, _ = model.nodes(result.x)
    s_nodes = np.linspace(0.0, state.length, model.n_nodes + 1)
    mm = 1e3
    missing, flags, view_rms, n_samples = [], [], {}, {}
    for cam, line, view in zip(cameras, lines, views, strict=True):
        _, _, (u, r_n, dist, where) = view.residuals(nodes, None)
        name = cam.name
        n_samples[name] = len(line.points)
        gap = clamp_nodes(line, u, view.cover) if clamp_given else None
        # a curve of the rod's length covers the whole rod: samples on rod pixels joined
        # to none the curve passes (a patch of a textured backdrop the ridge detector
        # answers) are no rod, neither missed by it nor misfitted
        joined = (_joined_to_curve(line, u, view.q) if view.fixed_length
                  else np.ones(len(r_n), dtype=bool))
        view_missing, inside, off = missing_in_view(cam, line, view, nodes, u, r_n, s_nodes,
                                                    gap=gap, joined=joined)
        if gap is None:
            gap = np.zeros(len(u), dtype=bool)
        missing += view_missing
        misfit = float(np.mean(np.abs(r_n[joined]) > MISFIT_PX)) if joined.any() else 0.0
        if misfit > MISFIT_FRACTION:
            flags.append(f"view {name!r}: {100 * misfit:.1f} % of the rod's centreline samples "
                         f"lie {MISFIT_PX} px or more from the curve (it does not follow the "
                         f"rod: the calibration does not fit the images, or the views leave "
                         f"the shape ambiguous)")
        astray = float(np.mean(inside & (dist > view.cover) & ~_hidden(line, u) & ~gap))
        if astray > ASTRAY_FRACTION:
            flags.append(f"view {name!r}: {100 * astray:.1f} % of the curve's nodes lie more "
                         f"than {view.cover} px from the rod's centreline (it does not follow "
                         f"the rod: the calibration does not fit the images, or the views "
                         f"leave the shape ambiguous)")
        inl = r_n[~off]
        view_rms[name] = float(np.sqrt(np.mean(inl**2))) if len(inl) else float("nan")
        # (a silhouette's samples err by the edge quantisation, which is no noise to test by)
        systematic = 0.0 if line.binary else systematic_misfit(r_n[~off & (r_n != 0)],
                                                                where[~off & (r_n != 0)])
        if systematic > SYSTEMATIC_MISFIT:
            flags.append(f"view {name!r}: the curve's misfit is systematic (its residuals "
                         f"averaged over {MISFIT_WINDOW} samples along the rod are "
                         f"{systematic:.1f} times what the samples' noise gives, above "
                         f"{SYSTEMATIC_MISFIT:g}): the calibration does not fit the images")
        if not view_rms[name] <= UNRELIABLE_RMS_PX:
            flags.append(f"view {name!r}: reprojection RMS {view_rms[name]:.2f} px (above "
                         f"{UNRELIABLE_RMS_PX} px: the calibration does not fit the images)")
    fold = _fold(nodes, state.length)
    if fold < model.n_nodes:
        missing.append(f"the curve folds back at s = {s_nodes[fold] * mm:.1f} mm of "
                       f"{state.length * mm:.1f} mm: the rod seen in the views is shorter than "
                       f"that (its tip hidden or out of view, or the length given too long)")
    if result.status == 0:
        flags.append(f"the fit stopped after {result.nfev} evaluations without converging")
    # stretches whose position the views leave open, held by the smoothness prior instead
    held = prior_share(result, model, dnodes) > PRIOR_HELD_SHARE
    if np.mean(held) > PRIOR_HELD_FRACTION:
        stretches = ", ".join(f"{s_nodes[a] * mm:.1f} to {s_nodes[b] * mm:.1f}"
                              for a, b in _runs(held)
                              if s_nodes[b] - s_nodes[a] >= MIN_GAP_FRACTION * state.length)
        flags.append(f"s = {stretches} mm: the views fix less than {PRIOR_HELD_SHARE:.0%} of "
                     f"the curve's position there ({100 * np.mean(held):.0f} % of its length), "
                     f"the smoothness prior the rest (a stretch in an epipolar plane of the "
                     f"cameras, or running along itself in a view): its shape is a guess and "
                     f"its standard deviation a lower bound")
    # points equally spaced in arc length, and their standard deviations
    s_out = np.linspace(0.0, state.length, n_points)
    pos = np.column_stack([np.interp(s_out, s_nodes, nodes[:, a]) for a in range(3)])
    covariance = point_covariance(result, dnodes, s_nodes, s_out, views, nodes, cameras,
                                  smooth_rows=smooth_rows(result, model))
    flags += epipolar_stretches(cameras, nodes, s_nodes)
    if model.fix_length and not model.fix_start:
        slide, slide_std, view = slide_covariance(cameras, lines, pos)
        across = float(np.sqrt(np.max(np.einsum("iaia->i", covariance)) / 3.0))
        flags += slide_flag(slide_std, across, view)
        covariance = covariance + slide
    std = np.sqrt(np.maximum(np.einsum("iaia->i", covariance) / 3.0, 0.0))
    t0 = state.coefficients[0] / np.linalg.norm(state.coefficients[0])
    return CurveReconstruction(points=pos, s=s_out, std=std, view_rms=view_rms,
                               complete=not missing, missing=tuple(missing),
                               reliable=not flags, flags=tuple(flags),
                               clamp_position=nodes[0].copy(), clamp_direction=t0,
                               clamp_given=clamp_given, method="curve", state=state,
                               n_samples=n_samples, covariance=covariance)


def systematic_misfit(residuals: np.ndarray, where: np.ndarray) -> float:
    """How far a view's residuals are from noise: their running mean against the noise's.

    The residuals (n,) [px] are put in order along the curve (`where`, (n,), the feet's
    curve parameter) and averaged over MISFIT_WINDOW consecutive samples; the RMS of those
    means is divided by sigma / sqrt(MISFIT_WINDOW), sigma the samples' own noise from
    differences 8 samples apart (beyond the ridge filter's correlation; median absolute,
    so a few outliers do not count). About 1 for residuals that are noise, growing with a
    systematic misfit, such as the curve a calibration that does not fit the views leaves
    (docs/vision.md, "Checks", has the measured values).
    0 when the view has too few samples to say.
    """
    n = MISFIT_WINDOW
    if len(residuals) < 2 * n:
        return 0.0
    r = residuals[np.argsort(where, kind="stable")]
    sigma = 1.4826 * np.median(np.abs(r[8:] - r[:-8])) / np.sqrt(2.0)
    if not sigma > 0:
        return 0.0
    mean = np.convolve(r, np.full(n, 1.0 / n), mode="valid")
    return float(np.sqrt(np.mean(mean**2)) * np.sqrt(n) / sigma)


def prior_share(result, model, dnodes) -> np.ndarray:
    """Fraction of each node's positional information that the smoothness prior gives.

    With the views' information I_v and the prior's I_p (from the fit's Jacobian: the
    smoothness rows and the others), a node's variance is about 1 / (I_v + I_p); weakening
    the prior ten times makes it 1 / (I_v + I_p / 10), so the share I_p / (I_v + I_p) is
    (1 - var / var_weak) / 0.9, taken on the trace of each node's 3 x 3 covariance. 0: the
    views alone fix the node; 1: the prior alone does (a stretch in an epipolar plane of two
    cameras, where the views constrain nothing but the ends).

    Returns
    -------
    ndarray, shape (n_nodes + 1,)
    """
    J = result.jac
    smooth = smooth_rows(result, model)
    h_prior = J[smooth].T @ J[smooth]
    h_views = J[~smooth].T @ J[~smooth]
    var = []
    for weight in (1.0, 0.1):
        cov = np.linalg.pinv(h_views + weight * h_prior, rcond=1e-12, hermitian=True)
        var.append(np.einsum("nip,pq,niq->n", dnodes, cov, dnodes))
    with np.errstate(invalid="ignore", divide="ignore"):
        share = (1.0 - var[0] / var[1]) / 0.9
    return np.clip(np.nan_to_num(share, nan=0.0), 0.0, 1.0)
