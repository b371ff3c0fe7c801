"""The image fit's problem forms its Jacobian only when asked (`_ImageProblem.evaluate`).

Known answer: the residuals and Jacobian of a problem asked first for the residuals alone,
then for both, then again after a change of the views' sigma, are exactly (bit for bit)
those of a fresh problem asked for both at once with that sigma; a residual-only call
returns no Jacobian; the clamp wrench's columns alone are the whole Jacobian's first six.
The paper rig's shape, seeded sensor noise, the true cameras.
"""

import numpy as np
import pytest

from rodload import load_rod
from rodload.vision import centreline_from_image

sim = pytest.importorskip("sim")

ROD = load_rod("scenarios/rods/paper_sim.toml")
G = np.array([0.0, 0.0, -9.81])


@pytest.fixture(scope="module")
def views():
    rig = sim.load_rig("paper")
    eq = sim.solve_rod(ROD, force=[0.0, -0.5, -1.0], moment=[0.02, 0.0, 0.01],
                       gravity=G, solver="kirchhoff")
    images = sim.render_views(rig, eq.sample(2001).positions, ROD.radius, seed=3)
    cameras = rig.camera_set()
    lines = [centreline_from_image(im, None, view=c.name)
             for c, im in zip(cameras, images, strict=True)]
    return cameras, lines


def _problem(views, sigma):
    from rodload.vision._image_fit_problem import _ImageProblem

    cameras, lines = views
    return _ImageProblem(cameras, lines, ROD, G, np.zeros(3), np.array([1.0, 0.0, 0.0]),
                         fix_clamp=False, prior=(0.5e-3, np.radians(1.0)), extensible=True,
                         sigma=np.asarray(sigma, dtype=float))


def _start(pb):
    from rodload._kirchhoff_shooting import kirchhoff_shape_from_tip_wrench

    truth = kirchhoff_shape_from_tip_wrench(ROD, [0.0, -0.5, -1.0], [0.02, 0.0, 0.01], G,
                                            extensible=True)
    x = pb.pack(truth.clamp_force, truth.clamp_moment, np.zeros(3), (1.0, 0.0, 0.0))
    x[6:11] += (1e-4, -5e-5, 5e-5, 1e-3, -1e-3)  # off the truth: feet and ramps move
    return x


def test_a_residual_only_call_then_the_jacobian_equal_the_eager_evaluation(views):
    lazy = _problem(views, [0.1, 0.12])
    x = _start(lazy)
    r0, J0, _, geometry0 = lazy.evaluate(x, jacobian=False)
    assert J0 is None
    r1, J1, _, geometry1 = lazy.evaluate(x)
    eager = _problem(views, [0.1, 0.12])
    r, J, _, geometry = eager.evaluate(x)
    assert np.array_equal(r0, r) and np.array_equal(r1, r)
    assert np.array_equal(J1, J)
    assert J.shape == (lazy.n_rows(), lazy.k)
    for a, b in zip(geometry0, geometry, strict=True):
        assert np.array_equal(a["res"], b["res"])
    # a new sigma bounds the ends' samples anew: the rows and the Jacobian are those of a
    # problem made with it (a Jacobian kept from the old sigma differs in the ramp's rows)
    lazy.sigma = np.array([0.3, 0.05])
    r2, J2, _, _ = lazy.evaluate(x)
    again = _problem(views, [0.3, 0.05])
    r3, J3, _, _ = again.evaluate(x)
    assert np.array_equal(r2, r3) and np.array_equal(J2, J3)
    # view 0's sample rows unscaled (times its sigma): they differ where the ramp bounds
    n0 = lazy.views[0].n_rows - 1
    a, b = J2[:n0] * 0.3, J1[:n0] * 0.1  # equal to rounding (1e-16) off the ramps
    ramp = np.abs(a - b).max(axis=1) > 1e-9 * np.abs(a).max()
    print("rows of view 0 moved by the new sigma's bound:", ramp.sum(), "of", n0)
    assert 0 < ramp.sum() <= 6  # measured 3: the samples in the taper at the ends
    assert lazy.nfev == 1  # one integration for every call at this x


def test_the_wrenchs_columns_alone_are_those_of_the_whole_jacobian(views):
    # the held-pose pass asks for the clamp wrench's 6 columns: exactly the first 6 of the
    # whole Jacobian, and the whole one asked next at the same x is formed anew
    lazy = _problem(views, [0.1, 0.12])
    x = _start(lazy)
    _, J6, _, _ = lazy.evaluate(x, columns=6)
    _, J, _, _ = _problem(views, [0.1, 0.12]).evaluate(x)
    assert J6.shape == (lazy.n_rows(), 6)
    assert np.array_equal(J6, J[:, :6])
    assert np.array_equal(lazy.evaluate(x)[1], J)
    assert np.array_equal(lazy.evaluate(x, columns=6)[1], J[:, :6])  # sliced from the whole
