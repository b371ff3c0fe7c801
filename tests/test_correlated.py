"""Correlated point errors, exact clamp points, smoothed points and the rod's own uncertainty.

Known answers: the estimator's own exact model points (`kirchhoff_shape_from_tip_wrench`),
seeded noise, and the identities between the independent and the full-covariance paths.
"""

import dataclasses

import numpy as np
import pytest

import rodload
from rodload import PointsFile, Rod, estimate_tip_wrench, points_from_csv, points_to_csv
from rodload._points_file import covariance_factor
from rodload._smoothed_points import SMOOTHED_RATIO, smoothing_statistic

ROD = Rod(length=0.26, radius=0.0005, young_modulus=81e9, shear_modulus=32e9, density=2000.0)
L = ROD.length
S50 = np.linspace(0, L, 50)
G = np.array([0.0, 0.0, -9.81])
FORCE, MOMENT = np.array([0.3, -0.2, 0.5]), np.array([0.01, 0.02, -0.01])
TRUTH = np.concatenate([FORCE, MOMENT])


def model_points(force=FORCE, moment=MOMENT, s=S50, rod=ROD):
    """Exact points of the estimator's own model (extensible) under a tip wrench."""
    return rodload.kirchhoff_shape_from_tip_wrench(rod, force, moment, G,
                                                   extensible=True).positions(s)


def smooth_covariance(n=50, sigma=10e-6, length=0.04):
    """A covariance of errors smooth along the rod: squared exponential in s, per axis."""
    s = np.linspace(0, L, n)
    k = sigma**2 * np.exp(-0.5 * ((s[:, None] - s[None]) / length) ** 2)
    c = np.einsum("ij,ab->iajb", k, np.eye(3))
    c[0], c[:, :, 0] = 0.0, 0.0  # the clamp's point is exact
    return c


def test_points_file_covariance_block_round_trip():
    c = smooth_covariance()
    pf = PointsFile(points=model_points(), std=np.sqrt(np.einsum("iaia->i", c) / 3),
                    complete=True, covariance=c)
    text = points_to_csv(pf)
    back = points_from_csv(text)
    # the factor is written to 9 digits: the covariance back to 1e-8 of its largest entry
    np.testing.assert_allclose(back.covariance, c, rtol=0, atol=1e-8 * c.max())
    np.testing.assert_array_equal(back.points, pf.points)
    # a reader that does not know the block sees comment lines only; without it, None
    plain = "\n".join(line for line in text.splitlines()
                      if not line.startswith("# covariance_factor") and not (
                          line.startswith("# ") and "," in line))
    assert points_from_csv(plain).covariance is None
    assert covariance_factor(c).shape[1] < 150  # of the covariance's rank, not 3 n


def test_points_file_bad_covariance_block_is_named():
    pf = PointsFile(points=model_points(), complete=True, covariance=smooth_covariance())
    lines = points_to_csv(pf).splitlines()
    head = next(i for i, line in enumerate(lines) if line.startswith("# covariance_factor"))
    broken = "\n".join(lines[:head + 3] + ["# 1,2"] + lines[head + 4:])
    with pytest.raises(ValueError, match=r"line \d+: expected row 3 of 150 of the covariance"):
        points_from_csv(broken)
    with pytest.raises(ValueError, match=r"covariance: expected a positive semi-definite"):
        PointsFile(points=model_points(), covariance=-smooth_covariance())


@pytest.mark.parametrize("method", ["model", "kirchhoff", "paper"])
def test_zero_std_at_the_clamp_is_an_exact_point(method):
    P = model_points() + np.random.default_rng(0).normal(0, 5e-6, (50, 3))
    P[0] = 0.0  # the clamp's point, exact
    std = np.full(50, 5e-6)
    std[0] = 0.0
    est = estimate_tip_wrench(P, ROD, G, method=method, point_std=std)
    assert est and np.isfinite(est.std).all()
    if method == "model":
        assert est.used[0] == 1 and len(est.used) == 49  # left out of the fit
        assert est.reliable
    with pytest.raises(ValueError, match=r"point_std: expected a standard deviation > 0 \[m\] "
                                         r"except at the clamp.*got 0 at point 7"):
        bad = std.copy()
        bad[7] = 0.0
        estimate_tip_wrench(P, ROD, G, method="model", point_std=bad)


