import json

import cv2
import numpy as np
import pytest

from rodload.vision import (
    CameraModel,
    CameraSet,
    StereoCalibration,
    calibration_from_dict,
    cameras_from_stereo,
    load_calibration,
    save_calibration,
)


def _camera(name="a", dist=(0.1, -0.05, 1e-3, 2e-3, 0.01), rvec=(0.1, -0.3, 0.2),
            t=(0.01, 0.02, 0.5)):
    R, _ = cv2.Rodrigues(np.array(rvec, dtype=float))
    return CameraModel(name, (640, 480), [[800, 0, 320], [0, 810, 240], [0, 0, 1]], dist, R, t)


@pytest.mark.parametrize("dist", [(0.1, -0.05, 1e-3, 2e-3), (0.1, -0.05, 1e-3, 2e-3, 0.01),
                                  (0.1, -0.05, 1e-3, 2e-3, 0.01, 0.02, 0.01, 3e-3)])
def test_projection_equals_opencv(dist):
    cam = _camera(dist=dist)
    points = np.random.default_rng(1).normal(0, 0.05, (50, 3))
    ref, _ = cv2.projectPoints(points, cv2.Rodrigues(cam.R)[0], cam.t, cam.K, cam.dist)
    np.testing.assert_allclose(cam.project(points), ref[:, 0], atol=1e-9)
    assert cam.project(points.reshape(5, 10, 3)).shape == (5, 10, 2)


@pytest.mark.parametrize("dist", [(0.1, -0.05, 1e-3, 2e-3), (0.1, -0.05, 1e-3, 2e-3, 0.01),
                                  (0.1, -0.05, 1e-3, 2e-3, 0.01, 0.02, 0.01, 3e-3)])
@pytest.mark.parametrize("skew", [0.0, 2.5])
def test_projection_jacobian_equals_central_differences(dist, skew):
    cam = _camera(dist=dist)
    K = cam.K.copy()
    K[0, 1] = skew
    cam = CameraModel("a", cam.image_size, K, cam.dist, cam.R, cam.t)
    points = np.random.default_rng(2).normal(0, 0.05, (40, 3))
    pixels, jac = cam.project_jacobian(points)
    np.testing.assert_array_equal(pixels.shape, (40, 2))
    np.testing.assert_allclose(pixels, cam.project(points), atol=1e-9)
    h = 1e-6  # [m]: central differences err by about 3e-11 of the largest derivative here
    numeric = np.stack([(cam.project(points + h * e) - cam.project(points - h * e)) / (2 * h)
                        for e in np.eye(3)], -1)
    assert np.abs(jac - numeric).max() <= 1e-10 * np.abs(jac).max()


def test_camera_set_projection_equals_each_camera():
    # cameras of 4, 5 and 8 distortion coefficients, one with skew: the stacked projection
    # gives each camera's own numbers
    skewed = _camera("c", dist=(0.1, -0.05, 1e-3, 2e-3, 0.01, 0.02, 0.01, 3e-3),
                     rvec=(0.2, 0.1, -0.1))
    K = skewed.K.copy()
    K[0, 1] = 1.5
    cams = CameraSet((_camera("a", dist=(0.1, -0.05, 1e-3, 2e-3)),
                      _camera("b", rvec=(-0.1, 0.3, 0.0), t=(-0.02, 0.0, 0.6)),
                      CameraModel("c", skewed.image_size, K, skewed.dist, skewed.R, skewed.t)))
    points = np.random.default_rng(3).normal(0, 0.05, (30, 3))
    pixels = cams.project(points)
    assert pixels.shape == (3, 30, 2)
    _, depth = cams.project(points, depth=True)
    for cam, p, z in zip(cams, pixels, depth, strict=True):
        np.testing.assert_array_equal(p, cam.project(points))
        np.testing.assert_array_equal(z, cam.to_camera(points)[:, 2])


def test_centre_projects_nowhere_and_axis_is_camera_z():
    cam = _camera()
    np.testing.assert_allclose(cam.to_camera(cam.center), 0, atol=1e-12)
    np.testing.assert_allclose(cam.to_camera(cam.center + cam.axis), [0, 0, 1], atol=1e-12)


