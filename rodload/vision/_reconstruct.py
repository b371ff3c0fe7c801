"""The rod's centreline from a stereo pair: rectify, detect, match, triangulate, resample."""

from __future__ import annotations

from dataclasses import dataclass, field

import cv2
import numpy as np
import numpy.typing as npt
from scipy.spatial import cKDTree

from rodload.vision._calibration import StereoCalibration
from rodload.vision._dense_curve import smooth_curve, trimmed_ends
from rodload.vision._matching import (
    Crossings,
    find_crossings,
    link_crossings,
    match_rows,
    rod_polarity_and_threshold,
    symmetric_centres,
)
from rodload.vision._rectify import Rectifier
from rodload.vision._track_pairs import (
    align_chains,
    chain_in_space,
    chain_tracks,
    extend_pairs,
    pair_by_row_order,
    shared_rows,
)
from rodload.vision._triangulation import triangulate_points

COARSE = 4  # down-sampling of the coarse search for the rod
CHUNK_ROWS = 32  # rectified rows per region of interest
MARGIN = 16  # [px] around the coarse rod in the regions of interest
DETECT_NOISE = 6.0  # rod pixels: this many times the pixel noise above the background
DETECT_MIN = 5.0  # [grey levels] and at least this
OFF_CURVE_PX = 16.0  # [px] rod pixels (coarse) farther than this from the curve: not on it
MIN_OFF_CURVE = 3  # fewest such pixels that make the reconstruction incomplete
END_TRIM = 2.0  # apparent radii trimmed at each end: the rounded end and its blur
LENGTH_TOLERANCE = 0.003  # [m] shorter than the rod's length by more: incomplete
WIDE = 4.0  # runs wider than this many typical widths (+2 px) are dropped, at 20 degrees
DEFAULT_MIN_ANGLE = np.radians(20.0)
DROP_REASONS = (
    "wide", "parallel", "short_track", "unmatched", "no_peak", "low_score", "inconsistent",
)


@dataclass(frozen=True)
class Reconstruction:
    """The rod's centreline measured by stereo vision.

    Attributes
    ----------
    points : ndarray, shape (n_points, 3)
        Centreline in the world frame [m], ordered from the clamp to the tip, equally spaced
        in arc length along the smoothed curve.
    s : ndarray, shape (n_points,)
        Arc length of the points [m]; ``s[0]`` is the distance of the first point from the
        clamp (the world origin), the rod being straight at the clamp.
    dense_points : ndarray, shape (m, 3)
        Every triangulated point (one per matched rectified row), same order and frame [m].
    dropped : dict of str to int
        Rod crossings (or rows) left out, by reason: "wide" (runs much wider than the rod),
        "parallel" (rod within `min_angle` of the epipolar lines), "short_track" (stretches
        of too few rows), "unmatched" (no partner in the other image), "no_peak",
        "low_score" and "inconsistent" (correlation failed).
    complete : bool
        False if the reconstruction does not reach both ends of the rod seen in the images:
        the rod touches the border of either image, rod pixels of either image lie off the
        reconstructed curve (a stretch not measured, e.g. a tip that runs along the
        epipolar lines), or the curve is shorter than the `length` given.
    missing : tuple of str
        What is missing, one sentence each (empty when complete).
    gaps : list of (float, float)
        Arc-length intervals [m] with no measured point (rows dropped where the rod runs
        along the epipolar lines), bridged by cubic Hermite curves.
    radius : float
        The rod's apparent radius [m] (from the width of its image at half contrast).
    residual : float
        RMS distance of the triangulated points from the fitted curve [m]: about the
        per-point noise (10 to 20 micrometres on the paper's rig) when all is well; much
        larger if stretches were matched wrongly (e.g. where the rod crosses itself in an
        image), so check it.
    """

    points: np.ndarray
    s: np.ndarray
    dense_points: np.ndarray
    dropped: dict = field(default_factory=dict)
    complete: bool = True
    gaps: list = field(default_factory=list)
    radius: float = float("nan")
    residual: float = float("nan")
    missing: tuple = ()

    @property
    def length(self) -> float:
        """Length of the reconstructed curve [m]."""
        return float(self.s[-1] - self.s[0])


_CACHE: list = []  # the last (calibration key, rectifier): maps built once per calibration


