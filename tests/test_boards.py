"""Checkerboard views: detectable by OpenCV, corners where the rig's truth projects them."""

import cv2
import numpy as np
import pytest

import sim
from sim._boards import WORLD_BOARD_ROTATION, board_corners_world, calibration_poses

SUBPIX = (cv2.TERM_CRITERIA_EPS + cv2.TERM_CRITERIA_COUNT, 100, 1e-5)


@pytest.fixture(scope="module")
def rig():
    return sim.load_rig("paper")


@pytest.fixture(scope="module")
def clean_views(rig):
    return sim.render_calibration_views(rig, n_views=3, seed=1,
                                        options=sim.RenderOptions(noise=False))


def _all_views(rig, views):
    for k, pose in enumerate(views.poses):
        yield views.left[k], rig.left, pose
        yield views.right[k], rig.right, pose
    yield views.world_left, rig.left, views.world_pose
    yield views.world_right, rig.right, views.world_pose


def _rms(a, b):
    return float(np.sqrt(np.mean(np.sum((a - b) ** 2, axis=1))))


def test_noise_free_corners_agree_with_the_projected_truth(rig, clean_views):
    board = clean_views.board
    for k, (img, cam, pose) in enumerate(_all_views(rig, clean_views)):
        assert img.shape == (cam.height, cam.width) and img.dtype == np.uint8
        truth = cam.project(board_corners_world(board, pose))
        found, corners = cv2.findChessboardCorners(img, board.pattern_size)
        assert found
        corners = cv2.cornerSubPix(img, corners, (11, 11), (-1, -1), SUBPIX).reshape(-1, 2)
        # findChessboardCorners returns the corners in the order of BoardSpec.object_points
        assert _rms(corners, truth) < 0.1
        if k in (0, 7):  # a free view and the world board (the right camera's)
            found, sb = cv2.findChessboardCornersSB(img, board.pattern_size)
            assert found
            # the sector-based detector starts from the opposite corner
            assert _rms(sb.reshape(-1, 2)[::-1], truth) < 0.1


def test_boards_are_detected_at_default_noise(rig):
    views = sim.render_calibration_views(rig, n_views=2, seed=5)
    board = views.board
    for img, cam, pose in _all_views(rig, views):
        found, corners = cv2.findChessboardCorners(img, board.pattern_size)
        assert found
        corners = cv2.cornerSubPix(img, corners, (11, 11), (-1, -1), SUBPIX).reshape(-1, 2)
        assert _rms(corners, cam.project(board_corners_world(board, pose))) < 0.15


def test_poses_are_tilted_spread_and_seen_by_both_cameras(rig):
    board = rig.board
    poses = calibration_poses(rig, board, 16, seed=0)
    axis = rig.left.R[2] + rig.right.R[2]
    axis /= np.linalg.norm(axis)
    tilt = np.degrees([np.arccos(abs(R[:, 2] @ axis)) for R, _ in poses])
    assert np.all(tilt <= 31) and np.sum(tilt >= 15) >= 8
    centres = np.array([rig.left.project(board_corners_world(board, p)).mean(axis=0)
                        for p in poses])
    assert np.ptp(centres[:, 0]) > 0.3 * rig.left.width
    assert np.ptp(centres[:, 1]) > 0.2 * rig.left.height
    for pose in poses:
        for cam in (rig.left, rig.right):
            uv = cam.project(board_corners_world(board, pose))
            assert np.all(uv > 0) and np.all(uv < np.array(cam.image_size) - 1)
    again = calibration_poses(rig, board, 16, seed=0)
    np.testing.assert_array_equal(again[3][1], poses[3][1])


def test_world_board_lies_where_board_json_says(rig, clean_views):
    d = clean_views.board_dict()
    assert d["pattern_size"] == [11, 8] and d["square"] == 0.02 and d["views"] == 3
    np.testing.assert_array_equal(d["world_origin"], rig.world_board_origin)
    R, t = clean_views.world_pose
    np.testing.assert_array_equal(R, WORLD_BOARD_ROTATION)
    i, j = np.meshgrid(np.arange(11), np.arange(8))
    from_json = (np.array(d["world_origin"])
                 + d["square"] * (i.ravel()[:, None] * np.array(d["world_x_axis"])
                                  + j.ravel()[:, None] * np.array(d["world_y_axis"])))
    world = board_corners_world(clean_views.board, clean_views.world_pose)
    np.testing.assert_allclose(from_json, world, atol=1e-15)
    np.testing.assert_allclose(world[:, 2], rig.world_board_origin[2])  # lies flat


def test_board_errors():
    with pytest.raises(ValueError, match=r"BoardSpec.rows: expected a whole number >= 2"):
        sim.BoardSpec(9, 1, 0.02)
    with pytest.raises(ValueError, match=r"BoardSpec.square: expected a side > 0"):
        sim.BoardSpec(9, 6, 0.0)
    rig = sim.load_rig("paper")
    with pytest.raises(ValueError, match=r"no pose found for view 0 that every camera "
                       r"\(left, right\) sees whole"):
        calibration_poses(rig, sim.BoardSpec(30, 20, 0.03), 1)
    with pytest.raises(ValueError, match=r"n_views: expected a whole number >= 1"):
        calibration_poses(rig, rig.board, 0)
