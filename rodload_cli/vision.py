"""`rodload calibrate` and `rodload reconstruct`: the stereo pipeline on image files.

`calibrate DIR -o CALIB.json` reads the board views that `rodload render-calibration` writes
(DIR/CAMERA_KK.png: view KK seen by each camera, e.g. left_00.png and right_00.png;
DIR/world_CAMERA.png: the board lying at its known place in the world; the board geometry
DIR/board.json, whose "cameras" list gives the cameras' order; --columns/--rows/--square
override or replace board.json) and writes the calibration file (version 2: every camera's
intrinsics, world pose and RMS reprojection error). `reconstruct --calib CALIB.json --left L.png
--right R.png -o POINTS.csv` (or `--image` per camera) writes the rod's centreline as a points
file (docs/conventions.md: s, x, y, z, std [m], clamp to tip, world frame) that `rodload
estimate` reads.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

from rodload_cli._common import (
    CliError,
    add_vector,
    check_output_file,
    positive_int,
    say,
    write_output,
)

CALIBRATE_DESCRIPTION = """Calibrate two or more cameras from checkerboard views; write CALIB.json.

Reads the board views that `rodload render-calibration` writes (DIR/CAMERA_KK.png: view KK
seen by each camera; DIR/world_CAMERA.png: the board at its known place in the world; the
board geometry DIR/board.json, whose "cameras" list gives the cameras' order;
--columns/--rows/--square override or replace board.json) and writes the calibration file
(version 2, docs/vision.md) with every camera's RMS reprojection error (the folder of
CALIB.json is created if missing).
"""


def register(sub) -> None:
    p = sub.add_parser("calibrate", help="calibrate two or more cameras from checkerboard views",
                       description=CALIBRATE_DESCRIPTION)
    p.add_argument("directory", metavar="DIR", help="directory of the board views")
    p.add_argument("-o", "--output", required=True, metavar="CALIB.json",
                   help="calibration file to write")
    p.add_argument("--columns", type=positive_int, default=None,
                   help="inner corners along the board's x (default: DIR/board.json)")
    p.add_argument("--rows", type=positive_int, default=None,
                   help="inner corners along the board's y (default: DIR/board.json)")
    p.add_argument("--square", type=float, default=None, metavar="METRES",
                   help="side of a square [m] (default: DIR/board.json)")
    p.add_argument("--min-views", type=positive_int, default=3, metavar="N",
                   help="fewest views with the board found per camera and per pair of"
                        " cameras")
    p.set_defaults(func=run_calibrate)

    q = sub.add_parser("reconstruct", help="the rod's 3D centreline from two or more views",
                       description=RECONSTRUCT_DESCRIPTION)
    q.add_argument("--calib", required=True, metavar="CALIB.json", help="calibration file")
    q.add_argument("--left", default=None, metavar="L.png",
                   help="image of the first camera (default none: --left and --right, or "
                        "--image per camera)")
    q.add_argument("--right", default=None, metavar="R.png",
                   help="image of the second camera (default none: with --left)")
    q.add_argument("--image", action="append", default=None, metavar="PATH",
                   help="image of the next camera, in the calibration's order (repeat; "
                        "default none: --left and --right)")
    q.add_argument("--method", choices=("curve", "epipolar"), default="curve",
                   help="curve: one curve fitted to every view (default); epipolar: the "
                   "paper's rectified matching (two cameras)")
    q.add_argument("--points", type=positive_int, default=50, metavar="N",
                   help="number of points, equally spaced in arc length (default 50)")
    q.add_argument("--rod", default=None, metavar="ROD.toml",
                   help="rod file: the curve gets its length (default none: the length is "
                        "fitted)")
    add_vector(q, "--clamp-position", None, "clamp position in the calibration's world frame "
               "[m] (default: the origin when the calibration is in the clamp's frame, else "
               "the rod's end, found in the images, nearer the world origin)")
    add_vector(q, "--clamp-direction", None, "rod direction at the clamp, world frame "
               "(with --clamp-position; default: +x in the clamp's frame, else found in the "
               "images)")
    q.add_argument("--allow-partial", action="store_true",
                   help="write an incomplete shape (marked complete: false) instead of exit 4")
    q.add_argument("-o", "--output", required=True, metavar="POINTS.csv",
                   help="points file to write (docs/conventions.md): s, x, y, z, std")
    q.set_defaults(func=run_reconstruct)


def read_image(path: str | Path):
    """A grey-level image file as a (height, width) uint8 array; CliError if unreadable."""
    import cv2

    path = Path(path)
    if not path.is_file():
        raise CliError(f"missing image: {path} does not exist")
    image = cv2.imread(str(path), cv2.IMREAD_GRAYSCALE)
    if image is None:
        raise CliError(f"unreadable image: {path} is not an image file OpenCV can read")
    return image


def _board(args, directory: Path):
    from rodload.vision import Checkerboard

    info = {}
    board_file = directory / "board.json"
    if board_file.is_file():
        try:
            info = json.loads(board_file.read_bytes().decode("utf-8-sig"))
        except UnicodeDecodeError:
            raise CliError(f"{board_file}: expected JSON text, got binary data") from None
        except json.JSONDecodeError as exc:
            raise CliError(f"{board_file}: expected JSON, got {exc}") from None
        if not isinstance(info, dict):
            raise CliError(f"{board_file}: expected a JSON object with columns, rows, square, "
                           f"got {type(info).__name__}")
    geometry = {}
    for key in ("columns", "rows", "square"):
        value = getattr(args, key)
        source = f"--{key}"
        if value is None:
            value, source = info.get(key), f"{board_file}: {key!r}"
        if value is None:
            raise CliError(f"board geometry: expected --{key} or {key!r} in {board_file}, "
                           "got neither")
        whole = key != "square"
        ok = (isinstance(value, int) if whole else isinstance(value, int | float)) \
            and not isinstance(value, bool) and value > 0
        if not ok:
            what = "a whole number >= 1 (inner corners)" if whole else "a side > 0 [m]"
            raise CliError(f"board geometry: {source}: expected {what}, got {value!r}")
        geometry[key] = value
    board = Checkerboard(int(geometry["columns"]), int(geometry["rows"]),
                         float(geometry["square"]))
    pose = None
    if "world_origin" in info:
        import numpy as np

        x = np.asarray(info.get("world_x_axis", (1.0, 0.0, 0.0)), dtype=float)
        y = np.asarray(info.get("world_y_axis", (0.0, 1.0, 0.0)), dtype=float)
        pose = (np.column_stack([x, y, np.cross(x, y)]),
                np.asarray(info["world_origin"], dtype=float))
    return board, pose


_EXPECTED_VIEWS = ("expected DIR/CAMERA_KK.png (view KK of the board seen by each camera, e.g."
                   " left_00.png and right_00.png), DIR/world_CAMERA.png (the board lying in"
                   " the world) and DIR/board.json (or --columns, --rows, --square)")


def _board_views(directory: Path, info, board_check=lambda: None):
    """Camera names (in order) and, per camera, its board views (None where missing).

    `board_check` runs once the views are found and before any image is read, so that a
    folder without views says what it lacks and a bad board value is reported before the
    images.
    """
    import re

    pattern = re.compile(r"(?P<camera>[A-Za-z0-9-]+(?:_[A-Za-z0-9-]+)*?)_(?P<view>\d+)\.png")
    found: dict[str, dict[str, Path]] = {}
    for path in sorted(directory.glob("*_*.png")):
        match = pattern.fullmatch(path.name)
        if match and match["camera"] != "world":
            found.setdefault(match["camera"], {})[match["view"]] = path
    if not found:
        raise CliError(f"board views in {directory}: {_EXPECTED_VIEWS}; found no CAMERA_KK.png")
    listed = info.get("cameras") if isinstance(info, dict) else None
    if listed is not None:
        if (not isinstance(listed, list) or len(listed) < 2
                or not all(isinstance(n, str) for n in listed)):
            raise CliError(f"{directory / 'board.json'}: \"cameras\": expected a list of two or "
                           f"more camera names, got {listed!r}")
        missing = [n for n in listed if n not in found]
        if missing:
            raise CliError(f"board views in {directory}: expected {missing[0]}_KK.png for every"
                           f" camera board.json lists ({', '.join(listed)}); found none of"
                           f" {', '.join(missing)}")
        names = list(listed)
    else:
        names = sorted(found, key=lambda n: ({"left": 0, "right": 1}.get(n, 2), n))
    if len(names) < 2:
        raise CliError(f"board views in {directory}: expected the views of two or more cameras,"
                       f" found only {names[0]}_KK.png")
    board_check()
    keys = sorted({k for n in names for k in found[n]}, key=int)
    views = {n: [read_image(found[n][k]) if k in found[n] else None for k in keys]
             for n in names}
    return names, keys, views


def run_calibrate(args) -> int:
    from rodload.vision import calibrate_cameras

    directory = Path(args.directory)
    if not directory.is_dir():
        raise CliError(f"board views: {directory} is not a directory; {_EXPECTED_VIEWS}")
    output = check_output_file(args.output, "-o")
    info = {}
    board_file = directory / "board.json"
    if board_file.is_file():
        try:
            info = json.loads(board_file.read_text())
        except (json.JSONDecodeError, UnicodeDecodeError) as exc:
            raise CliError(f"{board_file}: expected JSON, got {exc}") from None
    board_pose = []
    names, keys, views = _board_views(directory, info,
                                      lambda: board_pose.extend(_board(args, directory)))
    board, pose = board_pose
    world = {}
    for name in names:
        path = directory / f"world_{name}.png"
        world[name] = read_image(path) if path.exists() else None
    say("calibrate", f"calibrating {len(names)} cameras from {len(keys)} board views ...")
    cameras = calibrate_cameras(views, board, world, world_board_pose=pose,
                                min_views=args.min_views)
    cameras.notes["board"] = {"columns": board.columns, "rows": board.rows,
                              "square": board.square}
    if cameras.notes.get("rms_world") is not None:  # the world board set the frame: the
        cameras.notes["world"] = "clamp"  # clamp's frame of docs/conventions.md
    write_output(output, json.dumps(cameras.to_dict(), indent=1) + "\n")
    per_camera = ", ".join(f"{c.name} {c.rms:.4f} px ({cameras.notes['n_views'][c.name]} of "
                           f"{len(keys)} views)" for c in cameras)
    pairs = ", ".join(f"{a}-{b} {p['rms']:.4f} px ({p['views']} views)"
                      for p in cameras.notes["pairs"] for a, b in [p["cameras"]])
    if cameras.notes["rms_world"] is None:
        world_note = f"no world board: world = the {names[0]} camera's frame"
    else:
        seen = ", ".join(cameras.notes["world_cameras"])
        world_note = (f"world pose from the world board in {seen} (RMS "
                      f"{cameras.notes['rms_world']:.4f} px)")
    say("calibrate", f"calibrated {len(names)} cameras: RMS reprojection {per_camera}; pairs "
                     f"{pairs}; {world_note}; covariance of the "
                     f"{len(cameras.calibration_names())} calibration parameters; wrote "
                     f"{output}")
    return 0


RECONSTRUCT_DESCRIPTION = """\
The rod's centreline from one image per camera (--left/--right, or --image repeated, in the
calibration's camera order). Without --clamp-position the clamp is the origin of the world
frame along +x (docs/conventions.md) when the calibration is in that frame (a two-camera file
whose world pose came from the world board, i.e. with rms_world; a version-2 file with
"world": "clamp"), else the rod's ends are found in the images and the clamp is the end
nearer the world origin. Exit 4 if the reconstruction is incomplete (unless
--allow-partial), 6 if it is complete but unreliable (the file is written with the flag).\
"""


def read_calibration(path: str | Path):
    """A calibration file as a `CameraSet` (version 2 or the two-camera JSON)."""
    from rodload.vision import load_calibration

    path = Path(path)
    if not path.is_file():
        raise CliError(f"calibration: {path} does not exist")
    return load_calibration(path)


def _vector(value, option: str):
    """A 3-vector option's tuple (`add_vector`) as an array, or None when not given."""
    import numpy as np

    return None if value is None else np.array(value, dtype=float)