def rectifier_for(calibration: StereoCalibration | Rectifier) -> Rectifier:
    """The rectifier of a calibration, built once and kept for the next frames."""
    if isinstance(calibration, Rectifier):
        return calibration
    if not isinstance(calibration, StereoCalibration):
        raise ValueError(
            f"expected a StereoCalibration or a Rectifier, got {type(calibration).__name__}"
        )
    key = _calibration_key(calibration)
    if _CACHE and _CACHE[0][0] == key:
        return _CACHE[0][1]
    rectifier = Rectifier(calibration)
    _CACHE[:] = [(key, rectifier)]
    return rectifier


def _calibration_key(calibration: StereoCalibration) -> bytes:
    """The calibration's numbers as bytes: equal calibrations share their rectifier."""
    parts = [np.asarray(calibration.image_size, dtype=float).tobytes()]
    parts += [getattr(calibration, name).tobytes() for name in calibration._ARRAYS]
    return b"".join(parts)


def reconstruct_rod(
    left: npt.ArrayLike,
    right: npt.ArrayLike,
    calibration: StereoCalibration | Rectifier,
    n_points: int = 50,
    *,
    min_angle: float = np.radians(20.0),
    tip_min_angle: float = np.radians(5.0),
    min_score: float = 0.8,
    min_track_rows: int = 8,
    method: str = "parabola",
    knot_spacing: float = 0.008,
    max_gap: float = 0.002,
    length: float | None = None,
) -> Reconstruction:
    """The rod's centreline in the world frame from one stereo pair of images.

    1. Rectification (paper Section II-A3), only in regions of interest around the rod
       found on a coarse copy of each image.
    2. Crossings of the rod with every rectified row (the centroid of the profile above half
       the contrast, or above half its own peak where the shading dims the rod), linked into
       tracks: stretches of the curve met once per row. Rows where the rod runs within
       `min_angle` of the rows (depth ill-conditioned) are dropped.
    3. Tracks chained along the curve from the clamp (the world origin, projected), and the
       chains of both images aligned by their rows: a world point lies on the same rectified
       row in both images, so C and S shapes that meet a row several times are matched by
       continuity along the curve; a track split at a self-crossing of one image is
       paired, piece by piece, with the other image's single track.
    4. Sub-pixel disparity by ZNCC of the row profiles (paper Eq. (3)), triangulation by SVD
       (paper Section II-B), into the world frame.
    5. Ordered from the clamp (the end nearest the world origin) to the tip, the rounded
       ends trimmed by END_TRIM apparent radii, fitted by least-squares cubic splines of
       arc length (knots `knot_spacing` apart), gaps longer than `max_gap` bridged by cubic
       Hermite curves, resampled at `n_points` points equally spaced in arc length.
    6. Complete only if the rod does not touch an image border, every rod pixel found by
       the coarse search in both images lies within OFF_CURVE_PX of the curve's projection,
       and (if `length` is given) the curve is at most LENGTH_TOLERANCE shorter;
       ``missing`` says what is not. Rod pixels off the curve first make the rows beyond
       its end be matched again down to `tip_min_angle` and appended (a tip stretch along
       the epipolar lines cannot be bridged).

    Parameters
    ----------
    left, right : array_like, shape (height, width)
        Raw images (8-bit grey levels) of the left and right cameras.
    calibration : StereoCalibration or Rectifier
        The calibrated rig (with its world pose).
    n_points : int
        Number of points of the result (>= 4).
    min_angle : float
        Smallest angle between the rod's image and the rows that is kept [rad].
    tip_min_angle : float
        The same beyond the end of the curve, used only when rod pixels of the images lie
        off it (a tip stretch along the epipolar lines, which cannot be bridged) [rad].
    min_score : float
        Lowest ZNCC score of a match that is kept.
    min_track_rows : int
        Shortest stretch kept [rows].
    method : {"parabola", "gaussian"}
        Sub-pixel fit of the correlation peak.
    knot_spacing : float
        Arc length between the knots of the fitted splines [m].
    max_gap : float
        Distance between consecutive points beyond which the curve is split and the gap
        bridged by a cubic (Hermite) curve [m].
    length : float, optional
        The rod's length [m], if known: a curve more than LENGTH_TOLERANCE shorter is
        marked incomplete (``complete`` False, ``missing`` says by how much).

    Returns
    -------
    Reconstruction

    Raises
    ------
    ValueError
        For images of the wrong size, no rod visible (no contrast) or too few matched rows.
    """
    rect = rectifier_for(calibration)
    _check_arguments(length, n_points)
    images = _images(left, right, rect)
    dropped = dict.fromkeys(DROP_REASONS, 0)
    views, missing = _regions_of_interest(images, rect, dropped)
    match = _Matching(min_track_rows, min_score, method)
    dense, weight, radius = _dense_points(views, match, min_angle, dropped)
    curve = _fitted_curve(views, dense, weight, radius, n_points, knot_spacing, max_gap)
    if curve.off and tip_min_angle < min_angle:
        curve = _with_tip_rows(views, match, dense, weight, curve, tip_min_angle, radius,
                               n_points, knot_spacing, max_gap)
    missing += curve.off
    offset = float(np.linalg.norm(curve.points[0]))
    missing += _length_missing(curve, offset, length)
    return Reconstruction(points=curve.points, s=curve.s + offset, dense_points=curve.dense,
                          dropped=dropped, complete=not missing,
                          gaps=[(a + offset, b + offset) for a, b in curve.gaps],
                          radius=radius, residual=curve.residual, missing=tuple(missing))


