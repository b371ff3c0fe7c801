"""Plausibility of measured points against the rod: units, order and completeness.

The estimator's balance (paper Eq. (4)) takes the points as the rod from some arc length to
the tip. Points that do not fit the rod give a wrong wrench with no sign of it: in millimetres
(a 1000 times longer rod), from the tip to the clamp (the force's sign flips), or with the tip
cut off (the internal wrench at the last point, not the tip's). `coverage_of_points` tells
these apart (docs/conventions.md, "Plausibility of points"):

- the points' arc length longer than the rod beyond `LENGTH_TOLERANCE`: an error naming the
  likely unit;
- with the clamp's position known (by default the origin, docs/conventions.md): points that
  start far from the clamp and end near it are reversed (an error), and so are points of a
  rod curled back to its clamp whose last segment arrives against the clamp's direction
  more than their first leaves along it; points that start away
  from it lack the base, which the balance does not need: the result says from which arc
  length they run; points that end short of the rod's length from the clamp lack the tip:
  `PartialShapeError` unless allowed, and then the wrench is the internal wrench at the last
  point;
- with the clamp unknown, a shape shorter than the rod beyond the tolerance is refused unless
  allowed (the arc length alone cannot tell which end is missing).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from rodload._bspline import noise_level
from rodload._errors import PartialShapeError
from rodload._frames import einsum
from rodload._inputs import vector3

UNKNOWN = "unknown"
"""Value of `clamp_position` (or `clamp_direction`) that says the clamp's pose is not known."""

DEFAULT_CLAMP_POSITION = (0.0, 0.0, 0.0)
DEFAULT_CLAMP_DIRECTION = (1.0, 0.0, 0.0)

LENGTH_TOLERANCE = 0.03
"""Largest mismatch between the points' arc length and the rod's length, and largest distance
of the first point from the clamp for the base to count as present, relative to the length
(plus three standard deviations of the length's noise). The stereo reconstructions of the
studies come out up to 1.3 % short (vision sensitivity study, 53 reconstructions of the
260 mm rod: 3.4 mm); 3 % is a bit over twice that."""

# 0-d operands: numpy converts a Python number anew on every call (as `rodload._frames`)
_ZERO, _HALF, _ONE, _MINUS_ONE, _SIX, _25_SQUARED = (
    np.array(v) for v in (0.0, 0.5, 1.0, -1.0, 6.0, 625.0))
_TINY, _SMALL_ANGLE, _HALF_PI = np.array(1e-300), np.array(1e-6), np.array(np.pi / 2)

_UNITS = ((1e3, "millimetres"), (1e2, "centimetres"), (1 / 0.0254, "inches"),
          (1e6, "micrometres"))


@dataclass(frozen=True)
class Clamp:
    """Where the clamp is, in the points' frame, if known.

    Attributes
    ----------
    position : ndarray, shape (3,) or None
        Clamp position [m]; None if unknown.
    direction : ndarray, shape (3,) or None
        Unit tangent of the rod at the clamp; None if unknown.
    """

    position: np.ndarray | None
    direction: np.ndarray | None


@dataclass(frozen=True)
class Coverage:
    """Which part of the rod a shape's points cover.

    Attributes
    ----------
    s_start : ndarray, shape (n_shapes,)
        Arc length from the clamp at which the points start [m] (0: the base is there); NaN
        where the clamp is unknown and the shape is shorter than the rod.
    at_tip : ndarray of bool, shape (n_shapes,)
        True where the points reach the tip (the wrench is the tip's); False where the tip is
        missing or may be (allowed: the wrench is the internal one at the last point).
    length : ndarray, shape (n_shapes,)
        Arc length the points span, corrected for the noise [m].
    """

    s_start: np.ndarray
    at_tip: np.ndarray
    length: np.ndarray


