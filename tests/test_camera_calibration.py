"""Calibration of two or more cameras: render-calibration, then calibrate, on every preset rig.

The rigs are the presets at a quarter of their resolution (640 x 480 px: the boards are still
detected, and rendering is fast), eight noise-free board views each.
"""

import json

import cv2
import numpy as np
import pytest

from rodload.vision import (
    Checkerboard,
    calibrate_cameras,
    calibrate_stereo,
    cameras_from_stereo,
    load_calibration,
)
from rodload_cli.main import main

sim = pytest.importorskip("sim")

N_VIEWS = 8
RNG = np.random.default_rng(5)
_PTS = RNG.uniform([0, -0.26, -0.26], [0.26, 0.26, 0.26], (20_000, 3))
# the working volume of the rigs (docs/rig.md): within 0.26 m of the clamp, 0.2 m of its axis
VOLUME = _PTS[(np.linalg.norm(_PTS, axis=1) <= 0.26) & (np.hypot(_PTS[:, 1], _PTS[:, 2]) <= 0.2)]


@pytest.fixture(scope="module")
def calibrated(tmp_path_factory):
    """calibrated(name) -> (name, true rig, directory of boards/ and calib.json), made once
    per rig through the command line (render-calibration, then calibrate)."""
    done = {}

    def make(name):
        if name not in done:
            root = tmp_path_factory.mktemp(name)
            rig = sim.scaled_rig(sim.load_rig(name), 0.25)
            rig_file = root / "rig.toml"
            rig_file.write_text(sim.rig_to_toml(rig))
            assert main(["render-calibration", "--rig", str(rig_file), "-o",
                         str(root / "boards"), "--views", str(N_VIEWS), "--no-noise"]) == 0
            assert main(["calibrate", str(root / "boards"), "-o", str(root / "calib.json")]) == 0
            done[name] = (name, rig, root)
        return done[name]

    return make


# Measured (this fixture, 640 x 480 px, 8 noise-free views): the calibrated cameras project the
# working volume within RMS 0.045 / 0.070 px (max 0.14 / 0.22 px) of the true ones on the
# paper rig (left / right), 0.035 / 0.113 (max 0.13 / 0.40) on the biplane, 0.031 / 0.057 /
# 0.038 (max 0.09 / 0.18 / 0.12) on the trinocular rig (left / right / rear); optical centres
# within 0.23, 0.43 and 0.32 mm. Bounds (RMS px, max px, centre m) about twice those.
BOUNDS = {"paper": (0.14, 0.45, 0.5e-3), "biplane": (0.23, 0.8, 0.9e-3),
          "trinocular": (0.12, 0.36, 0.65e-3)}


@pytest.mark.parametrize("rig_name", ["paper", "biplane", "trinocular"])
def test_calibrate_recovers_the_true_cameras(calibrated, rig_name):
    name, rig, root = calibrated(rig_name)
    cameras = load_calibration(root / "calib.json")
    assert cameras.names == list(rig.names)
    data = json.loads((root / "calib.json").read_text())
    assert data["version"] == 2 and data["reference"] == rig.names[0]
    assert set(data["world_cameras"]) == set(rig.names)
    rms_bound, max_bound, centre_bound = BOUNDS[name]
    for cam, true in zip(cameras, rig.cameras, strict=True):
        assert cam.rms < 0.1  # calibrateCamera's RMS, per camera, in the file
        assert data["n_views"][cam.name] >= N_VIEWS - 2  # a few grazing views may be missed
        assert cam.K[0, 0] == pytest.approx(true.K[0, 0], rel=1e-3)
        np.testing.assert_allclose(cam.K[:2, 2], true.K[:2, 2], atol=2.0)
        d = np.linalg.norm(cam.project(VOLUME) - true.project(VOLUME), axis=1)
        assert np.sqrt(np.mean(d**2)) < rms_bound and d.max() < max_bound, (cam.name, d.max())
        assert np.linalg.norm(cam.center - true.center) < centre_bound
    # every camera other than the reference is placed by one stereoCalibrate with it
    assert [p["cameras"] for p in data["pairs"]] == [[rig.names[0], n] for n in rig.names[1:]]
    assert all(p["rms"] < 0.1 for p in data["pairs"])


def test_two_cameras_give_the_numbers_of_calibrate_stereo(calibrated):
    _, rig, root = calibrated("paper")
    boards = root / "boards"
    read = {side: [cv2.imread(str(boards / f"{side}_{k:02d}.png"), cv2.IMREAD_GRAYSCALE)
                   for k in range(N_VIEWS)] for side in ("left", "right")}
    world = [cv2.imread(str(boards / f"world_{side}.png"), cv2.IMREAD_GRAYSCALE)
             for side in ("left", "right")]
    info = json.loads((boards / "board.json").read_text())
    pose = (np.column_stack([info["world_x_axis"], info["world_y_axis"],
                             np.cross(info["world_x_axis"], info["world_y_axis"])]),
            info["world_origin"])
    board = Checkerboard(11, 8, 0.02)
    stereo = calibrate_stereo(read["left"], read["right"], board, *world, world_board_pose=pose)
    for a, b in zip(load_calibration(root / "calib.json"), cameras_from_stereo(stereo),
                    strict=True):
        for attr in ("K", "dist", "R", "t"):
            np.testing.assert_array_equal(getattr(a, attr), getattr(b, attr))
        assert a.rms == b.rms


