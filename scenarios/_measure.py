"""One case: ground truth from the simulator, a measurement of it, every estimator, scores.

The ground truth is `sim.solve_rod` through the shared `sim.ShapeCache`; each worker
process also keeps the shapes it has used in memory, so a sweep of thousands of noisy
measurements solves each shape once. A measurement is one of

- ``exact``: n equally spaced points of the simulated centreline;
- ``noisy``: the same points plus seeded Gaussian noise, sigma per coordinate [m];
- ``stereo``: the full pipeline: the rig (two or more cameras) renders the rod
  (`sim.render_views`; each worker keeps the noise-free views of the shapes it rendered
  last, `sim.rod_radiances`, and draws every case's sensor noise on them), its cameras are
  calibrated once from rendered board views (`rodload.vision.calibrate_cameras`, a
  `CameraSet` kept on disk and in memory), and the
  points come from `rodload.vision.reconstruct_curve` on every camera (the measurement's
  ``reconstruction = "curve"``, the default) or the paper's `rodload.vision.reconstruct_rod`
  on the first two (``"epipolar"``).

Every (method, window) of the case is scored against the applied tip wrench: absolute
error [N, N m], error relative to the applied load [%] and direction angle [deg], with its
run time; a case with independent Gaussian noise also stores the Cramer-Rao bound of its tip
wrench (`wrench_bound`, once per case, not per estimator), the error no unbiased estimator
can beat. A failure (the solver did not converge, the vision pipeline failed) makes the case
"failed" with its reason; a singular estimate is a per-estimator "no estimate" with its
reason and deflection ratio. What is not a property of the case (a rig that cannot be loaded,
an unwritable cache) raises `InfrastructureError` or `OSError`, which the runner never stores;
a corrupt calibration cache entry (its checksum) is recomputed.
"""

from __future__ import annotations

import dataclasses
import json
import math
import os
import time
from pathlib import Path

import numpy as np

import rodload
from rodload import Rod, rod_from_dict
from scenarios._geometry import distance_to_polyline, modified_rig_values, rigidly_aligned
from scenarios._measure_images import image_bound, image_row
from scenarios._runner import InfrastructureError
from scenarios._scenario import IMAGE_METHODS
from scenarios._scores import _plain, score, uncertainty

DEFAULT_CACHE = Path(os.environ.get("RODLOAD_CACHE", Path.home() / ".cache" / "rodload"))
DENSE_POINTS = 401  # centreline points given to the renderer

_SHAPES: dict[str, object] = {}
_BOUNDS: dict[str, dict] = {}
_CALIBRATIONS: dict[str, object] = {}
_RIGS: dict[str, object] = {}
_RADIANCES: dict[str, list] = {}  # the rig's noise-free views of a shape, latest last
RADIANCE_BYTES = 400 * 2**20
"""The most memory [bytes] the radiances kept in a worker may take (the oldest dropped)."""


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


def _rig_key(measurement: dict) -> str:
    return _key([measurement["rig"], measurement["resolution"], measurement["stereo_angle"]])


def _calibration_key(measurement: dict) -> str:
    """The rig's key, and the calibration's seed when it is not 0 (`calibration`)."""
    seed = measurement.get("calibration_seed", 0)
    return _rig_key(measurement) if seed == 0 else _key([_rig_key(measurement), seed])


def stereo_rig(measurement: dict):
    """The rig of a stereo measurement: `sim.load_rig`, scaled and re-angled as asked."""
    import sim

    key = _rig_key(measurement)
    if key not in _RIGS:
        try:
            if measurement["resolution"] == 1.0 and measurement["stereo_angle"] is None:
                _RIGS[key] = sim.load_rig(measurement["rig"])
            else:
                angle = measurement["stereo_angle"]
                values = modified_rig_values(sim.rig_values(measurement["rig"]),
                                             measurement["resolution"],
                                             None if angle is None else math.radians(angle))
                _RIGS[key] = sim.rig_from_dict(values, f"rig {key}")
        except (ValueError, KeyError, OSError) as exc:  # the scenario's setting, not the case
            raise InfrastructureError(f"rig {measurement['rig']!r} cannot be used: "
                                      f"{type(exc).__name__}: {exc}") from None
    return _RIGS[key]


CALIBRATION_FORMAT = 3


