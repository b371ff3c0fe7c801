"""A smooth curve through a stereo pair's dense points: least-squares splines, gaps bridged."""

from __future__ import annotations

import numpy as np
from scipy.interpolate import make_lsq_spline

TANGENT_LENGTH = 0.012  # [m] of a stretch's end used for its tangent at a bridged gap


def smooth_curve(
    dense: np.ndarray, weight: np.ndarray, n_points: int, knot_spacing: float, max_gap: float
) -> tuple[np.ndarray, np.ndarray, list]:
    """Smooth curve through the dense points, resampled equally in arc length.

    The points are split where consecutive ones lie more than `max_gap` apart (rows dropped
    where the rod runs along the epipolar lines). Each stretch is fitted by a least-squares
    cubic spline of its chord length, with knots at quantiles of the parameter about
    `knot_spacing` apart: the noise is averaged over the points of each knot interval, while
    the bias of a cubic piece, of order spacing^4 times the fourth derivative of the curve,
    stays far below the noise for the rod's curvatures. Gaps are bridged by cubic Hermite
    curves with the stretches' end tangents, their lengths those of a circular arc (which a
    cubic follows to far below a micrometre over the gaps met here).

    Returns
    -------
    points : ndarray, shape (n_points, 3)
    s : ndarray, shape (n_points,)
        Arc length from the first point [m].
    gaps : list of (float, float)
        Arc-length intervals bridged without data [m].
    residual : float
        RMS distance of the dense points from the fitted splines [m].
    """
    steps = np.linalg.norm(np.diff(dense, axis=0), axis=1)
    cuts = np.nonzero(steps > max_gap)[0] + 1
    stretches = [(p, w) for p, w in zip(np.split(dense, cuts), np.split(weight, cuts),
                                        strict=True) if len(p) >= 4]
    pieces = []  # densely sampled polylines, alternating stretch, bridge, stretch...
    squares = []  # squared distances of the points from their fitted spline
    ends = []  # (start point, start tangent, end point, end tangent) of each stretch
    for stretch, w in stretches:
        u = np.concatenate([[0.0], np.cumsum(np.maximum(
            np.linalg.norm(np.diff(stretch, axis=0), axis=1), 1e-9))])
        spline = _lsq_spline(u, stretch, w, knot_spacing)
        squares.append(np.sum((spline(u) - stretch) ** 2, axis=1))
        fine_u = np.linspace(0.0, u[-1], max(int(u[-1] / 1e-4), 2) + 1)
        pieces.append(spline(fine_u))
        # end tangents from weighted cubic fits over the last TANGENT_LENGTH: steadier
        # than the derivative of the spline at its ends
        t0 = _end_tangent(u, stretch, w, at_start=True)
        t1 = _end_tangent(u, stretch, w, at_start=False)
        ends.append((pieces[-1][0], t0, pieces[-1][-1], t1))
    curve = [pieces[0]]
    gap_marks = []
    for k in range(1, len(pieces)):
        p0, t0 = ends[k - 1][2], ends[k - 1][3]
        p1, t1 = ends[k][0], ends[k][1]
        chord = float(np.linalg.norm(p1 - p0))
        phi = float(np.arccos(np.clip(t0 @ t1, -1.0, 1.0)))
        # Bezier handle of a circular arc of this chord and turn: (4/3) tan(phi/4) R
        handle = chord / 3.0 if phi < 1e-6 else (
            4.0 / 3.0 * np.tan(phi / 4.0) * chord / (2.0 * np.sin(phi / 2.0)))
        h = np.linspace(0.0, 1.0, max(int(chord / 1e-4), 2) + 1)[:, None]
        bridge = ((1 - h) ** 3 * p0 + 3 * (1 - h) ** 2 * h * (p0 + handle * t0)
                  + 3 * (1 - h) * h**2 * (p1 - handle * t1) + h**3 * p1)
        gap_marks.append(sum(len(c) for c in curve))
        curve.append(bridge)
        gap_marks.append(sum(len(c) for c in curve) - 1)
        curve.append(pieces[k])
    fine = np.concatenate(curve)
    arc = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(fine, axis=0), axis=1))])
    target = np.linspace(0.0, arc[-1], n_points)
    points = np.column_stack([np.interp(target, arc, fine[:, c]) for c in range(3)])
    gaps = [(float(arc[a]), float(arc[b])) for a, b in zip(gap_marks[::2], gap_marks[1::2],
                                                            strict=True)]
    residual = float(np.sqrt(np.mean(np.concatenate(squares))))
    return points, target, gaps, residual


def _end_tangent(u, points, weight, at_start: bool) -> np.ndarray:
    """Unit tangent (towards increasing u) at one end, by a weighted cubic fit."""
    end = u[0] if at_start else u[-1]
    near = np.abs(u - end) <= TANGENT_LENGTH
    if np.count_nonzero(near) < 4:
        near = np.ones(len(u), dtype=bool)
    x = u[near] - end
    basis = np.column_stack([np.ones_like(x), x, x**2, x**3]) * np.sqrt(weight[near])[:, None]
    coef, *_ = np.linalg.lstsq(basis, points[near] * np.sqrt(weight[near])[:, None],
                               rcond=None)
    return coef[1] / np.linalg.norm(coef[1])


def _lsq_spline(u: np.ndarray, points: np.ndarray, weight: np.ndarray, knot_spacing: float):
    """Weighted least-squares cubic spline p(u), knots at quantiles of u `knot_spacing` apart."""
    n_intervals = int(np.clip(round(u[-1] / knot_spacing), 1, max(len(u) // 8, 1)))
    inner = np.unique(np.quantile(u, np.linspace(0.0, 1.0, n_intervals + 1)[1:-1],
                                  method="lower"))
    inner = inner[(inner > u[0]) & (inner < u[-1])]
    knots = np.concatenate([[u[0]] * 4, inner, [u[-1]] * 4])
    return make_lsq_spline(u, points, knots, k=3, w=weight)


def trimmed_ends(dense: np.ndarray, length: float) -> np.ndarray:
    """Mask of the dense points farther than `length` (arc length) from either end."""
    arc = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(dense, axis=0), axis=1))])
    keep = (arc >= length) & (arc <= arc[-1] - length)
    return keep if np.count_nonzero(keep) >= 8 else np.ones(len(dense), dtype=bool)
