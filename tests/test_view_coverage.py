"""Which centreline samples are rod the curve misses, and where the rod runs off an image
(rodload/vision/_view_coverage.py): known layouts of rod pixels and samples."""

import numpy as np

from rodload.vision._centreline import COARSE, Centreline2D
from rodload.vision._view_coverage import _joined_to_curve, _largest_chain


def line_with(mask: np.ndarray) -> Centreline2D:
    h, w = mask.shape
    return Centreline2D(points=np.zeros((0, 2)), normals=np.zeros((0, 2)),
                        strength=np.zeros(0), half_width=1.5, sigma=1.0, coarse_mask=mask,
                        border=np.zeros((0, 2)), image_size=(w * COARSE, h * COARSE))


def test_samples_on_a_region_the_curve_does_not_pass_are_no_rod_it_missed():
    mask = np.zeros((100, 100), dtype=bool)
    mask[20, 10:60] = True  # the rod: a row of coarse pixels, x = 40 to 240 px
    mask[70:75, 70:80] = True  # a patch of backdrop, 200 px away
    line = line_with(mask)
    y = 20 * COARSE + 1.5
    curve = np.column_stack([np.linspace(42.0, 238.0, 50), np.full(50, y)])
    samples = np.array([[100.0, y + 5.0],  # off the curve, on the rod's region
                        [290.0, 290.0],  # on the patch
                        [10.0, 390.0]])  # on no region: nothing to tell
    assert _joined_to_curve(line, curve, samples).tolist() == [True, False, True]


def test_the_largest_chain_of_samples_is_one_stretch_not_scattered_specks():
    rng = np.random.default_rng(3)
    chain = np.column_stack([np.arange(0.0, 20.0, 1.0), np.zeros(20)])  # 20 px of rod
    specks = rng.uniform(100.0, 400.0, (30, 2))  # scattered, each alone
    group = _largest_chain(np.vstack([specks, chain]), 3.0)
    assert sorted(group.tolist()) == list(range(30, 50))