def _read_cached_calibration(path: Path):
    """The calibration in a cache entry, or None if the entry is missing or corrupt.

    An entry is ``{"format": 3, "sha256": ..., "calibration": {...}}`` (a version-2
    calibration file's content); the SHA-256 is of the calibration's canonical JSON, so a
    truncated or edited entry is found and recomputed.
    """
    import hashlib

    from rodload import vision

    try:
        entry = json.loads(path.read_bytes())
        payload = json.dumps(entry["calibration"], sort_keys=True, separators=(",", ":"))
        if entry.get("format") != CALIBRATION_FORMAT or \
                hashlib.sha256(payload.encode()).hexdigest() != entry["sha256"]:
            return None
        return vision.calibration_from_dict(entry["calibration"])
    except FileNotFoundError:
        return None
    except (ValueError, KeyError, TypeError, UnicodeDecodeError):  # corrupt: recompute
        return None


def _write_cached_calibration(path: Path, calib) -> None:
    """Write a checksummed cache entry whole (a temporary file renamed)."""
    import hashlib

    data = calib.to_dict()
    payload = json.dumps(data, sort_keys=True, separators=(",", ":"))
    entry = {"format": CALIBRATION_FORMAT,
             "sha256": hashlib.sha256(payload.encode()).hexdigest(), "calibration": data}
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_suffix(f".{os.getpid()}.tmp")
    tmp.write_text(json.dumps(entry))
    tmp.replace(path)


def calibration(measurement: dict, cache_dir=DEFAULT_CACHE):
    """The calibrated cameras of a measurement's rig (a `CameraSet`), from rendered boards.

    Every camera of the rig sees 16 rendered board views and the world board
    (`sim.render_calibration_views`, seeded by the measurement's ``calibration_seed``, 0 by
    default: the boards' poses and the sensor noise); `rodload.vision.calibrate_cameras`
    calibrates them as a lab would. Calibrated once per rig and calibration seed: kept in this
    process and as checksummed JSON in ``cache_dir``, keyed by the rig, the seed and the
    source of the renderer and the vision code (a change recalibrates); a corrupt entry is
    recalibrated and overwritten.
    """
    from rodload import vision

    key = _calibration_key(measurement)
    if key in _CALIBRATIONS:
        return _CALIBRATIONS[key]
    path = None
    if cache_dir is not None:
        import hashlib

        from scenarios._runner import code_fingerprint

        code = code_fingerprint(("rodload/vision", "sim"))
        name = hashlib.sha256((key + code).encode()).hexdigest()[:16]
        path = Path(cache_dir) / "calibrations" / f"{name}.v{CALIBRATION_FORMAT}.json"
        cached = _read_cached_calibration(path)
        if cached is not None:
            _CALIBRATIONS[key] = cached
            return cached
    import sim

    views = sim.render_calibration_views(stereo_rig(measurement),
                                         seed=measurement.get("calibration_seed", 0))
    board = vision.Checkerboard(views.board.columns, views.board.rows, views.board.square)
    cameras = vision.calibrate_cameras(views.views, board, views.world,
                                       world_board_pose=views.world_pose)
    if path is not None:
        _write_cached_calibration(path, cameras)
    _CALIBRATIONS[key] = cameras
    return cameras


def _perturbed(cameras, error_px: float, seed: int):
    """The cameras with the second camera's principal point off by `error_px` pixels."""
    if not error_px:
        return cameras
    from rodload.vision import CameraSet

    rng = np.random.default_rng([seed, 7])
    direction = rng.normal(size=2)
    direction /= np.linalg.norm(direction)
    cam = cameras[1]
    k = np.array(cam.K, dtype=float)
    k[0, 2] += error_px * direction[0]
    k[1, 2] += error_px * direction[1]
    moved = dataclasses.replace(cam, K=k)
    return CameraSet((cameras[0], moved, *cameras.cameras[2:]), dict(cameras.notes))


