"""`rodload calibrate` and `rodload reconstruct`: the stereo pipeline on image files.

`calibrate DIR -o CALIB.json` reads the board views that `rodload render-calibration` writes
(DIR/CAMERA_KK.png: view KK seen by each camera, e.g. left_00.png and right_00.png;
DIR/world_CAMERA.png: the board lying at its known place in the world; the board geometry
DIR/board.json, whose "cameras" list gives the cameras' order; --columns/--rows/--square
override or replace board.json) and writes the calibration file (version 2: every camera's
intrinsics, world pose and RMS reprojection error). `reconstruct --calib CALIB.json --left L.png
--right R.png -o POINTS.csv` writes the rod's centreline (columns s, x, y, z [m], clamp to tip,
world frame) that `rodload estimate` reads.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

from rodload_cli._common import CliError, check_output_file, positive_int, say, write_output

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

    q = sub.add_parser("reconstruct", help="the rod's 3D centreline from a stereo pair")
    q.add_argument("--calib", required=True, metavar="CALIB.json", help="calibration file")
    q.add_argument("--left", required=True, metavar="L.png", help="left image")
    q.add_argument("--right", required=True, metavar="R.png", help="right image")
    q.add_argument("--points", type=positive_int, default=50, metavar="N",
                   help="number of points, equally spaced in arc length (default 50)")
    q.add_argument("--rod", default=None, metavar="ROD.toml",
                   help="rod file: its length lets the reconstruction tell a rod cut short")
    q.add_argument("-o", "--output", required=True, metavar="POINTS.csv",
                   help="CSV to write: columns s, x, y, z [m], clamp to tip")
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
                     f"{pairs}; {world_note}; wrote {output}")
    return 0


def read_calibration(path: str | Path):
    """The first two cameras of a calibration file (version 2 or two-camera JSON)."""
    from rodload.vision import load_calibration

    path = Path(path)
    if not path.is_file():
        raise CliError(f"calibration: {path} does not exist")
    return load_calibration(path).stereo_pair(0, 1)


def run_reconstruct(args) -> int:
    import numpy as np

    from rodload.vision import reconstruct_rod

    if args.points < 4:
        raise CliError(f"--points: expected at least 4, got {args.points}")
    calibration = read_calibration(args.calib)
    left, right = read_image(args.left), read_image(args.right)
    length = None
    if args.rod is not None:
        from rodload import load_rod

        length = load_rod(args.rod).length
    rec = reconstruct_rod(left, right, calibration, n_points=args.points, length=length)
    table = np.column_stack([rec.s, rec.points])
    np.savetxt(args.output, table, delimiter=",", header="s,x,y,z", comments="", fmt="%.9e")
    dropped = ", ".join(f"{k} {v}" for k, v in rec.dropped.items() if v) or "none"
    print(f"{len(rec.dense_points)} rows triangulated, length {rec.length * 1e3:.2f} mm, "
          f"{'complete' if rec.complete else 'INCOMPLETE'}; "
          f"dropped: {dropped}; gaps bridged: {len(rec.gaps)}", file=sys.stderr)
    for reason in rec.missing:
        print(f"incomplete: {reason}", file=sys.stderr)
    return 0


def bench(quick: bool) -> list[dict]:
    """Reconstruction frames per second from a rendered 2560 x 1920 pair, one core."""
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
        {"name": "reconstruction from a 2560x1920 pair (one core, CPU time)",
         "value": 1.0 / per_frame,
         "unit": "fps", "goal": ">= 15 (stretch 37)"},
        {"name": "reconstruction time per pair", "value": per_frame * 1e3, "unit": "ms",
         "goal": "<= 66.7 (stretch 27)"},
        {"name": "rectification maps (once per calibration)", "value": t_maps, "unit": "s",
         "goal": ""},
    ]
