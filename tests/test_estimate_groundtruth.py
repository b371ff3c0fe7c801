"""The tip-wrench estimator against exact answers and both simulator solvers.

Truth sources: (1) a Kirchhoff rod integrated here from the clamp with a chosen base wrench
(solve_ivp, rtol 1e-11): the tip wrench is read off the end, no root finding, independent of
`sim`; (2) `sim.solve_rod` with both solvers ("kirchhoff" shooting and "exudyn" beams).
Rod: the paper's simulated rod (L 260 mm, r 0.5 mm, E 81 GPa, G 32 GPa, rho 2000), 50 points.
"""

import dataclasses
from pathlib import Path

import numpy as np
import pytest
from scipy.integrate import solve_ivp
from scipy.spatial.transform import Rotation

from rodload import (
    Rod,
    SingularEstimate,
    TipWrench,
    estimate_tip_wrench,
    estimate_tip_wrenches,
    load_rod,
)

ROD = load_rod(Path(__file__).parents[1] / "scenarios" / "rods" / "paper_sim.toml")
G = np.array([0.0, 0.0, -9.81])


def skew(u):
    return np.array([[0, -u[2], u[1]], [u[2], 0, -u[0]], [-u[1], u[0], 0]])


def integrate_rod(base_force, base_moment, gravity=G, n=50, rod=ROD, states=False):
    """Kirchhoff rod clamped at 0 along +x: positions at n equal s, and the tip wrench.

    States p, R (columns d1 = t, d2, d3), F(s) (force of the distal loads), m(s) (moment of
    the distal loads about p(s)): p' = t, R' = [u]x R with u = R C^-1 R^T m,
    F' = -rho A g, m' = -t x F.
    """
    q = rod.mass_per_length * np.asarray(gravity, float)
    cinv = np.array([1 / rod.torsional_stiffness, 1 / rod.bending_stiffness,
                     1 / rod.bending_stiffness])

    def rhs(_, y):
        R = y[3:12].reshape(3, 3)
        u = R @ (cinv * (R.T @ y[15:18]))
        return np.concatenate([R[:, 0], (skew(u) @ R).ravel(), -q, -np.cross(R[:, 0], y[12:15])])

    y0 = np.concatenate([np.zeros(3), np.eye(3).ravel(), base_force, base_moment])
    s = np.linspace(0, rod.length, n)
    y = solve_ivp(rhs, (0, rod.length), y0, t_eval=s, rtol=1e-11, atol=1e-13,
                  method="DOP853").y.T
    if states:
        return y
    return y[:, :3], y[-1, 12:15], y[-1, 15:18]


def errors(result, force, moment):
    return (np.linalg.norm(result.force - force) / np.linalg.norm(force),
            np.linalg.norm(result.moment - moment) / np.linalg.norm(moment))


BASE_CASES = [((0.1, 0.2, -0.15), (0.02, 0.05, 0.04)), ((-0.2, 0.1, 0.25), (0.03, -0.04, 0.02))]


@pytest.fixture(scope="module")
def integrated():
    return [integrate_rod(np.array(f), np.array(m)) for f, m in BASE_CASES]


def test_own_truth_kirchhoff_noise_free(integrated):
    for points, force, moment in integrated:
        result = estimate_tip_wrench(points, ROD, G)
        assert result and isinstance(result, TipWrench) and result.method == "kirchhoff"
        ef, em = errors(result, force, moment)
        assert ef < 0.005 and em < 0.005, (ef, em)
        assert result.covariance.shape == (6, 6) and result.condition < 1e3
        assert len(result.used) == 50 - 2 * result.window
        assert result.moments.shape == (len(result.used), 3)


@pytest.mark.parametrize("method", ["kirchhoff", "paper"])
def test_internal_bending_moments(method):
    # result.moments' part normal to the tangent is the internal bending moment of the distal
    # part about p(s) (docs/conventions.md): compare with the integrated m(s) - (m.t) t.
    # The paper's literal frames keep the window's smoothing bias (measured 0.27 %).
    y = integrate_rod(np.array(BASE_CASES[0][0]), np.array(BASE_CASES[0][1]), states=True)
    for frames, tolerance in (("corrected", 2e-3), ("literal", 4e-3)):
        result = estimate_tip_wrench(y[:, :3], ROD, G, method=method, frames=frames)
        assert result.frames == frames
        t = y[result.used, 3:12].reshape(-1, 3, 3)[:, :, 0]
        m = y[result.used, 15:18]
        bending = m - np.einsum("ij,ij->i", m, t)[:, None] * t
        est = result.moments - np.einsum("ij,ij->i", result.moments, t)[:, None] * t
        err = np.linalg.norm(est - bending, axis=1) / np.linalg.norm(bending, axis=1)
        assert err.max() < tolerance, (frames, err.max())


