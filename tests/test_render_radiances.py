"""A rig's rod radiances rendered once and finished with many noise draws: the same images."""

import dataclasses

import numpy as np
import pytest

import sim


def _line():
    s = np.linspace(0, 0.26, 40)
    return np.stack([0.3 * np.sin(s / 0.3), 0.2 * s**2, -0.9 * s**2], axis=1)


@pytest.mark.parametrize("options", [
    sim.RenderOptions(),
    dataclasses.replace(sim.RenderOptions(), noise=False, blur_sigma=0.0),
    dataclasses.replace(sim.RenderOptions(), background_gradient=(0.1, -0.05), clamp=True),
    dataclasses.replace(sim.RenderOptions(), silhouette=True),
])
def test_views_from_kept_radiances_equal_the_views_rendered_whole(options):
    rig = sim.scaled_rig(sim.load_rig("trinocular"), 0.25)
    line = _line()
    kept = sim.rod_radiances(rig, line, 0.5e-3, options)
    before = [img.copy() for img, _ in kept]
    for seed in (0, 3):
        whole = sim.render_views(rig, line, 0.5e-3, options, seed=seed)
        again = sim.render_views(rig, line, 0.5e-3, options, seed=seed, radiances=kept)
        for a, b in zip(whole, again, strict=True):
            np.testing.assert_array_equal(a, b)
    # finishing does not change the kept radiances, which cannot be written to
    for (img, _), old in zip(kept, before, strict=True):
        np.testing.assert_array_equal(img, old)
        assert not img.flags.writeable