def _stereo():
    R, _ = cv2.Rodrigues(np.array([0.0, -0.5, 0.0]))
    Rw, _ = cv2.Rodrigues(np.array([0.2, 0.1, 0.0]))
    K = [[2000, 0, 1280], [0, 2000, 960], [0, 0, 1]]
    return StereoCalibration((2560, 1920), K, [0.01, 0, 0, 0, 0], K, [0.02, 0, 0, 0, 0], R,
                             [-0.3, 0, 0.05], Rw, [0.01, -0.02, 0.5])


def test_two_camera_json_loads_as_two_cameras_and_projects_the_same(tmp_path):
    stereo = _stereo()
    path = tmp_path / "calib.json"
    path.write_text(json.dumps(stereo.to_dict()))
    cams = load_calibration(path)
    assert cams.names == ["left", "right"]
    X = np.random.default_rng(0).normal([0.1, 0, 0], 0.05, (20, 3))
    R_r, t_r = stereo.world2right
    for cam, (R, t, K, d) in zip(cams, [(stereo.world2left_R, stereo.world2left_t,
                                         stereo.K_left, stereo.dist_left),
                                        (R_r, t_r, stereo.K_right, stereo.dist_right)],
                                 strict=True):
        ref, _ = cv2.projectPoints(X, cv2.Rodrigues(R)[0], t, K, d)
        np.testing.assert_allclose(cam.project(X), ref[:, 0], atol=1e-8)
    back = cams.stereo_pair(0, 1)
    for name in ("R", "T", "world2left_R", "world2left_t", "K_left", "dist_right"):
        np.testing.assert_allclose(getattr(back, name), getattr(stereo, name), atol=1e-12)


def test_version_two_round_trip(tmp_path):
    cams = CameraSet((_camera("a"), _camera("b", rvec=(0, 1.5, 0), t=(0, 0, 0.6)),
                      _camera("c", rvec=(1.5, 0, 0), t=(0, 0.1, 0.6))))
    save_calibration(tmp_path / "c.json", cams)
    back = load_calibration(tmp_path / "c.json")
    assert back.names == ["a", "b", "c"]
    for a, b in zip(cams, back, strict=True):
        np.testing.assert_array_equal(a.R, b.R)
        np.testing.assert_array_equal(a.K, b.K)
    assert cameras_from_stereo(back.stereo_pair(0, 2)).names == ["left", "right"]


@pytest.mark.parametrize(("data", "match"), [
    ([], "expected a JSON object"),
    ({"cameras": []}, '"format": "rodload-calibration"'),
    ({"format": "rodload-calibration", "version": 3, "cameras": []}, '"version": 2'),
    ({"format": "rodload-calibration", "version": 2, "cameras": {}}, "a list of cameras"),
    ({"format": "rodload-calibration", "version": 2, "cameras": [{"K": 1}]},
     r"cameras\[0\]: expected keys .* missing \['image_size', 'dist', 'R', 't'\]"),
    ({"K_left": [[1, 0, 0]]}, "two-camera calibration: expected calibration keys"),
])
def test_malformed_calibration_says_what_was_expected(data, match):
    with pytest.raises(ValueError, match=match):
        calibration_from_dict(data)


def test_bad_camera_values_say_which_camera():
    good = _camera().to_dict()
    cases = [({"R": (2 * np.eye(3)).tolist()}, "expected a rotation matrix"),
             ({"dist": [0.1, 0.2]}, "expected 4, 5 or 8 coefficients"),
             ({"image_size": [640]}, "image_size"),
             ({"t": [0, 0]}, r"t: expected 3 finite numbers, shape \(3,\) or \(3, 1\)")]
    for change, match in cases:
        data = {"format": "rodload-calibration", "version": 2,
                "cameras": [{**good, **change}, {**good, "name": "b"}]}
        with pytest.raises(ValueError, match=rf"cameras\[0\].*{match}"):
            calibration_from_dict(data)
    with pytest.raises(ValueError, match="two or more cameras"):
        calibration_from_dict({"format": "rodload-calibration", "version": 2, "cameras": [good]})
    with pytest.raises(ValueError, match="distinct camera names"):
        calibration_from_dict({"format": "rodload-calibration", "version": 2,
                               "cameras": [good, good]})


def test_unreadable_file_names_it(tmp_path):
    (tmp_path / "c.json").write_text("{not json")
    with pytest.raises(ValueError, match=r"c\.json: expected a JSON calibration file"):
        load_calibration(tmp_path / "c.json")
