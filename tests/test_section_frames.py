"""Robust frames section by section: a section too short for two windows gives no equation."""

import numpy as np

import sim
from rodload import Rod, RodSection, estimate_tip_wrench

G = np.array([0.0, 0.0, -9.81])
CFRP = (81e9, 32e9, 2000.0)


def test_a_section_of_one_window_contributes_no_frame():
    # 100 points 3 mm apart; the middle section (0.1005 to 0.1275 m) holds 9 of them, the
    # 2 k + 1 of one window (k = 4): one frame, whose torsion (a rate between neighbouring
    # frames) does not exist. The section is left out; the others give the estimate.
    rod = Rod(sections=[RodSection(0.1005, 0.7e-3, *CFRP), RodSection(0.027, 0.6e-3, *CFRP),
                        RodSection(0.1695, 0.5e-3, *CFRP)])
    force, moment = np.array([0.03, -0.05, -0.04]), np.array([0.002, -0.001, 0.001])
    samples = sim.solve_rod(rod, force, moment, G, solver="kirchhoff").sample(100)
    assert np.sum(rod.section_index(samples.s) == 1) == 9
    for method in ("kirchhoff", "paper"):
        est = estimate_tip_wrench(samples.positions, rod, G, method=method)
        assert est
        assert not set(np.flatnonzero(rod.section_index(samples.s) == 1)) & set(est.used)
    # the kirchhoff estimate from the two long sections: 1.1 % force error measured
    est = estimate_tip_wrench(samples.positions, rod, G)
    assert np.linalg.norm(est.force - force) < 0.025 * np.linalg.norm(force)
