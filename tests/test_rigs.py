"""Rigs of two or more cameras: the presets, rig files and their errors, the true CameraSet."""

import itertools

import numpy as np
import pytest

import sim

RNG = np.random.default_rng(3)


def test_the_presets_and_their_cameras():
    assert sim.rig_names() == ["paper", "biplane", "trinocular"]
    paper, biplane, tri = (sim.load_rig(n) for n in sim.rig_names())
    assert paper.names == biplane.names == ("left", "right")
    assert tri.names == ("left", "right", "rear")
    # the biplane: the paper's cameras 90 degrees apart, 0.55 m from the fixation
    assert np.degrees(biplane.vergence) == pytest.approx(90.0, abs=1e-6)
    for rig, distance in ((biplane, 0.55), (tri, 0.6)):
        np.testing.assert_allclose(rig.fixation, [0.11, 0.0, -0.03], atol=1e-8)
        for cam in rig.cameras:
            assert np.linalg.norm(cam.center - rig.fixation) == pytest.approx(distance, abs=1e-7)
    # the trinocular rig: every pair 51.3 degrees apart (a 30-degree cone, 120 degrees around)
    for a, b in itertools.combinations(tri.cameras, 2):
        angle = np.degrees(np.arccos(a.R[2] @ b.R[2]))
        assert angle == pytest.approx(np.degrees(np.arccos(0.625)), abs=1e-5)
    # the rod runs down every image from the clamp (top) to the tip (bottom)
    for rig in (biplane, tri):
        for cam in rig.cameras:
            uv = cam.project([[0, 0, 0], [0.26, 0, 0]])
            assert uv[1, 1] - uv[0, 1] > 800


@pytest.mark.parametrize("name", ["paper", "biplane", "trinocular"])
def test_every_preset_keeps_the_working_volume_in_view(name):
    """Every point within 0.26 m of the clamp, x >= 0, at most 0.2 m off the rod's axis."""
    rig = sim.load_rig(name)
    pts = RNG.uniform([0, -0.26, -0.26], [0.26, 0.26, 0.26], (100_000, 3))
    keep = (np.linalg.norm(pts, axis=1) <= 0.26) & (np.hypot(pts[:, 1], pts[:, 2]) <= 0.2)
    for cam in rig.cameras:
        uv = cam.project(pts[keep])
        assert np.all(uv >= 20) and np.all(uv <= np.array(cam.image_size) - 21)


@pytest.mark.slow
def test_every_preset_sees_the_study_rods_whole():
    """The Fig. 5/6, Fig. 12 and vision-study shapes (Kirchhoff solver), 20 px inside."""
    from rodload import Rod
    from scenarios import load_scenario
    from scenarios._scenario import SCENARIO_DIR

    shapes = {}
    for study in ("fig5_fig6_simulated_rods", "fig12_c_s_shapes", "vision_sensitivity"):
        for case in load_scenario(SCENARIO_DIR / f"{study}.toml").cases:
            load = case["load"]
            key = (str(case["rod"]), tuple(load["force"]), tuple(load["moment"]))
            if key not in shapes:
                eq = sim.solve_rod(Rod(**case["rod"]), load["force"], load["moment"],
                                   case["gravity"], solver="kirchhoff")
                shapes[key] = eq.sample(101).positions
    assert len(shapes) == 14  # the vision study's two are Fig. 5/6 ones
    points = np.concatenate(list(shapes.values()))
    # the shapes reach 0.19 m above and 0.2 m below the clamp, 0.21 m to the side
    assert points[:, 2].max() > 0.18 and points[:, 2].min() < -0.19
    for name in sim.rig_names():
        for cam in sim.load_rig(name).cameras:
            uv = cam.project(points)
            assert np.all(uv >= 20) and np.all(uv <= np.array(cam.image_size) - 21), name


@pytest.mark.parametrize("name", ["paper", "biplane", "trinocular"])
def test_rig_file_round_trip(tmp_path, name):
    rig = sim.load_rig(name)
    path = tmp_path / "rig.toml"
    path.write_text(sim.rig_to_toml(rig))
    back = sim.load_rig(path)
    assert back.names == rig.names
    for a, b in zip(rig.cameras, back.cameras, strict=True):
        assert a.image_size == b.image_size
        for attr in ("K", "dist", "R", "t"):
            np.testing.assert_array_equal(getattr(a, attr), getattr(b, attr))
    assert back.board == rig.board
    np.testing.assert_array_equal(back.world_board_origin, rig.world_board_origin)
    if rig.world_board_rotation is None:
        assert back.world_board_rotation is None
    else:
        np.testing.assert_allclose(back.world_board_rotation, rig.world_board_rotation,
                                   atol=1e-15)


