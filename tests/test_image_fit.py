"""The image fit (`rodload.vision.estimate_from_images`): the rod model fitted to the views.

Known answers: shapes of the Kirchhoff solver (sim.solve_rod, the fit's own inextensible
model, so the model is exact) rendered on the paper rig with seeded sensor noise and seen
through the true cameras. Bounds are about twice what these seeds measure.
"""

import numpy as np
import pytest

from rodload import DidNotConverge, load_rod
from rodload.vision import (
    ImageFitState,
    centreline_from_image,
    estimate_from_images,
    fit_rod_to_centrelines,
)
from rodload.vision._image_bound import image_wrench_bound
from rodload.vision._image_fit import variance_inflation

sim = pytest.importorskip("sim")

ROD = load_rod("scenarios/rods/paper_sim.toml")
FORCE, MOMENT = np.array([0.0, -0.5, -1.0]), np.array([0.02, 0.0, 0.01])
WRENCH = np.concatenate([FORCE, MOMENT])


def centrelines(cameras, images):
    return [centreline_from_image(im, None, view=c.name)
            for c, im in zip(cameras, images, strict=True)]


@pytest.fixture(scope="module")
def scene():
    rig = sim.load_rig("paper")
    eq = sim.solve_rod(ROD, force=FORCE, moment=MOMENT, gravity=(0, 0, -9.81),
                       solver="kirchhoff")
    images = sim.render_views(rig, eq.sample(4001).positions, ROD.radius, seed=1)
    return rig.camera_set(), images, eq


@pytest.fixture(scope="module")
def estimate(scene):
    cameras, images, _ = scene
    return estimate_from_images(images, cameras, ROD, extensible=False)


def test_the_wrench_comes_back_within_its_interval(estimate):
    err = estimate.wrench - WRENCH
    z = err / estimate.std
    print("z", np.round(z, 2), "relative force error",
          np.linalg.norm(err[:3]) / np.linalg.norm(FORCE))
    assert estimate.method == "image" and estimate.reliable
    assert np.all(np.abs(z) < 3.0)  # measured at most 1.4
    # measured 0.018 % of the force and 0.22 % of the moment (two-stage kirchhoff: 0.05 %
    # and 0.7 % on the same images)
    assert np.linalg.norm(err[:3]) / np.linalg.norm(FORCE) < 4e-4
    assert np.linalg.norm(err[3:]) / np.linalg.norm(MOMENT) < 5e-3
    fit = estimate.fit
    assert set(fit.view_rms) == {"left", "right"}
    assert all(v < 0.05 for v in fit.view_rms.values())  # measured 0.021 to 0.024 px
    # the clamp found within a fraction of a pixel (0.22 mm here) of the truth, from a prior
    # 0.5 mm wide: measured 51 um along the rod on this seed, 58 um on another (the images'
    # samples themselves, not the tip's residual, prefer it: a bias of the ridge of the
    # rendered rod that the wrench does not take up, its z within 1.4)
    assert np.linalg.norm(fit.clamp_position) < 0.12e-3
    assert "exact" in " ".join(fit.notes)  # no calibration covariance: said
    assert fit.points.shape == (50, 3)


def test_the_bound_matches_the_fit_covariance(scene, estimate):
    cameras, images, _ = scene
    bound = image_wrench_bound(images, cameras, ROD, FORCE, MOMENT, extensible=False)
    # the bound is the fit's covariance for independent samples, at the truth
    ratio = np.sqrt(np.diagonal(estimate.fit.covariance_independent)) / bound["std"]
    print("fit std (independent samples) / bound", np.round(ratio, 3))
    assert np.all((ratio > 0.9) & (ratio < 1.2))  # measured 1.05 to 1.11
    # the cluster-robust interval is never narrower, here 1.5 to 1.7 times wider
    robust = estimate.std / bound["std"]
    print("fit std (cluster-robust) / bound", np.round(robust, 3))
    assert np.all(robust >= ratio - 1e-12) and np.all(robust < 3.0)
    assert bound["force_error"] > 0 and bound["moment_error"] > 0


