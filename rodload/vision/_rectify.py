"""Stereo rectification (paper Section II-A3): epipolar lines made the image rows."""

from __future__ import annotations

import cv2
import numpy as np
import numpy.typing as npt

from rodload.vision._calibration import StereoCalibration


class Rectifier:
    """Rectification maps of a calibrated stereo rig, built once and reused for every frame.

    The rotations come from ``cv2.stereoRectify``; the new cameras keep the mean focal
    length of the two lenses (no loss of resolution) and their principal points are chosen
    so that each rectified image holds the whole of its camera's view. Both rectified
    cameras share the focal length and the row of the principal point, so a world point
    lies on the same row in both rectified images.

    Parameters
    ----------
    calibration : StereoCalibration
        The calibrated rig.

    Attributes
    ----------
    R_left, R_right : ndarray, shape (3, 3)
        Rotation from each camera's frame to its rectified frame.
    P_left, P_right : ndarray, shape (3, 4)
        Projection matrices from the left rectified frame to rectified pixels.
    size_left, size_right : tuple of int
        (width, height) [px] of the rectified images (same height).
    baseline : float
        Distance between the optical centres [m].
    """

    def __init__(self, calibration: StereoCalibration) -> None:
        if not isinstance(calibration, StereoCalibration):
            raise ValueError(
                f"expected a StereoCalibration, got {type(calibration).__name__}"
            )
        c = calibration
        self.calibration = c
        R1, R2, _, _, _, _, _ = cv2.stereoRectify(
            c.K_left, c.dist_left, c.K_right, c.dist_right, c.image_size, c.R,
            c.T.reshape(3, 1),
            flags=cv2.CALIB_ZERO_DISPARITY, alpha=-1,
        )
        if abs(c.T[1]) > abs(c.T[0]):
            raise ValueError(
                "expected cameras side by side (baseline mostly along the image x axis), got "
                f"T = {np.round(c.T, 4).tolist()} m"
            )
        self.R_left, self.R_right = R1, R2
        f = float(np.mean([c.K_left[0, 0], c.K_left[1, 1], c.K_right[0, 0], c.K_right[1, 1]]))
        # where each view lands in the rectified plane (focal f, principal point at 0)
        bounds = [
            _rectified_bounds(K, d, Rr, f, c.image_size)
            for K, d, Rr in ((c.K_left, c.dist_left, R1), (c.K_right, c.dist_right, R2))
        ]
        y_min = min(b[2] for b in bounds)
        y_max = max(b[3] for b in bounds)
        height = int(np.ceil(y_max - y_min)) + 1
        cy = -np.floor(y_min)
        T_rect = R2 @ c.T  # left rectified -> right rectified translation, about (-B, 0, 0)
        self.baseline = float(np.linalg.norm(c.T))
        projections = []
        self._maps = []
        self.sizes = []
        for (x_min, x_max, _, _), Rr, K, d, shift in (
            (bounds[0], R1, c.K_left, c.dist_left, np.zeros(3)),
            (bounds[1], R2, c.K_right, c.dist_right, T_rect),
        ):
            cx = -np.floor(x_min)
            width = int(np.ceil(x_max - x_min)) + 1
            K_new = np.array([[f, 0.0, cx], [0.0, f, cy], [0.0, 0.0, 1.0]])
            P = K_new @ np.column_stack([np.eye(3), shift])
            map1, map2 = cv2.initUndistortRectifyMap(K, d, Rr, K_new, (width, height),
                                                     cv2.CV_16SC2)
            self._maps.append((map1, map2, K_new, Rr, K, d))
            self.sizes.append((width, height))
            projections.append(P)
        self.P_left, self.P_right = projections
        self.size_left, self.size_right = self.sizes

    def rectify(
        self, image: npt.ArrayLike, camera: str, rows: slice | None = None,
        cols: slice | None = None, border_value: float = 0.0,
    ) -> np.ndarray:
        """Rectified image, or the region ``[rows, cols]`` of it.

        Parameters
        ----------
        image : array_like, shape (height, width)
            Raw (distorted) image of the camera.
        camera : {"left", "right"}
            Which camera took it.
        rows, cols : slice, optional
            Region of the rectified image to compute (whole image if None).
        border_value : float
            Value of rectified pixels that fall outside the raw image.

        Returns
        -------
        ndarray, shape (n_rows, n_cols)
            The rectified region, same dtype as `image`.
        """
        map1, map2 = self._map(camera)[:2]
        rows = rows or slice(None)
        cols = cols or slice(None)
        return cv2.remap(
            np.asarray(image), map1[rows, cols], map2[rows, cols], cv2.INTER_LINEAR,
            borderMode=cv2.BORDER_CONSTANT, borderValue=border_value,
        )

    def rectify_pixels(self, pixels: npt.ArrayLike, camera: str) -> np.ndarray:
        """Rectified pixel coordinates of raw (distorted) pixels, shape (n, 2) -> (n, 2)."""
        _, _, K_new, Rr, K, d = self._map(camera)
        pixels = np.asarray(pixels, dtype=np.float64).reshape(-1, 1, 2)
        return cv2.undistortPoints(
            pixels, K, d, R=Rr, P=K_new,
            criteria=(cv2.TERM_CRITERIA_COUNT | cv2.TERM_CRITERIA_EPS, 40, 1e-10),
        ).reshape(-1, 2)

    def project_world(self, points: npt.ArrayLike, camera: str) -> np.ndarray:
        """Rectified pixel coordinates (n, 2) of world points (n, 3) [m]."""
        rect = self.world_to_rectified(points)
        P = self.P_left if camera == "left" else self.P_right
        h = rect @ P[:, :3].T + P[:, 3]
        return h[:, :2] / h[:, 2:]

    def world_to_rectified(self, points: npt.ArrayLike) -> np.ndarray:
        """World points (n, 3) into the left rectified camera frame (n, 3) [m]."""
        c = self.calibration
        points = np.asarray(points, dtype=float).reshape(-1, 3)
        return (points @ c.world2left_R.T + c.world2left_t) @ self.R_left.T

    def rectified_to_world(self, points: npt.ArrayLike) -> np.ndarray:
        """Points (n, 3) of the left rectified camera frame into the world frame (n, 3) [m]."""
        c = self.calibration
        left = np.asarray(points, dtype=float).reshape(-1, 3) @ self.R_left
        return (left - c.world2left_t) @ c.world2left_R

    def _map(self, camera: str):
        if camera not in ("left", "right"):
            raise ValueError(f"expected camera 'left' or 'right', got {camera!r}")
        return self._maps[0 if camera == "left" else 1]


def _rectified_bounds(K, dist, R_rect, f, size, n=64):
    """Extent (x_min, x_max, y_min, y_max) of a view in a rectified plane of focal f [px]."""
    width, height = size
    t = np.linspace(0.0, 1.0, n)
    border = np.concatenate([
        np.column_stack([t * (width - 1), np.zeros(n)]),
        np.column_stack([t * (width - 1), np.full(n, height - 1.0)]),
        np.column_stack([np.zeros(n), t * (height - 1)]),
        np.column_stack([np.full(n, width - 1.0), t * (height - 1)]),
    ])
    P = np.array([[f, 0.0, 0.0], [0.0, f, 0.0], [0.0, 0.0, 1.0]])
    out = cv2.undistortPoints(
        border.reshape(-1, 1, 2), K, dist, R=R_rect, P=P,
        criteria=(cv2.TERM_CRITERIA_COUNT | cv2.TERM_CRITERIA_EPS, 40, 1e-10),
    ).reshape(-1, 2)
    return out[:, 0].min(), out[:, 0].max(), out[:, 1].min(), out[:, 1].max()
