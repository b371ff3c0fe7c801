"""The image fit's reliability checks: the curve reconstruction's, on the model curve.

The fitted rod model is checked as a reconstructed curve is (`rodload.vision._multiview`):
per view, the share of samples a pixel or more off it, of its nodes off the rod, a
systematic misfit on grey images (`systematic_misfit`) and the residual RMS; and the tip's
residual (`TIP_MISFIT_SIGMAS`), which no curve reconstruction has. Samples of the
background's clutter (`clutter`: weak ridges far off the model curve) are left out of them.
"""

from __future__ import annotations

import numpy as np

from rodload.vision._curve import (
    ASTRAY_FRACTION,
    MISFIT_FRACTION,
    MISFIT_PX,
    OFF_CURVE_PX,
    SYSTEMATIC_MISFIT,
    UNRELIABLE_RMS_PX,
)
from rodload.vision._multiview import systematic_misfit

CLUTTER_STRENGTH = 0.25
"""A sample whose ridge strength is below this fraction of its view's median and that lies
more than OFF_CURVE_PX from the model curve is the background's, not the rod's (`clutter`).
Measured on 33 random rigs (60 views, grey and silhouettes, through the true cameras): the
rod's own samples (within 2 px of the true projection) are at least 0.21 of the median but
for 0.5 % of them (its rounded ends); the samples more than 8 px off the truth in grey views,
ridges of the backdrop's texture, at 0.001 to 0.14 of it (median over each view's), 0.4 at
most but for one view whose off samples are the rod's (2.4)."""


WITHIN_ROD_PX = 1.0
"""[px] margin beyond the rod's half-width within which a sample is of the model rod's image
(`within_rod_image`): the silhouette's edge quantisation and the ridge's blur."""


def clutter(view, g: dict) -> np.ndarray:
    """Which of a view's samples (n,) are clutter: weak ridges off the model curve.

    `view` a `ViewResiduals`, `g` its geometry at the optimum. A stretch of the rod that the
    model misses has the rod's ridge strength; a ridge of the backdrop's texture or
    gradient a small fraction of it (`CLUTTER_STRENGTH`). Such samples are left out of the
    checks and the completeness test; in the fit the robust loss bounds them.
    """
    strength = np.asarray(view.c.strength, dtype=float)[::view.stride]
    if len(strength) != len(g["r_n"]) or not len(strength):
        return np.zeros(len(g["r_n"]), dtype=bool)
    weak = strength < CLUTTER_STRENGTH * float(np.median(strength))
    return weak & (np.abs(g["r_n"]) > OFF_CURVE_PX)


def within_rod_image(view, g: dict) -> np.ndarray:
    """Which of a view's samples (n,) lie within the model rod's image, off its centreline.

    A sample no farther from the projected model curve than the rod's half-width where it
    lies (`ViewResiduals.end_allowance` less its pixel: the local half-width, at least the
    view's) and WITHIN_ROD_PX is of the rod the model shows: where the curve's image turns
    back on itself tighter than the rod's width (a hairpin seen edge-on), the two stretches
    make one blob whose ridge runs between them, farther than OFF_CURVE_PX from both on a
    wide rod. Such samples are not a stretch of rod the model misses.
    """
    u = g["u"]
    seg, alpha = g["seg"], g["alpha"][:, None]
    foot = (1 - alpha) * u[seg] + alpha * u[seg + 1]
    distance = np.linalg.norm(foot - view.q, axis=1)
    half = np.asarray(view.free_end_allowance, dtype=float)
    return distance <= half + WITHIN_ROD_PX


