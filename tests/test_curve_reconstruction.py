"""The curve method (`rodload.vision.reconstruct_curve`): round trips through the renderer.

Shapes of the Kirchhoff solver (sim.solve_rod) are rendered by `sim.render_rod` on ad-hoc rigs
of 2 or 3 cameras (small images, the rod a few pixels wide, as on the paper's rig) and on the
paper's rig (full size), grey and binary. The renderer makes grey images only: a binary
silhouette is a flat-shaded rod without blur or noise, thresholded at half its contrast. The
curve is fitted with the true cameras; the bounds are about twice what these seeds measure.
"""

import re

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


def camera(position, size=(1024, 768), f=1100.0, down=(1.0, 0.0, 0.0)):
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


FLAT = sim.RenderOptions(ambient=1.0, specular=0.0, noise=False, blur_sigma=0.0)


def silhouette(camera, dense):
    """A binary silhouette: the rod flat-shaded, no blur or noise, thresholded at half."""
    image = sim.render_rod(camera, dense, ROD.radius, FLAT)
    return np.where(image > 0.5 * (image.min() + image.max()), 255, 0).astype(np.uint8)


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
    if binary:
        return [silhouette(c, dense) for c in cams]
    return [sim.render_rod(c, dense, ROD.radius, rng=rng) for c in cams]


CLAMP = {"length": ROD.length, "clamp_position": (0, 0, 0), "clamp_direction": (1, 0, 0)}


# Point RMS to the true centreline [um] measured on these seeds, grey and binary; each
# case's bound is twice its own figure
MEASURED = {
    ("stereo", False): {"planar": 9.0, "S": 9.6, "twisted": 18.4, "twisted2": 14.8},
    ("stereo", True): {"planar": 20.4, "S": 10.2, "twisted": 24.8, "twisted2": 18.8},
    ("biplane", False): {"planar": 4.3, "C": 12.2, "S": 5.4, "twisted": 12.9, "twisted2": 6.0},
    ("biplane", True): {"planar": 8.4, "C": 9.2, "S": 8.6, "twisted": 11.6, "twisted2": 9.9},
    ("three", False): {"planar": 4.0, "C": 5.9, "S": 5.5, "twisted": 10.9, "twisted2": 6.0},
    ("three", True): {"planar": 8.0, "C": 6.3, "S": 7.3, "twisted": 8.5, "twisted2": 9.8},
}
CASES = [(kind, binary, name, 2e-6 * um)
         for (kind, binary), values in MEASURED.items() for name, um in values.items()]


@pytest.mark.parametrize(("kind", "binary", "name", "bound"), CASES)
def test_round_trip(kind, binary, name, bound):
    cams = rig(kind)
    eq = shape(name)
    rec = reconstruct_curve(render(cams, eq, binary), camera_set(cams), **CLAMP)
    rms, _ = errors(rec, eq)
    assert rec.complete and rec.reliable, rec.missing + rec.flags
    assert rms < bound
    # reprojection RMS measured 0.017 to 0.039 px (grey), 0.023 to 0.139 px (binary)
    assert all(v < (0.28 if binary else 0.08) for v in rec.view_rms.values())
    np.testing.assert_allclose(rec.s[-1], ROD.length)
    np.testing.assert_allclose(np.linalg.norm(np.diff(rec.points, axis=0), axis=1).sum(),
                               ROD.length, rtol=1e-3)


def test_tip_leaving_the_image_is_incomplete_and_named():
    cams = rig("stereo")
    eq = shape("C")  # its tip leaves the first camera's image (at its right border)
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
    # measured: 2 to 17 um along the rod, 79 um at the tip (the last point: the rod's
    # rounded end blurs where it ends; not yet the goal)
    assert np.max(d[:-1]) < 34e-6
    assert d[-1] < 160e-6


def test_without_clamp_pose_the_clamp_is_the_end_nearer_the_origin():
    cams = rig("three")
    eq = shape("twisted")
    rec = reconstruct_curve(render(cams, eq), camera_set(cams), length=ROD.length)
    rms, _ = errors(rec, eq)
    assert rec.complete and not rec.clamp_given
    assert np.linalg.norm(rec.points[0]) < 1e-3  # measured 0.2 mm
    assert rms < 30e-6


