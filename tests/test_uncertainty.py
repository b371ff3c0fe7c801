"""Uncertainty of the curvature methods: the propagated covariance, its intervals and flags.

Truth: a Kirchhoff rod integrated here from the clamp with a chosen base wrench (solve_ivp,
rtol 1e-11; the tip wrench is read off the end), the paper's simulated rod, 50 points, and
seeded Gaussian noise. Calibration is checked as the ratio of the spread of the estimates over
seeds to the variance each estimate claims; with 300 seeds its standard error is about 0.08
per component (sqrt(2 / 300)), and each test checks that a covariance off by 30 % would fail.
"""

import json
from pathlib import Path

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from rodload import (
    MAX_RELATIVE_STD,
    TipWrench,
    estimate_tip_wrench,
    estimate_tip_wrenches,
    load_rod,
    noise_level,
    wrench_jacobian,
)
from rodload._estimate import Z95
from rodload_cli.main import main

ROD_FILE = Path(__file__).parents[1] / "scenarios" / "rods" / "paper_sim.toml"
ROD = load_rod(ROD_FILE)
EI, L = ROD.bending_stiffness, ROD.length
G = np.array([0.0, 0.0, -9.81])


def skew(u):
    return np.array([[0, -u[2], u[1]], [u[2], 0, -u[0]], [-u[1], u[0], 0]])


def integrate_rod(base_force, base_moment, gravity=G, n=50):
    """Kirchhoff rod clamped at 0 along +x: n equally spaced points and the tip (force, moment).

    p' = t, R' = [u]x R with u = R C^-1 R^T m, F' = -rho A g, m' = -t x F, where F(s), m(s) are
    the force and moment (about p(s)) of the loads beyond s.
    """
    q = ROD.mass_per_length * np.asarray(gravity, float)
    cinv = np.array([1 / ROD.torsional_stiffness, 1 / EI, 1 / EI])

    def rhs(_, y):
        R = y[3:12].reshape(3, 3)
        u = R @ (cinv * (R.T @ y[15:18]))
        return np.concatenate([R[:, 0], (skew(u) @ R).ravel(), -q, -np.cross(R[:, 0], y[12:15])])

    y0 = np.concatenate([np.zeros(3), np.eye(3).ravel(), base_force, base_moment])
    y = solve_ivp(rhs, (0, L), y0, t_eval=np.linspace(0, L, n), rtol=1e-11, atol=1e-13,
                  method="DOP853").y.T
    return y[:, :3], np.concatenate([y[-1, 12:15], y[-1, 15:18]])


SHAPE_3D = integrate_rod(np.array([0.1, 0.2, -0.15]), np.array([0.02, 0.05, 0.04]))
SHAPE_3D_B = integrate_rod(np.array([-0.2, 0.1, 0.25]), np.array([0.03, -0.04, 0.02]))
SIGMA = 2e-5  # [m], the paper's 20 um


def noisy(points, sigma, count, seed=0):
    return points + np.random.default_rng(seed).normal(0.0, sigma, (count,) + points.shape)


def variance_ratio(estimates):
    """Spread of the estimates over seeds / the variance they claim, pooled over components."""
    W = np.array([e.wrench for e in estimates])
    claimed = np.array([e.std for e in estimates]) ** 2
    return float(np.mean(W.var(axis=0) / claimed.mean(axis=0)))


def component_variance_ratios(estimates):
    """Spread of the estimates over seeds / the variance they claim, per component (6,)."""
    W = np.array([e.wrench for e in estimates])
    return W.var(axis=0) / (np.array([e.std for e in estimates]) ** 2).mean(axis=0)


def test_jacobian_matches_single_calls():
    points = noisy(SHAPE_3D[0], SIGMA, 1)[0]
    for method in ("kirchhoff", "paper"):
        J = wrench_jacobian(points, ROD, method=method)
        h = 1e-6 * L  # ten times the default step, through single calls
        for i, j in ((3, 0), (25, 1), (49, 2)):
            moved = [points.copy(), points.copy()]
            moved[0][i, j] += h
            moved[1][i, j] -= h
            plus, minus = (estimate_tip_wrench(p, ROD, method=method).wrench for p in moved)
            # the Jacobian's forward differences are O(step / spacing) off: measured 1.1e-5
            # (kirchhoff) and 2.2e-6 (paper) of the largest entry
            np.testing.assert_allclose(J[:, i, j], (plus - minus) / (2 * h),
                                       rtol=0, atol=3e-5 * np.abs(J).max())


