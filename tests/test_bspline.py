"""The paper's B-spline baseline (Eqs. (6)-(10)): a penalised smoothing spline on a fixed basis."""

import numpy as np
import pytest
from scipy.interpolate import BSpline

from rodload import arc_length, frames_from_bspline, noise_level
from rodload._bspline import _CHUNK, PENALTY_ORDER, SPLINE_DEGREE, _smoothing_fit


def helix(n=50):
    a, c = 0.05, 0.02
    w = np.linspace(0, 4, n)
    points = np.stack([a * np.cos(w), a * np.sin(w), c * w], -1)
    return points, a / (a * a + c * c), c / (a * a + c * c)


def arc(th, radius=0.1):
    return np.stack([radius * np.sin(th), radius * (1 - np.cos(th)), 0 * th], -1)


def test_helix_noise_free():
    points, kappa, tau = helix()
    f = frames_from_bspline(points)
    np.testing.assert_allclose(f.curvature, kappa, rtol=2e-4)  # measured 9e-5
    np.testing.assert_allclose(f.torsion, tau, rtol=1e-3)  # measured 6e-4
    np.testing.assert_array_equal(f.used, np.arange(50))
    np.testing.assert_allclose(np.cross(f.tangent, f.normal), f.binormal, atol=1e-12)
    np.testing.assert_allclose(f.s, arc_length(points), rtol=1e-14)


def test_arc_torsion_zero():
    f = frames_from_bspline(arc(np.linspace(0, 2, 50)))
    np.testing.assert_allclose(f.curvature, 10.0, rtol=1e-5)  # measured 5e-6
    np.testing.assert_array_equal(f.torsion, 0.0)  # planar: (p' x p'') . p''' is exactly 0


def test_unequal_spacing_arc():
    # The spline's parameter is the point index, not the arc length; Eqs. (6)-(10) in their
    # general form do not depend on the parameter: chords varying by 1.5x along the arc.
    v = np.linspace(0, 1, 50)
    points = arc(2 * (v + 0.2 * np.sin(2 * np.pi * v) / (2 * np.pi)))
    ds = np.diff(arc_length(points))
    assert ds.max() / ds.min() > 1.45
    for noise in (None, 0.0):
        f = frames_from_bspline(points, noise=noise)
        np.testing.assert_allclose(f.curvature, 10.0, rtol=1e-3)
        np.testing.assert_array_equal(f.torsion, 0.0)


def test_noise_level_estimate():
    points, _, _ = helix()
    rng = np.random.default_rng(11)
    sig = noise_level(points + rng.normal(0, 20e-6, (40,) + points.shape))
    assert abs(sig.mean() / 20e-6 - 1) < 0.1
    assert noise_level(points) < 1e-8


def test_estimated_noise_is_noise_level():
    points, _, _ = helix()
    noisy = points + np.random.default_rng(8).normal(0, 20e-6, (4,) + points.shape)
    f = frames_from_bspline(noisy)
    for i in range(4):
        g = frames_from_bspline(noisy[i], noise=float(noise_level(noisy[i])))
        np.testing.assert_allclose(f.curvature[i], g.curvature, rtol=1e-9)


def test_helix_with_noise():
    points, kappa, tau = helix()
    rng = np.random.default_rng(5)
    f = frames_from_bspline(points + rng.normal(0, 20e-6, (10,) + points.shape))
    # interior points (the ends are the weakest): mean curvature within 0.5 %, torsion 2 %
    # (measured over seeds 0-7: at most 0.05 % and 1.1 %)
    assert abs(f.curvature[:, 5:-5].mean() / kappa - 1) < 0.005
    assert abs(f.torsion[:, 5:-5].mean() / tau - 1) < 0.02


