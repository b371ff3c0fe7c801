"""The paper's baseline: Frenet frames from a smoothing B-spline's derivatives (Eqs. (6)-(10)).

Method
------
A penalised quintic smoothing spline (O'Sullivan 1986; Eilers & Marx 1996) on a FIXED basis,
the same for every shape of n points: the parameter u_i = i / (n - 1), quintic B-splines with
interior knots at the data sites u_5 .. u_{n-6} (K = n - 4 basis functions; one quintic
polynomial, K = 6, for n < 11; above MAX_BASIS + 4 points, K = MAX_BASIS with equally spaced
knots, as R's smooth.spline thins its knots for long series), and coefficients that minimise

    sum_i |p(u_i) - p_i|^2 + lambda int_0^1 |p'''(u)|^2 du      (PENALTY_ORDER = 3),

the classical quintic smoothing spline's criterion (degree 2 m - 1 = 5 for the m-th
derivative; Reinsch 1967) on this basis, one lambda for the three coordinates (the fit does
not depend on the orientation of the points' frame). With T(lambda) the trace of the hat
matrix (the effective number of parameters), lambda minimises

- without a noise level: generalised cross-validation (Craven & Wahba 1979),
  GCV(lambda) = RSS(lambda) / (n - T(lambda))^2, which needs no noise estimate;
- with a noise level sigma per coordinate: the unbiased risk estimate (Mallows' C_L),
  RSS(lambda) + 6 sigma^2 T(lambda) (three coordinates); sigma = 0 gives lambda = 0, the
  least-squares spline.

Both limits are candidates: lambda = 0 (T = K) and lambda -> infinity, the least-squares
quadratic (the penalty's null space, T = m). Why this smoother and not
`scipy.interpolate.make_smoothing_spline` (cubic, natural: p'' = 0, hence zero curvature, at
the clamp, and a piecewise-constant p''' for the torsion) or FITPACK's `make_splprep` (the
smoothing condition RSS = s from the noise level): docs/estimator.md, "B-spline baseline".

Computation
-----------
Everything that depends on n only is computed once per n and cached (read-only arrays): the
design matrix B and its derivatives B', B'', B''' at the u_i, and the Demmler-Reinsch basis.
With B^T B = R^T R and whitened coefficients v = R c, the penalty is |M v|^2; the quadratics
(the null space, d_j = 0) are taken exactly, and the rest of the basis and its eigenvalues d_j
(1e3 to 1e11 at n = 50) come from the SVD of M on their complement. In that basis, with
z = Q^T p (Q = B R^-1 U, orthonormal columns), the smoothed coefficients are
z_j / (1 + lambda d_j), and

    RSS(lambda) = RSS(0) + sum_j (lambda d_j / (1 + lambda d_j))^2 |z_j|^2,
    T(lambda) = sum_j 1 / (1 + lambda d_j),

so the criterion of every shape of a batch on a grid of ln lambda (step 0.25) is one matrix
product; its derivative on the grid (another product) brackets the minimum in one grid
interval, where Newton steps from the root of a cubic Hermite interpolant of the derivative
find its root to 3e-14 in ln lambda, all shapes at once. Up to MAX_BASIS + 4 points the maps
from the points to z, RSS(0) and the chords, and from the coefficients to p', p'', p''' at
the points, are dense (n x n) matrices, one product per batch; above, B and its derivatives
are sparse (six B-splines are non-zero at a point; the derivatives by the B-spline derivative
recurrence), so time and memory are O(n K) a shape with K <= MAX_BASIS. Batches of more than
128 shapes go in chunks of 128 (fewer for long shapes). The BLAS kernel of a product depends
on the batch size, so a shape's numbers depend on its batch at the rounding level; the
derivatives amplify that by ~1e5 where the spline is not smoothed (lambda = 0).

`noise_level` estimates sigma from the data: the sixth differences of equally spaced samples of
a smooth curve are tiny (h^6 p^(6)), while for independent noise they have variance
924 sigma^2; sigma = 1.4826 median|Delta^6 p| / sqrt(924), a robust (median absolute
deviation) estimate.

Frames (paper Eqs. (6)-(10), written for any regular parameter u, since t, n, b, kappa and tau
do not depend on the parameterisation): t = p'/|p'| (Eq. (6)), b = p' x p'' / |p' x p''|
(Eqs. (7)-(8)), n = b x t, kappa = |p' x p''| / |p'|^3 (Eq. (9)) and
tau = (p' x p'') . p''' / |p' x p''|^2 (Eq. (10), the closed form of |b'| with its sign).
As in the paper the curvature is >= 0 and the frame flips at inflections; kappa b, hence
Eq. (11), does not depend on that.
"""

