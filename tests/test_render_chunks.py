"""The rod's radiance does not depend on how its rays and (ray, segment) pairs are chunked.

`sim._render` makes the subsample rays `RAY_CHUNK` pixels at a time and intersects the
capsules (and the clamp's box) `PAIR_CHUNK` pairs (rays) at a time only to keep its
temporaries in cache: every chunking
must give the same image, bit for bit (uniform and tapered radius, the clamp's box, the
silhouette), including chunks that split one pixel's pairs.
"""

import dataclasses

import numpy as np
import pytest

import sim
from sim import _render


def _line():
    s = np.linspace(0, 0.26, 40)
    return np.stack([0.3 * np.sin(s / 0.3), 0.2 * s**2, -0.9 * s**2], axis=1)


@pytest.mark.parametrize("options, radius", [
    (sim.RenderOptions(), 0.5e-3),
    (dataclasses.replace(sim.RenderOptions(), clamp=True), 0.5e-3),
    (dataclasses.replace(sim.RenderOptions(), silhouette=True), 0.5e-3),
    (sim.RenderOptions(), np.linspace(0.8e-3, 0.3e-3, 40)),  # a taper: one radius a point
])
def test_any_chunking_gives_the_same_radiance(monkeypatch, options, radius):
    cam = sim.scaled_rig(sim.load_rig("trinocular"), 0.25).cameras[0]
    line = _line()
    whole_img = _render.render_radiance(cam, line, radius, options)
    monkeypatch.setattr(_render, "RAY_CHUNK", 10**9)
    monkeypatch.setattr(_render, "PAIR_CHUNK", 10**9)
    one, box_one = _render._radiance(cam, line, radius, options)
    assert box_one is not None and np.count_nonzero(one != _render._background(cam, options)
                                                    if not options.silhouette else one) > 50
    for rays, pairs in ((13, 997), (256, 4099)):  # sizes that split pixels' pairs
        monkeypatch.setattr(_render, "RAY_CHUNK", rays)
        monkeypatch.setattr(_render, "PAIR_CHUNK", pairs)
        img, box = _render._radiance(cam, line, radius, options)
        assert box == box_one
        np.testing.assert_array_equal(img, one)
    np.testing.assert_array_equal(whole_img, one)
