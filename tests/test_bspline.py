"""The paper's B-spline baseline (Eqs. (6)-(10))."""

import numpy as np
import pytest

from rodload import frames_from_bspline, noise_level


def helix(n=50):
    a, c = 0.05, 0.02
    w = np.linspace(0, 4, n)
    points = np.stack([a * np.cos(w), a * np.sin(w), c * w], -1)
    return points, a / (a * a + c * c), c / (a * a + c * c)


def test_helix_noise_free():
    points, kappa, tau = helix()
    f = frames_from_bspline(points)
    np.testing.assert_allclose(f.curvature, kappa, rtol=2e-4)
    np.testing.assert_allclose(f.torsion, tau, rtol=2e-3)
    np.testing.assert_array_equal(f.used, np.arange(50))
    np.testing.assert_allclose(np.cross(f.tangent, f.normal), f.binormal, atol=1e-12)


def test_arc_torsion_zero():
    th = np.linspace(0, 2, 50)
    points = np.stack([0.1 * np.sin(th), 0.1 * (1 - np.cos(th)), 0 * th], -1)
    f = frames_from_bspline(points)
    np.testing.assert_allclose(f.curvature, 10.0, rtol=1e-4)
    np.testing.assert_allclose(f.torsion, 0.0, atol=1e-6)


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
    # interior points (the spline's ends are free): mean curvature within 1 %, torsion 15 %
    assert abs(f.curvature[:, 5:-5].mean() / kappa - 1) < 0.01
    assert abs(f.torsion[:, 5:-5].mean() / tau - 1) < 0.15


def test_batch_equals_loop():
    points, _, _ = helix()
    rng = np.random.default_rng(2)
    batch = points + rng.normal(0, 2e-5, (3,) + points.shape)
    f = frames_from_bspline(batch)
    for i in range(3):
        g = frames_from_bspline(batch[i])
        np.testing.assert_allclose(f.curvature[i], g.curvature, rtol=1e-12)
        np.testing.assert_allclose(f.binormal[i], g.binormal, atol=1e-12)


def test_too_few_points():
    points, _, _ = helix(n=6)
    with pytest.raises(ValueError, match="at least 7 points, got 6"):
        frames_from_bspline(points)
