"""Self-weight moments (Eq. (4)) and the tip-wrench system (Eq. (5))."""

import numpy as np
import pytest

from rodload import kirchhoff_system, paper_system, selfweight_moments, solve_wrench

RNG = np.random.default_rng(0)


def curve(n=40):
    s = np.linspace(0, 0.26, n)
    return np.stack([0.2 * np.sin(s / 0.2), 0.05 * (1 - np.cos(s / 0.1)), 0.02 * s / 0.26], -1)


def test_selfweight_matches_direct_integral():
    p = curve()
    s = np.linspace(0, 1, len(p))
    q = np.array([0.1, -0.3, -2.0])
    w = selfweight_moments(p, s, q)
    for i in range(len(p) - 1):
        direct = np.cross(np.trapezoid(p[i:] - p[i], s[i:], axis=0), q)
        np.testing.assert_allclose(w[i], direct, rtol=1e-12, atol=1e-15)
    np.testing.assert_array_equal(w[-1], 0.0)


def test_selfweight_straight_horizontal_rod():
    # a horizontal rod of length L: |w(0)| = q L^2 / 2 exactly (trapezoid is exact on lines)
    p = np.stack([np.linspace(0, 2, 11), np.zeros(11), np.zeros(11)], -1)
    w = selfweight_moments(p, p[:, 0], [0, 0, -3.0])
    np.testing.assert_allclose(w[0], [0, 3.0 * 2**2 / 2, 0], rtol=1e-12)


def exact_moments(p, f, m, w):
    """m(s_i) = m(l) + d(s_i, l) x f(l) + w(s_i), paper Eq. (4)."""
    return m + np.cross(p[-1] - p, f) + w


def test_paper_system_recovers_wrench():
    p = curve()
    f, m = np.array([0.3, -0.2, 0.5]), np.array([0.01, 0.03, -0.02])
    w = selfweight_moments(p, np.linspace(0, 0.26, len(p)), [0, 0, -0.015])
    A, y = paper_system(p, p[-1], exact_moments(p, f, m, w), w)
    assert A.shape == (3 * len(p), 6) and y.shape == (3 * len(p),)
    sol = solve_wrench(A, y, 0.26)
    np.testing.assert_allclose(sol.wrench, np.r_[f, m], rtol=1e-10, atol=1e-13)
    assert sol.residual < 1e-14


def test_kirchhoff_system_recovers_wrench_with_twist():
    # The projected balance needs only the moment's part normal to t, which is EI kappa b.
    p = curve()
    t = np.gradient(p, axis=0)
    t /= np.linalg.norm(t, axis=1)[:, None]
    f, m = np.array([0.3, -0.2, 0.5]), np.array([0.01, 0.03, -0.02])
    w = selfweight_moments(p, np.linspace(0, 0.26, len(p)), [0, 0, -0.015])
    mom = exact_moments(p, f, m, w)
    twist = np.einsum("ij,ij->i", mom, t)
    assert np.ptp(twist) > 1e-3  # the twist is not constant on this made-up curve: no matter
    perp = mom - twist[:, None] * t
    bending = np.linalg.norm(perp, axis=1)
    b = perp / bending[:, None]
    n = np.cross(b, t)
    A, y = kirchhoff_system(p, p[-1], n, b, bending, w)
    assert A.shape == (2 * len(p), 6)
    sol = solve_wrench(A, y, 0.26)
    np.testing.assert_allclose(sol.wrench, np.r_[f, m], rtol=1e-9, atol=1e-12)


def test_covariance_matches_scatter():
    p = curve()
    f, m = np.array([0.3, -0.2, 0.5]), np.array([0.01, 0.03, -0.02])
    w = np.zeros_like(p)
    A, y = paper_system(p, p[-1], exact_moments(p, f, m, w), w)
    noise = 1e-4 * RNG.standard_normal((4000, len(y)))
    sol = solve_wrench(A, y + noise, 0.26)
    spread = np.cov(sol.wrench.T)
    np.testing.assert_allclose(np.diagonal(sol.covariance, axis1=1, axis2=2).mean(0),
                               np.diag(spread), rtol=0.1)
    np.testing.assert_allclose(sol.residual.mean(), 1e-4 * np.sqrt((len(y) - 6) / len(y)),
                               rtol=0.02)


def test_rank_deficient_gives_nan():
    # all points on one line through the tip: d x f cannot see a force along the line
    p = np.stack([np.linspace(0, 1, 20), np.zeros(20), np.zeros(20)], -1)
    A, y = paper_system(p, p[-1], np.zeros((20, 3)), np.zeros((20, 3)))
    sol = solve_wrench(A, y, 1.0)
    assert sol.condition > 1e8
    assert np.all(np.isnan(sol.wrench))


def test_batched_solve_equals_loop():
    p = curve() + RNG.normal(0, 1e-3, (3, 40, 3))
    mom = RNG.normal(0, 0.01, (3, 40, 3))
    A, y = paper_system(p, p[:, -1], mom, np.zeros_like(mom))
    sol = solve_wrench(A, y, 0.26)
    for i in range(3):
        one = solve_wrench(A[i], y[i], 0.26)
        np.testing.assert_allclose(sol.wrench[i], one.wrench, rtol=1e-10)
        np.testing.assert_allclose(sol.covariance[i], one.covariance, rtol=1e-10)


@pytest.mark.parametrize("n", [10, 40])
def test_selfweight_is_linear_in_q(n):
    p = curve(n)
    s = np.linspace(0, 0.26, n)
    a = selfweight_moments(p, s, [1.0, 0, 0]) * 2 + selfweight_moments(p, s, [0, 0, 1.0]) * 3
    np.testing.assert_allclose(selfweight_moments(p, s, [2.0, 0, 3.0]), a, atol=1e-15)


@pytest.mark.parametrize("batch", [(), (5,)])
def test_solution_against_an_independent_least_squares(batch):
    # numpy's SVD-based lstsq, and its cond of A with the force columns over the length
    p = curve() + RNG.normal(0, 1e-3, batch + (40, 3))
    A, y = paper_system(p, p[..., -1, :], RNG.normal(0, 0.01, batch + (40, 3)),
                        np.zeros(batch + (40, 3)))
    sol = solve_wrench(A, y, 0.26)
    for i in np.ndindex(batch):
        x, res, _, _ = np.linalg.lstsq(A[i], y[i], rcond=None)
        np.testing.assert_allclose(sol.wrench[i], x, rtol=1e-10, atol=1e-14)
        np.testing.assert_allclose(sol.residual[i], np.sqrt(res[0] / len(y[i])), rtol=1e-10)
        scaled = A[i] / np.array([0.26] * 3 + [1.0] * 3)  # d x f in N m per N m
        np.testing.assert_allclose(sol.condition[i], np.linalg.cond(scaled), rtol=1e-10)
        sigma2 = res[0] / (len(y[i]) - 6)
        np.testing.assert_allclose(sol.covariance[i], sigma2 * np.linalg.inv(A[i].T @ A[i]),
                                   rtol=1e-8, atol=1e-14)
