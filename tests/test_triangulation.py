import cv2
import numpy as np
import pytest

from rodload.vision import projection_matrix, triangulate_points


def _rig():
    """Two verged cameras 0.3 m apart looking at points 0.5 m away."""
    K = np.array([[6000.0, 0, 1280], [0, 6000.0, 960], [0, 0, 1]])
    rvec_l = np.array([0.0, 0.29, 0.0])
    rvec_r = np.array([0.0, -0.29, 0.0])
    R_l = cv2.Rodrigues(rvec_l)[0]
    R_r = cv2.Rodrigues(rvec_r)[0]
    c_l = np.array([-0.15, 0.0, -0.48])
    c_r = np.array([0.15, 0.0, -0.48])
    return K, (R_l, -R_l @ c_l), (R_r, -R_r @ c_r)


def _project(K, pose, points):
    R, t = pose
    pixels, _ = cv2.projectPoints(points, cv2.Rodrigues(R)[0], t, K, None)
    return pixels.reshape(-1, 2)


def test_exact_points_come_back():
    rng = np.random.default_rng(1)
    points = rng.uniform([-0.08, -0.05, -0.05], [0.08, 0.05, 0.05], size=(200, 3))
    K, left, right = _rig()
    x_l, x_r = _project(K, left, points), _project(K, right, points)
    P_l, P_r = projection_matrix(K, *left), projection_matrix(K, *right)
    np.testing.assert_allclose(triangulate_points(P_l, P_r, x_l, x_r), points, atol=1e-9)


def test_matches_opencv_with_noisy_pixels():
    rng = np.random.default_rng(2)
    points = rng.uniform([-0.08, -0.05, -0.05], [0.08, 0.05, 0.05], size=(500, 3))
    K, left, right = _rig()
    x_l = _project(K, left, points) + rng.normal(0, 0.3, (500, 2))
    x_r = _project(K, right, points) + rng.normal(0, 0.3, (500, 2))
    P_l, P_r = projection_matrix(K, *left), projection_matrix(K, *right)
    ours = triangulate_points(P_l, P_r, x_l, x_r)
    h = cv2.triangulatePoints(P_l, P_r, x_l.T, x_r.T)
    theirs = (h[:3] / h[3]).T
    # same linear method: agree to far below the noise-induced error (~20 micrometres)
    np.testing.assert_allclose(ours, theirs, atol=1e-9)
    assert 5e-6 < np.sqrt(np.mean(np.sum((ours - points) ** 2, axis=1))) < 1e-4


def test_projection_matrix_is_k_r_t():
    K, (R, t), _ = _rig()
    P = projection_matrix(K, R, t)
    p = np.array([0.01, 0.02, 0.03])
    x = P @ np.append(p, 1.0)
    np.testing.assert_allclose(x[:2] / x[2], _project(K, (R, t), p[None])[0], atol=1e-9)


def test_bad_shapes_say_what_came():
    P = np.eye(3, 4)
    with pytest.raises(ValueError, match=r"x_left with shape \(n_points, 2\), got \(4,\)"):
        triangulate_points(P, P, np.zeros(4), np.zeros((2, 2)))
    with pytest.raises(ValueError, match=r"same shape, got \(3, 2\) and \(2, 2\)"):
        triangulate_points(P, P, np.zeros((3, 2)), np.zeros((2, 2)))
    with pytest.raises(ValueError, match=r"P_right with shape \(3, 4\), got \(3, 3\)"):
        triangulate_points(P, np.eye(3), np.zeros((3, 2)), np.zeros((3, 2)))
