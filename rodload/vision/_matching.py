"""The rod in rectified rows: crossings, tracks along the curve, ZNCC sub-pixel matching."""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np
import numpy.typing as npt
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components

SUBPIXEL_METHODS = ("parabola", "gaussian")


@dataclass(frozen=True)
class Crossings:
    """Where the rod crosses the rows of one (rectified) image.

    Attributes
    ----------
    row : ndarray of int, shape (m,)
        Image row of each crossing [px], in the coordinates of the full image.
    start, end : ndarray of int, shape (m,)
        The run of rod pixels is the columns ``start <= col < end`` [px].
    x : ndarray, shape (m,)
        Sub-pixel column of the crossing's centre [px] (centroid above the threshold).
    track : ndarray of int, shape (m,)
        Label of the track (a stretch of the curve met once per row) of each crossing;
        -1 before :func:`link_crossings`.
    """

    row: np.ndarray
    start: np.ndarray
    end: np.ndarray
    x: np.ndarray
    track: np.ndarray

    @property
    def width(self) -> np.ndarray:
        """Width of each run [px], shape (m,)."""
        return self.end - self.start

    def __len__(self) -> int:
        return len(self.row)

    def take(self, index: npt.ArrayLike) -> Crossings:
        """The crossings selected by an index or a boolean mask."""
        return Crossings(*(getattr(self, k)[index] for k in ("row", "start", "end", "x",
                                                              "track")))

    @staticmethod
    def concatenate(parts: list[Crossings]) -> Crossings:
        """Crossings of several regions, ordered by row then column, tracks unset."""
        if not parts:
            empty = np.zeros(0, dtype=int)
            return Crossings(empty, empty, empty, np.zeros(0), empty)
        fields = [np.concatenate([getattr(p, k) for p in parts])
                  for k in ("row", "start", "end", "x")]
        order = np.lexsort((fields[1], fields[0]))
        return Crossings(*(f[order] for f in fields), np.full(len(order), -1))


