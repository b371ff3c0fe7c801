"""Scenario files: read, validate and expand a study's TOML description into cases.

A scenario file describes one study: the rod, the tip loads, how the shape is measured
(exact points, noisy points or the full stereo pipeline), the estimators and the sweep
axes. A list value in a ``[[measurement]]`` table is a sweep axis; the cases are the
product of loads, measurement settings and seeds. Every case is a plain dict (JSON-able)
carrying its own explicit seed, and is identified by `case_hash`.

The format (every key checked; an error names the file, the key and what was expected)::

    title = "..."                     # required
    reproduces = "Fig. 5 and Fig. 6"  # the paper's figure
    rod = "rods/paper_sim.toml"       # rod file, relative to this file's folder
    gravity = [0.0, 0.0, -9.81]       # [m/s^2]
    methods = ["paper", "bspline", "kirchhoff"]
    windows = ["default"]             # window half-widths k (ints) or "default"
    seeds = 1                         # a count (seeds 0..n-1) or a list of ints
    record = []                       # extra per-case output: "moments", "points"

    [[load]]                          # one table per ground-truth shape
    name = "planar-1"; shape = "planar"
    force = [0.0, 0.5, 0.0]           # tip force [N], world frame
    moment = [0.0, 0.0, 0.01]         # tip moment about the tip [N m]
    mass = 0.0128                     # optional hanging mass [kg]: adds mass * gravity
    # optional, what a laboratory's model leaves out (the ground truth only; Exudyn):
    natural_curvature = [0.5, 0.0]    # the rod's, about d2, d3 [1/m] (`rodload.Rod`)
    mid_force = [0.0, 0.05, 0.0]      # a dead point force at L/2 [N], world frame
    clamp_stiffness = 0.3             # a compliant clamp [N m/rad]
    rod = "rods/stepped.toml"         # optional: this load's rod instead of the top-level one

    [[model]]                         # optional: the rod model the estimators are given
    name = "E +10 %"                  # (default: one, the truth's rod with self-weight)
    young_modulus_scale = 1.1         # the estimator's E / the true E
    self_weight = true                # false: density unknown, gravity not modelled
    clamp_angle = 0.0                 # error of the clamp direction [deg] and position [m]:
    clamp_offset = 0.0                # for estimators given the clamp pose
    uniform = false                   # true: the uniform rod of the true rod's mean EI
                                      # (`rodload.Rod.uniform_equivalent`)

    [[measurement]]
    kind = "exact" | "noisy" | "stereo" | "rig" | "dynamic" | "dynamic_images"
    n_points = 50                     # or a list (an axis)
    noise = [0.0, 1e-5]               # noisy: Gaussian sigma per coordinate [m]
    # stereo: rig (a preset: paper, biplane, trinocular; or a rig file's path),
    #         pixel_noise [grey levels], blur [px], resolution (scale),
    #         stereo_angle [deg], calibration_error [px],
    #         reconstruction = "curve" (default) | "epipolar" (the paper's Section II),
    #         calibration_seed = 0 (the seed of the rendered board views the rig is
    #         calibrated from; a list is an axis: the cases rest on several calibrations)
    # rig: a random laboratory case drawn from the case's seed (`scenarios._measure_rigs`),
    #      max_size = 4000 (the widest image [px])
    seeds = 2                         # optional: this table's own seeds (not an axis)
    methods = ["kirchhoff", "image"]  # optional: this table's methods (of the scenario's)
    loads = ["planar-1"]              # optional: the loads it measures (default all)

    [smoke]                           # a small version for the test suite
    loads = ["planar-1"]; seeds = 2; windows = [3]
    [[smoke.measurement]]             # replaces the measurement tables when given
"""

from __future__ import annotations

import hashlib
import itertools
import json
import math
import tomllib
from dataclasses import dataclass, field
from pathlib import Path

import rodload
from rodload import load_rod, rod_from_dict

