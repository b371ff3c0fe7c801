"""Geometry of the measurement: rigs turned and scaled, distances of points to a curve.

`modified_rig_values` scales a rig's sensors and turns its two cameras to another stereo
angle; `rigidly_aligned` and `distance_to_polyline` give the shape error of a reconstruction
(`scenarios._measure.measure_points`).
"""

from __future__ import annotations

import numpy as np


def _camera_tables(values: dict) -> list[dict]:
    """The camera tables of a rig file's tables, in order ([[camera]], or [left] and [right])."""
    if "camera" in values:
        return list(values["camera"])
    return [values["left"], values["right"]]


def modified_rig_values(values: dict, resolution: float = 1.0,
                        stereo_angle: float | None = None) -> dict:
    """A rig's tables with its sensors scaled and, for two cameras, turned to another angle.

    Parameters
    ----------
    values : dict
        Rig tables (`sim.rig_values`); for `stereo_angle`, two cameras given by `position`
        and a common `look_at` (as the paper's preset).
    resolution : float
        Scale of every camera's image size and intrinsics (fx, fy and the principal point,
        whose pixel-centre convention is kept) [-].
    stereo_angle : float, optional
        Angle between the two viewing directions [rad]: both cameras move on the circle of
        their working distance about the common `look_at` point, symmetric about their
        present mid-direction, in the plane of the present baseline (so the baseline changes
        as 2 d sin(angle / 2)).
    """
    import copy

    out = copy.deepcopy(values)
    cams = _camera_tables(out)
    if resolution != 1.0:
        for cam in cams:
            w, h = cam["image_size"]
            cam["image_size"] = [max(1, round(w * resolution)), max(1, round(h * resolution))]
            cam["fx"] *= resolution
            cam["fy"] *= resolution
            cam["cx"] = (cam["cx"] + 0.5) * resolution - 0.5
            cam["cy"] = (cam["cy"] + 0.5) * resolution - 0.5
    if stereo_angle is not None:
        if len(cams) != 2:
            raise ValueError(f"stereo_angle: expected a rig of two cameras, got {len(cams)}")
        left, right = cams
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


def rigidly_aligned(points: np.ndarray, target: np.ndarray) -> np.ndarray:
    """`points` (n, 3) [m] moved rigidly nearest to `target` (n, 3), point for point.

    The rotation and translation of least squares (`Rotation.align_vectors`, Kabsch's
    solution).
    """
    from scipy.spatial.transform import Rotation

    centre, target_centre = points.mean(axis=0), target.mean(axis=0)
    rotation, _ = Rotation.align_vectors(target - target_centre, points - centre)
    return rotation.apply(points - centre) + target_centre


def distance_to_polyline(points: np.ndarray, line: np.ndarray) -> np.ndarray:
    """Distance of each point (n, 3) to a polyline (m, 3) [m]: to its nearest segment."""
    a, b = line[:-1], line[1:]
    ab = b - a
    t = np.einsum("nmi,mi->nm", points[:, None, :] - a[None], ab) / np.einsum("mi,mi->m", ab, ab)
    foot = a[None] + np.clip(t, 0.0, 1.0)[..., None] * ab[None]
    return np.min(np.linalg.norm(points[:, None, :] - foot, axis=2), axis=1)
