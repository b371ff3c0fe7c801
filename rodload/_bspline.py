"""The paper's baseline: Frenet frames from a smoothing B-spline's derivatives (Eqs. (6)-(10)).

Method
------
A penalised quintic smoothing spline (O'Sullivan 1986; Eilers & Marx 1996) on a FIXED basis,
the same for every shape of n points: the parameter u_i = i / (n - 1), quintic B-splines with
interior knots at the data sites u_5 .. u_{n-6} (K = n - 4 basis functions; one quintic
polynomial, K = 6, for n < 11), and coefficients that minimise

    sum_i |p(u_i) - p_i|^2 + lambda int_0^1 |p'''(u)|^2 du      (PENALTY_ORDER = 3),

the classical quintic smoothing spline's criterion (degree 2 m - 1 = 5 for the m-th
derivative; Reinsch 1967) on this basis. The penalty weight lambda of each shape follows from
the noise level by the discrepancy principle (Reinsch 1967; the smoothing condition of
Dierckx's FITPACK): sum_i |p(u_i) - p_i|^2 = s, s = 3 n sigma^2, sigma the noise standard
deviation per coordinate (given, or `noise_level`). RSS(lambda) increases from RSS(0), the
least-squares spline, to RSS(inf), the least-squares quadratic (the penalty's null space).
When RSS(inf) <= s that limit is taken; when RSS(0) >= s (for instance sigma = 0) lambda = 0.

Choices (measured on the test helix and arc, on the simulated rods of
tests/test_estimate_groundtruth.py and on the study's Fig. 9 cantilever): with n basis
functions (an interpolating spline at lambda = 0) the ends are fragile: a noise-free helix,
whose own sixth differences read as sigma = 3e-10 m, lost 0.7 % of its torsion at the end
points; dropping the four knots next to the ends removes the end-localised modes (noise-free
helix: curvature 9e-5, torsion 6e-4). A fourth-derivative penalty (m = 4) gives better noisy
planar tip forces (7.4 % mean error against 22 % at 20 um) but torsion noise where the
curvature vanishes (the tip of a tip-loaded cantilever): the Fig. 9 internal moments carry
GJ tau t, mean error 220 mN m against 110 mN m for m = 3 (200 seeds, 20 um); m = 3 is kept,
the canonical choice. A difference penalty on the coefficients (Eilers & Marx's own choice)
was much worse at the ends here because the end knots are not equally spaced.

Computation
-----------
Everything that depends on n only is computed once per n and cached (read-only arrays): the
design matrix B and its derivatives B', B'', B''' at the u_i, and the Demmler-Reinsch basis.
With B^T B = R^T R and whitened coefficients v = R c, the penalty is |M v|^2; the quadratics
(the null space, d_j = 0) are taken exactly, and the rest of the basis and its eigenvalues d_j
(1e3 to 1e11 at n = 50) come from the SVD of M on their complement (an eigenproblem of
R^-T P R^-1 mixed the null space with the smoothest modes: 2e-6 for m = 4). In
that basis, with z = Q^T p (Q = B R^-1 U, orthonormal columns), the smoothed coefficients are
z_j / (1 + lambda d_j) and

    RSS(lambda) = RSS(0) + sum_j (lambda d_j / (1 + lambda d_j))^2 |z_j|^2.

Per call: one matrix product over all shapes gives z, the least-squares residual (RSS(0)),
the chords and the sixth differences; lambda is found for all shapes at once (RSS on a grid
of ln lambda, step 0.25, by one matrix product; a start by linear interpolation of ln RSS;
two Newton steps on ln RSS(ln lambda): RSS = s to 3e-10 relative, measured on 2200 shapes);
a second product gives p', p'', p''' at the points. Batches of more than 128 shapes go in
chunks of 128. The BLAS kernel of a product depends on the batch size, so a shape's numbers
depend on its batch at the rounding level; the derivatives amplify that by ~1e5 where the
spline is not smoothed (lambda = 0): a batch equals a loop of single calls to 1e-12 on
smoothed shapes, to ~1e-11 (torsion) on exact ones.

The noise level, when not given, is estimated from the data: the sixth differences of equally
spaced samples of a smooth curve are tiny (h^6 p^(6)), while for independent noise they have
variance 924 sigma^2; sigma = 1.4826 median|Delta^6 p| / sqrt(924), a robust (median absolute
deviation) estimate.

Frames (paper Eqs. (6)-(10), written for any regular parameter u, since t, n, b, kappa and tau
do not depend on the parameterisation): t = p'/|p'| (Eq. (6)), b = p' x p'' / |p' x p''|
(Eqs. (7)-(8)), n = b x t, kappa = |p' x p''| / |p'|^3 (Eq. (9)) and
tau = (p' x p'') . p''' / |p' x p''|^2 (Eq. (10), the closed form of |b'| with its sign).
As in the paper the curvature is >= 0 and the frame flips at inflections; kappa b, hence
Eq. (11), does not depend on that.
"""

