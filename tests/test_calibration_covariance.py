"""The calibration's covariance (rodload/vision/_calibration_covariance.py) against known
answers: its Jacobians against central differences, and its sensitivity to the corners
against the derivative of the calibration itself (calibrate_cameras_from_corners run on
corners moved both ways)."""

import cv2
import numpy as np
import pytest

from rodload.vision import CameraModel, Checkerboard, load_calibration, save_calibration
from rodload.vision._calibration_covariance import (
    calibration_sensitivity,
    compose_poses,
    project_with_jacobian,
)
from rodload.vision._camera_calibration import _calibrate

BOARD = Checkerboard(9, 6, 0.04)
SIZE = (640, 480)


def _rig(n_cameras: int):
    """Cameras 0.1 m apart looking at a point 0.75 m ahead, 640 x 480 px, f about 800 px."""
    K = np.array([[800.0, 0, 320], [0, 805, 240], [0, 0, 1]])
    dist = np.array([-0.1, 0.05, 1e-3, -5e-4, 0.0])
    cams = []
    for i in range(n_cameras):
        x = 0.1 * i
        R = cv2.Rodrigues(np.array([0.0, np.arctan2(x - 0.1, 0.75), 0.0]))[0]
        cams.append(CameraModel("abc"[i], SIZE, K * [[1 + 0.01 * i], [1 + 0.01 * i], [1]],
                                dist * (1 - 0.1 * i), R, -R @ [x, 0, 0]))
    return cams


def _board_poses(n_views: int, seed: int = 0):
    rng = np.random.default_rng(seed)
    centre = BOARD.object_points.mean(0)
    poses = []
    for _ in range(n_views):
        R = cv2.Rodrigues(rng.normal(0, 0.25, 3))[0]
        t = np.array([0.1, 0, 0.75]) + rng.uniform(-1, 1, 3) * [0.06, 0.04, 0.1] - R @ centre
        poses.append((R, t))
    world = cv2.Rodrigues(np.array([0.4, 0.1, 0.0]))[0]
    return poses, (world, np.array([0.1, 0, 0.75]) - world @ centre)


def _corners(cams, poses, world_pose, seen):
    """Noise-free corners: per camera its views (None where `seen` says it has none)."""
    def project(cam, pose):
        R, t = pose
        uv = cam.project(BOARD.object_points @ R.T + t)
        assert np.all(uv > 0) and np.all(uv < SIZE), "a synthetic board leaves the image"
        return uv

    corners = {c.name: [project(c, p) if c.name in seen[k] else None
                        for k, p in enumerate(poses)] for c in cams}
    world = [(c.name, project(c, world_pose)) for c in cams]
    return corners, world


def test_compose_poses_and_projection_jacobians_equal_central_differences():
    rng = np.random.default_rng(3)
    poses = [np.concatenate([rng.normal(0, 0.4, 3), rng.normal(0, 0.1, 3)]) for _ in range(3)]
    poses[-1][5] += 0.8  # the points in front of the camera
    pose, jac = compose_poses(poses)
    R = np.eye(3)
    t = np.zeros(3)
    for p in poses:  # applied first to last: x -> R_p x + t_p
        Rp = cv2.Rodrigues(p[:3])[0]
        R, t = Rp @ R, Rp @ t + p[3:]
    np.testing.assert_allclose(cv2.Rodrigues(pose[:3])[0], R, atol=1e-14)
    np.testing.assert_allclose(pose[3:], t, atol=1e-14)
    cam = _rig(1)[0]
    obj = BOARD.object_points[::7]
    _, d_intr, d_poses = project_with_jacobian(obj, poses, cam.K, cam.dist)
    h = 1e-6  # central differences err by ~h^2 times the third derivative: ~1e-6 px here
    for i, d in enumerate(d_poses):
        numeric = np.empty_like(d)
        for k in range(6):
            plus, minus = [list(poses) for _ in range(2)]
            plus[i] = poses[i] + h * np.eye(6)[k]
            minus[i] = poses[i] - h * np.eye(6)[k]
            numeric[:, k] = (project_with_jacobian(obj, plus, cam.K, cam.dist)[0]
                             - project_with_jacobian(obj, minus, cam.K, cam.dist)[0]) / (2 * h)
        np.testing.assert_allclose(d, numeric, atol=1e-5 * np.abs(d).max())
    assert len(jac) == len(poses)
    assert d_intr.shape == (2 * len(obj), 9)