SCENARIO_DIR = Path(__file__).resolve().parent
# every estimator rodload has (a scenario's default), the paper's and the baseline first
IMAGE_METHODS = ("image",)
"""Estimators that take the images, not the points (`rodload.vision.estimate_from_images`):
run on stereo measurements only (a case of exact or noisy points leaves them out)."""
METHODS = ("paper", "bspline", "kirchhoff") + tuple(
    m for m in rodload.METHODS if m not in ("paper", "bspline", "kirchhoff")) + IMAGE_METHODS
ESTIMATORS = METHODS
"""What a study file may list under `methods` (by default it runs them all). "model", the
least-squares fit of the rod model, costs far more a case than the curvature methods
(`rodload bench --only estimate` times both); "image", the rod model fitted to the images,
more again (a stereo case's rendering and reconstruction are the same order)."""
WINDOWLESS_METHODS = ("bspline", "model", *IMAGE_METHODS)  # run with window None
KINDS = ("exact", "noisy", "stereo", "rig", "dynamic", "dynamic_images")
# kinds whose cases run the image methods (a stereo case's images, a moving rod's frames)
IMAGE_KINDS = ("stereo", "dynamic_images")
# the moving-rods study's kinds (scenarios/_measure_dynamic.py): frames of a load's motion
DYNAMIC_KINDS = ("dynamic", "dynamic_images")
DYNAMIC_ARCS = 401  # output points of a motion's simulation; a dynamic case's n_points - 1
#                     divides DYNAMIC_ARCS - 1
# rodload.vision.METHODS; a stereo case without the key is "epipolar", so that an epipolar
# case's hash does not depend on the key
RECONSTRUCTIONS = ("curve", "epipolar")
RECORDS = ("moments", "points")
# The bump of this number invalidates every stored result (a change of the case layout).
CASE_SCHEMA = 1

_TOP_KEYS = {"title", "reproduces", "description", "rod", "gravity", "methods", "windows",
             "seeds", "record", "load", "measurement", "smoke", "elements", "model"}
_LOAD_KEYS = {"name", "shape", "force", "moment", "mass", "natural_curvature", "mid_force",
              "clamp_stiffness", "rod", "motion"}
_MODEL_KEYS = {"name": None, "young_modulus_scale": 1.0, "self_weight": True,
               "clamp_angle": 0.0, "clamp_offset": 0.0, "uniform": False}
_SMOKE_KEYS = {"loads", "seeds", "windows", "methods", "measurement", "models"}
# Per kind: key -> (default, checker name). A list value of a scalar key is a sweep axis.
_MEASUREMENT_KEYS = {
    "exact": {"n_points": 50},
    "noisy": {"n_points": 50, "noise": 0.0},
    "stereo": {"n_points": 50, "rig": "paper", "pixel_noise": None, "blur": None,
               "resolution": 1.0, "stereo_angle": None, "calibration_error": 0.0,
               "reconstruction": "curve", "calibration_seed": 0},
    # a random laboratory rig, shape and images drawn from the case's seed
    # (`scenarios._measure_rigs`); max_size caps the image width [px]
    "rig": {"n_points": 50, "max_size": 4000},
    # the moving-rods study (a load with a motion table): the exact points of each frame's
    # shape at a camera's rate; its exposure [s] (None: half the frame period)
    "dynamic": {"n_points": 51, "fps": 40.0, "exposure": None},
    # the same rod rendered at the camera's rate with motion blur, tracked by the image fit
    "dynamic_images": {"n_points": 50, "fps": 40.0, "exposure": None, "n_frames": 5,
                       "rig": "paper", "pixel_noise": None, "blur": None, "resolution": 1.0,
                       "stereo_angle": None, "calibration_error": 0.0, "calibration_seed": 0},
}


class ScenarioError(ValueError):
    """An invalid scenario file; the message names the file, the key and what was expected."""


