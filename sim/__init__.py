"""Ground truth for rodload: rod simulators, virtual camera rigs and their renderer."""

from sim._boards import BoardSpec, CalibrationViews, render_calibration_views
from sim._cache import ShapeCache
from sim._camera import Camera
from sim._dynamics import (
    Damping,
    DynamicResult,
    bending_frequencies,
    modal_frequencies,
    simulate_dynamic,
)
from sim._equilibrium import RodEquilibrium, RodSamples
from sim._exudyn_rod import DEFAULT_ELEMENTS
from sim._loads import TipLoad
from sim._random_rig import RigDraw, random_rig
from sim._render import (
    RenderOptions,
    radius_along,
    render_rod,
    render_stereo,
    render_views,
    rod_radiances,
)
from sim._rig import (
    Rig,
    StereoRig,
    load_rig,
    rig_from_dict,
    rig_names,
    rig_to_toml,
    rig_values,
    scaled_rig,
)
from sim._sequence import exposure_times, render_sequence
from sim._solve import solve_rod
from sim._solver_common import SolverDidNotConverge

__all__ = [
    "DEFAULT_ELEMENTS",
    "BoardSpec",
    "CalibrationViews",
    "Camera",
    "Damping",
    "DynamicResult",
    "RenderOptions",
    "RigDraw",
    "Rig",
    "StereoRig",
    "load_rig",
    "random_rig",
    "render_calibration_views",
    "render_rod",
    "render_sequence",
    "exposure_times",
    "render_stereo",
    "render_views",
    "rod_radiances",
    "radius_along",
    "rig_from_dict",
    "rig_names",
    "rig_to_toml",
    "rig_values",
    "scaled_rig",
    "RodEquilibrium",
    "RodSamples",
    "ShapeCache",
    "SolverDidNotConverge",
    "TipLoad",
    "bending_frequencies",
    "modal_frequencies",
    "simulate_dynamic",
    "solve_rod",
]
