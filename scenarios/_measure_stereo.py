"""A stereo case's rig, its calibrated cameras (the calibration cache) and its rendered images.

The rig (two or more cameras) renders the rod (`sim.render_views`; each worker keeps the
noise-free views of the shapes it rendered last, `sim.rod_radiances`, and draws every case's
sensor noise on them); its cameras are calibrated once per rig and calibration seed from
rendered board views (`rodload.vision.calibrate_cameras`, a `CameraSet` kept on disk as
checksummed JSON and in memory). A rig that cannot be loaded raises `InfrastructureError`;
a corrupt calibration cache entry is recomputed.
"""

from __future__ import annotations

import dataclasses
import json
import math
import os
import time
from pathlib import Path

import numpy as np

from scenarios._geometry import modified_rig_values
from scenarios._measure_truth import DEFAULT_CACHE, _key, shape_key, truth_rod
from scenarios._runner import InfrastructureError

DENSE_POINTS = 401  # centreline points given to the renderer

_CALIBRATIONS: dict[str, object] = {}
_RIGS: dict[str, object] = {}
_RADIANCES: dict[str, list] = {}  # the rig's noise-free views of a shape, latest last
RADIANCE_BYTES = 400 * 2**20
"""The most memory [bytes] the radiances kept in a worker may take (the oldest dropped)."""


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


def _in_view(camera, points: np.ndarray) -> float:
    """Fraction of the points that project inside the camera's image."""
    uv = camera.project(points)
    w, h = camera.image_size
    inside = (uv[:, 0] >= -0.5) & (uv[:, 0] < w - 0.5) & (uv[:, 1] >= -0.5) & (uv[:, 1] < h - 0.5)
    return float(inside.mean())
