"""What of a fitted curve the views fix only weakly: epipolar stretches, the clamp-free slide.

Two views see a stretch of rod that lies in one of their epipolar planes as a line in each
image: its bend within that plane is invisible, fixed only by its ends, its length and the
smoothness prior. With more views it is so only where the stretch lies in an epipolar plane
of every pair. Measured on random rigs (`scenarios/_measure_rigs.py`, 1000 px images): of
such stretches (within EPIPOLAR_DEG of the plane), the three bent 20 to 91 px in it (sagitta
from their chord) came out 0.6 to 6 px off with a standard deviation 10 to 50 times too small
(the linearised posterior does not see the ambiguity), the two bent 9 and 15 px within 0.1
px RMS: hence EPIPOLAR_SAG_PX. The threshold does not separate all: on the study's 40 cases
(1000 to 1600 px) two stretches bent 38 and 88 px came out within 0.1 px (false alarms).
A stretch held tighter in the plane is a line in the images over more of its length: the
views see a bend across the line by the sine of its angle to the plane (5 % at 3 degrees),
so a long one bent a few pixels is the prior's guess too. On 62 random rigs (seeds 3000 to
3059 and the named silent failures 33 and 1083, 1600 px) the well-reconstructed cases (error
in the stretch within 0.27 px) had at most 72 px of rod within EPIPOLAR_TIGHT_DEG of the
plane; seed 33, an S bent 5.2 px in the plane and 0.78 px off there, 261 px: hence
EPIPOLAR_TIGHT_PX and EPIPOLAR_TIGHT_SAG_PX.

Without the clamp's pose, a curve of known length is placed along the rod by where the rod's
rounded image ends stop, which the centreline samples fix to about the rod's half-width
(`slide_covariance` in `_point_covariance`): a slide along the rod far larger than the views'
uncertainty across it.
"""

from __future__ import annotations

import itertools

import numpy as np

EPIPOLAR_DEG = 10.0  # [deg] a tangent this near an epipolar plane of every pair: in it
EPIPOLAR_SAG_PX = 16.0  # [px, coarsest view] a bend in such a plane beyond this: flagged
EPIPOLAR_TIGHT_DEG = 3.0  # [deg] a tangent this near the plane: the views barely see a bend
EPIPOLAR_TIGHT_PX = 100.0  # [px, coarsest view] more rod than this that near the plane ...
EPIPOLAR_TIGHT_SAG_PX = 2.0  # [px] ... in a stretch bent more than this: flagged too


def _runs(flag: np.ndarray) -> list[tuple[int, int]]:
    """Start and end (exclusive) indices of the runs of True."""
    f = np.concatenate([[0], flag.astype(int), [0]])
    edges = np.diff(f)
    return list(zip(np.nonzero(edges == 1)[0], np.nonzero(edges == -1)[0], strict=True))


def _coarsest_pixel(cameras, where: np.ndarray) -> float:
    """The largest size of one pixel at `where` over the views [m]."""
    sizes = [abs(float(cam.to_camera(where)[2])) / cam.K[0, 0] for cam in cameras]
    return float(max(sizes))


def epipolar_stretches(cameras, nodes: np.ndarray, s_nodes: np.ndarray) -> list[str]:
    """Sentences on the stretches the views see as lines: in an epipolar plane, bent in it.

    Parameters
    ----------
    cameras : CameraSet
        Two or more cameras.
    nodes : ndarray, shape (n + 1, 3)
        The fitted curve's nodes [m], world frame.
    s_nodes : ndarray, shape (n + 1,)
        Their arc length [m].

    Returns
    -------
    list of str
        One sentence per stretch whose tangent lies within EPIPOLAR_DEG of an epipolar plane
        of every pair of views and whose sagitta from its chord exceeds EPIPOLAR_SAG_PX in
        the coarsest view, or exceeds EPIPOLAR_TIGHT_SAG_PX where more than
        EPIPOLAR_TIGHT_PX of it lie within EPIPOLAR_TIGHT_DEG of the plane: its s range, the
        views, the sagitta (and that length).
    """
    cams = list(cameras)
    t = np.diff(nodes, axis=0)
    t /= np.maximum(np.linalg.norm(t, axis=1), 1e-300)[:, None]
    mid = 0.5 * (nodes[1:] + nodes[:-1])
    sine = np.zeros(len(t))  # the sine of the largest angle to a pair's epipolar plane
    for a, b in itertools.combinations(cams, 2):
        normal = np.cross(mid - a.center, b.center - a.center)
        normal /= np.maximum(np.linalg.norm(normal, axis=1), 1e-300)[:, None]
        sine = np.maximum(sine, np.abs(np.einsum("ij,ij->i", t, normal)))
    inside = sine < np.sin(np.radians(EPIPOLAR_DEG))
    tight = sine < np.sin(np.radians(EPIPOLAR_TIGHT_DEG))
    ds = np.diff(s_nodes)
    out = []
    names = ", ".join(repr(c.name) for c in cams)
    for a, b in _runs(inside):
        stretch = nodes[a:b + 1]
        chord = stretch[-1] - stretch[0]
        chord /= max(float(np.linalg.norm(chord)), 1e-300)
        off = stretch - stretch[0]
        off -= np.outer(off @ chord, chord)
        sag = float(np.max(np.linalg.norm(off, axis=1)))
        pixel = _coarsest_pixel(cams, stretch[len(stretch) // 2])
        px = sag / pixel
        tight_px = float(ds[a:b][tight[a:b]].sum()) / pixel
        head = (f"s = {s_nodes[a] * 1e3:.1f} to {s_nodes[b] * 1e3:.1f} mm lie within "
                f"{EPIPOLAR_DEG:g} degrees of an epipolar plane of views {names}, bent in it "
                f"by {sag * 1e3:.1f} mm ({px:.0f} px")
        tail = ("the views see that stretch as a line, its bend there is the smoothness "
                "prior's guess and its standard deviation a lower bound")
        if px > EPIPOLAR_SAG_PX:
            out.append(f"{head}, above {EPIPOLAR_SAG_PX:g}): {tail}")
        elif tight_px > EPIPOLAR_TIGHT_PX and px > EPIPOLAR_TIGHT_SAG_PX:
            out.append(f"{head}, above {EPIPOLAR_TIGHT_SAG_PX:g}, with {tight_px:.0f} px of "
                       f"it within {EPIPOLAR_TIGHT_DEG:g} degrees of the plane, above "
                       f"{EPIPOLAR_TIGHT_PX:g}): {tail}")
    return out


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