@dataclass(frozen=True)
class Scenario:
    """A validated scenario (one study).

    Attributes
    ----------
    name : str
        The file's stem, e.g. "fig11_cantilevers".
    path : Path
    title, reproduces, description : str
    rod : dict
        The rod's five values (SI).
    gravity : tuple of 3 floats [m/s^2]
    methods : tuple of str
    windows : tuple of (int or None)
        None is the estimator's default window.
    seeds : tuple of int
    record : tuple of str
    loads : tuple of dict
        Each with name, shape, force (3,), moment (3,) and mass (kg or 0).
    measurements : tuple of (dict, tuple or None, tuple or None)
        Concrete measurement settings (axes expanded), each with its own seeds and methods
        (None: the scenario's).
    elements : int or None
        Simulator elements (None: the simulator's default).
    models : tuple of dict
        The rod models given to the estimators (`[[model]]` tables); empty: the truth's own.
    smoke : bool
        Whether the `[smoke]` reduction was applied.
    """

    name: str
    path: Path
    title: str
    reproduces: str
    description: str
    rod: dict
    gravity: tuple
    methods: tuple
    windows: tuple
    seeds: tuple
    record: tuple
    loads: tuple
    measurements: tuple
    elements: int | None = None
    models: tuple = ()
    smoke: bool = False
    cases: list = field(default_factory=list, compare=False, repr=False)


def _fail(path, key: str, expected: str, got) -> ScenarioError:
    return ScenarioError(f"{path}: {key}: expected {expected}, got {got!r}")


def _number(path, key, value, *, minimum=None, positive=False) -> float:
    if isinstance(value, bool) or not isinstance(value, int | float) or not math.isfinite(value):
        raise _fail(path, key, "a finite number", value)
    if positive and value <= 0:
        raise _fail(path, key, "a number > 0", value)
    if minimum is not None and value < minimum:
        raise _fail(path, key, f"a number >= {minimum}", value)
    return float(value)


def _integer(path, key, value, minimum=1) -> int:
    if isinstance(value, bool) or not isinstance(value, int) or value < minimum:
        raise _fail(path, key, f"a whole number >= {minimum}", value)
    return int(value)


def _vector(path, key, value) -> tuple:
    if not isinstance(value, list) or len(value) != 3:
        raise _fail(path, key, "a list of 3 numbers", value)
    return tuple(_number(path, f"{key}[{i}]", v) for i, v in enumerate(value))


def _string(path, key, value) -> str:
    if not isinstance(value, str) or not value:
        raise _fail(path, key, "a non-empty string", value)
    return value


def _unknown(path, where: str, table: dict, allowed) -> None:
    extra = sorted(set(table) - set(allowed))
    if extra:
        raise ScenarioError(f"{path}: {where}: unknown key(s) {extra}; expected some of "
                            f"{sorted(allowed)}")


def _methods(path, key, value) -> tuple:
    if not isinstance(value, list) or not value:
        raise _fail(path, key, f"a non-empty list of methods from {list(ESTIMATORS)}", value)
    for i, m in enumerate(value):
        if m not in ESTIMATORS:
            raise _fail(path, f"{key}[{i}]", f"one of {list(ESTIMATORS)}", m)
    return tuple(value)


def _windows(path, key, value) -> tuple:
    if not isinstance(value, list) or not value:
        raise _fail(path, key, 'a non-empty list of window half-widths (ints >= 1) or "default"',
                    value)
    out = []
    for i, w in enumerate(value):
        if w == "default":
            out.append(None)
        else:
            out.append(_integer(path, f"{key}[{i}]", w, minimum=1))
    return tuple(out)


def _seeds(path, key, value) -> tuple:
    if isinstance(value, list):
        if not value:
            raise _fail(path, key, "a count >= 1 or a non-empty list of ints", value)
        return tuple(_integer(path, f"{key}[{i}]", s, minimum=0) for i, s in enumerate(value))
    return tuple(range(_integer(path, key, value, minimum=1)))


