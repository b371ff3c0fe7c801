"""`rodload calibrate` and `rodload reconstruct` on image files (board views, a stereo pair)."""

import json

import cv2
import numpy as np
import pytest

from rodload_cli.main import main

sim = pytest.importorskip("sim")


def _write_views(directory, views):
    directory.mkdir()
    for name in views.names:
        for k, image in enumerate(views.views[name]):
            cv2.imwrite(str(directory / f"{name}_{k:02d}.png"), image)
        if views.world[name] is not None:
            cv2.imwrite(str(directory / f"world_{name}.png"), views.world[name])
    (directory / "board.json").write_text(json.dumps(views.board_dict()))


@pytest.fixture(scope="module")
def files(tmp_path_factory):
    """Board views (4, noise-free) and the stereo pair of a bent cantilever, on disk."""
    from test_reconstruct import RADIUS, SHAPES, planar_curve

    root = tmp_path_factory.mktemp("vision")
    rig = sim.load_rig("paper")
    views = sim.render_calibration_views(rig, n_views=4, seed=1,
                                         options=sim.RenderOptions(noise=False))
    _write_views(root / "boards", views)
    curve = planar_curve(SHAPES["cantilever"])
    left, right = sim.render_stereo(rig, curve, RADIUS, seed=5)
    cv2.imwrite(str(root / "left.png"), left)
    cv2.imwrite(str(root / "right.png"), right)
    assert main(["calibrate", str(root / "boards"), "-o", str(root / "calib.json")]) == 0
    return root, curve, views


def test_calibrate_writes_the_calibration(files, capsys):
    from rodload.vision import (
        Checkerboard,
        calibrate_stereo,
        cameras_from_stereo,
        load_calibration,
    )

    root, _, views = files
    data = json.loads((root / "calib.json").read_text())
    assert data["format"] == "rodload-calibration" and data["version"] == 2
    assert [c["name"] for c in data["cameras"]] == ["left", "right"]
    assert data["n_views"] == {"left": 4, "right": 4}
    assert all(c["rms"] < 0.1 for c in data["cameras"])
    assert data["pairs"][0]["cameras"] == ["left", "right"] and data["pairs"][0]["rms"] < 0.1
    assert data["rms_world"] < 0.1
    assert data["board"] == {"columns": 11, "rows": 8, "square": 0.02}
    # the numbers of the two-camera calibration (calibrate_stereo) on the same images
    board = Checkerboard(11, 8, 0.02)
    read = [cv2.imread(str(root / "boards" / f"{side}_{k:02d}.png"), cv2.IMREAD_GRAYSCALE)
            for side in ("left", "right") for k in range(4)]
    world = [cv2.imread(str(root / "boards" / f"world_{side}.png"), cv2.IMREAD_GRAYSCALE)
             for side in ("left", "right")]
    stereo = calibrate_stereo(read[:4], read[4:], board, *world,
                              world_board_pose=views.world_pose)
    for got, want in zip(load_calibration(root / "calib.json"), cameras_from_stereo(stereo),
                         strict=True):
        for name in ("K", "dist", "R", "t"):
            np.testing.assert_array_equal(getattr(got, name), getattr(want, name))
        assert got.rms == want.rms
    assert data["pairs"][0]["rms"] == stereo.rms_stereo


def test_reconstruct_writes_points_that_estimate_reads(files, capsys):
    from test_reconstruct import rms_to_curve

    root, curve, _ = files
    out = root / "points.csv"
    assert main(["reconstruct", "--calib", str(root / "calib.json"), "--left",
                 str(root / "left.png"), "--right", str(root / "right.png"), "--points", "40",
                 "-o", str(out)]) == 0
    assert out.read_text().splitlines()[0] == "s,x,y,z"
    table = np.loadtxt(out, delimiter=",", skiprows=1)
    assert table.shape == (40, 4)
    assert rms_to_curve(table[:, 1:], curve) < 50e-6
    capsys.readouterr()
    rod = root / "rod.toml"
    rod.write_text("length = 0.158\nradius = 0.0005\nyoung_modulus = 60e9\n"
                   "shear_modulus = 24e9\ndensity = 3032.0\n")
    assert main(["estimate", "--points", str(out), "--rod", str(rod), "--json"]) == 0
    assert "force" in json.loads(capsys.readouterr().out)


def _reconstruct(root, left, right, tmp_path):
    return main(["reconstruct", "--calib", str(root / "calib.json"), "--left", str(left),
                 "--right", str(right), "-o", str(tmp_path / "p.csv")])


def test_bad_images_exit_2_and_say_which(files, tmp_path, capsys):
    root, _, _ = files
    good = root / "left.png"
    assert _reconstruct(root, tmp_path / "nope.png", good, tmp_path) == 2
    assert "missing image" in capsys.readouterr().err
    (tmp_path / "junk.png").write_bytes(b"not a png")
    assert _reconstruct(root, good, tmp_path / "junk.png", tmp_path) == 2
    assert "unreadable image" in capsys.readouterr().err
    small = tmp_path / "small.png"
    cv2.imwrite(str(small), np.zeros((960, 1280), np.uint8))
    assert _reconstruct(root, good, small, tmp_path) == 2
    assert "images of the wrong size" in capsys.readouterr().err
    blank = tmp_path / "blank.png"
    cv2.imwrite(str(blank), np.full((1920, 2560), 30, np.uint8))
    assert _reconstruct(root, blank, blank, tmp_path) == 2
    assert "no rod visible in the left image (no contrast)" in capsys.readouterr().err


def test_too_few_boards_exit_2(files, tmp_path, capsys):
    root, _, _ = files
    boards = tmp_path / "boards"
    boards.mkdir()
    blank = np.full((1920, 2560), 30, np.uint8)
    for k in range(3):
        cv2.imwrite(str(boards / f"left_{k:02d}.png"), blank)
        cv2.imwrite(str(boards / f"right_{k:02d}.png"), blank)
    assert main(["calibrate", str(boards), "-o", str(tmp_path / "c.json")]) == 2
    err = capsys.readouterr().err
    assert "board geometry: expected --columns" in err
    assert main(["calibrate", str(boards), "--columns", "11", "--rows", "8", "--square",
                 "0.02", "-o", str(tmp_path / "c.json")]) == 2
    assert "too few boards detected" in capsys.readouterr().err
    assert main(["calibrate", str(tmp_path / "none"), "-o", str(tmp_path / "c.json")]) == 2
    assert "is not a directory" in capsys.readouterr().err


def test_reconstruct_with_a_rod_says_what_is_missing(files, tmp_path, capsys):
    root, curve, _ = files
    length = float(np.sum(np.linalg.norm(np.diff(curve, axis=0), axis=1)))
    args = ["reconstruct", "--calib", str(root / "calib.json"), "--left", str(root / "left.png"),
            "--right", str(root / "right.png"), "-o", str(tmp_path / "p.csv"), "--rod"]
    for rod_length, word in ((length, "complete;"), (length + 0.05, "INCOMPLETE;")):
        rod = tmp_path / "rod.toml"
        rod.write_text(f"length = {rod_length!r}\nradius = 0.0005\nyoung_modulus = 60e9\n"
                       "shear_modulus = 24e9\ndensity = 3032.0\n")
        assert main([*args, str(rod)]) == 0
        err = capsys.readouterr().err
        assert word in err
        assert ("incomplete: " in err) == (word == "INCOMPLETE;"), err