@pytest.mark.parametrize("kind", ["biplane", "three"])
@pytest.mark.parametrize("name", ["C", "S", "twisted"])
def test_clamp_position_without_its_direction(kind, name):
    """The clamp's place known, its direction not: the direction is searched over the whole
    sphere (a C-shaped rod's tip lies about 90 degrees off its clamp's direction, so the
    chord to the tip is no guess)."""
    cams = rig(kind)
    eq = shape(name)
    rec = reconstruct_curve(render(cams, eq), camera_set(cams), length=ROD.length,
                            clamp_position=(0, 0, 0))
    rms, _ = errors(rec, eq)
    assert rec.complete and rec.reliable, rec.missing + rec.flags
    # measured 5.7 to 13.4 um over the six cases: twice the largest
    assert rms < 27e-6
    assert rec.clamp_direction @ np.array([1.0, 0, 0]) > np.cos(np.radians(1.0))


def test_bad_input_is_named():
    cams = rig("stereo")
    cs = camera_set(cams)
    img = np.zeros((768, 1024), np.uint8)
    with pytest.raises(ValueError, match=r"images: expected one per camera \(2"):
        reconstruct_curve([img], cs)
    with pytest.raises(ValueError, match="view 'cam1': expected an image of 1024 x 768 px"):
        reconstruct_curve([img, img[:10]], cs)
    with pytest.raises(ValueError, match="view 'cam0': no rod visible"):
        reconstruct_curve([img, img], cs)
    with pytest.raises(ValueError, match="clamp_direction: given without clamp_position"):
        reconstruct_curve([img, img], cs, clamp_direction=(1, 0, 0))


class _Polyline:
    """A given centreline with the `sample` interface of `sim.RodEquilibrium` (for `render`)."""

    def __init__(self, points):
        self.points = points

    def sample(self, n):
        from types import SimpleNamespace

        idx = np.linspace(0, len(self.points) - 1, n).round().astype(int)
        return SimpleNamespace(positions=self.points[idx])


def _reconstruct_given(cams, points, binary):
    length = float(np.sum(np.linalg.norm(np.diff(points, axis=0), axis=1)))
    d0 = (points[1] - points[0]) / np.linalg.norm(points[1] - points[0])
    rec = reconstruct_curve(render(cams, _Polyline(points), binary), camera_set(cams),
                            length=length, clamp_position=points[0], clamp_direction=d0)
    from scipy.spatial import cKDTree

    return rec, cKDTree(points).query(rec.points)[0]


@pytest.mark.parametrize(("binary", "bound"), [(False, 76e-6), (True, 66e-6)])
def test_a_shape_crossing_itself_in_one_view(binary, bound):
    """A trochoid: seen from above (the biplane's second camera) it loops over itself."""
    t = np.linspace(0, 1, 2001)
    r, v, w = 0.02, 0.08, 0.03
    points = np.column_stack([r * np.sin(2 * np.pi * t) + v * t, r * (1 - np.cos(2 * np.pi * t)),
                              w * t])
    rec, d = _reconstruct_given(rig("biplane"), points, binary=binary)
    assert rec.complete and rec.reliable, rec.missing + rec.flags
    assert np.sqrt(np.mean(d**2)) < bound  # measured 38 um (grey), 33 um (binary)


def test_a_stretch_along_the_epipolar_lines_has_a_larger_std():
    """Straight along x, a bend, then a third of the rod along the pair's baseline (0, 1, 1):
    that stretch lies in an epipolar plane, where two views do not fix its depth."""
    a, radius, b = 0.10, 0.02, 0.06
    d1, d2 = np.array([1.0, 0, 0]), np.array([0, 1.0, 1.0]) / np.sqrt(2)
    angle = np.arccos(d1 @ d2)
    n = np.cross(np.cross(d1, d2), d1)
    n /= np.linalg.norm(n)
    s = np.linspace(0, a + radius * angle + b, 2001)
    th = np.clip((s - a) / radius, 0, angle)[:, None]
    bend = a * d1 + radius * np.sin(th) * d1 + radius * (1 - np.cos(th)) * n
    points = np.where((s <= a)[:, None], s[:, None] * d1, bend)
    points = points + np.clip(s - a - radius * angle, 0, None)[:, None] * d2
    rec, d = _reconstruct_given(rig("stereo"), points, binary=False)
    start = a + radius * angle
    # complete, but flagged: the stretch's position is the smoothness prior's (prior_share),
    # and the flag names it, from where it starts (131 mm) to the tip (191 mm); the curve's
    # misfit there is systematic too
    assert rec.complete, rec.missing
    held = [f for f in rec.flags if "mm: the views fix less than 50% of the curve's " in f]
    assert len(held) == 1, rec.flags
    stretches = [(float(a), float(b)) for a, b in re.findall(r"([\d.]+) to ([\d.]+)", held[0])]
    assert any(abs(a - 1e3 * start) < 5 and abs(b - 1e3 * rec.s[-1]) < 1.5
               for a, b in stretches), held
    on = rec.s > start + 0.01
    off = (rec.s < start - 0.01) & (rec.s > 0.02)
    # measured: std 0.48 mm on the stretch (the prior's, of stated strength), 5 um elsewhere
    assert np.median(rec.std[on]) > 10 * np.median(rec.std[off])
    # measured RMS 65 um off the stretch, 0.77 mm on it: the two views leave its depth to the
    # tip's image end, whose rounded end blurs it; the std there says as much
    assert np.sqrt(np.mean(d[off] ** 2)) < 132e-6
    assert np.sqrt(np.mean(d[on] ** 2)) < 1.0e-3
    assert np.sqrt(np.mean(d[on] ** 2)) < 3 * np.median(rec.std[on])


