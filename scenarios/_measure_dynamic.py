"""The moving-rods study's cases: frames of a rod in motion, every static method scored.

A load with a ``motion`` table (`scenarios._motion`) is simulated once
(`sim.simulate_dynamic`, kept in this process and on disk, `simulate_motion`), and its cases
share the motion:

- ``dynamic``: the frames of a camera at ``fps`` (exposure ``exposure``, default half the
  frame period) over the load's observed window, their mid-exposure times on a common grid
  (t0 + k / fps). Every static estimator runs on three sets of exact points per frame: the
  rod's shape at mid-exposure (``mid``), the shape averaged over the exposure (``blur``:
  the centreline points at the same arc lengths averaged over the exposure, what a
  blurred image shows), and the static equilibrium of the frame's instantaneous tip wrench
  (``static``: `sim.solve_rod` on the motion's own mesh, no Richardson extrapolation). Each
  is scored against that wrench; the dynamic error is the difference of the errors of
  ``mid`` (or ``blur``) and ``static``.
- ``dynamic_images``: the motion rendered by the rig at ``fps`` with motion blur
  (`sim.render_sequence`), the first ``n_frames`` frames of the window tracked by
  `rodload.vision.Tracker` (the image fit, warm-started frame to frame) on the calibrated
  cameras, each frame scored against the wrench at mid-exposure.

Each series' lag is the time shift that best aligns it with the true tip force along the
motion's force amplitude (`best_lag`).
"""

from __future__ import annotations

import hashlib
import json
import math
import os
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from rodload import rod_from_dict
from scenarios._measure import _estimate, _render_options, _shape_cache, calibration, stereo_rig
from scenarios._motion import first_frequency, tip_load, window_start
from scenarios._scenario import DYNAMIC_ARCS

OUTPUT_RATE = 960.0
"""Output times of a motion's simulation per second [1/s] (its time step, 1.04 ms, too):
the mid-exposure times of 15, 40 and 120 fps and their half exposures fall on this grid."""
MARGIN = 1.0 / 30.0
"""The simulated time before and after the observed window [s] (a 15 fps frame's half
exposure is 1/60 s)."""
ELEMENTS = 32
"""Beam elements of the motion and of its static references (`sim.simulate_dynamic`)."""
MOTION_FORMAT = 1

_MOTIONS: dict[str, Motion] = {}


@dataclass(frozen=True, eq=False)
class Motion:
    """A load's simulated motion (what its cases share).

    Attributes
    ----------
    times : ndarray, shape (n_t,)
        Output times [s].
    s : ndarray, shape (DYNAMIC_ARCS,)
        Arc lengths of `positions` [m].
    positions : ndarray, shape (n_t, DYNAMIC_ARCS, 3)
        Centreline points [m], world frame.
    tip_wrench : ndarray, shape (n_t, 6)
        The applied tip wrench [N, N m].
    info : dict
        f1 [Hz], frequency of a sine [Hz], time step [s], damping ratio, elements, steps,
        Newton iterations, seconds.
    """

    times: np.ndarray
    s: np.ndarray
    positions: np.ndarray
    tip_wrench: np.ndarray
    info: dict

    def at(self, t: float) -> np.ndarray:
        """The centreline at time `t`, linear between output times, shape (m, 3) [m]."""
        i = int(np.clip(np.searchsorted(self.times, t) - 1, 0, len(self.times) - 2))
        a = (t - self.times[i]) / (self.times[i + 1] - self.times[i])
        return (1 - a) * self.positions[i] + a * self.positions[i + 1]

    def averaged(self, t0: float, t1: float, samples: int = 32) -> np.ndarray:
        """The centreline averaged over [t0, t1] (centres of `samples` parts), (m, 3) [m]."""
        if t1 <= t0:
            return self.at(t0)
        sub = t0 + (np.arange(samples) + 0.5) * (t1 - t0) / samples
        return np.mean([self.at(t) for t in sub], axis=0)


def motion_key(case: dict) -> str:
    """The identity of a case's motion: rod, gravity, the load and its motion table."""
    load = case["load"]
    return json.dumps([case["rod"], case["gravity"], load["force"], load["moment"],
                       load["motion"], ELEMENTS, OUTPUT_RATE, MARGIN, DYNAMIC_ARCS],
                      sort_keys=True, separators=(",", ":"))