from __future__ import annotations

from functools import lru_cache
from typing import NamedTuple

import numpy as np
import numpy.typing as npt
from scipy.interpolate import BSpline
from scipy.linalg import solve_triangular

from rodload._frames import Frames

SPLINE_DEGREE = 5
PENALTY_ORDER = 3
"""Order m of the derivative in the roughness penalty int |p^(m)(u)|^2 du."""
_GRID_STEP = 0.25  # spacing of the ln(lambda) grid that brackets the root
_NEWTON_STEPS = 2  # from the grid's start: RSS within 3e-10 relative (measured)
_CHUNK = 128  # shapes per vectorised pass
_PAIR = np.array([0, 1])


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


class _Smoother(NamedTuple):
    """What the smoothing spline of n points needs, computed once per n (read-only arrays)."""

    n_basis: int  # K = max(n - 4, 6)
    zmap: np.ndarray  # (3 n - 7, n): rows [:K] give the Demmler-Reinsch coordinates z of the
    # points, rows [K:n] their coordinates in the residual space (squared norm: RSS(0)),
    # rows [n:2n-1] their first differences (the chords), rows [2n-1:] their sixth differences
    fit: np.ndarray  # (n, K): the spline at the u_i from the DR coefficients (Q)
    deriv: np.ndarray  # (3 n, K): p', p'', p''' at the u_i from the DR coefficients
    d: np.ndarray  # (K, 1): penalty eigenvalues, ascending; the first PENALTY_ORDER are 0
    dinv: np.ndarray  # (K - m,): 1 / d_j of the penalised components
    grid_x: np.ndarray  # (G,): ln(lambda) grid
    grid_a2: np.ndarray  # (K - m, G): (lambda d_j / (1 + lambda d_j))^2 on the grid
    bracket: np.ndarray  # (G + 1,): the grid interval of the root from the count below it


def _products(A: np.ndarray, X: np.ndarray) -> np.ndarray:
    """A @ X[b] for every shape b of X (B, r, c) as one matrix product, shape (B, rows of A, c).

    One product over all shapes runs at BLAS speed; the kernel, hence the rounding, depends on
    the batch size, so a shape's results depend on its batch at the rounding level, which the
    spline's derivatives amplify (see `frames_from_bspline`).
    """
    nb, r, c = X.shape
    return (A @ X.transpose(1, 0, 2).reshape(r, nb * c)).reshape(len(A), nb, c).transpose(1, 0, 2)


def _readonly(a: np.ndarray) -> np.ndarray:
    a = np.ascontiguousarray(a)
    a.setflags(write=False)
    return a


