"""One case: ground truth from the simulator, a measurement of it, every estimator, scores.

The ground truth is `sim.solve_rod` through the shared `sim.ShapeCache`; each worker
process also keeps the shapes it has used in memory, so a sweep of thousands of noisy
measurements solves each shape once. A measurement is one of

- ``exact``: n equally spaced points of the simulated centreline;
- ``noisy``: the same points plus seeded Gaussian noise, sigma per coordinate [m];
- ``stereo``: the full pipeline: the rig renders the rod (`sim.render_stereo`), the rig is
  calibrated once from rendered board views (`rodload.vision.calibrate_stereo`, kept on disk
  and in memory), and the points come from `rodload.vision.reconstruct_curve` (the
  measurement's ``reconstruction = "curve"``, the default) or the paper's
  `rodload.vision.reconstruct_rod` (``"epipolar"``).

Every (method, window) of the case is scored against the applied tip wrench: absolute
error [N, N m], error relative to the applied load [%] and direction angle [deg], with its
run time. A failure (the solver did not converge, the vision pipeline failed) makes the case
"failed" with its reason; a singular estimate is a per-estimator "no estimate" with its
reason and deflection ratio.
"""

from __future__ import annotations

import json
import math
import os
import time
from pathlib import Path

import numpy as np

import rodload
from rodload import Rod

DEFAULT_CACHE = Path(os.environ.get("RODLOAD_CACHE", Path.home() / ".cache" / "rodload"))
DENSE_POINTS = 401  # centreline points given to the renderer

_SHAPES: dict[str, object] = {}
_CALIBRATIONS: dict[str, object] = {}
_RIGS: dict[str, object] = {}


def _key(value) -> str:
    return json.dumps(value, sort_keys=True, separators=(",", ":"))


def shape_key(case: dict) -> str:
    """The identity of a case's ground-truth shape (rod, loads, gravity, elements)."""
    load = case["load"]
    return _key([case["rod"], load["force"], load["moment"], case["gravity"],
                 case.get("elements")])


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
        _SHAPES[key] = sim.solve_rod(Rod(**case["rod"]), load["force"], load["moment"],
                                     case["gravity"], elements=case.get("elements"),
                                     cache=_shape_cache(cache_dir))
    return _SHAPES[key]


def _rig_key(measurement: dict) -> str:
    return _key([measurement["rig"], measurement["resolution"], measurement["stereo_angle"]])


def _rig_values(rig: str) -> dict:
    """The tables of a rig file ("paper": the simulator's preset)."""
    import tomllib
    from importlib import resources

    if rig == "paper":
        return tomllib.loads(resources.files("sim").joinpath("data", "paper_rig.toml")
                             .read_text())
    return tomllib.loads(Path(rig).read_text())


def modified_rig_values(values: dict, resolution: float = 1.0,
                        stereo_angle: float | None = None) -> dict:
    """A rig's tables with its sensors scaled and its cameras turned to another angle.

    Parameters
    ----------
    values : dict
        Rig tables with poses given as `position` and `look_at` (as the paper's preset).
    resolution : float
        Scale of the image size and of the intrinsics (fx, fy and the principal point, whose
        pixel-centre convention is kept) [-].
    stereo_angle : float, optional
        Angle between the two viewing directions [rad]: both cameras move on the circle of
        their working distance about the common `look_at` point, symmetric about their
        present mid-direction, in the plane of the present baseline (so the baseline changes
        as 2 d sin(angle / 2)).
    """
    out = {k: dict(v) for k, v in values.items()}
    if resolution != 1.0:
        for name in ("left", "right"):
            cam = out[name]
            w, h = cam["image_size"]
            cam["image_size"] = [max(1, round(w * resolution)), max(1, round(h * resolution))]
            cam["fx"] *= resolution
            cam["fy"] *= resolution
            cam["cx"] = (cam["cx"] + 0.5) * resolution - 0.5
            cam["cy"] = (cam["cy"] + 0.5) * resolution - 0.5
    if stereo_angle is not None:
        left, right = out["left"], out["right"]
        if "position" not in left or left.get("look_at") != right.get("look_at"):
            raise ValueError("stereo_angle: expected a rig whose cameras are given by "
                             "position and a common look_at point")
        f = np.asarray(left["look_at"], float)
        a, b = np.asarray(left["position"], float) - f, np.asarray(right["position"], float) - f
        d = 0.5 * (np.linalg.norm(a) + np.linalg.norm(b))
        mid = (a + b) / np.linalg.norm(a + b)
        u = (b - a) - ((b - a) @ mid) * mid
        u /= np.linalg.norm(u)
        half = 0.5 * stereo_angle
        left["position"] = (f + d * (np.cos(half) * mid - np.sin(half) * u)).tolist()
        right["position"] = (f + d * (np.cos(half) * mid + np.sin(half) * u)).tolist()
    return out