def test_inconsistent_calibration_is_whole_but_unreliable():
    cams = rig("three")
    eq = shape("planar")
    images = render(cams, eq)
    good = camera_set(cams)
    # the third camera's principal point 5 px off: the views no longer meet in one curve
    bad = list(good)
    K = bad[2].K.copy()
    K[0, 2] += 5.0
    bad[2] = CameraModel(bad[2].name, bad[2].image_size, K, bad[2].dist, bad[2].R, bad[2].t)
    rec = reconstruct_curve(images, CameraSet(tuple(bad)), **CLAMP)
    assert rec.complete and not rec.reliable
    assert any(f.startswith("view 'cam") for f in rec.flags), rec.flags
    assert reconstruct_curve(images, good, **CLAMP).reliable


def test_cli_three_cameras_version_2_file_exit_6_when_unreliable(tmp_path, capsys):
    """`rodload reconstruct --image` x 3 with a version-2 calibration in the clamp's frame
    ("world": "clamp": the clamp pose is the conventions'); a camera 5 px off: exit 6, the
    points file written with reliable: false."""
    import cv2

    from rodload import read_points_file
    from rodload.vision import save_calibration
    from rodload_cli.main import main

    cams = rig("three")
    images = render(cams, shape("planar"))
    paths = []
    for i, image in enumerate(images):
        paths += ["--image", str(tmp_path / f"v{i}.png")]
        cv2.imwrite(paths[-1], image)
    rod = tmp_path / "rod.toml"
    rod.write_text("length = 0.158\nradius = 0.0005\nyoung_modulus = 60e9\n"
                   "shear_modulus = 24e9\ndensity = 3032.0\n")
    good = camera_set(cams)
    K = good[2].K.copy()
    K[0, 2] += 5.0
    bad = CameraModel(good[2].name, good[2].image_size, K, good[2].dist, good[2].R, good[2].t)
    for name, cameras, status in (("good", good, 0),
                                  ("bad", CameraSet((good[0], good[1], bad)), 6)):
        calib = tmp_path / f"{name}.json"
        save_calibration(calib, CameraSet(cameras.cameras, {"world": "clamp"}))
        out = tmp_path / f"{name}.csv"
        assert main(["reconstruct", "--calib", str(calib), *paths, "--rod", str(rod),
                     "-o", str(out)]) == status
        err = capsys.readouterr().err
        pf = read_points_file(out)
        assert pf.complete and pf.reliable == (status == 0)
        np.testing.assert_allclose(pf.clamp_position, 0.0, atol=1e-12)
        assert ("unreliable: view 'cam2'" in err) == (status == 6), err


PAPER_LOADS = {  # scenarios: fig12 C-3d-2 and fig5_fig6 3d-1 (paper_sim rod, self-weight)
    "C-3d-2": ((-0.1, 0.05, 0.15), (-0.02, -0.03, -0.04)),
    "3d-1": ((-0.6, 0.5, -0.4), (0.06, 0.03, -0.04)),
    "3d-4": ((-0.2, 1.2, -1.3), (-0.065, -0.02, 0.03)),
}


def paper_case(name, seed=0):
    paper = sim.load_rig("paper")
    rod = load_rod("scenarios/rods/paper_sim.toml")
    force, moment = PAPER_LOADS[name]
    eq = sim.solve_rod(rod, force=force, moment=moment, gravity=(0, 0, -9.81),
                       solver="kirchhoff")
    imgs = sim.render_stereo(paper, eq.sample(401).positions, rod.radius, seed=seed)
    rec = reconstruct_curve(imgs, camera_set([paper.left, paper.right], ["left", "right"]),
                            length=rod.length, clamp_position=(0, 0, 0),
                            clamp_direction=(1, 0, 0))
    return rec, eq