@pytest.mark.parametrize("sigma", [2e-6, 20e-6, 200e-6])
def test_discrepancy_condition(sigma):
    # lambda solves sum_i |p(u_i) - p_i|^2 = 3 n sigma_hat^2, sigma_hat = noise_level(points)
    points, _, _ = helix()
    noisy = points + np.random.default_rng(21).normal(0, sigma, (20,) + points.shape)
    fit, lam = _smoothing_fit(noisy)
    assert np.all(np.isfinite(lam) & (lam > 0))
    rss = ((fit - noisy) ** 2).sum(axis=(1, 2))
    np.testing.assert_allclose(rss, 3 * 50 * noise_level(noisy) ** 2, rtol=1e-8)


def design(n):
    """Design matrix and penalty int |B^(m)|^2 du of the documented basis, built here."""
    u = np.linspace(0, 1, n)
    knots = np.r_[np.zeros(SPLINE_DEGREE + 1), u[5:n - 5], np.ones(SPLINE_DEGREE + 1)]
    K = len(knots) - SPLINE_DEGREE - 1
    basis = BSpline(knots, np.eye(K), SPLINE_DEGREE)
    x, w = np.polynomial.legendre.leggauss(8)
    edges = np.unique(knots)
    half = np.diff(edges)[:, None] / 2
    xq, wq = ((edges[:-1, None] + half) + half * x).ravel(), (half * w).ravel()
    D = basis(xq, nu=PENALTY_ORDER)
    return u, basis(u), D.T @ (wq[:, None] * D)


def test_fit_is_the_penalised_least_squares_spline():
    # the Demmler-Reinsch shortcut against the normal equations (B^T B + lambda P) c = B^T p
    points, _, _ = helix()
    noisy = points + np.random.default_rng(3).normal(0, 20e-6, points.shape)
    (fit,), (lam,) = _smoothing_fit(noisy)
    _, B, P = design(50)
    c = np.linalg.solve(B.T @ B + lam * P, B.T @ noisy)
    np.testing.assert_allclose(fit, B @ c, rtol=0, atol=1e-9)  # smoothing moves ~1e-5


def test_limits():
    points, _, _ = helix()
    noisy = points + np.random.default_rng(4).normal(0, 20e-6, points.shape)
    u, B, _ = design(50)
    # no noise: lambda = 0, the least-squares spline (also when RSS(0) > s > 0)
    least_squares = B @ np.linalg.lstsq(B, noisy, rcond=None)[0]
    for noise in (0.0, 1e-9):
        (fit,), (lam,) = _smoothing_fit(noisy, noise=noise)
        assert lam == 0.0
        np.testing.assert_allclose(fit, least_squares, rtol=0, atol=1e-12)
    # huge noise: lambda -> infinity, the penalty's null space: the least-squares polynomial
    # of degree PENALTY_ORDER - 1 in u (a quadratic)
    (fit,), (lam,) = _smoothing_fit(noisy, noise=0.01)
    assert lam == np.inf
    poly = np.polynomial.polynomial.polyfit(u, noisy, PENALTY_ORDER - 1)
    np.testing.assert_allclose(fit, np.polynomial.polynomial.polyval(u, poly).T, rtol=0,
                               atol=1e-12)
    # and the frames are those of that polynomial (a quadratic is planar: torsion 0)
    f = frames_from_bspline(noisy, noise=0.01)
    dc = [np.polynomial.polynomial.polyder(poly, r) for r in (1, 2, 3)]
    d1, d2, d3 = (np.polynomial.polynomial.polyval(u, c).T for c in dc)
    cr = np.cross(d1, d2)
    np.testing.assert_allclose(f.curvature, np.linalg.norm(cr, axis=1)
                               / np.linalg.norm(d1, axis=1) ** 3, rtol=1e-9)
    np.testing.assert_allclose(f.torsion, (cr * d3).sum(1) / (cr * cr).sum(1), rtol=0,
                               atol=1e-6 * f.curvature.max())


def test_batch_equals_loop():
    points, _, _ = helix()
    rng = np.random.default_rng(2)
    batch = points + rng.normal(0, 2e-5, (3,) + points.shape)
    f = frames_from_bspline(batch)
    for i in range(3):
        g = frames_from_bspline(batch[i])
        np.testing.assert_allclose(f.curvature[i], g.curvature, rtol=1e-12)
        np.testing.assert_allclose(f.binormal[i], g.binormal, atol=1e-12)


