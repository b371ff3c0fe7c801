"""Ground truth for rodload: rod simulators, the virtual stereo rig and its renderer."""

from sim._cache import ShapeCache
from sim._equilibrium import RodEquilibrium, RodSamples, solve_rod
from sim._exudyn_rod import DEFAULT_ELEMENTS, SolverDidNotConverge

__all__ = [
    "DEFAULT_ELEMENTS",
    "RodEquilibrium",
    "RodSamples",
    "ShapeCache",
    "SolverDidNotConverge",
    "solve_rod",
]
