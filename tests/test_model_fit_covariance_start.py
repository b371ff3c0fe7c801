"""With a point covariance (a reconstruction's: its scale only a lower bound), a converged
fit from the given start is kept however large its chi-square: no continuation from no load.
With the noise given per point the same chi-square fails the test and the continuation runs."""

import numpy as np

from rodload import kirchhoff_shape_from_tip_wrench, load_rod
from rodload._model_fit import fit_rod_model

ROD = load_rod("scenarios/rods/paper_sim.toml")
FORCE, MOMENT = np.array([0.3, -0.6, 0.5]), np.array([-0.02, 0.03, 0.01])
G = np.array([0.0, 0.0, -9.81])


def _points(n=30, sigma=20e-6, seed=11):
    shape = kirchhoff_shape_from_tip_wrench(ROD, FORCE, MOMENT, G, extensible=True)
    s = np.linspace(0.0, ROD.length, n)
    return shape.positions(s) + np.random.default_rng(seed).normal(0.0, sigma, (n, 3))


def test_a_point_covariance_keeps_the_converged_start():
    points = _points()
    n = len(points)
    stated = 2e-6  # a tenth of the noise: chi-square about 100 times its degrees of freedom
    start = np.concatenate([FORCE, MOMENT])
    cov = np.kron(np.eye(n), stated**2 * np.eye(3))
    with_cov = fit_rod_model(points, ROD, G, point_covariance=cov, start=start,
                             start_name="kirchhoff")
    with_std = fit_rod_model(points, ROD, G, point_std=np.full(n, stated), start=start,
                             start_name="kirchhoff")
    assert with_cov.chi2 > 50 * with_cov.dof  # far beyond any chi-square test
    assert with_cov.start == "kirchhoff"
    # the per-point noise fails its test: the continuation runs (3 partial fits and a full
    # one), many more model evaluations than the one fit from the start
    assert with_std.flags and "chi-square" in with_std.flags[0]
    assert with_std.nfev > 2 * with_cov.nfev
    # the covariance's scale is taken from the residual (the Birge ratio)
    assert abs(with_cov.covariance_scale - with_cov.chi2 / with_cov.dof) < 1e-9 * with_cov.chi2
    # the same weighted problem and start: the kept fit is the per-point fit's first attempt,
    # whose minimum the continuation reaches too (equal within the fit's tolerance)
    np.testing.assert_allclose(with_cov.wrench, with_std.wrench, rtol=1e-6,
                               atol=1e-9 * np.abs(with_std.wrench).max())
