"""The "model" method of `estimate_tip_wrench`: the Kirchhoff rod model's fit as a `TipWrench`."""

from __future__ import annotations

import numpy as np
import numpy.typing as npt

from rodload._correlated import std_from_covariance
from rodload._errors import PartialShapeError
from rodload._rod import Rod
from rodload._tip_wrench import SingularEstimate, TipWrench, _frozen, _Problem

MODEL_MIN_DEFLECTION = 1e-9
"""Deflection ratio below which the `model` method declines: points on a line to within
1e-9 of the length (exact points of an unbent rod) hold nothing of the force along the rod,
and whether the fit's condition number then lands below `MAX_CONDITION` turns on rounding.
Measured shapes (any noise, any bend) lie decades above it."""


def _model_needs_tip(cover, clamp_position, clamp_direction) -> None:
    """The model fit anchors the rod at its clamp and its last point at s = L: it needs both."""
    if not np.all(cover.at_tip):
        raise PartialShapeError("the model method needs the points up to the tip (it fits the "
                                "rod from its clamp to s = L); the tip may be missing")
    for name, value in (("clamp_position", clamp_position), ("clamp_direction", clamp_direction)):
        if isinstance(value, str):
            raise ValueError(f"{name}: the model method needs the clamp's pose (give it, and "
                             f"fit_clamp=True to refine it), got {value!r}")


def _model_estimate(points: np.ndarray, rod: Rod, gravity: npt.ArrayLike, *, start,
                    window=None, frames=None, clamp_position=None, clamp_direction=None,
                    fit_clamp=False, point_std=None, noise=None, s_start=0.0,
                    point_covariance=None):
    """`estimate_tip_wrench(..., method="model")`: the fit as a `TipWrench`.

    Points on a line (deflection ratio below `MODEL_MIN_DEFLECTION`) and a rank-deficient
    fit (condition above `MAX_CONDITION`) are a `SingularEstimate`; a fit
    that fails the chi-square test is a `TipWrench` with that reason in its `method_flags`
    (and so in `flags`, beside the uncertainty checks every estimate gets). `s_start` is the
    arc length the points start at, from the plausibility check. `start` is called with no
    arguments for the fit's start, a wrench (6,) or None (`_kirchhoff_start` in
    rodload/_estimate.py): `estimate_tip_wrench`'s `kirchhoff`
    estimate when it gives one (`rodload._model_fit` itself knows only the continuation from
    no load).
    """
    from rodload._model_fit import MAX_CONDITION as FIT_MAX_CONDITION
    from rodload._model_fit import fit_rod_model

    if window is not None or frames is not None:
        raise ValueError(f"window, frames: the model method has neither, got window={window!r}, "
                         f"frames={frames!r}")
    P = np.asarray(points, dtype=float)
    chord = P[-1] - P[0]
    unit = chord / max(float(np.linalg.norm(chord)), 1e-300)
    rel = P - P[0]
    off = np.linalg.norm(rel - np.outer(rel @ unit, unit), axis=1).max() / rod.length
    if off < MODEL_MIN_DEFLECTION:
        return SingularEstimate(
            reason=f"straight rod: largest deflection from the base-tip chord is "
                   f"{100 * off:.3g} % of the length, below {100 * MODEL_MIN_DEFLECTION:.0e} "
                   f"%: an unbent shape holds nothing of the force along the rod",
            deflection_ratio=float(off), method="model", window=None)
    fit = fit_rod_model(points, rod, gravity, clamp_position=clamp_position,
                        clamp_direction=clamp_direction, fit_clamp=fit_clamp,
                        point_std=point_std, noise=noise, start=start(),
                        point_covariance=point_covariance,
                        start_name="kirchhoff")
    if not fit.condition < FIT_MAX_CONDITION:
        return SingularEstimate(reason=f"rank-deficient fit: condition number "
                                       f"{fit.condition:.3g} above {FIT_MAX_CONDITION:.0e}",
                                deflection_ratio=float(off), method="model", window=None)
    sh = fit.shape
    sc = np.clip(fit.s, 0.0, rod.length)
    d, m, n = sh.tangents(sc), sh.moments(sc), sh.forces(sc)
    ei = rod.bending_stiffness_at(sc)[:, None]
    # Frenet curvature and torsion of the model: p' = d, p'' = m x d / EI(s),
    # p''' = ((n x d) x d + m x p'') / EI
    p2 = np.cross(m, d) / ei
    p3 = (np.cross(np.cross(n, d), d) + np.cross(m, p2)) / ei
    b = np.cross(d, p2)
    b2 = np.sum(b * b, axis=1)
    kappa = np.sqrt(b2)
    bent = b2 > (1e-12 / rod.length) ** 2
    torsion = np.where(bent, np.sum(b * p3, axis=1) / np.where(bent, b2, 1.0), 0.0)
    if point_covariance is not None:
        point_std = std_from_covariance(point_covariance)
    given = None if noise is None and point_std is None else (
        float(noise) if point_std is None else np.asarray(point_std, dtype=float))
    return _frozen(TipWrench, force=fit.tip_force, moment=fit.tip_moment,
                   residual=float(np.sqrt(np.mean(np.sum(fit.residuals**2, axis=1)))),
                   condition=fit.condition, noise_covariance=fit.covariance,
                   residual_covariance=fit.covariance, curvature=kappa,
                   torsion=torsion, moments=m, used=fit.used, method="model",
                   window=None, frames=None, s_start=float(s_start), at_tip=True,
                   noise=given, method_flags=tuple(fit.flags), fit=fit,
                   point_covariance=point_covariance,
                   _problem=_frozen(_Problem, points=P, rod=rod,
                                    gravity=np.asarray(gravity, dtype=float),
                                    literal_frames=False))
