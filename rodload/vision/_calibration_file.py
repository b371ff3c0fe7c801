"""The calibration file: version-2 JSON of any number of cameras, or the two-camera JSON.

Version 2 (docs/vision.md, "The calibration file")::

    {"format": "rodload-calibration", "version": 2,
     "cameras": [{"name": "left", "image_size": [2560, 1920],
                  "K": [[fx, 0, cx], [0, fy, cy], [0, 0, 1]],
                  "dist": [k1, k2, p1, p2, k3],
                  "R": [[...], [...], [...]], "t": [tx, ty, tz],
                  "rms": 0.05}, ...],
     "world": "clamp",
     "covariance": {"names": ["left.fx", ...], "matrix": [[...], ...]}}

``R`` (or ``rvec``) and ``t`` (or ``tvec``) take a world point into that camera's frame. The
two-camera JSON (`StereoCalibration.to_dict`, or OpenCV's ``stereoCalibrate`` outputs under
``K_left``, ``dist_left``, ``K_right``, ``dist_right``, ``R``, ``T``) loads too; without
``world2left_R`` and ``world2left_t`` its world frame is the left camera's.
"""

from __future__ import annotations

import json
from pathlib import Path

import cv2
import numpy as np

from rodload.vision._cameras import FORMAT, VERSION, CameraModel, CameraSet

# |R R^T - I| (largest entry) up to which a rotation is taken as rounded and orthonormalised;
# 4 decimals give about 1e-4
ROTATION_TOLERANCE = 1e-3
_EXACT = 1e-9  # below this a rotation is kept as it is (no rounding to undo)

#: the values of the top-level "world" key and what they mean
WORLD_FRAMES = {
    "clamp": "the world frame is docs/conventions.md's: the clamp at the origin, the rod "
             "along +x (the world board was placed there)",
    "first camera": "the calibration has no world pose: the world frame is the first "
                    "camera's",
}
# the top-level keys of a version-2 file besides format, version and cameras: what
# `calibrate_cameras` and `rodload calibrate` note (kept in CameraSet.notes)
_NOTES = ("world", "reference", "n_views", "pairs", "rms_world", "world_cameras", "board",
          "residual_std", "corner_error_std")
_TWO_CAMERA_OPTIONAL = ("rms_left", "rms_right", "rms_stereo", "rms_world", "n_views")


def _vector3(value, where: str) -> np.ndarray:
    """A 3-vector given as (3,), (3, 1) or (1, 3) (OpenCV's tvec and rvec)."""
    try:
        a = np.array(value, dtype=float)
    except (TypeError, ValueError):
        raise ValueError(f"{where}: expected 3 numbers, shape (3,) or (3, 1), got "
                         f"{value!r}") from None
    if a.shape not in ((3,), (3, 1), (1, 3)) or not np.isfinite(a).all():
        raise ValueError(f"{where}: expected 3 finite numbers, shape (3,) or (3, 1), got shape "
                         f"{a.shape}")
    return a.reshape(3)


def _dist(value, where: str) -> np.ndarray:
    """Distortion coefficients given flat, (1, n) or (n, 1) (OpenCV's layouts)."""
    try:
        a = np.array(value, dtype=float)
    except (TypeError, ValueError):
        raise ValueError(f"{where}: expected a list of numbers, got {value!r}") from None
    if a.ndim > 2 or (a.ndim == 2 and min(a.shape) != 1):
        raise ValueError(f"{where}: expected n coefficients, shape (n,), (1, n) or (n, 1), got "
                         f"shape {a.shape}")
    return a.ravel()


