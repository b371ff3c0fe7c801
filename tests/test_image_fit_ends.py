"""The image fit's rows at the curve's ends: a stray sample in the taper is bounded."""

import numpy as np
import pytest

from rodload.vision._image_fit import bounded_ends


def _geometry(d, free, out_ramp):
    """A view's geometry of samples at distances d [px] with weights free (one node)."""
    d, free = np.asarray(d, float), np.asarray(free, float)
    r_n = free * d
    return {"free": free, "r_n": r_n, "ramp_slope": out_ramp * d,
            "res": np.concatenate([r_n, [0.0], [0.3]])}


def test_a_stray_sample_entering_the_taper_is_bounded_and_the_inliers_are_not():
    """A sample 1.2 px off (60 times a 0.02 px noise) with a weight of 0.01 at the tip's
    taper: its weight's slope times its distance, 1.2 / 4 px per px of the end's move, is
    what held a tip; bounded at the loss's scale (3 noise standard deviations, 0.06 px) it
    is tanh(20) times 0.06 / 4. The samples at full weight keep their residuals, the
    inliers (0.01 px, a sixth of the scale) theirs to 1 % (tanh(x) / x = 1 - x^2 / 3) and
    their distance's derivative to 3 % (1 - x^2)."""
    scale = 0.06
    out_ramp = np.array([0.0, 0.25, 0.25, -0.25])  # 1 / the taper's 4 px, by its side
    g = _geometry([0.5, 0.01, 1.2, -1.2], [1.0, 0.5, 0.01, 0.01], out_ramp)
    b = bounded_ends(g, scale)
    assert b["r_n"][0] == g["r_n"][0]  # full weight: the robust loss's, untouched
    assert b["r_n"][1] == pytest.approx(g["r_n"][1], rel=1e-2)
    assert b["ramp_slope"][1] == pytest.approx(g["ramp_slope"][1], rel=1e-2)
    assert np.allclose(np.abs(b["ramp_slope"][2:]), 0.25 * scale * np.tanh(20.0))
    assert np.allclose(np.abs(b["r_n"][2:]), 0.01 * scale * np.tanh(20.0))
    # the distance's own derivative falls with tanh': nil for the stray sample
    assert b["free"][1] == pytest.approx(0.5, rel=3e-2) and np.all(b["free"][2:] < 1e-12)
    assert np.array_equal(b["res"][:4], b["r_n"]) and np.array_equal(b["res"][4:],
                                                                      g["res"][4:])
    # the view's own geometry is left as it was (the checks and the noise read it)
    assert g["r_n"][2] == pytest.approx(0.012)



def test_the_tip_offset_from_the_local_half_width_holds_where_the_tip_comes_nearer():
    """At the truth, through the paper rig's true cameras: each view's tip residual with
    the offset from the rod's local half-width at its tip. Fig. 6's 3d-2 (its tip nearer
    the cameras, its image 2.2 px wide against the view's 1.7), the Kirchhoff solver's
    shape: measured 0.56 and 0.38 px (with the view's one half-width 1.34 and 1.27 px, as
    the Exudyn shape's 1.07 px that moved its tip moment 5 to 7 standard deviations);
    bound 0.8 px, about twice the 0.37 px RMS of 28 views."""
    force, moment = (0.3, -1.0, 0.6), (-0.05, 0.06, 0.02)
    sim = pytest.importorskip("sim")
    from rodload import load_rod
    from rodload._kirchhoff_shooting import kirchhoff_shape_from_tip_wrench
    from rodload.vision import centreline_from_image
    from rodload.vision._image_fit import _ImageProblem

    rod = load_rod("scenarios/rods/paper_sim.toml")
    g = np.array([0.0, 0.0, -9.81])
    eq = sim.solve_rod(rod, force=force, moment=moment, gravity=g, solver="kirchhoff")
    rig = sim.load_rig("paper")
    images = sim.render_views(rig, eq.sample(4001).positions, rod.radius, seed=0)
    cameras = rig.camera_set()
    lines = [centreline_from_image(im, None, view=c.name)
             for c, im in zip(cameras, images, strict=True)]
    pb = _ImageProblem(cameras, lines, rod, g, np.zeros(3), np.array([1.0, 0.0, 0.0]),
                       fix_clamp=False, prior=(5e-4, 0.017), extensible=False,
                       sigma=np.ones(2))
    truth = kirchhoff_shape_from_tip_wrench(rod, force, moment, g, extensible=False)
    x = pb.pack(truth.clamp_force, truth.clamp_moment, np.zeros(3), (1.0, 0.0, 0.0))
    pb.set_tip_offsets(x)
    tips = [geometry["tip"][0] for geometry in pb.evaluate(x)[3]]
    print("tip residuals at the truth [px]", np.round(tips, 2), "with the view's half-width",
          np.round([t + v.tip_offset - v.c.half_width
                    for t, v in zip(tips, pb.views, strict=True)], 2))
    assert np.all(np.abs(tips) < 0.8)
