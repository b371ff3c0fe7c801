"""Checks of `estimate_tip_wrench`'s inputs, and the checked points the estimators share.

Each check raises `ValueError` naming the argument, what was expected and what came.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from rodload._bspline import SPLINE_DEGREE
from rodload._frames import DEFAULT_WINDOW, add_reduce
from rodload._rod import Rod

METHODS = ("kirchhoff", "paper", "bspline", "model")
FRAMES = ("literal", "corrected")
_ZERO = np.array(0.0)  # a 0-d operand: numpy converts a Python number anew on every call


@dataclass(frozen=True)
class _Checked:
    """Checked points of a batch, component-first, with what the checks computed (internal)."""

    P: np.ndarray  # (3, B, n) points [m]
    ds: np.ndarray  # (B, n - 1) chord lengths [m]
    rel: np.ndarray  # (3, B, n) points relative to the first one [m]
    rel2: np.ndarray  # (B, n) |rel|^2 [m^2]

    def chunk(self, start: int, stop: int) -> _Checked:
        """Shapes start:stop of the batch."""
        return _Checked(self.P[:, start:stop], self.ds[start:stop], self.rel[:, start:stop],
                        self.rel2[start:stop])


def _check_inputs(points, rod, gravity, method, window, min_deflection, check_points=True):
    """Validate and normalise the inputs; returns (checked points, g, k)."""
    if not isinstance(rod, Rod):
        raise ValueError(f"rod: expected a rodload.Rod, got {type(rod).__name__}")
    if method not in METHODS:
        raise ValueError(f"method: expected one of {list(METHODS)}, got {method!r}")
    if rod.naturally_curved:
        curvature = [list(sec.natural_curvature) for sec in rod.sections]
        raise ValueError(f"rod: the {method} method models a rod that is straight when "
                         f"unloaded, got natural_curvature = "
                         f"{curvature[0] if rod.uniform else curvature} 1/m")
    p = np.asarray(points, dtype=float)
    if p.ndim < 2 or p.shape[-1] != 3:
        raise ValueError(f"points: expected an array of shape (n_points, 3), got shape {p.shape}")
    if not np.isfinite(p).all():
        bad = np.argwhere(~np.isfinite(p))[0]
        raise ValueError(f"points: expected finite values, got non-finite values "
                         f"(first at index {tuple(int(i) for i in bad[:-1])})")
    g = np.asarray(gravity, dtype=float)
    if g.shape != (3,) or not np.isfinite(g).all():
        raise ValueError(f"gravity: expected 3 finite numbers, got {np.asarray(gravity)!r}")
    if not (np.isfinite(min_deflection) and 0 <= min_deflection < 1):
        raise ValueError(f"min_deflection: expected a number in [0, 1), got {min_deflection!r}")
    n = p.shape[-2]
    if n == 0:
        raise ValueError("points: expected points along the rod, got none (0 rows)")
    if method == "model":  # its window and frames are checked by the fit
        k = None
    elif method == "bspline":
        if window is not None:
            raise ValueError(f"window: the bspline method has no window, got {window!r}")
        k = None
        need = SPLINE_DEGREE + 2
        if n < need:
            raise ValueError(f"points: too few points for the bspline method: expected at least "
                             f"{need}, got {n}")
    else:
        k = DEFAULT_WINDOW if window is None else window
        if isinstance(k, bool) or not isinstance(k, int | np.integer) or k < 1:
            raise ValueError(f"window: expected a whole number >= 1, got {window!r}")
        k = int(k)
        if 2 * k + 1 > n:
            raise ValueError(f"window: a window of 2k+1 = {2 * k + 1} points is wider than the "
                             f"rod's {n} points")
        if n < 2 * k + 3:
            raise ValueError(f"points: too few points for the window: k = {k} needs at least "
                             f"2k+3 = {2 * k + 3} points (3 with a full window), got {n}")
    if not check_points:
        return None, g, k
    # Component-first (3, B, n) from here, as the kernels take them.
    c, seg = _checked_segments(p.reshape(-1, n, 3).transpose(2, 0, 1).copy())
    ds, rel2 = c.ds, c.rel2
    tiny = 1e-9 * max(float(np.sqrt(rel2.max())), 1e-300)
    if (ds <= tiny).any():
        i = np.argwhere(ds <= tiny)[0][-1]
        raise ValueError(f"points: expected distinct consecutive points, got repeated points at "
                         f"indices {i} and {i + 1}")
    turn = add_reduce(seg[..., 1:] * seg[..., :-1], axis=0)
    if (turn <= _ZERO).any():
        i = np.argwhere(turn <= 0)[0][-1]
        raise ValueError(f"points: expected points ordered along the rod (clamp to tip), got "
                         f"points out of order: the path turns back by more than 90 degrees at "
                         f"index {i + 1}")
    return c, g, k


def _checked(P: np.ndarray) -> _Checked:
    """The `_Checked` of component-first points (3, B, n), without the checks."""
    return _checked_segments(P)[0]


def _checked_segments(P: np.ndarray) -> tuple[_Checked, np.ndarray]:
    """`_checked` and the segments between consecutive points (3, B, n - 1) [m]."""
    seg = P[..., 1:] - P[..., :-1]
    ds = np.sqrt(add_reduce(seg * seg, axis=0))
    rel = P - P[..., :1]
    return _Checked(P, ds, rel, add_reduce(rel * rel, axis=0)), seg


def _spline_noise(method: str, noise: list) -> np.ndarray | None:
    """The B-spline's smoothing noise of a chunk: None (estimated) unless every shape has one.

    A per-point noise enters as its root mean square (the discrepancy principle's sigma).
    """
    if method != "bspline" or any(sigma is None for sigma in noise):
        return None
    return np.array([np.sqrt(np.mean(np.square(sigma))) for sigma in noise])


def _noise_per_shape(noise, point_std, shape: tuple) -> list:
    """The `noise` / `point_std` arguments, checked, as one value per shape.

    `shape` is (n_shapes, n_points). `noise` is one standard deviation for every coordinate;
    `point_std` one a point (n_points,) or, for a batch, one a point of each shape
    (n_shapes, n_points). Each shape gets None (estimate it), a float or an (n_points,) array.
    """
    B, n = shape
    if noise is not None and point_std is not None:
        raise ValueError("noise, point_std: expected one of them (one sigma for all points, or "
                         "one a point), got both")
    if noise is not None:
        if isinstance(noise, bool) or not isinstance(noise, int | float | np.floating) or not (
                math.isfinite(noise) and noise >= 0):
            raise ValueError(f"noise: expected one standard deviation >= 0 [m], got {noise!r}")
        return [float(noise)] * B
    if point_std is None:
        return [None] * B
    a = np.asarray(point_std, dtype=float)
    allowed = [(n,)] + ([(B, n)] if B > 1 else [])
    if a.shape not in allowed:
        raise ValueError(f"point_std: expected a standard deviation per point [m] of shape "
                         f"{' or '.join(str(x) for x in allowed)}, got shape {a.shape}")
    if not (np.isfinite(a).all() and (a >= 0).all()):
        raise ValueError(f"point_std: expected finite values >= 0 [m], got {point_std!r}")
    return [a.copy()] * B if a.ndim == 1 else list(a.copy())


def _literal(method: str, frames: str | None) -> bool:
    """Whether `method` runs on the paper's literal robust frames."""
    if frames is None:
        return method == "paper"
    if method == "bspline" or frames not in FRAMES:
        allowed = "None" if method == "bspline" else f"one of {list(FRAMES)} or None"
        raise ValueError(f"frames: expected {allowed} for the {method} method, got {frames!r}")
    return frames == "literal"
