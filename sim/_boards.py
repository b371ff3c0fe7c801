"""Calibration targets: a planar checkerboard rendered exactly by each camera of the rig."""

from __future__ import annotations

import itertools
from dataclasses import dataclass, field

import numpy as np
import numpy.typing as npt

from sim._camera import Camera, fixation_point


@dataclass(frozen=True)
class BoardSpec:
    """A planar checkerboard.

    Parameters
    ----------
    columns, rows : int
        Inner corners along the board's x and y axes (OpenCV's ``patternSize`` is
        ``(columns, rows)``).
    square : float
        Side of a square [m].

    Notes
    -----
    Board frame: the first inner corner at the origin, inner corner (i, j) at
    ``(i square, j square, 0)``; the square touching the origin at negative x and y is black;
    a white margin of one square surrounds the pattern.
    """

    columns: int = 11
    rows: int = 8
    square: float = 0.02

    def __post_init__(self) -> None:
        for name in ("columns", "rows"):
            v = getattr(self, name)
            if not isinstance(v, int | np.integer) or isinstance(v, bool) or v < 2:
                raise ValueError(f"BoardSpec.{name}: expected a whole number >= 2, got {v!r}")
        if not float(self.square) > 0:
            raise ValueError(f"BoardSpec.square: expected a side > 0 [m], got {self.square!r}")

    @property
    def pattern_size(self) -> tuple[int, int]:
        """OpenCV's ``patternSize``: (columns, rows)."""
        return (int(self.columns), int(self.rows))

    def object_points(self) -> np.ndarray:
        """Inner corners in the board frame, row by row, shape (columns * rows, 3) [m]."""
        j, i = np.mgrid[0:self.rows, 0:self.columns]
        return np.stack([i.ravel(), j.ravel(), np.zeros(i.size)], axis=1) * self.square

    def outline(self) -> np.ndarray:
        """The board's outer corners (white margin included), board frame, shape (4, 3) [m]."""
        sq = self.square
        x0, x1 = -2 * sq, (self.columns + 1) * sq
        y0, y1 = -2 * sq, (self.rows + 1) * sq
        return np.array([[x0, y0, 0], [x1, y0, 0], [x1, y1, 0], [x0, y1, 0]])


@dataclass(frozen=True, eq=False)
class CalibrationViews:
    """Rendered board views of a rig.

    Attributes
    ----------
    names : tuple of str
        The rig's cameras, in order.
    views : dict of str to list of np.ndarray, shape (height, width), uint8, or None
        Per camera, view k of the board (the same board pose for every camera); None where
        that camera does not see the whole board (only on rigs calibrated pair by pair,
        `calibration_plan`).
    world : dict of str to np.ndarray or None
        Per camera, the board at its known place in the world (None: out of that view).
    board : BoardSpec
    poses : list of (R (3, 3), t (3,))
        Truth: board2world of each view, ``p_world = R p_board + t`` [m] (not for calibration).
    world_pose : (R (3, 3), t (3,))
        board2world of the world board: R its axes in the world (the rig's
        `world_board_rotation`, by default `WORLD_BOARD_ROTATION`), t its first inner
        corner [m].
    """

    names: tuple
    views: dict
    world: dict
    board: BoardSpec
    poses: list = field(default_factory=list)
    world_pose: tuple = ()

    def _named(self, which: int) -> str:
        preferred = ("left", "right")[which]
        return preferred if preferred in self.names else self.names[which]

    @property
    def left(self) -> list:
        """The views of the camera "left" (else the first)."""
        return self.views[self._named(0)]

    @property
    def right(self) -> list:
        """The views of the camera "right" (else the second)."""
        return self.views[self._named(1)]

    @property
    def world_left(self):
        """The world board seen by the camera "left" (else the first)."""
        return self.world[self._named(0)]

    @property
    def world_right(self):
        """The world board seen by the camera "right" (else the second)."""
        return self.world[self._named(1)]

    def board_dict(self) -> dict:
        """What a lab knows: the board, where the world board lies, the cameras (board.json)."""
        n_views = len(self.views[self.names[0]])
        return {
            "columns": int(self.board.columns),
            "rows": int(self.board.rows),
            "square": float(self.board.square),
            "pattern_size": list(self.board.pattern_size),
            "world_origin": [float(v) for v in self.world_pose[1]],
            "world_x_axis": [float(v) for v in self.world_pose[0][:, 0]],
            "world_y_axis": [float(v) for v in self.world_pose[0][:, 1]],
            "cameras": list(self.names),
            "views": n_views,
            "note": "inner corner (i, j) of the world board is at world_origin"
                    " + i square world_x_axis + j square world_y_axis [m];"
                    " views are CAMERA_KK.png (one per camera of 'cameras' and view KK),"
                    " the world board world_CAMERA.png",
        }


