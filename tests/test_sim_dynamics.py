"""The rod dynamics (`sim.simulate_dynamic`) against exact answers.

The rod is the paper's simulated rod (scenarios/rods/paper_sim.toml: L 0.26 m, r 0.5 mm,
E 81 GPa, rho 2000 kg/m^3), 32 elements (the static default), generalized-alpha with
spectral radius 0.9, the default time step 1 / (400 f_1) = 0.19 ms (an output interval of
1 ms is cut into 6 steps of 0.17 ms).

* Frequencies: the Euler-Bernoulli clamped-free rod, f_n = (beta_n L)^2 / (2 pi L^2)
  sqrt(EI / (rho A)), beta_1 L = 1.87510, beta_2 L = 4.69409 (Meirovitch, Fundamentals of
  Vibrations, Sec. 8.5). Tolerance 0.5 %: the element's discretisation error at 32 elements
  is 1e-4 (mode 1) and 2.4e-3 (mode 2) (Exudyn's eigenvalues), the integrator's period error
  (omega h)^2 / 12 is 8e-4 for mode 2; the rod's rotary inertia and shear change them by
  less than (r / L)^2 ~ 4e-6.
* Slow ramp: a load ramped over 0.5 s (6.6 first-mode periods) with 30 % damping at f_1,
  then held 0.3 s, is the static solution of the same mesh within 1e-4 L: the lag of
  2.2e-3 L at the end of the ramp decays as exp(-zeta omega_1 t), by 6e-4 in 0.3 s.
* Sine load: the steady-state tip receptance equals the exact one of the Euler-Bernoulli
  cantilever with the same Kelvin-Voigt damping, within 0.1 %.
* Damping: the logarithmic decrement of the first mode's free decay is
  2 pi zeta_1 / sqrt(1 - zeta_1^2), zeta_1 = beta omega_1 / 2; tolerance 5 % (the target
  of the brief; it comes out within 1e-4: the integrator's own damping of the first mode at
  omega_1 h = 0.014 is below 2e-6 in damping ratio).
"""

from pathlib import Path

import numpy as np
import pytest
from scipy.optimize import least_squares

import sim
from rodload import load_rod

ROD = load_rod(Path(__file__).resolve().parents[1] / "scenarios" / "rods" / "paper_sim.toml")
L = ROD.length
NO_GRAVITY = (0.0, 0.0, 0.0)


def test_clamped_free_roots():
    # the roots of cos x cosh x = -1 (Meirovitch Table 8.1), to their 8 published decimals
    roots = sim._dynamics.clamped_free_roots(4)
    assert roots == pytest.approx([1.87510407, 4.69409113, 7.85475744, 10.99554073], abs=1e-8)


def test_paper_rod_first_frequency():
    # the paper's simulated rod: f_1 = 13.17 Hz
    f = sim.bending_frequencies(ROD, 2)
    ei, rho_a = ROD.bending_stiffness, ROD.mass_per_length
    assert f[0] == pytest.approx(1.87510407**2 / (2 * np.pi * L**2) * np.sqrt(ei / rho_a),
                                 rel=1e-8)  # the root's 8 decimals
    assert f[0] == pytest.approx(13.17, abs=0.01)
    assert f[1] / f[0] == pytest.approx((4.69409113 / 1.87510407) ** 2, rel=1e-8)


def test_exudyn_eigenfrequencies_against_euler_bernoulli():
    # Exudyn's eigenvalues of the same mesh: each bending frequency twice (two axes)
    f_eb = sim.bending_frequencies(ROD, 2)
    f = sim.modal_frequencies(ROD, 4)
    assert f[:2] == pytest.approx([f_eb[0]] * 2, rel=5e-3)
    assert f[2:] == pytest.approx([f_eb[1]] * 2, rel=5e-3)
    assert f[1] / f[0] == pytest.approx(1.0, abs=1e-6)  # round section: equal pairs


def release(force):
    """A step from the tip force `force` to zero at t = 0: the rod starts bent, at rest."""
    force = np.asarray(force, dtype=float)
    return sim.TipLoad("step", force=-force, offset_force=force)


def spectral_peak(t, z):
    """Frequency [Hz] of the largest peak of z's Hann-windowed, zero-padded spectrum."""
    n_fft = 16 * len(t)
    spectrum = np.abs(np.fft.rfft((z - z.mean()) * np.hanning(len(z)), n_fft))
    return np.fft.rfftfreq(n_fft, t[1] - t[0])[np.argmax(spectrum)]


def cosines(p, t):
    """Sum of cosines a cos(2 pi f t + c) over (a, f, c) triples of p, plus the offset p[-1]."""
    a, f, c = np.reshape(p[:-1], (-1, 3)).T
    return (a[:, None] * np.cos(2 * np.pi * f[:, None] * t + c[:, None])).sum(axis=0) + p[-1]