def _render_options(measurement: dict):
    """Renderer options of a stereo measurement.

    `pixel_noise` is the read noise in grey levels (0: no sensor noise, quantisation only),
    `blur` the defocus blur sigma [px]; None keeps the renderer's default.
    """
    import sim

    kwargs = {}
    if measurement["pixel_noise"] is not None:
        if measurement["pixel_noise"] == 0:
            kwargs["noise"] = False
        else:
            full_well = sim.RenderOptions().full_well
            kwargs["read_noise"] = measurement["pixel_noise"] * full_well / 255.0
    if measurement["blur"] is not None:
        kwargs["blur_sigma"] = measurement["blur"]
    return sim.RenderOptions(**kwargs)


@dataclasses.dataclass
class StereoViews:
    """What a stereo case's estimators see: its rig, calibrated cameras and rendered images.

    Attributes
    ----------
    rig : sim.Rig
        The true rig (what rendered the images).
    cameras : rodload.vision.CameraSet
        The calibrated cameras (`calibration`), the second camera's principal point moved by
        the measurement's `calibration_error`.
    images : list of ndarray, shape (height, width)
        One 8-bit image per camera of the rig.
    in_view : list of float
        Per camera, the fraction of the true centreline inside its image.
    render_time : float
        Seconds spent rendering the images [s].
    point_covariance : ndarray, shape (n_points, 3, n_points, 3) or None
        The curve reconstruction's covariance of its points (`measure_points` sets it), for
        the two-stage estimators, as a points file carries it; None for the epipolar method.
    """

    rig: object
    cameras: object
    images: list
    in_view: list
    render_time: float
    point_covariance: object = None


def image_seed(case: dict) -> int:
    """The seed of a stereo case's sensor noise.

    The case's seed with the default calibration, else drawn from (seed, calibration seed),
    so that cases on several calibrations see their own images, not one draw each.
    """
    calibration_seed = case["measurement"].get("calibration_seed", 0)
    if calibration_seed == 0:
        return int(case["seed"])
    return int(np.random.SeedSequence([case["seed"], calibration_seed]).generate_state(1)[0])


def stereo_views(case: dict, equilibrium, cache_dir=DEFAULT_CACHE) -> StereoViews:
    """The calibrated cameras of a stereo case and its images of the true rod."""
    import sim

    m = case["measurement"]
    rig = stereo_rig(m)
    cameras = _perturbed(calibration(m, cache_dir), m["calibration_error"], case["seed"])
    dense = equilibrium.sample(DENSE_POINTS).positions
    start = time.perf_counter()
    radius = sim.radius_along(truth_rod(case), dense)
    options = _render_options(m)
    key = _key([shape_key(case), _rig_key(m), repr(options)])
    radiances = _RADIANCES.pop(key, None)
    if radiances is None:
        radiances = sim.rod_radiances(rig, dense, radius, options)
    _RADIANCES[key] = radiances  # the latest last
    while sum(img.nbytes for r in _RADIANCES.values() for img, _ in r) > RADIANCE_BYTES:
        _RADIANCES.pop(next(iter(_RADIANCES)))
    images = sim.render_views(rig, dense, radius, options, seed=image_seed(case),
                              radiances=radiances)
    return StereoViews(rig, cameras, images, [_in_view(cam, dense) for cam in rig.cameras],
                       time.perf_counter() - start)


