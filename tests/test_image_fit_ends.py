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