def two_mode_fit(t, z):
    """Frequencies [Hz] of z(t) = two cosines + offset, by least squares.

    The starting frequencies are the spectral peak of z and then that of what a one-cosine
    fit leaves.
    """
    one = least_squares(lambda p: cosines(p, t) - z, [np.ptp(z) / 2, spectral_peak(t, z),
                                                       0.0, z.mean()])
    rest = z - cosines(one.x, t)
    two = least_squares(lambda p: cosines(p, t) - z,
                        [*one.x[:3], np.ptp(rest) / 2, spectral_peak(t, rest), 0.0, one.x[3]])
    return two.x[1], two.x[4], two


def test_free_vibration_frequencies():
    # released from a small tip force (1.1 % of L deflection: linear), no damping, no gravity
    times = np.arange(0.0, 0.5, 1e-3)
    res = sim.simulate_dynamic(ROD, release((0.0, 0.0, -0.002)), times, gravity=NO_GRAVITY)
    f1, f2, fit = two_mode_fit(res.times, res.tip_position[:, 2])
    f_eb = sim.bending_frequencies(ROD, 2)
    assert f1 == pytest.approx(f_eb[0], rel=5e-3)
    assert f2 == pytest.approx(f_eb[1], rel=5e-3)
    # against the same mesh's eigenvalues: the integrator's period error, about
    # (omega h)^2 / 12 = 6e-4 for mode 2 at h = 0.17 ms (1 ms cut into 6 steps)
    f_modal = sim.modal_frequencies(ROD, 4)
    assert f1 == pytest.approx(f_modal[0], rel=1e-4)
    assert f2 == pytest.approx(f_modal[2], rel=2e-3)
    assert np.abs(fit.fun).max() < 1e-2 * np.ptp(res.tip_position[:, 2])  # two modes


def test_slow_ramp_is_the_static_solution():
    # a 3D wrench with self-weight, ramped over 0.5 s, held to 0.8 s, 30 % damping at f_1
    force, moment = np.array([0.0, -0.4, 0.3]), np.array([0.02, 0.01, -0.015])
    load = sim.TipLoad("ramp", force=force, moment=moment, duration=0.5)
    res = sim.simulate_dynamic(ROD, load, [0.5, 0.8], damping=sim.Damping(0.3))
    static = sim.solve_rod(ROD, force, moment, elements=32, richardson=False)
    error = np.linalg.norm(res.knot_positions[-1] - static.knot_positions, axis=1).max()
    assert error < 1e-4 * L
    lag = np.linalg.norm(res.knot_positions[0] - static.knot_positions, axis=1).max()
    assert lag > 1e-3 * L  # at the end of the ramp it lags: the hold is what settles it
    assert res.tip_wrench[-1] == pytest.approx(np.concatenate([force, moment]), abs=1e-15)


def test_log_decrement_of_damped_free_decay():
    zeta = 0.02
    damping = sim.Damping(zeta)  # at the rod's first Euler-Bernoulli frequency
    times = np.arange(0.0, 0.6, 1e-3)
    res = sim.simulate_dynamic(ROD, release((0.0, 0.0, -0.002)), times, damping=damping,
                               gravity=NO_GRAVITY)
    keep = times >= 0.1  # mode 2 (zeta_2 = 6.3 zeta_1) has decayed by then
    t, z = times[keep], res.tip_position[keep, 2]

    def residual(p):
        a, sigma, f, c, d = p
        return a * np.exp(-sigma * (t - t[0])) * np.cos(2 * np.pi * f * t + c) + d - z

    guess = [np.abs(z).max(), 1.0, sim.bending_frequencies(ROD, 1)[0], 0.0, 0.0]
    a, sigma, f_d, _, _ = least_squares(residual, guess).x
    delta = sigma / f_d  # ln(x_n / x_{n+1}) = sigma T_d
    beta = damping.coefficient(ROD)
    f1 = sim.modal_frequencies(ROD, 1)[0]
    zeta_1 = beta * np.pi * f1  # beta omega_1 / 2 at the model's own first frequency
    assert zeta_1 == pytest.approx(zeta, rel=1e-3)
    assert delta == pytest.approx(2 * np.pi * zeta_1 / np.sqrt(1 - zeta_1**2), rel=0.05)


def test_starts_at_rest_in_the_static_equilibrium():
    force = np.array([0.0, 0.0, -0.3])
    res = sim.simulate_dynamic(ROD, sim.TipLoad("constant", force=force), [0.0, 0.002])
    static = sim.solve_rod(ROD, force, elements=32, richardson=False)
    assert np.abs(res.knot_positions[0] - static.knot_positions).max() < 1e-9 * L
    assert np.abs(res.knot_velocities[0]).max() == 0.0
    # in equilibrium and at rest it stays there (to the Newton tolerance)
    assert np.abs(res.knot_positions[1] - static.knot_positions).max() < 1e-7 * L