@lru_cache(maxsize=16)
def _smoother(n: int) -> _Smoother:
    """Design matrices and Demmler-Reinsch basis of the smoothing spline of n points."""
    k, m = SPLINE_DEGREE, PENALTY_ORDER
    u = np.linspace(0.0, 1.0, n)
    knots = np.r_[np.zeros(k + 1), u[5:n - 5], np.ones(k + 1)]
    K = len(knots) - k - 1
    basis = BSpline(knots, np.eye(K), k)
    B = [basis(u, nu=r) for r in range(4)]  # (n, K) each: d^r B_j / du^r at the u_i
    R = np.linalg.cholesky(B[0].T @ B[0]).T  # B^T B = R^T R
    Rinv = solve_triangular(R, np.eye(K))
    # Whitened coefficients v = R c (|B c| = |v|). The penalty's null space, the polynomials
    # of degree < m, is taken exactly, not as the near-zero eigenvalues of an eigenproblem
    # whose eigenvalues span 10 decades (that mixes it with the smoothest penalised modes).
    poly = np.linalg.lstsq(B[0], u[:, None] ** np.arange(m), rcond=None)[0]
    N = np.linalg.qr(R @ poly, mode="complete")[0]  # [:, :m] null space, [:, m:] the rest
    # penalty int |p^(m)|^2 du = |M v|^2, M = sqrt(w) B^(m) R^-1, exact by Gauss-Legendre
    xg, wg = np.polynomial.legendre.leggauss(k + 1)
    edges = np.unique(knots)
    lo, hi = edges[:-1, None], edges[1:, None]
    xq = ((lo + hi) / 2 + (hi - lo) / 2 * xg).ravel()
    wq = ((hi - lo) / 2 * wg).ravel()
    M = np.sqrt(wq)[:, None] * basis(xq, nu=m) @ Rinv @ N[:, m:]
    # Demmler-Reinsch: the SVD of M (more accurate than an eigenproblem of M^T M)
    sv, V = np.linalg.svd(M, full_matrices=False)[1:]
    d = np.r_[np.zeros(m), sv[::-1] ** 2]
    T = Rinv @ np.concatenate([N[:, :m], N[:, m:] @ V[::-1].T], axis=1)  # DR -> spline coefs
    Q = B[0] @ T  # (n, K), orthonormal columns
    eye = np.eye(n)
    zmap = np.concatenate([Q.T, np.linalg.qr(Q, mode="complete")[0][:, K:].T,
                           np.diff(eye, axis=0), np.diff(eye, n=6, axis=0)])
    deriv = np.concatenate([B[r] @ T for r in (1, 2, 3)])
    # ln(lambda) grid: lambda d_j from 1e-4 (RSS - RSS(0) ~ lambda^2 there) at the largest d_j
    # to 1e4 (RSS(inf) - RSS ~ 1 / lambda) at the smallest positive one
    free = d[m:]
    x0, x1 = np.log(1e-4 / free[-1]), np.log(1e4 / free[0])
    G = int(np.ceil((x1 - x0) / _GRID_STEP)) + 1
    grid_x = np.linspace(x0, x1, G)
    e = np.exp(grid_x)[None, :] * free[:, None]
    return _Smoother(n_basis=K, zmap=_readonly(zmap), fit=_readonly(Q), deriv=_readonly(deriv),
                     d=_readonly(d[:, None]), dinv=_readonly(1.0 / free),
                     grid_x=_readonly(grid_x), grid_a2=_readonly((e / (1 + e)) ** 2),
                     bracket=_readonly(np.clip(np.arange(G + 1) - 1, 0, G - 2)))


