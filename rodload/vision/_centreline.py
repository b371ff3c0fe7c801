"""The rod's centreline in one image: sub-pixel samples with their direction across the rod.

The rod is a bright (or dark) line a few pixels wide on a smooth background. Its pixels are
found as in the epipolar pipeline (`rod_polarity_and_threshold` on a reduced copy), and the
centre of each cross-section by Steger's ridge detector: the image smoothed by a Gaussian,
at each rod pixel the Hessian's eigenvector of the most negative eigenvalue (the normal
across the rod) and the sub-pixel offset along it where the first derivative vanishes. The
centre of a symmetric profile (the shaded cylinder, its blur, a binary silhouette once
smoothed) is found without bias.

The smoothed derivatives are computed only at the rod's pixels, from patches of the image
(a few thousand pixels of a 5-megapixel image).

References
----------
C. Steger, "An unbiased detector of curvilinear structures", IEEE Trans. Pattern Anal.
Mach. Intell. 20(2), 113-125, 1998.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field

import cv2
import numpy as np
import numpy.typing as npt
from scipy.spatial import cKDTree

from rodload.vision._matching import rod_polarity_and_threshold

COARSE = 4  # reduction of the copy on which the rod's pixels are found
DETECT_NOISE = 6.0  # rod pixels (coarse): this many times the pixel noise above background
DETECT_MIN = 5.0  # [grey levels] and at least this
MIN_CONTRAST_NOISE = 8.0  # no rod when the contrast is below this many noise levels
SIGMA_FIRST = 1.5  # [px] smoothing of the first pass; kept when the rod is narrow enough
SIGMA_PER_HALF_WIDTH = 0.6  # Steger's condition for a bar profile: sigma >= w / sqrt(3)
PIXEL_REACH = 0.6  # [px] a ridge centre this near a pixel's centre (per axis) is its sample
LOCAL_PEAK = 3  # [coarse px] reach of the local peak contrast
LOCAL_BACKGROUND = 15  # [coarse px] window of the background's local level (a median)
UNEVEN_NOISE = 3.0  # a backdrop whose local level strays more noise levels is uneven
WIDE_STEP = 1.4  # a rod locally this many times wider than its sigma suits: a finer pass
WIDE_REACH = 12  # [px] reach of the local half-width (the widest rod's half-width)
BLOB_HALF_WIDTHS = 5.0  # a region this many median half-widths deep is no rod ...
BLOB_MIN_PX = 8.0  # [px] ... and at least this deep
SPECK_FRACTION = 0.02  # on an uneven backdrop, regions below this of the largest are specks
MIN_SPECK = 3  # connected coarse rod regions smaller than this [coarse px] are noise
BORDER_REACH = 64  # [px] rod pixels at the image's border continue this far beyond it
MIN_WIDTH_PX = 1.5  # [px] narrowest rod in a silhouette whose centre the ridge finds: its
#   width at half contrast measures 1.8 to 3.5 px on silhouettes 2 to 3.7 px wide
#   (tests/test_curve_reconstruction.py's biplane), 1.0 px on one 1.14 px wide


@dataclass(frozen=True)
class Centreline2D:
    """The rod's centreline samples in one image.

    Attributes
    ----------
    points : ndarray, shape (n, 2)
        Sub-pixel centre points (x, y) [px] (docs/conventions.md pixel coordinates), in no
        particular order.
    normals : ndarray, shape (n, 2)
        Unit normal across the rod at each point.
    strength : ndarray, shape (n,)
        Ridge strength (minus the second derivative across the rod) [grey levels / px^2].
    half_width : float
        Apparent half-width of the rod [px] (pixels above half its contrast).
    sigma : float
        Gaussian smoothing used [px].
    coarse_mask : ndarray of bool, shape (height // COARSE, width // COARSE)
        Rod pixels on the reduced copy.
    border : ndarray, shape (m, 2)
        Rod pixels that touch the image border (x, y) [px]; empty when none does.
    rod_pixels : ndarray, shape (k, 2)
        Full-resolution pixels of the rod (above 0.3 of its local peak contrast and the
        detection threshold) (x, y) [px]: the rod's body, including where it has no ridge
        samples (a self-crossing, a stretch that runs along itself in the view).
    local_half_width : ndarray, shape (n,) or None
        The rod's apparent half-width where each sample lies [px] (it varies along the rod
        with the distance from the camera); None: `half_width` everywhere.
    blob_pixels : ndarray, shape (j, 2)
        Full-resolution pixels (x, y) [px] of regions far wider than the rod, left out of
        it (the clamp's block, a mount): what hides the rod there.
    binary : bool
        The image is a silhouette (two grey levels about the rod): its samples' errors are
        the edge quantisation's, which vary along the rod, not noise.
    image_size : tuple of int
        (width, height) [px].
    """

    points: np.ndarray
    normals: np.ndarray
    strength: np.ndarray
    half_width: float
    sigma: float
    coarse_mask: np.ndarray
    border: np.ndarray
    image_size: tuple[int, int]
    rod_pixels: np.ndarray = field(default_factory=lambda: np.zeros((0, 2)))
    binary: bool = False
    local_half_width: np.ndarray | None = None
    blob_pixels: np.ndarray = field(default_factory=lambda: np.zeros((0, 2)))

    @property
    def coarse(self) -> int:
        """Reduction of `coarse_mask` against the image."""
        return COARSE


class RodTooThin(ValueError):
    """The rod in a silhouette is narrower than MIN_WIDTH_PX: no centre to find (bad input)."""


def gray_image(image: npt.ArrayLike, view: str) -> np.ndarray:
    """An image as 8-bit grey levels, shape (height, width); ValueError names the view."""
    image = np.asarray(image)
    if image.ndim == 3 and image.shape[2] in (3, 4):
        image = cv2.cvtColor(np.ascontiguousarray(image[..., :3]), cv2.COLOR_BGR2GRAY)
    if image.ndim != 2:
        raise ValueError(f"view {view!r}: expected a grey-level image (height, width), got shape "
                         f"{image.shape}")
    if image.dtype == bool:
        image = image.astype(np.uint8) * 255
    elif image.dtype != np.uint8:
        image = np.clip(np.rint(image), 0, 255).astype(np.uint8)
    return image


MEMO_SIZE = 8
"""Centrelines kept by `centreline_from_image`, the latest last: the reconstruction, the image
fit and the image bound of one stereo case each extract every view's centreline from the
same images."""
_MEMO: dict[tuple, Centreline2D] = {}


def _digest(array: np.ndarray) -> tuple:
    """An array's shape, dtype and a BLAKE2b digest of its bytes (the memo's key)."""
    import hashlib

    array = np.ascontiguousarray(array)
    return (array.shape, array.dtype.str,
            hashlib.blake2b(memoryview(array).cast("B"), digest_size=16).digest())


def _copy(line: Centreline2D) -> Centreline2D:
    """The centreline with copies of its arrays (a caller may change the ones it is given)."""
    return dataclasses.replace(line, **{f.name: getattr(line, f.name).copy()
                                        for f in dataclasses.fields(line)
                                        if isinstance(getattr(line, f.name), np.ndarray)})


def centreline_from_image(image: npt.ArrayLike, mask: npt.ArrayLike | None = None,
                          view: str = "image") -> Centreline2D:
    """The rod's sub-pixel centreline samples in one grey or binary image.

    A pure function of the image and the mask: the last `MEMO_SIZE` results are kept, keyed
    by a digest of the image's and the mask's bytes, and a copy is returned for the same
    input (failures are not kept: they raise again).

    Parameters
    ----------
    image : array_like, shape (height, width)
        8-bit grey levels (a binary silhouette as 0/255 or bool).
    mask : array_like of bool, shape (height, width), optional
        Region of interest: only pixels where it is true can be rod.
    view : str
        Name of the view, for messages.

    Returns
    -------
    Centreline2D

    Raises
    ------
    RodTooThin
        The rod in a silhouette is narrower than MIN_WIDTH_PX.
    ValueError
        No rod visible (its contrast is not above the noise), or a mask of the wrong shape.
    """
    image = np.asarray(image)
    if image.dtype.kind not in "biuf" or (mask is not None
                                          and np.asarray(mask).dtype.kind not in "biuf"):
        return _centreline(image, mask, view)  # no bytes to key it by: the checks' message
    key = (view, _digest(image), None if mask is None else _digest(np.asarray(mask)))
    line = _MEMO.pop(key, None)
    if line is None:
        line = _centreline(image, mask, view)
    _MEMO[key] = line  # the latest last
    while len(_MEMO) > MEMO_SIZE:
        _MEMO.pop(next(iter(_MEMO)))
    return _copy(line)


def _centreline(image: np.ndarray, mask, view: str) -> Centreline2D:
    """`centreline_from_image` computed (no memo)."""
    img = gray_image(image, view)
    h, w = img.shape
    if mask is not None:
        mask = np.asarray(mask, dtype=bool)
        if mask.shape != img.shape:
            raise ValueError(f"view {view!r}: expected a mask of the image's shape {img.shape}, "
                             f"got {mask.shape}")
    hc, wc = h // COARSE, w // COARSE
    # every COARSE-th row, averaged over COARSE columns (a quarter of a 2-D area average's
    # work; the rod, wider than COARSE pixels, is met by the kept rows at any angle)
    small = cv2.resize(img[COARSE // 2: hc * COARSE: COARSE, : wc * COARSE], (wc, hc),
                       interpolation=cv2.INTER_AREA)
    background, sign, half_contrast, noise = rod_polarity_and_threshold(small, min_pixels=20)
    # an uneven backdrop (a lighting gradient, a texture): where the background's local
    # level (a median over LOCAL_BACKGROUND coarse pixels, which the rod covers a small part
    # of) differs from the median level by more than the rod's detection margin allows,
    # the rod is told from the background by the local level instead
    # (a binary silhouette's backdrop is one level: what stands out there is no backdrop
    # but a blob, such as the clamp's block, which the blob test below removes)
    binary = _is_binary(img)
    local_bg = None if binary else _local_background(small, background, noise)
    if local_bg is not None:
        flat = np.clip(small.astype(np.int16) - local_bg + 128, 0, 255).astype(np.uint8)
        _, sign, half_contrast, noise = rod_polarity_and_threshold(flat, min_pixels=20)
        # the backdrop's texture finer than the median's window counts as noise here
        rest = flat.astype(np.float32) - 128.0
        noise = max(noise, 1.4826 * float(np.median(np.abs(rest - np.median(rest)))))
        small, background = flat, 128.0
    if 2 * half_contrast < max(MIN_CONTRAST_NOISE * noise, 6.0):
        raise ValueError(f"view {view!r}: no rod visible (no contrast): the brightest and "
                         f"darkest parts differ from the background ({background:.0f}) by "
                         f"{2 * half_contrast:.1f} grey levels, noise {noise:.1f}")
    detect = min(max(DETECT_NOISE * noise, DETECT_MIN), 0.6 * half_contrast)
    # rod pixels: sign * (level - background) > detect; the background is a whole grey
    # level, so this is a comparison of the 8-bit levels with a whole threshold
    above = int(np.floor(detect)) + 1  # [grey levels] from the background
    bg = int(background)  # above >= 1: both thresholds are 8-bit levels
    coarse_mask = small >= bg + above if sign > 0 else small <= bg - above
    if mask is not None:
        m = cv2.resize(mask[: hc * COARSE, : wc * COARSE].astype(np.uint8), (wc, hc),
                       interpolation=cv2.INTER_NEAREST).astype(bool)
        coarse_mask &= m
    # the work below is on the rod's bounding box on the reduced copy, with a margin that
    # holds the dilations (the grown mask, the local peak): the same as on the whole copy
    rows = np.flatnonzero(coarse_mask.any(axis=1))
    cols = np.flatnonzero(coarse_mask.any(axis=0))
    if len(rows) == 0:
        raise ValueError(f"view {view!r}: no rod visible (no pixels above the background)")
    pad = LOCAL_PEAK + 2
    y0, y1 = max(rows[0] - pad, 0), min(rows[-1] + pad + 1, hc)
    x0, x1 = max(cols[0] - pad, 0), min(cols[-1] + pad + 1, wc)
    box = coarse_mask[y0:y1, x0:x1]
    n_lab, labels, stats, _ = cv2.connectedComponentsWithStats(box.astype(np.uint8), 8)
    keep = np.zeros(n_lab, dtype=bool)
    keep[1:] = stats[1:, cv2.CC_STAT_AREA] >= MIN_SPECK
    if local_bg is not None and n_lab > 2:
        # on an uneven backdrop its brightest spots pass too: specks far smaller than the rod
        keep[1:] &= (stats[1:, cv2.CC_STAT_AREA]
                     >= SPECK_FRACTION * stats[1:, cv2.CC_STAT_AREA].max())
    box = keep[labels]
    coarse_mask = np.zeros((hc, wc), dtype=bool)
    coarse_mask[y0:y1, x0:x1] = box
    ys, xs = np.nonzero(box)
    if len(ys) == 0:
        raise ValueError(f"view {view!r}: no rod visible (no pixels above the background)")
    ys, xs = ys + y0, xs + x0
    edge = (ys == 0) | (xs == 0) | (ys == hc - 1) | (xs == wc - 1)
    border = np.column_stack([xs[edge], ys[edge]]).astype(float) * COARSE + 0.5 * (COARSE - 1)

    # the full-resolution pixels of the coarse rod, grown by one coarse pixel
    grown = cv2.dilate(box.astype(np.uint8), np.ones((3, 3), np.uint8)).astype(bool)
    cy, cx = np.nonzero(grown)
    d = np.arange(COARSE)
    py = ((cy + y0)[:, None, None] * COARSE + d[None, :, None]).repeat(COARSE, 2).ravel()
    px = ((cx + x0)[:, None, None] * COARSE + d[None, None, :]).repeat(COARSE, 1).ravel()
    level = np.float32(background)
    if local_bg is not None:  # the local level, per coarse pixel, on the full image's scale
        level = (local_bg[np.minimum(py // COARSE, hc - 1), np.minimum(px // COARSE, wc - 1)]
                 .astype(np.float32))
    values = sign * (img[py, px].astype(np.float32) - level)
    # the rod's peak level: the brightest pixel of each coarse rod pixel, median over them
    block_max = values.reshape(len(cy), -1).max(axis=1)
    inside = box[cy, cx]
    peak = float(np.median(block_max[inside])) if np.any(inside) else float(block_max.max())
    # the rod's brightness varies along it (its shading turns with its direction: a stretch
    # seen end-on, along the line of sight, can be half as bright): the thresholds below
    # follow the local peak, the brightest pixel within LOCAL_PEAK coarse pixels
    grid = np.zeros(box.shape, np.float32)
    grid[cy, cx] = block_max
    size = 2 * LOCAL_PEAK + 1
    local = cv2.dilate(grid, np.ones((size, size), np.uint8))[cy, cx]
    local = np.repeat(np.minimum(local, peak), COARSE * COARSE)
    half = 0.5 * local
    above = values > half
    if mask is not None:
        above &= mask[py, px]
    n_half = int(np.count_nonzero(above))
    cand = values > np.maximum(0.3 * local, detect)
    if mask is not None:
        cand &= mask[py, px]
    rod_pixels = np.column_stack([px[cand], py[cand]]).astype(float)
    local_half, blob = _local_half_width(py, px, above, (h, w))
    blob_pixels = np.column_stack([px[blob & cand], py[blob & cand]]).astype(float)
    if np.any(blob):
        # far wider than the rod anywhere (the clamp's block, a mount, a blot): not rod
        cand &= ~blob
        coarse_mask[(py[blob] // COARSE).clip(0, hc - 1), (px[blob] // COARSE).clip(0, wc - 1)] \
            = False
        # a blob at the image's border (the clamp's block) is no rod running off it
        at = np.rint((border - 0.5 * (COARSE - 1)) / COARSE).astype(int)
        border = border[coarse_mask[at[:, 1].clip(0, hc - 1), at[:, 0].clip(0, wc - 1)]]
        rod_pixels = np.column_stack([px[cand], py[cand]]).astype(float)
    local_half = local_half[cand]
    py, px, rel = py[cand], px[cand], local[cand] / peak

    sigma = SIGMA_FIRST
    pts, nrm, strength = _steger(img, sign, py, px, sigma, rel)
    length = float(np.sum(np.max(np.abs(nrm), axis=1))) if len(pts) else 0.0
    half_width = 0.5 * n_half / length if length > 0 else float("nan")
    want = SIGMA_PER_HALF_WIDTH * half_width
    if np.isfinite(want) and want > 1.15 * sigma:
        sigma = float(want)
        pts, nrm, strength = _steger(img, sign, py, px, sigma, rel)
    # where the rod looks much wider than its median (a stretch near the camera), that
    # sigma is too small for Steger's condition: the smoothed profile there has a flat top
    # and two ridges along its edges instead of one at its centre. Those pixels' samples
    # come from a pass whose sigma follows the local half-width (in steps of WIDE_STEP)
    level = np.floor(np.log(np.maximum(SIGMA_PER_HALF_WIDTH * local_half / sigma, 1.0))
                     / np.log(WIDE_STEP)).astype(int)
    if np.any(level > 0) and len(pts):
        keep = _samples_of_level(pts, py, px, level, 0)
        parts = [(pts[keep], nrm[keep], strength[keep])]
        for k in np.unique(level[level > 0]):
            sel = level == k
            q = _steger(img, sign, py[sel], px[sel], sigma * WIDE_STEP**k, rel[sel])
            parts.append(q)
        pts, nrm, strength = (np.concatenate([p[i] for p in parts]) for i in range(3))
    # a silhouette's rod width: its apparent width (above, at half contrast: the
    # silhouette's). (A grey image's blur spreads even a rod of 1.1 px over enough pixels
    # for the ridge to find its centre, and its shading makes the width at half contrast
    # narrower than the rod: no limit there.)
    width = 2.0 * half_width
    if binary and width < MIN_WIDTH_PX:
        raise RodTooThin(f"view {view!r}: the rod is {width:.2f} px wide in the "
                         f"silhouette, narrower than the {MIN_WIDTH_PX:g} px the "
                         f"centreline needs: a camera nearer the rod, a longer lens or a "
                         f"finer sensor is needed")
    if len(pts) < 4:
        raise ValueError(f"view {view!r}: no rod centreline found ({len(pts)} ridge points)")
    # each sample's local half-width: its nearest rod pixel's
    near = cKDTree(np.column_stack([px, py])).query(pts)[1]
    return Centreline2D(points=pts, normals=nrm, strength=strength, half_width=half_width,
                        sigma=sigma, coarse_mask=coarse_mask, border=border,
                        image_size=(w, h), rod_pixels=rod_pixels,
                        binary=bool(len(np.unique(values)) <= 2),
                        local_half_width=local_half[near], blob_pixels=blob_pixels)


def _local_half_width(py: np.ndarray, px: np.ndarray, above: np.ndarray,
                      size: tuple[int, int] | None = None):
    """Each pixel's local half-width of the rod [px], and which pixels are of a blob.

    The half-width: the largest distance to the rod's edge (the distance transform of the
    pixels above half the local peak) within WIDE_REACH px of the pixel, plus half a pixel.
    A blob: a region more than BLOB_HALF_WIDTHS times the median half-width deep (and
    BLOB_MIN_PX) and its surroundings to sqrt(2) times that depth (a rectangular block's
    corners): no stretch of rod, seen end-on or crossing itself, is that much wider than the
    rod. Where the pixels reach the image's border (of `size`, (height, width)), they are
    continued beyond it by BORDER_REACH px: a block cut by the border is as deep as it is,
    not as its part in view.
    """
    if not np.any(above):
        return np.zeros(len(py)), np.zeros(len(py), dtype=bool)
    x0, y0 = int(px.min()), int(py.min())
    x1, y1 = int(px.max()), int(py.max())
    core = np.zeros((y1 - y0 + 1, x1 - x0 + 1), np.uint8)
    core[py[above] - y0, px[above] - x0] = 1
    h, w = size if size is not None else (y1 + 2, x1 + 2)
    top, left = BORDER_REACH * (y0 == 0), BORDER_REACH * (x0 == 0)
    bottom, right = BORDER_REACH * (y1 == h - 1), BORDER_REACH * (x1 == w - 1)
    grid = cv2.copyMakeBorder(core, top, bottom, left, right, cv2.BORDER_REPLICATE)
    grid = cv2.copyMakeBorder(grid, 1, 1, 1, 1, cv2.BORDER_CONSTANT, value=0)
    dist = cv2.distanceTransform(grid, cv2.DIST_L2, 3)
    at = (py - y0 + top + 1, px - x0 + left + 1)
    size = 2 * WIDE_REACH + 1
    wide = cv2.dilate(dist, np.ones((size, size), np.uint8))
    local = wide[at].astype(float) + 0.5
    # the rod's typical half-width: the median depth along the medial axes (a blob's
    # medial axis is short beside the rod's)
    axis = (dist > 0) & (dist >= cv2.dilate(dist, np.ones((3, 3), np.uint8)))
    typical = float(np.median(dist[axis])) + 0.5
    deep = max(BLOB_HALF_WIDTHS * typical, BLOB_MIN_PX)
    blob = np.zeros(len(py), dtype=bool)
    if dist.max() > deep:
        # grown by sqrt(2) times the depth: a rectangular block's corners, which lie that
        # far from its core, are no rod either
        r = int(np.ceil(np.sqrt(2.0) * deep)) + 1
        core = (dist > deep).astype(np.uint8)
        grown = cv2.dilate(core, cv2.getStructuringElement(cv2.MORPH_ELLIPSE,
                                                           (2 * r + 1, 2 * r + 1)))
        blob = grown[at].astype(bool)
    return local, blob


def _samples_of_level(pts: np.ndarray, py: np.ndarray, px: np.ndarray, level: np.ndarray,
                      k: int) -> np.ndarray:
    """Which samples `pts` lie on a pixel of `level` k (their pixel: the nearest one)."""
    index = {(int(y), int(x)): i for i, (y, x) in enumerate(zip(py, px, strict=True))}
    near = np.rint(pts).astype(int)
    return np.array([level[index[(y, x)]] == k if (y, x) in index else True
                     for x, y in near], dtype=bool)


def _is_binary(img: np.ndarray) -> bool:
    """Whether an 8-bit image has two grey levels or fewer (a silhouette).

    Every pixel is its minimum or its maximum: a few passes over the bytes (a histogram
    of a 5-megapixel image widens every byte to an integer first).
    """
    if img.size == 0:
        return True
    lo, hi = int(img.min()), int(img.max())
    if hi - lo <= 1:
        return True
    return not bool(np.any((img != lo) & (img != hi)))


def _local_background(small: np.ndarray, background: float, noise: float):
    """The background's local level on the reduced copy (int16), or None where it is even.

    A median over LOCAL_BACKGROUND x LOCAL_BACKGROUND coarse pixels; None when it stays
    within UNEVEN_NOISE noise levels (and 2 grey levels) of the median level everywhere,
    so an even backdrop is thresholded on its single level as it always was.
    """
    k = min(LOCAL_BACKGROUND, 2 * (min(small.shape) // 2) - 1)
    if k < 3:
        return None
    local = cv2.medianBlur(small, k).astype(np.int16)
    if np.max(np.abs(local - background)) <= max(UNEVEN_NOISE * noise, 2.0):
        return None
    return local


def _kernels(sigma: float) -> tuple[int, np.ndarray]:
    """Gaussian derivative kernels (gx, gy, gxx, gxy, gyy) as patch weights, shape (k*k, 5)."""
    r = int(np.ceil(3.0 * sigma))
    x = np.arange(-r, r + 1, dtype=float)
    g = np.exp(-0.5 * (x / sigma) ** 2)
    g /= g.sum()
    g1 = x / sigma**2 * g  # correlation weights of d/dx: the patch is I(x + u)
    g2 = (x**2 / sigma**4 - 1 / sigma**2) * g
    g1 -= g1.mean()  # no response to a constant (the sampled kernel's small offset)
    g2 -= g2.mean()
    # patch[row, col]: the y offset runs along rows, the x offset along columns
    k = np.stack([np.outer(g, g1), np.outer(g1, g), np.outer(g, g2), np.outer(g1, g1),
                  np.outer(g2, g)], axis=-1)
    return r, k.reshape(-1, 5).astype(np.float32)


def _steger(img: np.ndarray, sign: float, py: np.ndarray, px: np.ndarray, sigma: float,
            rel: np.ndarray):
    """Ridge points among the pixels (py, px): sub-pixel centres, normals and strengths.

    ``rel``: each pixel's local peak contrast relative to the rod's (the strength needed
    scales with it).
    """
    r, k = _kernels(sigma)
    h, w = img.shape
    # each pixel's (2r + 1)^2 patch: a window of the image where it lies r pixels or more
    # inside, else gathered with the rows and columns clipped to the image (edge pixels
    # repeated)
    size = 2 * r + 1
    patches = np.empty((len(py), size * size), np.float32)
    inner = (py >= r) & (py < h - r) & (px >= r) & (px < w - r)
    windows = np.lib.stride_tricks.sliding_window_view(img, (size, size))
    patches[inner] = windows[py[inner] - r, px[inner] - r].reshape(-1, size * size)
    if not inner.all():
        off = np.arange(-r, r + 1)
        rows = np.clip(py[~inner, None] + off[None, :], 0, h - 1)
        cols = np.clip(px[~inner, None] + off[None, :], 0, w - 1)
        patches[~inner] = img[rows[:, :, None], cols[:, None, :]].reshape(-1, size * size)
    gx, gy, gxx, gxy, gyy = (sign * (patches @ k)).T
    # Hessian eigen-decomposition: the most negative eigenvalue is across the rod
    tr = 0.5 * (gxx + gyy)
    det_root = np.sqrt(0.25 * (gxx - gyy) ** 2 + gxy**2)
    lam = tr - det_root
    nx = gxy
    ny = lam - gxx
    swap = np.abs(gxx - lam) < np.abs(gyy - lam)  # better-conditioned of the two forms
    nx = np.where(swap, lam - gyy, nx)
    ny = np.where(swap, gxy, ny)
    norm = np.hypot(nx, ny)
    ok = (lam < 0) & (norm > 0)
    nx = np.where(ok, nx / np.where(norm > 0, norm, 1), 0)
    ny = np.where(ok, ny / np.where(norm > 0, norm, 1), 0)
    # second derivative across and offset to the ridge centre (Steger 1998, Eq. (16))
    dnn = nx * nx * gxx + 2 * nx * ny * gxy + ny * ny * gyy
    with np.errstate(divide="ignore", invalid="ignore"):
        t = -(nx * gx + ny * gy) / dnn
    # the centre within this pixel (a little more: a centre on a pixel border, as of a
    # straight binary bar of even width, is kept from both sides rather than from neither)
    ok &= (dnn < 0) & (np.abs(t * nx) <= PIXEL_REACH) & (np.abs(t * ny) <= PIXEL_REACH)
    # the ridge must be clearly curved: a tenth of the strongest, against noise and flat areas
    if np.any(ok):
        ok &= -dnn > 0.1 * np.percentile(-dnn[ok] / rel[ok], 90) * rel
    pts = np.column_stack([px[ok] + t[ok] * nx[ok], py[ok] + t[ok] * ny[ok]])
    nrm = np.column_stack([nx[ok], ny[ok]])
    return pts, nrm, -dnn[ok]
