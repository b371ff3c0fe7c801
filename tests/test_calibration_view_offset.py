"""The calibration covariance's "view offset" model against a Monte-Carlo spread: a
synthetic two-camera calibration whose world-board views (and, in one case, every board
view) each carry a common random 2D offset on top of white noise
(rodload/vision/_calibration_covariance.py)."""

import numpy as np
import pytest

from rodload.vision import calibrate_cameras_from_corners, load_calibration, save_calibration
from rodload.vision._calibration_covariance import calibration_covariance, view_offset_variance
from rodload.vision._camera_calibration import _calibrate
from tests.test_calibration_covariance import BOARD, SIZE, _board_poses, _corners, _rig

WHITE = 0.05  # [px] per coordinate, every corner
OFFSET = 0.1  # [px] per coordinate, each camera's world-board view as a whole
TRIALS = 60


def _trials(board_offset: float):
    cams = _rig(2)
    poses, world_pose = _board_poses(8)
    corners, world = _corners(cams, poses, world_pose, [("a", "b")] * len(poses))
    rng = np.random.default_rng(5)
    x, cov = [], {"white": [], "view offset": []}
    for _ in range(TRIALS):
        noisy = {n: [c + rng.normal(0, WHITE, c.shape) + rng.normal(0, board_offset, 2)
                     for c in cs] for n, cs in corners.items()}
        noisy_world = [(n, c + rng.normal(0, WHITE, c.shape) + rng.normal(0, OFFSET, 2))
                       for n, c in world]
        cal, record = _calibrate(noisy, {"a": SIZE, "b": SIZE}, BOARD, noisy_world,
                                 world_pose, 3)
        x.append(cal.calibration_vector())
        for model in cov:
            cov[model].append(calibration_covariance(record, model)[0])
    return np.array(x), {m: np.mean(c, axis=0) for m, c in cov.items()}


@pytest.mark.parametrize("board_offset", [0.0, OFFSET])
def test_view_offset_covariance_matches_the_spread_where_white_is_too_small(board_offset):
    # measured (60 trials; offsets on the world board only / on every view): "view offset"
    # predicted / Monte-Carlo std 0.82 to 1.17 / 0.87 to 1.23 per parameter, mean squared
    # Mahalanobis distance 29.4 / 31.3 (expected n (M - 1) / M = 29.5); "white" down to
    # 0.43 / 0.29 (the cameras' t), Mahalanobis 473 / 1348. A std ratio over 60 trials is
    # known to +-0.09 (1 sigma): the bounds are about 3.5 sigma from 1.
    x, cov = _trials(board_offset)
    spread = np.cov(x.T)
    ratio = {m: np.sqrt(np.diag(c) / np.diag(spread)) for m, c in cov.items()}
    d = x - x.mean(0)
    m2 = {m: float(np.mean(np.einsum("ij,jk,ik->i", d, np.linalg.inv(c), d)))
          for m, c in cov.items()}
    expected = x.shape[1] * (TRIALS - 1) / TRIALS
    assert np.all((ratio["view offset"] > 0.7) & (ratio["view offset"] < 1.35)), ratio
    assert abs(m2["view offset"] - expected) < 6, m2
    assert ratio["white"].min() < 0.6, ratio
    assert m2["white"] > 4 * expected, m2


def test_view_offset_variance_recovers_known_components():
    # residuals of a known model: 40 views of 20 corners, s = 0.05, tau = 0.1 px, no fitted
    # parameters but a common 2D shift of all (J: 2 columns); 40 views give tau^2 to about
    # +-25 % (its 78 degrees of freedom), s^2 to +-4 %
    rng = np.random.default_rng(2)
    n_views, n_c = 40, 20
    e = rng.normal(0, 0.05, (n_views, n_c, 2)) + rng.normal(0, 0.1, (n_views, 1, 2))
    J = np.tile(np.eye(2), (n_views * n_c, 1))
    r = e.ravel() - J @ np.linalg.lstsq(J, e.ravel(), rcond=None)[0]
    groups = [slice(2 * n_c * v, 2 * n_c * (v + 1)) for v in range(n_views)]
    s2, tau2 = view_offset_variance(r, J, groups)
    assert s2 == pytest.approx(0.05**2, rel=0.08)
    assert tau2 == pytest.approx(0.1**2, rel=0.5)


def test_calibration_covariance_refuses_an_unknown_error_model():
    cams = _rig(2)
    poses, world_pose = _board_poses(4)
    corners, world = _corners(cams, poses, world_pose, [("a", "b")] * len(poses))
    _, record = _calibrate(corners, {"a": SIZE, "b": SIZE}, BOARD, world, world_pose, 3)
    with pytest.raises(ValueError, match=r"expected errors one of \('view offset', 'white'\), "
                                         r"got 'cluster'"):
        calibration_covariance(record, "cluster")


def test_calibration_notes_the_error_components_and_the_file_keeps_them(tmp_path):
    cams = _rig(2)
    poses, world_pose = _board_poses(6)
    corners, world = _corners(cams, poses, world_pose, [("a", "b")] * len(poses))
    rng = np.random.default_rng(1)
    noisy = {n: [c + rng.normal(0, WHITE, c.shape) for c in cs] for n, cs in corners.items()}
    noisy_world = [(n, c + rng.normal(0, WHITE, c.shape)) for n, c in world]
    cal = calibrate_cameras_from_corners(noisy, {"a": SIZE, "b": SIZE}, BOARD, noisy_world,
                                         world_pose)
    std = cal.notes["corner_error_std"]
    assert set(std) == {"board offset", "world", "world offset"}
    # s_w from 2 x 54 corners less 6 parameters: +-7 % (1 sigma) about the 0.05 px drawn
    assert std["world"] == pytest.approx(WHITE, rel=0.25)
    save_calibration(tmp_path / "c.json", cal)
    loaded = load_calibration(tmp_path / "c.json")
    assert loaded.notes["corner_error_std"] == pytest.approx(std)
    np.testing.assert_allclose(loaded.covariance, cal.covariance, rtol=1e-12, atol=0)


def test_a_given_world_offset_std_enters_the_covariance():
    # world views offset by OFFSET: with it given, camera b's ty std (the direction the
    # offsets move most, 0.43 of the spread under "white" in the Monte-Carlo test above) is
    # 2.1 times the white model's, tx and tz 1.06 and 1.03 (measured)
    cams = _rig(2)
    poses, world_pose = _board_poses(6)
    corners, world = _corners(cams, poses, world_pose, [("a", "b")] * len(poses))
    rng = np.random.default_rng(4)
    noisy = {n: [c + rng.normal(0, WHITE, c.shape) for c in cs] for n, cs in corners.items()}
    noisy_world = [(n, c + rng.normal(0, WHITE, c.shape) + rng.normal(0, OFFSET, 2))
                   for n, c in world]
    _, record = _calibrate(noisy, {"a": SIZE, "b": SIZE}, BOARD, noisy_world, world_pose, 3)
    white, _, _ = calibration_covariance(record, "white")
    given, _, std = calibration_covariance(record, world_offset_std=OFFSET)
    assert std["world offset"] == OFFSET
    assert 0 < std["world"] < 2 * WHITE
    ratio = np.sqrt(np.diag(given)[-3:] / np.diag(white)[-3:])
    assert ratio[1] > 1.5 and np.all(ratio > 0.9), ratio
    with pytest.raises(ValueError, match=r"expected world_offset_std >= 0 \[px\] with errors "
                                         r"'view offset', got 0.1 with 'white'"):
        calibration_covariance(record, "white", OFFSET)
