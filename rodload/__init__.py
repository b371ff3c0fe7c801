"""rodload: tip force and moment of a thin elastic rod from its 3D shape.

The estimator a robot would run (numpy, SciPy, OpenCV only). Ground truth lives in `sim`,
studies in `scenarios`, the command line in `rodload_cli`.
"""

from rodload._bound import WrenchBound, tip_wrench_bound
from rodload._bspline import frames_from_bspline, noise_level
from rodload._errors import DidNotConverge, ExitStatus, PartialShapeError
from rodload._estimate import (
    MAX_RELATIVE_STD,
    METHODS,
    MIN_DEFLECTION,
    SingularEstimate,
    TipWrench,
    estimate_tip_wrench,
    estimate_tip_wrenches,
    wrench_jacobian,
)
from rodload._frames import DEFAULT_WINDOW, Frames, arc_length, frames_from_centerline
from rodload._kirchhoff_model import KirchhoffShape, kirchhoff_shape
from rodload._kirchhoff_shooting import kirchhoff_shape_from_tip_wrench
from rodload._model_fit import ModelFit, fit_rod_model
from rodload._plausibility import LENGTH_TOLERANCE, Clamp, Coverage, clamp_pose, coverage_of_points
from rodload._plausibility import UNKNOWN as CLAMP_UNKNOWN
from rodload._points_file import (
    PointsFile,
    points_from_csv,
    points_to_csv,
    read_points_file,
    write_points_file,
)
from rodload._rod import (
    MAX_RADIUS_RATIO,
    PHYSICAL_RANGES,
    STANDARD_GRAVITY,
    NonUniformRodError,
    Rod,
    RodSection,
    load_rod,
    rod_from_dict,
    rod_to_toml,
)
from rodload._selfweight import selfweight_moments
from rodload._wrench import WrenchSolution, kirchhoff_system, paper_system, solve_wrench

__all__ = [
    "CLAMP_UNKNOWN",
    "Clamp",
    "Coverage",
    "LENGTH_TOLERANCE",
    "MAX_RADIUS_RATIO",
    "PHYSICAL_RANGES",
    "clamp_pose",
    "coverage_of_points",
    "DEFAULT_WINDOW",
    "DidNotConverge",
    "ExitStatus",
    "PartialShapeError",
    "PointsFile",
    "points_from_csv",
    "points_to_csv",
    "read_points_file",
    "write_points_file",
    "MAX_RELATIVE_STD",
    "METHODS",
    "MIN_DEFLECTION",
    "Frames",
    "SingularEstimate",
    "TipWrench",
    "WrenchSolution",
    "arc_length",
    "estimate_tip_wrench",
    "estimate_tip_wrenches",
    "frames_from_bspline",
    "frames_from_centerline",
    "fit_rod_model",
    "kirchhoff_shape",
    "kirchhoff_shape_from_tip_wrench",
    "KirchhoffShape",
    "ModelFit",
    "tip_wrench_bound",
    "WrenchBound",
    "kirchhoff_system",
    "noise_level",
    "paper_system",
    "selfweight_moments",
    "solve_wrench",
    "wrench_jacobian",
    "STANDARD_GRAVITY",
    "Rod",
    "RodSection",
    "NonUniformRodError",
    "load_rod",
    "rod_from_dict",
    "rod_to_toml",
]