def test_methods_default_frames_and_bad_frames():
    points = integrate_rod(np.array(BASE_CASES[0][0]), np.array(BASE_CASES[0][1]))[0]
    assert estimate_tip_wrench(points, ROD, G, method="paper").frames == "literal"
    assert estimate_tip_wrench(points, ROD, G).frames == "corrected"
    assert estimate_tip_wrench(points, ROD, G, method="bspline").frames is None
    with pytest.raises(ValueError, match="frames: expected one of \\['literal', 'corrected'\\]"):
        estimate_tip_wrench(points, ROD, G, frames="smooth")
    with pytest.raises(ValueError, match="frames: expected None for the bspline method"):
        estimate_tip_wrench(points, ROD, G, method="bspline", frames="literal")


def test_rigid_motion_rotates_the_wrench(integrated):
    points, _, _ = integrated[0]
    base = estimate_tip_wrench(points, ROD, G)
    R = Rotation.from_euler("xyz", [0.4, -1.2, 2.0]).as_matrix()
    moved = estimate_tip_wrench(points @ R.T + [0.3, -0.1, 0.7], ROD, R @ G,
                                clamp_position=[0.3, -0.1, 0.7], clamp_direction=R[:, 0])
    np.testing.assert_allclose(moved.force, R @ base.force, rtol=1e-7, atol=1e-9)
    np.testing.assert_allclose(moved.moment, R @ base.moment, rtol=1e-7, atol=1e-10)
    np.testing.assert_allclose(moved.curvature, base.curvature, rtol=1e-8)


@pytest.mark.parametrize("method", ["kirchhoff", "paper", "bspline"])
def test_mirror(integrated, method):
    # A reflection M maps forces to M f and moments (axial vectors) to det(M) M m = -M m.
    points, _, _ = integrated[1]
    M = np.diag([1.0, -1.0, 1.0])
    base = estimate_tip_wrench(points, ROD, G, method=method)
    mirrored = estimate_tip_wrench(points @ M, ROD, M @ G, method=method)
    np.testing.assert_allclose(mirrored.force, M @ base.force, rtol=1e-6, atol=1e-9)
    np.testing.assert_allclose(mirrored.moment, -M @ base.moment, rtol=1e-6, atol=1e-10)


def test_scaling_without_gravity(integrated):
    # points scaled by c, same EI (a rod c times as long): curvature / c, so f -> f / c^2 and
    # m -> m / c
    points, _, _ = integrated[0]
    base = estimate_tip_wrench(points, ROD, (0, 0, 0))
    big = estimate_tip_wrench(points * 2.0, dataclasses.replace(ROD, length=2 * ROD.length),
                              (0, 0, 0))
    np.testing.assert_allclose(big.force, base.force / 4, rtol=1e-9)
    np.testing.assert_allclose(big.moment, base.moment / 2, rtol=1e-9)


@pytest.mark.parametrize("method", ["kirchhoff", "paper", "bspline"])
def test_batch_equals_loop(integrated, method):
    rng = np.random.default_rng(4)
    batch = np.stack([p for p, _, _ in integrated])
    batch = batch + rng.normal(0, 20e-6, batch.shape)
    many = estimate_tip_wrenches(batch, ROD, G, method=method)
    for shape, result in zip(batch, many, strict=True):
        one = estimate_tip_wrench(shape, ROD, G, method=method)
        np.testing.assert_allclose(result.force, one.force, rtol=1e-10, atol=1e-13)
        np.testing.assert_allclose(result.moment, one.moment, rtol=1e-10, atol=1e-13)
        assert result.residual == pytest.approx(one.residual, rel=1e-9)


