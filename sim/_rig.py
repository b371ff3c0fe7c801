"""The rig: two or more named cameras, the board that calibrates them, and the rig file (TOML)."""

from __future__ import annotations

import re
import tomllib
from dataclasses import dataclass
from importlib import resources
from pathlib import Path

import numpy as np

from sim._boards import BoardSpec
from sim._camera import Camera, fixation_point, look_at

_PRESET_SUFFIX = "_rig.toml"  # sim/data/NAME_rig.toml is the preset NAME
_NAME = re.compile(r"[A-Za-z0-9_-]+")
_CAMERA_KEYS = {"image_size", "fx", "fy", "cx", "cy", "dist", "position", "look_at",
                "image_down", "R", "t"}
_BOARD_KEYS = {"columns", "rows", "square", "world_origin", "world_x_axis", "world_y_axis"}


@dataclass(frozen=True, eq=False)
class Rig:
    """Two or more named cameras (the truth the renderer uses) and their calibration board.

    Parameters
    ----------
    cameras : sequence of Camera
        The cameras, in the order images and calibrations list them (the first is the
        reference of the calibration).
    names : sequence of str
        One distinct name per camera (file names of the images: ``NAME.png``).
    board : BoardSpec or None
        The checkerboard the rig is calibrated with (None: `BoardSpec()` defaults).
    world_board_origin : array_like, shape (3,), or None
        World position [m] of the first inner corner of the board laid in the world frame;
        None: centred at the cameras' fixation.
    world_board_rotation : array_like, shape (3, 3), or None
        board2world rotation of that board (columns: its x, y and normal axes in the world);
        None: `WORLD_BOARD_ROTATION` (x along world x, y along world -y, lying face up).
    """

    cameras: tuple
    names: tuple
    board: BoardSpec | None = None
    world_board_origin: np.ndarray | None = None
    world_board_rotation: np.ndarray | None = None

    def __post_init__(self) -> None:
        cams, names = tuple(self.cameras), tuple(self.names)
        if len(cams) < 2:
            raise ValueError(f"Rig.cameras: expected two or more cameras, got {len(cams)}")
        for i, cam in enumerate(cams):
            if not isinstance(cam, Camera):
                raise ValueError(f"Rig.cameras[{i}]: expected a Camera, got"
                                 f" {type(cam).__name__}")
        if len(names) != len(cams) or not all(isinstance(n, str) and _NAME.fullmatch(n)
                                              for n in names):
            raise ValueError(f"Rig.names: expected one name per camera ({len(cams)}) of"
                             f" letters, digits, '-' and '_', got {list(names)}")
        if len(set(names)) != len(names) or "world" in names:
            raise ValueError(f"Rig.names: expected distinct names other than 'world', got"
                             f" {list(names)}")
        object.__setattr__(self, "cameras", cams)
        object.__setattr__(self, "names", names)
        if self.board is None:
            object.__setattr__(self, "board", BoardSpec())
        if self.world_board_origin is not None:
            origin = np.array(self.world_board_origin, dtype=float)
            if origin.shape != (3,) or not np.all(np.isfinite(origin)):
                raise ValueError("Rig.world_board_origin: expected 3 finite numbers, got"
                                 f" {self.world_board_origin!r}")
            object.__setattr__(self, "world_board_origin", origin)
        if self.world_board_rotation is not None:
            rot = np.array(self.world_board_rotation, dtype=float)
            if (rot.shape != (3, 3) or not np.allclose(rot @ rot.T, np.eye(3), atol=1e-9)
                    or np.linalg.det(rot) < 0):
                raise ValueError("Rig.world_board_rotation: expected a rotation matrix, got"
                                 f" {self.world_board_rotation!r}")
            object.__setattr__(self, "world_board_rotation", rot)

    def __len__(self) -> int:
        return len(self.cameras)

    def camera(self, name: str) -> Camera:
        """The camera called `name` (ValueError naming the rig's cameras if none is)."""
        if name not in self.names:
            raise ValueError(f"camera {name!r}: expected one of the rig's cameras"
                             f" {list(self.names)}")
        return self.cameras[self.names.index(name)]

    @property
    def left(self) -> Camera:
        """The camera named "left", else the first: the first camera of a stereo pair."""
        return self.camera("left") if "left" in self.names else self.cameras[0]

    @property
    def right(self) -> Camera:
        """The camera named "right", else the second: the second camera of a stereo pair."""
        return self.camera("right") if "right" in self.names else self.cameras[1]

    @property
    def baseline(self) -> float:
        """Distance between the optical centres of `left` and `right` [m]."""
        return float(np.linalg.norm(self.right.center - self.left.center))

    @property
    def vergence(self) -> float:
        """Angle between the optical axes of `left` and `right` [rad]."""
        return float(np.arccos(np.clip(self.left.R[2] @ self.right.R[2], -1, 1)))

    @property
    def fixation(self) -> np.ndarray:
        """Point nearest to every optical axis, shape (3,) [m] (see `fixation_point`)."""
        return fixation_point(self.cameras)

    def camera_set(self):
        """The rig's true cameras as a `rodload.vision.CameraSet` (names and order kept).

        What a perfect calibration would give: for tests, and for a rig that cannot be
        calibrated from boards.
        """
        from rodload.vision import CameraModel, CameraSet

        return CameraSet(tuple(CameraModel(name, cam.image_size, cam.K, cam.dist, cam.R, cam.t)
                               for name, cam in zip(self.names, self.cameras, strict=True)))