def test_a_clamp_prior_slid_along_the_rod_comes_back(scene, estimate):
    """The images fix the clamp's place along the rod: a prior 1 mm off along the clamp's
    axis (4.5 px here, twice its standard deviation) ends where the true prior does."""
    cameras, images, _ = scene
    lines = centrelines(cameras, images)
    start = estimate.fit.state
    moved = fit_rod_to_centrelines(cameras, lines, ROD, start=start, extensible=False,
                                   clamp_position=(1e-3, 0.0, 0.0))
    shift = moved.clamp_position - estimate.fit.clamp_position
    std = np.sqrt(np.diagonal(estimate.fit.parameter_covariance)[6:9])
    print("clamp moved by", shift * 1e6, "um; its std", std * 1e6, "um")
    assert np.all(np.abs(shift) < 2.0 * std)  # measured 0.9 std along the rod, 0.1 across
    dz = (moved.wrench - estimate.wrench) / estimate.std
    print("wrench moved by", np.round(dz, 3), "std")
    assert np.all(np.abs(dz) < 0.25)  # measured at most 0.13


def test_a_warm_start_gives_the_cold_estimate(scene, estimate):
    cameras, images, _ = scene
    warm = estimate_from_images(images, cameras, ROD, extensible=False, initial=estimate.fit)
    assert warm.fit.nfev < estimate.fit.nfev
    assert np.all(np.abs(warm.wrench - estimate.wrench) < 0.3 * estimate.std)


def test_a_fixed_clamp_is_held(scene):
    cameras, images, _ = scene
    est = estimate_from_images(images, cameras, ROD, extensible=False, fix_clamp=True)
    assert np.array_equal(est.fit.clamp_position, np.zeros(3))
    assert len(est.fit.parameters) == 6
    assert np.all(np.abs(est.wrench - WRENCH) < 3.0 * est.std)


def test_a_start_far_off_does_not_converge_silently(scene):
    """A start ten times the load: the fit either comes back or says it did not converge."""
    cameras, images, _ = scene
    lines = centrelines(cameras, images)
    start = ImageFitState(np.array([0.0, -20.0, 10.0]), np.array([0.0, 0.0, 0.0]),
                          np.zeros(3), np.array([1.0, 0.0, 0.0]), {"left": 0.1, "right": 0.1})
    try:
        fit = fit_rod_to_centrelines(cameras, lines, ROD, start=start, extensible=False)
    except DidNotConverge as exc:
        assert "did not converge" in str(exc)
    else:
        assert fit.flags or np.all(np.abs(fit.wrench - WRENCH)
                                   < 3.0 * np.sqrt(np.diagonal(fit.covariance)))


def test_bad_input_is_named(scene):
    cameras, images, _ = scene
    with pytest.raises(ValueError, match=r"images: expected one per camera \(2: left, right\)"):
        estimate_from_images(images[:1], cameras, ROD)
    with pytest.raises(ValueError, match="view 'left': expected an image of 2560 x 1920"):
        estimate_from_images([images[0][:100], images[1]], cameras, ROD)
    with pytest.raises(ValueError, match="clamp_position_std: expected a standard deviation"):
        estimate_from_images(images, cameras, ROD, clamp_position_std=0.0)
    with pytest.raises(ValueError, match="rod: expected a rodload.Rod"):
        estimate_from_images(images, cameras, "rod.toml")


def test_variance_inflation_of_known_correlations():
    """Independent noise: 1; an AR(1) series of coefficient phi: (1 + phi) / (1 - phi).

    Means over 10 seeds of 4000 samples (one seed's estimate spreads by 11 % at phi = 0.5
    and 20 % at 0.8; the means measured within 4 % of the exact values).
    """
    from scipy.signal import lfilter

    rng = np.random.default_rng(0)
    n = 4000
    where = np.arange(n, dtype=float)
    for phi, tol in ((0.0, 0.05), (0.5, 0.08), (0.8, 0.12)):
        values = [variance_inflation(lfilter([1.0], [1.0, -phi], rng.normal(size=n)), where)
                  for _ in range(10)]
        assert np.mean(values) == pytest.approx((1 + phi) / (1 - phi), rel=tol)
    # the order along the rod is `where`'s, not the array's
    x = lfilter([1.0], [1.0, -0.5], rng.normal(size=n))
    order = rng.permutation(n)
    assert variance_inflation(x[order], where[order]) == pytest.approx(
        variance_inflation(x, where))


