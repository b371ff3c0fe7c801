"""The "model" estimator: round trips, the Cramer-Rao bound against seeded noise, the
chi-square flag, the start and its fall-back, clamp pose and weights, bad input."""

import numpy as np
import pytest

import rodload
import sim
from rodload import (
    DidNotConverge,
    Rod,
    estimate_tip_wrench,
    estimate_tip_wrenches,
    fit_rod_model,
    kirchhoff_shape_from_tip_wrench,
    tip_wrench_bound,
)

ROD = Rod(length=0.26, radius=0.0005, young_modulus=81e9, shear_modulus=32e9, density=2000.0)
L = ROD.length
S50 = np.linspace(0, L, 50)
WRENCHES = [
    (np.array([0.3, -0.2, 0.5]), np.array([0.01, 0.02, -0.01])),  # 3D
    (np.array([0.4, 0.0, 0.7]), np.array([0.0, -0.03, 0.0])),  # planar
    (np.array([0.5, -2.0, 1.6]), np.array([0.05, 0.03, -0.04])),  # |F| = 2.6 N, large
]


def model_points(force, moment, s=S50, **kw):
    """Points of the estimator's own model (extensible, shearable) under a tip wrench."""
    return kirchhoff_shape_from_tip_wrench(ROD, force, moment, extensible=True,
                                           **kw).positions(s)


def relative(a, b):
    return np.linalg.norm(a - b) / np.linalg.norm(b)


@pytest.mark.parametrize(("force", "moment"), WRENCHES)
def test_round_trip_on_the_models_own_exact_points(force, moment):
    est = estimate_tip_wrench(model_points(force, moment), ROD, method="model")
    assert est and est.method == "model" and est.reliable
    # the points come from the model at 1e-10, the fit integrates at 1e-9 (~2e-9 L):
    # measured 1e-10 to 1e-8 relative
    assert relative(est.force, force) < 1e-6
    assert relative(est.moment, moment) < 1e-6
    np.testing.assert_allclose(est.fit.s, S50, atol=1e-6 * L)
    assert est.fit.s[-1] == L  # the tip


def test_round_trip_with_the_clamp_elsewhere_and_the_pose_fitted():
    rot = np.array([[0.0, -1.0, 0.0], [0.8, 0.0, -0.6], [0.6, 0.0, 0.8]])  # a rotation
    p0 = np.array([0.05, -0.02, 0.1])
    force, moment = WRENCHES[0]
    P = model_points(force, moment, clamp_position=p0, clamp_direction=rot[:, 0])
    est = estimate_tip_wrench(P, ROD, method="model", clamp_position=p0,
                              clamp_direction=rot[:, 0])
    assert relative(est.force, force) < 1e-6 and relative(est.moment, moment) < 1e-6
    # the pose fitted from a start 1 mm and about 1 degree off
    tilted = rot[:, 0] + 0.017 * rot[:, 1]
    est = estimate_tip_wrench(P, ROD, method="model", clamp_position=p0 + 1e-3,
                              clamp_direction=tilted, fit_clamp=True)
    assert relative(est.force, force) < 1e-6 and relative(est.moment, moment) < 1e-6
    np.testing.assert_allclose(est.fit.clamp_position, p0, atol=1e-8)
    np.testing.assert_allclose(est.fit.clamp_direction, rot[:, 0], atol=1e-8)


@pytest.mark.parametrize(("force", "moment"), WRENCHES[:2])
def test_round_trip_on_exudyn_shapes(force, moment):
    # Exudyn's beam (extensible, shearable; 32 elements with Richardson) differs from the
    # fit's extensible rod model by 3e-6 to 1e-5 of L (its discretisation) and from the
    # inextensible Kirchhoff rod by 1.4e-5 to 3.7e-5 of L. Measured errors on these two
    # wrenches: extensible 1.3e-5 and 3.7e-6 (force), 8.1e-6 and 1.6e-5 (moment);
    # inextensible 2.7e-4 and 1.5e-4 (force).
    P = sim.solve_rod(ROD, force, moment).sample(50).positions
    est = estimate_tip_wrench(P, ROD, method="model")
    assert relative(est.force, force) < 3e-5
    assert relative(est.moment, moment) < 3e-5
    inextensible = fit_rod_model(P, ROD, extensible=False)
    assert relative(inextensible.tip_force, force) > 5 * relative(est.force, force)


