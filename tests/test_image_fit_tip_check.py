"""The image fit's tip check: a view whose rod image ends short of the others' is flagged."""

import numpy as np
import pytest

ERASED_RADIUS_PX = 4.0
"""[px] the right image's pixels within this of the rod's projected tip are painted over by
the background: its last 4 px of rod and the rounded end (the rod is 3.4 px wide there), as
the quarter-resolution views of the vision-sensitivity study lose their last 3 px."""


def _fit(images, cameras, rod, g):
    from rodload.vision import estimate_from_images

    return estimate_from_images(images, cameras, rod, g, clamp_position=(0, 0, 0),
                                clamp_direction=(1, 0, 0))


def _erase_tip(image: np.ndarray, tip: np.ndarray, radius: float) -> np.ndarray:
    """`image` with its pixels within `radius` [px] of `tip` (x, y) set to its median."""
    out = image.copy()
    yy, xx = np.mgrid[:image.shape[0], :image.shape[1]]
    near = np.hypot(xx - tip[0], yy - tip[1]) <= radius
    out[near] = np.median(image)
    return out


def test_a_view_whose_rod_end_is_erased_is_flagged_and_the_whole_images_are_not():
    """Fig. 6's planar-1 on the paper rig, true cameras, the Kirchhoff solver's shape. With
    the whole images no flag (the tip residuals at the optimum of the vision-sensitivity
    study's full-resolution cases are 0.83 px at most). With the right image's end painted
    over, its samples end about 4 px short of where the left view and the model put the
    tip; the fit splits the difference in its wrench, no other check sees it (the residuals
    along the rod stay small; 1.4 % off in force), and the tip check flags the right view
    (measured: 4.55 px, 9.1 standard deviations of 0.5 px; the threshold is 4)."""
    sim = pytest.importorskip("sim")
    from rodload import load_rod

    force, moment = (0.0, 0.0, -0.3), (0.0, 0.02, 0.0)
    rod = load_rod("scenarios/rods/paper_sim.toml")
    g = np.array([0.0, 0.0, -9.81])
    eq = sim.solve_rod(rod, force=force, moment=moment, gravity=g, solver="kirchhoff")
    rig = sim.load_rig("paper")
    points = eq.sample(4001).positions
    images = sim.render_views(rig, points, rod.radius, seed=0)
    cameras = rig.camera_set()
    whole = _fit(images, cameras, rod, g)
    assert whole.fit.flags == ()

    tip = cameras[1].project(points[-1:])[0]
    short = _fit([images[0], _erase_tip(images[1], tip, ERASED_RADIUS_PX)], cameras, rod, g)
    print("erased:", short.fit.flags, "force", short.force)
    assert len(short.fit.flags) == 1, short.fit.flags
    assert "view 'right'" in short.fit.flags[0] and "model's tip" in short.fit.flags[0]
    assert not short.reliable