def test_diagonal_covariance_equals_independent_noise():
    P = model_points() + np.random.default_rng(1).normal(0, 5e-6, (50, 3))
    std = np.full(50, 5e-6)
    c = np.einsum("i,ij,ab->iajb", std**2, np.eye(50), np.eye(3))
    a = estimate_tip_wrench(P, ROD, G, point_std=std)
    b = estimate_tip_wrench(P, ROD, G, point_covariance=c)
    np.testing.assert_allclose(b.covariance, a.covariance, rtol=1e-10)
    # the model by generalised least squares: the same fit; the whitening's floor adds
    # (0.03 sigma)^2 to the variance (0.09 %), the chi-square's scale max(1, chi2 / dof)
    a = estimate_tip_wrench(P, ROD, G, method="model", point_std=std)
    b = estimate_tip_wrench(P, ROD, G, method="model", point_covariance=c)
    np.testing.assert_allclose(b.wrench, a.wrench, rtol=1e-6, atol=1e-9)
    scale = max(1.0, b.fit.chi2 / b.fit.dof) * (1 + 0.03**2)
    np.testing.assert_allclose(b.covariance, a.covariance * scale, rtol=1e-3, atol=1e-16)


def test_correlated_noise_is_covered_by_its_covariance():
    # seeded smooth errors (10 um, correlated over 40 mm) on the model's exact points: the
    # covariance path's z-scores spread about 1; treating the points as independent of
    # the same std understates the kirchhoff spread several times
    c = smooth_covariance()
    lam, vec = np.linalg.eigh(c.reshape(150, 150))
    factor = vec * np.sqrt(np.clip(lam, 0, None))
    P0 = model_points()
    rng = np.random.default_rng(7)
    z_cov, z_model = [], []
    for _ in range(12):
        P = P0 + (factor @ rng.normal(size=150)).reshape(50, 3)
        a = estimate_tip_wrench(P, ROD, G, point_covariance=c)
        m = estimate_tip_wrench(P, ROD, G, method="model", point_covariance=c)
        z_cov.append((a.wrench - TRUTH) / a.std)
        z_model.append((m.wrench - TRUTH) / m.std)
    rms = [float(np.sqrt(np.mean(np.square(z)))) for z in (z_cov, z_model)]
    # measured RMS z over 12 seeds x 6 components: kirchhoff 0.99, model 0.77 (its
    # covariance's scale max(1, chi2 / dof) never shrinks it); bounds about twice the
    # distance a 72-sample RMS strays from its mean (about 0.1) beyond what was measured
    assert 0.75 < rms[0] < 1.3 and 0.55 < rms[1] < 1.3


def test_rod_rel_std_keys_are_validated():
    rod = rodload.rod_from_dict({**ROD.as_dict(), "young_modulus_rel_std": 0.05,
                                 "radius_rel_std": 0.01})
    assert rod.young_modulus_rel_std == 0.05 and rod.shear_modulus_rel_std == 0.0
    assert rodload.rod_from_dict(rod.as_dict()) == rod  # the file's keys round-trip
    assert "shear_modulus_rel_std" not in rod.as_dict()  # a zero is left out
    with pytest.raises(ValueError, match=r"young_modulus_rel_std: expected a relative standard "
                                         r"deviation in \[0, 0.5\] \(0.05 for 5 %\), got 5.0 "
                                         r"\(in percent\? 5 % is 0.05\)"):
        dataclasses.replace(ROD, young_modulus_rel_std=5.0)
    with pytest.raises(ValueError, match=r"radius_rel_std: expected a relative"):
        dataclasses.replace(ROD, radius_rel_std=-0.01)