from __future__ import annotations

import math
from functools import lru_cache
from typing import NamedTuple

import numpy as np
import numpy.typing as npt
from scipy import sparse
from scipy.interpolate import BSpline
from scipy.linalg import solve_triangular
from scipy.ndimage import correlate1d

from rodload._frames import Frames

SPLINE_DEGREE = 5
PENALTY_ORDER = 3
"""Order m of the derivative in the roughness penalty int |p^(m)(u)|^2 du."""
MAX_BASIS = 400
"""Most B-splines in the basis: n - 4 (knots at the data sites) up to n = MAX_BASIS + 4 points,
MAX_BASIS (equally spaced knots) above, where the sparse design matrix is used."""
_GRID_STEP = 0.25  # spacing of the ln(lambda) grid that brackets the minimum
_ROOT_STEPS = 2  # Newton steps from the Hermite start: ln lambda to 3e-14 (measured)
_HERMITE_STEPS = 2  # Newton steps on the Hermite cubic for the start
_CHUNK = 128  # shapes per vectorised pass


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
    n = p.shape[-2]
    # The sixth differences as one correlation (np.diff(n=6) makes six passes), and the median
    # from a sort (numpy's vectorised sort beats its partition on rows this short): together
    # 2.7 times faster than np.median(np.diff(...)) on a batch of 4000 shapes of 50 points.
    d6 = correlate1d(p, _SIXTH_DIFFERENCE, axis=-2, mode="constant")[..., 3:n - 3, :]
    flat = np.sort(np.abs(d6).reshape(*d6.shape[:-2], -1), axis=-1)
    m = flat.shape[-1]
    median = 0.5 * (flat[..., (m - 1) // 2] + flat[..., m // 2])
    return 1.4826 * median / np.sqrt(924.0)


_SIXTH_DIFFERENCE = np.array([1.0, -6.0, 15.0, -20.0, 15.0, -6.0, 1.0])  # sum of squares 924


def _knots(n: int) -> np.ndarray:
    """Clamped quintic knots for n points.

    Interior knots at u_5 .. u_{n-6}, or MAX_BASIS - 6 equally spaced ones when that would
    give more than MAX_BASIS B-splines.
    """
    k = SPLINE_DEGREE
    if n - 4 <= MAX_BASIS:
        interior = np.linspace(0.0, 1.0, n)[5:n - 5]
    else:
        interior = np.linspace(0.0, 1.0, MAX_BASIS - 4)[1:-1]
    return np.r_[np.zeros(k + 1), interior, np.ones(k + 1)]


def _criterion(rss: np.ndarray, trace: np.ndarray, n: int, sigma: float | None) -> np.ndarray:
    """GCV (sigma None) or the unbiased risk estimate of fits with RSS and trace T."""
    if sigma is None:
        return rss / (n - trace) ** 2
    return rss + 6.0 * sigma**2 * trace


def _readonly(a: np.ndarray) -> np.ndarray:
    a = np.ascontiguousarray(a)
    a.setflags(write=False)
    return a


class _Basis(NamedTuple):
    """The Demmler-Reinsch basis of the penalised spline on given knots (read-only arrays)."""

    n_basis: int  # K
    from_dr: np.ndarray  # (K, K): spline coefficients from DR coefficients (T)
    d: np.ndarray  # (K, 1): penalty eigenvalues, ascending; the first PENALTY_ORDER are 0
    free: np.ndarray  # (K - m,): d_j of the penalised components
    grid_x: np.ndarray  # (G,): ln(lambda) grid
    grid_a2: np.ndarray  # (K - m, G): (lambda d_j / (1 + lambda d_j))^2 on the grid
    grid_trace: np.ndarray  # (G,): T(lambda) on the grid
    trace_all: np.ndarray  # (G + 2,): T at lambda = 0, on the grid and at lambda = infinity
    grid_a2f: np.ndarray  # (K - m, G): a^2 f (f = 1 - a): half d a^2 / d ln(lambda)
    grid_a2ff: np.ndarray  # (K - m, G): a^2 f (2 f - a): half d (a^2 f) / d ln(lambda)
    grid_dtrace: np.ndarray  # (G,): d T / d ln(lambda) on the grid
    grid_d2trace: np.ndarray  # (G,): d^2 T / d ln(lambda)^2 on the grid


def _demmler_reinsch(knots: np.ndarray, gram: np.ndarray, poly: np.ndarray) -> _Basis:
    """DR basis from the Gram matrix B^T B of the design and the null space's coefficients.

    With B^T B = R^T R and whitened coefficients v = R c (|B c| = |v|) the penalty is
    |M v|^2. Its null space, the polynomials of degree < m (coefficients `poly`, (K, m)), is
    taken exactly, not as the near-zero eigenvalues of an eigenproblem whose eigenvalues span
    ten decades (that mixes it with the smoothest penalised modes); the rest comes from the
    SVD of M on its complement (more accurate than an eigenproblem of M^T M).
    """
    k, m = SPLINE_DEGREE, PENALTY_ORDER
    K = len(gram)
    R = np.linalg.cholesky(gram).T
    Rinv = solve_triangular(R, np.eye(K))
    N = np.linalg.qr(R @ poly, mode="complete")[0]  # [:, :m] null space, [:, m:] the rest
    # penalty int |p^(m)|^2 du = |M v|^2, M = sqrt(w) B^(m) R^-1, exact by Gauss-Legendre
    xg, wg = np.polynomial.legendre.leggauss(k + 1)
    edges = np.unique(knots)
    lo, hi = edges[:-1, None], edges[1:, None]
    xq = ((lo + hi) / 2 + (hi - lo) / 2 * xg).ravel()
    wq = ((hi - lo) / 2 * wg).ravel()
    M = np.sqrt(wq)[:, None] * BSpline(knots, np.eye(K), k)(xq, nu=m) @ Rinv @ N[:, m:]
    sv, V = np.linalg.svd(M, full_matrices=False)[1:]
    d = np.r_[np.zeros(m), sv[::-1] ** 2]
    T = Rinv @ np.concatenate([N[:, :m], N[:, m:] @ V[::-1].T], axis=1)  # DR -> spline coefs
    # ln(lambda) grid: lambda d_j from 1e-4 at the largest d_j (the fit is then the
    # least-squares spline to 1e-4) to 1e4 at the smallest positive one (the quadratic)
    free = d[m:]
    x0, x1 = np.log(1e-4 / free[-1]), np.log(1e4 / free[0])
    G = int(np.ceil((x1 - x0) / _GRID_STEP)) + 1
    grid_x = np.linspace(x0, x1, G)
    e = np.exp(grid_x)[None, :] * free[:, None]
    f = 1.0 / (1.0 + e)
    a = e * f
    return _Basis(n_basis=K, from_dr=_readonly(T), d=_readonly(d[:, None]),
                  free=_readonly(free), grid_x=_readonly(grid_x),
                  grid_a2=_readonly((e / (1 + e)) ** 2),
                  grid_trace=_readonly(m + f.sum(axis=0)),
                  trace_all=_readonly(np.r_[K, m + f.sum(axis=0), m]),
                  grid_a2f=_readonly(a * a * f), grid_a2ff=_readonly(a * a * f * (2 * f - a)),
                  grid_dtrace=_readonly(-(a * f).sum(axis=0)),
                  grid_d2trace=_readonly(-(a * f * (f - a)).sum(axis=0)))


class _Smoother(NamedTuple):
    """The smoothing spline of n <= MAX_BASIS + 4 points, dense (read-only arrays)."""

    basis: _Basis
    zmap: np.ndarray  # (2 n - 1, n): rows [:K] give the Demmler-Reinsch coordinates z of the
    # points, rows [K:n] their coordinates in the residual space (squared norm: RSS(0)),
    # rows [n:] their first differences (the chords)
    fit: np.ndarray  # (n, K): the spline at the u_i from the DR coefficients (Q)
    deriv: np.ndarray  # (3 n, K): p', p'', p''' at the u_i from the DR coefficients


@lru_cache(maxsize=16)
def _smoother(n: int) -> _Smoother:
    """Design matrices and Demmler-Reinsch basis of the smoothing spline of n points."""
    k, m = SPLINE_DEGREE, PENALTY_ORDER
    u = np.linspace(0.0, 1.0, n)
    knots = _knots(n)
    K = len(knots) - k - 1
    spline = BSpline(knots, np.eye(K), k)
    B = [spline(u, nu=r) for r in range(4)]  # (n, K) each: d^r B_j / du^r at the u_i
    poly = np.linalg.lstsq(B[0], u[:, None] ** np.arange(m), rcond=None)[0]
    basis = _demmler_reinsch(knots, B[0].T @ B[0], poly)
    Q = B[0] @ basis.from_dr  # (n, K), orthonormal columns
    eye = np.eye(n)
    zmap = np.concatenate([Q.T, np.linalg.qr(Q, mode="complete")[0][:, K:].T,
                           np.diff(eye, axis=0)])
    deriv = np.concatenate([B[r] @ basis.from_dr for r in (1, 2, 3)])
    return _Smoother(basis=basis, zmap=_readonly(zmap), fit=_readonly(Q),
                     deriv=_readonly(deriv))


class _SparseSmoother(NamedTuple):
    """The smoothing spline of n > MAX_BASIS + 4 points: sparse design, K = MAX_BASIS."""

    basis: _Basis
    design: sparse.csr_array  # (n, K): B at the u_i
    derivs: tuple  # three sparse (n, K): B', B'', B''' at the u_i


def _derivative_operator(knots: np.ndarray, degree: int) -> sparse.csr_array:
    """Coefficients of a spline's derivative from its coefficients (degree -> degree - 1)."""
    K = len(knots) - degree - 1
    j = np.arange(K - 1)
    scale = degree / (knots[j + degree + 1] - knots[j + 1])
    return sparse.csr_array((np.r_[-scale, scale], (np.r_[j, j], np.r_[j, j + 1])),
                            shape=(K - 1, K))


@lru_cache(maxsize=4)
def _sparse_smoother(n: int) -> _SparseSmoother:
    """`_smoother` for many points: the same construction on a sparse design matrix."""
    k, m = SPLINE_DEGREE, PENALTY_ORDER
    u = np.linspace(0.0, 1.0, n)
    knots = _knots(n)
    K = len(knots) - k - 1
    B = sparse.csr_array(BSpline.design_matrix(u, knots, k))
    derivs, D = [], sparse.identity(K, format="csr")
    for r in range(1, 4):  # B^(r) c = N_r D_r c, N_r the degree k - r basis on knots[r:-r]
        D = _derivative_operator(knots[r - 1:len(knots) - r + 1], k - r + 1) @ D
        N = sparse.csr_array(BSpline.design_matrix(u, knots[r:len(knots) - r], k - r))
        derivs.append(sparse.csr_array(N @ D))
    gram = (B.T @ B).toarray()
    poly = np.linalg.solve(gram, B.T @ (u[:, None] ** np.arange(m)))  # exact: in the space
    return _SparseSmoother(basis=_demmler_reinsch(knots, gram, poly), design=B,
                           derivs=tuple(derivs))


def _products(A: np.ndarray, X: np.ndarray) -> np.ndarray:
    """A @ X[b] for every shape b of X (B, r, c) as one matrix product, shape (B, rows of A, c).

    One product over all shapes runs at BLAS speed; the kernel, hence the rounding, depends on
    the batch size, so a shape's results depend on its batch at the rounding level, which the
    spline's derivatives amplify (see `frames_from_bspline`).
    """
    nb, r, c = X.shape
    return (A @ X.transpose(1, 0, 2).reshape(r, nb * c)).reshape(len(A), nb, c).transpose(1, 0, 2)


def _root(slope, a: np.ndarray, b: np.ndarray, fa: np.ndarray, fb: np.ndarray,
          da: np.ndarray, db: np.ndarray) -> np.ndarray:
    """Root of slope(x), increasing, in [a, b] with fa = slope(a) < 0 < fb = slope(b).

    Vectorised over shapes. The start is the root of the cubic Hermite interpolant of the
    slope from its values fa, fb and derivatives da, db at the ends; then Newton steps, kept
    inside the bracket (which each step narrows; a step that would leave it bisects).
    `slope` returns the function and its derivative. The minimum of the criterion as the root
    of its derivative: a root is located to the rounding of the derivative, a minimum by
    comparing values only to sqrt(eps) of x, which would let a shape's lambda depend on its
    batch at 1e-8.
    """
    if a.size == 1:  # one shape: the same arithmetic in Python floats
        return np.array([_root_one(slope, *(float(v[0]) for v in (a, b, fa, fb, da, db)))])
    h = b - a
    t = fa / (fa - fb)  # the secant's root, then Newton on the Hermite cubic in t
    for _ in range(_HERMITE_STEPS):
        t2, t3 = t * t, t * t * t
        value = ((2 * t3 - 3 * t2 + 1) * fa + (t3 - 2 * t2 + t) * h * da
                 + (-2 * t3 + 3 * t2) * fb + (t3 - t2) * h * db)
        deriv = ((6 * t2 - 6 * t) * (fa - fb) + (3 * t2 - 4 * t + 1) * h * da
                 + (3 * t2 - 2 * t) * h * db)
        with np.errstate(invalid="ignore", divide="ignore"):
            t = np.clip(t - value / deriv, 0.0, 1.0)
        t = np.where(np.isfinite(t), t, 0.5)
    x = a + t * h
    for _ in range(_ROOT_STEPS):
        f, df = slope(x)
        up = f > 0
        a, b = np.where(up, a, x), np.where(up, x, b)
        with np.errstate(invalid="ignore", divide="ignore"):
            step = x - f / df
        x = np.where((step >= a) & (step <= b), step, 0.5 * (a + b))
    return x


def _divide(x: float, y: float) -> float:
    """The quotient x / y as numpy divides floats: +-inf, or NaN for 0 / 0, where y is 0."""
    if y != 0.0:  # NaN included
        return x / y
    if x != x or x == 0.0:
        return math.nan
    return math.copysign(math.inf, x) * math.copysign(1.0, y)


def _root_one(slope, a: float, b: float, fa: float, fb: float, da: float, db: float) -> float:
    """`_root` of one shape in Python floats, bit for bit its value.

    The same operations in the same order (numpy's call overhead on arrays of one element is
    most of the time); `_divide` where numpy divides with its warnings off.
    """
    h = b - a
    t = _divide(fa, fa - fb)
    for _ in range(_HERMITE_STEPS):
        t2, t3 = t * t, t * t * t
        value = ((2 * t3 - 3 * t2 + 1) * fa + (t3 - 2 * t2 + t) * h * da
                 + (-2 * t3 + 3 * t2) * fb + (t3 - t2) * h * db)
        deriv = ((6 * t2 - 6 * t) * (fa - fb) + (3 * t2 - 4 * t + 1) * h * da
                 + (3 * t2 - 2 * t) * h * db)
        t = min(max(t - _divide(value, deriv), 0.0), 1.0)  # np.clip, NaN kept
        t = t if math.isfinite(t) else 0.5
    x = a + t * h
    for _ in range(_ROOT_STEPS):
        f, df = (float(v[0]) for v in slope(np.array([x])))
        if f > 0:
            b = x
        else:
            a = x
        step = x - _divide(f, df)
        x = step if a <= step <= b else 0.5 * (a + b)
    return x


def _smooth(z: np.ndarray, rss0: np.ndarray, n: int, noise: float | None,
            basis: _Basis) -> tuple:
    """Smoothed DR coefficients w (B, K, 3) and penalty weights lambda (B,), 0 to inf.

    z, shape (B, K, 3): the DR coordinates of B shapes of n points; rss0, shape (B,): their
    least-squares residual RSS(0).
    """
    nb = len(z)
    K, m = basis.n_basis, PENALTY_ORDER
    sigma = None if noise is None else float(noise)
    Z = np.vecdot(z[:, m:], z[:, m:])  # (nb, K - m)
    # the criterion at lambda = 0, on the grid and at lambda = infinity
    rss = np.concatenate([rss0[:, None], rss0[:, None] + Z @ basis.grid_a2,
                          (rss0 + Z.sum(axis=1))[:, None]], axis=1)
    best = np.argmin(_criterion(rss, basis.trace_all, n, sigma), axis=1)
    G = len(basis.grid_x)
    lam = np.where(best == 0, 0.0, np.inf)
    inner = (best > 0) & (best <= G)
    if inner.any():
        # the derivative on the grid (one more product) brackets its root in one grid
        # interval next to the criterion's smallest grid value
        every = inner.all()
        Zi, r0 = (Z, rss0) if every else (Z[inner], rss0[inner])
        rss_grid = rss[:, 1:-1] if every else rss[inner, 1:-1]
        drss = 2.0 * (Zi @ basis.grid_a2f)
        if sigma is None:  # sign of GCV': RSS' (n - T) + 2 RSS T'
            grid_slope = drss * (n - basis.grid_trace) + 2.0 * rss_grid * basis.grid_dtrace
        else:
            grid_slope = drss + 6.0 * sigma**2 * basis.grid_dtrace
        j = best[inner] - 1
        rows = np.arange(len(j))
        lo = np.minimum(np.maximum(np.where(grid_slope[rows, j] > 0, j - 1, j), 0), G - 2)
        ends = np.stack([lo, lo + 1])  # (2, B)
        fa, fb = grid_slope[rows, ends]
        bracketed = (fa < 0) & (fb > 0)  # else the minimum is at the end of the grid
        # the slope's derivative at the bracket's ends
        d2rss = 2.0 * np.vecdot(Zi, basis.grid_a2ff[:, ends].transpose(1, 2, 0))
        t2 = basis.grid_d2trace[ends]
        if sigma is None:
            dslope = (d2rss * (n - basis.grid_trace[ends])
                      + drss[rows, ends] * basis.grid_dtrace[ends]
                      + 2.0 * rss_grid[rows, ends] * t2)
        else:
            dslope = d2rss + 6.0 * sigma**2 * t2
        x = basis.grid_x[j]
        if bracketed.any():
            zb, rb = (Zi, r0) if bracketed.all() else (Zi[bracketed], r0[bracketed])

            def slope(x):  # d criterion / d ln(lambda) (up to a positive factor), derivative
                q = basis.free * np.exp(x)[:, None]  # lambda d_j
                f = 1.0 / (1.0 + q)
                a = q * f  # d a / d ln(lambda) = a f, d f / d ln(lambda) = -a f
                af = a * f
                a2f = a * af
                rss1 = 2.0 * np.vecdot(a2f, zb)  # d RSS / d ln(lambda)
                rss2 = 2.0 * np.vecdot(a2f * (2.0 * f - a), zb)
                t1 = -af.sum(axis=1)  # d T / d ln(lambda)
                t2 = -np.vecdot(af, f - a)
                if sigma is None:  # GCV' (n - T)^3 = RSS' (n - T) + 2 RSS T'
                    rss = rb + np.vecdot(a * a, zb)
                    nt = n - m - f.sum(axis=1)
                    return (rss1 * nt + 2.0 * rss * t1,
                            rss2 * nt + rss1 * t1 + 2.0 * rss * t2)
                c = 6.0 * sigma**2
                return rss1 + c * t1, rss2 + c * t2

            gx = basis.grid_x
            x[bracketed] = _root(slope, gx[lo[bracketed]], gx[lo[bracketed] + 1],
                                 fa[bracketed], fb[bracketed], dslope[0, bracketed],
                                 dslope[1, bracketed])
        lam[inner] = np.exp(x)
    factor = np.ones((nb, K, 1))
    factor[:, m:] = 1.0 / (1.0 + lam[:, None, None] * basis.d[m:])  # 0 for lambda = inf
    return z * factor, lam


def _dense_coefficients(zall: np.ndarray, noise: float | None, sm: _Smoother) -> tuple:
    """Smoothed DR coefficients (B, K, 3) and lambda (B,) from zall = zmap p (B, 2n - 1, 3)."""
    n, K = sm.zmap.shape[1], sm.basis.n_basis
    rss0 = np.vecdot(zall[:, K:n], zall[:, K:n]).sum(axis=1)
    return _smooth(zall[:, :K], rss0, n, noise, sm.basis)


def _sparse_coefficients(flat: np.ndarray, noise: float | None, sm: _SparseSmoother) -> tuple:
    """Spline coefficients (B, K, 3) and lambda (B,) of shapes flat (B, n, 3), O(n K) each."""
    nb, n = flat.shape[:2]
    K, T = sm.basis.n_basis, sm.basis.from_dr
    cols = flat.transpose(1, 0, 2).reshape(n, 3 * nb)
    z = T.T @ (sm.design.T @ cols)  # (K, 3 nb): DR coordinates, Q^T p with Q = B T
    r0 = sm.design @ (T @ z) - cols  # the least-squares residual itself (no cancellation)
    rss0 = np.vecdot(r0.T, r0.T).reshape(nb, 3).sum(axis=1)
    w, lam = _smooth(z.reshape(K, nb, 3).transpose(1, 0, 2), rss0, n, noise, sm.basis)
    return _products(T, w), lam


def _smoothing_fit(points: npt.ArrayLike, noise: float | None = None) -> tuple:
    """The fitted spline at the points, shape (B, n, 3) [m], and lambda, shape (B,) (tests)."""
    p = np.asarray(points, dtype=float)
    flat = p.reshape(-1, p.shape[-2], 3)
    n = flat.shape[1]
    if n - 4 > MAX_BASIS:
        sm = _sparse_smoother(n)
        c, lam = _sparse_coefficients(flat, noise, sm)
        K = sm.basis.n_basis
        fit = sm.design @ c.transpose(1, 0, 2).reshape(K, -1)
        return fit.reshape(n, -1, 3).transpose(1, 0, 2), lam
    sm = _smoother(n)
    w, lam = _dense_coefficients(_products(sm.zmap, flat), noise, sm)
    return _products(sm.fit, w), lam


def frames_from_bspline(points: npt.ArrayLike, noise: float | None = None) -> Frames:
    """Frenet frames, curvature and torsion from a penalised smoothing B-spline.

    A quintic B-spline on fixed knots (parameter u_i = i / (n - 1)) is fitted to every shape
    with the roughness penalty lambda int |p'''(u)|^2 du; lambda is chosen per shape by
    generalised cross-validation, or by the unbiased risk estimate when the noise level is
    given, among all lambda >= 0 and the limit lambda -> infinity (the least-squares
    quadratic). The frames follow from the spline's first three derivatives at the points
    (module docstring). Time and memory are linear in n.

    Parameters
    ----------
    points : array_like, shape (..., n, 3)
        Centreline samples ordered along the rod [m]; n >= 7.
    noise : float, optional
        Noise standard deviation per coordinate, sigma [m], if known; None chooses lambda by
        generalised cross-validation, which needs no noise level.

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
        With points not of shape (..., n, 3), fewer than 7 points, or a noise level that is
        not a finite number >= 0.

    References
    ----------
    Paper Eqs. (6)-(10). P. H. C. Eilers and B. D. Marx, "Flexible smoothing with B-splines
    and penalties", Statistical Science 11(2), 1996 (penalised B-splines on a fixed basis);
    F. O'Sullivan, "A statistical perspective on ill-posed inverse problems", Statistical
    Science 1(4), 1986; C. H. Reinsch, "Smoothing by spline functions", Numerische Mathematik
    10, 1967 (the Demmler-Reinsch basis); P. Craven and G. Wahba, "Smoothing noisy data with
    spline functions", Numerische Mathematik 31, 1979 (GCV); C. L. Mallows, "Some comments on
    C_p", Technometrics 15(4), 1973 (the unbiased risk estimate).
    """
    p = np.asarray(points, dtype=float)
    if p.ndim < 2 or p.shape[-1] != 3:
        raise ValueError(f"frames_from_bspline: expected points of shape (..., n, 3), "
                         f"got shape {p.shape}")
    n = p.shape[-2]
    if n < SPLINE_DEGREE + 2:
        raise ValueError(f"frames_from_bspline: expected at least {SPLINE_DEGREE + 2} points, "
                         f"got {n}")
    if noise is not None and not (np.isfinite(noise) and noise >= 0):
        raise ValueError(f"noise: expected a finite number >= 0 or None, got {noise!r}")
    shape = p.shape
    flat = p.reshape(-1, n, 3)
    nb = len(flat)
    if n - 4 > MAX_BASIS:
        chunk, sm, run = max(1, _CHUNK * 50 // n), _sparse_smoother(n), _frames_sparse
    else:
        chunk, sm, run = _CHUNK, _smoother(n), _frames_chunk
    if nb <= chunk:
        res = run(flat, noise, sm)
    else:  # in chunks that keep the temporaries in cache; shapes are independent
        res = tuple(np.empty((nb,) + a.shape[1:]) for a in run(flat[:1], noise, sm))
        for i in range(0, nb, chunk):
            for whole, part in zip(res, run(flat[i:i + chunk], noise, sm), strict=True):
                whole[i:i + chunk] = part
    s, t, nrm, b, kappa, tau = res
    vec, sca = shape[:-2] + (n, 3), shape[:-2] + (n,)
    return Frames(s=s.reshape(sca), tangent=t.reshape(vec), normal=nrm.reshape(vec),
                  binormal=b.reshape(vec), curvature=kappa.reshape(sca),
                  torsion=tau.reshape(sca), used=np.arange(n))


def _frames_from_derivatives(d1: np.ndarray, d2: np.ndarray, d3: np.ndarray) -> tuple:
    """t, n, b, kappa, tau from p', p'', p''' (..., n, 3): paper Eqs. (6)-(10)."""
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
    return t, nrm, b, kappa, tau


def _frames_chunk(flat: np.ndarray, noise: float | None, sm: _Smoother) -> tuple:
    """`frames_from_bspline` of shapes flat (B, n, 3), n <= MAX_BASIS + 4: s, t, n, b, k, tau."""
    nb, n = flat.shape[:2]
    zall = _products(sm.zmap, flat)  # (nb, 2 n - 1, 3)
    s = np.zeros((nb, n))  # chord arc length, as `arc_length`
    np.cumsum(np.sqrt(np.vecdot(zall[:, n:], zall[:, n:])), axis=1, out=s[:, 1:])
    w = _dense_coefficients(zall, noise, sm)[0]
    # d^r p / du^r at the points, r = 1, 2, 3, each (nb, n, 3)
    w2 = w.transpose(1, 0, 2).reshape(sm.basis.n_basis, 3 * nb)
    d1, d2, d3 = (sm.deriv @ w2).reshape(3, n, nb, 3).transpose(0, 2, 1, 3)
    return (s, *_frames_from_derivatives(d1, d2, d3))


def _frames_sparse(flat: np.ndarray, noise: float | None, sm: _SparseSmoother) -> tuple:
    """`frames_from_bspline` of shapes flat (B, n, 3), n > MAX_BASIS + 4: the same outputs."""
    nb, n = flat.shape[:2]
    c, _ = _sparse_coefficients(flat, noise, sm)
    c2 = c.transpose(1, 0, 2).reshape(sm.basis.n_basis, 3 * nb)
    d1, d2, d3 = ((D @ c2).reshape(n, nb, 3).transpose(1, 0, 2) for D in sm.derivs)
    s = np.zeros((nb, n))
    np.cumsum(np.linalg.norm(np.diff(flat, axis=1), axis=2), axis=1, out=s[:, 1:])
    return (s, *_frames_from_derivatives(d1, d2, d3))