def _load(path, i: int, table, gravity) -> dict:
    where = f"load[{i}]"
    if not isinstance(table, dict):
        raise _fail(path, where, "a table", table)
    _unknown(path, where, table, _LOAD_KEYS)
    if "name" not in table:
        raise ScenarioError(f"{path}: {where}.name: missing; expected a name for the load")
    name = _string(path, f"{where}.name", table["name"])
    shape = _string(path, f"{where}.shape", table.get("shape", "unspecified"))
    force = _vector(path, f"{where}.force", table.get("force", [0.0, 0.0, 0.0]))
    moment = _vector(path, f"{where}.moment", table.get("moment", [0.0, 0.0, 0.0]))
    mass = _number(path, f"{where}.mass", table.get("mass", 0.0), minimum=0.0)
    if mass:
        force = tuple(f + mass * g for f, g in zip(force, gravity, strict=True))
    out = {"name": name, "shape": shape, "force": list(force), "moment": list(moment),
           "mass": mass}
    # the ground truth's imperfections, only when given (a load's dict, hence its cases'
    # hashes, stays as it was without them)
    if "natural_curvature" in table:
        value = table["natural_curvature"]
        if not isinstance(value, list) or len(value) != 2:
            raise _fail(path, f"{where}.natural_curvature", "a list of 2 numbers [1/m]", value)
        out["natural_curvature"] = [_number(path, f"{where}.natural_curvature[{i}]", v)
                                    for i, v in enumerate(value)]
    if "mid_force" in table:
        out["mid_force"] = list(_vector(path, f"{where}.mid_force", table["mid_force"]))
    if "clamp_stiffness" in table:
        out["clamp_stiffness"] = _number(path, f"{where}.clamp_stiffness",
                                         table["clamp_stiffness"], positive=True)
    if "rod" in table:
        out["rod"] = _rod_values(path, f"{where}.rod", table["rod"])
    if "motion" in table:  # the moving-rods study's load: scenarios/_motion.py
        from scenarios._motion import motion_table

        out["motion"] = motion_table(path, f"{where}.motion", table["motion"], _fail, _number,
                                     _vector)
    return out


def _rod_values(path, key: str, rod_value) -> dict:
    """A rod file's path (relative to the scenario's folder) or an inline table, as values."""
    if isinstance(rod_value, str):
        rod_path = (Path(path).parent / rod_value).resolve()
        if not rod_path.exists():
            rod_path = (SCENARIO_DIR / rod_value).resolve()
        try:
            return load_rod(rod_path).as_dict()
        except ValueError as exc:
            raise ScenarioError(f"{path}: {key}: {exc}") from None
    if isinstance(rod_value, dict):
        try:
            return rod_from_dict(rod_value, source=f"{path}: {key}").as_dict()
        except ValueError as exc:
            raise ScenarioError(str(exc)) from None
    raise _fail(path, key, "a rod file path or an inline table of the rod's values", rod_value)


def _model(path, i: int, table) -> dict:
    where = f"model[{i}]"
    if not isinstance(table, dict):
        raise _fail(path, where, "a table", table)
    _unknown(path, where, table, _MODEL_KEYS)
    if "name" not in table:
        raise ScenarioError(f"{path}: {where}.name: missing; expected a name for the model")
    out = {"name": _string(path, f"{where}.name", table["name"])}
    out["young_modulus_scale"] = _number(path, f"{where}.young_modulus_scale",
                                         table.get("young_modulus_scale", 1.0), positive=True)
    weight = table.get("self_weight", True)
    if not isinstance(weight, bool):
        raise _fail(path, f"{where}.self_weight", "true or false", weight)
    out["self_weight"] = weight
    out["clamp_angle"] = _number(path, f"{where}.clamp_angle", table.get("clamp_angle", 0.0),
                                 minimum=0.0)
    out["clamp_offset"] = _number(path, f"{where}.clamp_offset",
                                  table.get("clamp_offset", 0.0), minimum=0.0)
    uniform = table.get("uniform", False)
    if not isinstance(uniform, bool):
        raise _fail(path, f"{where}.uniform", "true or false", uniform)
    if uniform:  # only when on: the other models' dicts, hence hashes, stay as they were
        out["uniform"] = True
    return out


