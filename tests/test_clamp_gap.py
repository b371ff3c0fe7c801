"""A view that shows no rod next to its clamp (a mount of the backdrop's brightness, a faint
thin rod) is a stretch hidden there, not a calibration mismatch, where the clamp lies on the
line of the rod's first seen samples; a clamp off that line is still a mismatch
(rodload/vision/_clamp_gap.py)."""

import numpy as np
import pytest
from test_reconstruct import LENGTH, RADIUS, SHAPES, planar_curve

import sim
from rodload.vision import reconstruct
from rodload.vision._clamp_gap import GAP_MAX_PX, clamp_gap
from rodload.vision._multiview import CLAMP_MISMATCH_PX


def test_the_clamp_behind_the_rods_first_samples_is_measured_across_their_line():
    line = np.column_stack([np.arange(100.0, 200.0, 0.5), np.full(200, 100.0)])
    gap = clamp_gap(line, np.array([70.0, 104.0]))  # 30 px behind, 4 px across
    assert gap.behind and gap.offset == pytest.approx(np.hypot(30, 4))
    assert gap.across == pytest.approx(4.0)
    assert np.allclose(gap.direction, [1.0, 0.0])
    nodes = np.column_stack([np.arange(70.0, 131.0, 5.0), np.full(13, 100.0)])
    # nodes at x = 70 ... 95 lie more than the cover (1.5 px) behind the first sample
    assert gap.in_gap(nodes, 1.5).tolist() == [True] * 6 + [False] * 7
    beside = clamp_gap(line, np.array([150.0, 130.0]))  # beside the rod: no gap
    assert not beside.behind and beside.across == pytest.approx(30.0)
    far = clamp_gap(line, np.array([100.0 - GAP_MAX_PX - 1.0, 100.0]))
    assert not far.behind and far.across == pytest.approx(GAP_MAX_PX + 1.0)


@pytest.fixture(scope="module")
def hidden_clamp():
    """The paper rig's true cameras and a cantilever whose first pixels from the clamp the
    left view does not show (painted over with the backdrop's level)."""
    rig = sim.load_rig("paper")
    cameras = rig.camera_set()
    curve = planar_curve(SHAPES["cantilever"])
    left, right = sim.render_stereo(rig, curve, RADIUS, seed=5)
    q = cameras[0].project(curve[:1])[0]
    yy, xx = np.mgrid[:left.shape[0], :left.shape[1]]
    hidden = left.copy()
    hidden[np.hypot(xx - q[0], yy - q[1]) < 30.0] = int(np.median(left))
    return cameras, curve, [hidden, right]


def test_a_rod_hidden_next_to_its_clamp_is_no_calibration_mismatch(hidden_clamp):
    cameras, curve, images = hidden_clamp
    rec = reconstruct(images, cameras, length=LENGTH, clamp_position=(0, 0, 0),
                      clamp_direction=(1, 0, 0))
    assert rec.complete and rec.reliable, (rec.missing, rec.flags)
    s = np.linspace(0.0, LENGTH, len(curve))
    truth = np.column_stack([np.interp(rec.s, s, curve[:, a]) for a in range(3)])
    err = np.linalg.norm(rec.points - truth, axis=1)
    assert err.max() < 3e-5, err.max()  # measured 1.5e-5 m (noise-seeded render, seed 5)


def test_a_clamp_off_the_rods_line_is_still_a_mismatch(hidden_clamp):
    cameras, _, images = hidden_clamp
    # the clamp given 5 mm off the rod, across it (measured: 17 px in the left view, where
    # the rod next to it is hidden)
    try:
        rec_or_error = reconstruct(images, cameras, length=LENGTH, clamp_position=(0, 0, 0.005),
                                   clamp_direction=(1, 0, 0))
    except ValueError as exc:
        rec_or_error = exc
    said = (str(rec_or_error) if isinstance(rec_or_error, ValueError)
            else "; ".join(rec_or_error.flags))
    assert "calibration mismatch: view 'left'" in said, said
    px = float(said.split("view 'left': the rod lies ")[1].split(" px")[0])
    assert CLAMP_MISMATCH_PX < px  # across the rod's line, not along its hidden stretch