def _penalty_weight(Z: np.ndarray, target: np.ndarray, sm: _Smoother) -> np.ndarray:
    """ln(lambda) with sum_j (lambda d_j / (1 + lambda d_j))^2 Z_j = target, per shape.

    Z, shape (B, K - m): squared norms of the penalised DR coefficients of B shapes; target,
    shape (B,): RSS(lambda) - RSS(0) wanted, strictly between 0 and Z.sum(1) (the caller takes
    the two limits).
    """
    gx = sm.grid_x
    F = Z @ sm.grid_a2  # RSS - RSS(0) on the grid, (B, G), increasing along the grid
    lt = np.log(target)
    below = (F < target[:, None]).sum(axis=1)
    lo = sm.bracket[below]  # the grid interval [lo, lo + 1] that holds the root
    l_lo, l_hi = np.log(F[np.arange(len(target))[:, None], lo[:, None] + _PAIR]).T
    # start: linear interpolation of ln RSS in ln lambda between the bracketing grid points;
    # below the grid, where RSS - RSS(0) ~ lambda^2, it extrapolates with that slope
    x = gx[lo] + (gx[1] - gx[0]) * (lt - l_lo) / (l_hi - l_lo)
    if below.max() == len(gx):  # above the grid: RSS(inf) - RSS ~ C / lambda
        above = below == len(gx)
        total = Z.sum(axis=1)
        gap = np.where(above, total - F[:, -1], 1.0) / np.where(above, total - target, 1.0)
        x = np.where(above, gx[-1] + np.log(gap), x)
    y = -x
    for _ in range(_NEWTON_STEPS):  # Newton on ln f(ln lambda) = ln target
        q = sm.dinv * np.exp(y)[:, None]  # 1 / (lambda d_j)
        a = 1.0 / (1.0 + q)  # lambda d_j / (1 + lambda d_j); d a / d ln(lambda) = a (1 - a)
        aa = a * a
        f = np.vecdot(aa, Z)
        half_fp = np.vecdot(aa * (q * a), Z)  # 1 - a = q a
        y += (np.log(f) - lt) * f / (2.0 * half_fp)
    return -y


def _smooth(zall: np.ndarray, noise: float | np.ndarray | None, sm: _Smoother,
            penalty: np.ndarray | None = None) -> tuple:
    """Smoothed DR coefficients w (B, K, 3) and penalty weights lambda (B,), 0 to inf.

    zall, shape (B, 3 n - 7, 3): zmap times the points of B shapes; noise: None, one sigma or
    one a shape (B,) [m]; penalty: lambda (B,) given, instead of chosen from the noise.
    """
    nb, n = len(zall), sm.zmap.shape[1]
    K, m = sm.n_basis, PENALTY_ORDER
    z = zall[:, :K]  # Demmler-Reinsch coefficients
    if penalty is not None:
        lam = np.broadcast_to(np.asarray(penalty, dtype=float), (nb,))
        factor = np.ones((nb, K, 1))
        with np.errstate(divide="ignore", invalid="ignore"):
            factor[:, m:] = np.where(np.isinf(lam)[:, None, None], 0.0,
                                     1.0 / (1.0 + lam[:, None, None] * sm.d[m:]))
        return z * factor, lam
    rss0 = np.vecdot(zall[:, K:n], zall[:, K:n]).sum(axis=1)  # RSS(0): least-squares residual
    if noise is None:  # as `noise_level`: the median absolute sixth difference
        d6 = np.abs(zall[:, 2 * n - 1:]).reshape(nb, -1)
        half = d6.shape[1] // 2
        if d6.shape[1] % 2:
            med = np.partition(d6, half, axis=1)[:, half]
        else:
            part = np.partition(d6, (half - 1, half), axis=1)
            med = (part[:, half - 1] + part[:, half]) / 2
        sigma = 1.4826 * med / np.sqrt(924.0)
    else:
        sigma = np.broadcast_to(np.asarray(noise, dtype=float), (nb,))
    target = 3.0 * n * sigma**2 - rss0  # discrepancy s = 3 n sigma^2, less RSS(0)
    Z = np.vecdot(z[:, m:], z[:, m:])  # (nb, K - m)
    total = Z.sum(axis=1)  # RSS(inf) - RSS(0): the null-space fit
    solve = (target > 0.0) & (total > target)
    # shrinkage 1 / (1 + lambda d_j) of the DR coefficients: 1 for lambda = 0 (target <= 0),
    # the null space only for lambda -> infinity (total <= target)
    if solve.all():
        lam = np.exp(_penalty_weight(Z, target, sm))
        return z / (1.0 + lam[:, None, None] * sm.d), lam
    lam = np.where(total <= target, np.inf, 0.0)
    factor = np.ones((nb, K, 1))
    factor[total <= target, m:] = 0.0
    if solve.any():
        lam[solve] = np.exp(_penalty_weight(Z[solve], target[solve], sm))
        factor[solve] = 1.0 / (1.0 + lam[solve, None, None] * sm.d)
    return z * factor, lam