def stereo_rig(measurement: dict):
    """The rig of a stereo measurement: `sim.load_rig`, scaled and re-angled as asked."""
    import sim

    key = _rig_key(measurement)
    if key not in _RIGS:
        if measurement["resolution"] == 1.0 and measurement["stereo_angle"] is None:
            _RIGS[key] = sim.load_rig(measurement["rig"])
        else:
            angle = measurement["stereo_angle"]
            values = modified_rig_values(_rig_values(measurement["rig"]),
                                         measurement["resolution"],
                                         None if angle is None else math.radians(angle))
            _RIGS[key] = sim.rig_from_dict(values, f"rig {key}")
    return _RIGS[key]


def calibration(measurement: dict, cache_dir=DEFAULT_CACHE):
    """The stereo calibration of a measurement's rig, from rendered board views.

    Calibrated once per rig: kept in this process and as JSON in ``cache_dir``, keyed by the
    rig and by the source of the renderer and the vision code (a change recalibrates).
    """
    from rodload import vision

    key = _rig_key(measurement)
    if key in _CALIBRATIONS:
        return _CALIBRATIONS[key]
    path = None
    if cache_dir is not None:
        import hashlib

        from scenarios._runner import code_fingerprint

        code = code_fingerprint(("rodload/vision", "sim"))
        name = hashlib.sha256((key + code).encode()).hexdigest()[:16]
        path = Path(cache_dir) / "calibrations" / f"{name}.json"
        if path.exists():
            _CALIBRATIONS[key] = vision.StereoCalibration.from_dict(json.loads(path.read_text()))
            return _CALIBRATIONS[key]
    import sim

    views = sim.render_calibration_views(stereo_rig(measurement), seed=0)
    board = vision.Checkerboard(views.board.columns, views.board.rows, views.board.square)
    calib = vision.calibrate_stereo(views.left, views.right, board, views.world_left,
                                    views.world_right, world_board_pose=views.world_pose)
    if path is not None:
        path.parent.mkdir(parents=True, exist_ok=True)
        tmp = path.with_suffix(f".{os.getpid()}.tmp")
        tmp.write_text(json.dumps(calib.to_dict()))
        tmp.replace(path)
    _CALIBRATIONS[key] = calib
    return calib


def _perturbed(calib, error_px: float, seed: int):
    """A calibration whose right camera's principal point is off by `error_px` pixels."""
    if not error_px:
        return calib
    d = calib.to_dict()
    rng = np.random.default_rng([seed, 7])
    direction = rng.normal(size=2)
    direction /= np.linalg.norm(direction)
    k = np.array(d["K_right"], dtype=float)
    k[0, 2] += error_px * direction[0]
    k[1, 2] += error_px * direction[1]
    d["K_right"] = k.tolist()
    return type(calib).from_dict(d)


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


