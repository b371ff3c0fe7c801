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

import copy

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
    out = copy.copy(rod)
    object.__setattr__(out, name, getattr(rod, name) * factor)
    return out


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


def wrench_with_rod(estimate, rod: Rod) -> np.ndarray:
    """The same method on the same points as `estimate` (a TipWrench), with another rod.

    "model" is refitted from the estimate's wrench with the same noise (or covariance), the
    clamp held at the fitted pose (fitted or given); the curvature methods rerun on the
    same frames' settings. Returns shape (6,) [N, N m].
    """
    from rodload._estimate import _checked, _solve_chunk, _spline_noise

    pb = estimate._need_problem()
    if estimate.method == "model":
        from rodload._model_fit import fit_rod_model

        fit = estimate.fit
        if estimate.point_covariance is not None:
            given = {"point_covariance": estimate.point_covariance}
        elif estimate.noise is None:
            given = {}
        elif np.ndim(estimate.noise) == 0:
            given = {"noise": estimate.noise}
        else:
            given = {"point_std": estimate.noise}
        return fit_rod_model(pb.points, rod, pb.gravity, clamp_position=fit.clamp_position,
                             clamp_direction=fit.clamp_direction, start=estimate.wrench,
                             **given).wrench
    P = pb.points.T[:, None, :].copy()
    return _solve_chunk(_checked(P), rod, pb.gravity, estimate.method, estimate.window,
                        pb.literal_frames, _spline_noise(estimate.method, [estimate.noise])
                        )[1].wrench[0]