# measured point RMS [um] on the paper rig with its true cameras (seed 0): each bound twice
# that. 3d-1 is complete but not yet accurate: its stretch seen end-on in the left view and
# its tip stretch along the epipolar lines leave 0.1 to 0.4 mm, and it is flagged unreliable
PAPER_MEASURED = {"C-3d-2": 7.7, "3d-1": 90.0}


@pytest.mark.parametrize("name", ["C-3d-2", "3d-1"])
def test_a_stretch_seen_end_on_is_followed(name):
    """A stretch of rod along a camera's line of sight is dim (its shading) and short in that
    view: the centreline's thresholds follow the rod's local contrast, so it keeps its
    samples and the curve follows it (C-3d-2, 3d-1 of the studies were incomplete)."""
    rec, eq = paper_case(name)
    rms, _ = errors(rec, eq)
    assert rec.complete, rec.missing
    assert rms < 2e-6 * PAPER_MEASURED[name]


def test_a_hook_along_the_epipolar_lines_is_held_by_the_prior():
    """3d-4 of the studies: its last 150 mm run along the epipolar lines in the left view and
    back along themselves (a hook) in the right one. The samples of the merged profile are
    left out, the cover there is the rod's body, and a second, compliant growth finds the
    hook: complete. Its depth is left to the smoothness prior, so the shape there is not
    fixed by the images; the per-point std says the stretch is weak."""
    rec, eq = paper_case("3d-4")
    rms, _ = errors(rec, eq)
    assert rec.complete, rec.missing
    # and it says so: the stretch the views leave to the prior is named, the result unreliable
    assert not rec.reliable
    assert any(re.match(r"s = [\d., to]+ mm: the views fix less than 50%", f)
               for f in rec.flags), rec.flags
    # measured: 1.0 mm RMS (the stiff growth alone: 7.9 mm, flagged); std 1.4 um before the
    # hook (s < 110 mm), 16 to 47 um on it (s > 150 mm), a lower bound of the error there
    assert rms < 2.0e-3
    assert np.median(rec.std[rec.s > 0.15]) > 5 * np.median(rec.std[(rec.s > 0.01)
                                                                     & (rec.s < 0.11)])


def test_the_points_covariance_carries_the_calibration_as_its_draws_do():
    """A calibration covariance enters the points as refits on cameras drawn from it do.

    The paper rig's true cameras with a diagonal covariance (0.3 px in the intrinsics, 1e-5
    of the distortion, 20 urad and 20 um in the poses), the clamp pose given: the points'
    covariance with it minus without it against the spread of 12 refits of the same samples
    on drawn cameras, RMS over the points of their std per coordinate: measured 1.06 (12
    draws spread a standard deviation by about 20 %).
    """
    from rodload.vision import centreline_from_image
    from rodload.vision._multiview import curve_from_centrelines

    rod = load_rod("scenarios/rods/paper_sim.toml")
    eq = sim.solve_rod(rod, force=(0.0, -0.5, -1.0), moment=(0.02, 0.0, 0.01),
                       gravity=(0, 0, -9.81), solver="kirchhoff")
    rig_ = sim.load_rig("paper")
    cameras = rig_.camera_set()
    images = sim.render_views(rig_, eq.sample(4001).positions, rod.radius, seed=1)
    lines = [centreline_from_image(im, None, view=c.name)
             for c, im in zip(cameras, images, strict=True)]
    names = cameras.calibration_names()
    std = np.array([0.3 if n.split(".")[1] in ("fx", "fy", "cx", "cy") else
                    1e-5 if n.split(".")[1][0] in "kp" else 2e-5 for n in names])
    uncertain = type(cameras)(cameras.cameras, dict(cameras.notes),
                              covariance=np.diag(std**2))
    pose = {"length": rod.length, "clamp_position": (0, 0, 0), "clamp_direction": (1, 0, 0)}
    exact = curve_from_centrelines(lines, cameras, **pose)
    rec = curve_from_centrelines(lines, uncertain, initial=exact, **pose)
    part = np.einsum("iaia->ia", rec.covariance) - np.einsum("iaia->ia", exact.covariance)
    assert np.all(part > -1e-18)
    rng = np.random.default_rng(5)
    c0 = cameras.calibration_vector()
    draws = [curve_from_centrelines(
        lines, cameras.with_calibration_vector(c0 + std * rng.normal(size=len(c0))),
        initial=rec, **pose).points for _ in range(12)]
    spread = np.std(draws, axis=0, ddof=1)  # (n, 3)
    ratio = np.sqrt(np.mean(spread[1:] ** 2) / np.mean(part[1:]))  # the clamp point is fixed
    print("spread of the draws / propagated", round(float(ratio), 3))
    assert 0.6 < ratio < 1.6
