"""The Kirchhoff rod under a given tip wrench: shooting on the clamp moment.

For dead tip loads and self-weight the clamp force is known in closed form,
n(0) = f(L) + rho A g L, so only the clamp moment m(0) is unknown: Newton's method on
m(L; m(0)) = m_tip, with the Jacobian dm(L)/dm(0) from the forward model's variational
equations (`kirchhoff_shape`), step halving on the residual, and SciPy's hybrid Powell
method (`scipy.optimize.root`) as its fall-back. The first guess is the small-deflection clamp
moment; large loads are reached by continuation in the load fraction, which keeps the
solution on the branch that grows from the straight rod.
"""

from __future__ import annotations

import math

import numpy as np
import numpy.typing as npt
from scipy import optimize

from rodload._errors import DidNotConverge
from rodload._inputs import unit_vector3 as _unit
from rodload._inputs import vector3 as _vector3
from rodload._kirchhoff_model import KirchhoffShape, kirchhoff_shape
from rodload._rod import Rod

CONTINUATION_STEP = 3.0
"""Dimensionless load [rad] per continuation step."""

MAX_LOAD = 200.0
"""Largest dimensionless load (|f| L^2 + |m| L + rho A |g| L^3) / EI attempted, about 32 turns
of the rod; the adaptive integration's step count grows with the load, so beyond it the
shooting stops at once."""

MAX_NEWTON = 15
"""Newton iterations per continuation step."""

TOLERANCE = 1e-10
"""Largest component of the dimensionless tip-moment mismatch (m(L) - m_tip) L / EI."""


def load_size(rod: Rod, force: np.ndarray, moment: np.ndarray, gravity: np.ndarray) -> float:
    """The dimensionless load ``(|f| L^2 + |m| L + rho A |g| L^3) / EI``.

    About the tip rotation [rad] a small-deflection solve would give; rho A L is the rod's
    mass and EI its `Rod.mean_bending_stiffness` on a rod of sections.
    """
    return float((np.linalg.norm(force) * rod.length**2 + np.linalg.norm(moment) * rod.length
                  + rod.mass * np.linalg.norm(gravity) * rod.length**2)
                 / rod.mean_bending_stiffness)