@dataclass(frozen=True)
class _Views:
    """Both images with their coarse rod, rectified bands (rows y_lo on) and crossings."""

    rect: Rectifier
    images: dict
    coarse: dict
    bands: dict
    runs: dict
    y_lo: int


@dataclass(frozen=True)
class _Matching:
    """The matching's settings (`reconstruct_rod`'s parameters of the same names)."""

    min_track_rows: int
    min_score: float
    method: str


@dataclass(frozen=True)
class _Curve:
    """A fitted curve and what it leaves off.

    The dense points kept (m, 3) [m], the resampled points (n, 3) [m], their arc length
    from the first [m], the gaps bridged, the RMS residual [m] and the sentences on rod
    pixels off the curve.
    """

    dense: np.ndarray
    points: np.ndarray
    s: np.ndarray
    gaps: list
    residual: float
    off: list


def _check_arguments(length, n_points) -> None:
    """Raise ValueError for a `length` or `n_points` that is not of its kind."""
    if length is not None and not (np.isscalar(length) and np.isfinite(length) and length > 0):
        raise ValueError(f"expected length a positive number of metres, got {length!r}")
    if not isinstance(n_points, int | np.integer) or n_points < 4:
        raise ValueError(f"expected n_points a whole number >= 4, got {n_points!r}")


def _images(left, right, rect: Rectifier) -> dict:
    """The two images as 8-bit grey arrays of the calibration's size, by camera."""
    size = rect.calibration.image_size
    return {"left": _gray(left, size, "left"), "right": _gray(right, size, "right")}


def _regions_of_interest(images: dict, rect: Rectifier, dropped: dict) -> tuple[_Views, list]:
    """Step 1: the coarse search, then the rectified regions of interest around the rod.

    Returns the views and the sentences on images whose rod touches the border.
    """
    coarse = {cam: _coarse_rod(images[cam], cam, rect) for cam in images}
    missing = [f"the rod touches the border of the {cam} image" for cam in coarse
               if coarse[cam]["touches"]]
    y_all = np.concatenate([coarse[c]["rect"][:, 1] for c in coarse])
    height = rect.size_left[1]
    y_lo = int(max(np.floor(y_all.min()) - MARGIN, 0))
    y_hi = int(min(np.ceil(y_all.max()) + MARGIN + 1, height))
    bands, runs = {}, {}
    for cam in images:
        bands[cam], runs[cam], n_wide = _rectify_and_find(
            images[cam], cam, rect, coarse[cam], y_lo, y_hi
        )
        dropped["wide"] += n_wide
    return _Views(rect, images, coarse, bands, runs, y_lo), missing


def _dense_points(views: _Views, match: _Matching, min_angle: float, dropped: dict):
    """Steps 2 to 5: dense points (clamp to tip) [m], their weights and the apparent radius."""
    tracks = _view_tracks(views, min_angle, match.min_track_rows, dropped)
    rows = _paired_rows(views, tracks, match.min_track_rows, dropped)
    good, disparity = _disparities(views, rows, match, dropped)
    return _triangulated(views, rows, good, disparity)