@pytest.mark.slow
def test_the_bound_matches_the_monte_carlo_spread_of_the_fit():
    force, moment = WRENCHES[0]
    sigma = 2e-5
    bound = tip_wrench_bound(ROD, sigma, force, moment, n_points=50)
    P = model_points(force, moment)
    rng = np.random.default_rng(2026)
    seeds = 200  # 200 fits of about 20 ms
    errors = np.array([estimate_tip_wrench(P + rng.normal(0, sigma, P.shape), ROD,
                                           method="model", noise=sigma).wrench
                       - np.r_[force, moment] for _ in range(seeds)])
    rms_force = np.sqrt(np.mean(np.sum(errors[:, :3] ** 2, axis=1)))
    rms_moment = np.sqrt(np.mean(np.sum(errors[:, 3:] ** 2, axis=1)))
    # 200 seeds: a mean square has a relative standard error of about sqrt(2 / 200) / 2 = 5 %
    # on its root (sqrt(2/(3*200)) for three components, less); 15 % is three of those
    assert rms_force == pytest.approx(bound.force_error, rel=0.15)
    assert rms_moment == pytest.approx(bound.moment_error, rel=0.15)
    np.testing.assert_allclose(np.std(errors, axis=0), bound.std, rtol=0.25)  # per component
    # unbiased at this noise: mean error within 4 standard errors
    assert (np.abs(errors.mean(axis=0)) < 4 * bound.std / np.sqrt(seeds)).all()


def test_per_point_std_weights_the_fit():
    force, moment = WRENCHES[1]
    P = model_points(force, moment)
    std = np.where(np.arange(50) % 2 == 0, 5e-6, 5e-5)  # every other point ten times worse
    bound = tip_wrench_bound(ROD, std, force, moment)
    rng = np.random.default_rng(7)
    weighted, plain = [], []
    for _ in range(60):
        noisy = P + rng.normal(0, 1, P.shape) * std[:, None]
        weighted.append(estimate_tip_wrench(noisy, ROD, method="model", point_std=std).force)
        plain.append(estimate_tip_wrench(noisy, ROD, method="model").force)
    rms = [np.sqrt(np.mean(np.sum((np.array(e) - force) ** 2, axis=1)))
           for e in (weighted, plain)]
    # 60 seeds: the rms within 30 % of the bound (about 3.5 standard errors); unweighted is
    # worse by far (measured: about 2.5 times)
    assert rms[0] == pytest.approx(bound.force_error, rel=0.3)
    assert rms[1] > 1.5 * rms[0]


def test_a_residual_inconsistent_with_the_noise_is_flagged():
    force, moment = WRENCHES[0]
    P = model_points(force, moment)
    rng = np.random.default_rng(3)
    noisy = P + rng.normal(0, 2e-5, P.shape)
    good = estimate_tip_wrench(noisy, ROD, method="model", noise=2e-5)
    assert good.reliable and good.fit.p_value > rodload._model_fit.CHI2_P_MIN
    bad = estimate_tip_wrench(noisy, ROD, method="model", noise=5e-6)
    assert not bad.reliable
    assert "residual inconsistent with the noise" in bad.flags[0]
    # a wrong model: the rod is 1 % longer than the fit assumes (2.6 mm), 20 um noise. (A
    # wrong Young's modulus is no such case: the shape of a stiffer rod is that of the
    # nominal one under a proportionally smaller load, but for the weight, so no residual
    # shows it.)
    longer = Rod(1.01 * L, 0.0005, 81e9, 32e9, 2000.0)
    Pl = kirchhoff_shape_from_tip_wrench(longer, force, moment,
                                         extensible=True).positions(1.01 * S50)
    wrong = estimate_tip_wrench(Pl + rng.normal(0, 2e-5, P.shape), ROD, method="model",
                                noise=2e-5)
    assert wrong.flags and "chi-square" in wrong.flags[0]


def test_noise_estimated_from_the_residual_when_not_given():
    force, moment = WRENCHES[0]
    P = model_points(force, moment)
    rng = np.random.default_rng(11)
    sig = [fit_rod_model(P + rng.normal(0, 2e-5, P.shape), ROD).sigma[0] for _ in range(30)]
    # chi2 / dof with dof = 94: relative std of sigma about 7 % a fit, 1.3 % over 30
    assert np.mean(sig) == pytest.approx(2e-5, rel=0.05)


def test_from_a_poor_start_the_same_minimum_or_did_not_converge():
    force, moment = WRENCHES[2]
    P = model_points(force, moment)
    rng = np.random.default_rng(5)
    noisy = P + rng.normal(0, 2e-5, P.shape)
    best = estimate_tip_wrench(noisy, ROD, method="model", noise=2e-5).fit  # from kirchhoff
    assert best.start == "kirchhoff" and not best.flags
    reached = 0
    # no load, a wrong one, one beyond the load bound (rejected without integrating it)
    for start in ([0, 0, 0, 0, 0, 0], [-2, 3, -1, 0.1, -0.1, 0.05], [50, 50, 50, 0, 0, 0]):
        try:
            fit = fit_rod_model(noisy, ROD, noise=2e-5, start=start)
        except DidNotConverge:
            continue
        if fit.flags:  # it says it did not reach a good minimum
            continue
        np.testing.assert_allclose(fit.wrench, best.wrench, rtol=1e-6, atol=1e-9)
        reached += 1
    assert reached >= 2  # measured: all three (the wrong start by the no-load fall-back)


