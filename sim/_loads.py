"""Time-varying tip loads for the rod dynamics: `TipLoad`, a dead tip wrench as a function of time.

A load is ``w(t) = w_offset + a(t) w_amplitude`` (force first, then moment, world frame, the
moment about the tip point, docs/conventions.md) with the profile ``a(t)`` of its kind, or a
recorded history of wrenches interpolated linearly in time.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import numpy.typing as npt

from rodload._inputs import vector3

KINDS = ("constant", "ramp", "step", "sine", "history")


def _finite(value, name: str, unit: str, minimum: float | None = None,
            strict: bool = False) -> float:
    if isinstance(value, bool) or not isinstance(value, int | float | np.integer | np.floating):
        raise ValueError(f"{name}: expected a number{unit}, got {value!r}")
    v = float(value)
    if not np.isfinite(v) or (minimum is not None and (v <= minimum if strict else v < minimum)):
        bound = "" if minimum is None else f" {'>' if strict else '>='} {minimum:g}"
        raise ValueError(f"{name}: expected a finite number{bound}{unit}, got {value!r}")
    return v


@dataclass(frozen=True, eq=False)
class TipLoad:
    """A dead tip wrench that varies in time (world frame, SI units).

    ``w(t) = (offset_force, offset_moment) + a(t) (force, moment)``, with the profile ``a(t)``:

    ============ ==================================================================
    kind         a(t)
    ============ ==================================================================
    "constant"   1
    "ramp"       0 before `start`, (t - start) / duration during `duration`, then 1
    "step"       0 up to and including `start`, 1 after it
    "sine"       0 before `start`, sin(2 pi frequency (t - start) + phase) after it
    "history"    the recorded `wrenches` at `times`, interpolated linearly, held
                 constant before the first and after the last time (plus the offset)
    ============ ==================================================================

    A release (a preloaded rod let go at t = 0) is a step from the preload to zero:
    ``TipLoad("step", force=-f, offset_force=f)``.

    Parameters
    ----------
    kind : {"constant", "ramp", "step", "sine", "history"}
        The profile.
    force : array_like, shape (3,)
        Amplitude of the tip force, world frame [N] (unused by "history").
    moment : array_like, shape (3,)
        Amplitude of the tip moment about the tip point, world frame [N m] (unused by
        "history").
    start : float
        Time the ramp, step or sine begins [s].
    duration : float
        Duration of the ramp [s], > 0 for "ramp".
    frequency : float
        Frequency of the sine [Hz], > 0 for "sine".
    phase : float
        Phase of the sine at `start` [rad].
    offset_force, offset_moment : array_like, shape (3,)
        Constant part of the wrench, world frame [N], [N m].
    times : array_like, shape (n,)
        "history": strictly increasing sample times [s].
    wrenches : array_like, shape (n, 6)
        "history": the tip wrench (fx, fy, fz, mx, my, mz) at `times` [N, N m].

    Raises
    ------
    ValueError
        If a field is missing, of the wrong shape or not finite (the message names it).
    """

    kind: str
    force: npt.ArrayLike = (0.0, 0.0, 0.0)
    moment: npt.ArrayLike = (0.0, 0.0, 0.0)
    start: float = 0.0
    duration: float = 0.0
    frequency: float = 0.0
    phase: float = 0.0
    offset_force: npt.ArrayLike = (0.0, 0.0, 0.0)
    offset_moment: npt.ArrayLike = (0.0, 0.0, 0.0)
    times: npt.ArrayLike | None = None
    wrenches: npt.ArrayLike | None = None
    _amplitude: np.ndarray = field(init=False, repr=False, compare=False)
    _offset: np.ndarray = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        if self.kind not in KINDS:
            raise ValueError(f"kind: expected one of {list(KINDS)}, got {self.kind!r}")
        set_ = object.__setattr__
        set_(self, "force", vector3(self.force, "force", " [N]"))
        set_(self, "moment", vector3(self.moment, "moment", " [N m]"))
        set_(self, "offset_force", vector3(self.offset_force, "offset_force", " [N]"))
        set_(self, "offset_moment", vector3(self.offset_moment, "offset_moment", " [N m]"))
        set_(self, "start", _finite(self.start, "start", " [s]"))
        set_(self, "phase", _finite(self.phase, "phase", " [rad]"))
        set_(self, "duration", _finite(self.duration, "duration", " [s]", 0.0,
                                       strict=self.kind == "ramp"))
        set_(self, "frequency", _finite(self.frequency, "frequency", " [Hz]", 0.0,
                                        strict=self.kind == "sine"))
        if self.kind == "history":
            if self.times is None or self.wrenches is None:
                raise ValueError("history: expected `times` (n,) [s] and `wrenches` (n, 6), "
                                 f"got times={self.times!r}, wrenches={self.wrenches!r}")
            t = np.asarray(self.times, dtype=float)
            w = np.asarray(self.wrenches, dtype=float)
            if t.ndim != 1 or len(t) < 1 or not np.all(np.isfinite(t)):
                raise ValueError(f"times: expected a 1-D array of finite times [s], got shape "
                                 f"{t.shape}")
            if np.any(np.diff(t) <= 0):
                raise ValueError("times: expected strictly increasing times, got a step "
                                 f"of {np.diff(t).min():g} s")
            if w.shape != (len(t), 6) or not np.all(np.isfinite(w)):
                raise ValueError(f"wrenches: expected a finite array of shape ({len(t)}, 6) "
                                 f"(force then moment, one row per time), got shape {w.shape}")
            set_(self, "times", t)
            set_(self, "wrenches", w)
        elif self.times is not None or self.wrenches is not None:
            raise ValueError(f"times, wrenches: only for kind 'history', got kind {self.kind!r}")
        set_(self, "_amplitude", np.concatenate([self.force, self.moment]))
        set_(self, "_offset", np.concatenate([self.offset_force, self.offset_moment]))

    def profile(self, t: npt.ArrayLike) -> np.ndarray:
        """The profile a(t), shape of `t` (not for "history").

        Parameters
        ----------
        t : array_like, shape (...)
            Times [s].
        """
        t = np.asarray(t, dtype=float)
        if self.kind == "constant":
            return np.ones_like(t)
        if self.kind == "ramp":
            return np.clip((t - self.start) / self.duration, 0.0, 1.0)
        if self.kind == "step":
            return (t > self.start).astype(float)
        if self.kind == "sine":
            return np.where(t >= self.start, np.sin(2 * np.pi * self.frequency
                                                    * (t - self.start) + self.phase), 0.0)
        raise ValueError("profile: a 'history' load has no profile; use wrench(t)")

    def wrench(self, t: npt.ArrayLike) -> np.ndarray:
        """The tip wrench at times `t`.

        Parameters
        ----------
        t : array_like, shape (...)
            Times [s].

        Returns
        -------
        ndarray, shape (..., 6)
            (fx, fy, fz, mx, my, mz), world frame, the moment about the tip [N, N m].
        """
        t = np.asarray(t, dtype=float)
        if self.kind == "history":
            flat = t.reshape(-1)
            w = np.stack([np.interp(flat, self.times, self.wrenches[:, i]) for i in range(6)],
                         axis=-1).reshape(*t.shape, 6)
            return self._offset + w
        return self._offset + self.profile(t)[..., None] * self._amplitude

    def wrench_at(self, t: float) -> tuple[list[float], list[float]]:
        """Force [N] and moment [N m] at one time `t` [s] as lists (the solver's callback)."""
        if self.kind == "history":
            w = self.wrench(t)
        else:
            w = self._offset + float(self.profile(t)) * self._amplitude
        return w[:3].tolist(), w[3:].tolist()
