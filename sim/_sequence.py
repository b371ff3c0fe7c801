"""Frames of a moving rod at a camera's rate, with the exposure's motion blur.

A camera integrates the light over its exposure: frame k, exposed over [t_k, t_k + e],
t_k = start + k / fps, is the mean of K sub-renders of the rod's radiance at the centres of K
equal parts of the exposure, then the defocus blur, sensor noise and quantisation of
`sim._render.finish_image` once (the noise is that of the whole exposure's light, as in a
sensor). K is chosen per frame so that no point of the rod moves more than `max_step_px`
pixels in any camera between two sub-renders. The truth of a frame is the rod at
mid-exposure, t_k + e / 2. The rod at a sub-time is the simulation's output linearly
interpolated in time, so the simulation's output times should be no farther apart than the
sub-renders (`exposure_times` gives them).

Limits: a global shutter (every row exposed over the same interval; a rolling shutter's
row-by-row delay is not modelled) and a box-shaped exposure (no shutter ramp).
"""

from __future__ import annotations

import math

import numpy as np

from sim._render import RenderOptions, _radiance, finish_image

MAX_SAMPLES = 256
"""Most sub-renders of one frame: a motion that needs more is refused (a shorter exposure, or
frames of a lower resolution, need fewer)."""


def exposure_times(fps: float, n_frames: int, exposure: float | None = None, *,
                   start: float = 0.0, samples: int = 8) -> np.ndarray:
    """Times that cover frames' exposures: a simulation's output times for `render_sequence`.

    Parameters
    ----------
    fps : float
        Frame rate [Hz].
    n_frames : int
    exposure : float or None
        Exposure time [s]; default half the frame period.
    start : float
        Start of the first exposure [s].
    samples : int
        Times per exposure, its ends included (the interpolation's knots).

    Returns
    -------
    np.ndarray, shape (n_frames * samples,)
        Sorted times [s].
    """
    fps, e = _checked_rate(fps, exposure)
    if int(n_frames) < 1 or int(samples) < 2:
        raise ValueError(f"n_frames, samples: expected >= 1 and >= 2, got {n_frames!r}, "
                         f"{samples!r}")
    starts = start + np.arange(int(n_frames)) / fps
    return (starts[:, None] + np.linspace(0.0, e, int(samples))[None, :]).ravel()


def render_sequence(rig, result, radius, fps: float, exposure: float | None = None, *,
                    start: float | None = None, n_frames: int | None = None,
                    options: RenderOptions | None = None, seed: int = 0,
                    max_step_px: float = 1.0, samples: int | None = None):
    """Frames of every camera of the rig over a dynamic simulation, with motion blur.

    Parameters
    ----------
    rig : Rig
    result : DynamicResult
        The motion (`simulate_dynamic`): its `times` (n_t,) [s] and `positions`
        (n_t, m, 3) [m], world frame, clamp to tip.
    radius : float or array_like, shape (m,)
        Rod radius [m], or one for each centreline point of ``result.positions`` (a rod of
        sections or a taper: ``rod.radius_at(result.s)``; the points are material points,
        so the radii hold at every time).
    fps : float
        Frame rate [Hz].
    exposure : float or None
        Exposure time [s], at most the frame period; default half of it.
    start : float or None
        Start of the first exposure [s]; default the simulation's first time.
    n_frames : int or None
        Frames; default as many as fit before the simulation's last time.
    options : RenderOptions or None
        As `render_views`.
    seed : int
        Seed of the sensor noise: one `numpy.random.default_rng(seed)` drawn frame after
        frame, camera after camera.
    max_step_px : float
        Largest motion of a rod point between two sub-renders, in any camera [px].
    samples : int or None
        Sub-renders per frame, instead of the count from `max_step_px`.

    Returns
    -------
    frames : list of list of np.ndarray, shape (height, width), uint8
        Per frame, one image per camera in the order of ``rig.cameras``.
    mid_times : np.ndarray, shape (n_frames,)
        Mid-exposure time of each frame [s]: where the truth is taken.

    Raises
    ------
    ValueError
        An exposure longer than the frame period, frames outside the simulated times, or a
        motion needing more than `MAX_SAMPLES` sub-renders.
    """
    fps, e = _checked_rate(fps, exposure)
    times = np.asarray(result.times, dtype=float)
    positions = np.asarray(result.positions, dtype=float)
    if positions.ndim != 3 or positions.shape[2] != 3 or len(positions) != len(times):
        raise ValueError(f"result: expected positions of shape (n_t, m, 3) with n_t = "
                         f"{len(times)} times, got shape {positions.shape}")
    t0 = float(times[0]) if start is None else float(start)
    if n_frames is None:
        n_frames = int(math.floor((times[-1] - e - t0) * fps * (1 + 1e-12) + 1e-9)) + 1
    n_frames = int(n_frames)
    last = t0 + (n_frames - 1) / fps + e
    if n_frames < 1 or t0 < times[0] - 1e-12 or last > times[-1] + 1e-12:
        raise ValueError(f"frames: expected exposures within the simulated times "
                         f"[{times[0]:g}, {times[-1]:g}] s, got {n_frames} frames from "
                         f"{t0:g} s to {last:g} s")
    if samples is not None and not 1 <= int(samples) <= MAX_SAMPLES:
        raise ValueError(f"samples: expected a whole number in [1, {MAX_SAMPLES}], got "
                         f"{samples!r}")
    if not float(max_step_px) > 0:
        raise ValueError(f"max_step_px: expected a number > 0, got {max_step_px!r}")
    options = options or RenderOptions()
    rng = np.random.default_rng(seed)
    frames, mids = [], []
    for k in range(n_frames):
        a = t0 + k / fps
        K = int(samples) if samples is not None else _sub_renders(rig, times, positions, a,
                                                                   e, max_step_px)
        sub = a + (np.arange(K) + 0.5) * e / K
        shapes = [_position_at(times, positions, t) for t in sub]
        frames.append([_blurred(cam, shapes, radius, options, rng) for cam in rig.cameras])
        mids.append(a + e / 2)
    return frames, np.array(mids)


