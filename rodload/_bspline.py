"""The paper's baseline: Frenet frames from a smoothing B-spline's derivatives (Eqs. (6)-(10)).

A quintic smoothing B-spline p(u) is fitted to the points (u the chord-length parameter) with
the smoothing condition sum |p(u_i) - p_i|^2 <= s, s = 3 n sigma^2, sigma the noise level per
coordinate. When sigma is not given it is estimated from the data: the sixth differences of
equally spaced samples of a smooth curve are tiny (h^6 p^(6)), while for independent noise
they have variance 924 sigma^2; sigma = 1.4826 median|Delta^6 p| / sqrt(924), a robust
(median absolute deviation) estimate.

Then t = p'/|p'| (Eq. (6)), b = p' x p'' / |p' x p''| (Eqs. (7)-(8)), n = b x t,
kappa = |p' x p''| / |p'|^3 (Eq. (9)) and tau = (p' x p'') . p''' / |p' x p''|^2 (Eq. (10),
the usual closed form of |b'| with its sign). As in the paper the curvature is >= 0 and the
frame flips at inflections; kappa b, hence Eq. (11), does not depend on that.
"""

from __future__ import annotations

import warnings

import numpy as np
import numpy.typing as npt
from scipy.interpolate import make_splprep

from rodload._frames import Frames, arc_length, cross, dot

SPLINE_DEGREE = 5


def noise_level(points: npt.ArrayLike) -> np.ndarray:
    """Robust estimate of the noise standard deviation per coordinate.

    Parameters
    ----------
    points : array_like, shape (..., n, 3)
        Samples, about equally spaced along the curve [m]; n >= 7.

    Returns
    -------
    ndarray, shape (...)
        sigma [m], from the median absolute sixth difference.
    """
    p = np.asarray(points, dtype=float)
    d6 = np.diff(p, n=6, axis=-2)
    flat = np.abs(d6).reshape(*d6.shape[:-2], -1)
    return 1.4826 * np.median(flat, axis=-1) / np.sqrt(924.0)


def frames_from_bspline(points: npt.ArrayLike, noise: float | None = None) -> Frames:
    """Frenet frames, curvature and torsion from a smoothing B-spline.

    Parameters
    ----------
    points : array_like, shape (..., n, 3)
        Centreline samples ordered along the rod [m]; n >= 7.
    noise : float, optional
        Noise standard deviation per coordinate [m]; estimated by `noise_level` if None.

    Returns
    -------
    Frames
        Estimates at every point (none trimmed); a batch is a loop over shapes.

    References
    ----------
    Paper Eqs. (6)-(10); Dierckx's smoothing criterion as in scipy.interpolate.make_splprep.
    """
    p = np.asarray(points, dtype=float)
    n = p.shape[-2]
    if n < SPLINE_DEGREE + 2:
        raise ValueError(f"frames_from_bspline: expected at least {SPLINE_DEGREE + 2} points, "
                         f"got {n}")
    flat = p.reshape(-1, n, 3)
    sig = noise_level(flat) if noise is None else np.full(len(flat), float(noise))
    s = arc_length(flat)
    out = np.empty((len(flat), 5, n, 3))
    for j, (shape, uj, sj) in enumerate(zip(flat, s, sig, strict=True)):
        u = uj / uj[-1]
        with warnings.catch_warnings():
            # FITPACK warns when it cannot meet sum = s exactly and returns its closest spline;
            # that spline is what the baseline uses.
            warnings.simplefilter("ignore", RuntimeWarning)
            spl, _ = make_splprep(shape.T, u=u, k=SPLINE_DEGREE, s=3 * n * sj**2)
        for order in range(1, 4):
            out[j, order - 1] = spl(u, nu=order).T / uj[-1] ** order  # d/ds, not d/du
    d1, d2, d3 = out[:, 0], out[:, 1], out[:, 2]
    c = cross(d1, d2)
    c2 = dot(c, c)
    speed = np.linalg.norm(d1, axis=-1)
    t = d1 / speed[..., None]  # paper Eq. (6)
    # On a straight stretch p' x p'' = 0: the normal, binormal and torsion are undefined (NaN).
    with np.errstate(invalid="ignore", divide="ignore"):
        b = c / np.sqrt(c2)[..., None]  # Eqs. (7)-(8)
        tau = dot(c, d3) / c2  # Eq. (10)
    nrm = cross(b, t)
    kappa = np.sqrt(c2) / speed**3  # Eq. (9)
    shape = p.shape
    return Frames(s=s.reshape(shape[:-1]), tangent=t.reshape(shape), normal=nrm.reshape(shape),
                  binormal=b.reshape(shape), curvature=kappa.reshape(shape[:-1]),
                  torsion=tau.reshape(shape[:-1]), used=np.arange(n))