def test_batch_of_every_case_equals_loop():
    # One batch with lambda finite, infinite and 0 (an exact cubic, an exactly straight line:
    # NaN frames). A batch is one matrix product whose BLAS kernel (and rounding) depends on
    # the batch size; where the spline is not smoothed (lambda = 0) the derivatives amplify
    # that rounding, so exact shapes agree to 1e-10 of the largest value (measured 1e-11 for the
    # torsion of the cubic), smoothed ones to 1e-12 (measured 3e-14).
    points, _, _ = helix()
    u = np.linspace(0, 1, 50)
    cubic = 0.2 * np.stack([u, 0.3 * u**2, 0.1 * u**3], -1)
    quadratic = 0.2 * np.stack([u, 0.3 * u**2, 0.1 * u], -1)  # in the penalty's null space
    zigzag = 1e-6 * (-1.0) ** np.arange(50)[:, None]  # sigma_hat ~ 3 um, RSS(inf) < s
    line = np.stack([0.2 * u, 0 * u, 0 * u], -1)
    batch = np.stack([points + np.random.default_rng(9).normal(0, 2e-5, points.shape),
                      quadratic + zigzag, cubic, line]).reshape(2, 2, 50, 3)
    lam = _smoothing_fit(batch)[1]
    assert 0 < lam[0] < np.inf and lam[1] == np.inf and lam[2] == 0 and lam[3] == 0
    f = frames_from_bspline(batch)
    assert f.tangent.shape == (2, 2, 50, 3) and f.curvature.shape == (2, 2, 50)
    for i, tol in enumerate((1e-12, 1e-12, 1e-10, 1e-10)):
        g = frames_from_bspline(batch.reshape(4, 50, 3)[i])
        # scales: the rod length, unit vectors, the largest curvature (for the torsion too:
        # that of the quadratic is rounding, 1e-15 1/m)
        scales = dict(s=g.s[-1], tangent=1, normal=1, binormal=1, curvature=g.curvature.max(),
                      torsion=g.curvature.max())
        for name, scale in scales.items():
            want = getattr(g, name)
            np.testing.assert_allclose(getattr(f, name).reshape(4, *want.shape)[i], want,
                                       rtol=0, atol=tol * scale)
    assert np.isnan(f.torsion[1, 1]).all() and np.all(f.curvature[1, 1] == 0)


def test_batch_across_chunks_equals_loop():
    points, _, _ = helix()
    batch = points + np.random.default_rng(6).normal(0, 2e-5, (2 * _CHUNK + 5,) + points.shape)
    f = frames_from_bspline(batch)
    for j in (0, _CHUNK - 1, _CHUNK, 2 * _CHUNK + 4):
        g = frames_from_bspline(batch[j])
        np.testing.assert_allclose(f.curvature[j], g.curvature, rtol=1e-12)
        np.testing.assert_allclose(f.torsion[j], g.torsion, rtol=1e-12)
        np.testing.assert_allclose(f.normal[j], g.normal, atol=1e-12)
        np.testing.assert_allclose(f.s[j], g.s, rtol=1e-15)


@pytest.mark.parametrize("n", [7, 10, 11, 20])
def test_few_points(n):
    # K = max(n - 4, 6) basis functions: one quintic for the whole arc for n < 11 (measured
    # 2.5 % at n = 7, 0.9 % at n = 10), 0.35 % at n = 11, 0.02 % at n = 20
    f = frames_from_bspline(arc(np.linspace(0, 2, n)))
    np.testing.assert_allclose(f.curvature, 10.0, rtol=0.03 if n < 11 else 0.005)


def test_too_few_points():
    points, _, _ = helix(n=6)
    with pytest.raises(ValueError, match="at least 7 points, got 6"):
        frames_from_bspline(points)
