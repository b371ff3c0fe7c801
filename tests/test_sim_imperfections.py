"""Ground truth of the model-mismatch study against exact answers (Exudyn solver).

A naturally curved rod with no load keeps its arc; a point force at mid-length against
small-deflection beam theory; a compliant clamp under a pure tip moment against the rigid
clamp's arc turned by the spring's rotation M / k (exact: the clamp moment is M).
"""

from pathlib import Path

import numpy as np
import pytest

import sim
from rodload import Rod, estimate_tip_wrench, load_rod, rod_from_dict

ROD = load_rod(Path(__file__).parents[1] / "scenarios" / "rods" / "paper_sim.toml")
EI, L = ROD.bending_stiffness, ROD.length
NO_GRAVITY = (0.0, 0.0, 0.0)


def curved(k2, k3):
    return Rod(**{**ROD.as_dict(), "natural_curvature": [k2, k3]})


@pytest.mark.parametrize("k2, k3", [(0.5, 0.0), (0.0, -0.5), (0.3, 0.4)])
def test_unloaded_curved_rod_keeps_its_arc(k2, k3):
    eq = sim.solve_rod(curved(k2, k3), gravity=NO_GRAVITY)
    s = np.linspace(0, L, 21)
    k = np.hypot(k2, k3)
    # material curvature (0, k2, k3) turns d1 = x towards k x d1 = (0, k3, -k2): an arc of
    # radius 1/k in the plane of x and (0, k3, -k2) / k
    n = np.array([0.0, k3, -k2]) / k
    arc = np.sin(k * s)[:, None] / k * [1.0, 0.0, 0.0] + ((1 - np.cos(k * s)) / k)[:, None] * n
    # exact for constant-strain elements (the reference itself): measured 9e-16 L
    np.testing.assert_allclose(eq.at(s).positions, arc, atol=1e-14 * L)


def test_curved_rod_under_load_is_not_the_straight_one():
    straight = sim.solve_rod(ROD, force=(0, 0.05, 0), gravity=NO_GRAVITY)
    bent = sim.solve_rod(curved(0.5, 0.0), force=(0, 0.05, 0), gravity=NO_GRAVITY)
    gap = np.abs(bent.tip_position - straight.tip_position).max()
    assert gap > 0.1 * 0.5 * L**2 / 2  # the natural arc's own tip offset is k L^2 / 2


def test_mid_length_force_against_small_deflection_theory():
    P = 0.002  # [N]: tip deflection 0.35 % of L, small
    eq = sim.solve_rod(ROD, gravity=NO_GRAVITY, mid_force=(0.0, P, 0.0))
    # cantilever with P at a = L/2: tip deflection P a^2 (3L - a) / (6 EI) = 5 P L^3 / (48 EI)
    expected = 5 * P * L**3 / (48 * EI)
    # measured 2.1e-6 relative: the geometric nonlinearity, of order (deflection / L)^2
    assert eq.tip_position[1] == pytest.approx(expected, rel=5e-6)
    # the internal moment (balance of Eq. (4) with the point force): P L/2 at the clamp, 0 beyond
    m = eq.at([0.0, 0.25 * L, 0.75 * L]).moments
    # measured 2.4e-6 and 1.9e-6 of P L (the deflected lever arms)
    np.testing.assert_allclose(m[0], [0, 0, P * L / 2], atol=5e-6 * P * L)
    np.testing.assert_allclose(m[1], [0, 0, P * L / 4], atol=5e-6 * P * L)
    np.testing.assert_allclose(m[2], 0.0, atol=1e-12)


def test_compliant_clamp_turns_the_rigid_arc():
    M, k = 0.2 * EI / L, 50 * EI / L  # tip moment and clamp stiffness
    eq = sim.solve_rod(ROD, moment=(0, 0, M), gravity=NO_GRAVITY, clamp_stiffness=k)
    rigid = sim.solve_rod(ROD, moment=(0, 0, M), gravity=NO_GRAVITY)
    th = M / k  # the spring's rotation under the clamp moment M
    turn = np.array([[np.cos(th), -np.sin(th), 0], [np.sin(th), np.cos(th), 0], [0, 0, 1]])
    s = np.linspace(0, L, 11)
    # exact (the spring acts on the clamp's rotation about one axis): measured 1e-15 L
    np.testing.assert_allclose(eq.at(s).positions, rigid.at(s).positions @ turn.T,
                               atol=1e-12 * L)


def test_imperfections_need_exudyn_and_valid_values():
    with pytest.raises(ValueError, match="needs the exudyn solver, got 'kirchhoff'"):
        sim.solve_rod(ROD, mid_force=(0, 1e-3, 0), solver="kirchhoff")
    with pytest.raises(ValueError, match=r"clamp_stiffness: expected a finite number > 0"):
        sim.solve_rod(ROD, clamp_stiffness=-1.0)
    with pytest.raises(ValueError, match="mid_force: expected 3 finite numbers"):
        sim.solve_rod(ROD, mid_force=(0, 1))
    with pytest.raises(ValueError, match=r"mid_force: expected an even element count"):
        sim.solve_rod(ROD, mid_force=(0, 1e-3, 0), elements=5)


def test_rod_file_natural_curvature_key():
    rod = rod_from_dict({**ROD.as_dict(), "natural_curvature": [0.5, -0.25]})
    assert rod.natural_curvature == (0.5, -0.25)
    assert rod.as_dict()["natural_curvature"] == [0.5, -0.25]
    assert "natural_curvature" not in ROD.as_dict()  # a straight rod's values are unchanged
    with pytest.raises(ValueError, match=r"natural_curvature: expected 2 finite numbers"):
        rod_from_dict({**ROD.as_dict(), "natural_curvature": [0.5]})
    with pytest.raises(ValueError, match=r"unknown key\(s\) \['curvature'\]"):
        rod_from_dict({**ROD.as_dict(), "curvature": [0.5, 0]})


def test_curvature_methods_refuse_a_curved_rod():
    points = sim.solve_rod(curved(0.5, 0.0), force=(0, 0.05, 0)).sample(50).positions
    with pytest.raises(ValueError, match=r"models a rod that is straight when unloaded, got "
                                         r"natural_curvature = \[0.5, 0.0\]"):
        estimate_tip_wrench(points, curved(0.5, 0.0))
    assert estimate_tip_wrench(points, ROD)  # the lab's straight model: an estimate
