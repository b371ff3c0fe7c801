"""Calibration of two or more cameras from checkerboard views, and their pose in the world.

Each camera is calibrated on its own (``cv2.calibrateCamera``); each camera's pose relative
to the reference camera (the first) comes from ``cv2.stereoCalibrate`` with the intrinsics
fixed, on the views it shares with a camera already placed (the reference if it shares
enough, else the placed camera nearest the reference in the chain, then the one sharing most
views: a chain for cameras that never see a board together with the reference); the world
pose from a board lying at a known place in the
world, refined on every camera that sees it (`world_pose_of_reference`). For two cameras
this is `calibrate_stereo` step for step, to the last bit. The covariance of every camera's
parameters and the world pose together is propagated through these stages
(`rodload.vision._calibration_covariance`).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence

import cv2
import numpy as np
import numpy.typing as npt

from rodload.vision._calibration import (
    MIN_VIEWS,
    Checkerboard,
    _image_size,
    find_board_corners,
    refine_world_pose,
    world_board_corners,
    world_board_points,
)
from rodload.vision._calibration_covariance import CalibrationRecord, calibration_covariance
from rodload.vision._cameras import CameraModel, CameraSet

_CRITERIA = (cv2.TERM_CRITERIA_EPS + cv2.TERM_CRITERIA_COUNT, 100, 1e-12)


def calibrate_cameras(
    views: Mapping[str, Sequence[npt.ArrayLike | None]],
    board: Checkerboard,
    world_views: Mapping[str, npt.ArrayLike | None] | None = None,
    world_board_pose: tuple[npt.ArrayLike, npt.ArrayLike] | None = None,
    min_views: int = MIN_VIEWS,
    world_offset_std: float | None = None,
) -> CameraSet:
    """Calibrate two or more cameras from views of a checkerboard, and their world pose.

    Parameters
    ----------
    views : mapping of str to sequence of array_like, shape (height, width), or None
        Per camera (by name, in order; the first is the reference), view k of the board
        taken at the same moment by every camera; None where a camera has no image of view k.
    board : Checkerboard
        Geometry of the board.
    world_views : mapping of str to array_like or None, optional
        Per camera, its view of the board lying in the world (None or absent: no view).
        Without any, the world frame is the reference camera's.
    world_board_pose : (R, t), optional
        Pose of the world board, board2world: ``p_world = R p_board + t`` [m]; default the
        identity.
    min_views : int
        Fewest views with the board found for each camera's intrinsics, and for each pair
        whose relative pose is calibrated.
    world_offset_std : float, optional
        The world board's corner offset per camera's view [px], as known from elsewhere, for
        the covariance (`calibration_covariance`); default estimated from the world fit.

    Returns
    -------
    CameraSet
        The cameras (world2cam poses, ``rms`` each camera's calibrateCamera RMS [px]); its
        ``notes`` hold ``reference``, ``n_views`` (boards found per camera), ``pairs``
        (per stereoCalibrate: the two cameras, views shared, RMS [px]), ``rms_world`` [px]
        (None without a world board), ``world_cameras`` (those that found it), ``world``
        (``"first camera"`` without a world board) and ``residual_std`` (per camera, the
        corners' residual std per coordinate [px] that scales the covariance of its board
        views) and ``corner_error_std`` (the other components of the corners' errors that
        `calibration_covariance` estimates: ``"board offset"``, ``"world"``, ``"world
        offset"`` [px]); its ``covariance`` is `calibration_covariance`'s (``errors="view
        offset"``).

    Raises
    ------
    ValueError
        Fewer than two cameras, views of unequal count or size, too few boards detected
        (the message gives the counts per camera or per pair), no world board found.
    """
    if not isinstance(board, Checkerboard):
        raise ValueError(f"expected board a Checkerboard, got {type(board).__name__}")
    names = list(views)
    if len(names) < 2:
        raise ValueError(f"expected views of two or more cameras, got {len(names)}")
    counts = {name: len(views[name]) for name in names}
    if len(set(counts.values())) != 1:
        raise ValueError(f"expected as many views of every camera, got {counts}")
    sizes = {}
    for name in names:
        for index, image in enumerate(views[name]):
            if image is None:
                continue
            size = _image_size(image)
            sizes.setdefault(name, size)
            if size != sizes[name]:
                raise ValueError(
                    f"expected board views of camera {name!r} all of size {sizes[name][0]} x "
                    f"{sizes[name][1]} px, got {size[0]} x {size[1]} px (view {index})")
    corners = {name: [None if image is None else find_board_corners(image, board)
                      for image in views[name]] for name in names}
    _boards_found(corners, min_views)
    world_views = {k: v for k, v in (world_views or {}).items() if v is not None}
    unknown = sorted(set(world_views) - set(names))
    if unknown:
        raise ValueError(f"world-board views of unknown camera(s) {unknown}; expected some of "
                         f"{names}")
    for name, image in world_views.items():
        if name in sizes and _image_size(image) != sizes[name]:
            raise ValueError(
                f"expected the {name} world-board view of size {sizes[name][0]} x "
                f"{sizes[name][1]} px, got {_image_size(image)[0]} x "
                f"{_image_size(image)[1]} px")
    world_corners = (world_board_corners({n: world_views.get(n) for n in names}, board)
                     if world_views else [])
    return calibrate_cameras_from_corners(corners, sizes, board, world_corners,
                                          world_board_pose, min_views, world_offset_std)


def _boards_found(corners: dict, min_views: int) -> dict:
    """Boards found per camera; ValueError if a camera found fewer than `min_views`."""
    names = list(corners)
    found = {name: sum(c is not None for c in corners[name]) for name in names}
    short = [name for name in names if found[name] < min_views]
    if short:
        raise ValueError(
            f"too few boards detected: expected the board in at least {min_views} views of "
            f"every camera, found it in {', '.join(f'{n} {found[n]}' for n in names)} of "
            f"{len(corners[names[0]])} views (short: {', '.join(short)})")
    return found


def calibrate_cameras_from_corners(
    corners: Mapping[str, Sequence[npt.ArrayLike | None]],
    sizes: Mapping[str, tuple[int, int]],
    board: Checkerboard,
    world_corners: Sequence[tuple[str, npt.ArrayLike]] = (),
    world_board_pose: tuple[npt.ArrayLike, npt.ArrayLike] | None = None,
    min_views: int = MIN_VIEWS,
    world_offset_std: float | None = None,
) -> CameraSet:
    """`calibrate_cameras` on board corners already found.

    Parameters
    ----------
    corners : mapping of str to sequence of (array_like, shape (n_corners, 2)) or None
        Per camera (in order, the reference first), the corners of view k in the board's
        order (`find_board_corners`) [px]; None where not found.
    sizes : mapping of str to (int, int)
        Per camera, (width, height) [px].
    board : Checkerboard
    world_corners : sequence of (str, array_like, shape (n_corners, 2))
        The world board's corners in each camera that found it [px]; empty: the world frame
        is the reference camera's.
    world_board_pose : (R, t), optional
        board2world of the world board [m]; default the identity.
    min_views, world_offset_std
        As `calibrate_cameras`.

    Returns
    -------
    CameraSet
        As `calibrate_cameras`.
    """
    return _calibrate(corners, sizes, board, world_corners, world_board_pose, min_views,
                      world_offset_std)[0]


def _calibrate(corners, sizes, board, world_corners, world_board_pose, min_views,
               world_offset_std=None):
    """`calibrate_cameras_from_corners` and the `CalibrationRecord` of its stages."""
    names = list(corners)
    corners = {name: [None if c is None else np.asarray(c, dtype=float).reshape(-1, 2)
                      for c in corners[name]] for name in names}
    n_views = len(corners[names[0]])
    found = _boards_found(corners, min_views)
    obj = board.object_points.astype(np.float32)
    intrinsics, rms, board_poses = {}, {}, {}
    for name in names:
        seen = [k for k, c in enumerate(corners[name]) if c is not None]
        found_corners = [corners[name][k].astype(np.float32) for k in seen]
        rms[name], K, dist, rvecs, tvecs = cv2.calibrateCamera(
            [obj] * len(found_corners), found_corners, sizes[name], None, None,
            criteria=_CRITERIA)
        intrinsics[name] = (K, dist.ravel()[:5])
        board_poses[name] = {k: np.concatenate([r.ravel(), t.ravel()])
                             for k, r, t in zip(seen, rvecs, tvecs, strict=True)}
    # poses relative to the reference: p_cam = R p_ref + T (None: the reference itself)
    relative = {names[0]: None}
    depth = {names[0]: 0}  # links from the reference
    pairs, pair_poses = [], []
    while len(relative) < len(names):
        best, usable = None, []
        for j in names:
            if j in relative:
                continue
            for i in relative:
                shared = [k for k in range(n_views)
                          if corners[i][k] is not None and corners[j][k] is not None]
                if best is None or len(shared) > len(best[2]):
                    best = (i, j, shared)
                if len(shared) >= min_views:
                    usable.append((i, j, shared))
        if not usable:
            i, j, shared = best
            placed = ", ".join(relative)
            raise ValueError(
                f"too few boards detected: expected camera {j!r} to share the board with a "
                f"calibrated camera ({placed}) in at least {min_views} views, found "
                f"{len(shared)} (with {i!r})")
        # the shortest chain to the reference first, then the most shared views
        i, j, shared = min(usable, key=lambda u: (depth[u[0]], -len(u[2])))
        depth[j] = depth[i] + 1
        (K_i, d_i), (K_j, d_j) = intrinsics[i], intrinsics[j]
        rms_pair, _, _, _, _, R, T, _, _ = cv2.stereoCalibrate(
            [obj] * len(shared),
            [corners[i][k].astype(np.float32) for k in shared],
            [corners[j][k].astype(np.float32) for k in shared],
            K_i, d_i, K_j, d_j, sizes[i], flags=cv2.CALIB_FIX_INTRINSIC, criteria=_CRITERIA)
        T = T.ravel()
        if relative[i] is None:
            relative[j] = (R, T)
        else:
            R_i, T_i = relative[i]
            relative[j] = (R @ R_i, R @ T_i + T)
        pairs.append({"cameras": [i, j], "views": len(shared), "rms": float(rms_pair)})
        pair_poses.append((i, j, shared, R, T))
    world_corners = [(name, np.asarray(c, dtype=float).reshape(-1, 2))
                     for name, c in world_corners]
    world_points = world_board_points(board, world_board_pose)
    if world_corners:
        R_w, t_w, rms_world = refine_world_pose(intrinsics, relative, world_corners,
                                                world_points)
    else:
        R_w, t_w, rms_world = np.eye(3), np.zeros(3), None
    used = [name for name, _ in world_corners]
    cameras = []
    for name in names:
        R_c, t_c = R_w, t_w
        if relative[name] is not None:
            R_rc, T_rc = relative[name]
            R_c, t_c = R_rc @ R_w, R_rc @ t_w + T_rc
        K, dist = intrinsics[name]
        cameras.append(CameraModel(name, sizes[name], K, dist, R_c, t_c, rms[name]))
    record = CalibrationRecord(
        names, board.object_points, corners, intrinsics, board_poses, pair_poses,
        world_corners, world_points,
        np.concatenate([cv2.Rodrigues(R_w)[0].ravel(), t_w]) if world_corners else None)
    covariance, residual_std, error_std = calibration_covariance(
        record, world_offset_std=world_offset_std if world_corners else None)
    notes = {"reference": names[0], "n_views": found, "pairs": pairs,
             "rms_world": rms_world, "world_cameras": used, "residual_std": residual_std}
    if error_std is not None:
        notes["corner_error_std"] = error_std
    if not world_corners:
        notes["world"] = "first camera"
    return CameraSet(tuple(cameras), notes, covariance), record