def _smoothing_fit(points: npt.ArrayLike, noise: float | None = None) -> tuple:
    """The fitted spline at the points, shape (B, n, 3) [m], and lambda, shape (B,) (tests)."""
    p = np.asarray(points, dtype=float)
    flat = p.reshape(-1, p.shape[-2], 3)
    sm = _smoother(flat.shape[1])
    w, lam = _smooth(_products(sm.zmap, flat), noise, sm)
    return _products(sm.fit, w), lam


def frames_from_bspline(points: npt.ArrayLike, noise: float | None = None, *,
                        penalty: npt.ArrayLike | None = None) -> Frames:
    """Frenet frames, curvature and torsion from a penalised smoothing B-spline.

    A quintic B-spline on fixed knots (parameter u_i = i / (n - 1)) is fitted to every shape
    with the roughness penalty lambda int |p'''(u)|^2 du; lambda is chosen per shape by the
    discrepancy principle sum_i |p(u_i) - p_i|^2 = 3 n sigma^2, or takes its limit where that
    equation has no root (lambda = 0, the least-squares spline, when even that misses by more;
    lambda -> infinity, the least-squares quadratic, when that is close enough). The frames follow
    from the spline's first three derivatives at the points (module docstring).

    Parameters
    ----------
    points : array_like, shape (..., n, 3)
        Centreline samples ordered along the rod [m]; n >= 7.
    noise : float or array_like of shape (...), optional
        Noise standard deviation per coordinate, sigma [m], one value or one a shape;
        estimated per shape as `noise_level` does if None.
    penalty : float or array_like of shape (...), optional
        The penalty weight lambda itself (one value or one a shape), instead of choosing it
        from the noise: the spline is then linear in the points (`TipWrench.covariance`
        propagates the noise through it).

    Returns
    -------
    Frames
        Estimates at every point (none trimmed, ``used = arange(n)``): ``s``, shape (..., n),
        the chord arc length [m]; ``tangent``, ``normal``, ``binormal``, shape (..., n, 3),
        unit vectors in the points' frame; ``curvature`` >= 0 and ``torsion``, shape (..., n)
        [1/m]. Normal, binormal and torsion are NaN where p' x p'' = 0 (a straight stretch).
        Every shape of a batch is fitted on its own: a batch equals a loop of single calls
        (to rounding, see the module docstring).

    Raises
    ------
    ValueError
        With fewer than 7 points.

    References
    ----------
    Paper Eqs. (6)-(10). P. H. C. Eilers and B. D. Marx, "Flexible smoothing with B-splines
    and penalties", Statistical Science 11(2), 1996 (penalised B-splines on a fixed basis);
    F. O'Sullivan, "A statistical perspective on ill-posed inverse problems", Statistical
    Science 1(4), 1986 (the integrated squared derivative as the penalty);
    C. H. Reinsch, "Smoothing by spline functions", Numerische Mathematik 10, 1967 (the
    discrepancy condition sum |p(u_i) - p_i|^2 = s and the Demmler-Reinsch basis).
    """
    return _bspline_frames(points, noise, penalty)[0]