def clamp_pose(clamp_position: npt.ArrayLike | str | None = None,
               clamp_direction: npt.ArrayLike | str | None = None) -> Clamp:
    """The clamp's pose from the estimator's keyword arguments.

    Parameters
    ----------
    clamp_position : array_like, shape (3,), "unknown" or None
        Clamp position in the points' frame [m]; None: the origin (docs/conventions.md);
        "unknown": not known.
    clamp_direction : array_like, shape (3,), "unknown" or None
        Tangent of the rod at the clamp (any length > 0); None: +x when the position is the
        default or given, unknown when the position is unknown; "unknown": not known.

    Returns
    -------
    Clamp

    Raises
    ------
    ValueError
        If a value is not three finite numbers (or zero, for the direction) nor "unknown".
    """
    if clamp_position is None and clamp_direction is None:
        return _DEFAULT_CLAMP
    position_unknown = isinstance(clamp_position, str)
    if position_unknown and clamp_position != UNKNOWN:
        raise ValueError(f"clamp_position: expected 3 numbers, None or {UNKNOWN!r}, got "
                         f"{clamp_position!r}")
    if isinstance(clamp_direction, str) and clamp_direction != UNKNOWN:
        raise ValueError(f"clamp_direction: expected 3 numbers, None or {UNKNOWN!r}, got "
                         f"{clamp_direction!r}")
    position = None if position_unknown else vector3(
        DEFAULT_CLAMP_POSITION if clamp_position is None else clamp_position, "clamp_position",
        " [m]")
    if isinstance(clamp_direction, str) or (clamp_direction is None and position_unknown):
        direction = None
    else:
        direction = vector3(DEFAULT_CLAMP_DIRECTION if clamp_direction is None
                            else clamp_direction, "clamp_direction", " [m]")
        norm = float(np.linalg.norm(direction))
        if norm == 0:
            raise ValueError("clamp_direction: expected a non-zero vector, got 0 0 0")
        direction = direction / norm
    return Clamp(position, direction)


def _default_clamp() -> Clamp:
    """`clamp_pose()`'s default clamp, computed once, its arrays read-only."""
    position = vector3(DEFAULT_CLAMP_POSITION, "clamp_position", " [m]")
    direction = vector3(DEFAULT_CLAMP_DIRECTION, "clamp_direction", " [m]")
    direction = direction / float(np.linalg.norm(direction))
    for a in (position, direction):
        a.setflags(write=False)
    return Clamp(position, direction)


_DEFAULT_CLAMP = _default_clamp()


