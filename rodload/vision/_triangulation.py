"""Triangulation of matched image points by SVD of the stacked projection equations."""

from __future__ import annotations

import numpy as np
import numpy.typing as npt


def projection_matrix(K: npt.ArrayLike, R: npt.ArrayLike, t: npt.ArrayLike) -> np.ndarray:
    """Projection matrix ``K [R | t]`` of a pinhole camera.

    Parameters
    ----------
    K : array_like, shape (3, 3)
        Intrinsic matrix [px].
    R : array_like, shape (3, 3)
        Rotation from the reference frame to the camera frame (``world2cam``).
    t : array_like, shape (3,)
        Translation of ``world2cam`` [m]: ``p_cam = R p + t``.

    Returns
    -------
    P : ndarray, shape (3, 4)
        Maps homogeneous reference-frame points to homogeneous pixels.
    """
    K = _matrix(K, (3, 3), "K")
    R = _matrix(R, (3, 3), "R")
    t = _matrix(t, (3,), "t")
    return K @ np.column_stack([R, t])


def triangulate_points(
    P_left: npt.ArrayLike,
    P_right: npt.ArrayLike,
    x_left: npt.ArrayLike,
    x_right: npt.ArrayLike,
) -> np.ndarray:
    """3D points from matched pixels in two views, by the linear (DLT) method.

    Each view gives the two independent rows of ``[x]_x P p = 0`` (paper Eqs. (1) and (2)):
    ``x P_3 - P_1`` and ``y P_3 - P_2``. The four rows are stacked into ``A p = 0`` and
    solved by SVD of ``A`` (paper Section II-B), as cv2.triangulatePoints does. Vectorised
    over points.

    Parameters
    ----------
    P_left, P_right : array_like, shape (3, 4)
        Projection matrices of the two views (same reference frame).
    x_left, x_right : array_like, shape (n_points, 2)
        Matched pixel coordinates (x, y) = (column, row), undistorted.

    Returns
    -------
    points : ndarray, shape (n_points, 3)
        Triangulated points in the reference frame of the projection matrices.

    References
    ----------
    R. Hartley and A. Zisserman, *Multiple View Geometry*, 2nd ed., Section 12.2.
    """
    P_left = _matrix(P_left, (3, 4), "P_left")
    P_right = _matrix(P_right, (3, 4), "P_right")
    x_left = np.asarray(x_left, dtype=float)
    x_right = np.asarray(x_right, dtype=float)
    for name, x in (("x_left", x_left), ("x_right", x_right)):
        if x.ndim != 2 or x.shape[1] != 2:
            raise ValueError(f"expected {name} with shape (n_points, 2), got {x.shape}")
    if x_left.shape != x_right.shape:
        raise ValueError(
            f"expected x_left and x_right of the same shape, got {x_left.shape} and "
            f"{x_right.shape}"
        )
    # paper Eqs. (1)-(2): two rows per view of [p~]_x P p~ = 0, stacked as A p~ = 0
    A = np.empty((len(x_left), 4, 4))
    A[:, 0] = x_left[:, :1] * P_left[2] - P_left[0]
    A[:, 1] = x_left[:, 1:] * P_left[2] - P_left[1]
    A[:, 2] = x_right[:, :1] * P_right[2] - P_right[0]
    A[:, 3] = x_right[:, 1:] * P_right[2] - P_right[1]
    # paper Section II-B: the solution is the right singular vector of the smallest value
    _, _, vt = np.linalg.svd(A)
    h = vt[:, -1]
    return h[:, :3] / h[:, 3:]


def _matrix(value: npt.ArrayLike, shape: tuple[int, ...], name: str) -> np.ndarray:
    array = np.asarray(value, dtype=float)
    if array.shape != shape:
        raise ValueError(f"expected {name} with shape {shape}, got {array.shape}")
    if not np.all(np.isfinite(array)):
        raise ValueError(f"expected finite values in {name}, got {array!r}")
    return array
