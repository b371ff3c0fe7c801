"""The window-bias correction's rates from the bending vector on rods whose EI changes.

Truth: the Kirchhoff solver (sim.solve_rod) on the study's stepped and tapered rods
(scenarios/stepped_rods.toml's loads), and the helix's closed-form curvature.
"""

import numpy as np
import pytest
from test_frames import ROT, helix

import sim
from rodload import Rod, RodSection, estimate_tip_wrench
from rodload._frames import DEFAULT_WINDOW, _robust_frames

G = np.array([0.0, 0.0, -9.81])
CFRP = dict(young_modulus=81e9, shear_modulus=32e9, density=2000.0)
THREE = Rod(sections=[RodSection(0.10, 0.75e-3, **CFRP), RodSection(0.09, 0.57e-3, **CFRP),
                      RodSection(0.07, 0.43e-3, **CFRP)])
TAPERED = Rod(sections=[RodSection(0.26, 0.7e-3, **CFRP, end_radius=0.4e-3)])
LOADS = [((0.05, -0.12, -0.14), (0.004, -0.003, 0.002)),
         ((-0.08, 0.15, 0.1), (-0.002, 0.005, -0.004))]


@pytest.mark.parametrize("rod", [THREE, TAPERED], ids=["three sections", "tapered"])
@pytest.mark.parametrize("load", LOADS, ids=["load 1", "load 2"])
def test_kirchhoff_on_exact_points_of_stepped_and_tapered_3d_rods(rod, load):
    force, moment = np.array(load[0]), np.array(load[1])
    points = sim.solve_rod(rod, force, moment, G, solver="kirchhoff").sample(100).positions
    est = estimate_tip_wrench(points, rod, G, method="kirchhoff")
    err = np.linalg.norm(est.force - force) / np.linalg.norm(force)
    # measured 0.046 % and 0.011 % (three sections), 0.063 % and 0.050 % (tapered); with the
    # rates from kappa and tau 0.66 %, 0.57 %, 0.27 %, 0.33 %
    assert err < 1.3e-3


def test_bending_vector_rates_on_a_helix():
    # The scalar rates are exact on a helix (constant kappa, tau), the bending vector's divided
    # differences are not: measured 8.0e-6 and 8.4e-5 of the curvature at 50 points.
    points, kappa, _ = helix()
    P = (points @ ROT.T).T[:, None, :]
    scalar = _robust_frames(P, DEFAULT_WINDOW)
    vector = _robust_frames(P, DEFAULT_WINDOW, bending_vector=True)
    err_scalar = np.abs(scalar.curvature[0] / kappa - 1).max()
    err_vector = np.abs(vector.curvature[0] / kappa - 1).max()
    assert err_scalar < 1.6e-5 and 4e-5 < err_vector < 1.7e-4


def test_uniform_rods_keep_the_scalar_rates(monkeypatch):
    # On a uniform rod the estimate is that of the rates from kappa and tau, to the bit.
    import rodload._estimate_curvature as ec
    rod = Rod(length=0.26, radius=0.5e-3, **CFRP)
    points = sim.solve_rod(rod, (0.1, -0.2, -0.3), (0.005, 0.0, 0.002), G,
                           solver="kirchhoff").sample(50).positions
    a = estimate_tip_wrench(points, rod, G, method="kirchhoff")
    calls = []
    real = ec._robust_frames

    def scalar_only(*args, **kwargs):
        calls.append(kwargs.get("bending_vector"))
        return real(*args, **{**kwargs, "bending_vector": False})

    monkeypatch.setattr(ec, "_robust_frames", scalar_only)
    b = estimate_tip_wrench(points, rod, G, method="kirchhoff")
    assert calls == [False]
    assert np.array_equal(a.force, b.force) and np.array_equal(a.moment, b.moment)