def measure_points(case: dict, equilibrium, cache_dir=DEFAULT_CACHE):
    """The measured points of a case and their arc lengths.

    Returns
    -------
    points : ndarray, shape (n, 3)
        Ordered clamp to tip, world frame [m].
    s : ndarray, shape (n,)
        Arc length of each point on the true shape [m] (the reconstruction's own for stereo).
    info : dict
        For stereo: RMS and max distance to the true centreline [m], the reconstruction
        method and its diagnostics (epipolar: dropped counts; curve: view RMS [px],
        reliable, flags, per-point std [m]).
    """
    m = case["measurement"]
    n = m["n_points"]
    if m["kind"] in ("exact", "noisy"):
        samples = equilibrium.sample(n)
        points = samples.positions.copy()
        if m["kind"] == "noisy" and m["noise"] > 0:
            points += np.random.default_rng(case["seed"]).normal(0.0, m["noise"], points.shape)
        return points, samples.s, {}
    import sim
    from rodload import vision

    rig = stereo_rig(m)
    calib = _perturbed(calibration(m, cache_dir), m["calibration_error"], case["seed"])
    dense = equilibrium.sample(DENSE_POINTS).positions
    left, right = sim.render_stereo(rig, dense, case["rod"]["radius"], _render_options(m),
                                    seed=case["seed"])
    dense_in_view = [_in_view(cam, dense) for cam in (rig.left, rig.right)]
    # The rod's length is known (it is part of the rod model): the pipeline checks the
    # reconstructed curve against it.
    method = m.get("reconstruction", "epipolar")  # no key: a stereo case of the paper's kind
    if method == "epipolar":
        rec = vision.reconstruct_rod(left, right, calib, n_points=n,
                                     length=case["rod"]["length"])
        extra = {"dropped": _plain(rec.dropped)}
    else:
        # the rig's world frame is docs/conventions.md's (the world board): the clamp at the
        # origin along +x
        rec = vision.reconstruct_curve([left, right], vision.cameras_from_stereo(calib),
                                       n_points=n, length=case["rod"]["length"],
                                       clamp_position=(0.0, 0.0, 0.0),
                                       clamp_direction=(1.0, 0.0, 0.0))
        extra = {"view_rms": _plain(rec.view_rms), "reliable": bool(rec.reliable),
                 "flags": list(rec.flags),
                 "std_median": float(np.median(rec.std)), "std_max": float(np.max(rec.std))}
    if not rec.complete:
        missing = "; ".join(str(m) for m in getattr(rec, "missing", ())) or "no reason given"
        detail = (f"dropped rows {extra['dropped']}" if method == "epipolar"
                  else f"curve, view RMS {extra['view_rms']} px")
        raise VisionFailure(f"reconstruction incomplete: {missing} ({detail}; true rod in "
                            f"view: left {dense_in_view[0]:.0%}, right {dense_in_view[1]:.0%})")
    s = np.clip(np.asarray(rec.s, dtype=float), 0.0, equilibrium.length)
    points = np.asarray(rec.points, dtype=float)
    # Shape error: distance of each point to the true centreline (nearest of a dense sample);
    # and the error at the same arc length (which adds any offset along the rod).
    nearest = distance_to_polyline(points, equilibrium.sample(2001).positions)
    along = np.linalg.norm(points - equilibrium.at(s).positions, axis=1)
    info = {"point_rms": float(np.sqrt(np.mean(nearest**2))), "point_max": float(nearest.max()),
            "point_rms_same_s": float(np.sqrt(np.mean(along**2))),
            "length_error": float(s[-1] - s[0] - equilibrium.length),
            "tip_error": float(np.linalg.norm(points[-1] - equilibrium.tip_position)),
            "base_error": float(np.linalg.norm(points[0] - equilibrium.at([0.0]).positions[0])),
            "complete": bool(rec.complete), "reconstruction": method, **extra,
            "in_view": dense_in_view}
    return points, s, info


def distance_to_polyline(points: np.ndarray, line: np.ndarray) -> np.ndarray:
    """Distance of each point (n, 3) to a polyline (m, 3) [m]: to its nearest segment."""
    a, b = line[:-1], line[1:]
    ab = b - a
    t = np.einsum("nmi,mi->nm", points[:, None, :] - a[None], ab) / np.einsum("mi,mi->m", ab, ab)
    foot = a[None] + np.clip(t, 0.0, 1.0)[..., None] * ab[None]
    return np.min(np.linalg.norm(points[:, None, :] - foot, axis=2), axis=1)


class VisionFailure(RuntimeError):
    """The vision pipeline gave no usable shape (the case is stored as failed)."""


def _in_view(camera, points: np.ndarray) -> float:
    """Fraction of the points that project inside the camera's image."""
    uv = camera.project(points)
    w, h = camera.image_size
    inside = (uv[:, 0] >= -0.5) & (uv[:, 0] < w - 0.5) & (uv[:, 1] >= -0.5) & (uv[:, 1] < h - 0.5)
    return float(inside.mean())