def _view_tracks(views: _Views, min_angle: float, min_rows: int, dropped: dict) -> dict:
    """Step 2: each image's tracks, without the rows where the rod is nearly along them.

    Runs wider than WIDE times the typical width at `min_angle` are dropped (a run's width
    is 1 / sin of the angle).
    """
    factor = WIDE * np.sin(DEFAULT_MIN_ANGLE) / np.sin(min(min_angle, DEFAULT_MIN_ANGLE))
    tracks = {}
    for cam in views.images:
        crossings, n_wide = _narrow(views.runs[cam], factor)
        dropped["wide"] += n_wide
        tracks[cam] = _tracks(crossings, min_angle, min_rows, dropped)
    return tracks


def _paired_rows(views: _Views, tracks: dict, min_rows: int, dropped: dict) -> dict:
    """Step 3: the tracks chained from the clamp, paired between the images, their rows.

    Returns arrays over the matched rows: ``row``, ``xl``, ``xr`` [px], ``width`` (the wider
    run's), ``slope`` (the left track's dx/dy) and ``pair`` (the pair's index).
    """
    rect, cams = views.rect, views.images
    clamp = {cam: rect.project_world(np.zeros((1, 3)), cam)[0] for cam in cams}
    chains = {cam: chain_tracks(tracks[cam], clamp[cam]) for cam in cams}
    pairs = align_chains(chains["left"], chains["right"])
    by_order = pair_by_row_order(chains["left"], chains["right"])
    if shared_rows(chains, by_order) > shared_rows(chains, pairs):
        pairs = by_order
    pairs = extend_pairs(chains["left"], chains["right"], pairs, min_rows)
    matched = 0
    rows, xl, xr, wl, wr, sl, pid = [], [], [], [], [], [], []
    for i, j in pairs:
        a, b = chains["left"][i], chains["right"][j]
        common, ia, ib = np.intersect1d(a["row"], b["row"], return_indices=True)
        order = np.argsort(ia)  # along the left track's direction
        ia, ib = ia[order], ib[order]
        rows.append(a["row"][ia])
        xl.append(a["x"][ia])
        xr.append(b["x"][ib])
        wl.append(a["width"][ia])
        wr.append(b["width"][ib])
        sl.append(a["slope"][ia])
        pid.append(np.full(len(ia), len(pid)))
        matched += len(common)
    n_left = sum(len(t["row"]) for t in tracks["left"])
    n_right = sum(len(t["row"]) for t in tracks["right"])
    dropped["unmatched"] += (n_left - matched) + (n_right - matched)
    if not rows:
        raise ValueError(
            "no rod matched between the images: found "
            f"{len(tracks['left'])} stretches in the left and {len(tracks['right'])} in the "
            "right rectified image, none on common rows"
        )
    return {"row": np.concatenate(rows), "xl": np.concatenate(xl), "xr": np.concatenate(xr),
            "width": np.maximum(np.concatenate(wl), np.concatenate(wr)),
            "slope": np.concatenate(sl), "pair": np.concatenate(pid)}


def _disparities(views: _Views, rows: dict, match: _Matching, dropped: dict):
    """Step 4: ZNCC sub-pixel disparity (paper Eq. (3)), the window sized by the run's width.

    The left centres (``rows["xl"]``) are refined in place by symmetry (no pixel locking).
    Returns which rows are kept and the disparity of every row [px].
    """
    row, xl, xr, width = rows["row"], rows["xl"], rows["xr"], rows["width"]
    disparity = np.full(len(row), np.nan)
    score = np.zeros(len(row))
    half = np.ceil(0.5 * width).astype(int) + 4
    band_l, band_r = views.bands["left"], views.bands["right"]
    for h in np.unique(half):
        k = half == h
        centre, _ = symmetric_centres(band_l, row[k] - views.y_lo, xl[k], int(h),
                                      method=match.method)
        xl[k] = np.where(np.abs(centre - xl[k]) < 1.0, centre, xl[k])
        disparity[k], score[k] = match_rows(
            band_l, band_r, row[k] - views.y_lo, xl[k], xr[k], int(h), search=3,
            method=match.method
        )
    no_peak = np.isnan(disparity)
    low = ~no_peak & (score < match.min_score)
    inconsistent = ~no_peak & ~low & (np.abs(disparity - (xl - xr)) > 1.5)
    dropped["no_peak"] += int(no_peak.sum())
    dropped["low_score"] += int(low.sum())
    dropped["inconsistent"] += int(inconsistent.sum())
    good = ~(no_peak | low | inconsistent)
    if np.count_nonzero(good) < 8:
        raise ValueError(
            f"too few matched rows: expected at least 8, got {np.count_nonzero(good)} "
            f"(dropped: {dropped})"
        )
    return good, disparity


