"""The curve method (`rodload.vision.reconstruct_curve`): round trips through the renderer.

Shapes of the Kirchhoff solver (sim.solve_rod) are rendered by `sim.render_rod` on ad-hoc rigs
of 2 or 3 cameras (small images, the rod a few pixels wide, as on the paper's rig) and on the
paper's rig (full size), grey and binary (the grey image thresholded at half its contrast:
the renderer makes grey images only). The curve is fitted with the true cameras; the bounds
are about twice the point RMS measured on these seeds.
"""

import numpy as np
import pytest

from rodload import load_rod
from rodload.vision import CameraModel, CameraSet, reconstruct_curve

sim = pytest.importorskip("sim")
from sim._camera import look_at  # noqa: E402

ROD = load_rod("scenarios/rods/paper_cantilever.toml")  # 158 mm, radius 0.5 mm
LOADS = {  # tip force [N] and moment [N m]: planar, C, S and two twisted 3D shapes
    "planar": ((0.0, 0.0, -0.3), (0.0, 0.0, 0.0)),
    "C": ((-0.15, 0.0, 0.3), (0.0, 0.0, 0.0)),
    "S": ((0.0, 0.0, 0.3), (0.0, 0.03, 0.0)),
    "twisted": ((0.0, 0.25, -0.3), (0.03, 0.0, 0.0)),
    "twisted2": ((0.1, -0.3, 0.25), (0.02, 0.02, 0.02)),
}
TARGET = np.array([0.07, 0.0, -0.02])


def camera(position, size=(800, 600), f=1100.0, down=(1.0, 0.0, 0.0)):
    R, t = look_at(position, TARGET, down)
    K = [[f, 0, size[0] / 2 - 0.5], [0, f, size[1] / 2 - 0.5], [0, 0, 1]]
    return sim.Camera(size, np.array(K), np.array([-0.05, 0.01, 0.0, 0.0, 0.0]), R, t)


def rig(kind):
    """Small-image rigs: a 30-degree pair, a 90-degree biplane pair, three cameras."""
    d = 0.3
    up = np.array([0.0, -np.sin(np.radians(60)), np.cos(np.radians(60))])
    if kind == "stereo":
        dirs = [up, np.array([0.0, -np.sin(np.radians(30)), np.cos(np.radians(30))])]
    elif kind == "biplane":
        dirs = [np.array([0.0, -1.0, 0.0]), np.array([0.0, 0.0, 1.0])]
    else:
        dirs = [np.array([0.0, -1.0, 0.0]), np.array([0.0, 0.0, 1.0]),
                np.array([0.3, -0.6, 0.7]) / np.linalg.norm([0.3, -0.6, 0.7])]
    return [camera(TARGET + d * u) for u in dirs]


def camera_set(cams, names=None):
    names = names or [f"cam{i}" for i in range(len(cams))]
    return CameraSet(tuple(CameraModel(n, c.image_size, c.K, c.dist, c.R, c.t)
                           for n, c in zip(names, cams, strict=True)))


def silhouette(image):
    lo, hi = np.percentile(image, 50), image.max()
    return np.where(image > 0.5 * (lo + hi), 255, 0).astype(np.uint8)


def shape(name, rod=ROD):
    force, moment = LOADS[name]
    return sim.solve_rod(rod, force=force, moment=moment, gravity=(0, 0, 0), solver="kirchhoff")


def errors(rec, eq):
    from scipy.spatial import cKDTree

    d, _ = cKDTree(eq.sample(20001).positions).query(rec.points)
    return float(np.sqrt(np.mean(d**2))), float(d.max())


def render(cams, eq, binary=False, seed=0):
    rng = np.random.default_rng(seed)
    dense = eq.sample(401).positions
    imgs = [sim.render_rod(c, dense, ROD.radius, rng=rng) for c in cams]
    return [silhouette(i) for i in imgs] if binary else imgs


CLAMP = {"length": ROD.length, "clamp_position": (0, 0, 0), "clamp_direction": (1, 0, 0)}