def _plain(value):
    if isinstance(value, dict):
        return {str(k): _plain(v) for k, v in value.items()}
    if isinstance(value, np.ndarray | list | tuple):
        return [_plain(v) for v in value]
    if isinstance(value, np.generic):
        return value.item()
    return value


def _angle_deg(a: np.ndarray, b: np.ndarray) -> float | None:
    na, nb = np.linalg.norm(a), np.linalg.norm(b)
    if na == 0 or nb == 0:
        return None
    return math.degrees(math.acos(float(np.clip(a @ b / (na * nb), -1.0, 1.0))))


def score(force_est, moment_est, force_true, moment_true, moment_ref: float) -> dict:
    """Errors of an estimated tip wrench against the applied one.

    Parameters
    ----------
    force_est, moment_est, force_true, moment_true : array_like, shape (3,)
        [N], [N m] (moments about the tip point).
    moment_ref : float
        The moment the relative error is taken against [N m] (|m_true|, or the applied
        load's moment about the clamp when the tip moment is zero).

    Returns
    -------
    dict
        force_err [N], force_pct [%] (None for a zero applied force), force_angle [deg]
        (None when a vector is zero), and moment_err [N m], moment_pct, moment_angle.
    """
    fe, me = np.asarray(force_est, float), np.asarray(moment_est, float)
    ft, mt = np.asarray(force_true, float), np.asarray(moment_true, float)
    f_err = float(np.linalg.norm(fe - ft))
    m_err = float(np.linalg.norm(me - mt))
    f_norm = float(np.linalg.norm(ft))
    return {
        "force_err": f_err,
        "force_pct": 100 * f_err / f_norm if f_norm > 0 else None,
        "force_angle": _angle_deg(fe, ft),
        "moment_err": m_err,
        "moment_pct": 100 * m_err / moment_ref if moment_ref > 0 else None,
        "moment_angle": _angle_deg(me, mt),
    }


def _estimate(points, rod: Rod, gravity, method: str, window, s, truth, record) -> dict:
    start = time.perf_counter()
    try:
        est = rodload.estimate_tip_wrench(points, rod, gravity=gravity, method=method,
                                          window=window)
    except ValueError as exc:
        return {"method": method, "window": window, "ok": False,
                "reason": f"rejected: {exc}", "time": time.perf_counter() - start}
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
        has ``truth`` (force, moment, moment_ref, tip, deflection), ``measurement`` (info)
        and ``estimates`` (one row per method and window).
    """
    import sim

    rod = Rod(**case["rod"])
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
    try:
        points, s, info = measure_points(case, eq, cache_dir)
    except (RuntimeError, ValueError) as exc:
        if case["measurement"]["kind"] != "stereo":
            raise
        return {"status": "failed", "reason": f"vision failure: {type(exc).__name__}: {exc}",
                "result": None}
    record = case.get("record", [])
    truth = (force_true, moment_true, moment_ref)
    estimates = [_estimate(points, rod, case["gravity"], method, window, s, truth, record)
                 for method, window in case["estimators"]]
    result = {
        "truth": {"force": force_true.tolist(), "moment": moment_true.tolist(),
                  "moment_ref": moment_ref,
                  "moment_ref_kind": "tip moment" if m_norm > 0 else "clamp moment of the load",
                  "tip": tip.tolist(), "length": rod.length, "deflection": deflection,
                  "deflection_ratio": deflection / rod.length,
                  "chord_deflection_ratio": chord_deflection / rod.length},
        "measurement": info,
        "estimates": estimates,
    }
    if "points" in record:
        result["truth"]["points"] = np.round(eq.sample(case["measurement"]["n_points"])
                                             .positions, 9).tolist()
    if "moments" in record:
        result["truth"]["s"] = np.asarray(s).tolist()
        result["truth"]["moments"] = eq.at(s).moments.tolist()
    return {"status": "ok", "reason": None, "result": result}


def prepare_items(cases: list[dict]) -> list[dict]:
    """One representative case per ground-truth shape and per stereo rig of `cases`."""
    items, seen = [], set()
    for case in cases:
        key = shape_key(case)
        if key not in seen:
            seen.add(key)
            items.append({"what": "shape", "case": case})
        if case["measurement"]["kind"] == "stereo":
            rkey = "rig" + _rig_key(case["measurement"])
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
