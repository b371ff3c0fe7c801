"""The forward Kirchhoff model and its shooting against exact solutions (docs/references.md)."""

import math

import numpy as np
import pytest

from rodload import DidNotConverge, Rod
from rodload._kirchhoff_model import kirchhoff_shape, perpendicular_axes
from rodload._kirchhoff_shooting import MAX_LOAD, kirchhoff_shape_from_tip_wrench

ROD = Rod(length=0.26, radius=0.0005, young_modulus=81e9, shear_modulus=32e9, density=2000.0)
EI = ROD.bending_stiffness
L = ROD.length
NO_GRAVITY = (0.0, 0.0, 0.0)


def _tip_geometry(shape):
    """(tip drop / L, (L - x_tip) / L, tip angle [deg]) of a shape bending down in x-z."""
    tip = shape.tip_position
    d = shape.tangents(L)[0]
    return -tip[2] / L, (L - tip[0]) / L, math.degrees(math.atan2(-d[2], d[0]))


# Bisshopp & Drucker (1945), docs/references.md: alpha = P L^2 / EI -> drop/L, (L-x)/L, angle.
BISSHOPP_DRUCKER = [(0.5, 0.16214, 0.01592, 14.011), (1, 0.30172, 0.05643, 26.434),
                    (2, 0.49346, 0.16064, 44.791), (3, 0.60325, 0.25442, 56.495),
                    (5, 0.71379, 0.38763, 69.635), (10, 0.81061, 0.55500, 81.949)]


@pytest.mark.parametrize(("alpha", "drop", "shortening", "angle"), BISSHOPP_DRUCKER)
def test_bisshopp_drucker_table(alpha, drop, shortening, angle):
    shape = kirchhoff_shape_from_tip_wrench(ROD, (0, 0, -alpha * EI / L**2), (0, 0, 0),
                                            NO_GRAVITY)
    got = _tip_geometry(shape)
    # the table's digits: half a unit of its last place
    assert got[0] == pytest.approx(drop, abs=0.5e-5)
    assert got[1] == pytest.approx(shortening, abs=0.5e-5)
    assert got[2] == pytest.approx(angle, abs=0.5e-3)


SELF_WEIGHT = [(1, 0.12347, 0.00875, 9.460), (2, 0.23851, 0.03311, 18.426),
               (5, 0.49591, 0.15334, 39.935), (10, 0.70020, 0.34365, 60.312)]


@pytest.mark.parametrize(("beta", "drop", "shortening", "angle"), SELF_WEIGHT)
def test_self_weight_table(beta, drop, shortening, angle):
    g = beta * EI / (ROD.mass_per_length * L**3)  # beta = q L^3 / EI
    shape = kirchhoff_shape_from_tip_wrench(ROD, (0, 0, 0), (0, 0, 0), (0, 0, -g))
    got = _tip_geometry(shape)
    assert got[0] == pytest.approx(drop, abs=0.5e-5)
    assert got[1] == pytest.approx(shortening, abs=0.5e-5)
    assert got[2] == pytest.approx(angle, abs=0.5e-3)


def test_combined_tip_force_and_self_weight():
    g = EI / (ROD.mass_per_length * L**3)
    shape = kirchhoff_shape_from_tip_wrench(ROD, (0, 0, -EI / L**2), (0, 0, 0), (0, 0, -g))
    assert shape.tip_position[0] / L == pytest.approx(0.90484, abs=0.5e-5)
    assert -shape.tip_position[2] / L == pytest.approx(0.39038, abs=0.5e-5)


@pytest.mark.parametrize("phi", [0.3, math.pi / 2, 2 * math.pi, 20.0])
def test_pure_moment_is_a_circular_arc(phi):
    moment = phi * EI / L
    shape = kirchhoff_shape(ROD, (0, 0, 0), (0, moment, 0), NO_GRAVITY)
    s = np.linspace(0, L, 41)
    kappa = moment / EI
    exact = np.column_stack([np.sin(kappa * s), np.zeros_like(s), -(1 - np.cos(kappa * s))])
    assert np.abs(shape.positions(s) - exact / kappa).max() < 1e-9 * L
    if phi == math.pi / 2:
        assert shape.tip_position[[0, 2]] / L == pytest.approx([0.63662, -0.63662], abs=0.5e-5)
    np.testing.assert_allclose(shape.tip_moment, (0, moment, 0), atol=1e-12 * moment)


