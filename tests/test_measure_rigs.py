"""The study's stereo measurement on rigs of any number of cameras: calibration and its cache."""

import numpy as np
import pytest

from scenarios import _measure, _measure_stereo

sim = pytest.importorskip("sim")

TRINOCULAR = {"rig": "trinocular", "resolution": 0.25, "stereo_angle": None}


@pytest.fixture(scope="module")
def cache(tmp_path_factory):
    return tmp_path_factory.mktemp("cache")


def test_the_study_calibrates_every_camera_from_boards_and_caches_it(cache, monkeypatch):
    cameras = _measure.calibration(TRINOCULAR, cache)
    rig = _measure.stereo_rig(TRINOCULAR)
    assert cameras.names == ["left", "right", "rear"] == list(rig.names)
    assert rig.cameras[0].image_size == (640, 480)
    points = np.random.default_rng(0).uniform([0, -0.15, -0.15], [0.26, 0.15, 0.15], (500, 3))
    for cam, true in zip(cameras, rig.cameras, strict=True):
        # 16 views at default noise, 640 x 480 px: the largest projection error of these
        # points measured 0.15 / 0.10 / 0.15 px, calibrateCamera's RMS 0.048 to 0.053 px
        d = np.linalg.norm(cam.project(points) - true.project(points), axis=1)
        assert d.max() < 0.3 and cam.rms < 0.1
    # a version-2 file on disk, read back in a new process (the memo cleared) the same
    files = list((cache / "calibrations").glob("*.json"))
    assert len(files) == 1
    monkeypatch.setattr(_measure_stereo, "_CALIBRATIONS", {})
    again = _measure.calibration(TRINOCULAR, cache)
    for a, b in zip(cameras, again, strict=True):
        np.testing.assert_array_equal(a.R, b.R)
        np.testing.assert_array_equal(a.K, b.K)
        assert a.rms == b.rms


def test_a_calibration_error_moves_the_second_cameras_principal_point_only(cache):
    cameras = _measure.calibration(TRINOCULAR, cache)
    moved = _measure._perturbed(cameras, 2.0, seed=3)
    assert moved.names == cameras.names
    shift = moved[1].K[:2, 2] - cameras[1].K[:2, 2]
    assert np.linalg.norm(shift) == pytest.approx(2.0, abs=1e-12)
    for i in (0, 2):
        np.testing.assert_array_equal(moved[i].K, cameras[i].K)
    np.testing.assert_array_equal(moved[1].R, cameras[1].R)
    assert _measure._perturbed(cameras, 0.0, seed=3) is cameras


def test_stereo_angle_needs_two_cameras():
    with pytest.raises(ValueError, match="stereo_angle: expected a rig of two cameras, got 3"):
        _measure.modified_rig_values(sim.rig_values("trinocular"), stereo_angle=0.5)


def test_the_vision_report_keeps_the_rigs_apart_from_the_other_factors():
    from scenarios.studies.vision_sensitivity import factor_table

    base = {"pixel_noise": None, "blur": None, "resolution": 1.0, "stereo_angle": None,
            "calibration_error": 0.0, "rig": "paper", "method": "kirchhoff", "ok": True,
            "moment_pct": 1.0, "point_rms": 1e-5}
    rows = [{**base, "force_pct": 1.0}, {**base, "blur": 1.5, "force_pct": 2.0},
            {**base, "rig": "biplane", "force_pct": 30.0},
            {**base, "rig": "trinocular", "force_pct": 40.0}]
    table = [t for t in factor_table(rows) if t["method"] == "kirchhoff"]
    cells = {(t["factor"], t["level"]): (t["cases"], t["force_pct_mean"]) for t in table}
    assert cells[("blur", 0.7)] == (1, 1.0)  # the default cell: the paper rig's case only
    assert cells[("rig", "paper")] == (1, 1.0)
    assert cells[("rig", "biplane")] == (1, 30.0)
    assert cells[("rig", "trinocular")] == (1, 40.0)


def test_the_shape_error_leaves_out_a_rigid_motion_of_the_whole_curve():
    """`rigidly_aligned` undoes a known rotation and shift exactly; `point_error` summarises
    the point and shape errors per case and counts the reconstructions that flagged theirs."""
    from scipy.spatial.transform import Rotation

    from scenarios.studies._common import point_error

    rng = np.random.default_rng(3)
    truth = np.cumsum(rng.normal(size=(50, 3)), axis=0) * 1e-3
    moved = Rotation.from_rotvec([1e-3, -2e-3, 5e-4]).apply(truth) + [2e-5, 0.0, -1e-5]
    np.testing.assert_allclose(_measure.rigidly_aligned(moved, truth), truth, atol=1e-15)
    rows = [{"case": c, "kind": "stereo", "point_rms": p, "shape_rms": s, "points_reliable": r}
            for c, p, s, r in (("a", 10e-6, 4e-6, True), ("b", 20e-6, 6e-6, False),
                               ("c", 30e-6, 8e-6, None))]
    rows.append(dict(rows[0]))  # a case's second estimate: counted once
    stats = point_error(rows)
    assert stats["cases"] == 3 and stats["flagged"] == 1
    assert stats["median"] == pytest.approx(20.0) and stats["max"] == pytest.approx(30.0)
    assert stats["shape_median"] == pytest.approx(6.0)
    assert stats["shape_max"] == pytest.approx(8.0)
