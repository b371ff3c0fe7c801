"""The calibration file as docs/vision.md documents it: the hand-written example, the old
two-camera JSON, and malformed files (exit status 2 with what was expected)."""

import json
import re
from pathlib import Path

import cv2
import numpy as np
import pytest

from rodload.vision import StereoCalibration, calibration_from_dict, load_calibration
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


def _opencv_stereo():
    """cv2.calibrateCamera and cv2.stereoCalibrate on synthetic corners of a known pair."""
    rng = np.random.default_rng(4)
    board = np.array([[i, j, 0.0] for j in range(6) for i in range(9)]) * 0.03
    K = np.array([[800.0, 0, 320], [0, 805, 240], [0, 0, 1]])
    D = np.array([-0.12, 0.06, 1e-3, -5e-4, 0.0])
    R12 = cv2.Rodrigues(np.array([0.0, 0.2, 0.02]))[0]
    T12 = np.array([-0.15, 0.003, 0.02])
    obj, left, right = [], [], []
    for _ in range(8):
        r = rng.normal(0, 0.25, 3)
        t = np.array([-0.12, -0.08, 0.7]) + rng.uniform(-0.04, 0.04, 3)
        R = cv2.Rodrigues(r)[0]
        obj.append(board.astype(np.float32))
        left.append(cv2.projectPoints(board, r, t, K, D)[0].astype(np.float32))
        right.append(cv2.projectPoints(board, cv2.Rodrigues(R12 @ R)[0], R12 @ t + T12,
                                       K * [[1.01], [1.01], [1]], 0.8 * D)[0]
                     .astype(np.float32))
    _, K1, D1, _, _ = cv2.calibrateCamera(obj, left, (640, 480), None, None)
    _, K2, D2, _, _ = cv2.calibrateCamera(obj, right, (640, 480), None, None)
    _, K1, D1, K2, D2, R, T, _, _ = cv2.stereoCalibrate(obj, left, right, K1, D1, K2, D2,
                                                        (640, 480),
                                                        flags=cv2.CALIB_FIX_INTRINSIC)
    return K1, D1, K2, D2, R, T


def test_stereo_calibrate_outputs_load_as_opencv_gives_them_and_project_like_opencv(tmp_path,
                                                                                     capsys):
    K1, D1, K2, D2, R, T = _opencv_stereo()
    assert D1.shape == (1, 5) and T.shape == (3, 1)  # OpenCV's layouts, kept as they come
    data = {"image_size": [640, 480], "K_left": K1.tolist(), "dist_left": D1.tolist(),
            "K_right": K2.tolist(), "dist_right": D2.tolist(), "R": R.tolist(),
            "T": T.tolist()}
    path = tmp_path / "stereo.json"
    path.write_text(json.dumps(data))
    cams = load_calibration(path)
    # no world pose: the world is the left camera's frame, and the set says so
    assert cams.notes["world"] == "first camera"
    X = np.random.default_rng(0).uniform([-0.1, -0.1, 0.6], [0.1, 0.1, 0.8], (30, 3))
    left, right = cams
    np.testing.assert_allclose(left.project(X), cv2.projectPoints(
        X, np.zeros(3), np.zeros(3), K1, D1)[0][:, 0], atol=1e-9)
    np.testing.assert_allclose(right.project(X), cv2.projectPoints(
        X, cv2.Rodrigues(R)[0], T, K2, D2)[0][:, 0], atol=1e-9)
    # R as stereoCalibrate's rvec, T as a flat list: the same cameras
    other = {**{k: v for k, v in data.items() if k != "R"}, "rvec": cv2.Rodrigues(R)[0].tolist(),
             "T": T.ravel().tolist()}
    for a, b in zip(cams, calibration_from_dict(other), strict=True):
        np.testing.assert_allclose(a.R, b.R, atol=1e-12)
        np.testing.assert_allclose(a.t, b.t, atol=1e-15)
    # the command line says which frame the points are in
    main(["reconstruct", "--calib", str(path), "--left", str(tmp_path / "a.png"), "--right",
          str(tmp_path / "b.png"), "-o", str(tmp_path / "p.csv")])
    assert "has no world pose: the world frame is the first camera's (left)" in \
        capsys.readouterr().err