def output_times(motion: dict) -> np.ndarray:
    """The motion's output times [s]: the grid of `OUTPUT_RATE` over the window and margins."""
    t0 = window_start(motion)
    first = max(round((t0 - MARGIN) * OUTPUT_RATE), 1)
    last = round((t0 + motion["window"] + MARGIN) * OUTPUT_RATE)
    return np.arange(first, last + 1) / OUTPUT_RATE


def _cache_path(cache_dir, key: str) -> Path | None:
    if cache_dir is None:
        return None
    from scenarios._runner import code_fingerprint

    name = hashlib.sha256((key + code_fingerprint(("sim",))).encode()).hexdigest()[:20]
    return Path(cache_dir) / "motions" / f"{name}.v{MOTION_FORMAT}.npz"


def _read(path: Path) -> Motion | None:
    """A cached motion, or None when missing or corrupt (its checksum, its arrays)."""
    try:
        header = json.loads(path.with_suffix(".json").read_text())
        data = path.read_bytes()
        if hashlib.sha256(data).hexdigest() != header["sha256"]:
            return None
        with np.load(path, allow_pickle=False) as z:
            arrays = {k: np.array(z[k]) for k in ("times", "s", "positions", "tip_wrench")}
        if arrays["positions"].shape != (len(arrays["times"]), len(arrays["s"]), 3):
            return None
        return Motion(**arrays, info=header["info"])
    except (OSError, ValueError, KeyError, TypeError):
        return None


def _write(path: Path, motion: Motion) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_suffix(f".{os.getpid()}.tmp.npz")
    np.savez(tmp, times=motion.times, s=motion.s, positions=motion.positions,
             tip_wrench=motion.tip_wrench)
    digest = hashlib.sha256(tmp.read_bytes()).hexdigest()
    header = path.with_suffix(f".{os.getpid()}.tmp.json")
    header.write_text(json.dumps({"sha256": digest, "info": motion.info}))
    tmp.replace(path)
    header.replace(path.with_suffix(".json"))


def simulate_motion(case: dict, cache_dir=None) -> Motion:
    """The motion of a case's load (memoised per process, cached on disk).

    `sim.simulate_dynamic` of the true rod under the load's `sim.TipLoad` and self-weight,
    the damping ratio of its motion table at f1, `ELEMENTS` elements, time step
    1 / `OUTPUT_RATE`, output at `output_times` and `DYNAMIC_ARCS` equally spaced arcs.

    Raises
    ------
    sim.SolverDidNotConverge
    """
    import sim

    key = motion_key(case)
    if key in _MOTIONS:
        return _MOTIONS[key]
    path = _cache_path(cache_dir, key)
    cached = None if path is None else _read(path)
    if cached is not None:
        _MOTIONS[key] = cached
        return cached
    rod = rod_from_dict(case["rod"])
    f1 = first_frequency(case["rod"])
    motion = case["load"]["motion"]
    load = tip_load(case["load"], f1)
    times = output_times(motion)
    start = time.process_time()
    result = sim.simulate_dynamic(rod, load, times, damping=sim.Damping(motion["damping_ratio"]),
                                  gravity=case["gravity"],
                                  s=np.linspace(0.0, rod.length, DYNAMIC_ARCS),
                                  elements=ELEMENTS, time_step=1.0 / OUTPUT_RATE)
    info = {"f1": f1, "frequency": load.frequency if motion["kind"] == "sine" else None,
            "time_step": 1.0 / OUTPUT_RATE, "damping_ratio": motion["damping_ratio"],
            "elements": ELEMENTS, "steps": int(result.info.get("steps", 0)),
            "newton_iterations": int(result.info.get("newton_iterations", 0)),
            "cpu_seconds": time.process_time() - start, "simulated": float(times[-1])}
    out = Motion(times, np.asarray(result.s), np.asarray(result.positions),
                 np.asarray(result.tip_wrench), info)
    if path is not None:
        _write(path, out)
    _MOTIONS[key] = out
    return out