def rod_polarity_and_threshold(
    image: npt.ArrayLike, min_pixels: int = 20
) -> tuple[float, float, float, float]:
    """Background level, sign of the rod's contrast, threshold and noise of an image.

    The background is the median grey level (the rod covers a small part of the view); the
    rod's level is the brightest (or darkest) level reached by at least `min_pixels` pixels;
    the rod is whichever of the two reaches farther from the background (bright on dark, or
    dark on bright); the threshold is half the contrast.

    Parameters
    ----------
    image : array_like, shape (height, width)
        Grey-level image (8-bit, or values in [0, 255]).
    min_pixels : int
        Fewest pixels that make the rod's level.

    Returns
    -------
    background, sign, threshold, noise : float
        ``sign * (image - background) > threshold`` marks the rod; ``noise`` is the
        standard deviation of the pixel noise [grey levels], from differences along rows.
    """
    image = np.asarray(image)
    if image.ndim != 2:
        raise ValueError(
            f"expected a grey-level image of shape (height, width), got {image.shape}"
        )
    if image.dtype == np.uint8 and image.size < 2**24:
        # OpenCV's histogram (float32 counts, exact below 2^24 pixels), faster than bincount
        hist = cv2.calcHist([np.ascontiguousarray(image)], [0], None, [256], [0, 256])
        counts = np.cumsum(hist.ravel().astype(np.int64))
    else:
        levels = image.ravel() if image.dtype == np.uint8 else np.clip(
            np.rint(image), 0, 255).astype(np.intp).ravel()
        counts = np.cumsum(np.bincount(levels, minlength=256))
    total = counts[-1]
    background = float(np.searchsorted(counts, 0.5 * total))
    low = float(np.searchsorted(counts, min_pixels))
    high = float(np.searchsorted(counts, total - min_pixels))
    sign = 1.0 if high - background >= background - low else -1.0
    contrast = (high - background) if sign > 0 else (background - low)
    step = np.diff(image[:: max(image.shape[0] // 32, 1)].astype(np.float32), axis=1).ravel()
    noise = float(np.median(np.abs(step - np.median(step))) * 1.4826 / np.sqrt(2.0))
    return background, sign, 0.5 * float(contrast), noise


def find_crossings(
    image: npt.ArrayLike,
    background: float | npt.ArrayLike,
    sign: float,
    threshold: float,
    row0: int = 0,
    col0: int = 0,
    max_width: float | None = None,
    link: bool = True,
    relative: float | None = None,
    max_threshold: float | None = None,
) -> tuple[Crossings, int]:
    """Runs of rod pixels in every row and their sub-pixel centres.

    A run is a stretch of a row where ``sign * (image - background) > threshold``; its centre
    is the centroid of the part above the threshold (unbiased for a symmetric profile). Runs
    wider than `max_width` (the rod nearly along the row) are dropped. With ``link=True`` the
    runs are linked into tracks by :func:`link_crossings`.

    Parameters
    ----------
    image : array_like, shape (height, width)
        Rectified grey-level image, or a region of it.
    background : float or array_like, shape (height, 1)
        Background level (one per row if an array).
    sign, threshold : float
        From :func:`rod_polarity_and_threshold`.
    row0, col0 : int
        Position of the region's top-left pixel in the full image [px].
    max_width : float, optional
        Widest run kept [px]; no limit if None.
    link : bool
        Whether to label the tracks.
    relative : float, optional
        If given, each run found above `threshold` (then a low detection level) is narrowed
        to its pixels above `relative` times its own peak (e.g. 0.5: the local half
        maximum), so that the rod is found, with the same relative width, where its
        contrast varies along its length (shading); None keeps the single `threshold`.
    max_threshold : float, optional
        With `relative`, the narrowing level never exceeds this (e.g. the half contrast
        of the rod's bright parts, so that those are cut as with a single threshold).

    Returns
    -------
    crossings : Crossings
        The runs, ordered by row then column (tracks -1 if not linked).
    n_wide : int
        Number of runs dropped as wider than `max_width`.
    """
    image = np.asarray(image)
    if image.ndim != 2:
        raise ValueError(
            f"expected a grey-level image of shape (height, width), got {image.shape}"
        )
    height, width = image.shape
    level = (sign * (image.astype(np.float32) - np.float32(background))) - np.float32(threshold)
    mask = level > 0
    rows_s, starts, ends = _runs(mask)
    if relative is not None and len(starts):
        # each run's own peak above the background; keep its pixels above relative * peak
        signal = level + np.float32(threshold)
        flat = np.concatenate([signal.ravel(), np.zeros(1, np.float32)])
        bounds = np.column_stack([rows_s * width + starts, rows_s * width + ends]).ravel()
        peak = np.maximum.reduceat(flat, bounds)[::2] * np.float32(relative)
        if max_threshold is not None:
            peak = np.minimum(peak, np.float32(max_threshold))
        step = np.zeros((height, width + 1), dtype=np.float32)
        np.add.at(step, (rows_s, starts), peak)
        np.add.at(step, (rows_s, ends), -peak)
        local = np.cumsum(step, axis=1)[:, :width]
        level = signal - local
        mask &= level > 0
        rows_s, starts, ends = _runs(mask)
    widths = ends - starts
    n_wide = 0
    if max_width is not None:
        keep = widths <= max_width
        n_wide = int(np.count_nonzero(~keep))
        rows_s, starts, ends, widths = rows_s[keep], starts[keep], ends[keep], widths[keep]
    # centroid of the part above the threshold, by cumulative sums along the rows
    weight = np.where(mask, level, np.float32(0.0)).astype(np.float64)
    cw = np.zeros((height, width + 1))
    cxw = np.zeros((height, width + 1))
    np.cumsum(weight, axis=1, out=cw[:, 1:])
    np.cumsum(weight * np.arange(width), axis=1, out=cxw[:, 1:])
    total = cw[rows_s, ends] - cw[rows_s, starts]
    centre = (cxw[rows_s, ends] - cxw[rows_s, starts]) / np.maximum(total, 1e-12)
    crossings = Crossings(rows_s + row0, starts + col0, ends + col0, centre + col0,
                          np.full(len(rows_s), -1))
    return (link_crossings(crossings) if link else crossings), n_wide


def _runs(mask: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Row, start and end (exclusive) of the runs of True in each row of a 2-D mask."""
    padded = np.zeros((mask.shape[0], mask.shape[1] + 2), dtype=np.int8)
    padded[:, 1:-1] = mask
    edges = np.diff(padded, axis=1)
    rows_s, starts = np.nonzero(edges == 1)
    _, ends = np.nonzero(edges == -1)  # runs are [start, end)
    return rows_s, starts, ends


def link_crossings(crossings: Crossings) -> Crossings:
    """The crossings with their tracks: runs linked where they overlap one-to-one.

    Runs in consecutive rows that overlap each other, and no other run, belong to the same
    track; where a run meets two runs of the next row (the curve turns back along the rows,
    or two stretches touch) the tracks end.

    Parameters
    ----------
    crossings : Crossings
        Runs ordered by row then column.

    Returns
    -------
    Crossings
        The same runs with ``track`` labels 0, 1, ...
    """
    rows, starts, ends = crossings.row, crossings.start, crossings.end
    n = len(rows)
    if n == 0:
        return crossings
    width = int(ends.max()) + 1
    rows = rows - rows.min()
    key_start = rows * (width + 1) + starts
    key_end = rows * (width + 1) + ends
    # runs of row r+1 overlapping [start, end): end' > start and start' < end
    lo = np.searchsorted(key_end, (rows + 1) * (width + 1) + starts, side="right")
    hi = np.searchsorted(key_start, (rows + 1) * (width + 1) + ends, side="left")
    n_down = np.maximum(hi - lo, 0)
    n_up = np.zeros(n, dtype=int)
    has_one = n_down == 1
    np.add.at(n_up, lo[n_down > 0], 1)  # the first overlapped run below
    # count every overlapped run below, not only the first
    multi = np.nonzero(n_down > 1)[0]
    for i in multi:
        n_up[lo[i] + 1 : hi[i]] += 1
    source = np.nonzero(has_one)[0]
    target = lo[source]
    one_to_one = n_up[target] == 1
    source, target = source[one_to_one], target[one_to_one]
    graph = coo_matrix((np.ones(len(source)), (source, target)), shape=(n, n))
    _, labels = connected_components(graph, directed=False)
    return Crossings(crossings.row, crossings.start, crossings.end, crossings.x, labels)


def zncc_scores(template: npt.ArrayLike, search: npt.ArrayLike) -> np.ndarray:
    """Zero-mean normalised cross-correlation of row profiles at every integer offset.

    Paper Eq. (3): the error ``min over alpha, beta`` of the normalised squared difference
    between ``alpha * search(y - beta)`` and ``template(y)`` is smallest where the
    zero-mean normalised correlation of the two is largest.

    Parameters
    ----------
    template : array_like, shape (n_rows, w)
        Profiles to find (one per row).
    search : array_like, shape (n_rows, w + 2 m)
        Profiles to search, centred where the template is expected.

    Returns
    -------
    scores : ndarray, shape (n_rows, 2 m + 1)
        Score of the template placed at offset ``j - m`` from the centre, in [-1, 1].
    """
    template = np.asarray(template, dtype=float)
    search = np.asarray(search, dtype=float)
    if template.ndim != 2 or search.ndim != 2 or template.shape[0] != search.shape[0]:
        raise ValueError(
            "expected template (n_rows, w) and search (n_rows, w + 2 m) profiles, got "
            f"{template.shape} and {search.shape}"
        )
    w = template.shape[1]
    if search.shape[1] < w or (search.shape[1] - w) % 2:
        raise ValueError(
            f"expected search profiles longer than the template by an even number, got "
            f"{search.shape[1]} for a template of {w}"
        )
    t = template - template.mean(axis=1, keepdims=True)
    t /= np.maximum(np.linalg.norm(t, axis=1, keepdims=True), 1e-12)
    windows = np.lib.stride_tricks.sliding_window_view(search, w, axis=1)  # (n, 2m+1, w)
    s = windows - windows.mean(axis=2, keepdims=True)
    norm = np.maximum(np.linalg.norm(s, axis=2), 1e-12)
    return np.einsum("njw,nw->nj", s, t) / norm


def subpixel_peak(
    scores: npt.ArrayLike, method: str = "parabola"
) -> tuple[np.ndarray, np.ndarray]:
    """Sub-pixel position of the highest score in each row.

    Parameters
    ----------
    scores : array_like, shape (n_rows, 2 m + 1)
        Correlation scores at integer offsets ``-m .. m``.
    method : {"parabola", "gaussian"}
        Three-point fit through the peak and its neighbours: a parabola on the scores, or on
        their logarithm (a Gaussian peak).

    Returns
    -------
    offset : ndarray, shape (n_rows,)
        Offset of the peak from the centre [px]; NaN where the peak is at the border.
    peak : ndarray, shape (n_rows,)
        Highest integer-offset score.
    """
    if method not in SUBPIXEL_METHODS:
        raise ValueError(f"expected method in {SUBPIXEL_METHODS}, got {method!r}")
    scores = np.asarray(scores, dtype=float)
    m = (scores.shape[1] - 1) // 2
    j = np.argmax(scores, axis=1)
    rows = np.arange(len(scores))
    inside = (j > 0) & (j < scores.shape[1] - 1)
    jc = np.clip(j, 1, scores.shape[1] - 2)
    a, b, c = scores[rows, jc - 1], scores[rows, jc], scores[rows, jc + 1]
    if method == "gaussian":
        a, b, c = (np.log(np.maximum(v, 1e-6)) for v in (a, b, c))
    denominator = a - 2.0 * b + c
    with np.errstate(divide="ignore", invalid="ignore"):
        delta = np.where(denominator < 0, 0.5 * (a - c) / denominator, 0.0)
    offset = np.where(inside, jc + np.clip(delta, -0.5, 0.5) - m, np.nan)
    return offset, scores[rows, j]


def match_rows(
    left: npt.ArrayLike,
    right: npt.ArrayLike,
    rows: npt.ArrayLike,
    x_left: npt.ArrayLike,
    x_right: npt.ArrayLike,
    half_width: int,
    search: int = 3,
    method: str = "parabola",
) -> tuple[np.ndarray, np.ndarray]:
    """Sub-pixel disparity of the rod between two rectified images, row by row, by ZNCC.

    The left profile ``left[row, xl - h .. xl + h]`` (``xl`` the rounded left centre) is
    searched in the right row around ``x_right`` (paper Eq. (3)), and the correlation peak is
    refined to sub-pixel precision with :func:`subpixel_peak`.

    Parameters
    ----------
    left, right : array_like, shape (height, width)
        Rectified images (or equal regions of them, in the same coordinates as `rows`).
    rows : array_like of int, shape (n,)
        Rows to match.
    x_left, x_right : array_like, shape (n,)
        Approximate centres of the rod in each row [px].
    half_width : int
        Half-width ``h`` of the profile window [px].
    search : int
        Offsets ``-search .. search`` [px] tried around `x_right`.
    method : {"parabola", "gaussian"}
        Sub-pixel peak fit.

    Returns
    -------
    disparity : ndarray, shape (n,)
        Shift of the rod's profile from the left row to the right one [px]: the left point
        ``x_left`` matches the right point ``x_left - disparity``; NaN if the peak is at the
        border of the search.
    score : ndarray, shape (n,)
        ZNCC at the peak.
    """
    left = np.asarray(left)
    right = np.asarray(right)
    rows = np.asarray(rows, dtype=int)
    if rows.size == 0:
        return np.zeros(0), np.zeros(0)
    xl = np.rint(np.asarray(x_left, dtype=float)).astype(int)
    xr = np.rint(np.asarray(x_right, dtype=float)).astype(int)
    h, m = int(half_width), int(search)
    width_l, width_r = left.shape[1], right.shape[1]
    cols_t = np.clip(xl[:, None] + np.arange(-h, h + 1), 0, width_l - 1)
    cols_s = np.clip(xr[:, None] + np.arange(-h - m, h + m + 1), 0, width_r - 1)
    template = left[rows[:, None], cols_t]
    profile = right[rows[:, None], cols_s]
    offset, score = subpixel_peak(zncc_scores(template, profile), method)
    return xl - (xr + offset), score


def symmetric_centres(
    image: npt.ArrayLike,
    rows: npt.ArrayLike,
    x: npt.ArrayLike,
    half_width: int,
    method: str = "parabola",
) -> tuple[np.ndarray, np.ndarray]:
    """Sub-pixel centres of symmetric row profiles, by ZNCC of each profile with its mirror.

    A profile symmetric about ``c + delta`` (``c`` the rounded guess) and its mirror image
    about ``c`` are the same curve shifted by ``2 delta``; the shift is found as in
    :func:`match_rows`. Unlike a centroid over the pixels above a threshold, this has no
    bias that depends on the sub-pixel position ("pixel locking").

    Parameters
    ----------
    image : array_like, shape (height, width)
        Rectified image (or a region of it, in the same coordinates as `rows` and `x`).
    rows : array_like of int, shape (n,)
        Rows of the profiles.
    x : array_like, shape (n,)
        Approximate centres [px], within half a pixel or so.
    half_width : int
        Half-width of the profile window [px].
    method : {"parabola", "gaussian"}
        Sub-pixel fit of the correlation peak.

    Returns
    -------
    centre : ndarray, shape (n,)
        Sub-pixel centres [px]; NaN where the peak is at the border of the search.
    score : ndarray, shape (n,)
        ZNCC of the profile with its mirror at the peak (1 for a perfectly symmetric one).
    """
    image = np.asarray(image)
    rows = np.asarray(rows, dtype=int)
    if rows.size == 0:
        return np.zeros(0), np.zeros(0)
    c = np.rint(np.asarray(x, dtype=float)).astype(int)
    h, m = int(half_width), 3
    cols = np.clip(c[:, None] + np.arange(-h - m, h + m + 1), 0, image.shape[1] - 1)
    profile = image[rows[:, None], cols]
    template = profile[:, m : m + 2 * h + 1]
    mirror = profile[:, ::-1]
    offset, score = subpixel_peak(zncc_scores(template, mirror), method)
    # mirror[k + j] matches template[k] at j = -2 delta
    return c - 0.5 * offset, score
