"""Frames of a moving rod (`sim.render_sequence`): motion blur over the exposure.

Known answers: a rod at rest renders, blurred or not, as `render_views` renders it (the
mean of equal sub-renders is the render, the same noise drawn); a rod released from a tip
force (free vibration of the paper's simulated rod, f_1 = 13.2 Hz) renders each frame with
the rod's image between those at the exposure's ends, centred on the mid-exposure truth.
The paper rig at a quarter of its resolution (640 x 480) keeps the renders fast.
"""

from types import SimpleNamespace

import numpy as np
import pytest

from rodload import load_rod

sim = pytest.importorskip("sim")

ROD = load_rod("scenarios/rods/paper_sim.toml")
RIG = sim.scaled_rig(sim.load_rig("paper"), 0.25)
FPS, EXPOSURE = 50.0, 8e-3
# no sensor noise, and a background on a whole grey level (51), so that the quantisation's
# rounding of the blur's dim tails is unbiased
QUIET = sim.RenderOptions(noise=False, background=51 / 255)


@pytest.fixture(scope="module")
def release():
    load = sim.TipLoad("step", force=(0, 0, 0.06), offset_force=(0, 0, -0.06))
    return sim.simulate_dynamic(ROD, load, sim.exposure_times(FPS, 2, EXPOSURE, samples=9),
                                s=np.linspace(0, ROD.length, 201))


def test_exposure_times_cover_each_exposure():
    t = sim.exposure_times(50.0, 2, 0.008, samples=3, start=0.1)
    np.testing.assert_allclose(t, [0.1, 0.104, 0.108, 0.12, 0.124, 0.128])
    with pytest.raises(ValueError, match=r"exposure: expected a time in \(0, 0.02\] s"):
        sim.exposure_times(50.0, 2, 0.03)


def test_a_rod_at_rest_renders_as_the_static_render():
    eq = sim.solve_rod(ROD, force=(0, -0.5, -1.0), moment=(0.02, 0, 0.01),
                       gravity=(0, 0, -9.81), solver="kirchhoff")
    shape = eq.sample(401).positions
    still = SimpleNamespace(times=np.array([0.0, 0.1]), positions=np.stack([shape, shape]))
    frames, mids = sim.render_sequence(RIG, still, ROD.radius, FPS, samples=5, seed=3,
                                       n_frames=1)
    static = sim.render_views(RIG, shape, ROD.radius, seed=3)
    assert mids.tolist() == [0.005]  # half the frame period by default
    for blurred, image in zip(frames[0], static, strict=True):
        assert blurred.dtype == np.uint8 and blurred.shape == image.shape
        assert np.array_equal(blurred, image)
    # the count from the motion: a rod at rest needs one sub-render
    frames, _ = sim.render_sequence(RIG, still, ROD.radius, FPS, seed=3, n_frames=1)
    assert np.array_equal(frames[0][0], static[0])


def centroid(image):
    """Intensity-weighted centroid (x, y) [px] of the rod (the image's median, its uniform
    background, taken off)."""
    w = np.clip(image.astype(float) - np.median(image), 0, None)
    rows, cols = np.indices(image.shape)
    return np.array([(w * cols).sum(), (w * rows).sum()]) / w.sum()


def test_a_moving_rods_frame_lies_between_the_exposures_ends(release):
    frames, mids = sim.render_sequence(RIG, release, ROD.radius, FPS, EXPOSURE,
                                       options=QUIET)
    assert len(frames) == 2
    np.testing.assert_allclose(mids, np.arange(2) / FPS + EXPOSURE / 2)
    for k, mid in enumerate(mids):
        # the simulation's output times in this exposure, its ends included (9 knots)
        knots = np.flatnonzero(np.abs(release.times - mid) <= EXPOSURE / 2 + 1e-12)
        assert len(knots) == 9
        for c, cam in enumerate(RIG.cameras):
            at = np.array([centroid(sim.render_rod(cam, release.positions[i], ROD.radius,
                                                   QUIET)) for i in knots])
            a, b = at[0], at[-1]
            mean = np.trapezoid(at, release.times[knots], axis=0) / EXPOSURE
            blur = centroid(frames[k][c])
            d = b - a
            u = float((blur - a) @ d / (d @ d))
            print(k, c, "moved", np.round(np.linalg.norm(d), 3), "px; blurred at", round(u, 3),
                  "off the time average", np.round(np.linalg.norm(blur - mean), 4), "px")
            # strictly between the ends: measured 0.33 to 0.54 (in the first exposure the
            # rod accelerates from rest: a uniformly accelerated point's mean sits at 1/3)
            assert 0.05 < u < 0.95
            # the time average of the rod's image over the exposure (the knots' renders,
            # trapezoidal rule): measured at most 0.63 % of the motion off (0.13 px of 21 px;
            # the motion 6 to 21 px)
            assert np.linalg.norm(blur - mean) < 0.05 + 0.015 * np.linalg.norm(d)


def test_the_sub_render_count_follows_the_motion(release, monkeypatch):
    import sim._sequence as seq

    counts = []
    monkeypatch.setattr(seq, "_blurred", lambda cam, shapes, *a: counts.append(len(shapes)))
    sim.render_sequence(RIG, release, ROD.radius, FPS, EXPOSURE, options=QUIET,
                        max_step_px=0.5, n_frames=2)
    fine = counts[::2]
    counts.clear()
    sim.render_sequence(RIG, release, ROD.radius, FPS, EXPOSURE, options=QUIET,
                        max_step_px=2.0, n_frames=2)
    coarse = counts[::2]
    print("sub-renders at 0.5 px and 2 px:", fine, coarse)
    # a quarter of the step, about four times the sub-renders (each the ceiling of the path)
    assert all(4 * c - 4 <= f <= 4 * c for f, c in zip(fine, coarse, strict=True))


def test_frames_outside_the_simulation_are_refused(release):
    with pytest.raises(ValueError, match="frames: expected exposures within the simulated "
                       r"times \[0, "):
        sim.render_sequence(RIG, release, ROD.radius, FPS, EXPOSURE, n_frames=3)
