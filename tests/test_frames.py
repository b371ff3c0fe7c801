"""Robust Frenet frames (paper Eqs. (12)-(14)) on exact geometry."""

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from rodload import DEFAULT_WINDOW, arc_length, frames_from_centerline


def arc(radius=0.1, angle=2.0, n=50):
    th = np.linspace(0, angle, n)
    return np.stack([radius * np.sin(th), radius * (1 - np.cos(th)), 0 * th], -1)


def helix(a=0.05, c=0.02, turns=4.0, n=50):
    w = np.linspace(0, turns, n)
    points = np.stack([a * np.cos(w), a * np.sin(w), c * w], -1)
    return points, a / (a * a + c * c), c / (a * a + c * c)


ROT = Rotation.from_euler("zyx", [0.3, -0.7, 1.1]).as_matrix()


@pytest.mark.parametrize("k", [2, 3, 5])
def test_arc_curvature_exact_torsion_zero(k):
    points = arc() @ ROT.T + [0.01, -0.02, 0.03]
    f = frames_from_centerline(points, k)
    u = f.used
    np.testing.assert_allclose(f.curvature[u], 10.0, rtol=1e-9)
    np.testing.assert_allclose(f.torsion[u], 0.0, atol=1e-9)
    th = np.linspace(0, 2.0, 50)[u]
    tangent = np.stack([np.cos(th), np.sin(th), 0 * th], -1) @ ROT.T
    np.testing.assert_allclose(f.tangent[u], tangent, atol=1e-9)
    np.testing.assert_allclose(np.abs(f.binormal[u] @ ROT[:, 2]), 1.0, atol=1e-12)


def test_ends_are_trimmed():
    f = frames_from_centerline(arc(), 3)
    np.testing.assert_array_equal(f.used, np.arange(3, 47))
    assert np.all(np.isnan(f.curvature[:3])) and np.all(np.isnan(f.curvature[47:]))
    assert np.all(np.isnan(f.tangent[:3])) and np.all(np.isfinite(f.tangent[3:47]))


def test_helix_curvature_and_torsion():
    points, kappa, tau = helix()
    f = frames_from_centerline(points @ ROT.T, DEFAULT_WINDOW)
    u = f.used
    # 50 points, 0.08 rad of helix phase a step: the bias corrections leave 1e-5 and 1e-3.
    np.testing.assert_allclose(f.curvature[u], kappa, rtol=1e-5)
    np.testing.assert_allclose(f.torsion[u], tau, rtol=1e-3)
    # without them the window's known bias shows (Taubin fit on the projected helix)
    raw = frames_from_centerline(points, DEFAULT_WINDOW, bias_correction=False)
    assert 5e-4 < np.max(np.abs(raw.curvature[u] / kappa - 1)) < 2e-3


def test_literal_frames_take_the_torsion_of_eq14():
    # bias_correction=False is the paper as written: tau_i = arcsin(b_{i-1} . n_i) / ds_i.
    points, kappa, tau = helix()
    f = frames_from_centerline(points, DEFAULT_WINDOW, bias_correction=False)
    u = f.used
    ds = np.linalg.norm(np.diff(points, axis=0), axis=1)
    eq14 = np.arcsin(np.einsum("ij,ij->i", f.binormal[u[:-1]], f.normal[u[1:]])) / ds[u[:-1]]
    np.testing.assert_allclose(f.torsion[u[1:]], eq14, rtol=1e-12)
    assert f.torsion[u[0]] == f.torsion[u[1]]
    # first order in the step: within 2 % of the helix's torsion, further than the exact rotation
    err_literal = np.max(np.abs(f.torsion[u] / tau - 1))
    err_exact = np.max(np.abs(frames_from_centerline(points, DEFAULT_WINDOW).torsion[u] / tau - 1))
    assert err_literal < 2e-2 and err_exact < err_literal


def test_helix_converges_with_sampling():
    errors = []
    for n in (50, 100, 200):
        points, kappa, tau = helix(n=n)
        f = frames_from_centerline(points, 3)
        errors.append(np.max(np.abs(f.torsion[f.used] / tau - 1)))
    assert errors[1] < errors[0] / 3 and errors[2] < errors[1] / 3


