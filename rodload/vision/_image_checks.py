"""The image fit's reliability checks: the curve reconstruction's, on the model curve.

The fitted rod model is checked as a reconstructed curve is (`rodload.vision._multiview`):
per view, the share of samples a pixel or more off it, of its nodes off the rod, a
systematic misfit on grey images (`systematic_misfit`) and the residual RMS.
"""

from __future__ import annotations

import numpy as np

from rodload.vision._curve import (
    ASTRAY_FRACTION,
    MISFIT_FRACTION,
    MISFIT_PX,
    SYSTEMATIC_MISFIT,
    UNRELIABLE_RMS_PX,
)
from rodload.vision._multiview import systematic_misfit


def view_flags(views, geometry: list[dict], names: list[str], view_rms: dict) -> list[str]:
    """The curve reconstruction's reliability checks of each view, on the model curve.

    `views` are the fit's `ViewResiduals`, `geometry` their geometry at the optimum: too many
    samples a pixel or more off, nodes off the rod's pixels, a systematic misfit (grey views),
    a residual RMS above a pixel. Returns the flags, one sentence each.
    """
    flags = []
    for view, g, name in zip(views, geometry, names, strict=True):
        r = g["r_n"]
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
        astray = float(np.mean(dist > view.cover))
        if astray > ASTRAY_FRACTION:
            flags.append(f"view {name!r}: {100 * astray:.1f} % of the model curve's nodes lie "
                         f"more than {view.cover} px from the rod's pixels")
        if not view.c.binary:
            where = ((g["seg"] + g["alpha"]) / g["m"])[nz]
            systematic = systematic_misfit(r[nz], where)
            if systematic > SYSTEMATIC_MISFIT:
                flags.append(f"view {name!r}: the model curve's misfit is systematic (its "
                             f"residuals averaged along the rod are {systematic:.1f} times "
                             f"what the samples' noise gives, above {SYSTEMATIC_MISFIT:g}): "
                             f"the rod model or the calibration does not fit the images")
        if not view_rms[name] <= UNRELIABLE_RMS_PX:
            flags.append(f"view {name!r}: residual RMS {view_rms[name]:.2f} px (above "
                         f"{UNRELIABLE_RMS_PX} px: the calibration does not fit the images)")
    return flags
