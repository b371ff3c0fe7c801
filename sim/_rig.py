"""The stereo rig: two cameras, the board used to calibrate them, and the rig file (TOML)."""

from __future__ import annotations

import tomllib
from dataclasses import dataclass
from importlib import resources
from pathlib import Path

import numpy as np

from sim._boards import BoardSpec
from sim._camera import Camera, look_at

PAPER_RIG_FILE = "paper_rig.toml"
_CAMERA_KEYS = {"image_size", "fx", "fy", "cx", "cy", "dist", "position", "look_at",
                "image_down", "R", "t"}
_BOARD_KEYS = {"columns", "rows", "square", "world_origin"}


@dataclass(frozen=True, eq=False)
class StereoRig:
    """Two calibrated cameras (the truth the renderer uses) and their calibration board.

    Parameters
    ----------
    left, right : Camera
        The cameras; `left` is the one on the negative side of the left camera's x axis.
    board : BoardSpec or None
        The checkerboard the rig is calibrated with (None: `BoardSpec()` defaults).
    world_board_origin : array_like, shape (3,), or None
        World position [m] of the first inner corner of the board laid in the world frame
        (its x axis along world x, its y axis along world -y); None: centred below the
        cameras' fixation.
    """

    left: Camera
    right: Camera
    board: BoardSpec | None = None
    world_board_origin: np.ndarray | None = None

    def __post_init__(self) -> None:
        for name in ("left", "right"):
            if not isinstance(getattr(self, name), Camera):
                raise ValueError(f"StereoRig.{name}: expected a Camera, got"
                                 f" {type(getattr(self, name)).__name__}")
        if self.board is None:
            object.__setattr__(self, "board", BoardSpec())
        if self.world_board_origin is not None:
            origin = np.array(self.world_board_origin, dtype=float)
            if origin.shape != (3,) or not np.all(np.isfinite(origin)):
                raise ValueError("StereoRig.world_board_origin: expected 3 finite numbers, got"
                                 f" {self.world_board_origin!r}")
            object.__setattr__(self, "world_board_origin", origin)

    @property
    def baseline(self) -> float:
        """Distance between the optical centres [m]."""
        return float(np.linalg.norm(self.right.center - self.left.center))

    @property
    def vergence(self) -> float:
        """Angle between the optical axes [rad]."""
        return float(np.arccos(np.clip(self.left.R[2] @ self.right.R[2], -1, 1)))

    @property
    def fixation(self) -> np.ndarray:
        """Point nearest to both optical axes (midpoint of their common normal), (3,) [m]."""
        c1, c2 = self.left.center, self.right.center
        d1, d2 = self.left.R[2], self.right.R[2]
        a = np.array([[d1 @ d1, -d1 @ d2], [d1 @ d2, -d2 @ d2]])
        lam = np.linalg.lstsq(a, [(c2 - c1) @ d1, (c2 - c1) @ d2], rcond=None)[0]
        return 0.5 * (c1 + lam[0] * d1 + c2 + lam[1] * d2)


def _number(table: dict, key: str, source: str, positive: bool = False) -> float:
    value = table.get(key)
    if value is None:
        raise ValueError(f"{source}: missing key '{key}'")
    if isinstance(value, bool) or not isinstance(value, int | float) or not np.isfinite(value):
        raise ValueError(f"{source}: key '{key}': expected a number, got {value!r}")
    if positive and value <= 0:
        raise ValueError(f"{source}: key '{key}': expected a number > 0, got {value!r}")
    return float(value)


def _vector(table: dict, key: str, source: str, shape: tuple[int, ...]) -> np.ndarray:
    value = table.get(key)
    if value is None:
        raise ValueError(f"{source}: missing key '{key}'")
    try:
        arr = np.array(value, dtype=float)
    except (TypeError, ValueError):
        raise ValueError(f"{source}: key '{key}': expected numbers of shape {shape},"
                         f" got {value!r}") from None
    if arr.shape != shape or not np.all(np.isfinite(arr)):
        raise ValueError(f"{source}: key '{key}': expected finite numbers of shape {shape},"
                         f" got {value!r}")
    return arr