# point RMS to the true centreline [m]: about twice what these seeds measure
# (stereo planar 3.6 um, twisted 7.5 um; biplane planar 35 um, twisted 3.9 um; three
# cameras planar 20 um, twisted 3.5 um)
CASES = [("stereo", "planar", 8e-6), ("stereo", "twisted", 15e-6),
         ("biplane", "planar", 70e-6), ("biplane", "twisted", 8e-6),
         ("three", "planar", 40e-6), ("three", "twisted", 8e-6)]


@pytest.mark.parametrize(("kind", "name", "bound"), CASES)
def test_round_trip_grey(kind, name, bound):
    cams = rig(kind)
    eq = shape(name)
    rec = reconstruct_curve(render(cams, eq), camera_set(cams), **CLAMP)
    rms, _ = errors(rec, eq)
    assert rec.complete and rec.reliable, rec.missing + rec.flags
    assert rms < bound
    assert all(v < 0.2 for v in rec.view_rms.values())  # measured 0.013 to 0.12 px
    np.testing.assert_allclose(rec.s[-1], ROD.length)
    np.testing.assert_allclose(np.linalg.norm(np.diff(rec.points, axis=0), axis=1).sum(),
                               ROD.length, rtol=1e-3)


def test_tip_leaving_the_image_is_incomplete_and_named():
    cams = rig("stereo")
    eq = shape("C")  # its tip leaves the first camera's image
    rec = reconstruct_curve(render(cams, eq), camera_set(cams, ["top", "side"]), **CLAMP)
    assert not rec.complete
    assert any(m.startswith("view 'top': ") and " mm" in m for m in rec.missing), rec.missing


def test_paper_rig_full_size():
    """The paper's rig (2560 x 1920) and simulated rod (260 mm) under a C-shaping load."""
    paper = sim.load_rig("paper")
    rod = load_rod("scenarios/rods/paper_sim.toml")
    eq = sim.solve_rod(rod, force=(0, 0.1, 0.45), solver="kirchhoff")
    imgs = sim.render_stereo(paper, eq.sample(401).positions, rod.radius, seed=0)
    cs = camera_set([paper.left, paper.right], ["left", "right"])
    rec = reconstruct_curve(imgs, cs, length=rod.length, clamp_position=(0, 0, 0),
                            clamp_direction=(1, 0, 0), n_points=27)
    assert rec.complete and rec.reliable
    from scipy.spatial import cKDTree

    d, _ = cKDTree(eq.sample(20001).positions).query(rec.points)
    # measured: 1 to 6 um along the rod, 104 um at the tip (the last point, where the curve
    # bends off: not yet at the goal)
    assert np.max(d[:-1]) < 12e-6
    assert d[-1] < 0.2e-3


def test_without_clamp_pose_the_clamp_is_the_end_nearer_the_origin():
    cams = rig("three")
    eq = shape("twisted")
    rec = reconstruct_curve(render(cams, eq), camera_set(cams), length=ROD.length)
    rms, _ = errors(rec, eq)
    assert rec.complete and not rec.clamp_given
    assert np.linalg.norm(rec.points[0]) < 1e-3  # measured 0.2 mm
    assert rms < 30e-6


def test_bad_input_is_named():
    cams = rig("stereo")
    cs = camera_set(cams)
    img = np.zeros((600, 800), np.uint8)
    with pytest.raises(ValueError, match=r"images: expected one per camera \(2"):
        reconstruct_curve([img], cs)
    with pytest.raises(ValueError, match="view 'cam1': expected an image of 800 x 600 px"):
        reconstruct_curve([img, img[:10]], cs)
    with pytest.raises(ValueError, match="view 'cam0': no rod visible"):
        reconstruct_curve([img, img], cs)
    with pytest.raises(ValueError, match="clamp_direction: given without clamp_position"):
        reconstruct_curve([img, img], cs, clamp_direction=(1, 0, 0))
