"""Ground truth for rodload: rod simulators, the virtual stereo rig and its renderer."""

from sim._boards import BoardSpec, CalibrationViews, render_calibration_views
from sim._cache import ShapeCache
from sim._camera import Camera
from sim._equilibrium import RodEquilibrium, RodSamples
from sim._exudyn_rod import DEFAULT_ELEMENTS
from sim._render import RenderOptions, render_rod, render_stereo
from sim._rig import StereoRig, load_rig, rig_from_dict, rig_to_toml
from sim._solve import solve_rod
from sim._solver_common import SolverDidNotConverge

__all__ = [
    "DEFAULT_ELEMENTS",
    "BoardSpec",
    "CalibrationViews",
    "Camera",
    "RenderOptions",
    "StereoRig",
    "load_rig",
    "render_calibration_views",
    "render_rod",
    "render_stereo",
    "rig_from_dict",
    "rig_to_toml",
    "RodEquilibrium",
    "RodSamples",
    "ShapeCache",
    "SolverDidNotConverge",
    "solve_rod",
]
