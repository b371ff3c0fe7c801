"""Stereo calibration from checkerboard views with OpenCV, and the world pose of the rig."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field, replace

import cv2
import numpy as np
import numpy.typing as npt
from scipy.optimize import least_squares

from rodload.vision._triangulation import projection_matrix

MIN_VIEWS = 3


@dataclass(frozen=True)
class Checkerboard:
    """A planar checkerboard.

    Parameters
    ----------
    columns, rows : int
        Inner corners along the board's x and y axes.
    square : float
        Side of a square [m].
    first_square_dark : bool
        Whether the square between the first four inner corners (board x and y in [0, square])
        is the dark one; with ``columns + rows`` odd this fixes the board's orientation in
        every view (a 180-degree turn swaps the colours).

    Notes
    -----
    Inner corner ``(i, j)`` lies at ``(i * square, j * square, 0)`` in the board frame, whose
    z axis points into the board (away from a camera that sees its printed face).
    """

    columns: int
    rows: int
    square: float
    first_square_dark: bool = True

    def __post_init__(self) -> None:
        for name in ("columns", "rows"):
            value = getattr(self, name)
            if not isinstance(value, int | np.integer) or isinstance(value, bool) or value < 2:
                raise ValueError(
                    f"expected Checkerboard.{name} a whole number >= 2, got {value!r}"
                )
        if not np.isfinite(self.square) or self.square <= 0:
            raise ValueError(f"expected Checkerboard.square > 0 [m], got {self.square!r}")

    @property
    def object_points(self) -> np.ndarray:
        """Inner corners in the board frame, row by row, shape (rows * columns, 3) [m]."""
        j, i = np.mgrid[0 : self.rows, 0 : self.columns]
        return np.column_stack([i.ravel(), j.ravel(), np.zeros(i.size)]) * self.square


@dataclass(frozen=True)
class StereoCalibration:
    """Intrinsics of two cameras, the pose between them and the pose of the rig in the world.

    Attributes
    ----------
    image_size : tuple of int
        (width, height) [px] of both cameras.
    K_left, K_right : ndarray, shape (3, 3)
        Intrinsic matrices [px].
    dist_left, dist_right : ndarray, shape (5,)
        Distortion coefficients (k1, k2, p1, p2, k3), OpenCV's model.
    R, T : ndarray, shape (3, 3) and (3,)
        Pose of the left camera in the right one (OpenCV's stereoCalibrate):
        ``p_right = R p_left + T`` [m].
    world2left_R, world2left_t : ndarray, shape (3, 3) and (3,)
        World pose of the left camera: ``p_left = world2left_R p_world + world2left_t`` [m].
    rms_left, rms_right, rms_stereo, rms_world : float
        RMS reprojection errors [px] of the single-camera calibrations, of the stereo
        calibration and of the world board (both views); NaN where not computed.
    n_views : int
        Number of board views used by the stereo calibration.
    """

    image_size: tuple[int, int]
    K_left: np.ndarray
    dist_left: np.ndarray
    K_right: np.ndarray
    dist_right: np.ndarray
    R: np.ndarray
    T: np.ndarray
    world2left_R: np.ndarray = field(default_factory=lambda: np.eye(3))
    world2left_t: np.ndarray = field(default_factory=lambda: np.zeros(3))
    rms_left: float = float("nan")
    rms_right: float = float("nan")
    rms_stereo: float = float("nan")
    rms_world: float = float("nan")
    n_views: int = 0

    _ARRAYS = {
        "K_left": (3, 3), "dist_left": (5,), "K_right": (3, 3), "dist_right": (5,),
        "R": (3, 3), "T": (3,), "world2left_R": (3, 3), "world2left_t": (3,),
    }

    def __post_init__(self) -> None:
        size = tuple(int(v) for v in self.image_size)
        if len(size) != 2 or min(size) < 1:
            raise ValueError(f"expected image_size (width, height), got {self.image_size!r}")
        object.__setattr__(self, "image_size", size)
        for name, shape in self._ARRAYS.items():
            value = np.array(getattr(self, name), dtype=float)
            if value.shape != shape or not np.all(np.isfinite(value)):
                raise ValueError(
                    f"expected StereoCalibration.{name} finite with shape {shape}, got "
                    f"{np.shape(getattr(self, name))}"
                )
            value.setflags(write=False)
            object.__setattr__(self, name, value)

    @property
    def rms(self) -> float:
        """RMS reprojection error of the stereo calibration [px]."""
        return self.rms_stereo

    @property
    def baseline(self) -> float:
        """Distance between the optical centres [m]."""
        return float(np.linalg.norm(self.T))

    @property
    def world2right(self) -> tuple[np.ndarray, np.ndarray]:
        """World pose of the right camera (R, t): ``p_right = R p_world + t`` [m]."""
        return self.R @ self.world2left_R, self.R @ self.world2left_t + self.T

    def projection_matrices(self) -> tuple[np.ndarray, np.ndarray]:
        """World-to-pixel projection matrices (3, 4) of the left and right cameras.

        For undistorted pixels (no lens distortion).
        """
        R_r, t_r = self.world2right
        return (
            projection_matrix(self.K_left, self.world2left_R, self.world2left_t),
            projection_matrix(self.K_right, R_r, t_r),
        )

    def with_world_pose(self, world2left_R: npt.ArrayLike, world2left_t: npt.ArrayLike):
        """The same calibration with another world pose of the left camera."""
        return replace(self, world2left_R=world2left_R, world2left_t=world2left_t,
                       rms_world=float("nan"))

    def to_dict(self) -> dict:
        """JSON-friendly dictionary (lists of floats); inverse of :meth:`from_dict`."""
        out = {"image_size": list(self.image_size)}
        for name in self._ARRAYS:
            out[name] = getattr(self, name).tolist()
        for name in ("rms_left", "rms_right", "rms_stereo", "rms_world"):
            value = getattr(self, name)
            out[name] = None if np.isnan(value) else float(value)
        out["n_views"] = int(self.n_views)
        return out

    @classmethod
    def from_dict(cls, data: dict) -> StereoCalibration:
        """Calibration from :meth:`to_dict`'s dictionary."""
        if not isinstance(data, dict):
            raise ValueError(f"expected a calibration dictionary, got {type(data).__name__}")
        missing = [k for k in ("image_size", *cls._ARRAYS) if k not in data]
        if missing:
            raise ValueError(f"expected calibration keys {missing} too, got {sorted(data)}")
        kwargs = {k: data[k] for k in ("image_size", *cls._ARRAYS)}
        for name in ("rms_left", "rms_right", "rms_stereo", "rms_world"):
            value = data.get(name)
            kwargs[name] = float("nan") if value is None else float(value)
        kwargs["n_views"] = int(data.get("n_views", 0))
        return cls(**kwargs)


def find_board_corners(image: npt.ArrayLike, board: Checkerboard) -> np.ndarray | None:
    """Inner corners of a checkerboard in an image, in the board's own order.

    OpenCV's ``findChessboardCornersSB`` finds the corners on a copy of the image reduced 4,
    then 2 times (to no less than 600 pixels wide; the image itself if it is narrower),
    ``cornerSubPix`` refines them on the full image. The grid is then put in the board's
    order: row by row along the board's x axis, the board frame right-handed as seen by the
    camera, and (with ``columns + rows`` odd) the first square of the colour the board says.

    Parameters
    ----------
    image : array_like, shape (height, width)
        Grey-level (or (height, width, 3) colour) image.
    board : Checkerboard
        The board's geometry.

    Returns
    -------
    corners : ndarray, shape (rows * columns, 2) or None
        Pixel coordinates (x, y) [px]; None if the board is not found.
    """
    gray = _gray(image)
    pattern = (board.columns, board.rows)
    corners = None
    # find the board on a reduced copy first (fast), then refine on the full image
    scales = [k for k in (4, 2) if gray.shape[1] // k >= 600] or [1]
    for scale in scales:
        small = gray if scale == 1 else cv2.resize(
            gray, (gray.shape[1] // scale, gray.shape[0] // scale), interpolation=cv2.INTER_AREA
        )
        found, coarse = cv2.findChessboardCornersSB(small, pattern)
        if found:
            # the centre of reduced pixel i is full pixel scale i + (scale - 1) / 2
            corners = coarse.reshape(-1, 2) * scale + 0.5 * (scale - 1)
            break
    if corners is None:
        return None
    side = np.median(np.linalg.norm(np.diff(corners.reshape(board.rows, board.columns, 2),
                                            axis=1), axis=2))
    half = int(np.clip(0.3 * side, 3, 15))
    corners = cv2.cornerSubPix(
        gray, corners.astype(np.float32).reshape(-1, 1, 2), (half, half), (-1, -1),
        (cv2.TERM_CRITERIA_EPS + cv2.TERM_CRITERIA_COUNT, 100, 1e-4),
    )
    grid = corners.reshape(board.rows, board.columns, 2).astype(float)
    # right-handed as seen by the camera: x along a row, y down the rows, z into the board
    u, v = grid[0, 1] - grid[0, 0], grid[1, 0] - grid[0, 0]
    if u[0] * v[1] - u[1] * v[0] < 0:
        grid = grid[::-1]
    if (board.columns + board.rows) % 2 == 1:
        # a 180-degree turn swaps the colour of the first square: sample it and its neighbour
        first = grid[:2, :2].reshape(4, 2).mean(axis=0)
        second = grid[:2, 1:3].reshape(4, 2).mean(axis=0)
        dark_first = _sample(gray, first) < _sample(gray, second)
        if dark_first != board.first_square_dark:
            grid = grid[::-1, ::-1]
    return grid.reshape(-1, 2)


def calibrate_stereo(
    left_images: Sequence[npt.ArrayLike],
    right_images: Sequence[npt.ArrayLike],
    board: Checkerboard,
    world_left: npt.ArrayLike | None = None,
    world_right: npt.ArrayLike | None = None,
    world_board_pose: tuple[npt.ArrayLike, npt.ArrayLike] | None = None,
    min_views: int = MIN_VIEWS,
) -> StereoCalibration:
    """Calibrate a stereo rig from views of a checkerboard, and its pose in the world.

    Each camera is calibrated on its own (``cv2.calibrateCamera`` with the five distortion
    coefficients k1, k2, p1, p2, k3), then the pose between the cameras on the views where
    both see the board (``cv2.stereoCalibrate``, intrinsics fixed). The world pose comes from
    one view of a board lying at a known place in the world: ``cv2.solvePnP`` in the left
    view, then refined on both views together with the stereo pose held fixed.

    Parameters
    ----------
    left_images, right_images : sequence of array_like, shape (height, width)
        Board views taken at the same moments by the left and right cameras.
    board : Checkerboard
        Geometry of the board.
    world_left, world_right : array_like, shape (height, width), optional
        Views of the board lying in the world; without them the world frame is the left
        camera's.
    world_board_pose : (R, t), optional
        Pose of the world board, board2world: ``p_world = R p_board + t`` [m]; default the
        identity (the board's first corner at the world origin, its axes along the world's).
    min_views : int
        Fewest stereo views with the board found in both images.

    Returns
    -------
    StereoCalibration
    """
    if not isinstance(board, Checkerboard):
        raise ValueError(f"expected board a Checkerboard, got {type(board).__name__}")
    if len(left_images) != len(right_images):
        raise ValueError(
            f"expected as many left as right views, got {len(left_images)} and "
            f"{len(right_images)}"
        )
    images = [*left_images, *right_images]
    if not images:
        raise ValueError("expected board views, got none")
    size = _image_size(images[0])
    for index, image in enumerate(images):
        if _image_size(image) != size:
            raise ValueError(
                f"expected board views all of size {size[0]} x {size[1]} px, got "
                f"{_image_size(image)[0]} x {_image_size(image)[1]} px (view {index})"
            )
    left = [find_board_corners(image, board) for image in left_images]
    right = [find_board_corners(image, board) for image in right_images]
    both = [i for i in range(len(left)) if left[i] is not None and right[i] is not None]
    if len(both) < min_views:
        raise ValueError(
            f"too few boards detected: expected the board in both images of at least "
            f"{min_views} views, found it in {len(both)} of {len(left)} views (left "
            f"{sum(c is not None for c in left)}, right {sum(c is not None for c in right)})"
        )
    obj = board.object_points.astype(np.float32)
    criteria = (cv2.TERM_CRITERIA_EPS + cv2.TERM_CRITERIA_COUNT, 100, 1e-12)

    def mono(corners):
        found = [c.astype(np.float32) for c in corners if c is not None]
        rms, K, dist, _, _ = cv2.calibrateCamera(
            [obj] * len(found), found, size, None, None, criteria=criteria
        )
        return rms, K, dist.ravel()[:5]

    rms_left, K_l, d_l = mono(left)
    rms_right, K_r, d_r = mono(right)
    rms_stereo, K_l, d_l, K_r, d_r, R, T, _, _ = cv2.stereoCalibrate(
        [obj] * len(both),
        [left[i].astype(np.float32) for i in both],
        [right[i].astype(np.float32) for i in both],
        K_l, d_l, K_r, d_r, size, flags=cv2.CALIB_FIX_INTRINSIC, criteria=criteria,
    )
    calibration = StereoCalibration(
        image_size=size, K_left=K_l, dist_left=d_l.ravel(), K_right=K_r,
        dist_right=d_r.ravel(), R=R, T=T.ravel(), rms_left=rms_left, rms_right=rms_right,
        rms_stereo=rms_stereo, n_views=len(both),
    )
    if world_left is None and world_right is None:
        return calibration
    return world_pose_from_board(calibration, world_left, world_right, board, world_board_pose)


def world_pose_from_board(
    calibration: StereoCalibration,
    world_left: npt.ArrayLike | None,
    world_right: npt.ArrayLike | None,
    board: Checkerboard,
    world_board_pose: tuple[npt.ArrayLike, npt.ArrayLike] | None = None,
) -> StereoCalibration:
    """The calibration with its world pose found from views of a board lying in the world.

    ``cv2.solvePnP`` gives the board's pose in one camera; the pose of the left camera in the
    world is then refined by least squares on the corners of both views, the stereo pose
    (R, T) held fixed, so that both cameras agree.

    Parameters
    ----------
    calibration : StereoCalibration
        Intrinsics and stereo pose.
    world_left, world_right : array_like, shape (height, width) or None
        The world board seen by each camera (at least one).
    board : Checkerboard
        Geometry of the board.
    world_board_pose : (R, t), optional
        board2world, ``p_world = R p_board + t`` [m]; default the identity.

    Returns
    -------
    StereoCalibration
        With ``world2left_R``, ``world2left_t`` and ``rms_world`` [px] set.
    """
    views = {}
    for camera, image in (("left", world_left), ("right", world_right)):
        if image is None:
            continue
        if _image_size(image) != calibration.image_size:
            raise ValueError(
                f"expected the {camera} world-board view of size {calibration.image_size[0]} x "
                f"{calibration.image_size[1]} px, got {_image_size(image)[0]} x "
                f"{_image_size(image)[1]} px"
            )
        views[camera] = image
    intrinsics = {
        "left": (calibration.K_left, calibration.dist_left),
        "right": (calibration.K_right, calibration.dist_right),
    }
    relative = {"left": None, "right": (calibration.R, calibration.T)}
    R_wl, t_wl, rms, _ = world_pose_of_reference(intrinsics, relative, views, board,
                                                 world_board_pose)
    return replace(calibration, world2left_R=R_wl, world2left_t=t_wl, rms_world=rms)


def world_pose_of_reference(
    intrinsics: dict,
    relative: dict,
    views: dict,
    board: Checkerboard,
    world_board_pose: tuple[npt.ArrayLike, npt.ArrayLike] | None = None,
) -> tuple[np.ndarray, np.ndarray, float, list]:
    """World pose of a set of cameras from their views of a board lying in the world.

    ``cv2.solvePnP`` of the board in the first camera that finds it gives a first estimate;
    the pose of the reference camera in the world is then refined by least squares on the
    corners of every view, the cameras' poses relative to the reference held fixed, so that
    all cameras agree.

    Parameters
    ----------
    intrinsics : dict of str to (K (3, 3), dist)
        Per camera, in order.
    relative : dict of str to (R (3, 3), T (3,)) or None
        Per camera, reference to camera: ``p_cam = R p_ref + T`` [m]; None for the reference.
    views : dict of str to array_like, shape (height, width)
        The world board as seen by some of the cameras.
    board : Checkerboard
    world_board_pose : (R, t), optional
        board2world, ``p_world = R p_board + t`` [m]; default the identity.

    Returns
    -------
    R, t : ndarray, shapes (3, 3) and (3,)
        world2ref: ``p_ref = R p_world + t`` [m].
    rms : float
        RMS reprojection error of the fit [px].
    used : list of str
        The cameras in which the board was found.
    """
    found = world_board_corners(views, board)
    R, t, rms = refine_world_pose(intrinsics, relative, found,
                                  world_board_points(board, world_board_pose))
    return R, t, rms, [cam for cam, _ in found]


def world_board_points(board: Checkerboard,
                       world_board_pose: tuple[npt.ArrayLike, npt.ArrayLike] | None = None,
                       ) -> np.ndarray:
    """The world board's inner corners in the world frame, shape (n_corners, 3) [m].

    ``world_board_pose`` is board2world, ``p_world = R p_board + t``; default the identity.
    """
    if world_board_pose is None:
        return board.object_points
    board2world_R = np.asarray(world_board_pose[0], dtype=float).reshape(3, 3)
    board2world_t = np.asarray(world_board_pose[1], dtype=float).reshape(3)
    return board.object_points @ board2world_R.T + board2world_t


def world_board_corners(views: dict, board: Checkerboard) -> list:
    """The world board's corners in each view that shows it: list of (camera, (n, 2) [px]).

    Raises
    ------
    ValueError
        The board found in no view.
    """
    found = []
    for camera, image in views.items():
        if image is None:
            continue
        corners = find_board_corners(image, board)
        if corners is not None:
            found.append((camera, corners))
    if not found:
        raise ValueError("too few boards detected: the world board was found in no view "
                         f"(looked in {', '.join(k for k, v in views.items() if v is not None)})")
    return found


def refine_world_pose(intrinsics: dict, relative: dict, found: list,
                      world_points: np.ndarray) -> tuple[np.ndarray, np.ndarray, float]:
    """world2ref from the world board's corners: solvePnP in the first, then all cameras.

    Parameters are those of `world_pose_of_reference`, with ``found`` the corners
    (`world_board_corners`) and ``world_points`` the board's corners in the world frame
    (`world_board_points`), shape (n_corners, 3) [m]. Returns world2ref (R, t) and the RMS
    reprojection error of the fit [px].
    """
    camera, corners = found[0]
    K, dist = intrinsics[camera]
    ok, rvec, tvec = cv2.solvePnP(world_points, corners, K, dist, flags=cv2.SOLVEPNP_ITERATIVE)
    if not ok:
        raise ValueError(f"the world board's pose could not be found in the {camera} view")
    R_wc, t_wc = cv2.Rodrigues(rvec)[0], tvec.ravel()
    if relative[camera] is not None:  # world2ref = inverse(ref2cam) o world2cam
        R_rc, T_rc = relative[camera]
        R_wc, t_wc = R_rc.T @ R_wc, R_rc.T @ (t_wc - T_rc)

    def residuals(x):
        R_wr = cv2.Rodrigues(x[:3])[0]
        out = []
        for cam, pix in found:
            R_c, t_c = R_wr, x[3:]
            if relative[cam] is not None:
                R_rc, T_rc = relative[cam]
                R_c, t_c = R_rc @ R_wr, R_rc @ x[3:] + T_rc
            Kc, dc = intrinsics[cam]
            projected, _ = cv2.projectPoints(world_points, cv2.Rodrigues(R_c)[0], t_c, Kc, dc)
            out.append((projected.reshape(-1, 2) - pix).ravel())
        return np.concatenate(out)

    x0 = np.concatenate([cv2.Rodrigues(R_wc)[0].ravel(), t_wc])
    fit = least_squares(residuals, x0, x_scale="jac", xtol=1e-14, ftol=1e-14)
    rms = float(np.sqrt(np.mean(fit.fun.reshape(-1, 2) ** 2) * 2))
    return cv2.Rodrigues(fit.x[:3])[0], fit.x[3:], rms


def _gray(image: npt.ArrayLike) -> np.ndarray:
    image = np.asarray(image)
    if image.ndim == 3 and image.shape[2] in (3, 4):
        image = cv2.cvtColor(image[..., :3].astype(np.uint8), cv2.COLOR_BGR2GRAY)
    if image.ndim != 2:
        raise ValueError(f"expected a grey-level image (height, width), got shape {image.shape}")
    if image.dtype != np.uint8:
        image = np.clip(image, 0, 255).astype(np.uint8)
    return image


def _image_size(image: npt.ArrayLike) -> tuple[int, int]:
    shape = np.shape(image)
    if len(shape) not in (2, 3):
        raise ValueError(f"expected an image (height, width), got shape {shape}")
    return int(shape[1]), int(shape[0])


def _sample(gray: np.ndarray, point: np.ndarray, radius: int = 2) -> float:
    x, y = int(round(point[0])), int(round(point[1]))
    h, w = gray.shape
    rows = slice(max(y - radius, 0), min(y + radius + 1, h))
    cols = slice(max(x - radius, 0), min(x + radius + 1, w))
    patch = gray[rows, cols]
    return float(patch.mean()) if patch.size else 0.0
