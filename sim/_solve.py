"""`solve_rod`: the static equilibrium of a clamped rod, by either solver, through the cache.

It checks the inputs, picks the solver (`sim._exudyn_rod` or `sim._kirchhoff`, imported when
first used) and looks the solve up in a `ShapeCache` when one is given.
"""

from __future__ import annotations

import numpy as np
import numpy.typing as npt

from rodload import Rod
from rodload._inputs import vector3 as _vector3
from sim._equilibrium import RodEquilibrium

SOLVERS = ("exudyn", "kirchhoff")


def _rotation(value: npt.ArrayLike | None) -> np.ndarray:
    if value is None:
        return np.eye(3)
    r = np.asarray(value, dtype=float)
    if r.shape != (3, 3) or not np.all(np.isfinite(r)):
        raise ValueError(f"clamp_rotation: expected a (3, 3) rotation matrix, got shape {r.shape}")
    if not np.allclose(r.T @ r, np.eye(3), atol=1e-9) or np.linalg.det(r) < 0:
        raise ValueError("clamp_rotation: expected a proper rotation matrix (R^T R = I, det = 1)")
    return r


def solve_rod(rod: Rod, force: npt.ArrayLike = (0, 0, 0), moment: npt.ArrayLike = (0, 0, 0),
              gravity: npt.ArrayLike = (0, 0, -9.81), *, solver: str = "exudyn",
              elements: int | None = None, clamp_position: npt.ArrayLike = (0, 0, 0),
              clamp_rotation: npt.ArrayLike | None = None, cache=None,
              richardson: bool = True, mid_force: npt.ArrayLike = (0, 0, 0),
              clamp_stiffness: float | None = None) -> RodEquilibrium:
    """Static equilibrium of a clamped rod under a dead tip wrench and self-weight.

    Parameters
    ----------
    rod : Rod
        Geometry and material [SI].
    force : array_like, shape (3,)
        Tip force f(L), world frame [N] (dead load).
    moment : array_like, shape (3,)
        Tip moment m(L) about the tip point, world frame [N m] (dead load).
    gravity : array_like, shape (3,)
        Gravitational acceleration, world frame [m/s^2]; self-weight is rho A g per length.
    solver : {"exudyn", "kirchhoff"}
        "exudyn": geometrically exact (extensible, shearable) beam elements;
        "kirchhoff": inextensible, unshearable Kirchhoff rod by shooting (SciPy).
    elements : int, optional
        Exudyn element count (default `DEFAULT_ELEMENTS`), or the Kirchhoff solver's number
        of output knots minus one (default 128).
    clamp_position : array_like, shape (3,)
        Clamp point p(0), world frame [m].
    clamp_rotation : array_like, shape (3, 3), optional
        Clamp frame (columns d1, d2, d3 at s = 0) in the world; default identity (rod along +x).
    cache : ShapeCache, optional
        Look the solve up there first and store it after.
    richardson : bool
        Exudyn only: Richardson-extrapolate the `elements` and `elements` / 2 meshes (both
        solved anyway, the coarse one as the fine one's start), removing the 1/N^2 error
        term; False gives the plain element solution (used for the convergence study).
    mid_force : array_like, shape (3,)
        Exudyn only: a dead point force at mid-length s = L/2, world frame [N] (an unmodelled
        load of the model-mismatch study).
    clamp_stiffness : float, optional
        Exudyn only: a compliant clamp, a rotational spring of this stiffness about every
        axis [N m/rad] (the clamp point stays fixed); None is rigid.

    A rod with a `natural_curvature` (Exudyn only) is, unloaded, its natural arc.

    Returns
    -------
    RodEquilibrium

    Raises
    ------
    ValueError
        On bad input (the message says what was expected).
    SolverDidNotConverge
        If the solve fails; `.load_fraction` is the fraction of the loads reached.
    """
    if not isinstance(rod, Rod):
        raise ValueError(f"rod: expected a rodload.Rod, got {type(rod).__name__}")
    force = _vector3(force, "force")
    moment = _vector3(moment, "moment")
    gravity = _vector3(gravity, "gravity")
    clamp_position = _vector3(clamp_position, "clamp_position")
    clamp_rotation = _rotation(clamp_rotation)
    if solver not in SOLVERS:
        raise ValueError(f"solver: expected one of {list(SOLVERS)}, got {solver!r}")
    if elements is not None and (isinstance(elements, bool)
                                 or not isinstance(elements, int | np.integer) or elements < 1):
        raise ValueError(f"elements: expected a whole number >= 1, got {elements!r}")
    mid_force = _vector3(mid_force, "mid_force")
    if clamp_stiffness is not None and (isinstance(clamp_stiffness, bool) or not isinstance(
            clamp_stiffness, int | float) or not np.isfinite(clamp_stiffness)
            or clamp_stiffness <= 0):
        raise ValueError(f"clamp_stiffness: expected a finite number > 0 [N m/rad] or None, "
                         f"got {clamp_stiffness!r}")
    imperfect = rod.naturally_curved or mid_force.any() or clamp_stiffness is not None
    if imperfect and solver != "exudyn":
        raise ValueError(f"solver: a natural curvature, a mid-length force or a compliant "
                         f"clamp needs the exudyn solver, got {solver!r}")
    if solver == "exudyn":
        from sim._exudyn_rod import (
            DEFAULT_ELEMENTS,
            Imperfections,
            exudyn_settings,
            solve_exudyn,
        )

        n = DEFAULT_ELEMENTS if elements is None else int(elements)
        imperfections = Imperfections(
            natural_curvature=rod.natural_curvature if rod.uniform else (0.0, 0.0),
            mid_force=tuple(mid_force.tolist()),
            clamp_stiffness=None if clamp_stiffness is None else float(clamp_stiffness))
        settings = exudyn_settings(n, richardson, imperfections)

        def compute() -> RodEquilibrium:
            return solve_exudyn(rod, force, moment, gravity, n, clamp_position, clamp_rotation,
                                richardson, imperfections)
    else:
        from sim._kirchhoff import DEFAULT_KNOTS, kirchhoff_settings, solve_kirchhoff

        n = DEFAULT_KNOTS if elements is None else int(elements)
        settings = kirchhoff_settings(n)

        def compute() -> RodEquilibrium:
            return solve_kirchhoff(rod, force, moment, gravity, n, clamp_position,
                                   clamp_rotation)
    if cache is None:
        return compute()
    return cache.get_or_solve(rod=rod, force=force, moment=moment, gravity=gravity,
                              solver=solver, settings=settings, clamp_position=clamp_position,
                              clamp_rotation=clamp_rotation, compute=compute)