def test_the_two_camera_form_reads_as_left_and_right(tmp_path):
    text = sim.rig_to_toml(sim.load_rig("paper"))
    old = text.replace('[[camera]]\nname = "left"', "[left]").replace(
        '[[camera]]\nname = "right"', "[right]")
    assert "[[camera]]" not in old
    path = tmp_path / "old.toml"
    path.write_text(old)
    rig, paper = sim.load_rig(path), sim.load_rig("paper")
    assert rig.names == ("left", "right")
    for a, b in zip(rig.cameras, paper.cameras, strict=True):
        np.testing.assert_array_equal(a.R, b.R)
        np.testing.assert_array_equal(a.K, b.K)
    # StereoRig is the two-camera rig named left and right
    stereo = sim.StereoRig(paper.left, paper.right, paper.board)
    assert isinstance(stereo, sim.Rig) and stereo.names == ("left", "right")
    assert stereo.right is paper.right


CAMERA = """
[[camera]]
name = "{name}"
image_size = [640, 480]
fx = 500.0
fy = 500.0
cx = 320.0
cy = 240.0
dist = [0.0, 0.0, 0.0, 0.0, 0.0]
position = {position}
look_at = [0.0, 0.0, 0.0]
"""
THREE = "".join(CAMERA.format(name=n, position=p) for n, p in
                (("a", "[0.0, -0.5, 0.0]"), ("b", "[0.0, 0.0, 0.5]"), ("c", "[0.3, -0.3, 0.3]")))


@pytest.mark.parametrize(("text", "message"), [
    (THREE.replace('name = "b"', 'name = "a"'),
     r"camera\[1\]: key 'name': expected a name not used by another camera, got 'a'"),
    (THREE.replace('name = "c"\n', ""), r"camera\[2\]: key 'name': expected a name"),
    (THREE.replace('name = "c"', 'name = "world"'), r"camera\[2\]: key 'name'.*not 'world'"),
    (THREE.replace('name = "b"', 'name = "b c"'), r"camera\[1\]: key 'name'"),
    (CAMERA.format(name="a", position="[0.0, -0.5, 0.0]"),
     r"expected two or more \[\[camera\]\] tables, got 1"),
    (THREE.replace('name = "b"\nimage_size = [640, 480]\nfx = 500.0',
                   'name = "b"\nimage_size = [640, 480]\nfx = 0.0'),
     r"rig\.toml: b: key 'fx': expected a number > 0"),
    (THREE + "\n[lens]\nf = 1\n", r"unknown table\(s\) \['lens'\]"),
    (THREE + "\n[board]\ncolumns = 9\nrows = 6\nsquare = 0.02\nworld_x_axis = [1.0, 0, 0]\n",
     r"board: missing key 'world_y_axis'"),
    (THREE + "\n[board]\ncolumns = 9\nrows = 6\nsquare = 0.02\nworld_x_axis = [1.0, 0, 0]\n"
     "world_y_axis = [1.0, 0, 0]\n", r"board: .* expected two orthogonal unit vectors"),
    ("", r"missing table 'left' \(or expected \[\[camera\]\] tables\)"),
])
def test_rig_file_errors_name_the_camera_and_key(tmp_path, text, message):
    path = tmp_path / "rig.toml"
    path.write_text(text)
    with pytest.raises(ValueError, match=message):
        sim.load_rig(path)


def test_three_cameras_from_a_file(tmp_path):
    path = tmp_path / "rig.toml"
    path.write_text(THREE)
    rig = sim.load_rig(path)
    assert rig.names == ("a", "b", "c") and len(rig) == 3
    # no cameras called left and right: the first two stand for them
    assert rig.left is rig.cameras[0] and rig.right is rig.cameras[1]
    assert rig.camera("c") is rig.cameras[2]
    np.testing.assert_allclose(rig.fixation, 0.0, atol=1e-12)  # every axis meets the origin
    with pytest.raises(ValueError, match=r"camera 'd': expected one of the rig's cameras"):
        rig.camera("d")


@pytest.mark.parametrize("word", ["papr", "Paper", "biplane2"])
def test_unknown_rig_names_list_the_presets(word):
    with pytest.raises(ValueError, match=rf"rig '{word}': unknown rig; expected one of paper, "
                       r"biplane, trinocular or the path of a rig file"):
        sim.load_rig(word)


def test_the_true_camera_set_projects_as_the_rig():
    rig = sim.load_rig("trinocular")
    cameras = rig.camera_set()
    assert cameras.names == ["left", "right", "rear"]
    points = RNG.uniform([0, -0.1, -0.1], [0.26, 0.1, 0.1], (50, 3))
    for model, cam in zip(cameras, rig.cameras, strict=True):
        np.testing.assert_allclose(model.project(points), cam.project(points), atol=1e-9)


def test_a_scaled_rig_keeps_the_pixel_centre_convention():
    rig = sim.load_rig("biplane")
    small = sim.scaled_rig(rig, 0.25)
    points = RNG.uniform([0, -0.1, -0.1], [0.26, 0.1, 0.1], (50, 3))
    for a, b in zip(rig.cameras, small.cameras, strict=True):
        assert b.image_size == (640, 480)
        # pixel centres: (u + 0.5) / 4 - 0.5
        np.testing.assert_allclose(b.project(points), (a.project(points) + 0.5) / 4 - 0.5,
                                   atol=1e-9)
    with pytest.raises(ValueError, match="resolution: expected a scale > 0"):
        sim.scaled_rig(rig, 0)
