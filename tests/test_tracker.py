"""The tracker (`rodload.vision.Tracker`): the image fit frame after frame, warm-started.

Known answers: six frames of a slowly ramping tip wrench (90 % to 100 % of the image fit
test's load) on the paper's simulated rod, Kirchhoff shapes (the fit's inextensible model is
exact for them) rendered on the paper rig with seeded noise, seen through the true cameras;
each warm frame against a cold fit of the same images. Bounds are about twice what these
seeds measure.
"""

import numpy as np
import pytest

from rodload import ExitStatus, load_rod
from rodload.vision import FailedFrame, Tracker, estimate_from_images

sim = pytest.importorskip("sim")

ROD = load_rod("scenarios/rods/paper_sim.toml")
FORCE, MOMENT = np.array([0.0, -0.5, -1.0]), np.array([0.02, 0.0, 0.01])
SCALES = 0.9 + 0.02 * np.arange(6)


@pytest.fixture(scope="module")
def sequence():
    rig = sim.load_rig("paper")
    frames = []
    for k, a in enumerate(SCALES):
        eq = sim.solve_rod(ROD, force=a * FORCE, moment=a * MOMENT, gravity=(0, 0, -9.81),
                           solver="kirchhoff")
        frames.append(sim.render_views(rig, eq.sample(2001).positions, ROD.radius,
                                       seed=10 + k))
    return rig.camera_set(), frames


@pytest.fixture(scope="module")
def tracked(sequence):
    cameras, frames = sequence
    tracker = Tracker(cameras, ROD)
    warm = [tracker.update(images) for images in frames]
    cold = [estimate_from_images(images, cameras, ROD) for images in frames]
    return tracker, warm, cold


def test_every_frame_is_tracked_warm_after_the_first(tracked):
    tracker, warm, _ = tracked
    assert all(warm) and len(tracker.frames) == len(SCALES)
    assert [f.warm for f in tracker.frames] == [False] + [True] * (len(SCALES) - 1)
    assert tracker.counts == {"reliable": len(SCALES), "flagged": 0, "failed": 0}
    assert all(f.status == ExitStatus.DONE and f.reason == "" for f in tracker.frames)


def test_the_warm_force_equals_the_cold_within_its_std(tracked):
    _, warm, cold = tracked
    z = np.array([(w.wrench - c.wrench) / c.std for w, c in zip(warm, cold, strict=True)])
    print("warm - cold in cold std\n", np.round(z, 2))
    assert np.all(np.abs(z[:, :3]) < 2.0)  # measured at most 1.2


def test_the_warm_moment_equals_the_cold_within_its_std(tracked):
    _, warm, cold = tracked
    z = np.array([(w.wrench - c.wrench) / c.std for w, c in zip(warm, cold, strict=True)])
    print("warm - cold in cold std\n", np.round(z, 2))
    assert np.all(np.abs(z[:, 3:]) < 2.0)


def test_with_the_clamp_held_the_warm_wrench_equals_the_cold_within_its_std(sequence):
    """The free clamp's slide along the rod is where the warm and the cold fit part (they
    end 100 to 450 um apart along x, inside the 0.5 mm prior): held, they agree."""
    cameras, frames = sequence
    tracker = Tracker(cameras, ROD, options={"fix_clamp": True})
    z = []
    for images in frames:
        warm = tracker.update(images)
        cold = estimate_from_images(images, cameras, ROD, fix_clamp=True)
        z.append((warm.wrench - cold.wrench) / cold.std)
    print("clamp held: warm - cold in cold std\n", np.round(z, 2))
    assert np.all(np.abs(z) < 3.0)  # measured at most 2.1 (mx), most below 0.5


def test_each_frame_is_near_its_truth(tracked):
    _, warm, _ = tracked
    truth = np.outer(SCALES, np.concatenate([FORCE, MOMENT]))
    err = np.array([w.wrench for w in warm]) - truth
    z = err / np.array([w.std for w in warm])
    print("warm - truth in std\n", np.round(z, 2))
    assert np.all(np.abs(z[:, :3]) < 3.5)  # measured at most 1.3
    # the moment drifts frame to frame by the warm optimum's offset: measured at most 0.68 %
    # of it (1.8 std in mx at the last frame; cold fits of the same frames: 0.09 to 0.58 %,
    # within 2.3 std)
    rel = np.linalg.norm(err[:, 3:], axis=1) / np.linalg.norm(truth[:, 3:], axis=1)
    print("moment error / moment", np.round(rel, 4))
    assert np.all(rel < 0.02)


def test_a_failed_frame_is_recorded_and_the_next_ones_tracked(sequence):
    cameras, frames = sequence
    lost = [im.copy() for im in frames[3]]
    lost[0][:, lost[0].shape[1] // 2:] = np.median(lost[0])  # the rod's distal half gone
    tracker = Tracker(cameras, ROD)
    results = [tracker.update(frames[0]), tracker.update(None), tracker.update(frames[2]),
               tracker.update(lost), tracker.update(frames[4])]
    statuses = [f.status for f in tracker.frames]
    print(statuses, [f.reason for f in tracker.frames])
    assert [bool(r) for r in results] == [True, False, True, False, True]
    assert isinstance(results[1], FailedFrame) and not results[1].reliable
    assert statuses == [0, 2, 0, 4, 0]
    assert results[1].reason.startswith("no images")
    # the half blanked holds the clamp: a hidden clamp, said as such or as a mismatch there
    assert "the rod is not seen whole" in results[3].reason
    assert "or the clamp is hidden there" in results[3].reason
    # after a failure the next frame starts cold
    assert [f.warm for f in tracker.frames] == [False, True, False, True, False]
    assert tracker.counts == {"reliable": 3, "flagged": 0, "failed": 2}
    for k in (2, 4):
        assert np.allclose(results[k].force, SCALES[k] * FORCE, atol=4 * results[k].std[:3])


def test_fail_records_a_frame_without_images(sequence):
    cameras, frames = sequence
    tracker = Tracker(cameras, ROD)
    tracker.update(frames[0])
    failed = tracker.fail("frame_0001.png: not an image", ExitStatus.BAD_INPUT)
    assert not failed and failed.index == 1 and failed.status == 2
    assert tracker.frames[-1].reason == "frame_0001.png: not an image"
    tracker.update(frames[1])
    assert tracker.frames[-1].warm is False


def test_bad_construction_is_refused_by_its_message(sequence):
    cameras, _ = sequence
    with pytest.raises(ValueError, match="cameras: expected a CameraSet, got list"):
        Tracker([], ROD)
    with pytest.raises(ValueError, match="options: .* got initial"):
        Tracker(cameras, ROD, options={"initial": None})
