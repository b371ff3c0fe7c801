"""Moment of the rod's own weight on its distal part, paper Eq. (4), in O(n)."""

from __future__ import annotations

import numpy as np
import numpy.typing as npt

from rodload._frames import cross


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
    ds = np.diff(s, axis=-1)[..., None]
    segment = 0.5 * (p[..., 1:, :] + p[..., :-1, :]) * ds  # trapezoid of p over each step
    P1 = np.zeros(p.shape)
    P1[..., :-1, :] = np.cumsum(segment[..., ::-1, :], axis=-2)[..., ::-1, :]
    Q0 = (s[..., -1:] - s)[..., None]
    return cross(P1 - p * Q0, q[..., None, :])