def rotation_from(entry: dict, matrix: str, rvec: str, where: str) -> np.ndarray:
    """A rotation from a rotation matrix or a Rodrigues vector, whichever `entry` has.

    Parameters
    ----------
    entry : dict
        Holds exactly one of `matrix` (shape (3, 3)) and `rvec` (shape (3,) or (3, 1),
        ``cv2.Rodrigues``) [rad].
    matrix, rvec : str
        Their keys.
    where : str
        Named in the errors.

    Returns
    -------
    ndarray, shape (3, 3)
        The rotation; a matrix rounded by up to `ROTATION_TOLERANCE` (largest entry of
        ``R R^T - I``) is replaced by the nearest rotation (SVD), one exact to `_EXACT` kept.

    Raises
    ------
    ValueError
        Both keys or neither, a matrix of another shape, not orthonormal within the
        tolerance, or a reflection (det -1).
    """
    if (matrix in entry) == (rvec in entry):
        got = "both" if matrix in entry else "neither"
        raise ValueError(f"{where}: expected one of {matrix!r} (3 x 3) and {rvec!r} (Rodrigues "
                         f"vector), got {got}")
    if rvec in entry:
        return cv2.Rodrigues(_vector3(entry[rvec], f"{where} {rvec}"))[0]
    try:
        R = np.array(entry[matrix], dtype=float)
    except (TypeError, ValueError):
        raise ValueError(f"{where} {matrix}: expected a 3 x 3 rotation matrix, got "
                         f"{entry[matrix]!r}") from None
    if R.shape != (3, 3) or not np.isfinite(R).all():
        raise ValueError(f"{where} {matrix}: expected a 3 x 3 rotation matrix, got shape "
                         f"{R.shape}")
    error = float(np.abs(R @ R.T - np.eye(3)).max())
    det = float(np.linalg.det(R))
    if error > ROTATION_TOLERANCE or det < 0:
        raise ValueError(f"{where} {matrix}: expected a rotation matrix (orthonormal within "
                         f"|R R^T - I| <= {ROTATION_TOLERANCE:g}, det +1), got det {det:.6g}, "
                         f"|R R^T - I| = {error:.3g}")
    if error > _EXACT:
        u, _, vt = np.linalg.svd(R)
        R = u @ vt
    return R


def _check_keys(entry: dict, required: tuple, optional: tuple, where: str,
                what: str = "keys") -> None:
    """Every required key (a tuple of alternatives counts once) there, no unknown key."""
    missing = [k[0] if isinstance(k, tuple) else k for k in required
               if not any(a in entry for a in (k if isinstance(k, tuple) else (k,)))]
    known = {a for k in required for a in (k if isinstance(k, tuple) else (k,))} | set(optional)
    unknown = sorted(set(entry) - known)
    if missing or unknown:
        said = ", ".join(f"'{k[0]}' (or '{k[1]}')" if isinstance(k, tuple) else f"'{k}'"
                         for k in required)
        raise ValueError(f"{where}: expected {what} [{said}] (and optional "
                         f"{', '.join(optional)}), missing {missing}, unknown {unknown}")


def _camera(entry, index: int, source: str) -> CameraModel:
    where = f"{source}: cameras[{index}]"
    if not isinstance(entry, dict):
        raise ValueError(f"{where}: expected an object, got {type(entry).__name__}")
    _check_keys(entry, ("image_size", "K", "dist", ("R", "rvec"), ("t", "tvec")),
                ("name", "rms"), where)
    name = str(entry.get("name", f"camera{index}"))
    try:
        R = rotation_from(entry, "R", "rvec", f"camera {name!r}")
        key = "t" if "t" in entry else "tvec"
        t = _vector3(entry[key], f"camera {name!r} {key}")
        return CameraModel(name, entry["image_size"],
                           entry["K"], _dist(entry["dist"], f"camera {name!r} dist"), R, t,
                           entry.get("rms"))
    except ValueError as exc:
        raise ValueError(f"{where}: {exc}") from None


def _covariance(block, names: tuple[str, ...], source: str) -> np.ndarray:
    """The ``covariance`` block's matrix, its names checked against the cameras' order."""
    where = f"{source}: covariance"
    if not isinstance(block, dict) or set(block) != {"names", "matrix"}:
        got = sorted(block) if isinstance(block, dict) else type(block).__name__
        raise ValueError(f"{where}: expected an object with keys ['names', 'matrix'], got "
                         f"{got}")
    if list(block["names"]) != list(names):
        stored = list(block["names"])
        diff = next((i for i, (a, b) in enumerate(zip(stored, names, strict=False)) if a != b),
                    min(len(stored), len(names)))
        raise ValueError(
            f"{where}: expected the {len(names)} names of calibration_names() in the cameras' "
            f"order, got {len(stored)}, first different at {diff}: expected "
            f"{names[diff] if diff < len(names) else 'nothing'!r}, got "
            f"{stored[diff] if diff < len(stored) else 'nothing'!r}")
    return block["matrix"]