def _triangulated(views: _Views, rows: dict, good: np.ndarray, disparity: np.ndarray):
    """Steps 4 and 5: the kept rows triangulated (paper Section II-B), clamp to tip.

    Returns the dense points (m, 3) [m] in the world frame, their weights (m,) and the
    rod's apparent radius [m].
    """
    rect = views.rect
    y = rows["row"][good].astype(float)
    xl = rows["xl"][good]
    rect_points = triangulate_points(
        rect.P_left, rect.P_right, np.column_stack([xl, y]),
        np.column_stack([xl - disparity[good], y])
    )
    dense = rect.rectified_to_world(rect_points)
    slope, width = rows["slope"][good], rows["width"][good]
    # weights: the row position of a crossing at angle theta to the rows is 1 / sin(theta)
    # times less precise (depth likewise), so weigh each point by sin^2(theta)
    weight = 1.0 / (1.0 + slope**2)
    # the stretches chained again in 3D from the clamp (the rod does not cross itself in
    # space, while its images may), which corrects the images' chains at self-crossings
    order = chain_in_space(dense, rows["pair"][good])
    return dense[order], weight[order], _apparent_radius(rect, rect_points, width, slope)


def _fitted_curve(views: _Views, dense, weight, radius, n_points, knot_spacing,
                  max_gap) -> _Curve:
    """Steps 5 and 6: the curve of the dense points, and the rod pixels off it.

    Without the rounded ends (END_TRIM radii), smoothed and resampled by arc length; every
    rod pixel of the coarse search must lie near the curve, in both images.
    """
    keep = trimmed_ends(dense, END_TRIM * radius)
    dense, weight = dense[keep], weight[keep]
    points, s, gaps, residual = smooth_curve(dense, weight, int(n_points), knot_spacing, max_gap)
    fine_s = np.linspace(s[0], s[-1], max(int((s[-1] - s[0]) / 2e-4), 2) + 1)
    fine = np.column_stack([np.interp(fine_s, s, points[:, c]) for c in range(3)])
    off = [m for cam in views.images
           for m in _off_curve(views.coarse[cam]["rect"],
                               views.rect.project_world(fine, cam), cam)]
    return _Curve(dense, points, s, gaps, residual, off)


def _with_tip_rows(views: _Views, match: _Matching, dense, weight, curve: _Curve,
                   tip_min_angle: float, radius: float, n_points, knot_spacing,
                   max_gap) -> _Curve:
    """The curve of `dense` (weights `weight`) extended beyond its end, rows to `tip_min_angle`.

    Rod seen but not measured: a tip stretch along the epipolar lines cannot be bridged
    (nothing beyond it), so beyond the curve's end the rows down to tip_min_angle are used
    (less precise there, but measured). The extended curve is kept if it reaches farther.
    """
    more, more_weight, _ = _dense_points(views, match, tip_min_angle,
                                         dict.fromkeys(DROP_REASONS, 0))
    if not len(more):
        return curve
    after = int(np.argmin(np.linalg.norm(more - dense[-1], axis=1))) + 1
    if after >= len(more):
        return curve
    dense = np.concatenate([dense, more[after:]])
    weight = np.concatenate([weight, more_weight[after:]])
    longer = _fitted_curve(views, dense, weight, radius, n_points, knot_spacing, max_gap)
    return longer if longer.s[-1] > curve.s[-1] + max_gap else curve


def _length_missing(curve: _Curve, offset: float, length: float | None) -> list[str]:
    """The sentence on a curve more than LENGTH_TOLERANCE shorter than `length` (or none)."""
    reach = curve.s[-1] + offset
    if length is not None and curve.points.size and reach < length - LENGTH_TOLERANCE:
        return [f"the curve reaches {1e3 * (curve.s[-1] + offset):.1f} mm of the rod's "
                f"{1e3 * length:.1f} mm"]
    return []


def _off_curve(rod_pixels: np.ndarray, curve: np.ndarray, camera: str) -> list[str]:
    """Sentences on the coarse rod pixels (rectified, shape (m, 2)) far from the curve."""
    distance, _ = cKDTree(curve).query(rod_pixels)
    off = rod_pixels[distance > OFF_CURVE_PX]
    if len(off) < MIN_OFF_CURVE:
        return []
    return [f"{len(off)} rod pixels of the {camera} image (of {len(rod_pixels)} on the coarse "
            f"copy) lie off the curve, at rectified x {off[:, 0].min():.0f} to "
            f"{off[:, 0].max():.0f}, y {off[:, 1].min():.0f} to {off[:, 1].max():.0f} px"]


