"""Stereo calibration from rendered checkerboard views of the paper's rig (sim renderer)."""

import json

import numpy as np
import pytest

from rodload.vision import (
    Checkerboard,
    StereoCalibration,
    calibrate_stereo,
    find_board_corners,
    reconstruct_rod,
)

sim = pytest.importorskip("sim")

N_VIEWS = 8  # few views: rendering 2560 x 1920 boards is the heavy part of this module


@pytest.fixture(scope="module")
def rig():
    return sim.load_rig("paper")


@pytest.fixture(scope="module")
def views(rig):
    # noise-free renders (anti-aliasing, blur and 8-bit quantisation only)
    return sim.render_calibration_views(rig, n_views=N_VIEWS, seed=0,
                                        options=sim.RenderOptions(noise=False))


@pytest.fixture(scope="module")
def board(views):
    return Checkerboard(views.board.columns, views.board.rows, views.board.square)


@pytest.fixture(scope="module")
def calibration(views, board):
    return calibrate_stereo(views.left, views.right, board, views.world_left,
                            views.world_right, world_board_pose=views.world_pose)


def test_corners_come_in_the_board_order(rig, views, board):
    # the true corners: the board's points in the world (truth pose), projected
    for k in (0, N_VIEWS - 1):
        R, t = views.poses[k]
        world = board.object_points @ np.asarray(R).T + t
        for camera, image in ((rig.left, views.left[k]), (rig.right, views.right[k])):
            corners = find_board_corners(image, board)
            np.testing.assert_allclose(corners, camera.project(world), atol=0.3)


def test_calibration_on_noise_free_renders(rig, calibration):
    # issue 4: RMS reprojection error < 0.1 px, focal lengths within 0.1 %, baseline 0.1 mm
    assert calibration.n_views == N_VIEWS
    for rms in (calibration.rms_left, calibration.rms_right, calibration.rms_stereo,
                calibration.rms_world):
        assert rms < 0.1
    for K, truth in ((calibration.K_left, rig.left.K), (calibration.K_right, rig.right.K)):
        assert K[0, 0] == pytest.approx(truth[0, 0], rel=1e-3)
        assert K[1, 1] == pytest.approx(truth[1, 1], rel=1e-3)
        np.testing.assert_allclose(K[:2, 2], truth[:2, 2], atol=2.0)
    R_true = rig.right.R @ rig.left.R.T
    T_true = rig.right.t - R_true @ rig.left.t
    assert calibration.baseline == pytest.approx(np.linalg.norm(T_true), abs=1e-4)
    # the world pose of the left camera: its optical centre within 0.5 mm
    centre = -calibration.world2left_R.T @ calibration.world2left_t
    np.testing.assert_allclose(centre, -rig.left.R.T @ rig.left.t, atol=5e-4)


def test_calibration_survives_json(calibration):
    back = StereoCalibration.from_dict(json.loads(json.dumps(calibration.to_dict())))
    for name in ("K_left", "dist_left", "K_right", "dist_right", "R", "T", "world2left_R",
                 "world2left_t"):
        np.testing.assert_array_equal(getattr(back, name), getattr(calibration, name))
    assert back.rms == calibration.rms
    assert back.image_size == (2560, 1920)
    with pytest.raises(ValueError, match=r"expected calibration keys \['T'"):
        StereoCalibration.from_dict({k: v for k, v in calibration.to_dict().items()
                                     if k != "T"})


@pytest.mark.parametrize("name", ["cantilever", "C", "S"])
def test_reconstruction_with_the_calibrated_world_pose(rig, calibration, name):
    from test_reconstruct import RADIUS, SHAPES, planar_curve, rms_to_curve

    curve = planar_curve(SHAPES[name])
    left, right = sim.render_stereo(rig, curve, RADIUS, seed=20)  # default noise
    rec = reconstruct_rod(left, right, calibration)
    # issue 4: under 50 micrometres with the world pose calibrated (not the truth)
    assert rms_to_curve(rec.points, curve) < 50e-6


def test_too_few_boards_say_how_many(views, board):
    blank = np.full((1920, 2560), 40, np.uint8)
    with pytest.raises(ValueError, match=r"too few boards detected: .* at least 3 views, "
                       r"found it in 2 of 4 views \(left 2, right 4\)"):
        calibrate_stereo([*views.left[:2], blank, blank], views.right[:4], board)


def test_images_of_different_size(views, board):
    with pytest.raises(ValueError, match=r"all of size 2560 x 1920 px, got 1280 x 960 px "
                       r"\(view 4\)"):
        calibrate_stereo(views.left[:3], [*views.right[:1], views.right[1][::2, ::2],
                                          views.right[2]], board)
    with pytest.raises(ValueError, match="as many left as right views, got 2 and 1"):
        calibrate_stereo(views.left[:2], views.right[:1], board)


def test_board_geometry_is_checked():
    with pytest.raises(ValueError, match="Checkerboard.rows a whole number >= 2, got 1"):
        Checkerboard(11, 1, 0.02)
    with pytest.raises(ValueError, match=r"Checkerboard.square > 0 \[m\], got -0.02"):
        Checkerboard(11, 8, -0.02)
