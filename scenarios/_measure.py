"""One case: ground truth from the simulator, a measurement of it, every estimator, scores.

The ground truth is `scenarios._measure_truth`'s (`sim.solve_rod` through the shared shape
cache), the stereo rigs, calibrations and images `scenarios._measure_stereo`'s, the image
fit's row and bound `scenarios._measure_images`', the scores `scenarios._scores`'. A
measurement is one of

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

import math
import time

import numpy as np

import rodload
from rodload import Rod, rod_from_dict
from scenarios._geometry import (  # noqa: F401 - modified_rig_values re-exported
    distance_to_polyline,
    modified_rig_values,
    rigidly_aligned,
)
from scenarios._measure_images import image_bound, image_row
from scenarios._measure_stereo import (  # noqa: F401 - the stereo names, re-exported
    _CALIBRATIONS,
    DENSE_POINTS,
    StereoViews,
    _calibration_key,
    _in_view,
    _perturbed,
    _read_cached_calibration,
    _render_options,
    _rig_key,
    calibration,
    image_seed,
    stereo_rig,
    stereo_views,
)
from scenarios._measure_truth import (  # noqa: F401 - the ground truth's names, re-exported
    _IMPERFECTIONS,
    DEFAULT_CACHE,
    _shape_cache,
    ground_truth,
    model_rod,
    shape_key,
    truth_rod,
    wrench_bound,
)
from scenarios._scenario import IMAGE_METHODS
from scenarios._scores import _plain, score, uncertainty  # noqa: F401 - re-exported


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
