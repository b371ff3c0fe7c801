"""The rod in rectified rows: crossings, tracks along the curve, ZNCC sub-pixel matching."""

from __future__ import annotations

from dataclasses import dataclass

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
    x : ndarray, shape (m,)
        Sub-pixel column of the crossing's centre [px] (centroid above the threshold).
    width : ndarray of int, shape (m,)
        Width of the run of rod pixels in the row [px].
    track : ndarray of int, shape (m,)
        Label of the track (a stretch of the curve met once per row) of each crossing.
    """

    row: np.ndarray
    x: np.ndarray
    width: np.ndarray
    track: np.ndarray


def rod_polarity_and_threshold(image: npt.ArrayLike) -> tuple[float, float, float, float]:
    """Background level, sign of the rod's contrast, threshold and noise of an image.

    The background is the median (the rod covers a small part of the view); the rod is
    whichever tail of the histogram reaches farther from it (bright on dark, or dark on
    bright); the threshold is halfway between the background and the rod's level.

    Parameters
    ----------
    image : array_like, shape (height, width)
        Grey-level image.

    Returns
    -------
    background, sign, threshold, noise : float
        ``sign * (image - background) > threshold`` marks the rod; ``noise`` is the
        standard deviation of the pixel noise [grey levels], from the row differences.
    """
    image = np.asarray(image)
    sample = image[::4, ::4].astype(np.float32)
    low, background, high = np.percentile(sample, [0.05, 50.0, 99.95])
    sign = 1.0 if high - background >= background - low else -1.0
    contrast = (high - background) if sign > 0 else (background - low)
    step = np.diff(image[::8, ::2].astype(np.float32), axis=1)
    noise = float(np.median(np.abs(step - np.median(step))) * 1.4826 / np.sqrt(2.0))
    return float(background), sign, 0.5 * float(contrast), noise


def find_crossings(
    image: npt.ArrayLike,
    background: float,
    sign: float,
    threshold: float,
    row0: int = 0,
    col0: int = 0,
    max_width: float | None = None,
) -> tuple[Crossings, int]:
    """Runs of rod pixels in every row, their sub-pixel centres, linked into tracks.

    A run is a stretch of a row where ``sign * (image - background) > threshold``; its centre
    is the centroid of the part above the threshold (unbiased for a symmetric profile). Runs
    in consecutive rows that overlap each other one-to-one belong to the same track; where a
    run meets two runs of the next row (the curve turns back, or two stretches touch) the
    tracks end. Runs wider than `max_width` (the rod nearly along the row) are dropped first.

    Parameters
    ----------
    image : array_like, shape (height, width)
        Rectified grey-level image, or a region of it.
    background, sign, threshold : float
        From :func:`rod_polarity_and_threshold`.
    row0, col0 : int
        Position of the region's top-left pixel in the full image [px].
    max_width : float, optional
        Widest run kept [px]; no limit if None.

    Returns
    -------
    crossings : Crossings
        The runs, ordered by row then column.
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
    padded = np.zeros((height, width + 2), dtype=np.int8)
    padded[:, 1:-1] = mask
    edges = np.diff(padded, axis=1)
    rows_s, starts = np.nonzero(edges == 1)
    rows_e, ends = np.nonzero(edges == -1)  # runs are [start, end)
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
    track = _link_runs(rows_s, starts, ends, width)
    return (
        Crossings(row=rows_s + row0, x=centre + col0, width=widths, track=track),
        n_wide,
    )


def _link_runs(rows: np.ndarray, starts: np.ndarray, ends: np.ndarray, width: int) -> np.ndarray:
    """Track labels: runs linked when they overlap one-to-one in consecutive rows."""
    n = len(rows)
    if n == 0:
        return np.zeros(0, dtype=int)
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
    return labels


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
    x_right_matched : ndarray, shape (n,)
        Column in the right image that matches the rounded left centre ``round(x_left)``
        (NaN if the peak is at the border of the search) [px]; the disparity is
        ``round(x_left) - x_right_matched``.
    score : ndarray, shape (n,)
        ZNCC at the peak.
    """
    left = np.asarray(left)
    right = np.asarray(right)
    rows = np.asarray(rows, dtype=int)
    xl = np.rint(np.asarray(x_left, dtype=float)).astype(int)
    xr = np.rint(np.asarray(x_right, dtype=float)).astype(int)
    h, m = int(half_width), int(search)
    width_l, width_r = left.shape[1], right.shape[1]
    cols_t = np.clip(xl[:, None] + np.arange(-h, h + 1), 0, width_l - 1)
    cols_s = np.clip(xr[:, None] + np.arange(-h - m, h + m + 1), 0, width_r - 1)
    template = left[rows[:, None], cols_t]
    profile = right[rows[:, None], cols_s]
    offset, score = subpixel_peak(zncc_scores(template, profile), method)
    return xr + offset, score