def _two_camera(data: dict, source: str) -> CameraSet:
    """The two-camera JSON (stereoCalibrate's K1, D1, K2, D2, R, T under their names)."""
    where = f"{source}: two-camera calibration"
    required = ("image_size", "K_left", "dist_left", "K_right", "dist_right", ("R", "rvec"),
                "T")
    optional = ("world2left_R", "world2left_rvec", "world2left_t", *_TWO_CAMERA_OPTIONAL)
    _check_keys(data, required, optional, where, "calibration keys")
    world_keys = [k for k in ("world2left_R", "world2left_rvec", "world2left_t") if k in data]
    try:
        R = rotation_from(data, "R", "rvec", "R")
        T = _vector3(data["T"], "T")
        notes = {}
        if world_keys:
            if "world2left_t" not in data:
                raise ValueError(f"expected world2left_t with {world_keys[0]}, got it alone")
            R_w = rotation_from(data, "world2left_R", "world2left_rvec", "world2left_R")
            t_w = _vector3(data["world2left_t"], "world2left_t")
        else:  # stereoCalibrate's own output: the left camera's frame is the world
            R_w, t_w = np.eye(3), np.zeros(3)
            notes["world"] = "first camera"
        left = CameraModel("left", data["image_size"], data["K_left"],
                           _dist(data["dist_left"], "dist_left"), R_w, t_w,
                           data.get("rms_left"))
        right = CameraModel("right", data["image_size"], data["K_right"],
                            _dist(data["dist_right"], "dist_right"), R @ R_w, R @ t_w + T,
                            data.get("rms_right"))
        return CameraSet((left, right), notes)
    except (ValueError, TypeError) as exc:
        raise ValueError(f"{where}: {exc}") from None


def calibration_from_dict(data: dict, source: str = "calibration") -> CameraSet:
    """Cameras from a version-2 calibration dictionary, or from the two-camera one.

    Parameters
    ----------
    data : dict
        The file's JSON object (docs/vision.md, "The calibration file").
    source : str
        Named in the errors (the file's path).

    Returns
    -------
    CameraSet
        With the file's ``covariance`` (None without one) and its other top-level keys as
        ``notes``; ``notes["world"] == "first camera"`` for a two-camera file without a
        world pose.

    Raises
    ------
    ValueError
        Not a calibration: the message names `source`, the key, what was expected and
        what came (unknown keys and values included).
    """
    if not isinstance(data, dict):
        raise ValueError(f"{source}: expected a JSON object, got {type(data).__name__}")
    if "cameras" not in data and "K_left" in data:
        return _two_camera(data, source)
    if data.get("format") != FORMAT:
        raise ValueError(f"{source}: expected \"format\": \"{FORMAT}\" (version {VERSION}) or "
                         f"a two-camera file with K_left, ..., got keys {sorted(data)}")
    if data.get("version") != VERSION:
        raise ValueError(f"{source}: expected \"version\": {VERSION}, got "
                         f"{data.get('version')!r}")
    unknown = sorted(set(data) - {"format", "version", "cameras", "covariance", *_NOTES})
    if unknown:
        raise ValueError(f"{source}: expected top-level keys format, version, cameras and "
                         f"optional covariance, {', '.join(_NOTES)}; got unknown {unknown}")
    if "world" in data and data["world"] not in WORLD_FRAMES:
        raise ValueError(f"{source}: \"world\": expected one of "
                         f"{', '.join(map(repr, WORLD_FRAMES))}, got {data['world']!r}")
    cams = data.get("cameras")
    if not isinstance(cams, list):
        raise ValueError(f"{source}: expected \"cameras\": a list of cameras, got "
                         f"{type(cams).__name__}")
    cameras = tuple(_camera(c, i, source) for i, c in enumerate(cams))
    if data.get("world") == "first camera" and cameras:
        first = cameras[0]
        if np.abs(first.R - np.eye(3)).max() > 1e-9 or np.abs(first.t).max() > 1e-12:
            raise ValueError(f"{source}: \"world\": \"first camera\": expected the first "
                             f"camera's R = I and t = 0, got |R - I| = "
                             f"{np.abs(first.R - np.eye(3)).max():.3g}, |t| = "
                             f"{np.linalg.norm(first.t):.3g} m")
    notes = {k: data[k] for k in _NOTES if k in data}
    try:
        covariance = None
        if "covariance" in data:
            names = CameraSet(cameras).calibration_names()
            covariance = _covariance(data["covariance"], names, source)
        return CameraSet(cameras, notes, covariance)
    except ValueError as exc:
        if str(exc).startswith(source):
            raise
        raise ValueError(f"{source}: {exc}") from None


def load_calibration(path: str | Path) -> CameraSet:
    """Read a calibration file (version 2 or two-camera JSON); ValueError names the file."""
    path = Path(path)
    try:
        data = json.loads(path.read_bytes().decode("utf-8-sig"))
    except OSError as exc:
        raise ValueError(f"{path}: cannot read the calibration ({exc.strerror})") from None
    except (UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise ValueError(f"{path}: expected a JSON calibration file, got {exc}") from None
    return calibration_from_dict(data, str(path))


def save_calibration(path: str | Path, cameras: CameraSet) -> None:
    """Write a version-2 calibration file (with its covariance, if it has one)."""
    Path(path).write_text(json.dumps(cameras.to_dict(), indent=1) + "\n")
