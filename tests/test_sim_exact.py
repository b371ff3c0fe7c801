"""Both rod solvers against the exact solutions of docs/references.md (inextensible Kirchhoff
rod).

The rod is the paper's (L 0.26 m, r 0.5 mm, E 81 GPa, G 32 GPa): slender enough that its
axial strain under these loads (alpha * r^2 / (4 L^2) < 1e-5) is far below the tolerances.
Loads are set from the dimensionless alpha = P L^2 / EI and beta = q L^3 / EI.
Tolerances (fractions of L unless stated):
  kirchhoff: 2e-5 (the tables' 5 decimals), tip angle 0.005 deg;
  exudyn at the default discretisation (32 elements, Richardson-extrapolated with 16): 1e-4,
  tip angle 0.01 deg (the target is 0.1 % of L; plain elements are checked in the
  convergence test).
"""

import numpy as np
import pytest

import sim
from rodload import Rod

ROD = Rod(0.26, 0.0005, 81e9, 32e9, 2000.0)
L = ROD.length
EI = ROD.bending_stiffness
Q_PER_G = ROD.mass_per_length  # weight per length = Q_PER_G * |g|

POS_TOL = {"kirchhoff": 2e-5, "exudyn": 1e-4}
ANGLE_TOL = {"kirchhoff": 0.005, "exudyn": 0.01}
SOLVERS = ["exudyn", "kirchhoff"]

# alpha: (tip drop / L, (L - x_tip) / L, tip angle deg)   (Bisshopp & Drucker 1945)
TIP_LOAD = {0.5: (0.16214, 0.01592, 14.011), 1: (0.30172, 0.05643, 26.434),
            2: (0.49346, 0.16064, 44.791), 3: (0.60325, 0.25442, 56.495),
            5: (0.71379, 0.38763, 69.635), 10: (0.81061, 0.55500, 81.949)}
SELF_WEIGHT = {1: (0.12347, 0.00875, 9.460), 2: (0.23851, 0.03311, 18.426),
               5: (0.49591, 0.15334, 39.935), 10: (0.70020, 0.34365, 60.312)}


def tip_geometry(eq):
    p = eq.tip_position
    d1 = eq.at([L]).frames[0, :, 0]
    angle = np.degrees(np.arctan2(-d1[2], d1[0]))
    return -p[2] / L, (L - p[0]) / L, angle


def gravity_for(beta):
    return (0.0, 0.0, -beta * EI / (Q_PER_G * L**3))


@pytest.mark.parametrize("solver", SOLVERS)
@pytest.mark.parametrize("alpha", sorted(TIP_LOAD))
def test_bisshopp_drucker_tip_load(solver, alpha):
    eq = sim.solve_rod(ROD, force=(0, 0, -alpha * EI / L**2), gravity=(0, 0, 0), solver=solver)
    drop, short, angle = tip_geometry(eq)
    want = TIP_LOAD[alpha]
    assert drop == pytest.approx(want[0], abs=POS_TOL[solver])
    assert short == pytest.approx(want[1], abs=POS_TOL[solver])
    assert angle == pytest.approx(want[2], abs=ANGLE_TOL[solver])
    assert abs(eq.tip_position[1]) < 1e-9 * L  # stays in the x-z plane


@pytest.mark.parametrize("solver", SOLVERS)
@pytest.mark.parametrize("beta", sorted(SELF_WEIGHT))
def test_self_weight(solver, beta):
    eq = sim.solve_rod(ROD, gravity=gravity_for(beta), solver=solver)
    drop, short, angle = tip_geometry(eq)
    want = SELF_WEIGHT[beta]
    assert drop == pytest.approx(want[0], abs=POS_TOL[solver])
    assert short == pytest.approx(want[1], abs=POS_TOL[solver])
    assert angle == pytest.approx(want[2], abs=ANGLE_TOL[solver])


@pytest.mark.parametrize("solver", SOLVERS)
def test_combined_tip_load_and_self_weight(solver):
    eq = sim.solve_rod(ROD, force=(0, 0, -EI / L**2), gravity=gravity_for(1), solver=solver)
    p = eq.tip_position / L
    assert p[0] == pytest.approx(0.90484, abs=POS_TOL[solver])
    assert -p[2] == pytest.approx(0.39038, abs=POS_TOL[solver])