def clamp_pose(args, cameras):
    """The clamp pose of `reconstruct`: given, the conventions' frame, or None.

    The conventions' frame when the calibration is in it (`in_clamp_frame`); None: the
    reconstruction finds the clamp in the images.
    """
    import numpy as np

    position = _vector(args.clamp_position, "--clamp-position")
    direction = _vector(args.clamp_direction, "--clamp-direction")
    if direction is not None and position is None:
        raise CliError("--clamp-direction: expected with --clamp-position, got it alone")
    if position is None and in_clamp_frame(args.calib):
        return np.zeros(3), np.array([1.0, 0.0, 0.0])
    return position, direction


def in_clamp_frame(path) -> bool:
    """Whether a calibration's world frame is docs/conventions.md's (clamp at the origin).

    A two-camera file whose world pose came from the world board (``rms_world`` given), or
    a version-2 file with ``"world": "clamp"``.
    """
    import math

    data = json.loads(Path(path).read_bytes().decode("utf-8-sig"))
    if "K_left" in data and "cameras" not in data:
        rms = data.get("rms_world")
        return isinstance(rms, int | float) and math.isfinite(rms)
    return data.get("world") == "clamp"


def run_reconstruct(args) -> int:
    from rodload import PartialShapeError, PointsFile, points_to_csv
    from rodload.vision import reconstruct

    if args.points < 4:
        raise CliError(f"--points: expected at least 4, got {args.points}")
    paths = [p for p in (args.left, args.right) if p is not None] + list(args.image or [])
    output = check_output_file(args.output, "-o", inputs=[("--calib", args.calib),
                                                          ("--rod", args.rod),
                                                          *(("image", p) for p in paths)])
    cameras = read_calibration(args.calib)
    if cameras.notes.get("world") == "first camera":
        say("reconstruct", f"{args.calib} has no world pose: the world frame is the first "
                           f"camera's ({cameras.names[0]}); the points are written in it")
    if (args.left is None) != (args.right is None):
        raise CliError("--left/--right: expected both (or --image per camera), got one")
    if len(paths) != len(cameras):
        raise CliError(f"images: expected {len(cameras)} (one per camera of {args.calib}: "
                       f"{', '.join(cameras.names)}), got {len(paths)}")
    images = [read_image(p) for p in paths]
    length = None
    if args.rod is not None:
        from rodload import load_rod

        length = load_rod(args.rod).length
    position, direction = clamp_pose(args, cameras)
    doing = {"curve": f"fitting one curve to the rod in {len(images)} views",
             "epipolar": "matching along epipolar lines and triangulating"}[args.method]
    say("reconstruct", f"{doing} (--method {args.method}) ...")
    rec = reconstruct(images, cameras, args.method, length=length, clamp_position=position,
                      clamp_direction=direction, n_points=args.points)
    where = "; ".join(rec.missing)
    if not rec.complete and not args.allow_partial:
        raise PartialShapeError(f"reconstruction incomplete, nothing written: {where} "
                                "(--allow-partial writes it marked complete: false)")
    source = f"rodload reconstruct --method {args.method}"
    pf = PointsFile(points=rec.points, std=rec.std, covariance=rec.covariance, frame="world",
                    complete=rec.complete,
                    clamp_position=rec.clamp_position, clamp_direction=rec.clamp_direction,
                    length=rec.length, missing=where or None,
                    reliable=rec.reliable, flags="; ".join(rec.flags) or None, source=source)
    write_output(output, points_to_csv(pf))
    rms = ", ".join(f"{k} {v:.3f} px" for k, v in rec.view_rms.items()) or "not measured"
    say("reconstruct", f"wrote {output}: {len(rec.points)} points, length "
                       f"{rec.length * 1e3:.2f} mm, {'complete' if rec.complete else 'INCOMPLETE'}"
                       f", method {args.method}; reprojection RMS {rms}")
    for reason in rec.missing:
        print(f"incomplete: {reason}", file=sys.stderr)
    for flag in rec.flags:
        print(f"unreliable: {flag}", file=sys.stderr)
    from rodload import ExitStatus

    return int(ExitStatus.UNRELIABLE) if not rec.reliable else int(ExitStatus.DONE)


