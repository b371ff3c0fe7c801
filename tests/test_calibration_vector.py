"""CameraSet's calibration vector (names, values, the set rebuilt from them) and its
covariance: checked on construction, kept through the calibration file."""

import json

import cv2
import numpy as np
import pytest

from rodload.vision import (
    CameraModel,
    CameraSet,
    calibration_from_dict,
    load_calibration,
    save_calibration,
)


def _set(covariance=None) -> CameraSet:
    cams = []
    for name, dist, rvec, t in [("a", (0.1, -0.05, 1e-3, 2e-3), (0.1, -0.3, 0.2), (0, 0, 0.5)),
                                ("b", (0.1, -0.05, 1e-3, 2e-3, 0.01), (0, 1.5, 0), (0, 0, 0.6)),
                                ("c", (0.1, -0.05, 1e-3, 2e-3, 0.01, 0.02, 0.01, 3e-3),
                                 (1.5, 0, 0), (0, 0.1, 0.6))]:
        cams.append(CameraModel(name, (640, 480), [[800, 0, 320], [0, 810, 240], [0, 0, 1]],
                                dist, cv2.Rodrigues(np.array(rvec, float))[0], t))
    return CameraSet(tuple(cams), {"world": "clamp"}, covariance)


def _psd(n: int, seed: int = 0) -> np.ndarray:
    a = np.random.default_rng(seed).normal(size=(n, n + 2))
    return a @ a.T


def test_names_are_per_camera_intrinsics_distortion_rodrigues_and_t():
    cams = _set()
    names = cams.calibration_names()
    assert names[:14] == ("a.fx", "a.fy", "a.cx", "a.cy", "a.k1", "a.k2", "a.p1", "a.p2",
                          "a.rx", "a.ry", "a.rz", "a.tx", "a.ty", "a.tz")
    assert names[14 + 8] == "b.k3" and names[14 + 15 + 4 : 14 + 15 + 12] == tuple(
        f"c.{k}" for k in ("k1", "k2", "p1", "p2", "k3", "k4", "k5", "k6"))
    assert len(names) == 14 + 15 + 18
    x = cams.calibration_vector()
    c = cams[2]
    i = names.index("c.fx")
    np.testing.assert_array_equal(x[i : i + 4], [800, 810, 320, 240])
    np.testing.assert_array_equal(x[i + 4 : i + 12], c.dist)
    np.testing.assert_allclose(x[i + 12 : i + 15], [1.5, 0, 0], atol=1e-15)
    np.testing.assert_array_equal(x[i + 15 :], c.t)


def test_the_set_rebuilt_from_its_vector_is_the_same_to_rounding():
    cams = _set(_psd(47))
    back = cams.with_calibration_vector(cams.calibration_vector())
    for a, b in zip(cams, back, strict=True):
        np.testing.assert_array_equal(a.K, b.K)
        np.testing.assert_array_equal(a.dist, b.dist)
        np.testing.assert_allclose(a.R, b.R, atol=1e-15)
        np.testing.assert_array_equal(a.t, b.t)
    assert back.notes == cams.notes
    np.testing.assert_array_equal(back.covariance, cams.covariance)
    # one value moved: that camera's parameter and nothing else
    x = cams.calibration_vector()
    x[cams.calibration_names().index("b.cy")] += 1.5
    moved = cams.with_calibration_vector(x)
    assert moved[1].K[1, 2] == 241.5 and moved[0].K[1, 2] == 240 and moved[2].K[1, 2] == 240
    # a skewed K keeps its skew (not a parameter)
    K = cams[0].K.copy()
    K[0, 1] = 2.0
    skewed = CameraSet((CameraModel("s", (640, 480), K, cams[0].dist, cams[0].R, cams[0].t),
                        cams[1]))
    assert skewed.with_calibration_vector(skewed.calibration_vector())[0].K[0, 1] == 2.0
    with pytest.raises(ValueError, match=r"expected 47 finite numbers \(calibration_names\(\)\)"
                                         r", got shape \(46,\)"):
        cams.with_calibration_vector(x[:-1])


@pytest.mark.parametrize(("change", "message"), [
    (lambda C: C[:-1, :-1], r"covariance: expected finite numbers of shape \(47, 47\) .* got "
                            r"shape \(46, 46\)"),
    (lambda C: C + 0.1 * np.sqrt(C[0, 0] * C[1, 1]) * np.eye(len(C))[:, [0]] * np.eye(len(C))[1],
     r"expected a symmetric matrix, got entries \(a.fx, a.fy\) and \(a.fy, a.fx\) differing "
     r"by 0.1 of their scale"),
    (lambda C: C - 2 * np.diag(np.diag(C)) * np.eye(len(C))[0],
     r"expected variances >= 0 on the diagonal, got .* for a.fx"),
    (lambda C: C - 0.5 * np.linalg.eigvalsh(C).max() * np.outer(*[np.linalg.eigh(C)[1][:, -1]] * 2)
     * 3, r"expected a positive semi-definite matrix"),
])
def test_a_bad_covariance_is_refused_saying_what_is_wrong(change, message):
    with pytest.raises(ValueError, match=message):
        _set(change(_psd(47)))


def test_covariance_survives_the_file_and_its_names_are_checked(tmp_path):
    C = _psd(47)
    save_calibration(tmp_path / "c.json", _set(C))
    data = json.loads((tmp_path / "c.json").read_text())
    assert data["version"] == 2
    assert data["covariance"]["names"] == list(_set().calibration_names())
    back = load_calibration(tmp_path / "c.json")
    np.testing.assert_array_equal(back.covariance, C)
    assert back.notes == {"world": "clamp"}
    # a file without one (hand-written) has None
    del data["covariance"]
    assert calibration_from_dict(data).covariance is None
    # the names in another order (cameras swapped in the file, covariance not): refused
    swapped = json.loads((tmp_path / "c.json").read_text())
    swapped["cameras"] = [swapped["cameras"][1], swapped["cameras"][0],
                          swapped["cameras"][2]]
    with pytest.raises(ValueError, match=r"s.json: covariance: expected the 47 names of "
                                         r"calibration_names\(\) in the cameras' order, got "
                                         r"47, first different at 0: expected 'b.fx', got "
                                         r"'a.fx'"):
        load_calibration(_write(tmp_path / "s.json", swapped))
    with pytest.raises(ValueError, match=r"covariance: expected an object with keys \['names', "
                                         r"'matrix'\], got \['matrix'\]"):
        calibration_from_dict({**data, "covariance": {"matrix": C.tolist()}})


def _write(path, data):
    path.write_text(json.dumps(data))
    return path
