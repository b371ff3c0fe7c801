"""The image fit's views' weights: measured once and held (`_image_fit._held_weights`).

Known answers: the model-based covariance with each view's noise measured apart from the
weights it was fitted with (`_measured_noise_covariance`) written plainly on seeded random
rows; and random rigs of the rig-robustness study (`scenarios._measure_rigs.draw_case`, the
clamp pose given) on which the weights, re-measured after every pass, ran away.
"""

from types import SimpleNamespace

import numpy as np
import pytest

from rodload.vision._image_fit_result import _measured_noise_covariance


def _problem(rng, sizes, n_nodes, sigma):
    views = [SimpleNamespace(n_rows=n + 1) for n in sizes]  # the samples and the tip
    pb = SimpleNamespace(views=views, s_nodes=np.zeros(n_nodes), sigma=np.asarray(sigma))
    n_rows = sum(n + 1 + n_nodes for n in sizes) + 5  # the prior's 5 rows last
    return pb, rng.normal(size=(n_rows, 11))


def test_held_weights_equal_to_the_measured_noise_give_the_gauss_newton_covariance():
    rng = np.random.default_rng(3)
    pb, Jw = _problem(rng, (300, 170), 40, [0.05, 0.2])
    bread = np.linalg.inv(Jw.T @ Jw)
    got = _measured_noise_covariance(pb, Jw, bread, np.array([0.05, 0.2]))
    np.testing.assert_allclose(got, bread, rtol=1e-10, atol=0)  # rounding only


def test_a_view_noisier_than_its_weight_widens_by_its_rows_alone():
    """View 1 measured at 3 times its held noise: its sample and node rows count 9 times in
    the meat; its tip row (a stated 0.5 px) and the prior's do not."""
    rng = np.random.default_rng(5)
    sizes, n_nodes = (300, 170), 40
    pb, Jw = _problem(rng, sizes, n_nodes, [0.05, 0.1])
    bread = np.linalg.inv(Jw.T @ Jw)
    got = _measured_noise_covariance(pb, Jw, bread, np.array([0.05, 0.3]))
    first = sizes[0] + 1 + n_nodes
    scale = np.ones(len(Jw))
    scale[first:first + sizes[1] + n_nodes] = 3.0  # view 1's samples and nodes
    meat = (Jw * scale[:, None]).T @ (Jw * scale[:, None])
    np.testing.assert_allclose(got, bread @ meat @ bread, rtol=1e-10, atol=0)
    assert np.all(np.diagonal(got) >= np.diagonal(bread) * (1 - 1e-12))


@pytest.fixture(scope="module")
def rig_case():
    pytest.importorskip("sim")
    from scenarios._measure_rigs import RODS, draw_case, images_of

    def make(seed):
        case = draw_case(seed, clamp="pose", max_size=1600)
        return case, RODS[case.rod_name], images_of(case)

    return make


@pytest.mark.parametrize("seed", [17, 25])
def test_a_view_the_model_misfits_keeps_its_weight(rig_case, seed):
    """Seed 17 (silhouettes, three views of a hook) and 25 (two grey views of a J): with the
    weights re-measured after every pass one view's variance inflation grew with the
    model's misfit (from 55 to 88 and from 19 to 36), its sigma to 10 px and 0.45 px
    against the others' 0.24 and 0.019 (44 and 28 times the least view's), and the
    estimate was flagged (25 % of a view's samples a pixel off; a systematic misfit of
    13.8). Measured with the weights held: unflagged, every component within 1.4 standard
    deviations, the views' sigmas within 2.3 and 2.4 times the least one's; bounds the
    study's 4 standard deviations (`scenarios._measure_rigs.IMAGE_OFF_SIGMAS`) and about
    twice the spread measured."""
    from rodload.vision import estimate_from_images

    case, rod, images = rig_case(seed)
    est = estimate_from_images(images, case.rig.camera_set(), rod)
    truth = np.concatenate([case.force, case.moment])
    z = np.abs(np.concatenate([est.force, est.moment]) - truth) / np.asarray(est.std)
    fit = est.fit
    sigma = np.array(list(fit.state.sigma.values()))  # the weights fitted with [px]
    print("z", np.round(z, 2), "sigma", np.round(sigma, 3), fit.flags)
    assert est.reliable, est.flags
    assert np.max(z) < 4.0
    assert sigma.max() / sigma.min() < 5.0
