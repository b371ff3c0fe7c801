"""Dormand and Prince's explicit Runge-Kutta 8(5,3) with dense output, for small systems.

The method, step-size control and dense output of `scipy.integrate.solve_ivp(...,
method="DOP853")`, step for step (its coefficients, error norm, initial step and step
factors), in one loop without `solve_ivp`'s per-step machinery: the rod's right-hand side
costs tens of microseconds, and the solver's bookkeeping was as much again. `integrate`
is a function of one arc-length interval and one right-hand side, so that a rod made of
sections integrates section by section, each from the last one's end state.

References
----------
Hairer, Norsett and Wanner, Solving Ordinary Differential Equations I (1993), sec. II.10
(DOP853); scipy.integrate.DOP853 (the implementation followed).
"""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np
from scipy.integrate._ivp import dop853_coefficients as _coef

_N_STAGES = _coef.N_STAGES
_A_MAIN = _coef.A[:_N_STAGES, :_N_STAGES].copy()  # row i: stage i's weights on K[:i]
_B = _coef.B
_C = _coef.C[:_N_STAGES].tolist()  # Python floats: the stage's s stays a float
_E3 = _coef.E3
_E5 = _coef.E5
_D = _coef.D
_A_EXTRA = [_coef.A[i, :i].copy() for i in range(_N_STAGES + 1, _coef.N_STAGES_EXTENDED)]
_C_EXTRA = _coef.C[_N_STAGES + 1:].tolist()
_ERROR_EXPONENT = -1.0 / 8.0  # the error estimator's order 7, plus one
_SAFETY, _MIN_FACTOR, _MAX_FACTOR = 0.9, 0.2, 10.0
_MAX_STEPS = 100_000


class DenseSolution:
    """The integrated states at any s of the interval (DOP853's 7th-order interpolant).

    Call it with arc lengths, shape (m,); it returns the states, shape (n, m) (the layout of
    `scipy.integrate.OdeSolution`).

    Attributes
    ----------
    s : ndarray, shape (n_steps + 1,)
        The step boundaries, s[0] and s[-1] the interval's ends.
    y_end : ndarray, shape (n,)
        The states at s[-1].
    n_evaluations : int
        Right-hand side evaluations spent.
    """

    def __init__(self, s: np.ndarray, y_old: np.ndarray, F: np.ndarray, y_end: np.ndarray,
                 n_evaluations: int) -> None:
        self.s = s
        self._y_old = y_old  # (n_steps, n)
        self._F = F  # (n_steps, 7, n), the interpolant's coefficients per step
        self.y_end = y_end
        self.n_evaluations = n_evaluations

    def __call__(self, s: np.ndarray) -> np.ndarray:
        s = np.atleast_1d(np.asarray(s, dtype=float))
        step = np.clip(np.searchsorted(self.s, s, side="left") - 1, 0, len(self.s) - 2)
        h = self.s[step + 1] - self.s[step]
        x = ((s - self.s[step]) / h)[:, None]
        F = self._F[step]  # (m, 7, n)
        y = np.zeros((len(s), F.shape[2]))
        # Horner's scheme in x and 1 - x alternately (scipy's Dop853DenseOutput)
        for i in range(F.shape[1] - 1, -1, -1):
            y += F[:, i]
            y *= x if (F.shape[1] - 1 - i) % 2 == 0 else 1.0 - x
        y += self._y_old[step]
        return y.T


def _rms(v: np.ndarray) -> float:
    return float(np.sqrt(v @ v / len(v)))