def test_batch_across_chunks_equals_loop(integrated):
    # A batch longer than one vectorised pass (CHUNK shapes) gives the single-call results.
    from rodload._estimate import CHUNK

    rng = np.random.default_rng(6)
    points = integrated[0][0]
    batch = points + rng.normal(0, 20e-6, (CHUNK + 3,) + points.shape)
    many = estimate_tip_wrenches(batch, ROD, G)
    assert len(many) == CHUNK + 3
    for j in (0, CHUNK - 1, CHUNK, CHUNK + 2):
        one = estimate_tip_wrench(batch[j], ROD, G)
        np.testing.assert_allclose(many[j].force, one.force, rtol=1e-10, atol=1e-13)
        np.testing.assert_allclose(many[j].moment, one.moment, rtol=1e-10, atol=1e-13)
        np.testing.assert_allclose(many[j].curvature, one.curvature, rtol=1e-10)


def test_straight_rod_is_singular():
    x = np.linspace(0, ROD.length, 50)
    points = np.stack([x, 0.0001 * (x / ROD.length) ** 2, 0 * x], -1)  # 0.04 % deflection
    result = estimate_tip_wrench(points, ROD, G)
    assert not result and isinstance(result, SingularEstimate)
    assert result.deflection_ratio == pytest.approx(0.0001 / ROD.length * 0.25, rel=0.05)
    assert "straight rod" in result.reason and "0.2 %" in result.reason
    # with the threshold off, the same shape is caught by the system's rank
    relaxed = estimate_tip_wrench(points, ROD, G, min_deflection=0.0)
    assert not relaxed and "rank-deficient system: condition number" in relaxed.reason


@pytest.mark.parametrize("method", ["kirchhoff", "paper", "bspline"])
def test_exactly_straight_rod_is_singular_without_warnings(method):
    # p' x p'' = 0 everywhere: frames undefined; no estimate and no RuntimeWarning (the suite
    # turns warnings into errors)
    x = np.linspace(0, ROD.length, 50)
    points = np.stack([x, 0 * x, 0 * x], -1)
    result = estimate_tip_wrench(points, ROD, (0, 0, 0), method=method)
    assert not result and result.deflection_ratio == 0.0


BAD = [
    (lambda p: np.where(np.arange(150).reshape(50, 3) == 7, np.nan, p), {},
     "expected finite values, got non-finite values"),
    (lambda p: p[:10], {"window": 4}, "too few points for the window: k = 4 needs at least"),
    (lambda p: p[:8], {"window": 4}, "wider than the rod's 8 points"),
    (lambda p: np.insert(p, 5, p[5], axis=0), {}, "repeated points at indices 5 and 6"),
    (lambda p: p[[0, 1, 2, 4, 3, *range(5, 50)]], {}, "points out of order"),
    (lambda p: p.T, {}, "expected an array of shape \\(n_points, 3\\), got shape \\(3, 50\\)"),
    (lambda p: p, {"method": "magic"}, "method: expected one of"),
    (lambda p: p, {"window": 0}, "window: expected a whole number >= 1, got 0"),
    (lambda p: p, {"method": "bspline", "window": 3}, "the bspline method has no window"),
    (lambda p: p, {"gravity": (0, 9.81)}, "gravity: expected 3 finite numbers"),
]


@pytest.mark.parametrize(("edit", "kwargs", "message"), BAD)
def test_bad_input(integrated, edit, kwargs, message):
    points = integrated[0][0]
    kwargs = dict(kwargs)
    gravity = kwargs.pop("gravity", G)
    with pytest.raises(ValueError, match=message):
        estimate_tip_wrench(edit(points), ROD, gravity, **kwargs)


def test_rod_must_be_a_rod(integrated):
    with pytest.raises(ValueError, match="rod: expected a rodload.Rod, got dict"):
        estimate_tip_wrench(integrated[0][0], {"length": 0.26}, G)


def test_batch_shape_checked():
    with pytest.raises(ValueError, match="expected shape \\(n_shapes, n_points, 3\\)"):
        estimate_tip_wrenches(np.zeros((50, 3)), ROD, G)


# ---- ground truth from the simulator (both solvers) -------------------------------------

# 3D tip wrenches within the paper's ranges (forces up to 2.6 N, moments up to 0.13 N m),
# every rod clearly bent (tip 0.1 to 0.2 m off the undeformed axis), with self-weight.
LOADS_3D = [((0.2, 0.4, -0.3), (0.03, 0.04, 0.05)), ((0.0, -0.5, 0.4), (0.05, 0.03, -0.04)),
            ((-0.3, 0.3, 0.5), (0.02, -0.05, 0.03)), ((0.3, 0.6, 0.2), (-0.04, 0.02, 0.06)),
            ((0.1, -0.3, -0.6), (0.06, -0.04, 0.0))]
