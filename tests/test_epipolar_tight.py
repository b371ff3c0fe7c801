"""A long stretch held tightly in an epipolar plane and bent a few pixels in it is named.

The views see a bend across such a stretch's line only by the sine of its angle to the plane;
`epipolar_stretches` names a stretch with more than EPIPOLAR_TIGHT_PX of rod within
EPIPOLAR_TIGHT_DEG of the plane and bent more than EPIPOLAR_TIGHT_SAG_PX, though below
EPIPOLAR_SAG_PX; a short one, one bent less, or one turned out of the plane is not.
"""

import re

import numpy as np
import pytest

from rodload.vision._weak_stretches import (
    EPIPOLAR_SAG_PX,
    EPIPOLAR_TIGHT_PX,
    EPIPOLAR_TIGHT_SAG_PX,
    _coarsest_pixel,
    epipolar_stretches,
)

sim = pytest.importorskip("sim")


def _arc(start, tangent, side, length, sagitta, n=401):
    """A circular arc [m] of `length` from `start` along `tangent`, bent towards `side` with
    the sagitta `sagitta` [m] from its chord (small-angle: turn = 8 sagitta / length)."""
    turn = 8.0 * sagitta / length
    radius = length / turn
    a = np.linspace(0.0, turn, n)[:, None]
    return start + radius * (np.sin(a) * tangent + (1.0 - np.cos(a)) * side)


def _plane():
    cams = sim.load_rig("paper").camera_set()
    a, b = cams[0].center, cams[1].center
    p = np.array([0.1, 0.0, -0.03])
    e1 = (b - a) / np.linalg.norm(b - a)
    normal = np.cross(p - a, b - a)
    normal /= np.linalg.norm(normal)
    return cams, p, e1, np.cross(normal, e1), normal


def _s(curve):
    return np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(curve, axis=0), axis=1))])


def test_a_long_gently_bent_stretch_in_the_plane_is_named_with_its_length():
    """100 mm of arc in the plane (about 450 px on the paper rig, every tangent in it) bent
    5 px: named, with the whole stretch within 3 degrees (its length in px within 2 %)."""
    cams, p, e1, e2, _ = _plane()
    pixel = _coarsest_pixel(cams, p + 0.05 * e1)
    sag_px = 4.5  # between EPIPOLAR_TIGHT_SAG_PX and EPIPOLAR_SAG_PX
    assert EPIPOLAR_TIGHT_SAG_PX < sag_px < EPIPOLAR_SAG_PX
    arc = _arc(p, e1, e2, 0.1, sag_px * pixel)
    s = _s(arc)
    flags = epipolar_stretches(cams, arc, s)
    assert len(flags) == 1, flags
    m = re.search(r"\((\d+) px, above 2, with (\d+) px of it within 3 degrees of the plane, "
                  r"above 100\)", flags[0])
    assert m, flags[0]
    assert abs(float(m.group(1)) - sag_px) <= 1.0, flags[0]  # printed as a whole number
    length_px = s[-1] / _coarsest_pixel(cams, arc[len(arc) // 2])
    assert length_px > EPIPOLAR_TIGHT_PX
    assert abs(float(m.group(2)) - length_px) < 0.02 * length_px, (m.group(2), length_px)


def test_a_short_one_a_straighter_one_or_one_out_of_the_plane_is_not():
    """The same bend over 15 mm (about 70 px, below EPIPOLAR_TIGHT_PX); 100 mm bent 1 px
    (below EPIPOLAR_TIGHT_SAG_PX); the 100 mm arc tilted 6 degrees out of the plane about its
    chord's normal in the plane (its tangents 6 degrees off: within 10, beyond 3)."""
    cams, p, e1, e2, normal = _plane()
    pixel = _coarsest_pixel(cams, p + 0.05 * e1)
    short = _arc(p, e1, e2, 0.015, 4.5 * pixel)
    assert epipolar_stretches(cams, short, _s(short)) == []
    flat = _arc(p, e1, e2, 0.1, 1.0 * pixel)
    assert epipolar_stretches(cams, flat, _s(flat)) == []
    tilt = np.radians(6.0)
    t = np.cos(tilt) * e1 + np.sin(tilt) * normal
    tilted = _arc(p, t, e2, 0.1, 4.5 * pixel)
    assert epipolar_stretches(cams, tilted, _s(tilted)) == []