def _stack(corners, world, names):
    parts = [c.ravel() for n in names for c in corners[n] if c is not None]
    return np.concatenate(parts + [c.ravel() for _, c in world])


def _unstack(y, corners, world, names):
    out, i = {}, 0
    for n in names:
        out[n] = []
        for c in corners[n]:
            if c is None:
                out[n].append(None)
                continue
            out[n].append(y[i : i + c.size].reshape(c.shape))
            i += c.size
    moved = []
    for n, c in world:
        moved.append((n, y[i : i + c.size].reshape(c.shape)))
        i += c.size
    return out, moved


@pytest.mark.parametrize("n_cameras", [2, 3])
def test_sensitivity_is_the_derivative_of_the_calibration(n_cameras):
    # three cameras: c shares one view with a (fewer than min_views), so its pose is chained
    # through b; the world board seen by every camera
    cams = _rig(n_cameras)
    names = [c.name for c in cams]
    poses, world_pose = _board_poses(7)
    seen = [("a", "b", "c")] * 7 if n_cameras == 2 else \
        [("a", "b"), ("a", "b"), ("a", "b"), ("a", "b", "c"), ("b", "c"), ("b", "c"),
         ("b", "c")]
    corners, world = _corners(cams, poses, world_pose, seen)
    sizes = dict.fromkeys(names, SIZE)
    cameras, record = _calibrate(corners, sizes, BOARD, world, world_pose, 3)
    if n_cameras == 3:
        assert [p["cameras"] for p in cameras.notes["pairs"]] == [["a", "b"], ["b", "c"]]
    A, variance, _ = calibration_sensitivity(record)
    y = _stack(corners, world, names)
    assert A.shape == (len(cameras.calibration_names()), y.size) == (15 * n_cameras, y.size)
    # noise-free corners: the calibration is the truth (to the float32 rounding of the
    # corners that OpenCV takes, ~2e-5 px), where Gauss-Newton's derivative is exact
    scale = np.sqrt(np.sum(A**2, axis=1))  # each parameter's std for 1 px of corner noise
    truth = np.concatenate([[c.K[0, 0], c.K[1, 1], c.K[0, 2], c.K[1, 2], *c.dist,
                             *cv2.Rodrigues(c.R)[0].ravel(), *c.t] for c in cams])
    off = np.abs(cameras.calibration_vector() - truth) / scale
    assert off.max() < 2e-4  # measured 7e-5 and 9e-5 (two and three cameras)
    rng = np.random.default_rng(7)
    h = 0.02  # [px] per coordinate: well above the float32 rounding, small enough that the
    # third-order term is ~1e-4 of the first
    for _ in range(2):
        u = rng.normal(size=y.size)
        moved = [_calibrate(*_unstack(y + sign * h * u, corners, world, names)[:1], sizes,
                            BOARD, _unstack(y + sign * h * u, corners, world, names)[1],
                            world_pose, 3)[0].calibration_vector() for sign in (1, -1)]
        numeric = (moved[0] - moved[1]) / (2 * h)
        # in units of each parameter's std for 1 px noise, against |A u| of about 2: measured
        # at most 1.1e-3 (the float32 rounding of the moved corners and the third-order term)
        error = np.abs(numeric - A @ u) / scale
        assert error.max() < 2.5e-3, (cameras.calibration_names()[int(np.argmax(error))],
                                      error.max())


def test_without_a_world_board_the_reference_pose_is_exact_and_the_file_says_so(tmp_path):
    cams = _rig(2)
    poses, world_pose = _board_poses(7)
    corners, _ = _corners(cams, poses, world_pose, [("a", "b")] * 7)
    rng = np.random.default_rng(0)
    corners = {k: [c + rng.normal(0, 0.1, c.shape) for c in v] for k, v in corners.items()}
    cameras, _ = _calibrate(corners, dict.fromkeys("ab", SIZE), BOARD, [], None, 3)
    std = np.sqrt(np.diag(cameras.covariance))
    names = cameras.calibration_names()
    # the world is camera a's frame: its pose has no uncertainty, b's has
    assert cameras.notes["world"] == "first camera"
    np.testing.assert_array_equal(std[names.index("a.rx") : names.index("a.tz") + 1], 0)
    assert np.all(std[names.index("b.rx") : names.index("b.tz") + 1] > 0)
    save_calibration(tmp_path / "c.json", cameras)
    back = load_calibration(tmp_path / "c.json")
    assert back.notes["world"] == "first camera"
    np.testing.assert_array_equal(back.covariance, cameras.covariance)
