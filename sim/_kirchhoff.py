"""Independent cross-check: an inextensible, unshearable Kirchhoff rod solved by shooting.

The clamped rod obeys (world frame, material arc length s, ' = d/ds)::

    p' = d1,   R' = hat(u) R,   u = R C^-1 R^T m,   m' = -p' x n,   n(s) = f + rho A g (L - s)

with C = diag(GJ, EI, EI) in the material frame (d1 the tangent) and n(s) the force that
the distal part [s, L] exerts, known in closed form for dead loads on an inextensible rod.
The unknown is the clamp moment m(0); `scipy.optimize.root` drives m(L) to the applied tip
moment, with `scipy.integrate.solve_ivp` (DOP853) integrating from the clamp. The first guess
is the small-deflection clamp moment; large loads are reached by continuation in the load
fraction, which also keeps the solve on the branch that grows from the straight rod (the one
Exudyn's load stepping follows).
"""

from __future__ import annotations

import time

import numpy as np
from scipy import integrate, optimize

from rodload import Rod
from sim._equilibrium import RodEquilibrium
from sim._solver_common import SolverDidNotConverge, load_size

DEFAULT_KNOTS = 128
"""Output knots minus one; the arcs between knots interpolate far below 1e-6 of L."""

_RTOL = 1e-10
_ROOT_TOL = 1e-10
_STEP_SIZE = 3.0  # continuation: dimensionless load [rad] per step


def kirchhoff_settings(knots: int) -> dict:
    """The settings that define a Kirchhoff solve (part of the cache key)."""
    return {"knots": int(knots), "rtol": _RTOL, "root_tol": _ROOT_TOL,
            "continuation_step": _STEP_SIZE, "integrator": "DOP853"}


def _orthonormal(r: np.ndarray) -> np.ndarray:
    u, _, vt = np.linalg.svd(r)
    return u @ vt