def frame_times(fps: float, exposure: float, t0: float, window: float) -> np.ndarray:
    """Mid-exposure times t0 + k / fps [s] of the frames exposed within [t0 - e/2, t0 + window]."""
    n = int(math.floor((window - exposure / 2) * fps + 1e-9)) + 1
    return t0 + np.arange(max(n, 0)) / fps


def best_lag(times, values, truth, bound: float, grid: int = 201) -> float | None:
    """The time shift tau [s] that best aligns a series with the truth.

    tau minimises min_{a, b} sum_k (values_k - a - b truth(times_k - tau))^2: an offset and
    a scale are fitted with it, so that a method's static bias (an error the same at every
    frame) and an amplitude it over- or underestimates do not move the shift.

    Parameters
    ----------
    times : array_like, shape (n,)
        The series' times [s].
    values : array_like, shape (n,)
        The series (NaN where there is no estimate: left out).
    truth : callable
        truth(t) -> array of the true values at the times t.
    bound : float
        The shift is sought in [-bound, bound] [s], > 0.

    Returns
    -------
    float or None
        The shift (positive: the series lags the truth); None with fewer than 3 values.
    """
    from scipy.optimize import minimize_scalar

    t = np.asarray(times, float)
    y = np.asarray(values, float)
    keep = np.isfinite(y)
    t, y = t[keep], y[keep]
    if len(t) < 3:
        return None
    if not bound > 0:
        raise ValueError(f"bound: expected a number > 0 [s], got {bound!r}")

    def cost(tau):
        g = np.column_stack([np.ones_like(t), truth(t - tau)])
        coef = np.linalg.lstsq(g, y, rcond=None)[0]
        return float(np.sum((y - g @ coef) ** 2))

    taus = np.linspace(-bound, bound, grid)
    costs = [cost(tau) for tau in taus]
    i = int(np.argmin(costs))
    lo, hi = taus[max(i - 1, 0)], taus[min(i + 1, grid - 1)]
    if hi <= lo:
        return float(taus[i])
    res = minimize_scalar(cost, bounds=(lo, hi), method="bounded",
                          options={"xatol": 1e-7 * bound})
    return float(res.x)


def lag_undetermined(motion: dict, times, frequency: float | None) -> str | None:
    """Why a series' frames do not determine its lag, or None when they do.

    With an offset and a scale fitted beside the shift (`best_lag`), frames that span less
    than a quarter of a sine's period see nearly a parabola or a line, and frames of a ramp
    that do not reach past its end by a quarter of its duration see a line: a shift of
    either is an offset.
    """
    t = np.asarray(times, float)
    if len(t) < 3:
        return "fewer than 3 frames"
    if motion["kind"] == "sine":
        if t[-1] - t[0] < 0.25 / frequency:
            return "the frames span less than a quarter of the load's period"
        return None
    end = motion["start"] + motion["duration"]
    if t[-1] < end + motion["duration"] / 4 or t[0] > motion["start"]:
        return "the frames do not cover the ramp's start and end"
    return None


def _direction(case: dict) -> np.ndarray:
    f = np.asarray(case["load"]["motion"]["force"], float)
    n = float(np.linalg.norm(f))
    return f / n if n > 0 else f


def _lag_bound(case: dict, info: dict) -> float:
    motion = case["load"]["motion"]
    if motion["kind"] == "sine":
        return 0.25 / info["frequency"]
    return motion["duration"] / 2


def _truth_along(case: dict, f1: float):
    u = _direction(case)
    load = tip_load(case["load"], f1)
    return lambda t: load.wrench(np.asarray(t, float))[..., :3] @ u


def _score_points(points, rod, gravity, method, window, truth) -> dict:
    row = _estimate(points, rod, gravity, method, window, None, truth, [],
                    with_uncertainty=False)
    if not row.get("ok"):
        return {"ok": False, "reason": row.get("reason")}
    return {"ok": True, "force": row["force"], "moment": row["moment"],
            "force_pct": row["force_pct"], "moment_pct": row["moment_pct"],
            "force_err": row["force_err"], "moment_err": row["moment_err"]}


def _series(frames: list[dict], name: str, key: str) -> list:
    return [f[name].get(key) if f[name]["ok"] else None for f in frames]