def test_falls_back_on_continuation_when_the_curvature_method_declines():
    force, moment = WRENCHES[0]
    s = np.linspace(0, L, 9)  # too few points for kirchhoff's window (k = 5 needs 13)
    with pytest.raises(ValueError, match="too few points for the window"):
        estimate_tip_wrench(model_points(force, moment, s), ROD, method="kirchhoff")
    fit = fit_rod_model(model_points(force, moment, s), ROD)
    assert fit.start == "no load"
    assert relative(fit.tip_force, force) < 1e-6


def test_batch_equals_a_loop():
    force, moment = WRENCHES[1]
    rng = np.random.default_rng(9)
    shapes = model_points(force, moment) + rng.normal(0, 1e-5, (3, 50, 3))
    batch = estimate_tip_wrenches(shapes, ROD, method="model", noise=1e-5)
    for one, points in zip(batch, shapes, strict=True):
        np.testing.assert_array_equal(one.wrench, estimate_tip_wrench(
            points, ROD, method="model", noise=1e-5).wrench)


def test_bound_scales_with_the_noise_and_takes_either_wrench():
    force, moment = WRENCHES[0]
    a = tip_wrench_bound(ROD, 1e-5, force, moment)
    b = tip_wrench_bound(ROD, 2e-5, force, moment)
    assert b.force_error == pytest.approx(2 * a.force_error, rel=1e-9)
    shape = kirchhoff_shape_from_tip_wrench(ROD, force, moment, extensible=True)
    c = tip_wrench_bound(ROD, 1e-5, clamp_force=shape.clamp_force,
                         clamp_moment=shape.clamp_moment)
    np.testing.assert_allclose(c.covariance, a.covariance, rtol=1e-6, atol=1e-18)
    assert c.relative_force_error == pytest.approx(a.force_error / np.linalg.norm(force))
    # not knowing the clamp pose can only lose information
    assert tip_wrench_bound(ROD, 1e-5, force, moment, fit_clamp=True).force_error \
        > a.force_error


@pytest.mark.parametrize(("kwargs", "message"), [
    ({"noise": 1e-5, "point_std": np.full(50, 1e-5)}, "expected at most one of them"),
    ({"point_std": np.full(49, 1e-5)}, r"point_std: expected 50 finite values >= 0"),
    ({"noise": -1.0}, r"noise: expected a standard deviation > 0"),
    ({"window": 3}, "the model method has neither"),
    ({"frames": "literal"}, "the model method has neither"),
    ({"clamp_direction": (0, 0, 0)}, "clamp_direction: expected a non-zero vector"),
])
def test_bad_input_is_named(kwargs, message):
    P = model_points(*WRENCHES[0])
    with pytest.raises(ValueError, match=message):
        estimate_tip_wrench(P, ROD, method="model", **kwargs)


def test_too_few_points_and_a_bad_bound_request():
    with pytest.raises(ValueError, match="too few points for the model fit: expected at least"):
        fit_rod_model(np.zeros((4, 3)) + np.arange(4)[:, None] * [0.05, 0, 0], ROD)
    with pytest.raises(ValueError, match="either force and moment .* got neither"):
        tip_wrench_bound(ROD, 1e-5)


def test_model_declines_points_on_a_line_whatever_the_rounding():
    """Exact points of an unbent rod (a straight rod under axial compression) hold nothing of
    the force along it: `model` declines them by their deflection, not by a condition number
    that rounding puts either side of its threshold; a bend of 1e-6 L is still fitted."""
    from rodload import estimate_tip_wrench
    from rodload._estimate import MODEL_MIN_DEFLECTION

    rod = ROD
    s = np.linspace(0.0, rod.length, 50)
    line = np.stack([s, 0 * s, 0 * s], 1)
    for direction in ((1.0, 0.0, 0.0), (1.0, 2.0, -0.5)):
        d = np.asarray(direction) / np.linalg.norm(direction)
        r = estimate_tip_wrench(np.outer(s, d) + 1e-17 * np.sin(40 * s)[:, None], rod,
                                -9.81 * d, method="model", clamp_direction=d)
        assert not r and "straight rod" in r.reason
        assert r.deflection_ratio < MODEL_MIN_DEFLECTION
    bent = line.copy()
    bent[:, 1] = 1e-6 * rod.length * (s / rod.length) ** 2
    assert estimate_tip_wrench(bent, rod, (0.0, 0.0, -9.81), method="model")
