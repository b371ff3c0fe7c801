"""What of the rod one view shows on a fitted curve: stretches missing, hidden or off it.

`missing_in_view` says, one sentence each, what of the rod a view does not show on the
curve (outside the image, running off it, no rod under the curve, rod off the curve); the
helpers tell rod the curve misses from what hides the rod (the clamp's block, a gap next to
the clamp, `_clamp_gap`) and from detections that are no rod (a textured backdrop's
patches, joined to none of the rod pixels the curve passes).
"""

from __future__ import annotations

import numpy as np
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components
from scipy.spatial import cKDTree

from rodload.vision._centreline import COARSE, Centreline2D
from rodload.vision._clamp_gap import clamp_gap
from rodload.vision._curve import GAP_PX, MIN_GAP_FRACTION, MIN_OFF_CURVE_PX, OFF_CURVE_PX

IMAGE_MARGIN = 1.0  # [px] a curve point nearer the border than this is not seen
OFF_CHAIN_PX = 3.0  # [px per sample stride] off-curve samples this near are one stretch of rod
CLAMP_MISMATCH_PX = 10.0
"""The given clamp, projected into a view, this far [px] from the rod there: the calibration
does not fit the images (the reconstruction is flagged, docs/conventions.md)."""


def _runs(flag: np.ndarray) -> list[tuple[int, int]]:
    """Start and end (inclusive) indices of the runs of True."""
    f = np.concatenate([[False], flag, [False]]).astype(int)
    edges = np.diff(f)
    return list(zip(np.nonzero(edges == 1)[0], np.nonzero(edges == -1)[0] - 1, strict=True))


def clamp_nodes(line: Centreline2D, u: np.ndarray, cover: float) -> np.ndarray | None:
    """Which nodes (projections `u`, (n, 2) [px], the first at the given clamp) lie in a gap.

    The gap: where the view shows no rod next to the clamp, the clamp on the line of the
    rod's first seen samples (within CLAMP_MISMATCH_PX across it, `clamp_gap`). None when
    there is none.
    """
    gap = clamp_gap(line.points, u[0])
    if gap is None or not gap.behind or not gap.across <= CLAMP_MISMATCH_PX:
        return None
    return gap.in_gap(u, cover)


def missing_in_view(cam, line: Centreline2D, view, nodes: np.ndarray, u: np.ndarray,
                    r_n: np.ndarray, s_nodes: np.ndarray, what: str = "the curve",
                    gap: np.ndarray | None = None, joined: np.ndarray | None = None):
    """What of the rod one view does not show on the curve, one sentence each.

    Nodes (N, 3) [m] at arc lengths `s_nodes` [m] projected to `u` (N, 2) [px]: stretches
    outside the image, the rod running off the image, stretches with no rod pixel near them
    (the coarse mask grown by GAP_PX), and centreline samples far off the curve (their
    residuals `r_n` [px]). `gap` (N,) marks the nodes next to a given clamp that the view
    does not show (`clamp_nodes`): hidden, not missing; `joined` (n,) the samples on rod
    pixels joined to the curve's (`_joined_to_curve`; None: all), the others no rod the
    curve missed. Returns (sentences, which nodes are
    inside the image, which samples are off the curve).
    """
    mm = 1e3
    name = cam.name
    missing = []
    w, h = cam.image_size
    with np.errstate(invalid="ignore"):
        inside = ((u[:, 0] >= IMAGE_MARGIN) & (u[:, 1] >= IMAGE_MARGIN)
                  & (u[:, 0] <= w - 1 - IMAGE_MARGIN) & (u[:, 1] <= h - 1 - IMAGE_MARGIN)
                  & (cam.to_camera(nodes)[:, 2] > 0))
    for a, b in _runs(~inside):
        missing.append(f"view {name!r}: s = {s_nodes[a] * mm:.1f} to {s_nodes[b] * mm:.1f} "
                       f"mm of {what} lie outside the image")
    if len(line.border) and inside.all():
        # the coarse rod pixels touch the border: the rod runs off the image unless the
        # curve's node nearest them stops farther from the border than the rod's end can
        # be told from it (GAP_PX plus the half-width: a rounded end near the border,
        # blurred into the coarse copy's last pixels)
        k = np.argmin(np.linalg.norm(u[:, None] - line.border[None], axis=2).min(axis=1))
        edge = min(u[k, 0], u[k, 1], w - 1 - u[k, 0], h - 1 - u[k, 1])
        half = line.half_width if np.isfinite(line.half_width) else 0.0
        if edge <= GAP_PX + half:
            x, y = line.border.mean(axis=0)
            missing.append(f"view {name!r}: the rod runs off the image near pixel "
                           f"({x:.0f}, {y:.0f}), at s = {s_nodes[k] * mm:.1f} mm")
    # nodes whose projection meets no rod pixel (the coarse mask, grown by GAP_PX):
    # rod pixels without centreline samples (a self-crossing) still count as rod, and a
    # blob (the clamp's block) hides the rod behind it
    bare = inside & ~_on_rod(line, u) & ~_hidden(line, u)
    if gap is not None:
        bare &= ~gap
    length = s_nodes[-1] - s_nodes[0]
    for a, b in _runs(bare):
        if s_nodes[b] - s_nodes[a] >= MIN_GAP_FRACTION * length:
            missing.append(f"view {name!r}: no rod in the image along s = "
                           f"{s_nodes[a] * mm:.1f} to {s_nodes[b] * mm:.1f} mm of {what}")
    # samples off the curve: the foot distance
    foot = np.abs(r_n)
    # off the curve: beyond OFF_CURVE_PX, or three times the view's typical distance
    # where the whole view is off (a calibration that does not fit: unreliable, below,
    # rather than a stretch of rod missing from the curve)
    typical = 1.4826 * float(np.median(foot)) if len(foot) else 0.0
    off = foot > max(OFF_CURVE_PX, 3.0 * typical)
    rod_off = off if joined is None else off & joined
    group = _largest_chain(view.q[rod_off], OFF_CHAIN_PX * view.stride)
    n_off = len(group) * view.stride  # samples are about one per pixel of rod
    if n_off >= MIN_OFF_CURVE_PX:
        x, y = np.median(view.q[rod_off][group], axis=0)
        missing.append(f"view {name!r}: {n_off} px of the rod's centreline lie "
                       f"off {what}, around pixel ({x:.0f}, {y:.0f})")
    return missing, inside, off


