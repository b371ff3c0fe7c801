"""The tip wrench from the moment balance, paper Eqs. (4)-(5), solved by QR.

Paper Eq. (4): m(l) + d(s, l) x f(l) + w(s) - m(s) = 0, with d(s, l) = p(l) - p(s), for every
measured point. Stacked, it is the linear system (5), A x = y with x = (f(l), m(l)).
Two forms are built here:

- `paper_system`: all three components per point, m(s) the full internal moment (Eq. (11)).
- `kirchhoff_system`: the balance projected onto the plane normal to the tangent at each point
  (two equations a point, along n and b), so that only the bending moment EI kappa b is needed;
  the twisting moment (constant along an isotropic rod) is left to the unknown m(l).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import lru_cache

import numpy as np
import numpy.typing as npt
from scipy.linalg import lapack as _lapack

from rodload._frames import _cross_cf, _dot_cf, add_reduce

MAX_CONDITION = 1e8
"""Above this condition number of the (scaled) system the estimate is rank-deficient."""


@dataclass(frozen=True)
class WrenchSolution:
    """Least-squares solution of the system (5).

    Attributes
    ----------
    wrench : ndarray, shape (..., 6)
        (f(l), m(l)) [N, N m], in the points' frame; the moment is about the tip point.
    residual : ndarray, shape (...)
        Root mean square of the equation residuals y - A x [N m].
    condition : ndarray, shape (...)
        2-norm condition number of A with its force columns divided by the rod length, i.e.
        for the unknowns (L f(l), m(l)), all in N m (the force columns' entries are lengths).
    covariance : ndarray, shape (..., 6, 6)
        sigma^2 (A^T A)^-1 with sigma^2 = |y - A x|^2 / (rows - 6) [N^2, N^2 m, N^2 m^2].
    """

    wrench: np.ndarray
    residual: np.ndarray
    condition: np.ndarray
    covariance: np.ndarray


def _cf(a: npt.ArrayLike, m: int) -> np.ndarray:
    """Points-like array (..., m, 3) as the kernels' component-first (3, B, m)."""
    return np.moveaxis(np.asarray(a, dtype=float).reshape(-1, m, 3), -1, 0)


def _cf_tip(tip: npt.ArrayLike, points: np.ndarray) -> np.ndarray:
    """Tip points (..., 3), broadcast to the batch of `points`, as (3, B)."""
    t = np.broadcast_to(np.asarray(tip, dtype=float), points.shape[:-2] + (3,))
    return t.reshape(-1, 3).T


def paper_system(points: npt.ArrayLike, tip: npt.ArrayLike, moments: npt.ArrayLike,
                 selfweight: npt.ArrayLike) -> tuple[np.ndarray, np.ndarray]:
    """The system (5) with all three components of the balance at every point.

    Parameters
    ----------
    points : array_like, shape (..., m, 3)
        The points p(s_i) used [m].
    tip : array_like, shape (..., 3)
        The tip point p(l) [m].
    moments : array_like, shape (..., m, 3)
        Internal moments m(s_i) [N m] (paper Eq. (11)).
    selfweight : array_like, shape (..., m, 3)
        w(s_i) of Eq. (4) [N m].

    Returns
    -------
    A : ndarray, shape (..., 3m, 6)
    y : ndarray, shape (..., 3m)
        A x = y for x = (f(l), m(l)).
    """
    p = np.asarray(points, dtype=float)
    lead, m = p.shape[:-2], p.shape[-2]
    Ay = _paper_system_cf(_cf(p, m), _cf_tip(tip, p), _cf(moments, m), _cf(selfweight, m))
    return Ay[..., :6].reshape(*lead, 3 * m, 6), Ay[..., 6].reshape(*lead, 3 * m)


def kirchhoff_system(points: npt.ArrayLike, tip: npt.ArrayLike, normal: npt.ArrayLike,
                     binormal: npt.ArrayLike, bending: npt.ArrayLike,
                     selfweight: npt.ArrayLike) -> tuple[np.ndarray, np.ndarray]:
    """The system (5) projected onto the plane normal to the tangent at every point.

    For point i, with E_i = [n_i; b_i] (an orthonormal basis of the plane normal to t_i):
    E_i ([d(s_i, l)]x f + m(l)) = E_i (EI kappa_i b_i - w(s_i)), two equations a point.

    Parameters
    ----------
    points : array_like, shape (..., m, 3)
        The points p(s_i) used [m].
    tip : array_like, shape (..., 3)
        The tip point p(l) [m].
    normal, binormal : array_like, shape (..., m, 3)
        Unit normal and binormal at the points (both normal to the tangent).
    bending : array_like, shape (..., m)
        Bending moment along the binormal, EI kappa_i [N m] (kappa signed along `normal`).
    selfweight : array_like, shape (..., m, 3)
        w(s_i) of Eq. (4) [N m].

    Returns
    -------
    A : ndarray, shape (..., 2m, 6)
    y : ndarray, shape (..., 2m)
    """
    p = np.asarray(points, dtype=float)
    lead, m = p.shape[:-2], p.shape[-2]
    bend = np.broadcast_to(np.asarray(bending, dtype=float), p.shape[:-1]).reshape(-1, m)
    Ay = _kirchhoff_system_cf(_cf(p, m), _cf_tip(tip, p), _cf(normal, m), _cf(binormal, m),
                              bend, _cf(selfweight, m))
    return Ay[..., :6].reshape(*lead, 2 * m, 6), Ay[..., 6].reshape(*lead, 2 * m)


def solve_wrench(A: npt.ArrayLike, y: npt.ArrayLike, length: float) -> WrenchSolution:
    """Least-squares solution of A x = y by QR (paper III-B), batched over leading axes.

    Parameters
    ----------
    A : array_like, shape (..., rows, 6)
    y : array_like, shape (..., rows)
    length : float
        Rod length [m], to scale the force columns for the condition number.

    Returns
    -------
    WrenchSolution
    """
    A = np.asarray(A, dtype=float)
    y = np.asarray(y, dtype=float)
    lead = np.broadcast_shapes(A.shape[:-2], y.shape[:-1])
    Ay = np.empty(lead + (A.shape[-2], 7))
    Ay[..., :6] = A
    Ay[..., 6] = y
    sol = _solve_augmented(Ay.reshape(-1, *Ay.shape[-2:]), length)
    return WrenchSolution(wrench=sol.wrench.reshape(lead + (6,)),
                          residual=sol.residual.reshape(lead),
                          condition=sol.condition.reshape(lead),
                          covariance=sol.covariance.reshape(lead + (6, 6)))


def _solve_augmented(Ay: np.ndarray, length: float) -> WrenchSolution:
    """`solve_wrench` on the augmented systems [A | y], shape (B, rows, 7).

    One QR of [A | y]: its R holds R, Q^T y in the seventh column and the residual norm in the
    corner, so Q is never formed. Dividing the force columns by the length (for the condition
    number) divides R's columns alike, so the QR is of the unscaled A.
    """
    B, rows = Ay.shape[:2]
    if B == 1 and rows >= 7:
        return _solve_one(Ay[0], length)
    if B == 1:  # one system: LAPACK directly (numpy.linalg's wrappers cost 10-25 us a call)
        qr = _lapack.dgeqrf(Ay[0])[0]
        Raug = qr[None, :7] * _UPPER[:len(qr)]
    else:
        Raug = np.linalg.qr(Ay, mode="r")
    R, qty = Raug[:, :6, :6], Raug[:, :6, 6]
    sse = Raug[:, 6, 6] ** 2 if rows > 6 else np.zeros(B)
    scale = np.array([length] * 3 + [1.0] * 3)  # force columns / length: dimensionless
    if B == 1:
        sv = _lapack.dgesdd(R[0] / scale, compute_uv=0)[1][None]
    else:
        sv = np.linalg.svd(R / scale, compute_uv=False)
    condition = np.full(B, np.inf)  # inf where the smallest singular value is 0
    np.divide(sv[:, 0], sv[:, -1], out=condition, where=sv[:, -1] > 0)
    # Rank-deficient systems (condition above MAX_CONDITION) get NaN, the others their solution.
    bad = ~(condition < MAX_CONDITION)
    if bad.any():
        R = np.where(bad[:, None, None], np.eye(6), R)
    if B == 1:
        Rinv = _lapack.dtrtri(R[0])[0][None] * _UPPER[:6, :6]
    else:
        Rinv = _triangular_inverse(R)
    xs = add_reduce(Rinv * qty[:, None, :], axis=-1)
    cov = (Rinv @ Rinv.transpose(0, 2, 1)) * (sse / max(rows - 6, 1))[:, None, None]
    nan = np.where(bad, np.nan, 1.0)
    return WrenchSolution(wrench=xs * nan[:, None], residual=np.sqrt(sse / rows) * nan,
                          condition=condition, covariance=cov * nan[:, None, None])


_UPPER = np.triu(np.ones((7, 7)))


def _solve_one(Ay: np.ndarray, length: float) -> WrenchSolution:
    """`_solve_augmented` of one system [A | y] (rows, 7), rows >= 7, as a batch of one.

    The same LAPACK calls and arithmetic on one matrix, its scalars in Python: numpy.linalg's
    wrappers and the batch's masks cost more than the solve (10-25 us a call).
    """
    rows = Ay.shape[0]
    Raug = _lapack.dgeqrf(Ay)[0][:7] * _UPPER
    R, qty = Raug[:6, :6], Raug[:6, 6]
    corner = float(Raug[6, 6])
    sse = corner * corner
    sv = _lapack.dgesdd(R / _column_scale(length), compute_uv=0)[1]
    first, last = float(sv[0]), float(sv[-1])
    condition = first / last if last > 0 else math.inf  # inf where the smallest is 0
    bad = not condition < MAX_CONDITION  # rank-deficient: NaN, as in `_solve_augmented`
    Rinv = _lapack.dtrtri(np.eye(6) if bad else R)[0] * _UPPER6
    xs = add_reduce(Rinv * qty, axis=-1)
    cov = (Rinv @ Rinv.T) * (sse / (rows - 6))
    if bad:  # times NaN; times 1 (the batch's) leaves the values as they are
        xs, cov = xs * math.nan, cov * math.nan
    return WrenchSolution(wrench=xs[None],
                          residual=np.array([math.sqrt(sse / rows) * (math.nan if bad else 1.0)]),
                          condition=np.array([condition]), covariance=cov[None])


_UPPER6 = _UPPER[:6, :6]


@lru_cache(maxsize=16)
def _column_scale(length: float) -> np.ndarray:
    """The columns' divisors (L, L, L, 1, 1, 1) of the condition number, read-only."""
    scale = np.array([length] * 3 + [1.0] * 3)
    scale.setflags(write=False)
    return scale


def _triangular_inverse(R: np.ndarray) -> np.ndarray:
    """Inverses of upper triangular matrices (B, 6, 6) by back substitution over the batch.

    Row i of X = R^-1 solves R[i, i] X[i] + R[i, i+1:] X[i+1:] = e_i (what LAPACK's dtrtri
    does one matrix at a time; numpy.linalg.inv's LU costs several times more here).
    """
    X = np.zeros(R.shape)
    d = np.diagonal(R, axis1=1, axis2=2)
    for i in range(R.shape[-1] - 1, -1, -1):
        X[:, i, i] = 1.0
        if i + 1 < R.shape[-1]:
            X[:, i, i + 1:] = -(R[:, i:i + 1, i + 1:] @ X[:, i + 1:, i + 1:])[:, 0]
        X[:, i, i:] /= d[:, i:i + 1]
    return X


def _kirchhoff_system_cf(pu, tip, nrm, b, bending, w):
    """`kirchhoff_system` from component-first arrays, as the augmented [A | y].

    pu, nrm, b, w of shape (3, B, m), tip (3, B), bending (B, m); returns [A | y] of shape
    (B, 2m, 7) in the row order of `kirchhoff_system` (n then b at each point).
    """
    d = tip[..., None] - pu
    B, m = d.shape[1:]
    Ay = np.empty((B, m, 2, 7))
    rows = Ay.transpose(3, 2, 0, 1)  # (column, row kind, B, m): a view, written in place
    for r, e in enumerate((nrm, b)):
        _cross_cf(e, d, out=rows[:3, r])  # e . (d x f) = (e x d) . f
        rows[3:6, r] = e  # e . m(l)
        np.negative(_dot_cf(e, w), out=rows[6, r])  # e . (m(s) - w(s))
    rows[6, 1] += bending  # b . m(s) = EI kappa
    return Ay.reshape(B, 2 * m, 7)


def _paper_system_cf(pu, tip, moments, w):
    """`paper_system` from component-first arrays pu, moments, w (3, B, m) and tip (3, B).

    Returns the augmented [A | y], shape (B, 3m, 7).
    """
    d = tip[..., None] - pu
    B, m = d.shape[1:]
    Ay = np.zeros((B, m, 3, 7))
    Ay[..., 0, 1], Ay[..., 0, 2] = -d[2], d[1]  # [d]x, paper Eq. (5)
    Ay[..., 1, 0], Ay[..., 1, 2] = d[2], -d[0]
    Ay[..., 2, 0], Ay[..., 2, 1] = -d[1], d[0]
    Ay[..., 0, 3] = Ay[..., 1, 4] = Ay[..., 2, 5] = 1.0
    Ay[..., 6] = (moments - w).transpose(1, 2, 0)
    return Ay.reshape(B, 3 * m, 7)
