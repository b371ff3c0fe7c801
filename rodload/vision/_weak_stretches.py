"""What of a fitted curve the views fix only weakly: unseen bends, the clamp-free slide.

Two views see a stretch of rod that lies in one of their epipolar planes as a line in each
image: a bend within that plane moves the stretch's image along itself, so the views fix it
only at second order, and the fit's linearised posterior does not see how weakly (on random
rigs such stretches came out up to 0.8 px off with the largest error 3 times the reported
standard deviation and more). With more views it is so only where the stretch lies in an
epipolar plane of every pair. `unseen_bends` probes the fit's cost itself: it bends the
fitted stretch within the plane and asks whether the views' residuals change. The stretch's
geometry alone does not tell: of stretches bent 38 and 88 px in such a plane (study seeds
14 and 21), the views fixed both to 0.1 px, while one bent less (seed 33) came out 0.8 px
off.

Without the clamp's pose, a curve of known length is placed along the rod by where the rod's
rounded image ends stop, which the centreline samples fix to about the rod's half-width
(`slide_covariance` in `_point_covariance`): a slide along the rod far larger than the views'
uncertainty across it.
"""

from __future__ import annotations

import itertools

import numpy as np

from rodload.vision._sample_correlation import variance_inflation
from rodload.vision._view_residuals import LOSS_SCALE

BEND_DEG = 20.0  # [deg] a stretch whose tangent lies this near an epipolar plane: probed
BEND_PX = 0.5  # [px, coarsest view] the bend probed within such a stretch
BEND_CHI2 = 4.0  # a bend that changes the views' chi-square by less (2 sigma): unseen
BEND_WINDOWS_PX = (160.0, 320.0, 640.0)  # [px, coarsest view] lengths of the bends probed;
#   shorter ones the views on either side hold (seeds 14 and 21: unseen over 40 to 80 px,
#   within 0.1 px RMS)


def _runs(flag: np.ndarray) -> list[tuple[int, int]]:
    """Start and end (exclusive) indices of the runs of True."""
    f = np.concatenate([[0], flag.astype(int), [0]])
    edges = np.diff(f)
    return list(zip(np.nonzero(edges == 1)[0], np.nonzero(edges == -1)[0], strict=True))


def _coarsest_pixel(cameras, where: np.ndarray) -> float:
    """The largest size of one pixel at `where` over the views [m]."""
    sizes = [abs(float(cam.to_camera(where)[2])) / cam.K[0, 0] for cam in cameras]
    return float(max(sizes))


def slide_flag(slide_std: float, across_std: float, view: str) -> list[str]:
    """The sentence on a clamp-free curve's slide along the rod, if it exceeds the rest.

    `slide_std` [m] is the slide's standard deviation
    (`_point_covariance.slide_covariance`), set by the half-width of the rod in `view`;
    `across_std` [m] the largest standard deviation of the points without it. Empty when
    the slide is the smaller.
    """
    if not slide_std > across_std:
        return []
    return [f"the clamp's pose was not given: the curve's place along the rod is fixed only "
            f"by where the rod's image ends stop, to a standard deviation of "
            f"{slide_std * 1e3:.2f} mm along the rod (the rod's half-width in view {view!r}), "
            f"more than the views leave across it ({across_std * 1e3:.3f} mm): give the "
            f"clamp's pose (clamp_position, clamp_direction) to fix it"]


def _soft_l1(r: np.ndarray, scale: float) -> np.ndarray:
    """The fit's loss of residuals `r` [px] (soft-L1 of scale `scale`), about r^2 when small."""
    return 2.0 * scale**2 * (np.sqrt(1.0 + (r / scale) ** 2) - 1.0)


def _view_noise(view, g: dict) -> float:
    """A view's sample variance [px^2]: their robust noise times their variance inflation."""
    rn = g["r_n"]
    keep = rn != 0
    sigma = 1.4826 * float(np.median(np.abs(rn[keep]))) if keep.any() else 0.0
    if not sigma > 0:
        return float("nan")
    inlier = keep & (np.abs(rn) < 3.0 * sigma)
    where = ((g["seg"] + g["alpha"]) / g["m"])[inlier]
    return sigma**2 * variance_inflation(rn[inlier], where)