def measure_points(case: dict, equilibrium, cache_dir=DEFAULT_CACHE,
                   views: StereoViews | None = None):
    """The measured points of a case and their arc lengths.

    Parameters
    ----------
    case : dict
    equilibrium : sim.Equilibrium
        The case's true shape (`ground_truth`).
    cache_dir : path or None
        The shape and calibration cache.
    views : StereoViews, optional
        A stereo case's cameras and images (`stereo_views`); None: made here.

    Returns
    -------
    points : ndarray, shape (n, 3)
        Ordered clamp to tip, world frame [m].
    s : ndarray, shape (n,)
        Arc length of each point on the true shape [m] (the reconstruction's own for stereo).
    info : dict
        For stereo: RMS and max distance to the true centreline [m], the reconstruction
        method and its diagnostics (epipolar: dropped counts; curve: view RMS [px],
        reliable, flags, per-point std [m]), and the seconds of rendering and
        reconstruction (`time_render`, `time_reconstruct` [s]).
    """
    m = case["measurement"]
    n = m["n_points"]
    if m["kind"] in ("exact", "noisy"):
        samples = equilibrium.sample(n)
        points = samples.positions.copy()
        if m["kind"] == "noisy" and m["noise"] > 0:
            points += np.random.default_rng(case["seed"]).normal(0.0, m["noise"], points.shape)
        return points, samples.s, {}
    from rodload import vision

    views = views or stereo_views(case, equilibrium, cache_dir)
    rig, cameras, images, dense_in_view = views.rig, views.cameras, views.images, views.in_view
    start = time.perf_counter()
    # The rod's length is known (it is part of the rod model): the pipeline checks the
    # reconstructed curve against it.
    method = m.get("reconstruction", "epipolar")  # no key: a stereo case of the paper's kind
    if method == "epipolar":  # the paper's pipeline takes the first two cameras
        rec = vision.reconstruct_rod(images[0], images[1], cameras.stereo_pair(0, 1),
                                     n_points=n, length=case["rod"]["length"])
        extra = {"dropped": _plain(rec.dropped)}
    else:
        # the rig's world frame is docs/conventions.md's (the world board): the clamp at the
        # origin along +x
        rec = vision.reconstruct_curve(images, cameras, n_points=n,
                                       length=case["rod"]["length"],
                                       clamp_position=(0.0, 0.0, 0.0),
                                       clamp_direction=(1.0, 0.0, 0.0))
        extra = {"view_rms": _plain(rec.view_rms), "reliable": bool(rec.reliable),
                 "flags": list(rec.flags),
                 "std_median": float(np.median(rec.std)), "std_max": float(np.max(rec.std))}
        views.point_covariance = rec.covariance
    reconstruct_time = time.perf_counter() - start
    if not rec.complete:
        missing = "; ".join(str(m) for m in getattr(rec, "missing", ())) or "no reason given"
        detail = (f"dropped rows {extra['dropped']}" if method == "epipolar"
                  else f"curve, view RMS {extra['view_rms']} px")
        in_view = ", ".join(f"{name} {f:.0%}" for name, f in zip(rig.names, dense_in_view,
                                                                 strict=True))
        raise VisionFailure(f"reconstruction incomplete: {missing} ({detail}; true rod in "
                            f"view: {in_view})")
    s = np.clip(np.asarray(rec.s, dtype=float), 0.0, equilibrium.length)
    points = np.asarray(rec.points, dtype=float)
    # Shape error: distance of each point to the true centreline (nearest of a dense sample);
    # and the error at the same arc length (which adds any offset along the rod).
    nearest = distance_to_polyline(points, equilibrium.sample(2001).positions)
    along = np.linalg.norm(points - equilibrium.at(s).positions, axis=1)
    # the same after the best rigid motion of the points onto the truth at their arc lengths:
    # what is left is the shape's error, without the world frame's (the world board's
    # registration moves and turns the whole reconstruction a little)
    shape = distance_to_polyline(rigidly_aligned(points, equilibrium.at(s).positions),
                                 equilibrium.sample(2001).positions)
    info = {"point_rms": float(np.sqrt(np.mean(nearest**2))), "point_max": float(nearest.max()),
            "shape_rms": float(np.sqrt(np.mean(shape**2))),
            "point_rms_same_s": float(np.sqrt(np.mean(along**2))),
            "length_error": float(s[-1] - s[0] - equilibrium.length),
            "tip_error": float(np.linalg.norm(points[-1] - equilibrium.tip_position)),
            "base_error": float(np.linalg.norm(points[0] - equilibrium.at([0.0]).positions[0])),
            "complete": bool(rec.complete), "reconstruction": method, **extra,
            "in_view": dense_in_view, "time_render": views.render_time,
            "time_reconstruct": reconstruct_time}
    return points, s, info


class VisionFailure(RuntimeError):
    """The vision pipeline gave no usable shape (the case is stored as failed)."""


def _in_view(camera, points: np.ndarray) -> float:
    """Fraction of the points that project inside the camera's image."""
    uv = camera.project(points)
    w, h = camera.image_size
    inside = (uv[:, 0] >= -0.5) & (uv[:, 0] < w - 0.5) & (uv[:, 1] >= -0.5) & (uv[:, 1] < h - 0.5)
    return float(inside.mean())


