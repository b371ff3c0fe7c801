"""The rig-robustness study's image-fit score (`scenarios._measure_rigs.image_fit_row`)."""

import numpy as np
import pytest

from scenarios import _measure_rigs

pytest.importorskip("sim")


def test_the_image_fit_of_a_random_rig_with_its_clamp_pose_is_close_and_unflagged():
    case = _measure_rigs.draw_case(3, clamp="pose", max_size=1600)
    row = _measure_rigs.image_fit_row(case, _measure_rigs.images_of(case))
    # measured: ok, 0.47 % force and 0.16 % moment error; bounds twice that
    assert row["outcome"] == "ok", row
    assert row["reliable"] and row["z_max"] <= _measure_rigs.IMAGE_OFF_SIGMAS
    assert row["force_pct"] < 1.0 and row["moment_pct"] < 0.4


@pytest.mark.parametrize(("reliable", "error_std", "outcome"), [
    (True, 3.9, "ok"), (True, 4.1, "silent wrong"),
    (False, 3.9, "false alarm"), (False, 4.1, "true alarm")])
def test_the_image_fit_outcome_is_flag_times_distance_in_std(monkeypatch, reliable, error_std,
                                                             outcome):
    case = _measure_rigs.draw_case(3, clamp="pose", max_size=1000)
    force, moment = np.asarray(case.force), np.asarray(case.moment)
    std = np.full(6, 1e-3)
    off = np.array([0, 0, 0, 0, error_std * 1e-3, 0])  # one moment component off

    def fake_row(views, rod, gravity, truth, calibration):
        return {"ok": True, "force": force, "moment": moment + off[3:], "std": std,
                "reliable": reliable, "flags": [] if reliable else ["a flag"],
                "force_pct": 0.0, "moment_pct": 1.0, "time": 0.0}

    monkeypatch.setattr("scenarios._measure_images.image_row", fake_row)
    row = _measure_rigs.image_fit_row(case, [])
    assert row["outcome"] == outcome
    assert row["z_max"] == pytest.approx(error_std)


def test_a_refused_image_fit_is_no_estimate_with_its_reason(monkeypatch):
    case = _measure_rigs.draw_case(3, clamp="pose", max_size=1000)
    monkeypatch.setattr("scenarios._measure_images.image_row",
                        lambda *a: {"ok": False, "reason": "partial shape: why", "time": 0.1})
    row = _measure_rigs.image_fit_row(case, [])
    assert row["outcome"] == "no estimate" and row["reason"] == "partial shape: why"
    assert row["force_pct"] is None and not row["reliable"]