@pytest.mark.parametrize("method", ["kirchhoff", "paper"])
@pytest.mark.parametrize("shape", [SHAPE_3D, SHAPE_3D_B], ids=["3d", "3d-b"])
def test_covariance_matches_the_spread_of_seeded_noise(method, shape):
    points, _ = shape
    W = np.array([e.wrench for e in estimate_tip_wrenches(noisy(points, SIGMA, 2000, seed=1),
                                                          ROD, method=method)])
    C = estimate_tip_wrench(points, ROD, method=method, noise=SIGMA).covariance
    d = W - W.mean(axis=0)
    diagonal = float(np.mean(d.var(axis=0) / np.diag(C)))
    whole = float(np.einsum("ni,ij,nj->n", d, np.linalg.inv(C), d).mean() / 6)
    # measured 0.98 to 1.03 (both statistics, both shapes and methods); 2000 seeds resolve
    # them to about 0.03, and 0.9 to 1.1 excludes a covariance 30 % too large or too small
    lo, hi = 0.9, 1.1
    for ratio in (diagonal, whole):
        assert lo < ratio < hi
        assert not lo < ratio * 1.3 < hi and not lo < ratio * 0.7 < hi


def test_covariance_of_a_noisy_estimate_is_that_of_the_shape():
    """Each estimate linearises at its own noisy points: its claim is the shape's, to 5 %."""
    points, _ = SHAPE_3D
    C = estimate_tip_wrench(points, ROD, noise=SIGMA).covariance
    ratios = [np.sqrt(np.diag(e.covariance) / np.diag(C))
              for e in estimate_tip_wrenches(noisy(points, SIGMA, 20, seed=6), ROD, noise=SIGMA)]
    # measured 1.00 (median over 20 seeds and the 6 components) at 5 and 20 um
    assert np.median(ratios) == pytest.approx(1.0, abs=0.05)


@pytest.mark.slow
def test_kirchhoff_intervals_cover_the_truth_at_20um():
    points, truth = SHAPE_3D
    estimates = estimate_tip_wrenches(noisy(points, SIGMA, 300, seed=2), ROD)
    inside = np.array([(e.interval95[:, 0] <= truth) & (truth <= e.interval95[:, 1])
                       for e in estimates])
    coverage = inside.mean(axis=0)
    # measured 0.92 to 0.96 per component (the method's bias on exact points is 0.01 to 0.25
    # standard deviations at 20 um); 300 seeds resolve a coverage to +-0.013
    assert coverage.min() > 0.9 and coverage.max() < 0.98


def test_bspline_covariance_is_said_to_be_uncalibrated():
    points, _ = SHAPE_3D
    estimates = estimate_tip_wrenches(noisy(points, SIGMA, 150, seed=3), ROD, method="bspline")
    assert not any(e.calibrated for e in estimates)
    assert all(e.flags[0].startswith("uncalibrated: the bspline method's covariance") and
               not e.reliable for e in estimates)
    assert all(e.calibrated for e in estimate_tip_wrenches(noisy(points, SIGMA, 2), ROD))
    other = estimate_tip_wrenches(noisy(SHAPE_3D_B[0], SIGMA, 150, seed=3), ROD,
                                  method="bspline")
    ratios = np.concatenate([component_variance_ratios(e) for e in (estimates, other)])
    # spread over seeds / bootstrap variance, per component of the two shapes: measured 0.85
    # to 1.64 (pooled 1.07 and 1.38); 150 seeds resolve a ratio to about 12 %. The bootstrap
    # understates some components (what `calibrated` = False says), by less than 2.5, and
    # overstates none by much (untrimmed, GCV's rare near-interpolations made it 0.06)
    assert ratios.max() > 1.3
    assert ratios.min() > 0.6 and ratios.max() < 2.5