class _Shooting:
    def __init__(self, rod: Rod, force, moment, gravity, clamp_position, clamp_rotation):
        self.rod = rod
        self.length = rod.length
        self.force = force
        self.moment = moment
        self.weight = rod.mass_per_length * gravity  # [N/m]
        self.compliance = 1.0 / np.array([rod.torsional_stiffness, rod.bending_stiffness,
                                          rod.bending_stiffness])
        self.y0_pose = np.concatenate([clamp_position, clamp_rotation.ravel()])
        self.scale = rod.bending_stiffness / rod.length  # [N m], natural moment unit
        self.fraction = 1.0

    def rhs(self, s: float, y: np.ndarray) -> np.ndarray:
        """Right-hand side for a batch of trajectories, y of shape (b * 15,)."""
        y = y.reshape(-1, 15)
        r = y[:, 3:12].reshape(-1, 3, 3)
        m = y[:, 12:15]
        n = self.fraction * (self.force + self.weight * (self.length - s))
        local = self.compliance * np.einsum("bji,bj->bi", r, m)  # material curvature
        u = np.einsum("bij,bj->bi", r, local)  # world Darboux vector
        d1 = r[:, :, 0]
        dr = np.cross(u[:, None, :], np.swapaxes(r, 1, 2))  # rows u x d_i
        out = np.empty_like(y)
        out[:, 0:3] = d1
        out[:, 3:12] = np.swapaxes(dr, 1, 2).reshape(-1, 9)
        out[:, 12:15] = -np.cross(d1, n)
        return out.ravel()

    def integrate(self, m0: np.ndarray, t_eval=None):
        """Integrate from the clamp for clamp moments m0 of shape (b, 3) [N m]."""
        m0 = np.atleast_2d(m0)
        y0 = np.concatenate([np.repeat(self.y0_pose[None], len(m0), axis=0), m0], axis=1)
        return integrate.solve_ivp(self.rhs, (0.0, self.length), y0.ravel(), method="DOP853",
                                   rtol=_RTOL, atol=_RTOL * self.scale * 1e-3,
                                   t_eval=t_eval)

    def residual(self, m0_scaled: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Scaled tip-moment mismatch (3,) and its Jacobian (3, 3) by forward differences.

        The base and the three perturbed shots share one integration (one step sequence).
        """
        eps = 1e-7 * max(1.0, float(np.max(np.abs(m0_scaled))))
        batch = m0_scaled[None, :] + np.vstack([np.zeros(3), eps * np.eye(3)])
        sol = self.integrate(batch * self.scale)
        if not sol.success:
            return np.full(3, 1e6), np.eye(3)
        tip = sol.y[:, -1].reshape(4, 15)[:, 12:15] / self.scale
        fun = tip[0] - self.fraction * self.moment / self.scale
        jac = (tip[1:] - tip[0]).T / eps
        return fun, jac

    def guess(self) -> np.ndarray:
        """Small-deflection clamp moment (Eq. (4) on the straight rod), scaled."""
        d = self.y0_pose[3:12].reshape(3, 3)[:, 0] * self.length
        m0 = self.fraction * (self.moment + np.cross(d, self.force)
                              + np.cross(d / 2, self.weight * self.length))
        return m0 / self.scale


def _newton(residual, x: np.ndarray, max_iter: int = 15) -> tuple[np.ndarray, bool, int, str]:
    """Newton's method with step halving on |residual|; returns (x, ok, shots, message)."""
    fun, jac = residual(x)
    shots = 1
    for _ in range(max_iter):
        norm = np.max(np.abs(fun))
        if norm < 1e-11:
            return x, True, shots, "converged"
        try:
            step = np.linalg.solve(jac, -fun)
        except np.linalg.LinAlgError:
            return x, False, shots, "singular Jacobian"
        for _halving in range(8):
            trial_fun, trial_jac = residual(x + step)
            shots += 1
            if np.max(np.abs(trial_fun)) < norm:
                break
            step = step / 2
        else:
            return x, False, shots, "no descent"
        x, fun, jac = x + step, trial_fun, trial_jac
    return x, bool(np.max(np.abs(fun)) < 1e-9), shots, "iteration limit"


def solve_kirchhoff(rod: Rod, force: np.ndarray, moment: np.ndarray, gravity: np.ndarray,
                    knots: int, clamp_position: np.ndarray,
                    clamp_rotation: np.ndarray) -> RodEquilibrium:
    """Solve the inextensible Kirchhoff rod by shooting on the clamp moment.

    Parameters are as for `sim.solve_rod` (validated there); `knots` + 1 output points.

    Raises
    ------
    SolverDidNotConverge
        With the load fraction reached, if the shooting does not converge.
    """
    t0 = time.perf_counter()
    shot = _Shooting(rod, force, moment, gravity, clamp_position, clamp_rotation)
    size = load_size(rod, force, moment, gravity)
    steps = max(1, int(np.ceil(size / _STEP_SIZE)))
    reached = 0.0
    evaluations = 0
    history: list[np.ndarray] = []
    for k in range(1, steps + 1):
        shot.fraction = k / steps
        if not history:
            start = shot.guess()
        elif len(history) == 1:  # m(0) grows about linearly with the load at first
            start = history[-1] * k / (k - 1)
        else:  # linear extrapolation in the load fraction along the branch
            start = 2 * history[-1] - history[-2]
        x, ok, used, message = _newton(shot.residual, start)
        evaluations += used
        if not ok:  # fall back on SciPy's hybrid Powell method from the same start
            sol = optimize.root(shot.residual, start, jac=True, method="hybr", tol=_ROOT_TOL)
            evaluations += sol.nfev
            x, message = sol.x, sol.message
            ok = sol.success and np.max(np.abs(shot.residual(x)[0])) < 1e-9
        if not ok:
            raise SolverDidNotConverge(
                f"Kirchhoff shooting did not converge: reached load fraction {reached:.4g} of 1 "
                f"({steps} continuation steps; {message})", reached)
        history.append(x)
        reached = shot.fraction
    s = np.linspace(0.0, rod.length, knots + 1)
    final = shot.integrate(history[-1] * shot.scale, t_eval=s)
    positions = final.y[0:3].T.copy()
    frames = _orthonormal(final.y[3:12].T.reshape(-1, 3, 3))
    info = {"seconds": time.perf_counter() - t0, "continuation_steps": steps,
            "shots": evaluations, "tip_moment_residual": float(np.max(np.abs(
                final.y[12:15, -1] - moment)))}
    return RodEquilibrium(rod=rod, force=force, moment=moment, gravity=gravity,
                          solver="kirchhoff", knot_s=s, knot_positions=positions,
                          knot_frames=frames, settings=kirchhoff_settings(knots), info=info)