def _measurement_value(path, key, name, value):
    if name == "n_points":
        return _integer(path, key, value, minimum=5)
    if name == "calibration_seed":
        return _integer(path, key, value, minimum=0)
    if name == "n_frames":
        return _integer(path, key, value, minimum=1)
    if name in ("fps", "exposure") and value is not None:
        return _number(path, key, value, positive=True)
    if name == "rig":
        return _rig(path, key, value)
    if name == "reconstruction":
        if value not in RECONSTRUCTIONS:
            raise _fail(path, key, f"one of {list(RECONSTRUCTIONS)}", value)
        return value
    if value is None:
        return None
    if name == "resolution":
        return _number(path, key, value, positive=True)
    return _number(path, key, value, minimum=0.0)


def _rig(path, key, value) -> str:
    """A rig preset's name, or the path of a rig file (relative to the scenario's folder)."""
    import sim

    word = _string(path, key, value)
    names = sim.rig_names()
    if word in names:
        return word
    candidate = Path(word) if Path(word).is_absolute() else Path(path).parent / word
    if candidate.suffix != ".toml" and not candidate.exists():
        raise _fail(path, key, f"one of the rigs {names} or the path of a rig file (.toml)",
                    value)
    try:
        sim.load_rig(candidate)
    except ValueError as exc:
        raise ScenarioError(f"{path}: {key}: {exc}") from None
    return str(candidate.resolve())


def _measurements(path, where: str, tables) -> tuple:
    if not isinstance(tables, list) or not tables:
        raise _fail(path, where, "one or more [[measurement]] tables", tables)
    out = []
    for i, table in enumerate(tables):
        w = f"{where}[{i}]"
        if not isinstance(table, dict):
            raise _fail(path, w, "a table", table)
        kind = table.get("kind")
        if kind not in KINDS:
            raise _fail(path, f"{w}.kind", f"one of {list(KINDS)}", kind)
        defaults = _MEASUREMENT_KEYS[kind]
        _unknown(path, w, table, {"kind", "seeds", "methods", "loads", *defaults})
        seeds = _seeds(path, f"{w}.seeds", table["seeds"]) if "seeds" in table else None
        own_loads = table.get("loads")
        if own_loads is not None and (not isinstance(own_loads, list) or not own_loads
                                      or not all(isinstance(n, str) for n in own_loads)):
            raise _fail(path, f"{w}.loads", "a non-empty list of load names", own_loads)
        methods = _methods(path, f"{w}.methods", table["methods"]) if "methods" in table \
            else None
        axes = {}
        for name, default in defaults.items():
            value = table.get(name, default)
            values = value if isinstance(value, list) else [value]
            if not values:
                raise _fail(path, f"{w}.{name}", "a value or a non-empty list", value)
            axes[name] = [_measurement_value(path, f"{w}.{name}", name, v) for v in values]
        for combo in itertools.product(*axes.values()):
            setting = {"kind": kind, **dict(zip(axes, combo, strict=True))}
            if setting.get("reconstruction") == "epipolar":
                del setting["reconstruction"]  # the key's absence means epipolar
            if setting.get("calibration_seed") == 0:
                del setting["calibration_seed"]  # the key's absence means seed 0
            if kind == "dynamic" and (DYNAMIC_ARCS - 1) % (setting["n_points"] - 1):
                raise _fail(path, f"{w}.n_points", f"a count n with n - 1 dividing "
                            f"{DYNAMIC_ARCS - 1} (the motion's output points)",
                            setting["n_points"])
            out.append((setting, seeds, methods,
                        None if own_loads is None else tuple(own_loads)))
    return tuple(out)


def _read_toml(path: Path) -> dict:
    try:
        text = path.read_text()
    except OSError as exc:
        raise ScenarioError(f"{path}: cannot read scenario file ({exc.strerror})") from None
    try:
        return tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ScenarioError(f"{path}: not valid TOML ({exc})") from None