def test_small_deflection_limits():
    p = 1e-5 * EI / L**2  # alpha = 1e-5: the nonlinear terms are 1e-10 relative
    shape = kirchhoff_shape_from_tip_wrench(ROD, (0, 0, -p), (0, 0, 0), NO_GRAVITY)
    assert -shape.tip_position[2] == pytest.approx(p * L**3 / (3 * EI), rel=1e-6)
    g = 1e-5 * EI / (ROD.mass_per_length * L**4)
    shape = kirchhoff_shape_from_tip_wrench(ROD, (0, 0, 0), (0, 0, 0), (0, 0, -g))
    q = ROD.mass_per_length * g
    assert -shape.tip_position[2] == pytest.approx(q * L**4 / (8 * EI), rel=1e-6)


def test_kirchhoff_helix():
    # docs/references.md: EI = 1, GJ = 1/1.3, kappa = 2, tau = Omega = 1 -> F = -0.51602 N,
    # M = 2.13286 N m on the helix axis, radius kappa / w^2 = 0.4 (a rod of r = 0.01 m with
    # E = 1 / I, within the physical range; its self-weight is not used: gravity 0)
    r = 0.01
    second = math.pi * r**4 / 4
    rod = Rod(length=3.0, radius=r, young_modulus=1 / second,
              shear_modulus=1 / (1.3 * 2 * second), density=10.0)
    kappa, tau, omega = 2.0, 1.0, 1.0
    w = math.hypot(kappa, tau)
    ei, gj = rod.bending_stiffness, rod.torsional_stiffness
    force = w * (gj * omega - ei * tau)
    moment = (ei * kappa**2 + gj * omega * tau) / w
    assert force == pytest.approx(-0.51602, abs=0.5e-5)
    assert moment == pytest.approx(2.13286, abs=0.5e-5)
    radius, pitch = kappa / w**2, tau / w**2
    # helix about the z axis through the origin, starting at (radius, 0, 0)
    d0 = np.array([0.0, kappa / w, tau / w])
    m0 = np.array([0.0, radius * force, moment])  # M e + (axis - p(0)) x F e
    shape = kirchhoff_shape(rod, (0, 0, force), m0, NO_GRAVITY,
                            clamp_position=(radius, 0, 0), clamp_direction=d0, frames=True)
    s = np.linspace(0, rod.length, 61)
    exact = np.column_stack([radius * np.cos(w * s), radius * np.sin(w * s), pitch * w * s])
    assert np.abs(shape.positions(s) - exact).max() < 1e-9 * rod.length
    # the material frame turns at Omega about the tangent relative to the Frenet frame:
    # the twisting moment m . d1 = GJ Omega is constant
    twist = np.sum(shape.moments(s) * shape.tangents(s), axis=1)
    np.testing.assert_allclose(twist, gj * omega, rtol=1e-9)
    frames = shape.frames(s)
    np.testing.assert_allclose(frames[:, :, 0], shape.tangents(s), atol=1e-9)


def test_sensitivities_match_finite_differences():
    x = np.array([0.3, -0.2, 0.5, 0.01, 0.02, -0.01])
    shape = kirchhoff_shape(ROD, x[:3], x[3:], sensitivities="wrench+direction")
    s = np.linspace(0, L, 25)
    jac = shape.position_jacobian(s)
    tip_jac = shape.tip_wrench_jacobian()
    axes = perpendicular_axes(np.array([1.0, 0.0, 0.0]))
    for j in range(8):
        h = [1e-6] * 3 + [5e-8] * 3 + [1e-6] * 2
        if j < 6:
            e = np.zeros(6)
            e[j] = h[j]
            plus = kirchhoff_shape(ROD, (x + e)[:3], (x + e)[3:])
            minus = kirchhoff_shape(ROD, (x - e)[:3], (x - e)[3:])
        else:
            e = h[j] * axes[j - 6]
            plus = kirchhoff_shape(ROD, x[:3], x[3:], clamp_direction=np.array([1, 0, 0]) + e)
            minus = kirchhoff_shape(ROD, x[:3], x[3:], clamp_direction=np.array([1, 0, 0]) - e)
        fd = (plus.positions(s) - minus.positions(s)) / (2 * h[j])
        # central differences of a 1e-10 integration: 1e-8 relative is their own error
        assert np.abs(fd - jac[:, :, j]).max() < 1e-7 * np.abs(fd).max()
        tip = np.r_[plus.tip_force - minus.tip_force, plus.tip_moment - minus.tip_moment]
        fd_tip = tip / (2 * h[j])
        assert np.abs(fd_tip - tip_jac[:, j]).max() < 1e-7 * max(np.abs(fd_tip).max(), 1e-3)