def _bench_epipolar(quick: bool) -> list[dict]:
    """The epipolar method's frames per second from a rendered 2560 x 1920 pair, one core."""
    import time

    import cv2
    import numpy as np

    import sim
    from rodload.vision import Rectifier, StereoCalibration, reconstruct_rod

    cv2.setNumThreads(1)
    rig = sim.load_rig("paper")
    lc, rc = rig.left, rig.right
    R = rc.R @ lc.R.T
    calibration = StereoCalibration(  # the rig's own parameters: same work as a calibrated one
        image_size=lc.image_size, K_left=lc.K, dist_left=lc.dist, K_right=rc.K,
        dist_right=rc.dist, R=R, T=rc.t - R @ lc.t, world2left_R=lc.R, world2left_t=lc.t,
    )
    t0 = time.perf_counter()
    rectifier = Rectifier(calibration)
    t_maps = time.perf_counter() - t0
    length = 0.158
    s = np.linspace(0.0, length, 400)
    angle = -6.0 * (s - 0.5 * s**2 / length)  # a bent cantilever
    mid = 0.5 * (angle[1:] + angle[:-1])
    curve = np.column_stack([
        np.concatenate([[0.0], np.cumsum(np.cos(mid) * np.diff(s))]), np.zeros(len(s)),
        np.concatenate([[0.0], np.cumsum(np.sin(mid) * np.diff(s))]),
    ])
    left, right = sim.render_stereo(rig, curve, 0.5e-3, seed=0)
    reconstruct_rod(left, right, rectifier)  # warm-up
    repeats = 10 if quick else 40
    # CPU time of this (single-threaded) process: the cost on one core, whatever else runs
    t0 = time.process_time()
    for _ in range(repeats):
        reconstruct_rod(left, right, rectifier)
    per_frame = (time.process_time() - t0) / repeats
    return [
        {"name": "epipolar reconstruction from a 2560x1920 pair (one core, CPU time)",
         "value": 1.0 / per_frame,
         "unit": "fps", "goal": ">= 15 (stretch 37)"},
        {"name": "epipolar reconstruction time per pair", "value": per_frame * 1e3, "unit": "ms",
         "goal": "<= 66.7 (stretch 27)"},
        {"name": "rectification maps (once per calibration)", "value": t_maps, "unit": "s",
         "goal": ""},
    ]