def _max(values) -> float | None:
    vals = [v for v in values if v is not None and math.isfinite(v)]
    return max(vals) if vals else None


def loaded_frequency(motion: Motion, case: dict) -> float | None:
    """The loaded rod's first frequency [Hz] from a ramp's ringing after its end.

    A damped cosine c + a exp(-sigma t) cos(omega_d t + phi) fitted (least squares) to the
    tip's displacement along the force amplitude over the rest of the window;
    f = sqrt(omega_d^2 + sigma^2) / (2 pi), the undamped frequency. None for a sine load or
    when the fit fails.
    """
    from scipy.optimize import curve_fit

    m = case["load"]["motion"]
    if m["kind"] != "ramp":
        return None
    t_end = m["start"] + m["duration"]
    keep = (motion.times > t_end) & (motion.times <= m["start"] + m["window"])
    t = motion.times[keep] - t_end
    y = motion.positions[keep, -1] @ _direction(case)
    if len(t) < 20:
        return None
    w0 = 2 * np.pi * motion.info["f1"]

    def model(t, c, a, b, sigma, w):
        return c + np.exp(-sigma * t) * (a * np.cos(w * t) + b * np.sin(w * t))

    try:
        p, _ = curve_fit(model, t, y, p0=[y.mean(), y[0] - y.mean(), 0.0, 5.0, w0],
                         maxfev=20000)
    except (RuntimeError, ValueError):
        return None
    return float(math.sqrt(p[4] ** 2 + p[3] ** 2) / (2 * np.pi))


def _deflection(points: np.ndarray, length: float) -> float:
    """The largest distance of a centreline from the clamp's axis (+x), over L [-]."""
    rel = points - points[0]
    return float(np.max(np.linalg.norm(rel[:, 1:], axis=1)) / length)


def _frame_truth(w: np.ndarray, case: dict, tip: np.ndarray):
    f, mo = w[:3], w[3:]
    m_norm = float(np.linalg.norm(mo))
    ref = m_norm if m_norm > 0 else float(np.linalg.norm(np.cross(tip, f)))
    return f, mo, ref


def measure_dynamic_case(case: dict, cache_dir=None) -> dict:
    """One case of the moving-rods study (``dynamic`` or ``dynamic_images``).

    Returns
    -------
    dict
        ``{"status", "reason", "result"}`` as `scenarios.measure_case`; the result's
        ``estimates`` have one row per method with the per-frame series (``frames``), the
        largest errors and dynamic errors over the frames and the lag; ``truth`` the offset
        wrench, f1, the load's frequency and ratio, the loaded f1 (ramp), the rod's section
        count.
    """
    import sim

    try:
        motion = simulate_motion(case, cache_dir)
    except sim.SolverDidNotConverge as exc:
        return {"status": "failed", "reason": f"solver did not converge: {exc}",
                "result": None}
    m = case["measurement"]
    spec = case["load"]["motion"]
    f1 = motion.info["f1"]
    e = m["exposure"] if m["exposure"] is not None else 0.5 / m["fps"]
    if e > 1.0 / m["fps"]:
        raise ValueError(f"exposure: expected at most the frame period {1 / m['fps']:g} s, "
                         f"got {e:g} s")
    t0 = window_start(spec)
    load = tip_load(case["load"], f1)
    rod = rod_from_dict(case["rod"])
    offset_f = np.asarray(case["load"]["force"], float)
    offset_m = np.asarray(case["load"]["moment"], float)
    truth = {"force": offset_f.tolist(), "moment": offset_m.tolist(),
             "moment_ref": float(np.linalg.norm(offset_m)), "moment_ref_kind": "tip moment",
             "f1": f1, "frequency": motion.info["frequency"],
             "ratio": spec.get("frequency_ratio"), "kind": spec["kind"],
             "loaded_f1": loaded_frequency(motion, case), "rod_sections": len(rod.sections),
             "deflection_ratio": _deflection(motion.at(t0), rod.length)}
    info = {"fps": m["fps"], "exposure": e, "simulation": dict(motion.info)}
    bound = _lag_bound(case, motion.info)
    along = _truth_along(case, f1)
    u = _direction(case)
    if m["kind"] == "dynamic_images":
        estimates = _tracked(case, motion, load, rod, e, t0, info, cache_dir)
    else:
        estimates = _scored_frames(case, motion, load, rod, e, t0, spec["window"], info,
                                   cache_dir)
    for row in estimates:
        fr = row["frames"]
        lag_note = lag_undetermined(spec, fr["time"], motion.info["frequency"])
        for name in [n for n in ("mid", "blur", "image") if n in fr]:
            values = [float(np.asarray(f) @ u) if f is not None else np.nan
                      for f in fr[name]["force"]]
            row[f"lag_{name}"] = None if lag_note else best_lag(fr["time"], values, along,
                                                                 bound)
        row["lag_note"] = lag_note
    return {"status": "ok", "reason": None,
            "result": {"truth": truth, "measurement": info, "estimates": estimates}}


