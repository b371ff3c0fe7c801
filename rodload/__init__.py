"""rodload: tip force and moment of a thin elastic rod from its 3D shape.

The estimator a robot would run (numpy, SciPy, OpenCV only). Ground truth lives in `sim`,
studies in `scenarios`, the command line in `rodload_cli`.
"""

from rodload._rod import STANDARD_GRAVITY, Rod, load_rod, rod_from_dict, rod_to_toml

__all__ = [
    "STANDARD_GRAVITY",
    "Rod",
    "load_rod",
    "rod_from_dict",
    "rod_to_toml",
]