def _apparent_radius(rect, rect_points, width, slope) -> float:
    """Radius of the rod from the widths of its runs [m].

    Half the width across the rod at half contrast, in metres at the point's depth (about
    0.87 of the radius for a shaded tube; used only to trim the rounded ends).
    """
    across = width / np.sqrt(1.0 + slope**2)
    return float(np.median(0.5 * across * rect_points[:, 2] / rect.P_left[0, 0]))


def _gray(image: npt.ArrayLike, size: tuple[int, int], camera: str) -> np.ndarray:
    image = np.asarray(image)
    if image.ndim == 3 and image.shape[2] in (3, 4):
        image = cv2.cvtColor(np.ascontiguousarray(image[..., :3]), cv2.COLOR_BGR2GRAY)
    if image.ndim != 2:
        raise ValueError(
            f"expected the {camera} image grey-level (height, width), got shape {image.shape}"
        )
    if (image.shape[1], image.shape[0]) != tuple(size):
        raise ValueError(
            f"images of the wrong size: expected the {camera} image {size[0]} x {size[1]} px "
            f"(the calibration's), got {image.shape[1]} x {image.shape[0]} px"
        )
    if image.dtype != np.uint8:
        image = np.clip(np.rint(image), 0, 255).astype(np.uint8)
    return image