def integrate(fun: Callable[[float, np.ndarray], np.ndarray], interval: tuple[float, float],
              y0: np.ndarray, rtol: float, atol: float) -> DenseSolution:
    """Integrate y' = fun(s, y) over `interval` = (s0, s1), s1 > s0, from y(s0) = y0.

    Parameters
    ----------
    fun : callable
        fun(s, y) -> y', y of shape (n,); it may return a view of a buffer it reuses only if
        it copies nothing the caller keeps (its result is copied here).
    interval : (float, float)
        The arc-length interval, s1 > s0.
    y0 : ndarray, shape (n,)
    rtol, atol : float
        Relative and absolute tolerance per component (scipy's error norm).

    Returns
    -------
    DenseSolution

    Raises
    ------
    ValueError
        If the step size underflows or the steps run out (the message says where).
    """
    s0, s1 = float(interval[0]), float(interval[1])
    y = np.array(y0, dtype=float)
    n = len(y)
    K = np.empty((_coef.N_STAGES_EXTENDED, n))
    f = np.array(fun(s0, y), dtype=float)
    n_eval = 1
    # the initial step (scipy's select_initial_step, Hairer's II.4)
    scale = atol + np.abs(y) * rtol
    d0, d1 = _rms(y / scale), _rms(f / scale)
    h0 = 1e-6 if d0 < 1e-5 or d1 < 1e-5 else 0.01 * d0 / d1
    h0 = min(h0, s1 - s0)
    f1 = fun(s0 + h0, y + h0 * f)
    n_eval += 1
    d2 = _rms((f1 - f) / scale) / h0
    h1 = (max(1e-6, h0 * 1e-3) if d1 <= 1e-15 and d2 <= 1e-15
          else (0.01 / max(d1, d2)) ** (1.0 / 8.0))
    h_abs = min(100 * h0, h1, s1 - s0)
    s = s0
    knots, y_olds, Fs = [s0], [], []
    for _ in range(_MAX_STEPS):
        if s >= s1:
            break
        min_step = 10 * abs(math.nextafter(s, math.inf) - s)
        h_abs = max(h_abs, min_step)
        rejected = False
        while True:
            if h_abs < min_step:
                raise ValueError(f"the step size fell below {min_step:.3g} at s = {s:.6g}")
            s_new = min(s + h_abs, s1)
            h = s_new - s
            h_abs = abs(h)
            K[0] = f
            hA = h * _A_MAIN
            for i in range(1, _N_STAGES):
                K[i] = fun(s + _C[i] * h, y + np.dot(hA[i, :i], K[:i]))
            y_new = y + np.dot(h * _B, K[:_N_STAGES])
            K[_N_STAGES] = fun(s_new, y_new)
            f_new = K[_N_STAGES]  # a row of K: the extra stages below leave it
            n_eval += _N_STAGES
            scale = atol + np.maximum(np.abs(y), np.abs(y_new)) * rtol
            err5 = (_E5 @ K[:_N_STAGES + 1]) / scale
            err3 = (_E3 @ K[:_N_STAGES + 1]) / scale
            e5, e3 = float(err5 @ err5), float(err3 @ err3)
            error = 0.0 if e5 == 0 and e3 == 0 else h_abs * e5 / math.sqrt((e5 + 0.01 * e3) * n)
            if error < 1:
                factor = (_MAX_FACTOR if error == 0
                          else min(_MAX_FACTOR, _SAFETY * error ** _ERROR_EXPONENT))
                if rejected:
                    factor = min(1.0, factor)
                h_abs *= factor
                break
            h_abs *= max(_MIN_FACTOR, _SAFETY * error ** _ERROR_EXPONENT)
            rejected = True
        # the dense output's three extra stages and coefficients (scipy's DOP853)
        for i, (a, c) in enumerate(zip(_A_EXTRA, _C_EXTRA, strict=True), start=_N_STAGES + 1):
            K[i] = fun(s + c * h, y + np.dot(h * a, K[:i]))
        n_eval += len(_C_EXTRA)
        F = np.empty((_coef.INTERPOLATOR_POWER, n))
        dy = y_new - y
        F[0] = dy
        F[1] = h * f - dy
        F[2] = 2 * dy - h * (f_new + f)
        F[3:] = h * (_D @ K)
        knots.append(s_new)
        y_olds.append(y)
        Fs.append(F)
        s, y, f = s_new, y_new, f_new.copy()
    else:
        raise ValueError(f"{_MAX_STEPS} steps did not reach s = {s1:.6g} (stopped at "
                         f"s = {s:.6g})")
    return DenseSolution(np.array(knots), np.array(y_olds), np.array(Fs), y, n_eval)