@pytest.mark.parametrize("method", ["kirchhoff", "model"])
def test_a_rod_known_to_5_percent_covers_a_5_percent_error_in_E(method):
    # exact points of the true rod, estimated with E and G 5 % high and a 5 % rel std:
    # every component's error is then about one standard deviation (the bending part
    # scales with EI, the weight's does not: 0.78 to 1.08 measured, kirchhoff's window
    # bias included)
    P = model_points()
    wrong = dataclasses.replace(ROD, young_modulus=1.05 * ROD.young_modulus,
                                shear_modulus=1.05 * ROD.shear_modulus,
                                young_modulus_rel_std=0.05, shear_modulus_rel_std=0.0)
    est = estimate_tip_wrench(P, wrong, G, method=method, noise=1e-7)
    z = np.abs(est.wrench - TRUTH) / est.std
    assert np.all((z > 0.6) & (z < 1.4)), z
    assert est.reliable  # the flag judges the shape's information, not the material's
    exact = estimate_tip_wrench(P, dataclasses.replace(wrong, young_modulus_rel_std=0.0), G,
                                method=method, noise=1e-7)
    assert np.all(np.abs(exact.wrench - TRUTH) / exact.std > 100)  # without it: far outside


def smoothed(P, amplitude=5e-6, seed=0):
    """P plus a smooth error along the rod (a few sines of s, random phases), none at s = 0."""
    rng = np.random.default_rng(seed)
    u = np.linspace(0, 1, len(P))[:, None]
    e = sum(np.sin(np.pi * k * u + rng.uniform(0, 2 * np.pi, 3)) * rng.normal(size=3) / k
            for k in range(2, 7))
    e -= e[:1]
    return P + amplitude * e / np.sqrt(np.mean(e**2))


def test_smoothed_points_are_flagged_and_independent_noise_is_not():
    P = model_points()
    est = estimate_tip_wrench(smoothed(P), ROD, G)
    assert any(f.startswith("smoothed points: the rod model leaves residuals")
               for f in est.flags)
    ratio, _, _ = est.smoothed_points
    assert ratio > 5 * SMOOTHED_RATIO, ratio
    for seed, sigma in ((1, 5e-6), (2, 50e-6)):  # independent noise: ratio about 1
        noisy = P + np.random.default_rng(seed).normal(0, sigma, P.shape)
        est = estimate_tip_wrench(noisy, ROD, G)
        assert not any(f.startswith("smoothed") for f in est.flags)
        # at most 1.7 over 384 seeded shapes (docs/estimator.md): the bound is SMOOTHED_RATIO
        assert smoothing_statistic(noisy, ROD, G, start=est.wrench)[0] < SMOOTHED_RATIO
    # exact points of the model are not flagged
    assert estimate_tip_wrench(P, ROD, G).smoothed_points is None
    # a stated noise or covariance is taken as given: no test
    assert estimate_tip_wrench(smoothed(P), ROD, G, noise=5e-6).smoothed_points is None


def test_cli_estimate_uses_the_covariance_block_and_an_exact_clamp_point(tmp_path, capsys):
    # a reconstruction-like points file: the clamp's point exact (std 0), errors correlated
    # along the rod and their covariance in the file's block: model and kirchhoff exit 0
    from pathlib import Path

    from rodload import write_points_file
    from rodload_cli.main import main

    rod_file = Path(__file__).parents[1] / "scenarios" / "rods" / "paper_sim.toml"
    rod = rodload.load_rod(rod_file)
    c = smooth_covariance(sigma=3e-6)
    lam, vec = np.linalg.eigh(c.reshape(150, 150))
    error = (vec * np.sqrt(np.clip(lam, 0, None))) @ np.random.default_rng(3).normal(size=150)
    P = model_points(rod=rod) + error.reshape(50, 3)
    path = tmp_path / "points.csv"
    write_points_file(path, PointsFile(points=P, std=np.sqrt(np.einsum("iaia->i", c) / 3),
                                       complete=True, clamp_position=np.zeros(3),
                                       clamp_direction=np.array([1.0, 0, 0]), covariance=c))
    for method in ("model", "kirchhoff"):
        status = main(["estimate", "--points", str(path), "--rod", str(rod_file), "--method",
                       method, "--json"])
        out = capsys.readouterr().out
        assert status == 0, out
        want = estimate_tip_wrench(P, rod, method=method, point_covariance=c)
        got = __import__("json").loads(out)
        np.testing.assert_allclose(got["force_std"], want.std[:3], rtol=1e-6)