def _scored_frames(case, motion, load, rod, e, t0, window, info, cache_dir) -> list[dict]:
    import sim
    m = case["measurement"]
    mids = frame_times(m["fps"], e, t0, window)
    step = (DYNAMIC_ARCS - 1) // (m["n_points"] - 1)
    s = motion.s[::step]
    cache = _shape_cache(cache_dir)
    gravity = case["gravity"]
    per_frame = []
    seconds = {"static_solve": 0.0}
    for t in mids:
        w = load.wrench(float(t))
        mid = motion.at(float(t))[::step]
        blur = motion.averaged(float(t) - e / 2, float(t) + e / 2)[::step]
        start = time.process_time()
        eq = sim.solve_rod(rod, w[:3], w[3:], gravity, elements=ELEMENTS, richardson=False,
                           cache=cache)
        seconds["static_solve"] += time.process_time() - start
        static = eq.at(s).positions
        per_frame.append((float(t), w, {"mid": mid, "blur": blur, "static": static}))
    info["frames"] = len(mids)
    info["frame_times"] = [float(t) for t in mids]
    info["blur_rms"] = float(np.sqrt(np.mean([np.sum((p["blur"] - p["mid"]) ** 2, axis=1).mean()
                                              for _, _, p in per_frame]))) if per_frame else None
    info["static_rms"] = float(np.sqrt(np.mean([np.sum((p["static"] - p["mid"]) ** 2,
                                                       axis=1).mean()
                                                for _, _, p in per_frame]))) if per_frame \
        else None
    rows = []
    for method, window_k in case["estimators"]:
        start = time.process_time()
        frames = []
        for _, w, pts in per_frame:
            truth = _frame_truth(w, case, pts["mid"][-1])
            frames.append({name: _score_points(p, rod, gravity, method, window_k, truth)
                           for name, p in pts.items()})
        series = {"time": [t for t, _, _ in per_frame],
                  "wrench_true": [np.asarray(w).tolist() for _, w, _ in per_frame]}
        for name in ("mid", "blur", "static"):
            series[name] = {k: _series(frames, name, k)
                            for k in ("force_pct", "moment_pct", "force", "moment",
                                      "force_err", "moment_err")}
        row = {"method": method, "window": window_k, "frames": series,
               "ok": all(f[n]["ok"] for f in frames for n in f),
               "reason": next((f[n]["reason"] for f in frames for n in f if not f[n]["ok"]),
                              None),
               "no_estimate_frames": sum(not all(f[n]["ok"] for n in f) for f in frames),
               "time": time.process_time() - start}
        for name in ("mid", "blur"):
            dyn_f = [None if a is None or b is None else a - b
                     for a, b in zip(series[name]["force_pct"], series["static"]["force_pct"],
                                     strict=True)]
            dyn_m = [None if a is None or b is None else a - b
                     for a, b in zip(series[name]["moment_pct"],
                                     series["static"]["moment_pct"], strict=True)]
            series[name]["dynamic_force_pct"] = dyn_f
            series[name]["dynamic_moment_pct"] = dyn_m
            row[f"dynamic_force_pct_{name}"] = _max(dyn_f)
            row[f"dynamic_moment_pct_{name}"] = _max(dyn_m)
            row[f"force_pct_{name}"] = _max(series[name]["force_pct"])
        row["force_pct_static"] = _max(series["static"]["force_pct"])
        row["force_pct"] = row["force_pct_mid"]
        row["moment_pct"] = _max(series["mid"]["moment_pct"])
        row["force_err"] = _max(series["mid"]["force_err"])
        row["moment_err"] = _max(series["mid"]["moment_err"])
        row.update(_verdict(per_frame, series, rod, gravity, method, window_k, case))
        rows.append(row)
    info["seconds"] = seconds
    return rows


