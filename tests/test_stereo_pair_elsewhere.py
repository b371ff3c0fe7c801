"""A stereo pair as another laboratory makes it: silhouettes, 87 degrees, a J seen edge-on.

Binary silhouettes 2500 x 2500 px, two cameras 87 degrees apart about the rod's axis, a
190 mm steel rod about 8 px wide bent into a J by a tip force, the first view in the J's
plane (it sees the whole rod as one near-vertical line, the hook along itself), the
clamp's block in view. With the clamp's pose given the curve follows the rod from the
clamp (no loop off it there); with the pose and no length (no rod file) too.
"""

import math

import numpy as np
import pytest

from rodload.vision import reconstruct
from scenarios._measure_rigs import RODS

sim = pytest.importorskip("sim")
ROD = RODS["stiff"]


def _camera(points, direction, width_px=8.0, size=2500, distance=0.6):
    """A distortion-free camera looking along `direction` at the shape's centre, image y
    along world x (the rod runs down the image), the rod `width_px` wide at `distance`."""
    from sim._camera import Camera

    z = direction / np.linalg.norm(direction)
    x = np.cross([1.0, 0.0, 0.0], z)
    x /= np.linalg.norm(x)
    R = np.stack([x, np.cross(z, x), z])
    centre = 0.5 * (points.min(axis=0) + points.max(axis=0))
    t = -R @ (centre - distance * z)
    f = width_px / (2 * ROD.radius) * distance
    K = np.array([[f, 0, 0.5 * (size - 1)], [0, f, 0.5 * (size - 1)], [0, 0, 1.0]])
    uv = Camera((size, size), K, np.zeros(5), R, t).project(points)
    K[:2, 2] += 0.5 * (size - 1) - 0.5 * (uv.min(axis=0) + uv.max(axis=0))
    return Camera((size, size), K, np.zeros(5), R, t)


@pytest.fixture(scope="module")
def pair():
    from sim._rig import Rig

    ei = ROD.young_modulus * math.pi * ROD.radius**4 / 4
    eq = sim.solve_rod(ROD, [0.0, 4.4 * ei / ROD.length**2, 0.0], [0.0, 0.0, 0.0],
                       solver="kirchhoff", elements=96)
    s, points = np.asarray(eq.knot_s), np.asarray(eq.knot_positions)
    edge_on = np.array([0.0, 1.0, 0.0])  # in the J's plane (x, y)
    a = math.radians(87.0)
    other = np.array([0.0, math.cos(a), math.sin(a)])
    rig = Rig((_camera(points, edge_on), _camera(points, other)), ("edge", "side"))
    images = sim.render_views(rig, points, ROD.radius,
                              sim.RenderOptions(silhouette=True, clamp=True), seed=0)
    return rig, images, s, points


def _errors(rec, s, points):
    truth = np.column_stack([np.interp(rec.s, s, points[:, k]) for k in range(3)])
    return np.linalg.norm(rec.points - truth, axis=1)


def test_the_pair_sees_an_edge_on_j_as_a_line(pair):
    """The set-up is the one described: 87 degrees, the rod 8 px wide, the J's tip 131 mm
    off the clamp's axis yet the edge view's rod within 1 px of one image column over most
    of its length."""
    rig, _, _, points = pair
    assert abs(math.degrees(rig.vergence) - 87.0) < 1e-6
    uv = rig.cameras[0].project(points)
    assert np.hypot(points[-1, 1], points[-1, 2]) > 0.1
    assert np.mean(np.abs(uv[:, 0] - np.median(uv[:, 0])) < 1.0) > 0.5


def test_with_the_clamp_pose_the_curve_stays_on_the_rod(pair):
    """Complete and reliable; RMS 0.029 mm and largest error 0.064 mm measured (a pixel is
    0.125 mm at the rod): bounds twice those."""
    rig, images, s, points = pair
    rec = reconstruct(images, rig.camera_set(), "curve", length=ROD.length,
                      clamp_position=(0.0, 0.0, 0.0), clamp_direction=(1.0, 0.0, 0.0))
    assert rec.complete and rec.reliable, (rec.missing, rec.flags)
    err = _errors(rec, s, points)
    assert np.sqrt(np.mean(err**2)) < 0.06e-3 and err.max() < 0.13e-3


def test_the_clamp_pose_without_a_rod_file_works(pair):
    """No length: the tip is where the rod ends in the views; the length comes out 1.1 mm
    short (the tip's rounded end and the block's corner), RMS 0.029 mm: bounds twice."""
    rig, images, s, points = pair
    rec = reconstruct(images, rig.camera_set(), "curve",
                      clamp_position=(0.0, 0.0, 0.0), clamp_direction=(1.0, 0.0, 0.0))
    assert rec.complete and rec.reliable, (rec.missing, rec.flags)
    assert abs(rec.length - ROD.length) < 2.2e-3, rec.length
    assert np.sqrt(np.mean(_errors(rec, s, points) ** 2)) < 0.06e-3
