"""A case's ground truth: its true rod and shape, the estimators' model of it, the points' bound.

The ground truth is `sim.solve_rod` through the shared `sim.ShapeCache`; each worker process
also keeps the shapes it has used in memory, so a sweep of thousands of noisy measurements
solves each shape once. A case with independent Gaussian point noise also gets the
Cramer-Rao bound of its tip wrench (`wrench_bound`), once per shape and point count.
"""

from __future__ import annotations

import json
import math
import os
from pathlib import Path

import numpy as np

import rodload
from rodload import Rod, rod_from_dict

DEFAULT_CACHE = Path(os.environ.get("RODLOAD_CACHE", Path.home() / ".cache" / "rodload"))

_SHAPES: dict[str, object] = {}
_BOUNDS: dict[str, dict] = {}

def _key(value) -> str:
    return json.dumps(value, sort_keys=True, separators=(",", ":"))


_IMPERFECTIONS = ("natural_curvature", "mid_force", "clamp_stiffness")


def shape_key(case: dict) -> str:
    """The identity of a case's ground-truth shape.

    Rod, loads, gravity, elements, and the load's imperfections when it has any.
    """
    load = case["load"]
    extra = {k: load[k] for k in _IMPERFECTIONS if k in load}
    return _key([case["rod"], load["force"], load["moment"], case["gravity"],
                 case.get("elements")] + ([extra] if extra else []))


def truth_rod(case: dict) -> Rod:
    """The true rod of a case: the scenario's, with the load's natural curvature if any."""
    values = dict(case["rod"])
    if "natural_curvature" in case["load"]:
        values["natural_curvature"] = case["load"]["natural_curvature"]
    return rod_from_dict(values)


def model_rod(case: dict, model: dict | None) -> tuple[Rod, list]:
    """The rod and gravity an estimator is given under a `[[model]]` table (None: the truth's).

    The model's rod is straight (a laboratory's model has no natural curvature), its Young's
    modulus scaled (the shear modulus with it: the same Poisson's ratio), and without
    self-weight its gravity is zero; with ``uniform`` it is the uniform rod of the true rod's
    mean EI (`rodload.Rod.uniform_equivalent`: the sections ignored).
    """
    rod = rod_from_dict(case["rod"])
    if model is None:
        return rod, list(case["gravity"])
    if model.get("uniform"):
        rod = rod.uniform_equivalent()
    scale = model["young_modulus_scale"]
    gravity = list(case["gravity"]) if model["self_weight"] else [0.0, 0.0, 0.0]
    if not rod.uniform:
        return (rod if scale == 1 else rod.scaled("young_modulus", scale).scaled(
            "shear_modulus", scale)), gravity
    values = {**rod.as_dict(), "young_modulus": rod.young_modulus * scale,
              "shear_modulus": rod.shear_modulus * scale}
    return Rod(**values), gravity


def _shape_cache(cache_dir):
    import sim

    if cache_dir is None or not hasattr(sim, "ShapeCache"):
        return None
    return sim.ShapeCache(Path(cache_dir) / "shapes")


def ground_truth(case: dict, cache_dir=DEFAULT_CACHE):
    """The simulated equilibrium of a case (memoised per process, cached on disk).

    Raises
    ------
    sim.SolverDidNotConverge
    """
    import sim

    key = shape_key(case)
    if key not in _SHAPES:
        load = case["load"]
        _SHAPES[key] = sim.solve_rod(truth_rod(case), load["force"], load["moment"],
                                     case["gravity"], elements=case.get("elements"),
                                     cache=_shape_cache(cache_dir),
                                     mid_force=load.get("mid_force", (0.0, 0.0, 0.0)),
                                     clamp_stiffness=load.get("clamp_stiffness"))
    return _SHAPES[key]


def _truth_or_uniform(model: dict) -> bool:
    """Whether a `[[model]]` is the true rod or its uniform equivalent (and nothing else).

    A case whose models are only these gets the bound (of the true rod): the studies of
    rods of sections compare the two.
    """
    return (model["young_modulus_scale"] == 1 and model["self_weight"]
            and model["clamp_angle"] == 0 and model["clamp_offset"] == 0)


BOUND_UNIT_NOISE = 1e-6
"""The noise [m] the bound is computed at once per shape and point count (it scales with it)."""


def wrench_bound(case: dict) -> dict | None:
    """The Cramer-Rao bound of a noisy case's tip wrench (`rodload.tip_wrench_bound`).

    For cases with independent Gaussian point noise (kind ``noisy``, sigma > 0) whose truth
    the estimators' model describes (no imperfection of the load, the true rod and clamp):
    the bound of an estimator that knows the clamp and fits the points' arc lengths, for the
    true tip wrench, `n_points` equally spaced points and the case's sigma. Its covariance is
    proportional to sigma^2 (the Fisher information is J^T J / sigma^2), so it is computed
    once per shape and point count, at `BOUND_UNIT_NOISE`, and scaled.

    Returns
    -------
    dict or None
        force_error [N] and moment_error [N m] (the least root mean square error of any
        unbiased estimate), std (6,) [N, N m], relative_force_error and
        relative_moment_error [-] (None for a zero force or moment), condition; or
        ``{"reason": ...}`` when the bound cannot be computed (the shooting for the shape did
        not converge, a straight rod's Fisher information is singular); None without
        independent noise or when the model does not describe the truth.
    """
    m = case["measurement"]
    if m["kind"] != "noisy" or not m.get("noise") \
            or not all(_truth_or_uniform(model) for model in case.get("models", [])) \
            or any(k in case["load"] for k in _IMPERFECTIONS):
        return None
    key = _key([shape_key(case), m["n_points"]])
    if key not in _BOUNDS:
        load = case["load"]
        try:
            b = rodload.tip_wrench_bound(truth_rod(case), BOUND_UNIT_NOISE, force=load["force"],
                                         moment=load["moment"], gravity=case["gravity"],
                                         n_points=m["n_points"])
        except (ValueError, rodload.DidNotConverge, np.linalg.LinAlgError) as exc:
            _BOUNDS[key] = {"reason": f"{type(exc).__name__}: {exc}"}
        else:
            finite = all(math.isfinite(v) for v in (b.force_error, b.moment_error))
            _BOUNDS[key] = ({"force_error": b.force_error, "moment_error": b.moment_error,
                             "std": b.std.tolist(), "condition": float(b.condition),
                             "force_norm": float(np.linalg.norm(b.tip_force)),
                             "moment_norm": float(np.linalg.norm(b.tip_moment))}
                            if finite else {"reason": "the bound is not finite (the Fisher "
                                                      "information is singular)"})
    unit = _BOUNDS[key]
    if "reason" in unit:
        return dict(unit)
    scale = m["noise"] / BOUND_UNIT_NOISE
    f, mo = scale * unit["force_error"], scale * unit["moment_error"]
    return {"noise": m["noise"], "n_points": m["n_points"], "force_error": f,
            "moment_error": mo, "std": [scale * v for v in unit["std"]],
            "relative_force_error": f / unit["force_norm"] if unit["force_norm"] > 0 else None,
            "relative_moment_error": mo / unit["moment_norm"] if unit["moment_norm"] > 0
            else None, "condition": unit["condition"]}