@pytest.mark.parametrize("solver", SOLVERS)
def test_pure_moment_is_a_circular_arc(solver):
    phi = np.pi / 2
    m = phi * EI / L
    eq = sim.solve_rod(ROD, moment=(0, 0, m), gravity=(0, 0, 0), solver=solver)
    assert eq.tip_position[:2] / L == pytest.approx([0.63662, 0.63662], abs=1e-5)
    smp = eq.sample(37)  # most samples fall inside elements: the arc field is exact there
    theta = smp.s * m / EI
    arc = np.column_stack([np.sin(theta), 1 - np.cos(theta), 0 * theta]) * EI / m
    assert np.abs(smp.positions - arc).max() < 1e-8 * L
    assert smp.curvature == pytest.approx(np.tile([0, 0, m / EI], (37, 1)), abs=1e-6 * m / EI)
    assert smp.moments == pytest.approx(np.tile([0, 0, m], (37, 1)), abs=1e-9 * m)
    tangent = np.column_stack([np.cos(theta), np.sin(theta), 0 * theta])
    assert np.abs(smp.frames[:, :, 0] - tangent).max() < 1e-8


@pytest.mark.parametrize("solver", SOLVERS)
def test_small_deflection(solver):
    p_tip = 1e-3 * EI / L**2
    eq = sim.solve_rod(ROD, force=(0, 0, -p_tip), gravity=(0, 0, 0), solver=solver)
    assert -eq.tip_position[2] == pytest.approx(p_tip * L**3 / (3 * EI), rel=1e-3)
    g = gravity_for(1e-3)
    eq = sim.solve_rod(ROD, gravity=g, solver=solver)
    q = -Q_PER_G * g[2]
    assert -eq.tip_position[2] == pytest.approx(q * L**4 / (8 * EI), rel=1e-3)


def helix_rod():
    """EI = 1, GJ = 1/1.3 (E/G = 2.6), L = 2: about 0.7 of a turn of the reference helix."""
    r = 0.01
    e = 4 / (np.pi * r**4)
    return Rod(2.0, r, e, e / 2.6, 1000.0)


@pytest.mark.parametrize("solver", SOLVERS)
def test_kirchhoff_helix(solver):
    rod = helix_rod()
    kappa, tau = 2.0, 1.0
    w = np.hypot(kappa, tau)
    radius, rise = kappa / w**2, tau / w
    assert radius == pytest.approx(0.4)

    def helix(s):
        c, sn = np.cos(w * s), np.sin(w * s)
        p = np.column_stack([radius * c, radius * sn, rise * s])
        t = np.column_stack([-radius * w * sn, radius * w * c, rise + 0 * s])
        n = np.column_stack([-c, -sn, 0 * s])
        return p, np.stack([t, n, np.cross(t, n)], axis=-1)

    p0, f0 = helix(np.array([0.0]))
    p_l, f_l = helix(np.array([rod.length]))
    axis = np.array([0.0, 0.0, 1.0])
    force, moment_axial = -0.51602, 2.13286  # docs/references.md, on the helix axis
    on_axis = np.array([0.0, 0.0, p_l[0, 2]])
    tip_moment = moment_axial * axis + np.cross(on_axis - p_l[0], force * axis)
    # the helix's own moment EI kappa b + GJ Omega t (Omega = tau) matches that wrench
    constitutive = rod.bending_stiffness * kappa * f_l[0, :, 2] \
        + rod.torsional_stiffness * tau * f_l[0, :, 0]
    assert tip_moment == pytest.approx(constitutive, abs=2e-5)
    eq = sim.solve_rod(rod, force=force * axis, moment=tip_moment, gravity=(0, 0, 0),
                       solver=solver, clamp_position=p0[0], clamp_rotation=f0[0])
    s = np.linspace(0, rod.length, 41)
    p, frames = helix(s)
    smp = eq.at(s)
    tol = {"kirchhoff": 2e-5, "exudyn": 1e-4}[solver]
    assert np.abs(smp.positions - p).max() < tol * rod.length
    assert np.abs(smp.frames - frames).max() < 10 * tol
    twist = np.einsum("ij,ij->i", smp.curvature, smp.frames[:, :, 0])
    assert twist == pytest.approx(np.full(41, tau), abs=10 * tol)


