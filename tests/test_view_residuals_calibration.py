"""The calibration Jacobian of the view residuals, with the nearest neighbours kept, equals
central differences whose residuals are recomputed afresh (tree searches and all)."""

import copy

import numpy as np
import pytest

import sim
from rodload.vision import CameraSet, centreline_from_image
from rodload.vision._view_residuals import CALIBRATION_STEP, ViewResiduals, calibration_jacobian


def _fresh(cameras, views, nodes):
    c0 = cameras.calibration_vector()
    offsets = np.cumsum([0] + [v.n_rows + len(nodes) for v in views])
    D = np.zeros((offsets[-1], len(c0)))
    for j, name in enumerate(cameras.calibration_names()):
        v = cameras.names.index(name.rsplit(".", 1)[0])
        h = CALIBRATION_STEP * max(abs(c0[j]), 1.0)
        rows = []
        for sign in (1.0, -1.0):
            c = c0.copy()
            c[j] += sign * h
            view = copy.copy(views[v])
            view.camera = cameras.with_calibration_vector(c)[v]
            rows.append(view._geometry(nodes)["res"])
        D[offsets[v]:offsets[v + 1], j] = (rows[0] - rows[1]) / (2 * h)
    return D


@pytest.mark.parametrize("ends", ["pull", "taper"])
def test_kept_neighbours_give_the_fresh_central_differences(ends):
    rig = sim.scaled_rig(sim.load_rig("paper"), 0.25)
    s = np.linspace(0.0, 0.2, 201)
    line = np.stack([s, 0.3 * s**2, -0.6 * s**2], axis=1)
    images = sim.render_views(rig, line, 0.6e-3, seed=2)
    true = rig.camera_set()
    n = len(true.calibration_vector())
    cameras = CameraSet(true.cameras, dict(true.notes), np.eye(n) * 1e-6)
    # the curve a little off the rod (as a fit's iterate is), its ends short of the rod's
    nodes = line[5:-5:4] + np.array([0.0, 2e-4, -1e-4])
    views = [ViewResiduals(cam, centreline_from_image(img), fixed_length=True, ends=ends)
             for cam, img in zip(cameras, images, strict=True)]
    D, cov = calibration_jacobian(cameras, views, nodes)
    reference = _fresh(cameras, views, nodes)
    assert D.shape == reference.shape == (sum(v.n_rows + len(nodes) for v in views), n)
    assert np.abs(reference).max() > 0
    # the same to rounding (the distances to the cover points are summed, not the tree's)
    np.testing.assert_allclose(D, reference, rtol=0, atol=1e-9 * np.abs(reference).max())
    np.testing.assert_array_equal(cov, cameras.covariance)