def camera_from_dict(table: dict, source: str = "camera") -> Camera:
    """Build a `Camera` from a rig file's camera table (keys as in sim/data/paper_rig.toml).

    Raises
    ------
    ValueError
        On a missing, unknown or bad key; the message names it (``left.fx`` ...).
    """
    if not isinstance(table, dict):
        raise ValueError(f"{source}: expected a table, got {table!r}")
    unknown = sorted(set(table) - _CAMERA_KEYS)
    if unknown:
        raise ValueError(f"{source}: unknown key(s) {unknown}; expected {sorted(_CAMERA_KEYS)}")
    size = table.get("image_size")
    if (not isinstance(size, list) or len(size) != 2
            or not all(isinstance(v, int) and not isinstance(v, bool) and v > 0 for v in size)):
        raise ValueError(f"{source}: key 'image_size': expected [width, height] in whole pixels,"
                         f" got {size!r}")
    K = np.array([[_number(table, "fx", source, True), 0, _number(table, "cx", source)],
                  [0, _number(table, "fy", source, True), _number(table, "cy", source)],
                  [0, 0, 1]])
    dist = _vector(table, "dist", source, (5,))
    has_look = "position" in table or "look_at" in table
    has_rt = "R" in table or "t" in table
    if has_look == has_rt:
        raise ValueError(f"{source}: expected the pose as either 'position' and 'look_at' or"
                         f" 'R' and 't', got keys {sorted(table)}")
    if has_look:
        down = (_vector(table, "image_down", source, (3,)) if "image_down" in table
                else np.array([1.0, 0.0, 0.0]))
        position = _vector(table, "position", source, (3,))
        target = _vector(table, "look_at", source, (3,))
        try:
            R, t = look_at(position, target, down)
        except ValueError as exc:
            raise ValueError(f"{source}: {exc}") from None
    else:
        R, t = _vector(table, "R", source, (3, 3)), _vector(table, "t", source, (3,))
    try:
        return Camera(tuple(size), K, dist, R, t)
    except ValueError as exc:
        raise ValueError(f"{source}: {exc}") from None


def rig_from_dict(values: dict, source: str = "rig") -> StereoRig:
    """Build a `StereoRig` from the tables of a rig file (`left`, `right`, optional `board`).

    Raises
    ------
    ValueError
        On a missing, unknown or bad key; the message names it.
    """
    unknown = sorted(set(values) - {"left", "right", "board"})
    if unknown:
        raise ValueError(f"{source}: unknown table(s) {unknown}; expected 'left', 'right',"
                         " 'board'")
    for name in ("left", "right"):
        if name not in values:
            raise ValueError(f"{source}: missing table '{name}'")
    left = camera_from_dict(values["left"], f"{source}: left")
    right = camera_from_dict(values["right"], f"{source}: right")
    board, origin = None, None
    if "board" in values:
        table = values["board"]
        where = f"{source}: board"
        if not isinstance(table, dict):
            raise ValueError(f"{where}: expected a table, got {table!r}")
        bad = sorted(set(table) - _BOARD_KEYS)
        if bad:
            raise ValueError(f"{where}: unknown key(s) {bad}; expected {sorted(_BOARD_KEYS)}")
        for key in ("columns", "rows"):
            v = table.get(key)
            if not isinstance(v, int) or isinstance(v, bool) or v < 2:
                raise ValueError(f"{where}: key '{key}': expected a whole number >= 2, got {v!r}")
        board = BoardSpec(table["columns"], table["rows"], _number(table, "square", where, True))
        if "world_origin" in table:
            origin = _vector(table, "world_origin", where, (3,))
    return StereoRig(left, right, board, origin)


def load_rig(rig: str | Path) -> StereoRig:
    """The rig preset ``"paper"`` or a rig file (TOML, see sim/data/paper_rig.toml).

    Parameters
    ----------
    rig : str or Path
        The word ``paper`` or a path to a rig file.

    Raises
    ------
    ValueError
        If the file cannot be read, is not TOML, or has a missing, unknown or bad key.
    """
    if str(rig) == "paper":
        text = resources.files("sim").joinpath("data", PAPER_RIG_FILE).read_text()
        source = "paper rig"
    else:
        path = Path(rig)
        try:
            text = path.read_text()
        except OSError as exc:
            raise ValueError(f"{path}: cannot read rig file ({exc.strerror}); expected 'paper'"
                             " or the path of a rig file") from None
        source = str(path)
    try:
        values = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ValueError(f"{source}: not valid TOML ({exc})") from None
    return rig_from_dict(values, source)


def _fmt(value) -> str:
    arr = np.asarray(value, dtype=float)
    if arr.ndim == 0:
        return repr(float(arr))
    return "[" + ", ".join(_fmt(v) for v in arr) + "]"


def rig_to_toml(rig: StereoRig) -> str:
    """The text of a rig file for `rig` (poses written as R, t; `load_rig` reads it back)."""
    lines = ["# rodload stereo rig (see docs/rig.md); poses are world2cam, p_cam = R p + t [m]"]
    for name in ("left", "right"):
        cam = getattr(rig, name)
        lines += ["", f"[{name}]",
                  f"image_size = [{cam.width}, {cam.height}]",
                  f"fx = {_fmt(cam.K[0, 0])}", f"fy = {_fmt(cam.K[1, 1])}",
                  f"cx = {_fmt(cam.K[0, 2])}", f"cy = {_fmt(cam.K[1, 2])}",
                  f"dist = {_fmt(cam.dist)}", f"R = {_fmt(cam.R)}", f"t = {_fmt(cam.t)}"]
    b = rig.board
    lines += ["", "[board]", f"columns = {b.columns}", f"rows = {b.rows}",
              f"square = {_fmt(b.square)}"]
    if rig.world_board_origin is not None:
        lines.append(f"world_origin = {_fmt(rig.world_board_origin)}")
    return "\n".join(lines) + "\n"
