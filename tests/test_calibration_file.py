"""The calibration file as docs/vision.md documents it: the hand-written example, the old
two-camera JSON, and malformed files (exit status 2 with what was expected)."""

import json
import re
from pathlib import Path

import numpy as np
import pytest

from rodload.vision import StereoCalibration, load_calibration
from rodload_cli.main import main

DOC = Path(__file__).resolve().parents[1] / "docs" / "vision.md"

# docs/vision.md's example: camera 1's world pose and OpenCV's stereoCalibrate R, T
R1 = np.array([[1, 0, 0], [0, 0, -1], [0, 1, 0]], float)
T1 = np.array([-0.1, 0, 0.5])
R12 = np.array([[1, 0, 0], [0, 0, -1], [0, 1, 0]], float)
T12 = np.array([0, 0.5, 0.5])


def documented_example() -> str:
    text = DOC.read_text()
    match = re.search(r"<!-- calibration-example -->\n```json\n(.*?)```", text, re.S)
    assert match, "docs/vision.md: the calibration example block is missing"
    return match.group(1)


def test_the_documented_example_loads_and_its_transforms_go_the_documented_way(tmp_path):
    path = tmp_path / "calib.json"
    path.write_text(documented_example())
    cams = load_calibration(path)
    assert cams.names == ["front", "top"]
    front, top = cams
    # camera 1: its world2cam pose as given; camera 2: R @ R1, R @ t1 + T
    np.testing.assert_array_equal(front.R, R1)
    np.testing.assert_array_equal(front.t, T1)
    np.testing.assert_allclose(top.R, R12 @ R1, atol=1e-15)
    np.testing.assert_allclose(top.t, R12 @ T1 + T12, atol=1e-15)
    # where the text says the cameras are, looking where it says
    np.testing.assert_allclose(front.center, [0.1, -0.5, 0.0], atol=1e-15)
    np.testing.assert_allclose(top.center, [0.1, 0.0, 0.5], atol=1e-15)
    np.testing.assert_allclose(front.axis, [0, 1, 0], atol=1e-15)
    np.testing.assert_allclose(top.axis, [0, 0, -1], atol=1e-15)
    # stereoCalibrate's convention: a point of camera 1's frame goes into camera 2's by R, T
    X = np.random.default_rng(0).uniform([0, -0.1, -0.1], [0.26, 0.1, 0.1], (20, 3))
    np.testing.assert_allclose(top.to_camera(X), front.to_camera(X) @ R12.T + T12, atol=1e-15)
    pair = cams.stereo_pair(0, 1)
    np.testing.assert_allclose(pair.R, R12, atol=1e-15)
    np.testing.assert_allclose(pair.T, T12, atol=1e-15)
    # the rod (clamp at the origin, along +x, 0.26 m) is in both images
    for cam in cams:
        uv = cam.project(np.array([[0.0, 0, 0], [0.26, 0, 0]]))
        assert np.all(uv > 0) and np.all(uv < cam.image_size)


def test_the_documented_example_reads_through_the_command_line(tmp_path, capsys):
    path = tmp_path / "calib.json"
    path.write_text(documented_example())
    # the calibration is read first: with it valid, the next complaint is the missing image
    status = main(["reconstruct", "--calib", str(path), "--left", str(tmp_path / "a.png"),
                   "--right", str(tmp_path / "b.png"), "-o", str(tmp_path / "p.csv")])
    assert status == 2
    assert "missing image" in capsys.readouterr().err


def test_the_two_camera_json_of_before_loads(tmp_path):
    old = {"image_size": [2560, 1920],
           "K_left": [[2272.0, 0.0, 1283.0], [0.0, 2272.0, 957.0], [0.0, 0.0, 1.0]],
           "dist_left": [-0.1, 0.02, 0.0003, -0.0002, 0.0],
           "K_right": [[2275.0, 0.0, 1276.0], [0.0, 2275.0, 962.0], [0.0, 0.0, 1.0]],
           "dist_right": [-0.095, 0.018, -0.00015, 0.00025, 0.0],
           "R": R12.tolist(), "T": T12.tolist(),
           "world2left_R": R1.tolist(), "world2left_t": T1.tolist(),
           "rms_left": 0.03, "rms_right": 0.03, "rms_stereo": 0.03, "rms_world": None,
           "n_views": 16}
    path = tmp_path / "old.json"
    path.write_text(json.dumps(old))
    left, right = load_calibration(path)
    assert (left.name, right.name) == ("left", "right") and left.rms == 0.03
    np.testing.assert_allclose(right.R, R12 @ R1, atol=1e-15)
    np.testing.assert_allclose(right.t, R12 @ T1 + T12, atol=1e-15)
    # rms_* and n_views are optional
    for key in ("rms_left", "rms_right", "rms_stereo", "rms_world", "n_views"):
        del old[key]
    path.write_text(json.dumps(old))
    assert np.isnan(load_calibration(path)[0].rms)
    assert isinstance(StereoCalibration.from_dict(old), StereoCalibration)


def _example(**change) -> dict:
    data = json.loads(documented_example())
    for key, value in change.items():
        camera, field = key.split("__")
        if value is None:
            del data["cameras"][int(camera[1:])][field]
        else:
            data["cameras"][int(camera[1:])][field] = value
    return data


@pytest.mark.parametrize(("data", "message"), [
    ("{not json", r"expected a JSON calibration file"),
    ({"cameras": []}, r'expected "format": "rodload-calibration" \(version 2\) or a two-camera'
                      r" file with K_left"),
    ({**_example(), "version": 1}, r'expected "version": 2, got 1'),
    (_example(c1__t=None), r"cameras\[1\]: expected keys \['image_size', 'K', 'dist', 'R' "
                           r"\(or 'rvec'\), 't' \(or 'tvec'\)\] \(and optional name, rms\), "
                           r"missing \['t'\]"),
    (_example(c1__R=[[1, 0, 0], [0, 1, 0], [0, 0, 2]]),
     r"cameras\[1\]: camera 'top' R: expected a rotation matrix"),
    (_example(c0__K=[[2270.0, 0.0], [0.0, 2270.0]]),
     r"cameras\[0\]: camera 'front' K: expected finite numbers of shape \(3, 3\)"),
    (_example(c0__dist=[0.1, 0.2, 0.3]), r"dist: expected 4, 5 or 8 coefficients"),
    ({"K_left": [[1, 0, 0]], "image_size": [640, 480]},
     r"two-camera calibration: expected calibration keys .* missing \['dist_left'"),
])
def test_malformed_calibrations_exit_2_with_what_was_expected(tmp_path, capsys, data, message):
    path = tmp_path / "bad.json"
    path.write_text(data if isinstance(data, str) else json.dumps(data))
    status = main(["reconstruct", "--calib", str(path), "--left", str(tmp_path / "a.png"),
                   "--right", str(tmp_path / "b.png"), "-o", str(tmp_path / "p.csv")])
    assert status == 2
    err = capsys.readouterr().err
    assert re.search(message, err), err
    assert "bad.json" in err
    assert not (tmp_path / "p.csv").exists()


def test_a_missing_calibration_file_exits_2(tmp_path, capsys):
    status = main(["reconstruct", "--calib", str(tmp_path / "none.json"), "--left", "a.png",
                   "--right", "b.png", "-o", str(tmp_path / "p.csv")])
    assert status == 2
    assert "none.json does not exist" in capsys.readouterr().err