class StereoRig(Rig):
    """A two-camera `Rig` with cameras named "left" and "right".

    Parameters
    ----------
    left, right : Camera
    board : BoardSpec or None
    world_board_origin : array_like, shape (3,), or None
    world_board_rotation : array_like, shape (3, 3), or None
        As for `Rig`.
    """

    def __init__(self, left: Camera, right: Camera, board: BoardSpec | None = None,
                 world_board_origin=None, world_board_rotation=None) -> None:
        super().__init__((left, right), ("left", "right"), board, world_board_origin,
                         world_board_rotation)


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


def _board_from_dict(table, where: str):
    """(BoardSpec, world origin or None, world rotation or None) from a `[board]` table."""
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
    origin = _vector(table, "world_origin", where, (3,)) if "world_origin" in table else None
    rotation = None
    if "world_x_axis" in table or "world_y_axis" in table:
        x = _vector(table, "world_x_axis", where, (3,))
        y = _vector(table, "world_y_axis", where, (3,))
        if abs(np.linalg.norm(x) - 1) > 1e-6 or abs(np.linalg.norm(y) - 1) > 1e-6 \
                or abs(x @ y) > 1e-6:
            raise ValueError(f"{where}: keys 'world_x_axis', 'world_y_axis': expected two"
                             f" orthogonal unit vectors, got {x.tolist()} and {y.tolist()}")
        rotation = np.column_stack([x, y, np.cross(x, y)])
    return board, origin, rotation


def rig_from_dict(values: dict, source: str = "rig") -> Rig:
    """Build a `Rig` from the tables of a rig file.

    The cameras are ``[[camera]]`` tables, each with a ``name`` and the keys of
    `camera_from_dict`, in order; the two-camera form with tables ``[left]`` and ``[right]``
    reads as cameras "left" and "right". An optional ``[board]`` table gives the board.

    Raises
    ------
    ValueError
        On a missing, unknown or bad key; the message names it.
    """
    if not isinstance(values, dict):
        raise ValueError(f"{source}: expected tables, got {values!r}")
    if "camera" in values:
        unknown = sorted(set(values) - {"camera", "board"})
        if unknown:
            raise ValueError(f"{source}: unknown table(s) {unknown}; expected [[camera]]"
                             " tables and [board]")
        tables = values["camera"]
        if not isinstance(tables, list) or len(tables) < 2:
            raise ValueError(f"{source}: expected two or more [[camera]] tables, got"
                             f" {len(tables) if isinstance(tables, list) else tables!r}")
        names, cameras = [], []
        for i, table in enumerate(tables):
            where = f"{source}: camera[{i}]"
            if not isinstance(table, dict):
                raise ValueError(f"{where}: expected a table, got {table!r}")
            name = table.get("name")
            if not isinstance(name, str) or not _NAME.fullmatch(name) or name == "world":
                raise ValueError(f"{where}: key 'name': expected a name of letters, digits,"
                                 f" '-' and '_' (not 'world'), got {name!r}")
            if name in names:
                raise ValueError(f"{where}: key 'name': expected a name not used by another"
                                 f" camera, got {name!r}")
            names.append(name)
            cameras.append(camera_from_dict({k: v for k, v in table.items() if k != "name"},
                                            f"{source}: {name}"))
    else:
        unknown = sorted(set(values) - {"left", "right", "board"})
        if unknown:
            raise ValueError(f"{source}: unknown table(s) {unknown}; expected [[camera]]"
                             " tables (or 'left' and 'right') and 'board'")
        for name in ("left", "right"):
            if name not in values:
                raise ValueError(f"{source}: missing table '{name}' (or expected [[camera]]"
                                 " tables)")
        names = ["left", "right"]
        cameras = [camera_from_dict(values[n], f"{source}: {n}") for n in names]
    board = origin = rotation = None
    if "board" in values:
        board, origin, rotation = _board_from_dict(values["board"], f"{source}: board")
    return Rig(tuple(cameras), tuple(names), board, origin, rotation)


