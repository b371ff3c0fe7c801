"""`rodload calibrate` and `rodload reconstruct` on image files (board views, a stereo pair)."""

import json
import re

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
    from rodload import read_points_file

    assert out.read_text().splitlines()[0] == "# rodload points 1"
    pf = read_points_file(out)
    assert pf.points.shape == (40, 3) and pf.complete and pf.reliable
    assert pf.std[0] == 0 and np.all(pf.std[1:] > 0)  # the clamp is given: exact
    # the full covariance in the file's block, its diagonal the std column's (9 digits)
    assert pf.covariance.shape == (40, 3, 40, 3)
    np.testing.assert_allclose(np.sqrt(np.einsum("iaia->i", pf.covariance) / 3), pf.std,
                               rtol=1e-6, atol=1e-6 * pf.std.max())
    # the calibration's world frame is the clamp's (world board): the curve starts there
    np.testing.assert_allclose(pf.clamp_position, 0.0, atol=1e-12)
    assert rms_to_curve(pf.points, curve) < 50e-6
    capsys.readouterr()
    rod = root / "rod.toml"
    rod.write_text("length = 0.158\nradius = 0.0005\nyoung_modulus = 60e9\n"
                   "shear_modulus = 24e9\ndensity = 3032.0\n")
    assert main(["estimate", "--points", str(out), "--rod", str(rod), "--json"]) == 0
    assert "force" in json.loads(capsys.readouterr().out)
    # the same points as a plain x, y, z file: smoothed points, their noise unknown, the
    # interval a lower bound (exit 6, docs/estimator.md "Correlated point errors")
    plain = root / "plain.csv"
    np.savetxt(plain, pf.points, delimiter=",", header="x,y,z", comments="")
    assert main(["estimate", "--points", str(plain), "--rod", str(rod), "--json"]) == 6
    flags = json.loads(capsys.readouterr().out)["flags"]
    assert any(f.startswith("smoothed points: the rod model leaves") for f in flags), flags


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
    assert "view 'right': expected an image of 2560 x 1920 px" in capsys.readouterr().err
    blank = tmp_path / "blank.png"
    cv2.imwrite(str(blank), np.full((1920, 2560), 30, np.uint8))
    assert _reconstruct(root, blank, blank, tmp_path) == 2
    assert "view 'left': no rod visible (no contrast)" in capsys.readouterr().err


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
    rod = tmp_path / "rod.toml"
    rod.write_text(f"length = {length!r}\nradius = 0.0005\nyoung_modulus = 60e9\n"
                   "shear_modulus = 24e9\ndensity = 3032.0\n")
    assert main([*args, str(rod)]) == 0
    assert "complete," in capsys.readouterr().err
    # a rod 50 mm longer than the one in the images: refused (exit 4), where the curve
    # stops matching the rod named, nothing written; with --allow-partial written and marked
    rod.write_text(f"length = {length + 0.05!r}\nradius = 0.0005\nyoung_modulus = 60e9\n"
                   "shear_modulus = 24e9\ndensity = 3032.0\n")
    out = tmp_path / "partial.csv"
    args[args.index("-o") + 1] = str(out)
    assert main([*args, str(rod)]) == 4
    err = capsys.readouterr().err
    assert "reconstruction incomplete, nothing written: " in err and not out.exists()
    # the message says where the curve leaves the rod: beyond the rod's true length, either
    # as the curve folding back there or as curve with no rod under it (which of the two the
    # fit of the too-long curve meets first turns on its last bits of rounding)
    where = [float(v) for v in re.findall(r"(?:folds back at s = |no rod in the image along "
                                          r"s = )([\d.]+)", err)]
    assert where and all(1e3 * length - 5 <= v <= 1e3 * (length + 0.05) for v in where), err
    # written (0, or 6 where the fit of the too-long curve is flagged as well)
    assert main([*args, str(rod), "--allow-partial"]) in (0, 6)
    from rodload import read_points_file

    pf = read_points_file(out)
    assert pf.complete is False
    assert "folds back" in pf.missing or "no rod in the image along" in pf.missing