def _bspline_frames(points, noise=None, penalty=None) -> tuple:
    """`frames_from_bspline` and the penalty weights lambda it used, shape (...)."""
    p = np.asarray(points, dtype=float)
    n = p.shape[-2]
    if n < SPLINE_DEGREE + 2:
        raise ValueError(f"frames_from_bspline: expected at least {SPLINE_DEGREE + 2} points, "
                         f"got {n}")
    shape = p.shape
    flat = p.reshape(-1, n, 3)
    nb = len(flat)
    sm = _smoother(n)
    if noise is not None:
        noise = np.broadcast_to(np.asarray(noise, dtype=float), shape[:-2]).reshape(nb)
    if penalty is not None:
        penalty = np.broadcast_to(np.asarray(penalty, dtype=float), shape[:-2]).reshape(nb)

    def part(a, i):
        return None if a is None else a[i:i + _CHUNK]

    if nb <= _CHUNK:
        res = _frames_chunk(flat, noise, sm, penalty)
    else:  # in chunks that keep the temporaries in cache; shapes are independent
        res = tuple(np.empty((nb,) + a.shape[1:]) for a in _frames_chunk(
            flat[:1], part(noise, 0), sm, part(penalty, 0)))
        for i in range(0, nb, _CHUNK):
            for whole, part_res in zip(res, _frames_chunk(flat[i:i + _CHUNK], part(noise, i), sm,
                                                          part(penalty, i)), strict=True):
                whole[i:i + _CHUNK] = part_res
    s, t, nrm, b, kappa, tau, lam = res
    vec, sca = shape[:-2] + (n, 3), shape[:-2] + (n,)
    return Frames(s=s.reshape(sca), tangent=t.reshape(vec), normal=nrm.reshape(vec),
                  binormal=b.reshape(vec), curvature=kappa.reshape(sca),
                  torsion=tau.reshape(sca), used=np.arange(n)), lam.reshape(shape[:-2])


def _frames_chunk(flat: np.ndarray, noise: np.ndarray | None, sm: _Smoother,
                  penalty: np.ndarray | None = None) -> tuple:
    """`frames_from_bspline` of shapes flat (B, n, 3): s, t, n, b, kappa, tau, lambda."""
    nb, n = flat.shape[:2]
    zall = _products(sm.zmap, flat)  # (nb, 3 n - 7, 3)
    s = np.zeros((nb, n))  # chord arc length, as `arc_length`
    np.cumsum(np.sqrt(np.vecdot(zall[:, n:2 * n - 1], zall[:, n:2 * n - 1])), axis=1,
              out=s[:, 1:])
    w, lam = _smooth(zall, noise, sm, penalty)
    # d^r p / du^r at the points, r = 1, 2, 3, each (nb, n, 3)
    w2 = w.transpose(1, 0, 2).reshape(sm.n_basis, 3 * nb)
    d1, d2, d3 = (sm.deriv @ w2).reshape(3, n, nb, 3).transpose(0, 2, 1, 3)
    a0, a1, a2 = d1[..., 0], d1[..., 1], d1[..., 2]
    b0, b1, b2 = d2[..., 0], d2[..., 1], d2[..., 2]
    c = np.stack([a1 * b2 - a2 * b1, a2 * b0 - a0 * b2, a0 * b1 - a1 * b0], axis=-1)  # p' x p''
    c2 = np.vecdot(c, c)
    speed2 = np.vecdot(d1, d1)
    speed = np.sqrt(speed2)
    cn = np.sqrt(c2)
    t = d1 / speed[..., None]  # paper Eq. (6)
    # n = b x t = (p' x p'') x p' / (|p' x p''| |p'|) = (|p'|^2 p'' - (p' . p'') p') / ...
    nrm = speed2[..., None] * d2 - np.vecdot(d1, d2)[..., None] * d1
    # On a straight stretch p' x p'' = 0: the normal, binormal and torsion are undefined (NaN).
    with np.errstate(invalid="ignore", divide="ignore"):
        b = c / cn[..., None]  # Eqs. (7)-(8)
        nrm /= (cn * speed)[..., None]
        tau = np.vecdot(c, d3) / c2  # Eq. (10)
    kappa = cn / (speed2 * speed)  # Eq. (9)
    return s, t, nrm, b, kappa, tau, lam