def test_noise_estimated_or_given():
    points = noisy(SHAPE_3D[0], SIGMA, 1)[0]
    est = estimate_tip_wrench(points, ROD)
    assert est.noise is None
    np.testing.assert_allclose(est.point_noise, noise_level(points))
    assert est.point_noise[0] == pytest.approx(SIGMA, rel=0.2)  # 150 coordinates: ~10 % spread
    given = estimate_tip_wrench(points, ROD, noise=2 * SIGMA)
    np.testing.assert_allclose(given.wrench, est.wrench)  # the estimate itself is the same
    np.testing.assert_allclose(given.covariance, 4 * SIGMA**2 / est.point_noise[0]**2
                               * est.covariance, rtol=1e-10)
    per_point = np.full(50, SIGMA)
    per_point[:25] = 0.0  # noise-free clamp half: only the tip half contributes
    half = estimate_tip_wrench(points, ROD, point_std=per_point).covariance
    J = est.jacobian.reshape(6, 50, 3)[:, 25:].reshape(6, -1)
    np.testing.assert_allclose(half, SIGMA**2 * J @ J.T, rtol=1e-10)


def test_interval_is_wrench_plus_minus_1_96_std():
    est = estimate_tip_wrench(noisy(SHAPE_3D[0], SIGMA, 1)[0], ROD)
    np.testing.assert_allclose(est.std, np.sqrt(np.diag(est.covariance)))
    np.testing.assert_allclose(est.interval95[:, 0], est.wrench - Z95 * est.std)
    np.testing.assert_allclose(est.interval95[:, 1], est.wrench + Z95 * est.std)
    assert Z95 == pytest.approx(1.959964, abs=1e-6)


def test_batch_equals_loop():
    shapes = noisy(SHAPE_3D[0], SIGMA, 3, seed=4)
    for method in ("kirchhoff", "bspline"):
        batch = estimate_tip_wrenches(shapes, ROD, method=method, noise=SIGMA)
        for e, shape in zip(batch, shapes, strict=True):
            one = estimate_tip_wrench(shape, ROD, method=method, noise=SIGMA)
            np.testing.assert_allclose(e.covariance, one.covariance, rtol=1e-6,
                                       atol=1e-9 * np.abs(one.covariance).max())
            assert e.flags == one.flags


def test_zero_force_component_is_not_flagged_for_being_small():
    # no gravity: the tip force is the base force, whose x component is exactly 0
    points, truth = integrate_rod(np.array([0.0, 0.2, -0.15]), np.array([0.02, 0.05, 0.04]),
                                  gravity=np.zeros(3))
    est = estimate_tip_wrench(noisy(points, 5e-6, 1)[0], ROD, gravity=(0, 0, 0))
    assert truth[0] == 0.0
    assert est.reliable and est.flags == ()
    assert est.std[0] > abs(truth[0])  # its standard deviation is large against |fx| = 0
    assert np.all(np.abs(est.wrench - truth) < 4 * est.std)


def test_pure_moment_helix_is_flagged():
    """A pure tip moment bends the rod into a helix, which an axial force with another moment
    also gives (docs/references.md, the Kirchhoff helix): the shape cannot tell them apart."""
    points, truth = integrate_rod(np.zeros(3), np.array([0.8, 0.0, 1.2]) * EI / L,
                                  gravity=np.zeros(3))
    est = estimate_tip_wrench(noisy(points, 5e-6, 1)[0], ROD, gravity=(0, 0, 0))
    assert est and not est.reliable and len(est.flags) == 2
    assert np.all(np.abs(est.wrench - truth) < 3 * est.std)  # measured |z| 0.41


def test_near_straight_rod_with_noise_is_flagged():
    # small-deflection tip force P = 3 EI r / L^2 for a tip deflection r L, r = 1 %
    points, _ = integrate_rod(np.array([0.0, 3 * EI * 0.01 / L**2, 0.0]), np.zeros(3),
                              gravity=np.zeros(3))
    est = estimate_tip_wrench(noisy(points, SIGMA, 1)[0], ROD, gravity=(0, 0, 0))
    assert est and not est.reliable
    assert any(f.startswith("uncertain force: standard deviation") for f in est.flags)
    assert est.std[:3].max() > MAX_RELATIVE_STD * EI / L**2


