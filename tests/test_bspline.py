"""The paper's B-spline baseline (Eqs. (6)-(10)): a penalised smoothing spline on a fixed basis,
lambda by generalised cross-validation or, with a known noise level, the unbiased risk estimate."""

import numpy as np
import pytest
from scipy.interpolate import BSpline
from scipy.optimize import minimize_scalar

from rodload import arc_length, frames_from_bspline, noise_level
from rodload._bspline import (
    _CHUNK,
    MAX_BASIS,
    PENALTY_ORDER,
    SPLINE_DEGREE,
    _dense_coefficients,
    _frames_chunk,
    _products,
    _smoother,
    _smoothing_fit,
)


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
    # twice the measured error (GCV picks lambda = 0 here: the least-squares spline)
    np.testing.assert_allclose(f.curvature, kappa, rtol=1.6e-4)  # measured 8.1e-5
    np.testing.assert_allclose(f.torsion, tau, rtol=1e-3)  # measured 5.0e-4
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
        np.testing.assert_allclose(f.curvature, 10.0, rtol=1.5e-3)  # measured 7.3e-4
        np.testing.assert_array_equal(f.torsion, 0.0)


def test_noise_level_estimate():
    points, _, _ = helix()
    rng = np.random.default_rng(11)
    sig = noise_level(points + rng.normal(0, 20e-6, (40,) + points.shape))
    assert abs(sig.mean() / 20e-6 - 1) < 0.1
    assert noise_level(points) < 1e-8


def test_helix_with_noise():
    points, kappa, tau = helix()
    rng = np.random.default_rng(5)
    f = frames_from_bspline(points + rng.normal(0, 20e-6, (10,) + points.shape))
    # interior points (the ends are the weakest): mean curvature within 0.1 %, torsion 3 %
    # (measured over seeds 0-7: at most 0.04 % and 1.5 %)
    assert abs(f.curvature[:, 5:-5].mean() / kappa - 1) < 0.001
    assert abs(f.torsion[:, 5:-5].mean() / tau - 1) < 0.03


def design(n):
    """Design matrix and penalty int |B^(m)|^2 du of the documented basis, built here."""
    u = np.linspace(0, 1, n)
    # interior knots at u_5 .. u_{n-6}, or MAX_BASIS - 6 equally spaced ones
    interior = u[5:n - 5] if n - 4 <= MAX_BASIS else np.linspace(0, 1, MAX_BASIS - 4)[1:-1]
    knots = np.r_[np.zeros(SPLINE_DEGREE + 1), interior, np.ones(SPLINE_DEGREE + 1)]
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


def criterion(points, lam, noise, B, P):
    """GCV or the unbiased risk estimate from the explicit hat matrix (no Demmler-Reinsch)."""
    n = len(points)
    H = B @ np.linalg.solve(B.T @ B + lam * P, B.T)
    rss = ((H @ points - points) ** 2).sum()
    trace = np.trace(H)
    return rss / (n - trace) ** 2 if noise is None else rss + 6 * noise**2 * trace


@pytest.mark.parametrize("sigma", [2e-6, 20e-6, 200e-6])
@pytest.mark.parametrize("given", [False, True])
def test_lambda_minimises_the_criterion(sigma, given):
    # lambda is the minimiser of GCV (noise not given) or of the unbiased risk estimate
    # RSS + 6 sigma^2 T (given): against a bounded scalar minimisation of the criterion
    # computed from the hat matrix itself
    points, _, _ = helix()
    noisy = points + np.random.default_rng(21).normal(0, sigma, (4,) + points.shape)
    noise = sigma if given else None
    _, lam = _smoothing_fit(noisy, noise=noise)
    _, B, P = design(50)
    for shape, lam_i in zip(noisy, lam, strict=True):
        assert 0 < lam_i < np.inf
        x = np.log(lam_i)
        ref = minimize_scalar(lambda y, q=shape: criterion(q, np.exp(y), noise, B, P),
                              bounds=(x - 2, x + 2), method="bounded",
                              options={"xatol": 1e-6})
        assert abs(ref.x - x) < 1e-3  # a flat minimum: ln lambda to ~sqrt(eps) by values
        assert criterion(shape, lam_i, noise, B, P) <= ref.fun * (1 + 1e-9)


def test_limits():
    points, _, _ = helix()
    noisy = points + np.random.default_rng(4).normal(0, 20e-6, points.shape)
    u, B, _ = design(50)
    # no noise: the unbiased risk estimate is RSS, least at lambda = 0: the least-squares spline
    least_squares = B @ np.linalg.lstsq(B, noisy, rcond=None)[0]
    (fit,), (lam,) = _smoothing_fit(noisy, noise=0.0)
    assert lam == 0.0
    np.testing.assert_allclose(fit, least_squares, rtol=0, atol=1e-12)
    # huge noise: lambda -> infinity, the penalty's null space: the least-squares polynomial
    # of degree PENALTY_ORDER - 1 in u (a quadratic)
    (fit,), (lam,) = _smoothing_fit(noisy, noise=0.1)
    assert lam == np.inf
    poly = np.polynomial.polynomial.polyfit(u, noisy, PENALTY_ORDER - 1)
    np.testing.assert_allclose(fit, np.polynomial.polynomial.polyval(u, poly).T, rtol=0,
                               atol=1e-12)
    # and the frames are those of that polynomial (a quadratic is planar: torsion 0)
    f = frames_from_bspline(noisy, noise=0.1)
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
    # One batch with lambda finite, infinite and 0 (an exact cubic), and an exactly straight
    # line (NaN frames; its lambda is rounding: GCV is flat on it). A batch is one matrix
    # product whose BLAS kernel (and rounding) depends on the batch size; where the spline is
    # not smoothed (lambda = 0) the derivatives amplify that rounding, so exact shapes agree
    # to 1e-10 of the largest value (measured 1e-11 for the torsion of the cubic), smoothed
    # ones to 1e-12 (measured 3e-14).
    points, _, _ = helix()
    u = np.linspace(0, 1, 50)
    cubic = 0.2 * np.stack([u, 0.3 * u**2, 0.1 * u**3], -1)
    quadratic = 0.2 * np.stack([u, 0.3 * u**2, 0.1 * u], -1)  # in the penalty's null space
    zigzag = 1e-6 * (-1.0) ** np.arange(50)[:, None]  # GCV: the quadratic
    line = np.stack([0.2 * u, 0 * u, 0 * u], -1)
    batch = np.stack([points + np.random.default_rng(9).normal(0, 2e-5, points.shape),
                      quadratic + zigzag, cubic, line]).reshape(2, 2, 50, 3)
    lam = _smoothing_fit(batch)[1]
    assert 0 < lam[0] < np.inf and lam[1] == np.inf and lam[2] == 0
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


