"""A pinhole camera with OpenCV's lens distortion (k1, k2, p1, p2, k3) and a world pose."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import numpy.typing as npt


def _array(value, shape: tuple[int, ...], name: str) -> np.ndarray:
    try:
        arr = np.array(value, dtype=float)
    except (TypeError, ValueError):
        raise ValueError(f"Camera.{name}: expected numbers of shape {shape},"
                         f" got {value!r}") from None
    if arr.shape != shape:
        raise ValueError(f"Camera.{name}: expected shape {shape}, got shape {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"Camera.{name}: expected finite numbers, got {arr.tolist()}")
    arr.setflags(write=False)
    return arr


@dataclass(frozen=True, eq=False)
class Camera:
    """A pinhole camera with OpenCV's distortion model.

    Parameters
    ----------
    image_size : tuple of int
        (width, height) [px].
    K : array_like, shape (3, 3)
        Intrinsic matrix ``[[fx, 0, cx], [0, fy, cy], [0, 0, 1]]`` [px] (no skew).
    dist : array_like, shape (5,)
        Distortion coefficients (k1, k2, p1, p2, k3), OpenCV's order and model.
    R : array_like, shape (3, 3)
        Rotation world2cam: ``p_cam = R @ p_world + t``.
    t : array_like, shape (3,)
        Translation world2cam [m].

    Notes
    -----
    Frames and pixels follow docs/conventions.md: the camera frame is OpenCV's (x right,
    y down, z along the optical axis); the centre of the top-left pixel is (0, 0).
    """

    image_size: tuple[int, int]
    K: np.ndarray
    dist: np.ndarray
    R: np.ndarray
    t: np.ndarray

    def __post_init__(self) -> None:
        size = self.image_size
        if (not isinstance(size, tuple | list) or len(size) != 2
                or not all(isinstance(v, int | np.integer) and not isinstance(v, bool) and v > 0
                           for v in size)):
            raise ValueError(f"Camera.image_size: expected (width, height) as two whole numbers"
                             f" > 0, got {size!r}")
        object.__setattr__(self, "image_size", (int(size[0]), int(size[1])))
        K = _array(self.K, (3, 3), "K")
        if K[0, 0] <= 0 or K[1, 1] <= 0 or K[0, 1] != 0 or np.any(K[2] != (0, 0, 1)) or K[1, 0]:
            raise ValueError("Camera.K: expected [[fx, 0, cx], [0, fy, cy], [0, 0, 1]] with fx, fy"
                             f" > 0, got {K.tolist()}")
        R = _array(self.R, (3, 3), "R")
        if not np.allclose(R @ R.T, np.eye(3), atol=1e-9) or np.linalg.det(R) < 0:
            raise ValueError(f"Camera.R: expected a rotation matrix, got {R.tolist()}")
        object.__setattr__(self, "K", K)
        object.__setattr__(self, "dist", _array(self.dist, (5,), "dist"))
        object.__setattr__(self, "R", R)
        object.__setattr__(self, "t", _array(self.t, (3,), "t"))

    @property
    def width(self) -> int:
        """Image width [px]."""
        return self.image_size[0]

    @property
    def height(self) -> int:
        """Image height [px]."""
        return self.image_size[1]

    @property
    def center(self) -> np.ndarray:
        """Optical centre in the world frame, shape (3,) [m]."""
        return -self.R.T @ self.t

    @property
    def rvec(self) -> np.ndarray:
        """World2cam rotation as an OpenCV rotation vector, shape (3,) [rad]."""
        import cv2

        return cv2.Rodrigues(self.R)[0].ravel()

    def key(self) -> tuple:
        """A hashable summary of every parameter (for caches)."""
        return (self.image_size, *(tuple(a.ravel().tolist())
                                   for a in (self.K, self.dist, self.R, self.t)))

    def to_camera(self, points: npt.ArrayLike) -> np.ndarray:
        """World points to the camera frame, shape (n, 3) -> (n, 3) [m]."""
        points = np.asarray(points, dtype=float)
        if points.ndim != 2 or points.shape[1] != 3:
            raise ValueError(f"points: expected shape (n, 3), got shape {points.shape}")
        return points @ self.R.T + self.t

    def distort(self, normalized: npt.ArrayLike) -> np.ndarray:
        """Apply the lens distortion to normalised image coordinates, (n, 2) -> (n, 2).

        OpenCV's model: with r^2 = x^2 + y^2,
        ``x' = x (1 + k1 r^2 + k2 r^4 + k3 r^6) + 2 p1 x y + p2 (r^2 + 2 x^2)`` and
        ``y' = y (1 + k1 r^2 + k2 r^4 + k3 r^6) + p1 (r^2 + 2 y^2) + 2 p2 x y``.
        """
        xy = np.asarray(normalized, dtype=float)
        return _distort(xy[:, 0], xy[:, 1], self.dist)[0]

    def project(self, points: npt.ArrayLike) -> np.ndarray:
        """Project world points to pixels, distortion included (as cv2.projectPoints).

        Parameters
        ----------
        points : array_like, shape (n, 3)
            Points in the world frame [m].

        Returns
        -------
        np.ndarray, shape (n, 2)
            Pixel coordinates (x, y) = (column, row); NaN for points not in front of the camera.
        """
        pc = self.to_camera(points)
        z = pc[:, 2]
        with np.errstate(divide="ignore", invalid="ignore"):
            x = np.where(z > 0, pc[:, 0] / z, np.nan)
            y = np.where(z > 0, pc[:, 1] / z, np.nan)
        return self.pixels_from_normalized(_distort(x, y, self.dist)[0])

    def pixels_from_normalized(self, distorted: np.ndarray) -> np.ndarray:
        """Distorted normalised coordinates (n, 2) to pixels (n, 2) through K."""
        K = self.K
        return np.stack([K[0, 0] * distorted[:, 0] + K[0, 2],
                         K[1, 1] * distorted[:, 1] + K[1, 2]], axis=1)

    def normalized_from_pixels(self, pixels: npt.ArrayLike, iterations: int = 2,
                               with_jacobian: bool = False):
        """Undistort pixels to normalised image coordinates (the inverse of `project`).

        cv2.undistortPoints (12 fixed-point iterations), then `iterations` Newton steps on
        OpenCV's distortion model (machine precision for the mild distortion of real lenses).

        Parameters
        ----------
        pixels : array_like, shape (n, 2)
            Pixel coordinates (x, y).
        iterations : int
            Newton steps after OpenCV's fixed-point iteration.
        with_jacobian : bool
            Also return d(normalised)/d(pixel), shape (n, 2, 2).

        Returns
        -------
        np.ndarray, shape (n, 2)
            Undistorted normalised coordinates (x/z, y/z); NaN where the result does not
            distort back to the pixel within 1e-6 px (far outside the image for strong
            distortion).
        """
        import cv2

        pix = np.asarray(pixels, dtype=float)
        if pix.ndim != 2 or pix.shape[1] != 2:
            raise ValueError(f"pixels: expected shape (n, 2), got shape {pix.shape}")
        K = self.K
        xd = (pix[:, 0] - K[0, 2]) / K[0, 0]
        yd = (pix[:, 1] - K[1, 2]) / K[1, 1]
        if len(pix) == 0:
            start = np.zeros((0, 2))
        else:
            start = cv2.undistortPoints(
                np.ascontiguousarray(pix).reshape(-1, 1, 2), K, self.dist,
                criteria=(cv2.TERM_CRITERIA_COUNT, 12, 0.0),  # ~1e-11 px for real lenses
            ).reshape(-1, 2)
        x, y = start[:, 0].copy(), start[:, 1].copy()
        for _ in range(iterations):
            (dxy, jac) = _distort(x, y, self.dist, jacobian=True)
            ex, ey = dxy[:, 0] - xd, dxy[:, 1] - yd
            a, b, c, d = jac[:, 0, 0], jac[:, 0, 1], jac[:, 1, 0], jac[:, 1, 1]
            det = a * d - b * c
            x = x - (d * ex - b * ey) / det
            y = y - (a * ey - c * ex) / det
        (dxy, jac) = _distort(x, y, self.dist, jacobian=with_jacobian)
        bad = np.hypot((dxy[:, 0] - xd) * K[0, 0], (dxy[:, 1] - yd) * K[1, 1]) > 1e-6
        out = np.stack([x, y], axis=1)
        out[bad] = np.nan
        if not with_jacobian:
            return out
        inv = np.linalg.inv(jac)  # d(undistorted)/d(distorted)
        inv = inv / np.array([K[0, 0], K[1, 1]])[None, None, :]  # d(distorted)/d(pixel)
        return out, inv

    def rays(self, pixels: npt.ArrayLike) -> np.ndarray:
        """Unit ray directions in the world frame through the pixels, (n, 2) -> (n, 3)."""
        xy = self.normalized_from_pixels(pixels)
        d = np.column_stack([xy, np.ones(len(xy))]) @ self.R  # R.T @ d_cam, row-wise
        return d / np.linalg.norm(d, axis=1, keepdims=True)


def _distort(x: np.ndarray, y: np.ndarray, dist: np.ndarray, jacobian: bool = False):
    """OpenCV's distortion of normalised coordinates; optionally its Jacobian (n, 2, 2)."""
    k1, k2, p1, p2, k3 = dist
    r2 = x * x + y * y
    radial = 1 + r2 * (k1 + r2 * (k2 + r2 * k3))
    xd = x * radial + 2 * p1 * x * y + p2 * (r2 + 2 * x * x)
    yd = y * radial + p1 * (r2 + 2 * y * y) + 2 * p2 * x * y
    out = np.stack([xd, yd], axis=1)
    if not jacobian:
        return out, None
    dradial = k1 + r2 * (2 * k2 + 3 * k3 * r2)  # d radial / d r2
    jac = np.empty((len(x), 2, 2))
    jac[:, 0, 0] = radial + 2 * x * x * dradial + 2 * p1 * y + 6 * p2 * x
    jac[:, 0, 1] = 2 * x * y * dradial + 2 * p1 * x + 2 * p2 * y
    jac[:, 1, 0] = 2 * x * y * dradial + 2 * p1 * x + 2 * p2 * y
    jac[:, 1, 1] = radial + 2 * y * y * dradial + 6 * p1 * y + 2 * p2 * x
    return out, jac


