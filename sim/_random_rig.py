"""Random laboratory rigs around a rod's shape: 2 to 4 cameras from any side, any vergence.

`random_rig` draws, from one seed, the rig a laboratory might have built around a rod in a
given shape: the cameras' viewing directions (from every side: above, beside, below, along
the rod), the vergence of the first two, each sensor's size, the lens (a field of view, mild
barrel or pincushion distortion and a few pixels of principal-point offset), the distance
that makes the rod a given number of pixels wide, and where the shape lies in the image (its
clamp end near the image's border on request). It can also aim the rig at the hard cases on
purpose: a stretch of the rod in an epipolar plane of the first two cameras (their baseline
in the plane of the stretch's tangent and the line of sight), or seen end-on by the first
camera (its line of sight along the stretch). Every point of the shape projects into every
image with a margin.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from sim._camera import Camera
from sim._rig import Rig

MARGIN_PX = 12.0  # every point of the shape at least this far inside every image [px]
ASPECTS = (4 / 3, 5 / 4, 3 / 2, 1.0)  # sensor width / height


@dataclass(frozen=True)
class RigDraw:
    """What `random_rig` drew, beside the rig.

    Attributes
    ----------
    vergence : float
        Angle between the first two cameras' optical axes [rad].
    width_px : tuple of float
        The rod's apparent width in each view at the shape's centre [px].
    aim : str
        "random", "epipolar" (a stretch in the first pair's epipolar plane) or "end-on" (a
        stretch along the first camera's line of sight).
    border : tuple of bool
        Per view, whether the clamp end was put near the image's border.
    """

    vergence: float
    width_px: tuple
    aim: str
    border: tuple


def _unit(v: np.ndarray) -> np.ndarray:
    return v / np.linalg.norm(v)


def _rotate(v: np.ndarray, axis: np.ndarray, angle: float) -> np.ndarray:
    """Rodrigues' rotation of `v` about the unit `axis` by `angle` [rad]."""
    return (v * np.cos(angle) + np.cross(axis, v) * np.sin(angle)
            + axis * (axis @ v) * (1 - np.cos(angle)))


def _perpendicular(v: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    """A random unit vector perpendicular to the unit `v`."""
    while True:
        w = np.cross(v, rng.standard_normal(3))
        if np.linalg.norm(w) > 1e-3:
            return _unit(w)


def _camera(points: np.ndarray, direction: np.ndarray, radius: float, width_px: float,
            size: int, aspect: float, border: bool, rng: np.random.Generator) -> Camera:
    """A camera looking along `direction` at the shape, the rod `width_px` wide at its centre.

    The image is `size` px wide. The focal length follows from the field of view the
    shape needs at the distance that gives the rod's width; where the shape does not fit,
    the camera moves back (the rod then looks thinner). With `border`, the principal point
    moves so that the clamp end (the first point) lies near the image's border.
    """
    w, h = int(size), int(round(size / aspect))
    centre = 0.5 * (points.min(axis=0) + points.max(axis=0))
    down = _perpendicular(direction, rng)
    # focal length: the shape's extent across the view over the image, with room to spare
    across = points - centre
    across = across - np.outer(across @ direction, direction)
    extent = 2.0 * np.max(np.linalg.norm(across, axis=1))
    dist = np.array([rng.uniform(-0.12, 0.04), rng.uniform(-0.02, 0.02),
                     rng.uniform(-5e-4, 5e-4), rng.uniform(-5e-4, 5e-4), 0.0])
    for _ in range(40):
        # f / distance = width / (2 radius); the extent must fit in the smaller side
        f_over_d = width_px / (2 * radius)
        if extent * f_over_d > 0.8 * min(w, h):
            width_px *= 0.8 * min(w, h) / (extent * f_over_d)
            continue
        distance = max(1.5 * extent, 0.25) * rng.uniform(1.0, 1.5)
        f = f_over_d * distance
        position = centre - distance * direction
        z = direction
        x = _unit(np.cross(down, z))
        y = np.cross(z, x)
        R = np.stack([x, y, z])
        t = -R @ position
        K = np.array([[f, 0, 0.5 * (w - 1) + rng.uniform(-5, 5)],
                      [0, f, 0.5 * (h - 1) + rng.uniform(-5, 5)], [0, 0, 1.0]])
        # keep the distortion mild: at most about 1.5 % of the half-diagonal at the corner
        r2 = ((0.5 * w / f) ** 2 + (0.5 * h / f) ** 2)
        scale = min(1.0, 0.015 / max(abs(dist[0] * r2 + dist[1] * r2**2), 1e-12))
        cam = Camera((w, h), K, dist * np.array([scale, scale, 1, 1, 0]), R, t)
        uv = cam.project(points)
        lo, hi = uv.min(axis=0), uv.max(axis=0)
        # centre the shape, or put its clamp end near a border
        shift = 0.5 * (np.array([w - 1, h - 1]) - (lo + hi))
        if border:
            room = np.array([w - 1, h - 1]) - (hi - lo) - 2 * MARGIN_PX
            c0 = uv[0] + shift
            side = np.where(c0 < 0.5 * np.array([w - 1, h - 1]), -1.0, 1.0)
            axis = int(np.argmax(np.abs(c0 - 0.5 * np.array([w - 1, h - 1]))
                                 / np.array([w, h])))
            shift[axis] += side[axis] * 0.5 * max(room[axis], 0.0)
        K = K.copy()
        K[0, 2] += shift[0]
        K[1, 2] += shift[1]
        cam = Camera((w, h), K, cam.dist, R, t)
        uv = cam.project(points)
        if (np.all(np.isfinite(uv)) and uv.min() >= MARGIN_PX
                and np.all(uv.max(axis=0) <= np.array([w - 1, h - 1]) - MARGIN_PX)):
            return cam
        width_px *= 0.9
    raise ValueError("random_rig: could not fit the shape into a view")


def random_rig(points: npt.ArrayLike, radius: float, seed: int, *,
               n_cameras: int | None = None, vergence_deg: float | None = None,
               width_px: float | None = None, size: int | None = None,
               aim: str = "random", border: float = 0.2,
               max_size: int = 4000) -> tuple[Rig, RigDraw]:
    """A random laboratory rig around a rod's shape.

    Parameters
    ----------
    points : array_like, shape (n, 3)
        The rod's centreline in the world frame, clamp to tip [m].
    radius : float
        The rod's radius [m].
    seed : int
        Seed of every random choice (`numpy.random.default_rng(seed)`).
    n_cameras : int, optional
        2 to 4; None: 2 (60 %), 3 (25 %) or 4 (15 %).
    vergence_deg : float, optional
        Angle between the first two optical axes [deg]; None: uniform in [20, 120].
    width_px : float, optional
        The rod's apparent width at the shape's centre [px]; None: uniform in [2, 15]
        (less where the shape would not fit in the image at that width).
    size : int, optional
        The first camera's image width [px]; None: uniform in [1000, max_size]; the
        others' within 30 % of it (and within [1000, max_size]).
    aim : {"random", "epipolar", "end-on"}
        Where the first camera looks: any direction; so that a stretch of the rod lies in
        an epipolar plane of the first two cameras; along a stretch (end-on).
    border : float
        Chance that a view puts the clamp end near its image's border.
    max_size : int
        The widest image [px], 1000 to 4000.

    Returns
    -------
    rig : Rig
        Cameras named cam0, cam1, ...
    draw : RigDraw
        The vergence, widths, aim and border choices.
    """
    pts = np.asarray(points, dtype=float)
    if pts.ndim != 2 or pts.shape[1] != 3 or len(pts) < 3:
        raise ValueError(f"points: expected shape (n, 3) with n >= 3, got shape {pts.shape}")
    if aim not in ("random", "epipolar", "end-on"):
        raise ValueError(f"aim: expected 'random', 'epipolar' or 'end-on', got {aim!r}")
    rng = np.random.default_rng(seed)
    n = n_cameras if n_cameras is not None else int(rng.choice([2, 3, 4], p=[0.6, 0.25, 0.15]))
    if not 2 <= n <= 4:
        raise ValueError(f"n_cameras: expected 2 to 4, got {n}")
    verg = np.radians(vergence_deg if vergence_deg is not None else rng.uniform(20, 120))
    width = width_px if width_px is not None else rng.uniform(2.0, 15.0)
    if not 1000 <= max_size <= 4000:
        raise ValueError(f"max_size: expected 1000 to 4000 px, got {max_size!r}")
    size0 = size if size is not None else int(rng.uniform(1000, max_size))
    tangent = np.diff(pts, axis=0)
    tangent /= np.linalg.norm(tangent, axis=1)[:, None]
    k = int(rng.integers(len(tangent) // 3, len(tangent)))  # a stretch past the first third
    if aim == "end-on":
        d1 = _unit(tangent[k] + 0.05 * rng.standard_normal(3))
        d2 = _rotate(d1, _perpendicular(d1, rng), verg)
    else:
        d1 = _unit(rng.standard_normal(3))
        if aim == "epipolar":
            # the baseline (about d1 - d2) in the plane of d1 and the stretch's tangent
            axis = np.cross(tangent[k], d1)
            axis = _unit(axis) if np.linalg.norm(axis) > 1e-3 else _perpendicular(d1, rng)
        else:
            axis = _perpendicular(d1, rng)
        d2 = _rotate(d1, axis, verg)
    dirs = [d1, d2]
    while len(dirs) < n:
        a = np.radians(rng.uniform(20, 120))
        cand = _rotate(d1, _perpendicular(d1, rng), a)
        if min(np.degrees(np.arccos(np.clip(cand @ d, -1, 1))) for d in dirs) >= 20:
            dirs.append(cand)
    cams, widths, borders = [], [], []
    for i, d in enumerate(dirs):
        s = size0 if i == 0 else int(size0 * rng.uniform(0.7, 1.3))
        s = int(np.clip(s, 1000, max_size))
        b = bool(rng.random() < border)
        cam = _camera(pts, d, radius, width * rng.uniform(0.85, 1.15), s,
                      float(rng.choice(ASPECTS)), b, rng)
        centre = 0.5 * (pts.min(axis=0) + pts.max(axis=0))
        widths.append(float(2 * radius * cam.K[0, 0] / cam.to_camera(centre[None])[0, 2]))
        cams.append(cam)
        borders.append(b)
    rig = Rig(tuple(cams), tuple(f"cam{i}" for i in range(n)))
    return rig, RigDraw(vergence=float(rig.vergence), width_px=tuple(widths), aim=aim,
                        border=tuple(borders))