def arc_length_of_noisy_points(points: np.ndarray, sigma: np.ndarray) -> np.ndarray:
    """Arc length of noisy points, the noise's lengthening and the chords' shortening taken out.

    Chords are taken between points at least 25 sigma apart (every `stride`-th point, at
    least 8 chords); each squared chord loses the 6 sigma^2 that independent noise of sigma
    per coordinate adds to it on average (E|dp + e|^2 = |dp|^2 + 6 sigma^2), and each chord
    becomes the arc of the circle through it that turns by the angle phi between it and its
    neighbours: arc = chord phi / (2 sin(phi / 2)).

    Parameters
    ----------
    points : ndarray, shape (B, n, 3)
        Ordered points [m].
    sigma : ndarray, shape (B,)
        Noise standard deviation per coordinate [m].

    Returns
    -------
    ndarray, shape (B,)
        [m]
    """
    B, n, _ = points.shape
    seg = points[:, 1:] - points[:, :-1]
    chords2 = einsum("bij,bij->bi", seg, seg)
    s2 = _SIX * sigma * sigma
    spacing2 = chords2.sum(axis=1) / np.array(float(n - 1))  # mean squared chord
    coarse = _25_SQUARED * s2 / _SIX > spacing2  # chords shorter than 25 sigma
    out = _arcs(seg, chords2, s2)
    if not coarse.any():
        return out
    stride = np.ones(B, dtype=int)
    stride[coarse] = np.clip(np.ceil(25 * sigma[coarse] / np.sqrt(spacing2[coarse])), 1,
                             max(1, (n - 1) // 8))
    for k in np.unique(stride[stride > 1]):  # one pass per stride (none for sparse points)
        rows = stride == k
        idx = np.unique(np.r_[np.arange(0, n, k), n - 1])
        sub = np.diff(points[rows][:, idx], axis=1)
        out[rows] = _arcs(sub, einsum("bij,bij->bi", sub, sub), s2[rows])
    return out


def _arcs(seg: np.ndarray, chords2: np.ndarray, s2: np.ndarray) -> np.ndarray:
    """Summed arcs over chords `seg` (B, m, 3) of squared lengths `chords2`, noise s2 off."""
    chords = np.sqrt(np.maximum(chords2 - s2[:, None], _ZERO))
    if seg.shape[1] < 2:
        return chords.sum(axis=1)
    norm = np.sqrt(chords2)
    cos = einsum("bij,bij->bi", seg[:, 1:], seg[:, :-1]) / np.maximum(
        norm[:, 1:] * norm[:, :-1], _TINY)
    turn = np.arccos(np.minimum(np.maximum(cos, _MINUS_ONE), _ONE))  # at inner points (B, m - 1)
    phi = np.empty(chords.shape)  # the turn at each chord: its ends' mean, the end's at the ends
    phi[:, 0], phi[:, -1] = turn[:, 0], turn[:, -1]
    np.add(turn[:, 1:], turn[:, :-1], out=phi[:, 1:-1])
    phi[:, 1:-1] *= _HALF
    half = _HALF * np.minimum(phi, _HALF_PI)
    factor = np.where(half > _SMALL_ANGLE, half / np.sin(np.maximum(half, _SMALL_ANGLE)), _ONE)
    return (chords * factor).sum(axis=1)


def _unit_hint(ratio: float) -> str:
    """The unit mistake a ratio of the points' length to the rod's suggests, or ""."""
    for factor, name in _UNITS:
        if abs(ratio / factor - 1) < 0.25:
            return f"; are the points in {name}? expected metres"
        if abs(ratio * factor - 1) < 0.25:
            return f"; is the rod's length (or are the points) in another unit ({name} " \
                   f"vs metres)? expected both in metres"
    return ""


def coverage_of_points(points: npt.ArrayLike, length: float, clamp: Clamp,
                       allow_partial: bool = False) -> Coverage:
    """Check that points fit the rod and say which part of it they cover.

    Parameters
    ----------
    points : array_like, shape (B, n, 3)
        Checked points (finite, distinct, ordered as given), in the clamp's frame [m].
    length : float
        The rod's length L [m].
    clamp : Clamp
        From `clamp_pose`.
    allow_partial : bool
        Accept points that lack the tip (or may lack it, the clamp unknown); the result then
        says the wrench is not the tip's.

    Returns
    -------
    Coverage

    Raises
    ------
    ValueError
        Points longer than the rod or a unit's factor shorter (naming the likely unit),
        reversed (tip to clamp), or not a part of this rod with this clamp (starting too far
        from it for their length).
    PartialShapeError
        The tip missing (or, the clamp unknown, possibly missing) and `allow_partial` False.
    """
    p = np.asarray(points, dtype=float)
    B, n = p.shape[:2]
    sigma = noise_level(p) if n >= 7 else np.zeros(B)
    measured = arc_length_of_noisy_points(p, sigma)
    if B == 1 and (one := _coverage_of_one(p[0], measured, float(sigma[0]), length, clamp,
                                           allow_partial)):
        return one
    tol = LENGTH_TOLERANCE * length + 3 * math.sqrt(2) * sigma
    ratio = measured / length
    pct = f"{100 * LENGTH_TOLERANCE:g} %"

    def where(b: int) -> str:
        return f"shape {b}: " if B > 1 else ""

    def span(b: int) -> str:
        return (f"the points span {measured[b]:.4g} m along the curve, the rod is "
                f"{length:.4g} m long ({ratio[b]:.4g} times)")

    for b in _first(measured > length + tol):
        hint = _unit_hint(ratio[b]) or ("; check that the points and the rod file are of the "
                                        "same rod, in metres")
        raise ValueError(f"points: {where(b)}expected at most the rod's length (tolerance "
                         f"{pct}), got longer: {span(b)}{hint}")
    for b in _first(ratio < 0.2):
        if hint := _unit_hint(ratio[b]):
            raise ValueError(f"points: {where(b)}expected about the rod's length, got "
                             f"{span(b)}{hint}")
    short = measured < length - tol
    if clamp.position is None:
        for b in _first(short & (not allow_partial)):
            raise PartialShapeError(
                f"points: {where(b)}{span(b)}, short by more than the tolerance of {pct}; with "
                f"the clamp's position unknown the arc length cannot tell a missing base "
                f"(harmless) from a missing tip (the wrench would be the internal one at the "
                f"last point, not the tip's): give the clamp's position, or allow a partial "
                f"shape")
        return Coverage(s_start=np.where(short, np.nan, 0.0), at_tip=~short, length=measured)
    ends = p[:, [0, -1]] - clamp.position  # the first and last points, (B, 2, 3)
    first = ends[:, 0]
    d_first, d_last = np.sqrt(einsum("bei,bei->eb", ends, ends))
    reversed_ = (d_first > tol) & (d_last <= tol)
    if clamp.direction is not None:
        # Both ends near the clamp (a rod curled back on itself): the end that leaves the clamp
        # along its direction is the base. Reversed points arrive there against it.
        both = (d_first <= tol) & (d_last <= tol)
        if both.any():
            t_first = p[:, 1] - p[:, 0]
            t_last = p[:, -1] - p[:, -2]
            leaves = t_first @ clamp.direction / np.linalg.norm(t_first, axis=1)
            arrives = -(t_last @ clamp.direction) / np.linalg.norm(t_last, axis=1)
            reversed_ |= both & (arrives > leaves)
    for b in _first(reversed_):
        raise ValueError(
            f"points: {where(b)}expected points ordered from the clamp to the tip, got them "
            f"reversed: the first point is {d_first[b]:.4g} m from the clamp at "
            f"{_fmt(clamp.position)}, the last {d_last[b]:.4g} m (reverse the rows)")
    gap = np.where(d_first > tol, d_first, 0.0)
    if clamp.direction is not None and gap.any():
        # The missing base as a circular arc leaving the clamp along its direction: the chord
        # makes half the arc's turning angle a with the tangent, arc = chord a / sin a.
        cos_a = first @ clamp.direction / np.maximum(d_first, 1e-300)
        a = np.minimum(np.arccos(np.clip(cos_a, -1.0, 1.0)), np.pi / 2)
        gap = gap * np.where(a > 1e-8, a / np.sin(np.maximum(a, 1e-8)), 1.0)
    end = gap + measured
    for b in _first(end > length + tol):
        raise ValueError(
            f"points: {where(b)}expected a part of the rod from its clamp at "
            f"{_fmt(clamp.position)}, got points that start {d_first[b]:.4g} m from it and "
            f"span {measured[b]:.4g} m, together {end[b]:.4g} m, longer than the rod "
            f"({length:.4g} m): is the clamp elsewhere (give its position, or say it is "
            f"unknown) or are the points in another frame?")
    missing_tip = end < length - tol
    for b in _first(missing_tip & (not allow_partial)):
        raise PartialShapeError(
            f"points: {where(b)}the tip is missing: the points end at arc length {end[b]:.4g} m "
            f"from the clamp, {length - end[b]:.4g} m short of the rod's length {length:.4g} m "
            f"(tolerance {pct}); the wrench there is the internal wrench at the last point, "
            f"not the tip's; allow a partial shape to get it")
    return Coverage(s_start=gap, at_tip=~missing_tip, length=measured)


def _coverage_of_one(p: np.ndarray, measured: np.ndarray, sigma: float, length: float,
                     clamp: Clamp, allow_partial: bool) -> Coverage | None:
    """`coverage_of_points` of one shape's points p (n, 3) that pass its checks, else None.

    The same decisions in Python floats (on arrays of one element numpy's call overhead is most
    of the time); None where a check fails, for the vectorised code to raise its message.
    `measured` is the points' arc length (1,) [m], `sigma` their noise [m].
    """
    arc = float(measured[0])
    tol = LENGTH_TOLERANCE * length + 3 * math.sqrt(2) * sigma
    ratio = arc / length
    if arc > length + tol or (ratio < 0.2 and _unit_hint(ratio)):
        return None
    short = arc < length - tol
    if clamp.position is None:
        if short and not allow_partial:
            return None
        return Coverage(s_start=np.array([math.nan if short else 0.0]),
                        at_tip=np.array([not short]), length=measured)
    first = (p[0] - clamp.position).tolist()
    last = (p[-1] - clamp.position).tolist()
    d_first = math.sqrt(first[0] * first[0] + first[1] * first[1] + first[2] * first[2])
    d_last = math.sqrt(last[0] * last[0] + last[1] * last[1] + last[2] * last[2])
    if d_first > tol and d_last <= tol:
        return None  # reversed
    direction = clamp.direction
    if direction is not None and d_first <= tol and d_last <= tol:
        t_first, t_last = p[1] - p[0], p[-1] - p[-2]
        leaves = t_first @ direction / np.linalg.norm(t_first)
        arrives = -(t_last @ direction) / np.linalg.norm(t_last)
        if arrives > leaves:
            return None  # reversed, curled back to the clamp
    gap = d_first if d_first > tol else 0.0
    if direction is not None and gap:  # the missing base as an arc (`coverage_of_points`)
        cos_a = float(np.dot(first, direction)) / max(d_first, 1e-300)
        a = min(math.acos(min(max(cos_a, -1.0), 1.0)), math.pi / 2)
        gap = gap * (a / math.sin(max(a, 1e-8)) if a > 1e-8 else 1.0)
    end = gap + arc
    if end > length + tol or (end < length - tol and not allow_partial):
        return None
    return Coverage(s_start=np.array([gap]), at_tip=np.array([not end < length - tol]),
                    length=measured)


def _first(mask: np.ndarray) -> list[int]:
    """The index of the first True in `mask`, as a list of none or one."""
    return [int(np.argmax(mask))] if mask.any() else []


def _fmt(v: np.ndarray) -> str:
    return "(" + ", ".join(f"{x:.4g}" for x in v) + ")"