def load_scenario(path: str | Path, smoke: bool = False) -> Scenario:
    """Read and validate a scenario file, expanding its sweep axes into cases.

    Parameters
    ----------
    path : str or Path
        The TOML file.
    smoke : bool
        Apply the file's `[smoke]` table (fewer loads, seeds, windows, measurements).

    Returns
    -------
    Scenario
        With `.cases`, a list of case dicts (see `expand_cases`).

    Raises
    ------
    ScenarioError
        A ValueError whose message names the file, the key and what was expected.
    """
    path = Path(path)
    data = _read_toml(path)
    _unknown(path, "top level", data, _TOP_KEYS)
    if "title" not in data:
        raise ScenarioError(f"{path}: title: missing; expected a one-line title of the study")
    title = _string(path, "title", data["title"])
    reproduces = _string(path, "reproduces", data.get("reproduces", "(none)"))
    description = data.get("description", "")
    if not isinstance(description, str):
        raise _fail(path, "description", "a string", description)
    rod = _rod_values(path, "rod", data.get("rod"))
    gravity = _vector(path, "gravity", data.get("gravity", [0.0, 0.0, -9.81]))
    methods = _methods(path, "methods", data.get("methods", list(METHODS)))
    windows = _windows(path, "windows", data.get("windows", ["default"]))
    seeds = _seeds(path, "seeds", data.get("seeds", 1))
    record = data.get("record", [])
    if not isinstance(record, list) or any(r not in RECORDS for r in record):
        raise _fail(path, "record", f"a list of some of {list(RECORDS)}", record)
    elements = data.get("elements")
    if elements is not None:
        elements = _integer(path, "elements", elements, minimum=2)
    loads_raw = data.get("load")
    if not isinstance(loads_raw, list) or not loads_raw:
        raise _fail(path, "load", "one or more [[load]] tables", loads_raw)
    loads = tuple(_load(path, i, t, gravity) for i, t in enumerate(loads_raw))
    names = [ld["name"] for ld in loads]
    for i, n in enumerate(names):
        if names.index(n) != i:
            raise _fail(path, f"load[{i}].name", "a name not used by another load", n)
    measurements = _measurements(path, "measurement", data.get("measurement"))
    for _, _, own, own_loads in measurements:
        if own is not None and not set(own) <= set(methods):
            raise _fail(path, "measurement.methods",
                        f"methods of the scenario's {list(methods)}", list(own))
        if own_loads is not None and not set(own_loads) <= set(names):
            raise _fail(path, "measurement.loads", f"names of the scenario's loads {names}",
                        list(own_loads))
    if any(m["kind"] in DYNAMIC_KINDS for m, _, _, _ in measurements):
        for i, ld in enumerate(loads):
            if "motion" not in ld:
                raise _fail(path, f"load[{i}].motion", "a [load.motion] table (the "
                            "measurements are of a moving rod)", None)
    models_raw = data.get("model", [])
    if not isinstance(models_raw, list):
        raise _fail(path, "model", "[[model]] tables", models_raw)
    models = tuple(_model(path, i, t) for i, t in enumerate(models_raw))
    model_names = [m["name"] for m in models]
    for i, n in enumerate(model_names):
        if model_names.index(n) != i:
            raise _fail(path, f"model[{i}].name", "a name not used by another model", n)

    smoke_table = data.get("smoke", {})
    if not isinstance(smoke_table, dict):
        raise _fail(path, "smoke", "a table", smoke_table)
    _unknown(path, "smoke", smoke_table, _SMOKE_KEYS)
    # The smoke reduction is validated always, applied only when asked for.
    reduced = {}
    if "loads" in smoke_table:
        keep = smoke_table["loads"]
        if not isinstance(keep, list) or not keep:
            raise _fail(path, "smoke.loads", "a non-empty list of load names", keep)
        for i, n in enumerate(keep):
            if n not in names:
                raise _fail(path, f"smoke.loads[{i}]", f"one of the load names {names}", n)
        reduced["loads"] = tuple(ld for ld in loads if ld["name"] in keep)
    if "seeds" in smoke_table:
        reduced["seeds"] = _seeds(path, "smoke.seeds", smoke_table["seeds"])
    if "windows" in smoke_table:
        reduced["windows"] = _windows(path, "smoke.windows", smoke_table["windows"])
    if "methods" in smoke_table:
        reduced["methods"] = _methods(path, "smoke.methods", smoke_table["methods"])
    if "measurement" in smoke_table:
        reduced["measurements"] = _measurements(path, "smoke.measurement",
                                                smoke_table["measurement"])
    if "models" in smoke_table:
        keep = smoke_table["models"]
        if not isinstance(keep, list) or not keep:
            raise _fail(path, "smoke.models", "a non-empty list of model names", keep)
        for i, n in enumerate(keep):
            if n not in model_names:
                raise _fail(path, f"smoke.models[{i}]", f"one of the model names {model_names}",
                            n)
        reduced["models"] = tuple(m for m in models if m["name"] in keep)
    if smoke:
        loads = reduced.get("loads", loads)
        seeds = reduced.get("seeds", seeds)
        windows = reduced.get("windows", windows)
        methods = reduced.get("methods", methods)
        measurements = reduced.get("measurements", measurements)
        models = reduced.get("models", models)

    scenario = Scenario(name=path.stem, path=path, title=title, reproduces=reproduces,
                        description=description.strip(), rod=rod, gravity=gravity,
                        methods=methods, windows=windows, seeds=seeds, record=tuple(record),
                        loads=loads, measurements=measurements, elements=elements,
                        models=models, smoke=smoke)
    scenario.cases.extend(expand_cases(scenario))
    return scenario


