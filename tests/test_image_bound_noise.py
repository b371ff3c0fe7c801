"""The images' pixel noise at the truth alone (`image_pixel_noise`, what the studies' bound
measures through the true cameras) is the one `image_wrench_bound` measures, and the bound
given that noise is the bound that measures it."""

import numpy as np
import pytest

from rodload import load_rod
from rodload.vision import centreline_from_image
from rodload.vision._image_bound import image_pixel_noise, image_wrench_bound

sim = pytest.importorskip("sim")

ROD = load_rod("scenarios/rods/paper_sim.toml")
FORCE, MOMENT = np.array([0.0, -0.5, -1.0]), np.array([0.02, 0.0, 0.01])


def test_the_pixel_noise_alone_is_the_bounds():
    rig = sim.scaled_rig(sim.load_rig("paper"), 0.5)
    eq = sim.solve_rod(ROD, force=FORCE, moment=MOMENT, gravity=(0, 0, -9.81),
                       solver="kirchhoff")
    images = sim.render_views(rig, eq.sample(2001).positions, ROD.radius, seed=3)
    cameras = rig.camera_set()
    lines = [centreline_from_image(im, None, view=c.name)
             for c, im in zip(cameras, images, strict=True)]
    noise = image_pixel_noise(lines, cameras, ROD, FORCE, MOMENT)
    bound = image_wrench_bound(lines, cameras, ROD, FORCE, MOMENT, calibration=False)
    assert noise["pixel_noise"] == bound["pixel_noise"]
    assert noise["inflation"] == bound["inflation"]
    # the renderer's default sensor noise on the half-resolution rig: measured 0.022 and
    # 0.020 px, within a factor of about two
    assert all(0.01 < v < 0.045 for v in noise["pixel_noise"].values())
    assert all(v >= 1.0 for v in noise["inflation"].values())
    sigma = {k: v * np.sqrt(noise["inflation"][k]) for k, v in noise["pixel_noise"].items()}
    given = image_wrench_bound(lines, cameras, ROD, FORCE, MOMENT, calibration=False,
                               pixel_noise=sigma)
    np.testing.assert_allclose(given["covariance"], bound["covariance"], rtol=1e-12,
                               atol=1e-12 * np.abs(bound["covariance"]).max())