class _Shot:
    """The tip-moment mismatch at one load fraction, dimensionless (internal)."""

    def __init__(self, rod, force, moment, gravity, position, direction, extensible):
        self.rod, self.force, self.moment, self.gravity = rod, force, moment, gravity
        self.extensible = extensible
        self.position, self.direction = position, direction
        self.unit = rod.mean_bending_stiffness / rod.length  # [N m]
        self.fraction = 1.0
        self.shots = 0
        self.last: KirchhoffShape | None = None

    def clamp_force(self) -> np.ndarray:
        return self.fraction * (self.force + self.rod.mass * self.gravity)

    def shape(self, x: np.ndarray, sensitivities: str | None = "moment") -> KirchhoffShape:
        self.shots += 1
        return kirchhoff_shape(self.rod, self.clamp_force(), x * self.unit,
                               self.fraction * self.gravity, clamp_position=self.position,
                               clamp_direction=self.direction, sensitivities=sensitivities,
                               extensible=self.extensible)

    def __call__(self, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Mismatch (3,) and its Jacobian (3, 3) at the scaled clamp moment x."""
        try:
            sh = self.shape(x)
        except ValueError:  # the integration failed: a mismatch that Newton backs away from
            return np.full(3, 1e6), np.eye(3)
        self.last = sh
        fun = (sh.tip_moment - self.fraction * self.moment) / self.unit
        jac = sh.tip_wrench_jacobian()[3:6]  # d m(L) / d m(0), dimensionless in SI ratio
        return fun, jac

    def guess(self) -> np.ndarray:
        """Small-deflection clamp moment (paper Eq. (4) on the straight rod), scaled."""
        d = self.direction * self.rod.length
        s = np.linspace(0.0, self.rod.length, 257)
        first = np.trapezoid(s * self.rod.mass_per_length_at(s), s)  # int s rho A ds [kg m]
        m0 = self.fraction * (self.moment + np.cross(d, self.force)
                              + np.cross(self.direction * first, self.gravity))
        return m0 / self.unit


def _newton(residual, x: np.ndarray) -> tuple[np.ndarray, bool, str]:
    """Newton's method with step halving on max |residual|; returns (x, ok, message)."""
    fun, jac = residual(x)
    for _ in range(MAX_NEWTON):
        norm = np.max(np.abs(fun))
        if norm < TOLERANCE:
            return x, True, "converged"
        try:
            step = np.linalg.solve(jac, -fun)
        except np.linalg.LinAlgError:
            return x, False, "singular Jacobian"
        for _halving in range(8):
            trial_fun, trial_jac = residual(x + step)
            if np.max(np.abs(trial_fun)) < norm:
                break
            step = step / 2
        else:
            return x, False, "no descent"
        x, fun, jac = x + step, trial_fun, trial_jac
    return x, bool(np.max(np.abs(fun)) < 10 * TOLERANCE), "iteration limit"


def kirchhoff_shape_from_tip_wrench(rod: Rod, force: npt.ArrayLike, moment: npt.ArrayLike,
                                    gravity: npt.ArrayLike = (0, 0, -9.81), *,
                                    clamp_position: npt.ArrayLike = (0, 0, 0),
                                    clamp_direction: npt.ArrayLike = (1, 0, 0),
                                    clamp_rotation: npt.ArrayLike | None = None,
                                    sensitivities: str | None = None,
                                    frames: bool = False,
                                    extensible: bool = False) -> KirchhoffShape:
    """The clamped Kirchhoff rod's equilibrium under a dead tip wrench and self-weight.

    Parameters
    ----------
    rod : Rod
    force : array_like, shape (3,)
        Tip force f(L), world frame [N].
    moment : array_like, shape (3,)
        Tip moment m(L) about the tip point, world frame [N m].
    gravity : array_like, shape (3,)
        [m/s^2], world frame.
    clamp_position, clamp_direction : array_like, shape (3,)
        p(0) [m] and the tangent d(0); default the frame of docs/conventions.md.
    clamp_rotation : array_like, shape (3, 3), optional
        The clamp's material frame; its first column replaces `clamp_direction`.
    sensitivities, frames, extensible
        As in `kirchhoff_shape`, for the returned shape (`extensible` for the shooting too).

    Returns
    -------
    KirchhoffShape
        Integrated from the clamp wrench found; its `tip_moment` matches `moment` to
        `TOLERANCE` EI / L.

    Raises
    ------
    ValueError
        On bad input.
    DidNotConverge
        If the shooting fails, or the load is above `MAX_LOAD`; its `load_fraction` is the
        fraction of the loads reached.
    """
    if not isinstance(rod, Rod):
        raise ValueError(f"rod: expected a rodload.Rod, got {type(rod).__name__}")
    f = _vector3(force, "force")
    m = _vector3(moment, "moment")
    g = _vector3(gravity, "gravity")
    p0 = _vector3(clamp_position, "clamp_position")
    if clamp_rotation is not None:
        clamp_direction = np.asarray(clamp_rotation, dtype=float)[:, 0]
    d0 = _unit(clamp_direction, "clamp_direction")
    size = load_size(rod, f, m, g)
    if size > MAX_LOAD:
        exc = DidNotConverge(f"Kirchhoff shooting not attempted: the dimensionless load "
                             f"(|f| L^2 + |m| L + rho A |g| L^3) / EI = {size:.4g} is above "
                             f"its bound {MAX_LOAD:g} (about {MAX_LOAD / (2 * math.pi):.0f} "
                             f"turns of the rod)")
        exc.load_fraction = 0.0
        raise exc
    shot = _Shot(rod, f, m, g, p0, d0, extensible)
    steps = max(1, math.ceil(size / CONTINUATION_STEP))
    history: list[np.ndarray] = []
    reached = 0.0
    for k in range(1, steps + 1):
        shot.fraction = k / steps
        if not history:
            start = shot.guess()
        elif len(history) == 1:  # m(0) grows about linearly with the load at first
            start = history[-1] * k / (k - 1)
        else:  # linear extrapolation in the load fraction along the branch
            start = 2 * history[-1] - history[-2]
        x, ok, message = _newton(shot, start)
        if not ok:
            sol = optimize.root(shot, start, jac=True, method="hybr", tol=TOLERANCE,
                                options={"maxfev": 20 * MAX_NEWTON})
            x, message = sol.x, sol.message
            ok = bool(sol.success and np.max(np.abs(shot(x)[0])) < 10 * TOLERANCE)
        if not ok:
            exc = DidNotConverge(f"Kirchhoff shooting did not converge: reached load fraction "
                                 f"{reached:.4g} of 1 ({steps} continuation steps; {message})")
            exc.load_fraction = reached
            raise exc
        history.append(x)
        reached = shot.fraction
    return kirchhoff_shape(rod, shot.clamp_force(), history[-1] * shot.unit, g,
                           clamp_position=p0, clamp_direction=d0, clamp_rotation=clamp_rotation,
                           sensitivities=sensitivities, frames=frames, extensible=extensible)