def test_shooting_reaches_the_tip_wrench_in_3d():
    force, moment = np.array([0.3, -0.2, 0.5]), np.array([0.01, 0.02, -0.01])
    shape = kirchhoff_shape_from_tip_wrench(ROD, force, moment)
    np.testing.assert_allclose(shape.tip_force, force, atol=1e-12)
    np.testing.assert_allclose(shape.tip_moment, moment, atol=1e-9 * EI / L)


def test_shooting_refuses_a_load_beyond_its_bound_quickly():
    with pytest.raises(DidNotConverge, match="above its bound") as info:
        kirchhoff_shape_from_tip_wrench(ROD, (0, 0, 0), (1e3, 0, 0), NO_GRAVITY)
    assert info.value.load_fraction == 0.0
    assert MAX_LOAD < 1e3 * L / EI


def test_bad_input_is_named():
    with pytest.raises(ValueError, match="clamp_direction: expected 3 finite numbers"):
        kirchhoff_shape(ROD, (0, 0, 0), (0, 0, 0), clamp_direction=(0, 0, 0))
    with pytest.raises(ValueError, match="sensitivities: expected None or one of"):
        kirchhoff_shape(ROD, (0, 0, 0), (0, 0, 0), sensitivities="all")
    with pytest.raises(ValueError, match="integrated without frames"):
        kirchhoff_shape(ROD, (0, 0, 0), (0, 0, 0)).frames([0.0])


def test_extensible_rod_stretches_and_shears_as_timoshenko():
    # axial force on the straight rod: p(L) = L (1 + F / EA), exactly
    f = 5.0
    shape = kirchhoff_shape(ROD, (f, 0, 0), (0, 0, 0), NO_GRAVITY, extensible=True)
    assert shape.tip_position[0] == pytest.approx(L * (1 + f / ROD.axial_stiffness), rel=1e-12)
    # small transverse tip force: Timoshenko's P L^3 / (3 EI) + P L / GA (shear coefficient 1,
    # as the rod's shear_stiffness); the nonlinear terms are 1e-10 relative at alpha = 1e-5
    p = 1e-5 * EI / L**2
    shape = kirchhoff_shape_from_tip_wrench(ROD, (0, 0, -p), (0, 0, 0), NO_GRAVITY,
                                            extensible=True)
    want = p * L**3 / (3 * EI) + p * L / ROD.shear_stiffness
    assert -shape.tip_position[2] == pytest.approx(want, rel=1e-8)
    assert want - p * L**3 / (3 * EI) > 1e-6 * want  # the shear term is resolved


@pytest.mark.parametrize("extensible", [False, True])
@pytest.mark.parametrize("frames", [False, True])
@pytest.mark.parametrize("sensitivities", [None, "wrench+direction", "moment"])
def test_integrator_is_scipys_dop853(extensible, frames, sensitivities):
    # rodload._dop853 follows scipy's DOP853 step for step: the same states and
    # sensitivities at any s to rounding, on a 3D shape with gravity
    from scipy.integrate import solve_ivp

    shape = kirchhoff_shape(ROD, (0.1, -0.6, -1.1), (0.02, 0.05, 0.01), (0, 0, -9.81),
                            clamp_direction=(1, 0.1, 0.05), sensitivities=sensitivities,
                            frames=frames, rtol=1e-7, extensible=extensible)
    y0 = shape._solution(np.array([0.0]))[:, 0]
    ref = solve_ivp(shape._rhs, (0.0, 1.0), y0, method="DOP853", rtol=1e-7, atol=1e-7,
                    dense_output=True)
    s = np.linspace(0.0, 1.0, 301)
    np.testing.assert_allclose(shape._solution(s), ref.sol(s), rtol=0, atol=1e-12)
    assert len(shape._solution.s) == len(ref.t)