def test_exudyn_converges_at_second_order():
    """Plain elements: tip error against the Kirchhoff solution, alpha = 2, slope of log-log fit.

    Also: at the default count the plain error meets 0.1 % of L, and the default Richardson
    extrapolation is at least 10 times smaller still.
    """
    force = (0, 0, -2 * EI / L**2)
    ref = sim.solve_rod(ROD, force=force, gravity=(0, 0, 0), solver="kirchhoff").tip_position

    def error(n, richardson=False):
        eq = sim.solve_rod(ROD, force=force, gravity=(0, 0, 0), elements=n,
                           richardson=richardson)
        return np.linalg.norm(eq.tip_position - ref) / L

    counts = np.array([4, 8, 16, 32])
    errors = np.array([error(int(n)) for n in counts])
    slope = np.polyfit(np.log(counts), np.log(errors), 1)[0]
    assert -2.2 < slope < -1.8, (slope, errors)
    assert errors[-1] < 1e-3 and sim.DEFAULT_ELEMENTS == 32
    assert error(32, richardson=True) < errors[-1] / 10


@pytest.mark.parametrize("solver", SOLVERS)
def test_moments_satisfy_eq4_on_the_sampled_shape(solver):
    """m(s) against paper Eq. (4) evaluated by the trapezoid rule on a dense sampling."""
    force = np.array([0.1, -0.3, 0.2])
    moment = np.array([0.01, 0.02, -0.015])
    gravity = np.array([0.0, 0.0, -9.81 * 20])  # 20 g: the weight term matters
    eq = sim.solve_rod(ROD, force, moment, gravity, solver=solver)
    dense = eq.sample(4001)
    q = ROD.mass_per_length * gravity
    s_check = np.linspace(0, L, 9)
    smp = eq.at(s_check)
    for s, p, m in zip(s_check, smp.positions, smp.moments, strict=True):
        sel = dense.s >= s - 1e-15
        u, pu = np.concatenate([[s], dense.s[sel]]), np.vstack([p, dense.positions[sel]])
        w = np.cross(np.trapezoid(pu - p, u, axis=0), q)
        expected = moment + np.cross(eq.tip_position - p, force) + w
        assert np.abs(m - expected).max() < 1e-6 * np.abs(smp.moments).max()
    assert smp.moments[-1] == pytest.approx(moment, abs=1e-15)


@pytest.mark.parametrize("solver", SOLVERS)
def test_moments_match_the_constitutive_law(solver):
    """Balance moment m(s) = R diag(GJ, EI, EI) R^T u(s) of the shape's own curvature."""
    eq = sim.solve_rod(ROD, (0.1, -0.3, 0.2), (0.01, 0.02, -0.015), solver=solver)
    smp = eq.sample(50)
    c = np.diag([ROD.torsional_stiffness, EI, EI])
    r = smp.frames
    constitutive = np.einsum("nij,jk,nlk,nl->ni", r, c, r, smp.curvature)
    scale = np.abs(smp.moments).max()
    tol = {"kirchhoff": 2e-4, "exudyn": 2e-3}[solver]
    assert np.abs(constitutive - smp.moments).max() < tol * scale


@pytest.mark.parametrize("solver", SOLVERS)
def test_clamp_pose_moves_the_whole_solution(solver):
    rng = np.random.default_rng(3)
    a, _ = np.linalg.qr(rng.normal(size=(3, 3)))
    rot = a * np.sign(np.linalg.det(a))
    offset = np.array([0.1, -0.2, 0.05])
    force, moment, g = np.array([0.1, -0.3, 0.2]), np.array([0.01, 0.02, -0.015]), \
        np.array([0, 0, -9.81])
    base = sim.solve_rod(ROD, force, moment, g, solver=solver).sample(20)
    moved = sim.solve_rod(ROD, rot @ force, rot @ moment, rot @ g, solver=solver,
                          clamp_position=offset, clamp_rotation=rot).sample(20)
    assert np.abs(moved.positions - (base.positions @ rot.T + offset)).max() < 1e-6 * L
    assert np.abs(moved.moments - base.moments @ rot.T).max() < 1e-6 * np.abs(moment).max()