def model_clamp(model: dict | None) -> dict:
    """The clamp pose an estimator is given under a `[[model]]` table (None: the true one).

    `clamp_angle` [deg] tilts the clamp's direction about the world z axis, `clamp_offset`
    [m] moves its position along the world y axis (docs/study.md, the model-mismatch study).
    """
    if model is None or not (model.get("clamp_angle") or model.get("clamp_offset")):
        return {}
    a = math.radians(model.get("clamp_angle", 0.0))
    return {"clamp_position": (0.0, float(model.get("clamp_offset", 0.0)), 0.0),
            "clamp_direction": (math.cos(a), math.sin(a), 0.0)}


def uncertain_window(estimators) -> int | None:
    """The one window of a case whose estimates get their uncertainty (covariance and flags).

    The default window when the case runs it, else the case's window nearest to it (the
    larger of two as near): the estimate a user gets. A window sweep's other windows are
    scored by their errors only, which keeps the sweep's cost that of the estimates (the
    propagated covariance costs 3 n + 1 estimates). Windowless methods always get theirs.
    """
    windows = sorted({w for _, w in estimators if w is not None})
    if not windows:
        return None
    return min(windows, key=lambda w: (abs(w - rodload.DEFAULT_WINDOW), -w))


def _estimate(points, rod: Rod, gravity, method: str, window, s, truth, record,
              noise=None, clamp=None, with_uncertainty: bool = True,
              point_covariance=None) -> dict:
    start = time.perf_counter()
    # the model fit is given the noise of a noisy case, as a points file's std would give it;
    # a stereo case's estimators the reconstruction's covariance, as its points file does
    kwargs = dict(clamp or {})
    if method == "model" and noise:
        kwargs["noise"] = noise
    if point_covariance is not None:
        kwargs["point_covariance"] = point_covariance
    try:
        est = rodload.estimate_tip_wrench(points, rod, gravity=gravity, method=method,
                                          window=window, **kwargs)
    except ValueError as exc:
        return {"method": method, "window": window, "ok": False,
                "reason": f"rejected: {exc}", "time": time.perf_counter() - start}
    except rodload.DidNotConverge as exc:
        return {"method": method, "window": window, "ok": False,
                "reason": f"did not converge: {exc}", "time": time.perf_counter() - start}
    elapsed = time.perf_counter() - start
    row = {"method": method, "window": window, "time": elapsed}
    if not est:
        ratio = getattr(est, "deflection_ratio", None)
        row.update(ok=False, reason=str(est.reason),
                   deflection_ratio=None if ratio is None else float(ratio))
        return row
    force_true, moment_true, moment_ref = truth
    row.update(ok=True, reason=None, force=np.asarray(est.force).tolist(),
               moment=np.asarray(est.moment).tolist(), window=_plain(est.window),
               condition=float(est.condition),
               **score(est.force, est.moment, force_true, moment_true, moment_ref))
    if with_uncertainty:
        row.update(uncertainty(est))
    if "moments" in record:
        used = np.asarray(est.used, dtype=int)
        row["used"] = used.tolist()
        row["moments"] = np.asarray(est.moments).tolist()
    return row