def _verdict(per_frame, series, rod, gravity, method, window, case) -> dict:
    """The estimate's own verdict (reliable, flags) on its worst mid-exposure frame.

    The frame of the largest mid-exposure force error; one estimate with its uncertainty
    (a covariance costs up to 3 n + 1 estimates, too many for every frame).
    """
    errors = [-1.0 if v is None else v for v in series["mid"]["force_pct"]]
    if not errors or max(errors) < 0:
        return {"reliable": None, "flags": [], "verdict_frame": None}
    k = int(np.argmax(errors))
    t, w, pts = per_frame[k]
    row = _estimate(pts["mid"], rod, gravity, method, window, None,
                    _frame_truth(w, case, pts["mid"][-1]), [], with_uncertainty=True)
    return {"reliable": bool(row.get("reliable")) if row.get("ok") else None,
            "flags": list(row.get("flags") or []), "verdict_frame": k}


def _tracked(case, motion, load, rod, e, t0, info, cache_dir) -> list[dict]:
    import sim
    from rodload.vision import Tracker

    m = case["measurement"]
    rig = stereo_rig(m)
    cameras = calibration(m, cache_dir)
    start = time.process_time()
    radius = rod.radius if rod.uniform else rod.radius_at(motion.s)  # one a centreline point
    frames, mids = sim.render_sequence(rig, motion, radius, m["fps"], e,
                                       start=t0 - e / 2, n_frames=m["n_frames"],
                                       options=_render_options(m), seed=case["seed"])
    info["seconds"] = {"render": time.process_time() - start}
    info["frames"] = len(frames)
    info["frame_times"] = [float(t) for t in mids]
    tracker = Tracker(cameras, rod, gravity=case["gravity"])
    rows = []
    for method, _ in case["estimators"]:
        start = time.process_time()
        series = {"time": [float(t) for t in mids],
                  "wrench_true": [load.wrench(float(t)).tolist() for t in mids],
                  "image": {"force_pct": [], "moment_pct": [], "force": [], "moment": [],
                            "force_err": [], "moment_err": [], "reliable": [], "warm": [],
                            "reason": []}}
        img = series["image"]
        for images, t in zip(frames, mids, strict=True):
            est = tracker.update(images)
            w = load.wrench(float(t))
            ok = bool(est)
            img["reason"].append(None if ok else str(est.reason))
            img["warm"].append(bool(tracker.frames[-1].warm))
            img["reliable"].append(bool(est.reliable) if ok else None)
            if ok:
                from scenarios._scores import score

                truth = _frame_truth(w, case, motion.at(float(t))[-1])
                sc = score(est.force, est.moment, *truth)
                img["force_pct"].append(sc["force_pct"])
                img["force_err"].append(sc["force_err"])
                img["moment_err"].append(sc["moment_err"])
                img["moment_pct"].append(sc["moment_pct"])
                img["force"].append(np.asarray(est.force).tolist())
                img["moment"].append(np.asarray(est.moment).tolist())
            else:
                for k in ("force_pct", "moment_pct", "force", "moment", "force_err",
                          "moment_err"):
                    img[k].append(None)
        rows.append({"method": method, "window": None, "frames": series,
                     "ok": all(r is None for r in img["reason"]),
                     "reason": next((r for r in img["reason"] if r), None),
                     "no_estimate_frames": sum(r is not None for r in img["reason"]),
                     "force_pct": _max(img["force_pct"]),
                     "moment_pct": _max(img["moment_pct"]),
                     "force_err": _max(img["force_err"]), "moment_err": _max(img["moment_err"]),
                     "reliable": all(v is True for v in img["reliable"]),
                     "flags": sorted({f"frame {k}: not reliable" for k, v in
                                      enumerate(img["reliable"]) if v is False}),
                     "time": time.process_time() - start})
    return rows