def test_chain_simulate_render_reconstruct_estimate(files, tmp_path, capsys):
    """The README chain on the calibrated paper rig: a simulated rod under a tip load,
    rendered, reconstructed (curve method, --rod) and estimated; errors against the load."""
    root, _, _ = files
    rod = tmp_path / "rod.toml"
    rod.write_text("length = 0.26\nradius = 0.0005\nyoung_modulus = 81e9\n"
                   "shear_modulus = 32e9\ndensity = 2000.0\n")
    from rodload import load_rod

    force, moment = np.array([0.0, 0.1, 0.45]), np.zeros(3)  # the C shape of issue 10
    eq = sim.solve_rod(load_rod(rod), force=force, moment=moment, solver="kirchhoff")
    left, right = sim.render_stereo(sim.load_rig("paper"), eq.sample(401).positions, 0.0005,
                                    seed=3)
    cv2.imwrite(str(tmp_path / "l.png"), left)
    cv2.imwrite(str(tmp_path / "r.png"), right)
    out = tmp_path / "points.csv"
    assert main(["reconstruct", "--calib", str(root / "calib.json"), "--left",
                 str(tmp_path / "l.png"), "--right", str(tmp_path / "r.png"), "--rod", str(rod),
                 "-o", str(out)]) == 0
    capsys.readouterr()
    assert main(["estimate", "--points", str(out), "--rod", str(rod), "--json"]) == 0
    est = json.loads(capsys.readouterr().out)
    f_err = np.linalg.norm(np.array(est["force"]) - force) / np.linalg.norm(force)
    m_err = np.linalg.norm(np.array(est["moment"]) - moment)
    print(f"force error {100 * f_err:.2f} %, moment error {m_err:.2e} N m")
    assert f_err < 0.0035  # measured 0.17 %
    assert m_err < 2.4e-4  # measured 1.2e-4 N m


def test_estimate_from_images_in_one_fit(files, tmp_path, capsys):
    """`rodload estimate --calib --left --right`: the image fit, and the two stages with
    --method; the fitted shape written by --shape-out; against the applied load."""
    from rodload import load_rod, read_points_file

    root, _, _ = files
    rod_file = tmp_path / "rod.toml"
    rod_file.write_text("length = 0.26\nradius = 0.0005\nyoung_modulus = 81e9\n"
                        "shear_modulus = 32e9\ndensity = 2000.0\n")
    force, moment = np.array([0.0, 0.1, 0.45]), np.array([0.0, 0.0, 0.01])
    eq = sim.solve_rod(load_rod(rod_file), force=force, moment=moment, solver="kirchhoff")
    left, right = sim.render_stereo(sim.load_rig("paper"), eq.sample(2001).positions, 0.0005,
                                    seed=3)
    cv2.imwrite(str(tmp_path / "l.png"), left)
    cv2.imwrite(str(tmp_path / "r.png"), right)
    images = ["--calib", str(root / "calib.json"), "--left", str(tmp_path / "l.png"),
              "--right", str(tmp_path / "r.png"), "--rod", str(rod_file)]
    shape = tmp_path / "fitted.csv"
    assert main(["estimate", *images, "--json", "--shape-out", str(shape)]) == 0
    est = json.loads(capsys.readouterr().out)
    assert est["method"] == "image" and est["reliable"]
    assert np.shape(est["covariance"]) == (6, 6)
    f_err = np.linalg.norm(np.array(est["force"]) - force) / np.linalg.norm(force)
    m_err = np.linalg.norm(np.array(est["moment"]) - moment)
    print(f"image fit: force error {100 * f_err:.3f} %, moment error {m_err:.2e} N m")
    # measured 0.062 % and 4.8e-5 N m (the two stages below: 0.15 % and 9e-5 N m)
    assert f_err < 0.0015 and m_err < 1e-4
    assert len(read_points_file(shape).points) == 50
    assert main(["estimate", *images, "--method", "kirchhoff", "--json"]) in (0, 6)
    two = json.loads(capsys.readouterr().out.splitlines()[-1])
    assert two["method"] == "kirchhoff" and "two stages" in " ".join(two["notes"])
    two_err = np.linalg.norm(np.array(two["force"]) - force) / np.linalg.norm(force)
    two_m = np.linalg.norm(np.array(two["moment"]) - moment)
    print(f"two stages: force error {100 * two_err:.3f} %, moment error {two_m:.2e} N m")
    # both inputs, or images without a calibration: bad input, said
    assert main(["estimate", *images, "--points", str(shape)]) == 2
    assert "expected one input, got both" in capsys.readouterr().err
    assert main(["estimate", "--left", str(tmp_path / "l.png"), "--right",
                 str(tmp_path / "r.png"), "--rod", str(rod_file)]) == 2
    assert "--calib: expected the calibration file" in capsys.readouterr().err
    assert main(["estimate", "--points", str(shape), "--rod", str(rod_file), "--method",
                 "image"]) == 2
    assert "--method image: expected images" in capsys.readouterr().err


def test_the_image_options_defaults_are_rodloads():
    from rodload.vision import _image_fit
    from rodload_cli import estimate_images

    assert estimate_images.CLAMP_POSITION_STD == _image_fit.CLAMP_POSITION_STD
    assert np.radians(estimate_images.CLAMP_ANGLE_STD_DEG) == pytest.approx(
        _image_fit.CLAMP_ANGLE_STD, rel=1e-15)