@pytest.mark.slow
@pytest.mark.parametrize("method", ["kirchhoff", "paper", "bspline"])
def test_unflagged_estimates_of_nearly_straight_rods_hold_within_3_std(method):
    """Issue target: near-straight rods with noise, >= 99 % of unflagged within 3 std."""
    inside, unflagged, total = 0, 0, 0
    for sigma in (2e-6, SIGMA):
        for ratio in (0.02, 0.05, 0.1, 0.2):  # tip deflection / length, small deflections
            points, truth = integrate_rod(np.array([0.0, 3 * EI * ratio / L**2, 0.0]),
                                          np.zeros(3), gravity=np.zeros(3))
            for est in estimate_tip_wrenches(noisy(points, sigma, 20, seed=5), ROD, (0, 0, 0),
                                             method=method):
                total += 1
                if est and est.reliable:
                    unflagged += 1
                    inside += int(np.sum(np.abs(est.wrench - truth) <= 3 * est.std))
    assert total == 160
    # measured: kirchhoff 64 unflagged, paper 45, bspline none (flagged as uncalibrated;
    # without that flag 15 of its 2 um, 20 % estimates were 83 % inside)
    assert unflagged >= {"kirchhoff": 32, "paper": 22, "bspline": 0}[method]  # half of it
    if unflagged:
        assert inside / (6 * unflagged) >= 0.99


def test_unknown_standard_deviation_is_flagged():
    est = estimate_tip_wrench(noisy(SHAPE_3D[0], 5e-6, 1)[0], ROD)
    est.__dict__["noise_covariance"] = np.full((6, 6), np.nan)  # as from rank-deficient systems
    assert est.flags == ("uncertain force: standard deviation unknown (the propagation met "
                         "rank-deficient systems)", "uncertain moment: standard deviation "
                         "unknown (the propagation met rank-deficient systems)")


def test_hand_made_estimate_has_no_points_to_propagate():
    est = TipWrench(force=np.zeros(3), moment=np.zeros(3), residual=0.0, condition=1.0,
                    residual_covariance=np.eye(6), curvature=np.zeros(3), torsion=np.zeros(3),
                    moments=np.zeros((3, 3)), used=np.arange(3), method="kirchhoff", window=1)
    with pytest.raises(ValueError, match="carries no points to propagate"):
        _ = est.covariance


@pytest.mark.parametrize("kwargs, message", [
    ({"noise": -1e-5}, r"noise: expected one standard deviation >= 0 \[m\], got -1e-05"),
    ({"noise": np.nan}, r"noise: expected one standard deviation >= 0 \[m\], got nan"),
    ({"noise": [1e-5]}, r"noise: expected one standard deviation >= 0 \[m\], got \[1e-05\]"),
    ({"point_std": np.full(7, 1e-5)}, r"point_std: expected a standard deviation per point "
                                      r"\[m\] of shape \(50,\), got shape \(7,\)"),
    ({"point_std": np.full(50, -1.0)}, r"point_std: expected finite values >= 0 \[m\]"),
    ({"noise": 1e-5, "point_std": np.full(50, 1e-5)}, "noise, point_std: expected one of them"),
])
def test_bad_noise(kwargs, message):
    with pytest.raises(ValueError, match=message):
        estimate_tip_wrench(SHAPE_3D[0], ROD, **kwargs)


def test_batch_point_std_per_shape():
    shapes = noisy(SHAPE_3D[0], SIGMA, 2, seed=7)
    stds = np.stack([np.full(50, SIGMA), np.full(50, 2 * SIGMA)])
    a, b = estimate_tip_wrenches(shapes, ROD, point_std=stds)
    np.testing.assert_allclose(a.point_noise, SIGMA)
    np.testing.assert_allclose(b.point_noise, 2 * SIGMA)
    one = estimate_tip_wrench(shapes[1], ROD, noise=2 * SIGMA)
    np.testing.assert_allclose(b.covariance, one.covariance, rtol=1e-6)


def write_csv(path, points):
    path.write_text("x,y,z\n" + "".join(f"{p[0]:.17g},{p[1]:.17g},{p[2]:.17g}\n" for p in points))
    return str(path)