def test_helix_with_noise():
    points, kappa, tau = helix()
    rng = np.random.default_rng(7)
    noisy = points + rng.normal(0, 20e-6, (20,) + points.shape)
    f = frames_from_centerline(noisy, 3)
    u = f.used
    # 20 um noise on a 54 mm radius helix: curvature mean within 0.1 %, spread about 2 %;
    # torsion (a third derivative) mean within 3 %, spread about 35 %.
    assert abs(f.curvature[:, u].mean() / kappa - 1) < 1e-3
    assert f.curvature[:, u].std() / kappa < 0.03
    assert abs(f.torsion[:, u].mean() / tau - 1) < 0.03
    assert f.torsion[:, u].std() / tau < 0.5


def test_normal_continuous_through_inflection():
    s = np.linspace(0, 0.26, 60)
    points = np.stack([s, 0.02 * np.sin(2 * np.pi * s / 0.26), 0 * s], -1)
    f = frames_from_centerline(points, 3)
    u = f.used
    n = f.normal[u]
    assert np.all(np.einsum("ij,ij->i", n[1:], n[:-1]) > 0.99)
    assert f.curvature[u].min() < -5 and f.curvature[u].max() > 5  # sign changes, no flip
    np.testing.assert_allclose(np.abs(f.binormal[u, 2]), 1.0, atol=1e-9)


def test_mirror_flips_torsion_keeps_curvature():
    points, kappa, tau = helix()
    f = frames_from_centerline(points, 3)
    g = frames_from_centerline(points * [1, 1, -1], 3)
    u = f.used
    np.testing.assert_allclose(g.curvature[u], f.curvature[u], rtol=1e-9)
    np.testing.assert_allclose(g.torsion[u], -f.torsion[u], rtol=1e-9)


def test_scaling():
    points, kappa, tau = helix()
    f = frames_from_centerline(points, 3)
    g = frames_from_centerline(points * 2.5, 3)
    u = f.used
    np.testing.assert_allclose(g.curvature[u], f.curvature[u] / 2.5, rtol=1e-9)
    np.testing.assert_allclose(g.torsion[u], f.torsion[u] / 2.5, rtol=1e-9)
    np.testing.assert_allclose(g.s, f.s * 2.5, rtol=1e-12)


def test_batch_equals_loop():
    points, _, _ = helix()
    rng = np.random.default_rng(3)
    batch = points + rng.normal(0, 1e-4, (2, 3) + points.shape)
    f = frames_from_centerline(batch, 3)
    for i in range(2):
        for j in range(3):
            g = frames_from_centerline(batch[i, j], 3)
            for name in ("s", "tangent", "normal", "binormal", "curvature", "torsion"):
                np.testing.assert_allclose(getattr(f, name)[i, j], getattr(g, name), rtol=1e-12,
                                           atol=1e-12, err_msg=name)


def test_arc_length():
    np.testing.assert_allclose(arc_length([[0, 0, 0], [3, 4, 0], [3, 4, 1]]), [0, 5, 6])


def test_too_few_points():
    with pytest.raises(ValueError, match="at least 2k\\+2 = 8 points, got window 3 and 7"):
        frames_from_centerline(arc(n=7), 3)
    with pytest.raises(ValueError, match="window >= 1"):
        frames_from_centerline(arc(), 0)


def test_axes_match_the_svd_of_the_window():
    # Eq. (13) directly: the first two right singular vectors of each centred window (LAPACK),
    # against the power-iteration tangent and the closed-form normal (no bias correction).
    points, _, _ = helix()
    points = points + np.random.default_rng(5).normal(0, 1e-4, points.shape)
    k = 3
    f = frames_from_centerline(points, k, bias_correction=False)
    for i in f.used:
        window = points[i - k:i + k + 1]
        _, _, vt = np.linalg.svd(window - window.mean(axis=0))
        for axis, ours in ((vt[0], f.tangent[i]), (vt[1], f.normal[i])):
            assert np.linalg.norm(np.sign(axis @ ours) * axis - ours) < 1e-9, i
