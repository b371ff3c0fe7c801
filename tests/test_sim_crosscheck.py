"""Exudyn against the independent Kirchhoff shooting solver on 3D tip wrenches with self-weight.

The paper's rod (L 0.26 m, r 0.5 mm, E 81 GPa, G 32 GPa, rho 2000 kg/m^3) under forces up
to 2.6 N (the paper's range; alpha = |F| L^2 / EI up to 44) and moments up to 0.07 N m.
Both solvers reach these loads by continuation from the straight rod, so they follow the same
branch. Agreement required at the default discretisation (32 elements, Richardson with 16):
1e-4 L in position at 50 samples, 0.5 % of the largest internal moment (Exudyn is slightly
extensible, strain |F| / EA < 5e-5). Plain elements (no extrapolation) meet 0.1 % of L.
"""

import numpy as np
import pytest

import sim
from rodload import Rod

ROD = Rod(0.26, 0.0005, 81e9, 32e9, 2000.0)
L = ROD.length

WRENCHES = [
    ((0.2, 0.3, -0.25), (0.0, -0.02, 0.01)),
    ((-0.8, 0.6, -1.2), (-0.03, 0.06, 0.02)),
    ((0.5, -2.0, 1.6), (0.05, 0.03, -0.04)),  # |F| = 2.6 N
]


@pytest.fixture(scope="module")
def kirchhoff():
    return {w: sim.solve_rod(ROD, *w, solver="kirchhoff") for w in WRENCHES}


def deviations(a, b):
    s = np.linspace(0, L, 50)
    pa, pb = a.at(s), b.at(s)
    position = np.abs(pa.positions - pb.positions).max() / L
    moment = np.abs(pa.moments - pb.moments).max() / np.abs(pa.moments).max()
    return position, moment


@pytest.mark.parametrize("wrench", WRENCHES)
def test_solvers_agree_on_3d_wrenches_with_self_weight(kirchhoff, wrench):
    exudyn = sim.solve_rod(ROD, *wrench)
    position, moment = deviations(kirchhoff[wrench], exudyn)
    assert position < 1e-4
    assert moment < 5e-3


@pytest.mark.parametrize("wrench", WRENCHES)
def test_plain_elements_meet_the_accuracy_target(kirchhoff, wrench):
    exudyn = sim.solve_rod(ROD, *wrench, richardson=False)
    position, moment = deviations(kirchhoff[wrench], exudyn)
    assert position < 1e-3
    assert moment < 5e-3


def test_tip_moment_and_force_are_the_applied_ones(kirchhoff):
    for (force, moment), eq in kirchhoff.items():
        assert eq.at([L]).moments[0] == pytest.approx(moment, abs=1e-12)
        np.testing.assert_array_equal(eq.force, force)
        assert eq.solver == "kirchhoff"
        assert eq.gravity == pytest.approx([0, 0, -9.81])
