"""The batched geometry of moved cameras (`ViewResiduals.moved_geometries`, the calibration
Jacobian's central differences in one pass) equals `_geometry` of each moved camera, entry by
entry, to the last bit."""

import copy

import numpy as np
import pytest

import sim
from rodload.vision import centreline_from_image
from rodload.vision._view_residuals import (
    ViewResiduals,
    _camera_with_parameters,
    calibration_jacobian,
)


@pytest.fixture(scope="module")
def scene():
    rig = sim.scaled_rig(sim.load_rig("paper"), 0.25)
    s = np.linspace(0.0, 0.2, 201)
    line = np.stack([s, 0.3 * s**2, -0.6 * s**2], axis=1)
    images = sim.render_views(rig, line, 0.6e-3, seed=2)
    # the curve a little off the rod (as a fit's iterate is), its ends short of the rod's
    nodes = line[5:-5:4] + np.array([0.0, 2e-4, -1e-4])
    return rig.camera_set(), images, nodes


@pytest.mark.parametrize("ends", ["pull", "taper"])
def test_moved_geometries_are_each_moved_cameras_geometry(scene, ends):
    cameras, images, nodes = scene
    view = ViewResiduals(cameras[1], centreline_from_image(images[1]), fixed_length=True,
                         ends=ends)
    base = view.geometry(nodes)
    rng = np.random.default_rng(4)
    x0 = cameras.calibration_vector()
    own = x0[len(x0) // 2:]  # the second camera's slice (both cameras have 5 coefficients)
    moved = [_camera_with_parameters(cameras[1], own + 1e-7 * rng.normal(size=len(own))
                                     * np.maximum(np.abs(own), 1.0)) for _ in range(6)]
    batch = view.moved_geometries(np.array([cam.project(nodes) for cam in moved]), base)
    for cam, g in zip(moved, batch, strict=True):
        one = copy.copy(view)
        one.camera = cam
        expected = one._geometry(nodes, like=base)
        assert set(g) == set(expected)
        for key, value in expected.items():
            np.testing.assert_array_equal(g[key], value, err_msg=key)


def test_the_moved_camera_is_the_set_with_that_vector(scene):
    cameras, _, _ = scene
    x = cameras.calibration_vector() * (1 + 1e-6)
    half = len(x) // 2
    for v, start in ((0, 0), (1, half)):
        a = _camera_with_parameters(cameras[v], x[start:])
        b = cameras.with_calibration_vector(x)[v]
        for field in ("K", "dist", "R", "t"):
            np.testing.assert_array_equal(getattr(a, field), getattr(b, field))
        assert (a.name, a.image_size) == (b.name, b.image_size)


def test_the_rows_callback_gets_the_moved_geometry(scene):
    """`rows(v, g)` sees each moved camera's geometry: doubled rows give a doubled D."""
    from rodload.vision import CameraSet

    cameras, images, nodes = scene
    n = len(cameras.calibration_vector())
    with_cov = CameraSet(cameras.cameras, dict(cameras.notes), np.eye(n) * 1e-6)
    views = [ViewResiduals(cam, centreline_from_image(img), fixed_length=True, ends="taper")
             for cam, img in zip(with_cov, images, strict=True)]
    D, _ = calibration_jacobian(with_cov, views, nodes)
    D2, _ = calibration_jacobian(with_cov, views, nodes, rows=lambda v, g: 2.0 * g["res"])
    assert np.abs(D).max() > 0
    np.testing.assert_array_equal(D2, 2.0 * D)
