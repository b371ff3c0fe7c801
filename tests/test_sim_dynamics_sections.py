"""The rod dynamics (`sim.simulate_dynamic`) on a rod of sections, against known answers.

The rod is the three-section rod of scenarios/rods/stepped_three.toml (L 0.26 m: 0.10, 0.09,
0.07 m of radius 0.75, 0.57, 0.43 mm, E 81 GPa, rho 2000 kg/m^3; EI 9.3 : 3.1 : 1), 32
elements with a node on each step (`sim._exudyn_rod.element_knots`).

* Frequencies: the Euler-Bernoulli stepped cantilever, whose frequency equation is the
  determinant of the free end's moment and shear from the clamp's, through the closed-form
  transfer matrix of each uniform section (Krylov-Duncan functions; Meirovitch, Fundamentals
  of Vibrations (2001), Sec. 8.5 and 8.9), its roots by brentq. Measured: the free
  vibration after a small release (0.35 % of L) gives f_1 within 2.5e-5 and f_2 within 1.5e-3
  of it, the element's discretisation error (Exudyn's eigenvalues of the same mesh: 1.1e-4
  and 2.8e-3) less the generalized-alpha's period error at 200 steps per first-mode period
  ((omega_2 h)^2 / 12 ~ 1.3e-3); tolerances about twice the measured errors, 5e-5 and 3e-3.
* A taper (scenarios/rods/tapered.toml): `sim.bending_frequencies` (Magnus steps) against
  Exudyn's eigenvalues of 32 and 64 piecewise-constant elements, which approach it as h^2.
* Static limit: a 3D wrench with self-weight ramped over 0.1 s, then held to 0.25 s with 70 %
  damping at f_1 (the lag of 1.2e-2 L at the ramp's end decays as exp(-zeta omega_1 t), to
  1e-10 L), is the Kirchhoff solver's equilibrium with the same sections within 3.3e-4 L:
  the 32 plain elements' own error, measured 1.65e-4 L (the Richardson-extrapolated static
  Exudyn solve is within 5e-6 L of it).
"""

from pathlib import Path

import numpy as np
import pytest
from scipy.optimize import brentq
from test_sim_dynamics import two_mode_fit

import sim
from rodload import Rod, RodSection, load_rod
from sim._exudyn_rod import element_knots

ROD = load_rod(Path(__file__).resolve().parents[1] / "scenarios" / "rods" / "stepped_three.toml")
L = ROD.length


def section_transfer(length: float, ei: float, mu: float, omega: float) -> np.ndarray:
    """Transfer matrix (4, 4) of a uniform Euler-Bernoulli section, state (w, w', M, V).

    w(x) = w0 K1 + w0' K2 / b + M0 K3 / (EI b^2) + V0 K4 / (EI b^3), b^4 = mu omega^2 / EI,
    with the Krylov-Duncan functions K1..K4 = (cosh +- cos) / 2, (sinh +- sin) / 2 of b x.
    """
    b = (mu * omega**2 / ei) ** 0.25
    z = b * length
    k1, k3 = (np.cosh(z) + np.cos(z)) / 2, (np.cosh(z) - np.cos(z)) / 2
    k2, k4 = (np.sinh(z) + np.sin(z)) / 2, (np.sinh(z) - np.sin(z)) / 2
    return np.array([
        [k1, k2 / b, k3 / (ei * b**2), k4 / (ei * b**3)],
        [b * k4, k1, k2 / (ei * b), k3 / (ei * b**2)],
        [ei * b**2 * k3, ei * b * k4, k1, k2 / b],
        [ei * b**3 * k2, ei * b**2 * k3, b * k4, k1]])


def stepped_cantilever_frequencies(rod, modes: int) -> np.ndarray:
    """The first `modes` bending frequencies [Hz] of a clamped-free rod of uniform sections."""
    secs = [(s.length, float(rod.bending_stiffness_at(a)), float(rod.mass_per_length_at(a)))
            for s, a in zip(rod.sections, rod.section_bounds[:-1], strict=True)]

    def det(omega):
        t = np.eye(4)
        for length, ei, mu in secs:
            t = section_transfer(length, ei, mu, omega) @ t
        m = t[2:, 2:]  # (M, V) at the free end from (M, V) at the clamp (w = w' = 0 there)
        return np.linalg.det(m) / np.abs(m).max() ** 2

    grid = 2 * np.pi * np.geomspace(1.0, 1e4, 4000)  # omega [rad/s]
    d = [det(w) for w in grid]
    roots = [brentq(det, a, b, xtol=1e-12) for a, b, da, db
             in zip(grid[:-1], grid[1:], d[:-1], d[1:], strict=True) if da * db < 0]
    return np.array(roots[:modes]) / (2 * np.pi)


