"""Moment of the rod's own weight on its distal part, paper Eq. (4), in O(n)."""

from __future__ import annotations

import numpy as np
import numpy.typing as npt

from rodload._frames import _HALF, _cross_cf


def selfweight_moments(points: npt.ArrayLike, s: npt.ArrayLike,
                       weight_per_length: npt.ArrayLike) -> np.ndarray:
    """Moment w(s_i) about p(s_i) of the weight of the part [s_i, l], for every point.

    w(s) = integral over [s, l] of (p(u) - p(s)) x q du (paper Eq. (4), q = rho a g), written
    as (P1(s) - p(s) Q0(s)) x q with the suffix integrals P1(s) = int_s^l p du and
    Q0(s) = l - s, both by the trapezoid rule on the samples: O(n), not O(n^2).

    Parameters
    ----------
    points : array_like, shape (..., n, 3)
        Centreline samples ordered from the clamp to the tip [m].
    s : array_like, shape (..., n)
        Arc length of the samples [m].
    weight_per_length : array_like, shape (..., 3)
        q = rho a g, the weight per unit length as a vector in the points' frame [N/m].

    Returns
    -------
    ndarray, shape (..., n, 3)
        w(s_i) [N m]; the last entry (the tip) is zero.
    """
    p = np.asarray(points, dtype=float)
    s = np.asarray(s, dtype=float)
    q = np.asarray(weight_per_length, dtype=float)
    P = np.moveaxis(p, -1, 0)
    qc = np.moveaxis(q, -1, 0)
    qc = qc.reshape(qc.shape + (1,) * (P.ndim - qc.ndim))
    return np.moveaxis(_selfweight_cf(P, s, qc), 0, -1)


def _selfweight_cf(P: np.ndarray, s: np.ndarray, q: np.ndarray) -> np.ndarray:
    """`selfweight_moments` on component-first arrays: P (3, ..., n), s (..., n), q (3, ..., 1).

    Returns w(s_i), shape (3, ..., n) [N m].
    """
    ds = s[..., 1:] - s[..., :-1]
    segment = _HALF * (P[..., 1:] + P[..., :-1]) * ds  # trapezoid of p over each step
    P1 = np.zeros(P.shape)
    P1[..., :-1] = np.add.accumulate(segment[..., ::-1], axis=-1)[..., ::-1]
    Q0 = s[..., -1:] - s
    return _cross_cf(P1 - P * Q0, q)


def _selfweight_mass_cf(P, mass, g):
    """`_selfweight_cf` with a mass a chord: P (3, ..., n), mass (..., n - 1) [kg], g (3,).

    Each chord's mass at its midpoint (a rod whose rho A changes along it: the masses from
    `Rod.mass_from_clamp`). Returns w(s_i), shape (3, ..., n) [N m].
    """
    segment = 0.5 * (P[..., 1:] + P[..., :-1]) * mass
    P1 = np.zeros(P.shape)
    P1[..., :-1] = np.cumsum(segment[..., ::-1], axis=-1)[..., ::-1]
    M = np.zeros(P.shape[1:])
    M[..., :-1] = np.cumsum(mass[..., ::-1], axis=-1)[..., ::-1]
    return _cross_cf(P1 - P * M, np.asarray(g, dtype=float).reshape((3,) + (1,) * (P.ndim - 1)))