def _largest_chain(q: np.ndarray, reach: float) -> np.ndarray:
    """Indices of the largest group of samples `q` (n, 2) [px] linked within `reach` [px].

    Rod the curve misses is a chain of samples about a pixel apart along it; specks of a
    textured backdrop the ridge detector answers are scattered, a few samples each.
    """
    if len(q) < 2:
        return np.arange(len(q))
    pairs = cKDTree(q).query_pairs(reach, output_type="ndarray")
    graph = coo_matrix((np.ones(len(pairs)), (pairs[:, 0], pairs[:, 1])),
                       shape=(len(q), len(q)))
    _, label = connected_components(graph, directed=False)
    return np.nonzero(label == np.argmax(np.bincount(label)))[0]


def _joined_to_curve(line: Centreline2D, u: np.ndarray, q: np.ndarray) -> np.ndarray:
    """Whether samples `q` (n, 2) [px] lie on rod pixels joined to those under the curve.

    The rod's coarse pixels, grown by GAP_PX as for `_on_rod`, in connected regions; a
    sample is joined where its region is one the curve's node projections `u` (m, 2) [px]
    fall in (or where it lies on no region: nothing to tell).
    """
    import cv2

    grow = int(np.ceil(GAP_PX / COARSE))
    mask = cv2.dilate(line.coarse_mask.astype(np.uint8),
                      np.ones((2 * grow + 1, 2 * grow + 1), np.uint8))
    _, label = cv2.connectedComponents(mask, connectivity=8)

    def labels(p):
        with np.errstate(invalid="ignore"):
            c = np.floor(np.nan_to_num(p, nan=-1.0) / COARSE).astype(int)
        ok = ((c[:, 0] >= 0) & (c[:, 1] >= 0) & (c[:, 0] < label.shape[1])
              & (c[:, 1] < label.shape[0]))
        out = np.zeros(len(p), dtype=int)
        out[ok] = label[c[ok, 1], c[ok, 0]]
        return out

    under = set(labels(u).tolist()) - {0}
    of_q = labels(q)
    return (of_q == 0) | np.isin(of_q, list(under))


def _hidden(line: Centreline2D, u: np.ndarray) -> np.ndarray:
    """Whether pixels (n, 2) lie on a blob of the view (the clamp's block): no rod seen there."""
    if not len(line.blob_pixels):
        return np.zeros(len(u), dtype=bool)
    reach = (line.half_width if np.isfinite(line.half_width) else 0.0) + 2.0
    with np.errstate(invalid="ignore"):
        d, _ = cKDTree(line.blob_pixels).query(np.nan_to_num(u, nan=-1e9), k=1)
    return d <= reach


def _on_rod(line: Centreline2D, u: np.ndarray) -> np.ndarray:
    """Whether pixels (n, 2) lie within GAP_PX of the view's rod pixels."""
    import cv2

    grow = int(np.ceil(GAP_PX / COARSE))
    mask = cv2.dilate(line.coarse_mask.astype(np.uint8),
                      np.ones((2 * grow + 1, 2 * grow + 1), np.uint8)).astype(bool)
    with np.errstate(invalid="ignore"):
        c = np.floor(u / COARSE).astype(int)
    ok = (c[:, 0] >= 0) & (c[:, 1] >= 0) & (c[:, 0] < mask.shape[1]) & (c[:, 1] < mask.shape[0])
    out = np.zeros(len(u), dtype=bool)
    out[ok] = mask[c[ok, 1], c[ok, 0]]
    return out