def measure_case(case: dict, cache_dir=DEFAULT_CACHE) -> dict:
    """Run one case: truth, measurement, every estimator, scores.

    Returns
    -------
    dict
        ``{"status": "ok" | "failed", "reason": str | None, "result": dict}``; the result
        has ``truth`` (force, moment, moment_ref, tip, deflection), ``measurement`` (info),
        ``estimates`` (one row per method and window) and, for a case with independent
        noise, ``bound`` (`wrench_bound`); for a stereo case with the image fit,
        ``image_bound`` (`scenarios._measure_images.image_bound`).
    """
    import sim

    if case["measurement"]["kind"] == "rig":
        from scenarios._measure_rigs import measure_rig_case

        return measure_rig_case(case)
    rod = truth_rod(case)
    try:
        eq = ground_truth(case, cache_dir)
    except sim.SolverDidNotConverge as exc:
        return {"status": "failed", "reason": f"solver did not converge: {exc}",
                "result": {"load_fraction": float(exc.load_fraction)}}
    force_true = np.asarray(case["load"]["force"], float)
    moment_true = np.asarray(case["load"]["moment"], float)
    tip = eq.sample(2).positions[-1]
    clamp_moment = float(np.linalg.norm(np.cross(tip, force_true)))
    m_norm = float(np.linalg.norm(moment_true))
    moment_ref = m_norm if m_norm > 0 else clamp_moment
    # Deflection: the largest distance of the centreline from the clamp's axis (paper VI).
    samples = eq.sample(101)
    axis = samples.frames[0][:, 0]
    rel = samples.positions - samples.positions[0]
    deflection = float(np.max(np.linalg.norm(rel - np.outer(rel @ axis, axis), axis=1)))
    # ... and from the base-tip chord (the estimator's singularity test measures this one).
    chord = rel[-1] / max(float(np.linalg.norm(rel[-1])), 1e-300)
    chord_deflection = float(np.max(np.linalg.norm(rel - np.outer(rel @ chord, chord), axis=1)))
    views = None
    try:
        if case["measurement"]["kind"] == "stereo":
            views = stereo_views(case, eq, cache_dir)
        points, s, info = measure_points(case, eq, cache_dir, views)
    except (RuntimeError, ValueError) as exc:
        if case["measurement"]["kind"] != "stereo":
            raise
        return {"status": "failed", "reason": f"vision failure: {type(exc).__name__}: {exc}",
                "result": None}
    record = case.get("record", [])
    truth = (force_true, moment_true, moment_ref)
    estimates = []
    m = case["measurement"]
    noise = m.get("noise") if m["kind"] == "noisy" else None
    keep = uncertain_window(case["estimators"])
    for model in case.get("models", [None]):
        model_rod_, model_gravity = model_rod(case, model)
        for method, window in case["estimators"]:
            if method in IMAGE_METHODS:
                row = image_row(views, model_rod_, model_gravity, truth, model_clamp(model))
            else:
                row = _estimate(points, model_rod_, model_gravity, method, window, s, truth,
                                record, noise, model_clamp(model),
                                with_uncertainty=window is None or window == keep,
                                point_covariance=None if views is None
                                else views.point_covariance)
            if model is not None:
                row["model"] = model["name"]
            estimates.append(row)
    result = {
        "truth": {"force": force_true.tolist(), "moment": moment_true.tolist(),
                  "moment_ref": moment_ref,
                  "moment_ref_kind": "tip moment" if m_norm > 0 else "clamp moment of the load",
                  "tip": tip.tolist(), "length": rod.length, "deflection": deflection,
                  "deflection_ratio": deflection / rod.length,
                  "chord_deflection_ratio": chord_deflection / rod.length,
                  **({"imperfections": {k: case["load"][k] for k in _IMPERFECTIONS
                                        if k in case["load"]}}
                     if any(k in case["load"] for k in _IMPERFECTIONS) else {})},
        "measurement": info,
        "estimates": estimates,
    }
    bound = wrench_bound(case)
    if bound is not None:
        result["bound"] = bound
    if views is not None and any(m in IMAGE_METHODS for m, _ in case["estimators"]):
        bound = image_bound(case, views, rod_from_dict(case["rod"]))
        if bound is not None:
            result["image_bound"] = bound
    if "points" in record:
        result["truth"]["points"] = np.round(eq.sample(case["measurement"]["n_points"])
                                             .positions, 9).tolist()
    if "moments" in record:
        result["truth"]["s"] = np.asarray(s).tolist()
        result["truth"]["moments"] = eq.at(s).moments.tolist()
    return {"status": "ok", "reason": None, "result": result}


def prepare_items(cases: list[dict]) -> list[dict]:
    """One representative case per ground-truth shape and per stereo rig and calibration."""
    items, seen = [], set()
    for case in cases:
        if case["measurement"]["kind"] == "rig":
            continue  # its shape and rig are drawn from its seed (`_measure_rigs`)
        key = shape_key(case)
        if key not in seen:
            seen.add(key)
            items.append({"what": "shape", "case": case})
        if case["measurement"]["kind"] == "stereo":
            rkey = "rig" + _calibration_key(case["measurement"])
            if rkey not in seen:
                seen.add(rkey)
                items.append({"what": "calibration", "case": case})
    return items


def prepare(item: dict, cache_dir=DEFAULT_CACHE) -> None:
    """Solve one shape into the shared cache, or calibrate one rig (see `prepare_items`)."""
    if item["what"] == "shape":
        ground_truth(item["case"], cache_dir)
    else:
        calibration(item["case"]["measurement"], cache_dir)
