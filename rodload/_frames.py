"""Robust Frenet frames of a sampled centreline on a sliding window (paper Section III-D).

For every point with a full centred window of 2k+1 neighbours (paper Eq. (12)) the principal
axes of the centred window (paper Eq. (13)) give the tangent t, normal n and binormal b; the
curvature is the inverse radius of Taubin's circle fitted in the osculating plane (t, n); the
torsion is the rotation rate of the osculating plane between neighbours (paper Eq. (14)).

Implementation notes
--------------------
- Eq. (13) is the SVD of the centred window P (shape (2k+1, 3)); its right singular vectors are
  the eigenvectors of the 3x3 scatter matrix P^T P. Here the major axis (the tangent) comes
  from power iteration started at the window's chord and the normal from the closed-form 2x2
  problem in the plane normal to it, vectorised over all windows of all shapes (LAPACK's SVD
  costs several microseconds per small matrix).
- Layout (speed): inside, vectors are component-first arrays (3, B, m) and windows
  (3, 2k+1, B, m), so every dot, cross, 3x3 product and window sum is one or two calls on
  contiguous blocks: sums of products go through einsum with the component or window axis
  leading (no temporary product array), results through preallocated arrays (no stacking);
  the frames (t, n, b) share one (3, 3, B, m) buffer, whose flattened (B m) axis gives the
  neighbours of the torsion as contiguous blocks. Temporaries are few and small because the
  batched estimate is bound by memory traffic as much as by arithmetic. Stacked-matrix
  gufuncs (matmul on (..., 3, 3)) cost far more on such tiny matrices.
- Taubin's fit (Taubin 1991, the constraint |grad F|^2 averaged over the points) is, for
  centred data, a 3x3 symmetric eigenproblem; its smallest eigenvector gives the circle
  A (x^2 + y^2) + B x + C y + D = 0 and the curvature 2A / sqrt(B^2 + C^2 - 4AD), which stays
  finite (zero) on a straight window.
- Ends: points closer than k samples to an end have no full window; they are NOT estimated
  (NaN) and left out of the wrench system (as the MATLAB ``frenet_robust`` routine does).
  A one-sided window would put the frame of the window's middle at the end point and bias the
  curvature where it is largest (at the clamp for a tip force).
- Torsion: Eq. (14) reads tau = arcsin(b_{i-1} . n_i) / ds; the MATLAB routine uses
  2 sin(psi/2) / ds with psi = 2 atan(b_{i-1} . n_i / 2). Both are first-order approximations of
  the rotation of the frame between neighbours and both are biased on a helix (about 1 % at 50
  points on the test helix). Here the relative rotation F_i^T F_{i+1} of the frames
  (t, n, b) is inverted exactly: its rotation vector is ds times the Darboux vector
  tau t + kappa b, so tau = (angle / sin(angle)) (b_i . n_{i+1} - n_i . b_{i+1}) / (2 ds), exact
  when the Darboux vector is constant over the step (a helix, an arc) and second-order accurate
  otherwise; for small steps it is Eq. (14) to first order and never leaves arcsin's domain.
  That rate belongs to the mid-point i + 1/2 (Eq. (14) as written assigns it to i, a half-step
  shift); the torsion at point i is the mean of its two half-steps (one-sided at the first and
  last frame).
- Continuity: n is flipped wherever n_i . n_{i-1} < 0, so the frame never jumps by pi and the
  curvature changes sign instead (paper III-D); the overall sign is chosen so that the mean
  curvature is >= 0. kappa b and the torsion do not depend on that choice.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import numpy as np
import numpy.typing as npt

try:  # numpy's einsum without its Python wrapper, the same function (np.einsum with optimize
    # False calls it): the wrapper costs about 4 us a call, as much as a sum over one shape
    from numpy._core.multiarray import c_einsum as einsum
except ImportError:  # pragma: no cover - another numpy's layout
    einsum = np.einsum
add_reduce = np.add.reduce  # bound once: the attribute look-ups cost 0.6 us a call

DEFAULT_WINDOW = 4
"""Default half-width k of the sliding window (2k+1 = 9 points): the sensitivity study's
choice, least worst-case error over 5-20 um point noise at 50 points (docs/estimator.md)."""


@dataclass(frozen=True)
class Frames:
    """Frenet frames, curvature and torsion along a sampled centreline.

    Attributes
    ----------
    s : ndarray, shape (..., n)
        Arc length of every point from the first one, by summed chords [m].
    tangent, normal, binormal : ndarray, shape (..., n, 3)
        Unit vectors in the points' frame; NaN where no estimate was made.
    curvature : ndarray, shape (..., n)
        Signed curvature along `normal` [1/m]; NaN where no estimate was made.
    torsion : ndarray, shape (..., n)
        Torsion [1/m] (b' = -torsion n); NaN where no estimate was made.
    used : ndarray of int, shape (m,)
        Indices of the points that carry an estimate (the same for every shape of a batch).
    """

    s: np.ndarray
    tangent: np.ndarray
    normal: np.ndarray
    binormal: np.ndarray
    curvature: np.ndarray
    torsion: np.ndarray
    used: np.ndarray


def cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Cross product over the last axis (size 3), broadcasting; np.cross without its overhead."""
    a0, a1, a2 = a[..., 0], a[..., 1], a[..., 2]
    b0, b1, b2 = b[..., 0], b[..., 1], b[..., 2]
    return np.stack([a1 * b2 - a2 * b1, a2 * b0 - a0 * b2, a0 * b1 - a1 * b0], axis=-1)


def dot(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Dot product over the last axis (size 3), broadcasting."""
    return a[..., 0] * b[..., 0] + a[..., 1] * b[..., 1] + a[..., 2] * b[..., 2]


def arc_length(points: npt.ArrayLike) -> np.ndarray:
    """Arc length at every point by summed chord lengths.

    Parameters
    ----------
    points : array_like, shape (..., n, 3)
        Centreline samples ordered along the rod [m].

    Returns
    -------
    ndarray, shape (..., n)
        Arc length from the first point [m]; the first entry is 0.
    """
    p = np.asarray(points, dtype=float)
    ds = np.linalg.norm(np.diff(p, axis=-2), axis=-1)
    s = np.zeros(p.shape[:-1])
    np.cumsum(ds, axis=-1, out=s[..., 1:])
    return s


def frames_from_centerline(points: npt.ArrayLike, window: int = DEFAULT_WINDOW,
                           bias_correction: bool = True) -> Frames:
    """Robust Frenet frames, curvature and torsion on a sliding window.

    Parameters
    ----------
    points : array_like, shape (..., n, 3)
        Centreline samples ordered along the rod, in any frame [m]; n >= 2k+2.
    window : int
        Half-width k of the centred window (2k+1 points, paper Eq. (12)).
    bias_correction : bool
        Remove the window's leading smoothing bias from the curvature and the frames (see
        `_window_bias`, `_untilt`) and take the torsion from the exact rotation between
        neighbouring frames. False gives the paper's frames as written, with Eq. (14) torsion.

    Returns
    -------
    Frames
        Frames in the points' frame; the k points at each end are NaN (no full window).
        A batch gives the same as a loop of single calls.

    References
    ----------
    Paper Eqs. (12)-(14); Taubin, IEEE PAMI 13 (1991) for the circle fit; the MATLAB
    ``frenet_robust`` routine (B. M. Friedrich) for the torsion from the plane's rotation.
    """
    p = np.asarray(points, dtype=float)
    k = int(window)
    n = p.shape[-2]
    if k < 1 or n < 2 * k + 2:
        raise ValueError(f"frames_from_centerline: expected window >= 1 and at least 2k+2 = "
                         f"{2 * k + 2} points, got window {k} and {n} points")
    if p.shape[-1] != 3:
        raise ValueError(f"frames_from_centerline: expected points of shape (..., n, 3), got "
                         f"shape {p.shape}")
    lead = p.shape[:-2]
    P = np.ascontiguousarray(np.moveaxis(p.reshape(-1, n, 3), -1, 0))  # (3, B, n)
    raw = _robust_frames(P, k, bias_correction)

    def vectors(a):
        return _pad(np.moveaxis(a, 0, -1), k, True).reshape(*lead, n, 3)

    return Frames(s=raw.s.reshape(*lead, n), tangent=vectors(raw.tangent),
                  normal=vectors(raw.normal), binormal=vectors(raw.binormal),
                  curvature=_pad(raw.curvature, k, False).reshape(*lead, n),
                  torsion=_pad(raw.torsion, k, False).reshape(*lead, n), used=raw.used)


def _derivative(f: np.ndarray, s: np.ndarray, k: int, order: int) -> np.ndarray:
    """First or second divided difference of f over +-k points, shape (..., m).

    Beyond the first and last points where the stencil fits, the nearest value is repeated.
    """
    m = f.shape[-1]
    if m <= 2 * k:
        return np.zeros(f.shape)
    fl, fm, fr = f[..., : m - 2 * k], f[..., k : m - k], f[..., 2 * k :]
    sl, sm, sr = s[..., : m - 2 * k], s[..., k : m - k], s[..., 2 * k :]
    if order == 1:
        inner = (fr - fl) / (sr - sl)
    else:
        inner = _TWO * ((fr - fm) / (sr - sm) - (fm - fl) / (sm - sl)) / (sr - sl)
    return inner.take(_edge_index(m, k), axis=-1)


@lru_cache(maxsize=64)
def _edge_index(m: int, k: int) -> np.ndarray:
    """Index into the m - 2k inner values for all m points, the ends repeating the nearest."""
    idx = np.clip(np.arange(m) - k, 0, m - 2 * k - 1)
    idx.setflags(write=False)
    return idx


@lru_cache(maxsize=64)
def _window_index(n: int, k: int) -> np.ndarray:
    """Index (2k+1, n - 2k) of the points of every window of a curve of n points: j + i."""
    idx = np.arange(2 * k + 1)[:, None] + np.arange(n - 2 * k)
    idx.setflags(write=False)
    return idx


MAX_TURN = 0.1  # [rad], largest correction of the normal's direction (where kappa -> 0)


# --- Vectorised core: component-first arrays -------------------------------------------------
# Every vector below is an array of shape (3, B, ...) (components first, shapes of the batch
# next): a component is then one contiguous block, so each dot, cross or 3x3 product is one or
# two ufunc calls on whole blocks instead of a stacked-matrix gufunc (slow on tiny matrices).

_PAIRS = ((0, 0, 0, 1, 1, 2), (0, 1, 2, 1, 2, 2))  # upper triangle of 3x3

# 0-d constants for the operands of small-array arithmetic: numpy converts a Python number
# operand anew on every call (about 1 us, as much as the arithmetic on one shape's 42 windows),
# a 0-d array it takes as it is. The values, and so the results, are the same.
_ZERO, _HALF, _ONE, _TWO, _THREE, _SIX, _MINUS_ONE = (
    np.array(v) for v in (0.0, 0.5, 1.0, 2.0, 3.0, 6.0, -1.0))
_TWO_THIRDS_PI = np.array(2 * np.pi / 3)
_NINE_TENTHS, _FOUR, _NINE, _TWELVE = (np.array(v) for v in (0.9, 4.0, 9.0, 12.0))
_NEXT, _LAST = np.array([1, 2, 0]), np.array([2, 0, 1])  # out_i = a_next b_last - a_last b_next
_MAX_TURN, _MINUS_MAX_TURN, _TINY_SIN = np.array(MAX_TURN), np.array(-MAX_TURN), np.array(1e-12)
# e1 = t x (1, 0, 0) = (0, t2, -t1) or t x (0, 1, 0) = (-t2, 0, t0): components of t, signs
_E1_X, _E1_X_SIGN = np.array([2, 2, 1]), np.array([0.0, 1.0, -1.0])[:, None, None]
_E1_Y, _E1_Y_SIGN = np.array([2, 2, 0]), np.array([-1.0, 0.0, 1.0])[:, None, None]

FEW_WINDOWS = 1024
"""Below this many windows (shapes times points) the scatter matrices' six sums over the window
axis run as one einsum over the stacked components rather than one call a sum, and a cross
product as five calls on permuted copies rather than nine on components: the call overhead
dominates (42 windows, one shape of 50 points: scatter 5 us instead of 23 us, cross 9 us
instead of 32 us on a loaded machine; 10,752 windows, a chunk of 256 shapes: scatter 309 us
instead of 232 us)."""
_FEW_VALUES = 3 * FEW_WINDOWS  # the same test on a component-first array's size (no view)


def _cross_cf(a: np.ndarray, b: np.ndarray, out: np.ndarray | None = None) -> np.ndarray:
    """Cross product of component-first vectors (3, ...), into `out` if given."""
    if max(a.size, b.size) < _FEW_VALUES:  # few vectors: 5 calls on permuted copies
        aj, ak, bj, bk = a.take(_NEXT, 0), a.take(_LAST, 0), b.take(_NEXT, 0), b.take(_LAST, 0)
        out = np.multiply(aj, bk, out=out)
        out -= ak * bj
        return out
    if out is None:
        out = np.empty(np.broadcast_shapes(a.shape, b.shape))
    for i, j, k in ((0, 1, 2), (1, 2, 0), (2, 0, 1)):  # out_i = a_j b_k - a_k b_j
        np.multiply(a[j], b[k], out=out[i])
        out[i] -= a[k] * b[j]
    return out


def _dot_cf(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Dot product of component-first vectors (3, ...) -> (...)."""
    # einsum sums products without a temporary: 1.5-2x faster than add.reduce(a * b) on a batch,
    # slower on few vectors (the same sums in the same order)
    if a.size < _FEW_VALUES and b.size < _FEW_VALUES:
        return add_reduce(a * b, axis=0)
    return einsum("i...,i...->...", a, b)


def _unit_cf(a: np.ndarray, out: np.ndarray | None = None) -> np.ndarray:
    """Unit vectors a / |a| for component-first vectors (3, ...), into `out` if given."""
    return np.divide(a, np.sqrt(_dot_cf(a, a)), out=out)


def _scatter_cf(U: np.ndarray) -> np.ndarray:
    """Sums over the window axis of U_i U_j, shape (3, 3, ...), for U of shape (3, 2k+1, ...)."""
    if U.size < U.shape[1] * _FEW_VALUES:
        return einsum("iw...,jw...->ij...", U, U)
    S = np.empty((3, 3) + U.shape[2:])
    for i, j in zip(*_PAIRS, strict=True):
        einsum("w...,w...->...", U[i], U[j], out=S[i, j])
        if i != j:
            S[j, i] = S[i, j]
    return S


def _matmul_cf(S: np.ndarray, T: np.ndarray) -> np.ndarray:
    """Product of component-first 3x3 matrices (3, 3, ...)."""
    return einsum("ij...,jk...->ik...", S, T)


def _matvec_cf(S: np.ndarray, v: np.ndarray) -> np.ndarray:
    """S v for component-first S (3, 3, ...) and v (3, ...)."""
    return einsum("ij...,j...->i...", S, v)


def _smallest_eigval_cf(S: np.ndarray) -> np.ndarray:
    """Smallest eigenvalue of symmetric (3, 3, ...) matrices, shape (...).

    Smith's trigonometric formula (closed form). The entries' products are taken a few at a
    time from stacked copies (`_SMITH`): fewer calls, each product and sum as written out in
    the formula's comments.
    """
    Sf = S.reshape((9,) + S.shape[2:])
    diag = Sf.take(_DIAG, axis=0)  # a00, a11, a22
    q = add_reduce(diag, axis=0) / _THREE  # (a00 + a11 + a22) / 3
    V = np.empty((6,) + q.shape)  # b00, b11, b22 (the diagonal less q), a01, a02, a12
    np.subtract(diag, q, out=V[:3])
    V[3:] = Sf.take(_OFF, axis=0)
    sq = V * V
    # p2 = (b00^2 + b11^2 + b22^2 + 2 (a01^2 + a02^2 + a12^2)) / 6
    p2 = add_reduce(sq[:3], axis=0)
    p2 += _TWO * add_reduce(sq[3:], axis=0)
    p2 /= _SIX
    p = np.sqrt(p2)
    safe = np.where(p > _ZERO, p, _ONE)
    # det = b00 (b11 b22 - a12^2) - a01 (a01 b22 - a12 a02) + a02 (a01 a12 - b11 a02)
    prods = V.take(_SMITH[0], axis=0) * V.take(_SMITH[1], axis=0)
    terms = V.take(_SMITH[2], axis=0) * (prods[0::2] - prods[1::2])
    det = terms[0] - terms[1]
    det += terms[2]
    phi = np.arccos(np.minimum(np.maximum(det / (_TWO * safe * safe * safe), _MINUS_ONE), _ONE))
    phi /= _THREE
    phi += _TWO_THIRDS_PI
    return q + _TWO * p * np.cos(phi)


def _eigvec_cf(S: np.ndarray, lam: np.ndarray) -> np.ndarray:
    """Eigenvector (3, ...) of symmetric (3, 3, ...) matrices for a simple eigenvalue lam.

    The largest of the three cross products of rows of S - lam I, not normalised (length and
    sign arbitrary).
    """
    # The rows of M = S - lam I are r0 = (a, b, c), r1 = (b, d, e), r2 = (c, e, f); their cross
    # products r0 x r1, r0 x r2, r1 x r2 written out share six differences of products:
    # r0 x r1 = (be_cd, cb_ae, ad_bb), r0 x r2 = (bf_ce, cc_af, -cb_ae),
    # r1 x r2 = (df_ee, -bf_ce, be_cd); the products from stacked copies (`_ROWS_CROSS`).
    Sf = S.reshape((9,) + S.shape[2:])
    G = np.empty((6,) + lam.shape)  # a, d, f, b, c, e
    np.subtract(Sf.take(_DIAG, axis=0), lam, out=G[:3])
    G[3:] = Sf.take(_OFF, axis=0)
    prods = G.take(_ROWS_CROSS[0], axis=0) * G.take(_ROWS_CROSS[1], axis=0)
    diffs = prods[0::2] - prods[1::2]  # be_cd, cb_ae, ad_bb, bf_ce, cc_af, df_ee
    signs = _CANDIDATE_SIGNS.reshape((9,) + (1,) * lam.ndim)
    cand = (diffs.take(_CANDIDATES, axis=0) * signs).reshape((3, 3) + lam.shape)
    n0, n1, n2 = einsum("ij...,ij...->i...", cand, cand)  # squared norms
    first = (n0 >= n1) & (n0 >= n2)  # the first largest norm, as np.argmax picks it
    out = np.where(n1 >= n2, cand[1], cand[2])
    np.copyto(out, cand[0], where=first)
    return out


# Index arrays of the closed-form 3x3 eigenproblem on flattened (9, ...) symmetric matrices.
_DIAG, _OFF = np.array([0, 4, 8]), np.array([1, 2, 5])  # (a00, a11, a22), (a01, a02, a12)
# Smith's determinant on V = (b00, b11, b22, a01, a02, a12): the products (b11 b22, a12 a12,
# a01 b22, a12 a02, a01 a12, b11 a02) and the factors (b00, a01, a02) of their differences
_SMITH = (np.array([1, 5, 3, 5, 3, 1]), np.array([2, 5, 2, 4, 5, 4]), np.array([0, 3, 4]))
# `_eigvec_cf` on G = (a, d, f, b, c, e): the products be, cd, cb, ae, ad, bb, bf, ce, cc, af,
# df, ee; the candidates' entries from the six differences, and their signs
_ROWS_CROSS = (np.array([3, 4, 4, 0, 0, 3, 3, 4, 4, 0, 1, 5]),
               np.array([5, 1, 3, 5, 1, 3, 2, 5, 4, 2, 2, 5]))
_SKEW = (np.array([7, 2, 3]), np.array([5, 6, 1]))  # R[2, 1], R[0, 2], R[1, 0]; transposed
_CANDIDATES = np.array([0, 1, 2, 3, 4, 1, 5, 3, 0])
_CANDIDATE_SIGNS = np.array([1.0, 1.0, 1.0, 1.0, 1.0, -1.0, 1.0, -1.0, 1.0])


def _taubin_cf(Z: np.ndarray, k: int) -> np.ndarray:
    """Signed curvature of Taubin's circle through centred planar points.

    Parameters
    ----------
    Z : ndarray, shape (3, 2k+1, ...)
        Z[1], Z[2]: centred coordinates x, y (zero mean over the window axis) along the tangent
        and the normal [m]; Z[0] is overwritten (with x^2 + y^2 less its mean).
    k : int
        Index of the point at which the sign is read (the window's middle point).

    Returns
    -------
    ndarray, shape (...)
        Curvature [1/m], positive when the circle's centre lies towards +y.
    """
    w = np.array(float(Z.shape[1]))
    xy = Z[1:]
    x2 = einsum("fw...,gw...->fg...", xy, xy)  # sums of x x, x y; y x, y y
    xx, yy = x2[0, 0], x2[1, 1]
    zbar = (xx + yy) / w  # the mean of z = x^2 + y^2
    scale = _TWO * np.sqrt(np.where(zbar > _ZERO, zbar, _ONE))
    # The 3x3 scatter of u = ((z - zbar) / scale, x, y) over the window, scaled entry by entry.
    zc = np.multiply(xy[0], xy[0], out=Z[0])
    zc += xy[1] * xy[1]
    zc -= zbar
    zs = einsum("w...,fw...->f...", zc, Z)  # sums of zc zc, zc x, zc y
    M = np.empty((3, 3) + zbar.shape)
    np.divide(zs[0], scale * scale * w, out=M[0, 0])
    np.divide(zs[1:], scale * w, out=M[0, 1:])
    M[1:, 0] = M[0, 1:]
    np.divide(x2, w, out=M[1:, 1:])
    v = _eigvec_cf(M, _smallest_eigval_cf(M))  # any length: the curvature below is homogeneous
    A = v[0] / scale
    B, C = v[1], v[2]
    D = -A * zbar
    A2 = _TWO * A
    g = A2 * xy[:, k]
    g += v[1:]  # grad F at the middle point, (gx, gy)
    num = A2 * g[1]
    root = np.sqrt(B * B + C * C - _FOUR * A * D)
    g *= g
    return -num / (root * np.sqrt(add_reduce(g, axis=0)))


def _torsion_cf(F: np.ndarray, s: np.ndarray) -> np.ndarray:
    """Torsion from the rotation of consecutive frames (paper Eq. (14), see module notes).

    Parameters
    ----------
    F : ndarray, shape (3, 3, B, m), C-contiguous
        Frames (t, n, b) at consecutive points, component-first: F[0] is t (3, B, m).
    s : ndarray, shape (B, m)
        Their arc length [m].

    Returns
    -------
    ndarray, shape (B, m)
        Torsion [1/m]: the mean of the two half-step rates (one-sided at the ends).
    """
    B, m = s.shape
    # Neighbours along the flattened (B m) axis are contiguous blocks, so the products run on
    # whole blocks (shifted views of (B, m) would run row by row); the B - 1 pairs that straddle
    # two shapes are computed and dropped.
    Ff = F.reshape(3, 3, B * m)
    R = einsum("jcn,lcn->jln", Ff[..., :-1], Ff[..., 1:])  # R[j, l] = e_j(i) . e_l(i+1)
    # R = F_i^T F_{i+1}; its rotation vector: angle from the trace, axis from the skew part.
    Rf = R.reshape(9, B * m - 1)
    trace = add_reduce(Rf.take(_DIAG, axis=0), axis=0)  # R[0, 0] + R[1, 1] + R[2, 2]
    # skew_i = (R[j, h] - R[h, j]) / 2 for (j, h) = (2, 1), (0, 2), (1, 0)
    skew = Rf.take(_SKEW[0], axis=0) - Rf.take(_SKEW[1], axis=0)
    skew *= _HALF
    sin_angle = np.sqrt(_dot_cf(skew, skew))
    angle = np.arctan2(sin_angle, _HALF * (trace - _ONE))
    factor = np.empty(angle.shape)  # angle / sin(angle), 1 for a vanishing rotation
    factor.fill(1.0)
    np.divide(angle, sin_angle, out=factor, where=sin_angle >= _TINY_SIN)
    flat = np.empty(B * m)
    np.multiply(factor, skew[0], out=flat[:-1])
    rate = flat.reshape(B, m)[:, :-1] / (s[:, 1:] - s[:, :-1])
    tau = np.empty(s.shape)
    tau[:, 0], tau[:, -1] = rate[:, 0], rate[:, -1]
    np.add(rate[:, 1:], rate[:, :-1], out=tau[:, 1:-1])
    tau[:, 1:-1] *= _HALF
    return tau


def _torsion_eq14_cf(F: np.ndarray, s: np.ndarray) -> np.ndarray:
    """Torsion exactly as paper Eq. (14) writes it, shape (B, m), from frames F (3, 3, B, m).

    tau(s_i) = arcsin(b(s_{i-1}) . n(s_i)) / (s_i - s_{i-1}); the first point, which has no
    predecessor, takes the value of the second.
    """
    B, m = s.shape
    Ff = F.reshape(3, 3, B * m)  # flattened as in `_torsion_cf`
    flat = np.empty(B * m)
    einsum("cn,cn->n", Ff[2, :, :-1], Ff[1, :, 1:], out=flat[1:])
    tau = flat.reshape(B, m)
    np.maximum(tau, _MINUS_ONE, out=tau)
    np.minimum(tau, _ONE, out=tau)
    np.arcsin(tau, out=tau)
    tau[:, 1:] /= s[:, 1:] - s[:, :-1]
    tau[:, 0] = tau[:, 1]
    return tau


@dataclass(frozen=True)
class _RawFrames:
    """Robust frames of a batch at the used points, component-first (internal)."""

    s: np.ndarray  # (B, n)
    tangent: np.ndarray  # (3, B, m)
    normal: np.ndarray
    binormal: np.ndarray
    curvature: np.ndarray  # (B, m)
    torsion: np.ndarray
    used: np.ndarray  # (m,)


def _robust_frames(P: np.ndarray, k: int, bias_correction: bool = True,
                   ds: np.ndarray | None = None, bending_vector: bool = False) -> _RawFrames:
    """The computation of `frames_from_centerline` on component-first points P (3, B, n).

    ``ds`` (B, n - 1), the chord lengths, if already computed. ``bending_vector``: the bias
    correction's rates of the curvature and torsion from the bending vector kappa b
    (`_bending_vector_rates`) instead of from kappa and tau (`_scalar_rates`).

    With ``bias_correction=False`` these are the paper's robust frames as written: Eq. (13)
    axes, Taubin's curvature and the torsion of Eq. (14).
    """
    n = P.shape[-1]
    m = n - 2 * k
    w = 2 * k + 1
    if ds is None:
        seg = P[..., 1:] - P[..., :-1]
        ds = np.sqrt(add_reduce(seg * seg, axis=0))
    s = np.zeros(P.shape[1:])
    np.add.accumulate(ds, axis=-1, out=s[..., 1:])
    # Windows (paper Eq. (12)) as (3, 2k+1, B, m): the window axis ahead of the points, so that
    # every sum over a window adds whole contiguous blocks.
    if P.ndim == 3 and P.shape[1] == 1:  # one shape: W[c, j, 0, i] = P[c, 0, j + i], one take
        W = P.take(_window_index(n, k), axis=-1).reshape(3, w, 1, m)
    else:  # W[c, j, b, i] = P[c, b, j + i]: a strided view, copied (faster than a stack)
        st = P.strides
        W = np.lib.stride_tricks.as_strided(P, (3, w) + P.shape[1:-1] + (m,),
                                            (st[0], st[-1]) + st[1:-1] + (st[-1],)).copy()
    W -= (add_reduce(W, axis=1) / np.array(float(w)))[:, None]  # centred on the centroid
    S = _scatter_cf(W)  # scatter matrix, Eq. (13) as P^T P
    # Major axis by power iteration from the window's chord (pointing to the tip): the ratio of
    # the two largest eigenvalues is below 0.1 on any window that is not folded, so 8 steps
    # leave an error far below the noise. Done as (S / tr S)^4 applied twice: the same vector
    # as 8 normalised steps up to rounding.
    S4 = _matmul_cf(S, S)
    S4 /= (S[0, 0] + S[1, 1] + S[2, 2]) ** 2
    S4 = _matmul_cf(S4, S4)
    F = np.empty((3, 3) + S.shape[2:])  # the frames (t, n, b), each (3, B, m)
    t = _unit_cf(_matvec_cf(S4, _matvec_cf(S4, P[..., 2 * k:] - P[..., :m])), out=F[0])
    # In the plane normal to t the major axis of the scatter is the normal (2x2, closed form);
    # e1 = t x (1, 0, 0) or t x (0, 1, 0), whichever is better conditioned.
    use_x = np.abs(t[0]) < _NINE_TENTHS
    e1 = np.where(use_x, t.take(_E1_X, axis=0) * _E1_X_SIGN, t.take(_E1_Y, axis=0) * _E1_Y_SIGN)
    e1 += _ZERO  # the zero component +0, whatever the sign of the t it was multiplied from
    E = np.empty((2,) + t.shape)  # (e1, e2), so that S e1 and S e2 are one product
    e1 = _unit_cf(e1, out=E[0])
    e2 = _cross_cf(t, e1, out=E[1])
    SE = einsum("ij...,fj...->fi...", S, E)
    if t[0].size < FEW_WINDOWS:  # e1 . S e1 and e2 . S e2 as one sum
        s11, s22 = add_reduce(E * SE, axis=1)
    else:
        s11, s22 = _dot_cf(e1, SE[0]), _dot_cf(e2, SE[1])
    s12 = _dot_cf(e1, SE[1])
    # The eigenvector (c1, c2) of [[s11, s12], [s12, s22]] for its larger eigenvalue, written
    # without cancellation: (h + r, s12) if h >= 0, else (s12, r - h), with h = (s11 - s22) / 2,
    # r = |(h, s12)|; (1, 0) where the window is isotropic in the plane (r = 0).
    h = _HALF * (s11 - s22)
    r = np.sqrt(h * h + s12 * s12)
    right = h >= _ZERO
    c1 = np.where(right, np.where(r > _ZERO, h + r, _ONE), s12)
    c2 = np.where(right, s12, r - h)
    nrm = c1 * e1
    nrm += c2 * e2
    nrm = _unit_cf(nrm, out=nrm)
    # Continuity: no flips between neighbours (paper III-D).
    sign = np.empty(t.shape[1:])
    sign[..., 0] = 1.0
    flips = _dot_cf(nrm[..., 1:], nrm[..., :-1]) < _ZERO
    np.multiply.accumulate(np.where(flips, _MINUS_ONE, _ONE), axis=-1, out=sign[..., 1:])
    # Taubin's circle in the osculating plane (t, n).
    np.multiply(nrm, sign, out=F[1])
    # Z[1:] = (x, y), the window's points along t and n, (2, 2k+1, B, m), one pass over W;
    # Z[0] is the room `_taubin_cf` fills
    Z = np.empty((3,) + W.shape[1:])
    einsum("cw...,fc...->fw...", W, F[:2], out=Z[1:])
    x = Z[1]
    kappa = _taubin_cf(Z, k)
    overall = np.where(add_reduce(kappa, axis=-1) < _ZERO, _MINUS_ONE, _ONE)[..., None]
    kappa = kappa * overall
    F[1] *= overall
    _cross_cf(F[0], F[1], out=F[2])
    used = np.arange(k, n - k)
    su = s[..., k:n - k]
    if not bias_correction:
        return _RawFrames(s=s, tangent=F[0], normal=F[1], binormal=F[2], curvature=kappa,
                          torsion=_torsion_eq14_cf(F, su), used=used)
    mom = _window_moments(x, k)  # abscissae along t from the middle point
    if bending_vector:
        excess, rates = _bending_vector_rates(F, kappa, su, k)
        kappa = kappa - _window_bias(excess, mom)
    else:
        tau = _torsion_cf(F, su)
        kappa = kappa - _window_bias(_derivative(kappa, su, k, 2) - kappa * tau**2, mom)
        rates = _scalar_rates(kappa, tau, su, k)  # of the corrected curvature
    F = _untilt(F, kappa, rates, mom)
    tau = _torsion_cf(F, su)  # the untilted frames' rotation (1 % closer on a helix)
    return _RawFrames(s=s, tangent=F[0], normal=F[1], binormal=F[2], curvature=kappa,
                      torsion=tau, used=used)


def _window_moments(x: np.ndarray, k: int) -> tuple[np.ndarray, ...]:
    """Moments of the abscissae sigma = x - x[k] (2k+1, ...) from the middle point of each window.

    Returns <sigma^2>, <sigma^4>, cov(sigma^2, sigma^4), var(sigma^2) and the mean square of
    the cubic sigma (sigma^2 - <sigma^4> / <sigma^2>), each of shape (...).
    """
    # T = (sigma, sigma^2, sigma^2, sigma^2, sigma^4): the moments are the sums over the window
    # of T[0:3] T[0:5:2] = (sigma sigma, sigma^2 sigma^2, sigma^2 sigma^4), one einsum
    T = np.empty((5,) + x.shape)
    sig, sq = T[0], T[1]
    np.subtract(x, x[k], out=sig)
    np.multiply(sig, sig, out=sq)
    T[2:4] = sq
    np.multiply(sq, sq, out=T[4])
    m2, m4, m6 = einsum("fw...,fw...->f...", T[0:3], T[0:5:2]) / np.array(float(x.shape[0]))
    # <(sigma (sigma^2 - r))^2> = m6 - 2 r m4 + r^2 m2 = m6 - m4^2 / m2 for r = m4 / m2
    return m2, m4, m6 - m2 * m4, m4 - m2 * m2, m6 - m4 * m4 / m2


def _scalar_rates(kappa, tau, s, k):
    """The tilt's rates kappa', tau, 2 kappa' tau + kappa tau' (each (B, m)) from kappa and tau.

    kappa' and tau' are divided differences over +-k points (`_derivative`).
    """
    dkappa, dtau = _derivative(np.array([kappa, tau]), s, k, 1)
    return dkappa, tau, _TWO * dkappa * tau + kappa * dtau


def _bending_vector_rates(F, kappa, s, k):
    """The rates kappa'' - kappa tau^2 and the tilt's of `_scalar_rates`, from B = kappa b.

    With the Frenet equations B' = kappa' b - kappa tau n and
    B'' = (kappa'' - kappa tau^2) b - (2 kappa' tau + kappa tau') n + kappa^2 tau t, these are
    b . B'' and (b . B', -n . B' / kappa (0 where kappa is), -n . B''), each (B, m), with B'
    and B'' divided differences over +-k frames of the fitted bending vectors (3, B, m). B is
    the bending moment over EI: smooth where EI changes and where kappa dips while the normal
    turns fast (a soft tip in 3D), where kappa'' and kappa tau^2 are both large and nearly
    cancel. The scalar form (`_scalar_rates`) is exact on a helix, this one is not (the
    differences of a turning vector).
    """
    t, nrm, b = F
    B = kappa * b
    dB, ddB = _derivative(B, s, k, 1), _derivative(B, s, k, 2)
    nz = kappa != 0
    tau = np.where(nz, -_dot_cf(nrm, dB), 0.0) / np.where(nz, kappa, 1.0)
    return _dot_cf(b, ddB), (_dot_cf(b, dB), tau, -_dot_cf(nrm, ddB))


def _untilt(F, kappa, rates, mom):
    """Remove the leading tilt of the window's principal axis from the frames F (3, 3, B, m).

    On a window around the middle point, the curve is
    r = sigma t + (kappa sigma^2 / 2 + kappa' sigma^3 / 6) n + kappa tau sigma^3 / 6 b + ...;
    the odd cubic terms tilt the principal axis (Eq. (13)) away from the tangent, by
    kappa' <sigma^4> / (6 <sigma^2>) towards n and kappa tau <sigma^4> / (6 <sigma^2>) towards
    b (0.2 degrees on a loaded 3D rod at k = 3, which leaks 0.4 % of a strong twisting moment
    into the projected balance). The tilt is taken off with the estimated kappa and `rates`:
    kappa', tau and 2 kappa' tau + kappa tau' (each (B, m)).
    """
    t, nrm, b = F
    dkappa, tau, twist = rates
    m2, m4, cov24, var2, v3 = mom
    c = m4 / (_SIX * m2)
    # The normal turns about t by theta towards b (cov(y, z) / var(y) in the plane normal to t).
    nz = np.abs(kappa) > _ZERO
    theta = (twist * cov24 / _TWELVE + dkappa * tau * v3 / _NINE) / (np.where(nz, kappa, _ONE)
                                                                    * var2)
    theta = np.minimum(np.maximum(np.where(nz, theta, _ZERO), _MINUS_MAX_TURN), _MAX_TURN)
    out = np.empty(F.shape)  # the new frames (t, n, b)
    t_new = _unit_cf(t - (c * dkappa) * nrm - (c * kappa * tau) * b, out=out[0])
    nrm = nrm - theta * b
    _unit_cf(nrm - _dot_cf(nrm, t_new) * t_new, out=out[1])
    _cross_cf(out[0], out[1], out=out[2])
    return out


def _window_bias(excess: np.ndarray, mom: tuple[np.ndarray, ...]) -> np.ndarray:
    """Leading-order bias of the windowed circle fit's curvature, shape (..., m).

    In the osculating plane a curve with curvature kappa(sigma) and torsion tau projects to
    y = kappa sigma^2 / 2 + (kappa'' - kappa tau^2) sigma^4 / 24 + (the circle's own terms and
    odd terms). A circle (and, to leading order, Taubin's fit) absorbs its own terms exactly and
    the odd ones by a tilt, so the even excess biases the fitted curvature by
    (kappa'' - kappa tau^2) c with c = cov(sigma^2, sigma^4) / (12 var(sigma^2)) over the
    window: c = 0.80 h^2 for 7 equally spaced points (a helix at 50 points: -0.07 %; the
    curvature's variation on a loaded rod: up to 0.2 % at k = 3, 0.4 % at k = 4).
    `excess` is kappa'' - kappa tau^2 (..., m): a second divided difference over +-k points of
    the fitted curvatures (constant beyond the first and last points where that fits) less
    kappa tau^2, or b . B'' (`_bending_vector_rates`).
    """
    cov24, var2 = mom[2], mom[3]
    return cov24 / (_TWELVE * var2) * excess


def _pad(a: np.ndarray, k: int, vector: bool) -> np.ndarray:
    """Put the estimates of the interior points back at their indices, NaN at the ends."""
    axis = -2 if vector else -1
    shape = list(a.shape)
    shape[axis] += 2 * k
    out = np.full(shape, np.nan)
    if vector:
        out[..., k:shape[-2] - k, :] = a
    else:
        out[..., k:shape[-1] - k] = a
    return out