def test_history_equals_the_same_ramp():
    # a recorded history of a linear ramp is that ramp (interpolated linearly, then held)
    force = np.array([0.0, 0.01, -0.02])
    ramp = sim.TipLoad("ramp", force=force, duration=0.01)
    history = sim.TipLoad("history", times=[0.0, 0.01],
                          wrenches=[np.zeros(6), np.concatenate([force, np.zeros(3)])])
    times = np.linspace(0.0, 0.02, 5)
    a = sim.simulate_dynamic(ROD, ramp, times, gravity=NO_GRAVITY)
    b = sim.simulate_dynamic(ROD, history, times, gravity=NO_GRAVITY)
    assert np.array_equal(a.tip_wrench, b.tip_wrench)
    # the two wrenches differ by rounding (1e-18 N), which Newton's stopping test (1e-8)
    # lets through to about 1e-12 L
    assert np.abs(a.knot_positions - b.knot_positions).max() < 1e-10 * L


def test_output_arc_lengths_are_the_elements_arcs():
    res = sim.simulate_dynamic(ROD, sim.TipLoad("sine", force=(0, 0, -0.05), frequency=200.0),
                               [0.001, 0.002], s=np.linspace(0, L, 65), gravity=NO_GRAVITY)
    assert res.positions.shape == (2, 65, 3)
    assert res.frames.shape == (2, 65, 3, 3)
    # every other sample is a node
    assert np.abs(res.positions[:, ::2] - res.knot_positions).max() < 1e-15
    assert res.positions[:, -1] == pytest.approx(res.tip_position, abs=1e-15)
    assert res.settings["time_step"] == pytest.approx(1 / (40 * 200.0))  # the sine's bound


@pytest.mark.parametrize(("kind", "kw", "t", "want"), [
    ("constant", {}, [-1.0, 0.0, 5.0], [1.0, 1.0, 1.0]),
    ("ramp", {"start": 0.1, "duration": 0.2}, [0.0, 0.1, 0.2, 0.3, 0.4], [0, 0, 0.5, 1, 1]),
    ("step", {"start": 0.1}, [0.0, 0.1, 0.1000001, 1.0], [0, 0, 1, 1]),
    ("sine", {"start": 0.0, "frequency": 2.0}, [-0.1, 0.0, 0.125, 0.25], [0, 0, 1, 0]),
])
def test_load_profiles(kind, kw, t, want):
    load = sim.TipLoad(kind, force=(1.0, 2.0, 3.0), moment=(0.1, 0.0, -0.1),
                       offset_force=(0.0, 0.0, -1.0), **kw)
    w = load.wrench(t)
    amplitude = np.array([1.0, 2.0, 3.0, 0.1, 0.0, -0.1])
    expected = np.array([0, 0, -1.0, 0, 0, 0]) + np.multiply.outer(want, amplitude)
    assert np.abs(w - expected).max() < 1e-12


def test_history_interpolates_and_holds():
    load = sim.TipLoad("history", times=[0.0, 1.0, 3.0],
                       wrenches=[[0, 0, 0, 0, 0, 0], [2, 0, 0, 0, 0, 1], [0, 0, 4, 0, 0, 1]])
    w = load.wrench([-1.0, 0.5, 2.0, 9.0])
    want = [[0, 0, 0, 0, 0, 0], [1, 0, 0, 0, 0, 0.5], [1, 0, 2, 0, 0, 1], [0, 0, 4, 0, 0, 1]]
    assert np.abs(w - np.array(want)).max() < 1e-15


@pytest.mark.parametrize(("kw", "match"), [
    ({"kind": "pulse"}, "kind: expected one of"),
    ({"kind": "ramp", "force": (1, 0, 0)}, r"duration: expected a finite number > 0"),
    ({"kind": "sine", "force": (1, 0, 0)}, r"frequency: expected a finite number > 0"),
    ({"kind": "step", "force": (1, 0)}, r"force: expected 3 finite numbers \[N\]"),
    ({"kind": "history"}, "history: expected `times`"),
    ({"kind": "history", "times": [0, 0], "wrenches": np.zeros((2, 6))}, "strictly increasing"),
    ({"kind": "history", "times": [0, 1], "wrenches": np.zeros((2, 3))}, r"shape \(2, 6\)"),
    ({"kind": "step", "times": [0, 1]}, "only for kind 'history'"),
])
def test_bad_loads(kw, match):
    with pytest.raises(ValueError, match=match):
        sim.TipLoad(**kw)