def test_the_calibration_covariance_propagates_as_its_draws_do(scene, estimate):
    """A calibration covariance enters the wrench as refits on cameras drawn from it do.

    A diagonal covariance (0.3 px in the intrinsics, 1e-5 of the distortion, 20 urad and
    20 um in the poses) on the true cameras; the wrench's calibration part against the
    spread of 16 refits on drawn cameras, each holding the fit's weights (started from its
    state): measured 0.74 to 1.53 per component (16 draws spread a standard deviation by
    about 18 %).
    """
    cameras, images, _ = scene
    names = cameras.calibration_names()
    std = np.array([0.3 if n.split(".")[1] in ("fx", "fy", "cx", "cy") else
                    1e-5 if n.split(".")[1][0] in "kp" else 2e-5 for n in names])
    uncertain = type(cameras)(cameras.cameras, dict(cameras.notes),
                              covariance=np.diag(std**2))
    lines = centrelines(cameras, images)
    fit = fit_rod_to_centrelines(uncertain, lines, ROD, start=estimate.fit.state,
                                 extensible=False)
    assert not any("exact" in n for n in fit.notes)
    predicted = np.sqrt(np.diagonal(fit.covariance_calibration))
    rng = np.random.default_rng(3)
    c0 = cameras.calibration_vector()
    draws = []
    for _ in range(16):
        moved = cameras.with_calibration_vector(c0 + std * rng.normal(size=len(c0)))
        draws.append(fit_rod_to_centrelines(moved, lines, ROD, start=fit.state,
                                            extensible=False).wrench)
    ratio = np.std(draws, axis=0, ddof=1) / predicted
    print("spread of the draws / propagated", np.round(ratio, 2))
    assert np.all((ratio > 0.5) & (ratio < 1.8))


def test_the_rods_stated_uncertainty_enters_the_interval(scene, estimate):
    """A rod file's 5 % relative std of E: the wrench's rod part is about 5 % of the
    bending part of the wrench (the image fit refitted with E scaled)."""
    import dataclasses

    cameras, images, _ = scene
    uncertain = dataclasses.replace(ROD, young_modulus_rel_std=0.05)
    est = estimate_from_images(images, cameras, uncertain, extensible=False,
                               initial=estimate.fit)
    rod_std = np.sqrt(np.diagonal(est.rod_covariance))
    assert np.allclose(est.covariance, est.noise_covariance + est.rod_covariance)
    # the tip force scales with EI but for the weight: its rod part near 5 % of |f|
    print("rod std / |f|", rod_std[:3] / np.linalg.norm(FORCE))
    assert 0.04 < np.linalg.norm(rod_std[:3]) / np.linalg.norm(FORCE) < 0.06  # measured 5.0 %


def test_the_jacobian_is_the_residuals_derivative(scene):
    # central differences of the weighted residuals by every unknown, near the truth with
    # the clamp slid and tilted: the analytic Jacobian (the forward model's variational
    # equations through the projection, the feet's slide along their segments, the ends'
    # taper) agrees to 1e-4 of each column, leaving out the ten rows (of 1832) where a
    # sample's foot or nearest sample switches within the step, near the tip (a kink, not a
    # slope); without the feet's slide the columns erred by 0.2 to 4 %
    from rodload._kirchhoff_shooting import kirchhoff_shape_from_tip_wrench
    from rodload.vision._image_fit import _ImageProblem

    cameras, images, _ = scene
    g = np.array([0.0, 0.0, -9.81])
    pb = _ImageProblem(cameras, centrelines(cameras, images), ROD, g, np.zeros(3),
                       np.array([1.0, 0.0, 0.0]), fix_clamp=False,
                       prior=(0.5e-3, np.radians(1.0)), extensible=True,
                       sigma=np.array([0.1, 0.1]))
    truth = kirchhoff_shape_from_tip_wrench(ROD, FORCE, MOMENT, g, extensible=True)
    x = pb.pack(truth.clamp_force, truth.clamp_moment, np.zeros(3), (1.0, 0.0, 0.0))
    x[6:11] += (1e-4, -5e-5, 5e-5, 1e-3, -1e-3)
    r, J, _, _ = pb.evaluate(x)
    std = np.sqrt(np.diagonal(np.linalg.pinv(J.T @ J)))
    err = np.empty_like(J)
    for j in range(pb.k):
        h = 1e-3 * std[j]
        step = np.zeros(pb.k)
        step[j] = h
        err[:, j] = (pb.evaluate(x + step)[0] - pb.evaluate(x - step)[0]) / (2 * h) - J[:, j]
    kinks = np.argsort(-np.abs(err).max(axis=1))[:10]
    smooth = np.delete(err, kinks, axis=0)
    rel = np.linalg.norm(smooth, axis=0) / np.linalg.norm(J, axis=0)
    print("relative column error without the kinks", rel)
    assert np.all(rel < 1e-4)  # measured below 2e-6