def test_version_two_takes_rvec_tvec_of_shape_3_1_and_nested_dist():
    base = json.loads(documented_example())
    front = base["cameras"][0]
    changed = dict(front)
    del changed["R"], changed["t"]
    changed["rvec"] = cv2.Rodrigues(np.array(front["R"], float))[0].tolist()  # (3, 1)
    changed["tvec"] = [[v] for v in front["t"]]
    changed["dist"] = [front["dist"]]  # (1, 5) as OpenCV returns it
    a = calibration_from_dict(base)[0]
    b = calibration_from_dict({**base, "cameras": [changed, base["cameras"][1]]})[0]
    np.testing.assert_allclose(b.R, a.R, atol=1e-15)
    np.testing.assert_array_equal(b.t, a.t)
    np.testing.assert_array_equal(b.dist, a.dist)


def test_a_rotation_rounded_to_4_decimals_is_orthonormalised_and_a_worse_one_refused():
    R = cv2.Rodrigues(np.array([0.3, -0.7, 1.1]))[0]
    rounded = np.round(R, 4)
    assert 1e-5 < np.abs(rounded @ rounded.T - np.eye(3)).max() <= 1e-3
    base = json.loads(documented_example())
    cams = calibration_from_dict(_example(c1__R=rounded.tolist()))
    top = cams[1]
    np.testing.assert_allclose(top.R @ top.R.T, np.eye(3), atol=1e-15)
    assert np.abs(top.R - R).max() < 1e-4  # the nearest rotation: within the rounding
    # an exact rotation is kept as it is, bit for bit
    np.testing.assert_array_equal(calibration_from_dict(base)[1].R,
                                  np.array(base["cameras"][1]["R"], float))
    off = np.round(R, 2)  # |R R^T - I| about 5e-3: not a rounded rotation
    with pytest.raises(ValueError, match=r"cameras\[1\]: camera 'top' R: expected a rotation "
                                         r"matrix \(orthonormal within \|R R\^T - I\| <= "
                                         r"0.001, det \+1\), got det"):
        calibration_from_dict(_example(c1__R=off.tolist()))


@pytest.mark.parametrize(("data", "message"), [
    (_example(c0__rvec=[0.0, 0.0, 0.0]),
     r"cameras\[0\]: camera 'front': expected one of 'R' \(3 x 3\) and 'rvec' \(Rodrigues "
     r"vector\), got both"),
    (_example(c0__focal=800), r"cameras\[0\]: expected keys .* unknown \['focal'\]"),
    (_example(c0__dist=[0.1] * 12), r"dist: expected 4, 5 or 8 coefficients .* got 12 \(the "
                                    r"thin-prism model \(s1, s2, s3, s4\), which this "
                                    r"projection does not implement\)"),
    (_example(c0__dist=[0.1] * 14), r"got 14 \(the thin-prism and tilted-sensor model"),
    (_example(c0__t=[[0.1, 0.2], [0.3, 0.4]]),
     r"camera 'front' t: expected 3 finite numbers, shape \(3,\) or \(3, 1\), got shape "
     r"\(2, 2\)"),
    ({**_example(), "world": "lab"},
     r"\"world\": expected one of 'clamp', 'first camera', got 'lab'"),
    ({**_example(), "world": "first camera"},
     r"\"world\": \"first camera\": expected the first camera's R = I and t = 0"),
    ({**_example(), "units": "mm"}, r"expected top-level keys .* got unknown \['units'\]"),
])
def test_unknown_keys_and_values_are_refused_by_name(data, message):
    with pytest.raises(ValueError, match=message):
        calibration_from_dict(data)


def test_two_camera_file_refuses_unknown_keys_and_half_a_world_pose():
    K1, D1, K2, D2, R, T = _opencv_stereo()
    data = {"image_size": [640, 480], "K_left": K1.tolist(), "dist_left": D1.tolist(),
            "K_right": K2.tolist(), "dist_right": D2.tolist(), "R": R.tolist(),
            "T": T.tolist()}
    with pytest.raises(ValueError, match=r"two-camera calibration: expected calibration keys "
                                         r".* unknown \['E'\]"):
        calibration_from_dict({**data, "E": np.eye(3).tolist()})
    with pytest.raises(ValueError, match="expected world2left_t with world2left_R, got it "
                                         "alone"):
        calibration_from_dict({**data, "world2left_R": np.eye(3).tolist()})
    # with a world pose: the right camera is R, T after it; nothing said of the frame
    Rw = cv2.Rodrigues(np.array([0.1, 0.2, 0.3]))[0]
    cams = calibration_from_dict({**data, "world2left_rvec": cv2.Rodrigues(Rw)[0].tolist(),
                                  "world2left_t": [[0.0], [0.1], [0.5]]})
    assert "world" not in cams.notes
    np.testing.assert_allclose(cams[1].R, R @ Rw, atol=1e-12)
    np.testing.assert_allclose(cams[1].t, R @ [0, 0.1, 0.5] + T.ravel(), atol=1e-12)
