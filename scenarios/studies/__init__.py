"""The studies of the report, one module each, and their order in it (`STUDIES`).

Each study is a `Study` (see `scenarios.studies._common`): the scenario file it reads, its
summary, its tables, figures and text. A new study is a module here and a line in
`STUDIES`; a new estimator is a name in `scenarios._scenario.METHODS` and its colour and
label in `_rows.COLOURS` and `_rows.LABELS`.
"""

from scenarios.studies._common import (
    CASE_COLUMNS,
    COLOURS,
    DEFAULT_METHOD,
    LABELS,
    METHOD_ORDER,
    Study,
    StudyData,
    flat_rows,
)
from scenarios.studies.coverage_noise import CoverageNoise
from scenarios.studies.fig5_fig6_simulated_rods import SimulatedRods
from scenarios.studies.fig9_internal_moments import InternalMoments
from scenarios.studies.fig11_cantilevers import Cantilevers
from scenarios.studies.fig12_c_s_shapes import CSShapes
from scenarios.studies.model_mismatch import ModelMismatch
from scenarios.studies.moving_rods import MovingRods
from scenarios.studies.rig_robustness import RigRobustness
from scenarios.studies.sensitivity_noise_window import NoiseWindow
from scenarios.studies.singular_configurations import SingularConfigurations
from scenarios.studies.stepped_rods import SteppedRods
from scenarios.studies.vision_sensitivity import VisionSensitivity

STUDIES: tuple[Study, ...] = (
    SimulatedRods(),
    InternalMoments(),
    Cantilevers(),
    CSShapes(),
    NoiseWindow(),
    VisionSensitivity(),
    SingularConfigurations(),
    CoverageNoise(),
    ModelMismatch(),
    SteppedRods(),
    RigRobustness(),
    MovingRods(),
)
"""The report's studies, in the order of its sections."""

__all__ = [
    "CASE_COLUMNS",
    "COLOURS",
    "DEFAULT_METHOD",
    "LABELS",
    "METHOD_ORDER",
    "STUDIES",
    "Study",
    "StudyData",
    "flat_rows",
]