# The world board lies printed side up, seen from above: its x axis along world x, its y axis
# along world -y, its normal (z) along world -z, away from the cameras as in every view, so that
# cv2.findChessboardCorners returns the corners in the order of `BoardSpec.object_points`.
WORLD_BOARD_ROTATION = np.diag([1.0, -1.0, -1.0])

_RAY_CACHE: dict = {}


def _normalized_map(camera: Camera) -> np.ndarray:
    """Undistorted normalised coordinates of every pixel centre, (height, width, 2), cached."""
    key = camera.key()
    if key not in _RAY_CACHE:
        w, h = camera.image_size
        out = np.empty((h, w, 2), dtype=np.float32)  # float32: 1e-4 px, enough for boards
        step = max(1, 500_000 // w)
        for y0 in range(0, h, step):
            yy, xx = np.mgrid[y0:min(y0 + step, h), 0:w]
            pix = np.stack([xx.ravel(), yy.ravel()], axis=1).astype(float)
            out[y0:y0 + step] = camera.normalized_from_pixels(pix, iterations=0).reshape(-1, w, 2)
        if len(_RAY_CACHE) >= 4:
            _RAY_CACHE.pop(next(iter(_RAY_CACHE)))
        _RAY_CACHE[key] = out
    return _RAY_CACHE[key]


def board_corners_world(board: BoardSpec, pose) -> np.ndarray:
    """Inner corners of a board at `pose` (board2world R, t), world frame, (n, 3) [m]."""
    R, t = pose
    return board.object_points() @ np.asarray(R).T + np.asarray(t)


def render_board_radiance(camera: Camera, board: BoardSpec, pose, options=None) -> np.ndarray:
    """Noise-free, unblurred image of the board (float32, fractions of full scale).

    Each pixel's ray meets the board plane exactly; pixels on a square's edge are
    supersampled (s x s subsamples, s = max(options.supersampling, 8), through the local
    affine map from pixel to board coordinates, the map being smooth), the others take the
    value at their centre.

    Parameters
    ----------
    camera : Camera
    board : BoardSpec
    pose : (R (3, 3), t (3,))
        board2world, ``p_world = R p_board + t`` [m].
    options : RenderOptions or None
        Background, supersampling and `ambient` (white squares have albedo `rod_albedo`).
    """
    return _board_radiance(camera, board, pose, options)[0]


def _board_radiance(camera: Camera, board: BoardSpec, pose, options=None):
    """`render_board_radiance` and the box (x0, y0, x1, y1) it drew in (None: none)."""
    from sim._render import RenderOptions, _background

    options = options or RenderOptions()
    R, t = np.asarray(pose[0], dtype=float), np.asarray(pose[1], dtype=float)
    img = _background(camera, options)
    w, h = camera.image_size
    # bounding box of the board in the image (outline sampled densely for the distortion)
    outline = board.outline()
    edge = np.concatenate([outline[k] + np.linspace(0, 1, 50)[:, None]
                           * (outline[(k + 1) % 4] - outline[k]) for k in range(4)])
    uv = camera.project(edge @ R.T + t)
    if not np.all(np.isfinite(uv)):
        raise ValueError("board pose: expected the board in front of the camera")
    x0, y0 = np.clip(np.floor(uv.min(axis=0)).astype(int) - 2, 0, [w - 1, h - 1])
    x1, y1 = np.clip(np.ceil(uv.max(axis=0)).astype(int) + 2, 0, [w - 1, h - 1])
    if x1 <= x0 or y1 <= y0:
        return img, None
    norm = _normalized_map(camera)[y0:y1 + 1, x0:x1 + 1]
    x, y = norm[..., 0], norm[..., 1]
    # the ray (x, y, 1) of the camera frame in board coordinates: d_b = (Rc Rb)^T (x, y, 1)
    M = (camera.R @ R).astype(np.float32)
    o_b = (camera.center - t) @ R  # the optical centre in board coordinates
    db = [M[0, k] * x + M[1, k] * y + M[2, k] for k in range(3)]
    with np.errstate(divide="ignore", invalid="ignore"):
        lam = np.float32(-o_b[2]) / db[2]  # the ray meets the plane z_b = 0
    u = np.float32(o_b[0]) + lam * db[0]
    v = np.float32(o_b[1]) + lam * db[1]
    cos = np.abs(db[2]) / np.sqrt(x * x + y * y + 1)
    front = np.isfinite(lam) & (lam > 0)
    # local affine map pixel -> board coordinates (central differences)
    du_dy, du_dx = np.gradient(u)
    dv_dy, dv_dx = np.gradient(v)
    sq = board.square
    half_u = 0.5 * (np.abs(du_dx) + np.abs(du_dy)) * 1.05
    half_v = 0.5 * (np.abs(dv_dx) + np.abs(dv_dy)) * 1.05
    fu = np.abs(u / sq - np.rint(u / sq)) * sq
    fv = np.abs(v / sq - np.rint(v / sq)) * sq
    # a pixel whose footprint lies wholly off the board's printed area (beyond `value`'s
    # `inside`) is background in every subsample: not supersampled
    reach = ((u + half_u >= -2 * sq) & (u - half_u <= (board.columns + 1) * sq)
             & (v + half_v >= -2 * sq) & (v - half_v <= (board.rows + 1) * sq))
    on_edge = front & reach & ((fu <= half_u) | (fv <= half_v))
    bg = img[y0:y1 + 1, x0:x1 + 1]
    white = options.rod_albedo
    black = 0.06 * options.rod_albedo

    def value(uu, vv, cc, background):
        iu, iv = np.floor(uu / sq), np.floor(vv / sq)
        inside = ((uu >= -2 * sq) & (uu <= (board.columns + 1) * sq)
                  & (vv >= -2 * sq) & (vv <= (board.rows + 1) * sq))
        pattern = (iu >= -1) & (iu <= board.columns - 1) & (iv >= -1) & (iv <= board.rows - 1)
        dark = pattern & ((iu + iv) % 2 == 0)
        albedo = np.where(dark, black, white)
        shade = albedo * (options.ambient + (1 - options.ambient) * cc)
        return np.where(inside, shade, background)

    out = np.where(front, value(u, v, cos, bg), bg)
    s = max(options.supersampling, 8)
    if np.any(on_edge):
        off = (np.arange(s) + 0.5) / s - 0.5
        ox, oy = (a.ravel() for a in np.meshgrid(off, off))
        e = on_edge
        uu = _subsamples(u[e], du_dx[e], du_dy[e], ox, oy)
        vv = _subsamples(v[e], dv_dx[e], dv_dy[e], ox, oy)
        shade = options.ambient + (1 - options.ambient) * cos[e][:, None]
        out[e] = _edge_values(uu, vv, board, shade, black, white, bg[e][:, None]).mean(axis=1)
    img[y0:y1 + 1, x0:x1 + 1] = out
    return img, (int(x0), int(y0), int(x1), int(y1))


def _subsamples(c: np.ndarray, d_dx: np.ndarray, d_dy: np.ndarray, ox: np.ndarray,
                oy: np.ndarray) -> np.ndarray:
    """The board coordinate c + d_dx ox + d_dy oy at each pixel's subsamples, shape (n, s * s).

    `c`, `d_dx`, `d_dy` (n,) per pixel, `ox`, `oy` (s * s,) the subsample offsets [px]; the
    sums in that order, in two buffers (the arrays are millions of numbers at full
    resolution).
    """
    out = np.multiply(d_dx[:, None], ox)
    out += c[:, None]
    tmp = np.multiply(d_dy[:, None], oy)
    out += tmp
    return out


def _edge_values(uu: np.ndarray, vv: np.ndarray, board: BoardSpec, shade: np.ndarray,
                 black: float, white: float, background: np.ndarray) -> np.ndarray:
    """The board's radiance at the subsamples (board coordinates uu, vv [m], shape (n, k)).

    The same numbers as `_board_radiance`'s `value` (the printed squares, their albedo times
    the pixel's `shade` (n, 1), `background` (n, 1) off the printed area), computed in
    place in a few buffers.
    """
    sq = board.square
    iu = np.divide(uu, sq)
    np.floor(iu, out=iu)
    iv = np.divide(vv, sq)
    np.floor(iv, out=iv)
    inside = uu >= -2 * sq
    inside &= uu <= (board.columns + 1) * sq
    inside &= vv >= -2 * sq
    inside &= vv <= (board.rows + 1) * sq
    dark = iu >= -1
    dark &= iu <= board.columns - 1
    dark &= iv >= -1
    dark &= iv <= board.rows - 1
    iu += iv
    np.remainder(iu, 2, out=iu)
    dark &= iu == 0
    albedo = np.where(dark, black, white)
    albedo *= shade
    return np.where(inside, albedo, background)


def _board_image(camera: Camera, board: BoardSpec, pose, options, rng) -> np.ndarray:
    """The 8-bit view: radiance, then blur (around the board only), noise, quantisation."""
    from sim._render import finish_image

    img, box = _board_radiance(camera, board, pose, options)
    roi = None
    if box is not None and options.background_gradient == (0.0, 0.0) \
            and not options.background_texture:
        x0, y0, x1, y1 = box  # nothing drawn outside it
        rows, cols = np.nonzero(img[y0:y1 + 1, x0:x1 + 1] != np.float32(options.background))
        if len(rows):
            roi = (x0 + int(cols.min()), y0 + int(rows.min()), x0 + int(cols.max()),
                   y0 + int(rows.max()))
    return finish_image(img, options, rng, roi=roi)


def _rotation(rotvec: npt.ArrayLike) -> np.ndarray:
    import cv2

    return cv2.Rodrigues(np.asarray(rotvec, dtype=float).reshape(3, 1))[0]


def _fits(cameras, board: BoardSpec, pose, margin: float) -> bool:
    """Whether every camera sees the printed face of the whole board, `margin` px inside."""
    R, t = pose
    outline = board.outline() @ R.T + t
    for cam in cameras:
        uv = cam.project(outline)
        w, h = cam.image_size
        if not (np.all(np.isfinite(uv)) and np.all(uv >= margin)
                and np.all(uv <= [w - 1 - margin, h - 1 - margin])):
            return False
        view = cam.center - outline.mean(axis=0)
        # the printed face (its normal R[:, 2] points away from the camera), seen no more
        # than ~72 degrees off its normal
        if view @ R[:, 2] / np.linalg.norm(view) > -0.3:
            return False
    return True


class _NoPose(ValueError):
    """No board pose fits the cameras asked for."""


def _poses_facing(cameras, board: BoardSpec, n_views: int, rng, max_tilt: float) -> list:
    """`n_views` board poses that every one of `cameras` sees whole (`_NoPose` if none)."""
    c = fixation_point(cameras)
    base = cameras[0].R.T  # columns: the first camera's axes in the world
    zm = sum(cam.R[2] for cam in cameras)
    if np.linalg.norm(zm) < 0.3 * len(cameras):  # no common viewing direction
        raise _NoPose("no pose found for view 0 (the cameras look from opposite sides)")
    zm /= np.linalg.norm(zm)
    xm = base[:, 0] - (base[:, 0] @ zm) * zm
    xm /= np.linalg.norm(xm)
    ym = np.cross(zm, xm)
    frame = np.stack([xm, ym, zm], axis=1)
    dist = np.linalg.norm(c - sum(cam.center for cam in cameras) / len(cameras))
    centre_b = np.array([(board.columns - 1) / 2, (board.rows - 1) / 2, 0]) * board.square
    poses = []
    for k in range(n_views):
        gx, gy = (k % 4) / 3 - 0.5, ((k // 4) % 4) / 3 - 0.5
        for _ in range(2000):
            phase = 2 * np.pi * k / n_views
            tilt = max_tilt * rng.uniform(0.5, 1.0)
            axis = np.array([np.cos(phase), np.sin(phase), 0.0])
            spin = rng.uniform(-np.radians(10), np.radians(10))
            Rb = frame @ _rotation(axis * tilt) @ _rotation([0, 0, spin])
            offset = (gx * 0.5 * dist * xm + gy * 0.35 * dist * ym
                      + rng.uniform(-0.2, 0.2) * dist * zm
                      + rng.normal(0, 0.03 * dist, 3))
            p = c + offset
            pose = (Rb, p - Rb @ centre_b)
            if _fits(cameras, board, pose, margin=30):
                poses.append(pose)
                break
            gx, gy = 0.95 * gx, 0.95 * gy  # shrink towards the centre and retry
        else:
            raise _NoPose(f"no pose found for view {k}")
    return poses


def calibration_plan(rig, board: BoardSpec, n_views: int, seed: int = 0,
                     max_tilt: float = np.radians(30)) -> list:
    """Board poses and the cameras that see each: boards every camera sees, else per pair.

    First, `n_views` poses facing the mean viewing direction of all the cameras, each seen
    whole by every camera (see `calibration_poses`). If no such pose exists (cameras too far
    apart to share a view of the board), `n_views` poses per pair of cameras that can share
    one, facing that pair's mean viewing direction, each kept for every camera that sees it
    whole; the pairs must link every camera to the others (calibration chains the poses
    through them).

    Returns
    -------
    list of ((R (3, 3), t (3,)), tuple of int)
        board2world of each pose and the indices of the cameras that see it.

    Raises
    ------
    ValueError
        No pose for a two-camera rig, or pairs that leave a camera without a shared board
        (such a rig cannot be calibrated from boards; its true cameras are
        ``rig.camera_set()``).
    """
    if not isinstance(n_views, int) or n_views < 1:
        raise ValueError(f"n_views: expected a whole number >= 1, got {n_views!r}")
    cams = rig.cameras
    everyone = tuple(range(len(cams)))
    try:
        poses = _poses_facing(cams, board, n_views, np.random.default_rng(seed), max_tilt)
        return [(pose, everyone) for pose in poses]
    except _NoPose as exc:
        if len(cams) == 2:
            raise ValueError(f"board {board}: {exc} that every camera ({', '.join(rig.names)})"
                             " sees whole; expected a board smaller than the field of view the"
                             " cameras share") from None
    plan, linked = [], []
    for g, (i, j) in enumerate(itertools.combinations(everyone, 2)):
        try:
            poses = _poses_facing([cams[i], cams[j]], board, n_views,
                                  np.random.default_rng([seed, g]), max_tilt)
        except _NoPose:
            continue
        linked.append((i, j))
        for pose in poses:
            plan.append((pose, tuple(k for k in everyone
                                     if _fits([cams[k]], board, pose, margin=30))))
    # every camera must be joined to the first through pairs that share boards
    reached, grew = {0}, True
    while grew:
        grew = False
        for i, j in linked:
            if (i in reached) != (j in reached):
                reached |= {i, j}
                grew = True
    if len(reached) < len(cams):
        alone = [rig.names[k] for k in everyone if k not in reached]
        pairs = ", ".join(f"{rig.names[i]}-{rig.names[j]}" for i, j in linked) or "none"
        raise ValueError(f"board {board}: no pose that every camera sees whole, and the pairs"
                         f" that share one ({pairs}) leave {', '.join(alone)} without a board"
                         f" shared with {rig.names[0]}: this rig cannot be calibrated from"
                         " boards (its true cameras: rig.camera_set())")
    return plan


def calibration_poses(rig, board: BoardSpec, n_views: int, seed: int = 0,
                      max_tilt: float = np.radians(30)) -> list:
    """Board poses spread over the field of view the cameras share, tilted up to `max_tilt`.

    Poses are board2world (R, t). The board faces the cameras' mean viewing direction (for
    two cameras 90 degrees apart, the bisector: each sees it about 45 degrees off its normal)
    with its x axis near the first camera's x, its centre on a jittered grid across the view
    at 0.8 to 1.2 times the working distance, tilted about a direction that turns from view to
    view; a pose is kept only if the whole board is 30 px inside every image and no camera
    sees it more than about 72 degrees off its normal. Rigs whose cameras share no view get
    poses per pair (`calibration_plan`).
    """
    return [pose for pose, _ in calibration_plan(rig, board, n_views, seed, max_tilt)]


def render_calibration_views(rig, board: BoardSpec | None = None, n_views: int = 16,
                             seed: int = 0, options=None,
                             world_origin: npt.ArrayLike | None = None) -> CalibrationViews:
    """Board views for calibrating the rig, and the board lying at a known place in the world.

    Parameters
    ----------
    rig : Rig
    board : BoardSpec or None
        None: the rig's board.
    n_views : int
        Number of board poses, each seen by every camera (on a rig whose cameras share no
        view: per pair of cameras, `calibration_plan`).
    seed : int
        Seed of the poses and of the sensor noise (images drawn view by view, camera by
        camera in the rig's order, then the world board's).
    options : RenderOptions or None
        Blur, noise, supersampling, background as for the rod.
    world_origin : array_like, shape (3,), or None
        World position of the world board's first inner corner [m]; None: the rig's
        `world_board_origin`, or the board centred at the cameras' fixation point. Its axes
        are the rig's `world_board_rotation` (default `WORLD_BOARD_ROTATION`).

    Returns
    -------
    CalibrationViews

    Raises
    ------
    ValueError
        No board pose fits every camera, or the world board is in no camera's view.
    """
    from sim._render import RenderOptions

    options = options or RenderOptions()
    board = board or rig.board
    rng = np.random.default_rng(seed)
    plan = calibration_plan(rig, board, n_views, seed)
    poses = [pose for pose, _ in plan]
    views = {name: [] for name in rig.names}
    for pose, seen in plan:
        for k, (name, cam) in enumerate(zip(rig.names, rig.cameras, strict=True)):
            views[name].append(_board_image(cam, board, pose, options, rng) if k in seen
                               else None)
    rotation = (WORLD_BOARD_ROTATION if rig.world_board_rotation is None
                else rig.world_board_rotation)
    if world_origin is None:
        world_origin = rig.world_board_origin
    if world_origin is None:
        centre_b = np.array([(board.columns - 1) / 2, (board.rows - 1) / 2, 0]) * board.square
        world_origin = np.round(rig.fixation - rotation @ centre_b, 3)
    world_pose = (rotation, np.asarray(world_origin, dtype=float))
    world = {}
    for name, cam in zip(rig.names, rig.cameras, strict=True):
        world[name] = (_board_image(cam, board, world_pose, options, rng)
                       if _fits([cam], board, world_pose, margin=5) else None)
    if all(image is None for image in world.values()):
        raise ValueError(f"world board at {np.asarray(world_origin).tolist()}: expected it in"
                         f" view of a camera ({', '.join(rig.names)}), it is in none")
    return CalibrationViews(tuple(rig.names), views, world, board, poses, world_pose)