def rig_names() -> list[str]:
    """The names of the rig presets (sim/data/NAME_rig.toml), the paper's first."""
    files = resources.files("sim").joinpath("data")
    names = sorted(p.name[: -len(_PRESET_SUFFIX)] for p in files.iterdir()
                   if p.name.endswith(_PRESET_SUFFIX))
    return sorted(names, key=lambda n: n != "paper")


def preset_rig_text(name: str) -> str:
    """The text of the rig preset `name` (one of `rig_names`)."""
    if name not in rig_names():
        raise ValueError(f"rig {name!r}: unknown rig; expected one of {', '.join(rig_names())}"
                         " or the path of a rig file (TOML)")
    return resources.files("sim").joinpath("data", name + _PRESET_SUFFIX).read_text()


def rig_values(rig: str | Path) -> dict:
    """The tables of a rig preset (by name) or of a rig file (by path), unchecked."""
    text, source = _rig_text(rig)
    try:
        return tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ValueError(f"{source}: not valid TOML ({exc})") from None


def _rig_text(rig: str | Path) -> tuple[str, str]:
    word = str(rig)
    if word in rig_names():
        return preset_rig_text(word), f"{word} rig"
    path = Path(rig)
    if not isinstance(rig, Path) and path.suffix != ".toml" and len(path.parts) == 1 \
            and not path.exists():
        raise ValueError(f"rig {word!r}: unknown rig; expected one of"
                         f" {', '.join(rig_names())} or the path of a rig file (TOML)")
    try:
        return path.read_text(), str(path)
    except OSError as exc:
        raise ValueError(f"{path}: cannot read rig file ({exc.strerror}); expected one of"
                         f" {', '.join(rig_names())} or the path of a rig file") from None


def load_rig(rig: str | Path) -> Rig:
    """A rig preset by name (`rig_names`: paper, biplane, trinocular) or a rig file (TOML).

    Parameters
    ----------
    rig : str or Path
        A preset's name or the path of a rig file (see sim/data/paper_rig.toml).

    Raises
    ------
    ValueError
        An unknown name (the message lists the presets), or a file that cannot be read, is
        not TOML, or has a missing, unknown or bad key.
    """
    text, source = _rig_text(rig)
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


def rig_to_toml(rig: Rig) -> str:
    """The text of a rig file for `rig` (poses written as R, t; `load_rig` reads it back)."""
    lines = ["# rodload rig (see docs/rig.md); poses are world2cam, p_cam = R p + t [m]"]
    for name, cam in zip(rig.names, rig.cameras, strict=True):
        lines += ["", "[[camera]]", f'name = "{name}"',
                  f"image_size = [{cam.width}, {cam.height}]",
                  f"fx = {_fmt(cam.K[0, 0])}", f"fy = {_fmt(cam.K[1, 1])}",
                  f"cx = {_fmt(cam.K[0, 2])}", f"cy = {_fmt(cam.K[1, 2])}",
                  f"dist = {_fmt(cam.dist)}", f"R = {_fmt(cam.R)}", f"t = {_fmt(cam.t)}"]
    b = rig.board
    lines += ["", "[board]", f"columns = {b.columns}", f"rows = {b.rows}",
              f"square = {_fmt(b.square)}"]
    if rig.world_board_origin is not None:
        lines.append(f"world_origin = {_fmt(rig.world_board_origin)}")
    if rig.world_board_rotation is not None:
        lines.append(f"world_x_axis = {_fmt(rig.world_board_rotation[:, 0])}")
        lines.append(f"world_y_axis = {_fmt(rig.world_board_rotation[:, 1])}")
    return "\n".join(lines) + "\n"


def scaled_rig(rig: Rig, resolution: float) -> Rig:
    """The rig with every sensor scaled by `resolution` (image size and intrinsics in pixels).

    fx, fy scale by `resolution`, the principal point as a pixel centre,
    ``(c + 0.5) resolution - 0.5``; the image size is rounded to whole pixels. Poses,
    distortion and the board are unchanged: the same cameras with coarser or finer pixels.
    """
    if not float(resolution) > 0:
        raise ValueError(f"resolution: expected a scale > 0, got {resolution!r}")
    cameras = []
    for cam in rig.cameras:
        K = cam.K.copy()
        K[0, 0] *= resolution
        K[1, 1] *= resolution
        K[0, 2] = (K[0, 2] + 0.5) * resolution - 0.5
        K[1, 2] = (K[1, 2] + 0.5) * resolution - 0.5
        size = (max(1, round(cam.width * resolution)), max(1, round(cam.height * resolution)))
        cameras.append(Camera(size, K, cam.dist, cam.R, cam.t))
    return Rig(tuple(cameras), rig.names, rig.board, rig.world_board_origin,
               rig.world_board_rotation)
