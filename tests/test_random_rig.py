"""Random laboratory rigs (`sim.random_rig`) and the rig-robustness scorer."""

import math

import numpy as np
import pytest

import sim
from scenarios._measure_rigs import OK_PX, draw_case, features, outcome

ARC = np.column_stack([0.1 * np.sin(np.linspace(0, 1.5, 60)),
                       0.1 * (1 - np.cos(np.linspace(0, 1.5, 60))), np.zeros(60)])


@pytest.mark.parametrize("seed", range(6))
def test_every_point_of_the_shape_is_in_every_view(seed):
    rig, draw = sim.random_rig(ARC, 0.0005, seed)
    assert 2 <= len(rig) <= 4 and len(draw.width_px) == len(rig)
    for cam in rig.cameras:
        uv = cam.project(ARC)
        assert np.all(uv >= sim._random_rig.MARGIN_PX - 1e-9)
        assert np.all(uv <= np.array(cam.image_size) - 1 - sim._random_rig.MARGIN_PX + 1e-9)
        assert 1000 <= cam.width <= 4000
    assert math.degrees(draw.vergence) == pytest.approx(math.degrees(rig.vergence))


def test_the_vergence_and_width_asked_for():
    rig, draw = sim.random_rig(ARC, 0.0005, 3, n_cameras=2, vergence_deg=40.0, width_px=4.0,
                               size=3000)
    assert math.degrees(rig.vergence) == pytest.approx(40.0, abs=1e-6)
    assert all(3.0 < w < 5.0 for w in draw.width_px)


def test_an_epipolar_aim_puts_a_stretch_in_an_epipolar_plane():
    case = draw_case(2, aim="epipolar")
    assert features(case)["epipolar_mm"] > 20.0


def test_the_outcomes():
    feats = {"depth_factor": 2.0, "width_px": 4.0}
    good = {"refused": None, "rms_px": 0.9 * OK_PX * 2.0, "max_px": 1.0, "complete": True,
            "reliable": True}
    assert outcome(good, feats) == "ok"
    assert outcome({**good, "reliable": False}, feats) == "false alarm"
    assert outcome({**good, "complete": False}, feats) == "false incomplete"
    off = {**good, "rms_px": 1.1 * OK_PX * 2.0}
    assert outcome(off, feats) == "silent wrong"
    assert outcome({**good, "max_px": 6.5}, feats) == "silent wrong"
    assert outcome({**off, "reliable": False}, feats) == "true alarm"
    assert outcome({**good, "refused": "no rod", "rms_px": None}, feats) == "false incomplete"
