"""The rod's own uncertainty in the tip wrench: E, G and the radius known to a few percent.

A rod file may state the relative standard deviations of Young's modulus, the shear modulus
and the radius (`Rod.young_modulus_rel_std`, `shear_modulus_rel_std`, `radius_rel_std`).
The estimate is a function of them: the bending part of the wrench scales with EI, the
twisting part with GJ, the self-weight part with rho A, and each method combines them in its
own way (the `model` fit through the whole rod model). Their covariance is the delta method,
D diag(rel_std^2) D^T, with D = d wrench / d ln(E, G, r) by central differences of the method
itself on the same points (relative step `REL_STEP`): exact for the curvature methods, whose
wrench is linear in EI, GJ and rho A, and linear enough for the fit at a few percent.
"""

from __future__ import annotations

import numpy as np

from rodload._rod import REL_STD_KEYS, Rod

REL_STEP = 1e-3
"""Relative step of the central differences in E, G and r: a truncation error of order
1e-6 of the derivative, against the fit's tolerance of about 1e-9."""

_PARAMETERS = dict(zip(REL_STD_KEYS, ("young_modulus", "shear_modulus", "radius"),
                       strict=True))


def scaled_rod(rod: Rod, name: str, factor: float) -> Rod:
    """`rod` with its value `name` ("young_modulus", "shear_modulus", "radius") times `factor`.

    Not re-validated: a rod at the edge of a check (G = E / 3) stays usable a step beyond.
    """
    return rod.scaled(name, factor)


def rod_wrench_covariance(rod: Rod, wrench_of_rod) -> np.ndarray:
    """Covariance (6, 6) of the tip wrench from the rod's stated relative uncertainties.

    Parameters
    ----------
    rod : Rod
        The rod the estimate used; its `*_rel_std` fields are the uncertainties.
    wrench_of_rod : callable
        ``wrench_of_rod(other_rod) -> ndarray, shape (6,)``: the same method on the same
        points with another rod [N, N m].

    Returns
    -------
    ndarray, shape (6, 6)
        D diag(rel_std^2) D^T [N^2, N^2 m, N^2 m^2]; zeros when every rel_std is 0.
    """
    out = np.zeros((6, 6))
    for key, name in _PARAMETERS.items():
        rel = getattr(rod, key)
        if rel == 0:
            continue
        up = wrench_of_rod(scaled_rod(rod, name, 1 + REL_STEP))
        down = wrench_of_rod(scaled_rod(rod, name, 1 - REL_STEP))
        d = (up - down) / (2 * REL_STEP)  # d wrench / d ln(value)
        out += rel**2 * np.outer(d, d)
    return out