def test_exudyn_failure_reports_the_load_fraction():
    with pytest.raises(sim.SolverDidNotConverge, match=r"reached load fraction [0-9.e-]+ of 1") \
            as info:
        sim.solve_rod(ROD, force=(0, -300.0, 0), elements=8)
    assert 0 <= info.value.load_fraction < 1


@pytest.mark.parametrize(("kwargs", "match"), [
    ({"force": (1, 2)}, r"force: expected 3 finite numbers"),
    ({"gravity": (0, 0, np.nan)}, r"gravity: expected 3 finite numbers"),
    ({"solver": "ansys"}, r"solver: expected one of \['exudyn', 'kirchhoff'\], got 'ansys'"),
    ({"elements": 0}, r"elements: expected a whole number >= 1, got 0"),
    ({"clamp_rotation": np.diag([1, 1, -1])}, r"clamp_rotation: expected a proper rotation"),
])
def test_bad_input_is_a_value_error(kwargs, match):
    with pytest.raises(ValueError, match=match):
        sim.solve_rod(ROD, **kwargs)


def test_sampling_checks_its_arguments():
    eq = sim.solve_rod(ROD, moment=(0, 0, 0.001), gravity=(0, 0, 0), solver="kirchhoff")
    with pytest.raises(ValueError, match=r"s: expected values in \[0, 0.26\] m"):
        eq.at([0.3])
    with pytest.raises(ValueError, match=r"n_points: expected a whole number >= 2, got 1"):
        eq.sample(1)


def test_balance_moment_against_exudyn_torque_local():
    """Which moment is accurate: Exudyn's TorqueLocal is constant per element (constant
    strain), so it matches the Eq. (4) balance at element midpoints at second order, and is
    first-order wrong at the nodes; the balance is what RodSamples.moments returns."""
    from sim._equilibrium import RodEquilibrium
    from sim._exudyn_rod import _continuation, _Model
    from sim._solver_common import load_size

    force, moment = np.array([0.1, -0.3, 0.2]), np.array([0.01, 0.02, -0.015])
    gravity = np.array([0.0, 0.0, -9.81 * 20])
    mid_errors, end_errors = [], []
    for n in (8, 16):
        model = _Model(ROD, n, np.zeros(3), np.eye(3), True)
        _continuation(model, load_size(ROD, force, moment, gravity), force, moment, gravity)
        p, r = model.state()
        eq = RodEquilibrium(rod=ROD, force=force, moment=moment, gravity=gravity,
                            solver="exudyn", knot_s=model.s, knot_positions=p, knot_frames=r)
        out = model.exu.OutputVariableType
        mids = (model.s[:-1] + model.s[1:]) / 2
        balance = {0.0: eq.at(mids).moments, L / n / 2: eq.at(model.s[1:]).moments}
        errors = {x: 0.0 for x in balance}
        for k, e in enumerate(model.elements):
            for x in balance:
                torque = np.array(model.mbs.GetObjectOutputBody(e, out.TorqueLocal,
                                                                localPosition=[x, 0, 0]))
                frame = np.array(model.mbs.GetObjectOutputBody(e, out.RotationMatrix,
                                                               localPosition=[x, 0, 0]))
                diff = frame.reshape(3, 3) @ torque - balance[x][k]
                errors[x] = max(errors[x], np.abs(diff).max())
        scale = np.abs(balance[0.0]).max()
        mid_errors.append(errors[0.0] / scale)
        end_errors.append(errors[L / n / 2] / scale)
    assert mid_errors[1] < 1.5e-3  # measured 6.9e-4 at 16 elements
    assert 3.5 < mid_errors[0] / mid_errors[1] < 4.5  # second order
    assert 1.7 < end_errors[0] / end_errors[1] < 2.3  # first order
    assert end_errors[1] > 20 * mid_errors[1]