def test_two_equal_sections_are_the_uniform_cantilever():
    # the reference itself: a rod cut in two has the uniform rod's cos x cosh x = -1 roots
    uniform = load_rod(Path(__file__).resolve().parents[1] / "scenarios" / "rods"
                       / "paper_sim.toml")
    sec = RodSection(length=L / 2, radius=uniform.radius, young_modulus=uniform.young_modulus,
                     shear_modulus=uniform.shear_modulus, density=uniform.density)
    two = Rod(sections=[sec, sec])
    assert stepped_cantilever_frequencies(two, 2) == pytest.approx(
        sim.bending_frequencies(uniform, 2), rel=1e-9)


def test_bending_frequencies_of_sections_against_the_transfer_matrices():
    # sim's frequency equation (matrix exponentials of the state equation) against the
    # closed-form transfer matrices: the same roots to brentq's tolerance
    f = sim.bending_frequencies(ROD, 3)
    assert f == pytest.approx(stepped_cantilever_frequencies(ROD, 3), rel=1e-9)
    assert f[0] == pytest.approx(28.04, abs=0.01)


def test_bending_frequencies_of_a_taper_against_exudyn_eigenvalues():
    # scenarios/rods/tapered.toml (r 0.7 to 0.4 mm): Exudyn's eigenvalues of 32 and 64
    # piecewise-constant elements approach sim's frequencies as h^2 (measured 4.1e-4 and
    # 1.6e-3 off at 32 elements, 1.1e-4 and 3.5e-4 at 64; twice that allowed)
    taper = load_rod(Path(__file__).resolve().parents[1] / "scenarios" / "rods"
                     / "tapered.toml")
    f = sim.bending_frequencies(taper, 2)
    off = {n: np.abs(sim.modal_frequencies(taper, 4, elements=n)[[0, 2]] / f - 1)
           for n in (32, 64)}
    assert np.all(off[64] < [2.2e-4, 7e-4])
    assert np.all(off[64] < 0.35 * off[32])  # second order: a quarter for half the elements


def test_the_mesh_has_a_node_on_every_step():
    res = sim.simulate_dynamic(ROD, sim.TipLoad("constant", force=(0, 0, -0.01)), [0.0])
    assert np.array_equal(res.knot_s, element_knots(ROD, 32, 4))
    assert set(ROD.section_bounds) <= set(res.knot_s)


def test_free_vibration_of_a_stepped_cantilever():
    # released from a small tip force (0.35 % of L: linear), no damping, no gravity
    f_ref = stepped_cantilever_frequencies(ROD, 2)
    times = np.arange(0.0, 0.2, 1e-3)  # 5.6 periods of mode 1
    release = sim.TipLoad("step", force=(0.0, 0.0, 0.002), offset_force=(0.0, 0.0, -0.002))
    res = sim.simulate_dynamic(ROD, release, times, gravity=(0.0, 0.0, 0.0),
                               time_step=1.0 / (200 * f_ref[0]))
    f1, f2, fit = two_mode_fit(res.times, res.tip_position[:, 2])
    assert f1 == pytest.approx(f_ref[0], rel=5e-5)
    assert f2 == pytest.approx(f_ref[1], rel=3e-3)
    assert np.abs(fit.fun).max() < 2e-2 * np.ptp(res.tip_position[:, 2])  # two modes: 1e-2


def test_damped_response_settles_on_the_kirchhoff_equilibrium_with_sections():
    force, moment = np.array([0.05, -0.12, -0.14]), np.array([0.004, -0.003, 0.002])
    load = sim.TipLoad("ramp", force=force, moment=moment, duration=0.1)
    res = sim.simulate_dynamic(ROD, load, [0.1, 0.25], damping=sim.Damping(0.7),
                               time_step=2e-3)
    kirchhoff = sim.solve_rod(ROD, force, moment, solver="kirchhoff").at(res.knot_s).positions
    error = np.linalg.norm(res.knot_positions[-1] - kirchhoff, axis=1).max()
    assert error < 3.3e-4 * L
    lag = np.linalg.norm(res.knot_positions[0] - kirchhoff, axis=1).max()
    assert lag > 5e-3 * L  # at the end of the ramp it lags: the hold is what settles it


def test_a_stepped_rod_at_rest_renders_as_the_static_render_with_its_radii():
    # the sequence's frame of a still rod is the static render with r(s) at each point
    from types import SimpleNamespace

    rig = sim.scaled_rig(sim.load_rig("paper"), 0.25)
    eq = sim.solve_rod(ROD, force=(0, -0.1, -0.1), solver="kirchhoff")
    s = np.linspace(0.0, L, 401)
    shape = eq.at(s).positions
    still = SimpleNamespace(times=np.array([0.0, 0.1]), positions=np.stack([shape, shape]))
    radii = ROD.radius_at(s)
    frames, _ = sim.render_sequence(rig, still, radii, 50.0, samples=3, seed=3, n_frames=1)
    static = sim.render_views(rig, shape, radii, seed=3)
    uniform = sim.render_views(rig, shape, float(radii.max()), seed=3)
    for blurred, image, wide in zip(frames[0], static, uniform, strict=True):
        assert np.array_equal(blurred, image)
        assert not np.array_equal(blurred, wide)  # the radii reach the image