def unseen_bends(cameras, views, nodes: np.ndarray, s_nodes: np.ndarray) -> list[str]:
    """Sentences on the stretches whose bend in an epipolar plane the views do not see.

    A stretch whose tangent lies within BEND_DEG of an epipolar plane of every pair of
    views projects near the epipolar lines in every image, so a bend within that plane
    moves its image along itself: the views fix it weakly, at second order, and the
    linearised posterior does not see how weakly. The check is the cost profile itself:
    the fitted nodes are bent within the plane (pair 0-1's, across the tangent) by a
    sin^2-shaped bump of BEND_PX (coarsest view) over windows of BEND_WINDOWS_PX along each
    such stretch, either way, and the views' residuals recomputed (no refit: the rise is an
    upper bound on the profile's). Where that changes the views' chi-square (each view's
    soft-L1 cost over its samples' variance, `_view_noise`) by less than BEND_CHI2, the
    views cannot tell the fitted stretch from one bent half a pixel more: its bend is the
    smoothness prior's.

    Parameters
    ----------
    cameras : CameraSet
        Two or more cameras.
    views : list of ViewResiduals
        The fit's views (their residuals at the fitted nodes).
    nodes : ndarray, shape (n + 1, 3)
        The fitted curve's nodes [m], world frame.
    s_nodes : ndarray, shape (n + 1,)
        Their arc length [m].

    Returns
    -------
    list of str
        One sentence per stretch so found: the views, its s range, the chi-square change.
    """
    cams = list(cameras)
    base = [v.geometry(nodes) for v in views]
    variance = [_view_noise(v, g) for v, g in zip(views, base, strict=True)]
    if not all(np.isfinite(variance)):
        return []
    cost0 = [float(np.sum(_soft_l1(g["res"], LOSS_SCALE))) for g in base]
    a_cam, b_cam = cams[0], cams[1]
    names = ", ".join(repr(c.name) for c in cams)
    found = []
    for a, b in _near_plane(cams, nodes, BEND_DEG):
        px = _coarsest_pixel(cams, nodes[(a + b) // 2])
        t = np.gradient(nodes, axis=0)[a:b + 1]
        t /= np.maximum(np.linalg.norm(t, axis=1), 1e-300)[:, None]
        normal = np.cross(nodes[a:b + 1] - a_cam.center, b_cam.center - a_cam.center)
        across = np.cross(normal, t)
        across /= np.maximum(np.linalg.norm(across, axis=1), 1e-300)[:, None]
        ds = s_nodes[1] - s_nodes[0]
        for window in BEND_WINDOWS_PX:
            n_win = int(round(window * px / ds))
            if n_win < 4 or n_win > b - a:
                continue
            for i0 in range(a, b - n_win + 1, max(n_win // 2, 1)):
                k = np.arange(i0, i0 + n_win + 1)
                w = np.sin(np.pi * (k - i0) / n_win) ** 2
                rise = []
                for sign in (1.0, -1.0):
                    bent = nodes.copy()
                    bent[k] += sign * BEND_PX * px * w[:, None] * across[k - a]
                    rise.append(sum((float(np.sum(_soft_l1(v.geometry(bent)["res"],
                                                           LOSS_SCALE))) - c0) / var
                                    for v, c0, var in zip(views, cost0, variance,
                                                          strict=True)))
                # the even part: the rise the bend's size gives, whichever way (the odd
                # part is the slope the prior's pull leaves at the fitted curve)
                change = 0.5 * (rise[0] + rise[1])
                if change < BEND_CHI2:
                    found.append((s_nodes[i0], s_nodes[i0 + n_win], change))
    out = []
    for s0, s1, change in _merged(found):
        out.append(f"views {names}: s = {s0 * 1e3:.1f} to {s1 * 1e3:.1f} mm lie within "
                   f"{BEND_DEG:g} degrees of an epipolar plane of the views, and a bend of "
                   f"{BEND_PX:g} px within it there changes their fit's chi-square by "
                   f"{change:.1f} (less than {BEND_CHI2:g}): the views do not fix that "
                   f"stretch's bend, the smoothness prior's guess does, and its standard "
                   f"deviation is a lower bound")
    return out


def _merged(found: list) -> list:
    """Overlapping (s0, s1, chi-square change) windows merged, the least change kept."""
    out = []
    for s0, s1, c in sorted(found):
        if out and s0 <= out[-1][1]:
            out[-1] = (out[-1][0], max(out[-1][1], s1), min(out[-1][2], c))
        else:
            out.append((s0, s1, c))
    return out


def _near_plane(cams, nodes: np.ndarray, deg: float) -> list[tuple[int, int]]:
    """Node index ranges [a, b] whose segments lie within `deg` of every pair's epipolar plane."""
    t = np.diff(nodes, axis=0)
    t /= np.maximum(np.linalg.norm(t, axis=1), 1e-300)[:, None]
    mid = 0.5 * (nodes[1:] + nodes[:-1])
    inside = np.ones(len(t), dtype=bool)
    for a, b in itertools.combinations(cams, 2):
        normal = np.cross(mid - a.center, b.center - a.center)
        normal /= np.maximum(np.linalg.norm(normal, axis=1), 1e-300)[:, None]
        inside &= np.abs(np.einsum("ij,ij->i", t, normal)) < np.sin(np.radians(deg))
    return _runs(inside)
