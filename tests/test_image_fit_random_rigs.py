"""The image fit on laboratory rigs it was not tuned on: the robust loss's rows, a clamp hidden
by its mount, the backdrop's weak ridges, samples of a hairpin's blob."""

from types import SimpleNamespace

import numpy as np
import pytest
from scipy.spatial import cKDTree

from rodload.vision._image_checks import CLUTTER_STRENGTH, clutter, within_rod_image
from rodload.vision._image_fit_problem import LOSS_SIGMAS, _soft_l1_rows, hidden_nodes


def test_the_loss_rows_square_to_scipys_soft_l1_and_the_others_are_left():
    """0.5 r~^2 is scipy's soft-L1 cost 0.5 c^2 rho(r^2 / c^2), rho(z) = 2 (sqrt(1 + z) - 1),
    to 1e-8 (the reference loses digits in sqrt(1 + z) - 1 at small z); the slope is
    dr~/dr (central differences, 1e-6 relative); rows outside the mask are r itself, slope
    1."""
    r = np.array([0.0, 1e-3, 0.5, -2.0, 3.0, 40.0, -400.0])
    mask = np.array([True] * 6 + [False])
    out, slope = _soft_l1_rows(r, mask)
    c = LOSS_SIGMAS
    rho = 2.0 * (np.sqrt(1.0 + (r / c) ** 2) - 1.0)
    assert np.allclose(0.5 * out[mask] ** 2, 0.5 * c**2 * rho[mask], rtol=1e-8, atol=0)
    assert np.all(np.sign(out[mask]) == np.sign(r[mask]))
    h = 1e-6
    numeric = (_soft_l1_rows(r + h, mask)[0] - _soft_l1_rows(r - h, mask)[0]) / (2 * h)
    assert np.allclose(slope, numeric, rtol=1e-6)
    assert out[-1] == r[-1] and slope[-1] == 1.0 and slope[0] == 1.0


def test_a_node_on_a_blob_leaves_the_off_rod_term_and_the_others_stay():
    """Nodes 0 and 1 lie 10 and 3 px off the rod's cover; a blob of pixels (the clamp's
    mount) around node 0 within the reach hides it: its off-rod residual becomes 0 in the
    rows, node 1's stays; the geometry given is not changed (the view keeps it)."""
    u = np.array([[10.0, 10.0], [40.0, 10.0], [80.0, 10.0]])
    over = np.array([10.0, 3.0, 0.0])
    g = {"u": u, "over": over, "r_n": np.array([0.1, -0.2]),
         "res": np.concatenate([[0.1, -0.2], over, [0.4]])}
    blob = np.array([[x, y] for x in range(0, 8) for y in range(0, 20)], dtype=float)
    out = hidden_nodes(g, (cKDTree(blob), 3.0))  # node 0 is 2 px from the blob
    assert out["hidden"].tolist() == [True, False, False]
    assert out["res"].tolist() == [0.1, -0.2, 0.0, 3.0, 0.0, 0.4]
    assert g["res"][2] == 10.0 and g["over"][0] == 10.0
    assert hidden_nodes(g, None)["res"] is g["res"]


def _view(points, strength, half=2.0):
    """A stand-in of a `ViewResiduals` for the checks: samples, strengths, half-width."""
    line = SimpleNamespace(strength=np.asarray(strength, float))
    return SimpleNamespace(c=line, stride=1, q=np.asarray(points, float),
                           free_end_allowance=np.full(len(points), half))


def test_weak_samples_far_off_the_model_are_clutter_and_the_rods_are_not():
    """Along a model curve y = 0: samples of the rod (strength 10) on it and 6 px off it
    (a stretch the model misses), and a backdrop ridge of strength 0.5 (below
    CLUTTER_STRENGTH of the median 10) 6 px off and on it. Only the weak one off the curve is
    clutter; the rod's stretch off the model stays for the completeness test."""
    assert 0.5 < CLUTTER_STRENGTH * 10
    r_n = np.array([0.0, 0.05, 6.0, 6.0, 0.02, 0.01])
    strength = [10, 10, 10, 0.5, 0.5, 10]
    junk = clutter(_view(np.zeros((6, 2)), strength), {"r_n": r_n})
    assert junk.tolist() == [False, False, False, True, False, False]


def test_samples_within_the_rods_half_width_of_the_model_are_its_image():
    """Feet on a straight projected model curve (nodes at x = 0, 10, 20 px, y = 0): samples
    at y = 2.9 and -3.0 px (within a half-width of 2 px and WITHIN_ROD_PX) are of the
    model rod's image, one at y = 3.2 px and one at 8 px are not."""
    u = np.array([[0.0, 0.0], [10.0, 0.0], [20.0, 0.0]])
    q = np.array([[5.0, 2.9], [12.0, -3.0], [15.0, 3.2], [4.0, 8.0]])
    g = {"u": u, "seg": np.array([0, 1, 1, 0]), "alpha": np.array([0.5, 0.2, 0.5, 0.4])}
    inside = within_rod_image(_view(q, np.ones(4)), g)
    assert inside.tolist() == [True, True, False, False]


@pytest.fixture(scope="module")
def rig_case():
    """Random rigs of the rig-robustness study (`scenarios._measure_rigs.draw_case`, the
    clamp pose given, images at most 1600 px wide), rendered, with the fit's inputs."""
    pytest.importorskip("sim")
    from scenarios._measure_rigs import RODS, draw_case, images_of

    def make(seed):
        case = draw_case(seed, clamp="pose", max_size=1600)
        return case, RODS[case.rod_name], images_of(case)

    return make


def _z(est, case):
    truth = np.concatenate([case.force, case.moment])
    return np.abs(np.concatenate([est.force, est.moment]) - truth) / np.asarray(est.std)


def test_a_clamp_hidden_by_its_mount_does_not_slide_the_fit(rig_case):
    """Seed 100: silhouettes whose clamp's block hides the rod's first 4 mm in both views.
    Its nodes there, counted off the rod, slid the model 4 mm along itself out of the
    block (the clamp found 5.7 mm from the truth, one view abandoned at 5 px RMS, flagged).
    Measured: the clamp within 0.016 mm of the truth, every component within 2.75 standard
    deviations, unflagged; bounds 0.05 mm and the 4 standard deviations of the study's
    'ok' (`scenarios._measure_rigs.IMAGE_OFF_SIGMAS`)."""
    from rodload.vision import estimate_from_images

    case, rod, images = rig_case(100)
    assert case.options.clamp and case.silhouette
    est = estimate_from_images(images, case.rig.camera_set(), rod)
    assert np.linalg.norm(est.fit.clamp_position) < 0.05e-3
    assert est.reliable, est.flags
    assert np.max(_z(est, case)) < 4.0


def test_the_backdrops_weak_ridges_do_not_make_the_rod_partial(rig_case):
    """Seed 101: grey images whose textured backdrop gives 35 and 29 weak ridge samples
    (strength about 0.01 of the rod's) far from the rod. They made the fit refuse ("36 px
    of the rod's centreline lie off the rod model"); the plain first pass, pulled by them,
    left a good start 20 and 41 px RMS off. Measured: an estimate 1.6 % off in force,
    every component within 1.81 standard deviations, the weak samples said in the notes
    (its flag, a systematic misfit of 6.8 in one view, stays); bound 4 standard
    deviations."""
    from rodload.vision import estimate_from_images

    case, rod, images = rig_case(101)
    est = estimate_from_images(images, case.rig.camera_set(), rod)
    assert any("taken as the background's" in note for note in est.fit.notes)
    assert np.max(_z(est, case)) < 4.0