# Planar: force and moment keep the rod in the x-y or x-z plane (no gravity out of plane).
LOADS_PLANAR = [((0.0, 0.5, 0.0), (0.0, 0.0, 0.05)), ((0.0, 0.0, -0.6), (0.0, -0.04, 0.0)),
                ((0.1, 0.4, 0.0), (0.0, 0.0, -0.03)), ((-0.1, 0.6, 0.0), (0.0, 0.0, 0.02)),
                ((0.0, 0.0, 0.4), (0.0, -0.06, 0.0)), ((0.2, 0.0, -0.5), (0.0, 0.03, 0.0))]
# The paper method's errors are heavy-tailed (noisy torsion): 20 seeds do not give a stable
# mean (its planar moment error: 2.35 % at 20 seeds, 1.40 % at 100, 1.71 % at 300).
SEEDS = 300
NOISE = 20e-6  # [m] per coordinate


@pytest.fixture(scope="module", params=["kirchhoff", "exudyn"])
def simulated(request):
    sim = pytest.importorskip("sim")
    out = {}
    for label, loads, gravity in (("3d", LOADS_3D, G), ("planar", LOADS_PLANAR, np.zeros(3))):
        out[label] = [(sim.solve_rod(ROD, f, m, gravity, solver=request.param).sample(50)
                       .positions, np.array(f), np.array(m)) for f, m in loads]
    return out


def mean_errors(cases, method, gravity, noise=0.0, seeds=1):
    rng = np.random.default_rng(2024)
    ef, em = [], []
    for points, force, moment in cases:
        batch = points + rng.normal(0, noise, (seeds,) + points.shape) if noise else points[None]
        for result in estimate_tip_wrenches(batch, ROD, gravity, method=method):
            e = errors(result, force, moment)
            ef.append(e[0])
            em.append(e[1])
    return np.mean(ef), np.mean(em)


def test_sim_3d_kirchhoff_noise_free(simulated):
    ef, em = mean_errors(simulated["3d"], "kirchhoff", G)
    assert ef < 0.005 and em < 0.005, (ef, em)


def test_sim_3d_kirchhoff_with_noise(simulated):
    ef, em = mean_errors(simulated["3d"], "kirchhoff", G, NOISE, SEEDS)
    assert ef < 0.02 and em < 0.02, (ef, em)


def test_sim_planar_paper_noise_free(simulated):
    ef, em = mean_errors(simulated["planar"], "paper", np.zeros(3))
    assert ef < 0.005 and em < 0.005, (ef, em)


def test_sim_planar_paper_with_noise(simulated):
    ef, em = mean_errors(simulated["planar"], "paper", np.zeros(3), NOISE, SEEDS)
    assert ef < 0.02 and em < 0.02, (ef, em)


def test_sim_planar_kirchhoff_with_noise(simulated):
    ef, em = mean_errors(simulated["planar"], "kirchhoff", np.zeros(3), NOISE, SEEDS)
    assert ef < 0.02 and em < 0.02, (ef, em)


def test_sim_3d_paper_shows_the_known_limit(simulated):
    # Eq. (11) takes GJ times the Frenet torsion as the twisting moment: wrong in 3D
    # (docs/references.md, "The limit of Eq. (11) in 3D"). Measured: about 20 % force error on
    # this set.
    ef, em = mean_errors(simulated["3d"], "paper", G)
    kf, km = mean_errors(simulated["3d"], "kirchhoff", G)
    assert ef > 0.05 and em > 0.05 and ef > 20 * kf, (ef, em, kf)


def test_rod_other_than_paper():
    # same estimator on a steel cantilever-like rod, own truth: the units carry through
    rod = Rod(length=0.15, radius=0.0005, young_modulus=200e9, shear_modulus=77e9,
              density=7850.0)
    points, force, moment = integrate_rod(np.array([0.05, 0.4, 0.3]), np.array([0, 0.02, 0.01]),
                                          rod=rod)
    ef, em = errors(estimate_tip_wrench(points, rod, G), force, moment)
    assert ef < 0.005 and em < 0.005, (ef, em)