@pytest.mark.parametrize(("kw", "match"), [
    ({"times": [0.1, 0.1]}, "times: expected strictly increasing"),
    ({"times": [-1.0, 0.0]}, r"times: expected times >= start_time = 0 s, got -1 s"),
    ({"time_step": 0.0}, r"time_step: expected a finite number > 0 \[s\]"),
    ({"spectral_radius": 1.0}, r"spectral_radius: expected a number in \[0, 1\)"),
    ({"s": [0.0, 0.3]}, r"s: expected a 1-D array of arc lengths in \[0, 0.26\]"),
    ({"damping": 0.1}, "damping: expected a sim.Damping, got float"),
    ({"load": (0, 0, 1)}, "load: expected a sim.TipLoad, got tuple"),
    ({"elements": 0}, "elements: expected a whole number >= 1"),
])
def test_bad_simulation_input(kw, match):
    args = {"load": sim.TipLoad("constant"), "times": [0.0, 0.01]} | kw
    with pytest.raises(ValueError, match=match):
        sim.simulate_dynamic(ROD, args.pop("load"), args.pop("times"), **args)


@pytest.mark.parametrize(("kw", "match"), [
    ({"ratio": 1.0}, r"ratio: expected a damping ratio in \[0, 1\), got 1.0"),
    ({"ratio": 0.1, "frequency": -2.0}, r"frequency: expected a finite number > 0 \[Hz\]"),
])
def test_bad_damping(kw, match):
    with pytest.raises(ValueError, match=match):
        sim.Damping(**kw)


def test_damping_coefficient():
    # beta = 2 zeta / omega_ref
    assert sim.Damping(0.05, 10.0).coefficient(ROD) == pytest.approx(2 * 0.05 / (2 * np.pi * 10))
    assert sim.Damping(0.05).reference_frequency(ROD) == sim.bending_frequencies(ROD, 1)[0]


def cantilever_tip_receptance(rod, omega, beta):
    """Tip displacement per tip force [m/N] of the Euler-Bernoulli cantilever, complex.

    Steady state under F e^{i omega t} at the tip, bending moment EI (1 + i omega beta) w''
    (Kelvin-Voigt): w = A cos kx + B sin kx + C cosh kx + D sinh kx with
    k^4 = rho A omega^2 / (EI (1 + i omega beta)), w(0) = w'(0) = 0, w''(L) = 0 and
    EI (1 + i omega beta) w'''(L) = -F (the static cantilever's w''' = -F / EI).
    """
    ei = rod.bending_stiffness * (1 + 1j * omega * beta)
    k = (rod.mass_per_length * omega**2 / ei) ** 0.25
    kl = k * rod.length
    c, s, ch, sh = np.cos(kl), np.sin(kl), np.cosh(kl), np.sinh(kl)
    rows = np.array([[1, 0, 1, 0],                          # w(0)
                     [0, 1, 0, 1],                          # w'(0) / k
                     [-c, -s, ch, sh],                      # w''(L) / k^2
                     [s, -c, sh, ch]], dtype=complex)       # w'''(L) / k^3
    coef = np.linalg.solve(rows, [0, 0, 0, -1.0 / (ei * k**3)])
    return coef @ np.array([c, s, ch, sh])


def test_cantilever_receptance_static_limit():
    # the helper's own check: at low frequency the tip compliance is L^3 / (3 EI)
    h = cantilever_tip_receptance(ROD, 1e-3, 0.0)
    assert h.real == pytest.approx(L**3 / (3 * ROD.bending_stiffness), rel=1e-9)


def test_sine_load_steady_state_against_the_exact_receptance():
    # a 2 mN sine tip force at 20 Hz (between f_1 and f_2), 30 % damping at f_1: after 0.5 s
    # the transient has decayed by exp(-zeta_1 omega_1 t) = 4e-6; the steady state over the
    # last 0.2 s (4 periods) against the exact Kelvin-Voigt cantilever. Tolerance 0.1 % of the
    # amplitude: the mesh's frequency error near f_1 is 1e-4 and the integrator's phase
    # error (omega h)^2 / 12 ~ 2e-5; rotary inertia, shear and the 0.7 % of L deflection's
    # nonlinearity are below 1e-4.
    f, amplitude = 20.0, 0.002
    damping = sim.Damping(0.3)
    times = np.arange(0.5, 0.7, 1e-3)
    res = sim.simulate_dynamic(ROD, sim.TipLoad("sine", force=(0, 0, amplitude), frequency=f),
                               times, damping=damping, gravity=NO_GRAVITY)
    w = 2 * np.pi * f
    basis = np.column_stack([np.cos(w * times), np.sin(w * times), np.ones_like(times)])
    (a, b, _), *_ = np.linalg.lstsq(basis, res.tip_position[:, 2], rcond=None)
    measured = (a - 1j * b) / (-1j * amplitude)  # F sin(wt) = Re(-i F e^{iwt})
    exact = cantilever_tip_receptance(ROD, w, damping.coefficient(ROD))
    assert abs(measured - exact) < 1e-3 * abs(exact)