def look_at(position: npt.ArrayLike, target: npt.ArrayLike,
            image_down: npt.ArrayLike = (1.0, 0.0, 0.0)) -> tuple[np.ndarray, np.ndarray]:
    """World2cam pose of a camera at `position` looking at `target`.

    Parameters
    ----------
    position, target : array_like, shape (3,)
        Optical centre and a point on the optical axis, world frame [m].
    image_down : array_like, shape (3,)
        World direction that the image's y axis (down) is closest to.

    Returns
    -------
    R : np.ndarray, shape (3, 3)
    t : np.ndarray, shape (3,)
        world2cam, ``p_cam = R @ p_world + t``.
    """
    position = np.asarray(position, dtype=float)
    z = np.asarray(target, dtype=float) - position
    if np.linalg.norm(z) == 0:
        raise ValueError("look_at: expected a target distinct from the position,"
                         " got the same point")
    z = z / np.linalg.norm(z)
    down = np.asarray(image_down, dtype=float)
    x = np.cross(down, z)
    if np.linalg.norm(x) < 1e-9:
        raise ValueError(f"look_at: image_down {down.tolist()} is parallel to the optical axis")
    x = x / np.linalg.norm(x)
    y = np.cross(z, x)
    R = np.stack([x, y, z])
    return R, -R @ position


def fixation_point(cameras) -> np.ndarray:
    """Point nearest to the optical axes of `cameras` (least squares), shape (3,) [m].

    For two cameras, the midpoint of the common normal of their axes.
    """
    if len(cameras) == 2:
        c1, c2 = cameras[0].center, cameras[1].center
        d1, d2 = cameras[0].R[2], cameras[1].R[2]
        a = np.array([[d1 @ d1, -d1 @ d2], [d1 @ d2, -d2 @ d2]])
        lam = np.linalg.lstsq(a, [(c2 - c1) @ d1, (c2 - c1) @ d2], rcond=None)[0]
        return 0.5 * (c1 + lam[0] * d1 + c2 + lam[1] * d2)
    # sum over the axes of (I - d d^T) (x - c) = 0
    a, b = np.zeros((3, 3)), np.zeros(3)
    for cam in cameras:
        p = np.eye(3) - np.outer(cam.R[2], cam.R[2])
        a += p
        b += p @ cam.center
    return np.linalg.solve(a, b)
