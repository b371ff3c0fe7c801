"""The second solver: the inextensible, unshearable Kirchhoff rod, by shooting.

The equations, their integration and the shooting on the clamp moment are rodload's forward
model (`rodload._kirchhoff_model`, `rodload._kirchhoff_shooting`): the same model the
`"model"` estimator fits, so the simulator and the estimator share one copy of it. It is
independent of Exudyn but not of the `"model"` estimator; Exudyn (`sim._exudyn_rod`) is the
ground truth and the independent check of both. Here the
solved shape is sampled at dense knots with its material frames for a `RodEquilibrium`.
"""

from __future__ import annotations

import time

import numpy as np

from rodload import DidNotConverge, Rod
from rodload._kirchhoff_model import RTOL
from rodload._kirchhoff_shooting import (
    CONTINUATION_STEP,
    MAX_LOAD,
    TOLERANCE,
    kirchhoff_shape_from_tip_wrench,
)
from sim._equilibrium import RodEquilibrium
from sim._solver_common import SolverDidNotConverge

DEFAULT_KNOTS = 128
"""Output knots minus one; the arcs between knots interpolate far below 1e-6 of L."""


def kirchhoff_settings(knots: int) -> dict:
    """The settings that define a Kirchhoff solve (part of the cache key)."""
    return {"knots": int(knots), "rtol": RTOL, "root_tol": TOLERANCE,
            "continuation_step": CONTINUATION_STEP, "max_load": MAX_LOAD,
            "integrator": "DOP853", "model": "rodload.kirchhoff_shape"}


def solve_kirchhoff(rod: Rod, force: np.ndarray, moment: np.ndarray, gravity: np.ndarray,
                    knots: int, clamp_position: np.ndarray,
                    clamp_rotation: np.ndarray) -> RodEquilibrium:
    """Solve the inextensible Kirchhoff rod by shooting on the clamp moment.

    Parameters are as for `sim.solve_rod` (validated there); `knots` + 1 output points.

    Raises
    ------
    SolverDidNotConverge
        With the load fraction reached, if the shooting does not converge or the load is
        beyond its bound (`rodload._kirchhoff_shooting.MAX_LOAD`).
    """
    t0 = time.perf_counter()
    try:
        shape = kirchhoff_shape_from_tip_wrench(rod, force, moment, gravity,
                                                clamp_position=clamp_position,
                                                clamp_rotation=clamp_rotation, frames=True)
    except DidNotConverge as exc:
        raise SolverDidNotConverge(str(exc), getattr(exc, "load_fraction", 0.0)) from None
    s = np.linspace(0.0, rod.length, knots + 1)
    info = {"seconds": time.perf_counter() - t0,
            "tip_moment_residual": float(np.max(np.abs(shape.tip_moment - moment)))}
    return RodEquilibrium(rod=rod, force=force, moment=moment, gravity=gravity,
                          solver="kirchhoff", knot_s=s, knot_positions=shape.positions(s),
                          knot_frames=shape.frames(s), settings=kirchhoff_settings(knots),
                          info=info)