def _coarse_rod(image: np.ndarray, camera: str, rect: Rectifier) -> dict:
    """The rod on a copy reduced COARSE times: levels, rectified positions, border contact."""
    h, w = image.shape
    # every COARSE-th row, averaged over COARSE columns (cheaper than a 2-D area average;
    # the rod, wider than COARSE pixels, is met by the kept rows at any angle)
    small = cv2.resize(image[COARSE // 2 : (h // COARSE) * COARSE : COARSE],
                       (w // COARSE, h // COARSE), interpolation=cv2.INTER_AREA)
    background, sign, half_contrast, noise = rod_polarity_and_threshold(small, min_pixels=20)
    if 2 * half_contrast < max(8.0 * noise, 6.0):
        raise ValueError(
            f"no rod visible in the {camera} image (no contrast): the brightest and darkest "
            f"parts differ from the background ({background:.0f}) by "
            f"{2 * half_contrast:.1f} grey levels, noise {noise:.1f} (on the coarse copy)"
        )
    level = sign * (small.astype(np.float32) - background)
    # the rod's contrast varies along it (shading: down to a tenth of its peak where it
    # turns away from the light), so it is detected at a level set by the noise, not by
    # its brightest part
    detect = min(max(DETECT_NOISE * noise, DETECT_MIN), 0.6 * half_contrast)
    ys, xs = np.nonzero(level > detect)
    touches = bool(
        np.any((ys <= 1) | (xs <= 1) | (ys >= small.shape[0] - 2) | (xs >= small.shape[1] - 2))
    )
    # the rod's level on the full image: the brightest pixel of the coarse rod's blocks
    blocks = image[: small.shape[0] * COARSE, : small.shape[1] * COARSE].reshape(
        small.shape[0], COARSE, small.shape[1], COARSE
    )
    strong = level[ys, xs] > 1.2 * half_contrast
    if np.count_nonzero(strong) < 5:
        strong = np.ones(len(ys), dtype=bool)
    peak = sign * (blocks[ys[strong], :, xs[strong], :].astype(np.float32) - background)
    contrast = float(np.median(peak.reshape(len(peak), -1).max(axis=1)))
    raw = np.column_stack([xs * COARSE + 0.5 * (COARSE - 1), ys * COARSE + COARSE // 2])
    return {
        "background": background,
        "sign": sign,
        "threshold": 0.5 * contrast,
        "detect": min(max(DETECT_NOISE * noise, DETECT_MIN), 0.5 * contrast),
        "rect": rect.rectify_pixels(raw, camera),
        "touches": touches,
    }


def _rectify_and_find(image, camera, rect, coarse, y_lo, y_hi):
    """Rectify row chunks around the rod into a band, and find the rod's crossings in it.

    Each chunk of CHUNK_ROWS rectified rows is rectified only over the columns where the
    coarse rod lies (plus MARGIN). The band (rows y_lo to y_hi, all columns) keeps them for
    the matching; the crossings are found in one pass over the chunks stacked side by side.
    """
    width = (rect.size_left if camera == "left" else rect.size_right)[0]
    background = coarse["background"]
    band = np.full((y_hi - y_lo, width), int(round(background)), dtype=np.uint8)
    pts = coarse["rect"]
    order = np.argsort(pts[:, 1])
    py, px = pts[order, 1], pts[order, 0]
    chunks = []
    for r0 in range(y_lo, y_hi, CHUNK_ROWS):
        r1 = min(r0 + CHUNK_ROWS, y_hi)
        i0, i1 = np.searchsorted(py, [r0 - MARGIN, r1 + MARGIN])
        if i1 <= i0:
            continue
        c0 = int(max(np.floor(px[i0:i1].min()) - MARGIN, 0))
        c1 = int(min(np.ceil(px[i0:i1].max()) + MARGIN + 1, width))
        region = rect.rectify(image, camera, slice(r0, r1), slice(c0, c1),
                              border_value=background)
        band[r0 - y_lo : r1 - y_lo, c0:c1] = region
        chunks.append((r0, r1, c0, c1, region))
    if not chunks:
        return band, Crossings.concatenate([]), 0
    # the chunks stacked: row r of the band, columns c0 .. c1 of its chunk, local background
    stacked = np.full((y_hi - y_lo, max(c[3] - c[2] for c in chunks)),
                      int(round(background)), dtype=np.uint8)
    col0 = np.zeros(y_hi - y_lo, dtype=int)
    local = np.full((y_hi - y_lo, 1), background, dtype=np.float32)
    for r0, r1, c0, c1, region in chunks:
        stacked[r0 - y_lo : r1 - y_lo, : c1 - c0] = region
        col0[r0 - y_lo : r1 - y_lo] = c0
        local[r0 - y_lo : r1 - y_lo] = np.median(region[::8, ::8])
    # runs above the detection level, each narrowed to its own half maximum where it is
    # dimmer than the rod's typical contrast (elsewhere cut at half that contrast)
    found, n_wide = find_crossings(stacked, local, coarse["sign"], coarse["detect"],
                                   link=False, relative=0.5,
                                   max_threshold=coarse["threshold"])
    shift = col0[found.row]
    crossings = Crossings(found.row + y_lo, found.start + shift, found.end + shift,
                          found.x + shift, found.track)
    return band, crossings, n_wide


def _narrow(crossings: Crossings, factor: float) -> tuple[Crossings, int]:
    """The runs at most `factor` times the typical width (+2 px), linked; and how many not.

    Runs much wider than the rod: it lies along the row there (or touches itself).
    """
    if not len(crossings):
        return link_crossings(crossings), 0
    typical = float(np.median(crossings.width))
    wide = crossings.width > factor * typical + 2
    return link_crossings(crossings.take(~wide)), int(np.count_nonzero(wide))


def _tracks(crossings: Crossings, min_angle: float, min_rows: int, dropped: dict) -> list:
    """Tracks (dicts of row, x, width arrays, by row) without the nearly-parallel rows."""
    out = []
    if not len(crossings):
        return out
    max_slope = 1.0 / np.tan(min_angle)
    order = np.lexsort((crossings.row, crossings.track))
    labels = crossings.track[order]
    splits = np.nonzero(np.diff(labels))[0] + 1
    for index in np.split(order, splits):
        row, x, width = crossings.row[index], crossings.x[index], crossings.width[index]
        if len(row) < min_rows:
            dropped["short_track"] += len(row)
            continue
        # the rod's slope in the rectified image, dx/dy, over +-3 rows
        k = min(3, len(row) // 2)
        slope = np.zeros(len(row))
        slope[k:-k] = (x[2 * k :] - x[: -2 * k]) / (row[2 * k :] - row[: -2 * k])
        slope[:k], slope[-k:] = slope[k], slope[-k - 1]
        steep = np.abs(slope) <= max_slope
        dropped["parallel"] += int(np.count_nonzero(~steep))
        if np.count_nonzero(steep) < min_rows:
            dropped["short_track"] += int(np.count_nonzero(steep))
            continue
        out.append({"row": row[steep], "x": x[steep], "width": width[steep],
                    "slope": slope[steep]})
    return out
