"""The bspline method on a rod of sections: one smoothing spline a section."""

import numpy as np
import pytest

import sim
from rodload import Rod, RodSection, estimate_tip_wrench
from rodload._estimate_curvature import spline_fit

G = np.array([0.0, 0.0, -9.81])
CFRP = (81e9, 32e9, 2000.0)
# in the x-z plane (the rod along x, gravity along -z): Eq. (11) holds, so the force error is
# the frames' alone
FORCE, MOMENT = np.array([0.1, 0.0, -0.15]), np.array([0.0, 0.004, 0.0])


@pytest.fixture(scope="module")
def planar_stepped():
    rod = Rod(sections=[RodSection(0.10, 0.75e-3, *CFRP), RodSection(0.09, 0.57e-3, *CFRP),
                        RodSection(0.07, 0.43e-3, *CFRP)])
    return rod, sim.solve_rod(rod, FORCE, MOMENT, G, solver="kirchhoff").sample(100)


def test_bspline_fits_each_section_on_its_own(planar_stepped):
    rod, samples = planar_stepped
    est = estimate_tip_wrench(samples.positions, rod, G, method="bspline")
    err = np.linalg.norm(est.force - FORCE) / np.linalg.norm(FORCE)
    # measured 0.48 %; one spline through the steps (their curvature jumps smoothed over the
    # neighbouring points) gives 15 % on these points
    assert err < 0.01, err
    # the fit at the points, as the bootstrap draws its replicates around it: within the
    # spline's own error of exact points (measured 4.6e-9 m at most)
    fit = spline_fit(samples.positions, None, rod, 0.0)
    assert np.max(np.linalg.norm(fit - samples.positions, axis=1)) < 1e-8


def test_bspline_covariance_on_a_rod_of_sections(planar_stepped):
    rod, samples = planar_stepped
    rng = np.random.default_rng(3)
    noisy = samples.positions + rng.normal(scale=20e-6, size=samples.positions.shape)
    est = estimate_tip_wrench(noisy, rod, G, method="bspline", noise=20e-6)
    assert est.covariance.shape == (6, 6) and np.all(np.isfinite(est.std))
    assert np.all(est.std > 0)