def test_cli_prints_intervals_and_flags_and_exits_6(tmp_path, capsys):
    points, _ = integrate_rod(np.array([0.0, 3 * EI * 0.01 / L**2, 0.0]), np.zeros(3),
                              gravity=np.zeros(3))
    csv = write_csv(tmp_path / "p.csv", noisy(points, SIGMA, 1)[0])
    status = main(["estimate", "--points", csv, "--rod", str(ROD_FILE), "--gravity", "0", "0",
                   "0", "--noise", str(SIGMA), "--json"])
    data = json.loads(capsys.readouterr().out)
    assert status == 6 and data["reliable"] is False and data["flags"]
    ref = estimate_tip_wrench(noisy(points, SIGMA, 1)[0], ROD, (0, 0, 0), noise=SIGMA)
    np.testing.assert_allclose(data["force_interval95"], ref.interval95[:3], rtol=1e-9)
    np.testing.assert_allclose(data["moment_interval95"], ref.interval95[3:], rtol=1e-9)
    assert data["noise"] == SIGMA and data["flags"] == list(ref.flags)


def test_cli_reliable_estimate_exits_0(tmp_path, capsys):
    csv = write_csv(tmp_path / "p.csv", noisy(SHAPE_3D[0], 5e-6, 1)[0])
    status = main(["estimate", "--points", csv, "--rod", str(ROD_FILE), "--json"])
    data = json.loads(capsys.readouterr().out)
    assert status == 0 and data["reliable"] is True and data["flags"] == []
    assert len(data["force_interval95"]) == 3 and len(data["force_interval95"][0]) == 2
    assert main(["estimate", "--points", csv, "--rod", str(ROD_FILE)]) == 0
    assert capsys.readouterr().out.splitlines()[-1] == "reliable"


def test_cli_summary_ends_with_the_flags(tmp_path, capsys):
    csv = write_csv(tmp_path / "p.csv", noisy(SHAPE_3D[0], SIGMA, 1)[0])
    assert main(["estimate", "--points", csv, "--rod", str(ROD_FILE), "--method",
                 "bspline"]) == 6
    last = capsys.readouterr().out.splitlines()[-1]
    assert last.startswith("UNRELIABLE: uncalibrated: the bspline method's covariance")


def test_cli_bad_noise_exits_2(tmp_path, capsys):
    csv = write_csv(tmp_path / "p.csv", SHAPE_3D[0])
    status = main(["estimate", "--points", csv, "--rod", str(ROD_FILE), "--noise", "-1"])
    assert status == 2
    assert "--noise: expected a standard deviation >= 0 [m], got -1.0" in capsys.readouterr().err


def test_cli_takes_the_points_files_std(tmp_path, capsys):
    from rodload import PointsFile, write_points_file

    points = noisy(SHAPE_3D[0], SIGMA, 1)[0]
    std = np.linspace(1e-5, 4e-5, len(points))  # larger towards the tip
    write_points_file(tmp_path / "p.csv", PointsFile(points=points, std=std))
    assert main(["estimate", "--points", str(tmp_path / "p.csv"), "--rod", str(ROD_FILE),
                 "--json"]) == 0
    data = json.loads(capsys.readouterr().out)
    ref = estimate_tip_wrench(points, ROD, point_std=std)
    np.testing.assert_allclose(data["force_std"], ref.std[:3], rtol=1e-9)
    assert data["noise"] == pytest.approx(float(np.median(std)))
    # --noise overrides the file's column
    main(["estimate", "--points", str(tmp_path / "p.csv"), "--rod", str(ROD_FILE), "--json",
          "--noise", "1e-5"])
    assert json.loads(capsys.readouterr().out)["noise"] == 1e-5


def test_the_bspline_bootstrap_has_fewer_replicates_on_a_large_shape():
    from rodload._estimate import bootstrap_replicates

    # at most 512,000 points in all: the study's shapes keep 256, 1e5 points take 32
    assert [bootstrap_replicates(n) for n in (50, 2000, 4000, 16_000, 100_000)] == [
        256, 256, 128, 32, 32]