def _checked_rate(fps, exposure):
    fps = float(fps)
    if not (math.isfinite(fps) and fps > 0):
        raise ValueError(f"fps: expected a frame rate > 0 [Hz], got {fps!r}")
    e = 0.5 / fps if exposure is None else float(exposure)
    if not (math.isfinite(e) and 0 < e <= 1 / fps * (1 + 1e-12)):
        raise ValueError(f"exposure: expected a time in (0, {1 / fps:g}] s (the frame "
                         f"period), got {exposure!r}")
    return fps, e


def _position_at(times: np.ndarray, positions: np.ndarray, t: float) -> np.ndarray:
    """The centreline (m, 3) at time t, linear between the output times."""
    i = int(np.clip(np.searchsorted(times, t, side="right") - 1, 0, len(times) - 2))
    span = times[i + 1] - times[i]
    w = 0.0 if span <= 0 else float(np.clip((t - times[i]) / span, 0.0, 1.0))
    return (1 - w) * positions[i] + w * positions[i + 1]


def _sub_renders(rig, times, positions, a: float, e: float, max_step_px: float) -> int:
    """Sub-renders for an exposure [a, a + e]: each point's path in pixels / `max_step_px`.

    The path is measured over the simulation's output times inside the exposure and its
    ends, on every tenth point of the centreline (and the tip), in every camera.
    """
    inner = times[(times > a) & (times < a + e)]
    grid = np.concatenate([[a], inner, [a + e]])
    m = positions.shape[1]
    pick = np.unique(np.r_[np.arange(0, m, max(1, m // 10)), m - 1])
    path = 0.0
    for cam in rig.cameras:
        uv = np.array([cam.project(_position_at(times, positions, t)[pick]) for t in grid])
        steps = np.linalg.norm(np.diff(uv, axis=0), axis=2)  # (n_grid - 1, points)
        path = max(path, float(np.nanmax(steps.sum(axis=0))))
    K = max(1, math.ceil(path / max_step_px))
    if K > MAX_SAMPLES:
        raise ValueError(f"exposure from {a:g} s: the rod moves {path:.0f} px in it, "
                         f"expected at most {MAX_SAMPLES * max_step_px:g} px ({MAX_SAMPLES} "
                         f"sub-renders of {max_step_px:g} px); give a shorter exposure or "
                         f"a larger max_step_px")
    return K


def _blurred(camera, shapes: list, radius, options: RenderOptions,
             rng: np.random.Generator) -> np.ndarray:
    """One camera's frame: the mean radiance of the sub-renders, then the sensor."""
    total, box = None, None
    for shape in shapes:
        img, roi = _radiance(camera, shape, radius, options)
        total = img.astype(np.float64) if total is None else total + img
        if roi is not None:
            box = roi if box is None else (min(box[0], roi[0]), min(box[1], roi[1]),
                                           max(box[2], roi[2]), max(box[3], roi[3]))
    mean = (total / len(shapes)).astype(np.float32)
    if options.silhouette:
        return np.where(mean >= 0.5, np.uint8(255), np.uint8(0))
    if options.background_gradient != (0.0, 0.0) or options.background_texture:
        box = None  # blur the whole (non-uniform) background, as `render_rod`
    elif box is None:
        box = (0, 0, 0, 0)
    return finish_image(mean, options, rng, roi=box)