def _deterministic(measurement: dict) -> bool:
    """Whether a measurement has no randomness (its seed does not matter)."""
    if measurement["kind"] in ("exact", "dynamic"):
        return True
    return measurement["kind"] == "noisy" and measurement["noise"] == 0.0


def expand_cases(scenario: Scenario) -> list[dict]:
    """The cases of a scenario: loads x measurements x seeds, each a JSON-able dict.

    A deterministic measurement (exact points, or zero noise) gets only the first seed.
    Each case carries: study, rod, gravity, elements, load, measurement, seed, estimators
    (a list of [method, window]; window None is the estimator's default, and the only one of
    "bspline"; the `IMAGE_METHODS` only in stereo cases), record, schema; and models (the
    `[[model]]` tables) when the scenario has them, every estimator running with every model
    on the same points.
    """
    # A method without a window (the B-spline baseline, the model fit) is run once, with None.
    estimators = [[m, None] if m in WINDOWLESS_METHODS else [m, w]
                  for m in scenario.methods for w in scenario.windows]
    estimators = [e for i, e in enumerate(estimators) if e not in estimators[:i]]
    cases = []
    for load in scenario.loads:
        load = dict(load)
        rod = load.pop("rod", scenario.rod)  # a load's own rod, or the scenario's
        for measurement, own_seeds, own_methods, own_loads in scenario.measurements:
            if own_loads is not None and load["name"] not in own_loads:
                continue
            seeds = scenario.seeds if own_seeds is None else own_seeds
            seeds = seeds[:1] if _deterministic(measurement) else seeds
            case_estimators = [e for e in estimators
                               if (measurement["kind"] in IMAGE_KINDS
                                   or e[0] not in IMAGE_METHODS)
                               and (own_methods is None or e[0] in own_methods)]
            for seed in seeds:
                cases.append({
                    "schema": CASE_SCHEMA,
                    "study": scenario.name,
                    "rod": dict(rod),
                    "gravity": list(scenario.gravity),
                    "elements": scenario.elements,
                    "load": dict(load),
                    "measurement": dict(measurement),
                    "seed": int(seed),
                    "estimators": [list(e) for e in case_estimators],
                    "record": list(scenario.record),
                })
                if scenario.models:
                    cases[-1]["models"] = [dict(m) for m in scenario.models]
    return cases


def case_hash(case: dict) -> str:
    """A stable 20-hex-digit key of a case: SHA-256 of its canonical JSON."""
    text = json.dumps(case, sort_keys=True, separators=(",", ":"))
    return hashlib.sha256(text.encode()).hexdigest()[:20]


def scenario_paths(directory: str | Path = SCENARIO_DIR) -> list[Path]:
    """The study scenario files of a folder (``*.toml`` not starting with "_"), sorted."""
    return sorted(p for p in Path(directory).glob("*.toml") if not p.name.startswith("_"))