def test_calibrate_says_what_it_expected_in_an_empty_or_wrong_directory(tmp_path, capsys):
    empty = tmp_path / "empty"
    empty.mkdir()
    assert main(["calibrate", str(empty), "-o", str(tmp_path / "c.json")]) == 2
    err = capsys.readouterr().err
    assert "expected DIR/CAMERA_KK.png" in err and "world_CAMERA.png" in err
    assert "board.json" in err and "found no CAMERA_KK.png" in err
    one = tmp_path / "one"
    one.mkdir()
    cv2.imwrite(str(one / "left_00.png"), np.zeros((48, 64), np.uint8))
    assert main(["calibrate", str(one), "-o", str(tmp_path / "c.json")]) == 2
    assert "expected the views of two or more cameras, found only left_KK.png" in (
        capsys.readouterr().err)
    (one / "board.json").write_text(json.dumps({"cameras": ["left", "top"]}))
    assert main(["calibrate", str(one), "-o", str(tmp_path / "c.json")]) == 2
    assert "expected top_KK.png for every camera board.json lists" in capsys.readouterr().err


def test_too_few_shared_boards_say_which_camera(calibrated):
    _, rig, root = calibrated("trinocular")
    boards = root / "boards"
    views = {n: [cv2.imread(str(boards / f"{n}_{k:02d}.png"), cv2.IMREAD_GRAYSCALE)
                 for k in range(N_VIEWS)] for n in rig.names}
    board = Checkerboard(11, 8, 0.02)
    # the rear camera sees only the last four boards, the others only the first four
    views["rear"][:4] = [None] * 4
    for n in ("left", "right"):
        views[n][4:] = [None] * 4
    with pytest.raises(ValueError, match=r"expected camera 'rear' to share the board with a "
                       r"calibrated camera \(left, right\) in at least 3 views, found 0"):
        calibrate_cameras(views, board)
    views["rear"][:2] = [None] * 2
    with pytest.raises(ValueError, match=r"at least 5 views of every camera, found it in left 4,"
                       r" right 4, rear 4 of 8 views"):
        calibrate_cameras(views, board, min_views=5)


def test_a_view_a_camera_did_not_take_is_left_out(calibrated, tmp_path, capsys):
    import shutil

    _, rig, root = calibrated("trinocular")
    boards = tmp_path / "boards"
    shutil.copytree(root / "boards", boards)
    (boards / "rear_03.png").unlink()
    (boards / "world_right.png").unlink()
    capsys.readouterr()
    assert main(["calibrate", str(boards), "-o", str(tmp_path / "c.json")]) == 0
    err = capsys.readouterr().err
    assert "rear 0.0" in err and f"({N_VIEWS - 1} of {N_VIEWS} views)" in err
    assert "world pose from the world board in left, rear" in err
    data = json.loads((tmp_path / "c.json").read_text())
    assert data["n_views"]["rear"] == N_VIEWS - 1
    assert data["world_cameras"] == ["left", "rear"]


def _ring(cameras) -> str:
    """A rig file of quarter-resolution cameras at the given positions, all looking at the
    fixation point (0.11, 0, -0.03) m."""
    text = ""
    for name, position in cameras:
        text += (f'[[camera]]\nname = "{name}"\nimage_size = [640, 480]\nfx = 568.2\n'
                 f"fy = 568.2\ncx = 320.3\ncy = 239.1\ndist = [-0.1, 0.02, 0.0, 0.0, 0.0]\n"
                 f"position = {position}\nlook_at = [0.11, 0.0, -0.03]\n\n")
    return text


@pytest.mark.slow
def test_a_ring_of_four_cameras_is_calibrated_pair_by_pair(tmp_path):
    # four cameras 90 degrees apart around the rod: opposite ones share no view of a board
    path = tmp_path / "ring.toml"
    path.write_text(_ring([("front", [0.11, -0.55, -0.03]), ("top", [0.11, 0.0, 0.52]),
                           ("back", [0.11, 0.55, -0.03]), ("bottom", [0.11, 0.0, -0.58])]))
    rig = sim.load_rig(path)
    views = sim.render_calibration_views(rig, n_views=6, seed=0,
                                         options=sim.RenderOptions(noise=False))
    assert len(views.poses) == 24  # 6 per pair of neighbours
    for a, b in (("front", "back"), ("top", "bottom")):
        assert not any(x is not None and y is not None
                       for x, y in zip(views.views[a], views.views[b], strict=True))
    cameras = calibrate_cameras(views.views, Checkerboard(11, 8, 0.02), views.world,
                                world_board_pose=views.world_pose)
    links = [p["cameras"] for p in cameras.notes["pairs"]]
    assert links == [["front", "bottom"], ["front", "top"], ["bottom", "back"]]
    # measured: projections within RMS 0.05-0.11 px (max 0.24 px) of the truth, optical
    # centres within 0.46-0.81 mm (the world board seen by the top camera alone)
    points = RNG.uniform([0.01, -0.1, -0.13], [0.21, 0.1, 0.07], (2000, 3))
    for cam, true in zip(cameras, rig.cameras, strict=True):
        d = np.linalg.norm(cam.project(points) - true.project(points), axis=1)
        assert np.sqrt(np.mean(d**2)) < 0.23 and d.max() < 0.5
        assert np.linalg.norm(cam.center - true.center) < 1.6e-3


def test_a_rig_that_boards_cannot_calibrate_says_so(tmp_path):
    path = tmp_path / "rig.toml"
    path.write_text(_ring([("a", [0.11, -0.50, 0.22]), ("b", [0.11, -0.50, -0.28]),
                           ("c", [0.11, 0.55, -0.03])]))
    with pytest.raises(ValueError, match=r"no pose that every camera sees whole, and the pairs"
                       r" that share one \(a-b\) leave c without a board shared with a: this"
                       r" rig cannot be calibrated from boards"):
        sim.render_calibration_views(sim.load_rig(path), n_views=2)