def _bent_cantilever(length: float, bend: float, n: int = 400):
    """A planar bent cantilever [m] whose tip angle grows with `bend` (a tip load's shape)."""
    import numpy as np

    s = np.linspace(0.0, length, n)
    angle = -bend * (s - 0.5 * s**2 / length)
    mid = 0.5 * (angle[1:] + angle[:-1])
    return np.column_stack([
        np.concatenate([[0.0], np.cumsum(np.cos(mid) * np.diff(s))]), np.zeros(n),
        np.concatenate([[0.0], np.cumsum(np.sin(mid) * np.diff(s))]),
    ])


def _bench_curve(quick: bool) -> list[dict]:
    """The curve method on the paper's rig: cold frames, and a warm-started sequence."""
    import math
    import time

    import cv2

    import sim
    from rodload.vision import CameraModel, CameraSet, reconstruct_curve

    cv2.setNumThreads(1)
    rig = sim.load_rig("paper")
    cams = CameraSet(tuple(CameraModel(name, c.image_size, c.K, c.dist, c.R, c.t)
                           for name, c in (("left", rig.left), ("right", rig.right))))
    length = 0.158
    pose = {"length": length, "clamp_position": (0.0, 0.0, 0.0),
            "clamp_direction": (1.0, 0.0, 0.0)}
    n_frames = 5 if quick else 30
    # a slowly ramping tip load: the bend grows by a tenth over the sequence
    frames = [sim.render_stereo(rig, _bent_cantilever(length, 6.0 * (1 + 0.1 * k / n_frames)),
                                0.5e-3, seed=k) for k in range(n_frames)]
    first = reconstruct_curve(frames[0], cams, **pose)  # warm-up (imports, first calls)
    # the best of three rounds, as `rodload bench`'s other per-core figures: on a shared
    # machine a round's CPU time also grows with the other processes' use of the caches
    repeats = 3 if quick else 10
    cold = warm = math.inf
    for _ in range(3):
        t0 = time.process_time()
        for _ in range(repeats):
            reconstruct_curve(frames[0], cams, **pose)
        cold = min(cold, (time.process_time() - t0) / repeats)
        rec = first
        t0 = time.process_time()
        for images in frames:
            rec = reconstruct_curve(images, cams, initial=rec, **pose)
        warm = min(warm, (time.process_time() - t0) / n_frames)
    return [
        {"name": "curve reconstruction, 2560x1920 pair, cold (one core, CPU time)",
         "value": 1.0 / cold, "unit": "fps", "goal": ">= 10"},
        {"name": f"curve reconstruction, warm-started, {n_frames} frames of a ramping load",
         "value": 1.0 / warm, "unit": "fps", "goal": ">= 15"},
    ]


def bench(quick: bool) -> list[dict]:
    """Reconstruction frames per second from rendered 2560 x 1920 pairs, one core."""
    return _bench_curve(quick) + _bench_epipolar(quick)