@pytest.mark.parametrize(("n", "rtol"), [(7, 0.02), (10, 0.02), (11, 0.007), (20, 5e-4)])
def test_few_points(n, rtol):
    # K = max(n - 4, 6) basis functions: one quintic for the whole arc for n < 11; twice the
    # measured error: 0.97 % at n = 7, 0.92 % at n = 10, 0.35 % at n = 11, 0.022 % at n = 20
    f = frames_from_bspline(arc(np.linspace(0, 2, n)))
    np.testing.assert_allclose(f.curvature, 10.0, rtol=rtol)


def test_too_few_points():
    points, _, _ = helix(n=6)
    with pytest.raises(ValueError, match="at least 7 points, got 6"):
        frames_from_bspline(points)


def test_bad_noise_and_shape():
    points, _, _ = helix()
    with pytest.raises(ValueError, match=r"noise: expected a finite number >= 0 or None, got -1"):
        frames_from_bspline(points, noise=-1.0)
    with pytest.raises(ValueError, match=r"expected points of shape \(\.\.\., n, 3\), got shape "
                                         r"\(50, 2\)"):
        frames_from_bspline(points[:, :2])


def test_sparse_path_equals_dense():
    # above MAX_BASIS + 4 points the design is sparse; on the same basis the dense
    # construction gives the same lambda and fit (measured: 4e-7, GCV is flat; 1.2e-11 m)
    # and the same frames inside (measured: curvature 1.4e-7, torsion 9e-6 of its largest
    # value). At the ends the third derivative -> 0 (the natural boundary conditions of the
    # penalty), so the torsion there is a ratio of rounding-level numbers: not compared.
    n = MAX_BASIS + 100
    points, _, _ = helix(n)
    noisy = points + np.random.default_rng(12).normal(0, 20e-6, (2,) + points.shape)
    f = frames_from_bspline(noisy)
    fit, lam = _smoothing_fit(noisy)
    sm = _smoother(n)
    w, lam_dense = _dense_coefficients(_products(sm.zmap, noisy), None, sm)
    np.testing.assert_allclose(lam, lam_dense, rtol=1e-6)
    np.testing.assert_allclose(fit, _products(sm.fit, w), rtol=0, atol=3e-11)
    s, t, nrm, b, kappa, tau = _frames_chunk(noisy, None, sm)
    inner = slice(10, -10)
    np.testing.assert_allclose(f.curvature[:, inner], kappa[:, inner], rtol=3e-7)
    np.testing.assert_allclose(f.torsion[:, inner], tau[:, inner], rtol=0,
                               atol=2e-5 * np.abs(tau).max())
    np.testing.assert_allclose(f.normal[:, inner], nrm[:, inner], atol=1e-6)
    np.testing.assert_allclose(f.s, s, rtol=1e-14)
    # a batch equals a loop of single calls to the rounding the derivatives amplify (measured
    # 5e-10 curvature, 3e-7 of the largest torsion, at the ends)
    for i in range(2):
        g = frames_from_bspline(noisy[i])
        np.testing.assert_allclose(f.curvature[i], g.curvature, rtol=1e-9)
        np.testing.assert_allclose(f.torsion[i], g.torsion, rtol=0,
                                   atol=7e-7 * np.abs(g.torsion).max())
        np.testing.assert_allclose(f.normal[i], g.normal, atol=1e-9)


@pytest.mark.parametrize(("n", "rtol_kappa", "rtol_tau"),
                         [(2_000, 2e-8, 6e-6), (100_000, 2e-8, 1.5e-4)])
def test_long_shapes(n, rtol_kappa, rtol_tau):
    # linear in n (sparse design, MAX_BASIS B-splines; timed by `rodload bench`): the exact
    # helix to twice the measured error (curvature 6e-9 and 9e-9, torsion 2.8e-6 and 6.5e-5),
    # and with 1 um noise (half the point spacing) the median error within twice the measured
    # 0.048 % (curvature) and 7.0 % (torsion, a third derivative)
    points, kappa, tau = helix(n)
    f = frames_from_bspline(points)
    np.testing.assert_allclose(f.curvature, kappa, rtol=rtol_kappa)
    np.testing.assert_allclose(f.torsion, tau, rtol=rtol_tau)
    if n == 100_000:
        noisy = points + np.random.default_rng(13).normal(0, 1e-6, points.shape)
        g = frames_from_bspline(noisy)
        assert np.median(np.abs(g.curvature / kappa - 1)) < 1e-3
        assert np.median(np.abs(g.torsion / tau - 1)) < 0.14