TIP_MISFIT_SIGMAS = 4.0
"""A view's tip residual (how far its samples run past the model's projected tip, less the
rounded end, `_ImageProblem.set_tip_offsets`) beyond this many of its standard deviations
is flagged: that view's image ends elsewhere than the other views and the rod model put the
tip (its end faint or lost to the detector, or hidden). The row's standard deviation is
`_ImageProblem`'s TIP_STD_PX (0.5 px); measured at the optimum, seeds 0 and 1: on 26 cases
of the vision-sensitivity study (baseline, blur 0.5 to 3 px, half resolution, the quarter
resolution's 3d-2, stereo angle 20 degrees) at most 1.64 px (3.3 standard deviations, half
resolution), on 7 Fig. 6 / Fig. 12 cases at most 0.62 px; the quarter-resolution planar-1
fits, 17 and 21 % off in force and passing every other check, -2.57 and -2.63 px in the
right view, whose last 3 px of rod the detector does not find."""


def view_flags(views, geometry: list[dict], names: list[str], view_rms: dict,
               clutters: list[np.ndarray] | None = None,
               tip_std: float | None = None) -> list[str]:
    """The curve reconstruction's reliability checks of each view, on the model curve.

    `views` are the fit's `ViewResiduals`, `geometry` their geometry at the optimum: too many
    samples a pixel or more off, nodes off the rod's pixels, a systematic misfit (grey views),
    a residual RMS above a pixel; with `tip_std` [px] (the tip row's standard deviation), a
    tip residual beyond TIP_MISFIT_SIGMAS of it. `clutters` (per view, `clutter`'s mask)
    are the samples left out. Returns the flags, one sentence each.
    """
    flags = []
    if clutters is None:
        clutters = [np.zeros(len(g["r_n"]), dtype=bool) for g in geometry]
    for view, g, name, junk in zip(views, geometry, names, clutters, strict=True):
        r = g["r_n"][~junk]
        nz = r != 0
        misfit = float(np.mean(np.abs(r) > MISFIT_PX))
        if misfit > MISFIT_FRACTION:
            flags.append(f"view {name!r}: {100 * misfit:.1f} % of the rod's centreline samples "
                         f"lie {MISFIT_PX} px or more from the model curve (the rod model or "
                         f"the calibration does not fit the images)")
        # nodes off the rod: farther than `cover` from every rod pixel (the rod model may
        # run where the ridge has no samples, along or across itself, end-on: still the rod)
        body = view.body_tree
        dist = g["dist"] if body is None else np.minimum(g["dist"], body.query(g["u"])[0])
        # (the nodes a blob may hide, `hidden_nodes`, are not counted)
        seen = ~g.get("hidden", np.zeros(len(dist), dtype=bool))
        astray = float(np.mean(dist[seen] > view.cover)) if np.any(seen) else 0.0
        if astray > ASTRAY_FRACTION:
            flags.append(f"view {name!r}: {100 * astray:.1f} % of the model curve's nodes lie "
                         f"more than {view.cover} px from the rod's pixels")
        if not view.c.binary:
            where = ((g["seg"] + g["alpha"]) / g["m"])[~junk][nz]
            systematic = systematic_misfit(r[nz], where)
            if systematic > SYSTEMATIC_MISFIT:
                flags.append(f"view {name!r}: the model curve's misfit is systematic (its "
                             f"residuals averaged along the rod are {systematic:.1f} times "
                             f"what the samples' noise gives, above {SYSTEMATIC_MISFIT:g}): "
                             f"the rod model or the calibration does not fit the images")
        tip = g.get("tip")
        if tip_std is not None and tip is not None and tip[1] >= 0 and not (
                abs(tip[0]) <= TIP_MISFIT_SIGMAS * tip_std):
            flags.append(f"view {name!r}: the rod's samples end {tip[0]:+.2f} px from the "
                         f"model's tip ({abs(tip[0]) / tip_std:.1f} standard deviations of "
                         f"{tip_std:g} px, above {TIP_MISFIT_SIGMAS:g}): the views disagree on "
                         f"where the rod ends (an end faint, lost to the detector or hidden "
                         f"in this view)")
        if not view_rms[name] <= UNRELIABLE_RMS_PX:
            flags.append(f"view {name!r}: residual RMS {view_rms[name]:.2f} px (above "
                         f"{UNRELIABLE_RMS_PX} px: the calibration does not fit the images)")
    return flags
