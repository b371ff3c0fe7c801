"""`rodload calibrate` and `rodload reconstruct`: the stereo pipeline on image files.

`calibrate DIR -o CALIB.json` reads the board views that `rodload render-calibration` writes
(DIR/left_KK.png, DIR/right_KK.png, DIR/world_left.png, DIR/world_right.png and the board
geometry DIR/board.json; --columns/--rows/--square override or replace board.json) and writes
the calibration with its RMS reprojection errors. `reconstruct --calib CALIB.json --left L.png
--right R.png -o POINTS.csv` writes the rod's centreline (columns s, x, y, z [m], clamp to tip,
world frame) that `rodload estimate` reads.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

from rodload_cli._common import CliError, check_output_file, positive_int, say, write_output

CALIBRATE_DESCRIPTION = """Calibrate the stereo rig from checkerboard views; write CALIB.json.

Reads the board views that `rodload render-calibration` writes (DIR/left_KK.png,
DIR/right_KK.png, DIR/world_left.png, DIR/world_right.png and the board geometry
DIR/board.json; --columns/--rows/--square override or replace board.json) and writes the
calibration with its RMS reprojection errors (the folder of CALIB.json is created if
missing).
"""


def register(sub) -> None:
    p = sub.add_parser("calibrate", help="calibrate the stereo rig from checkerboard views",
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
                   help="fewest views with the board found in both images")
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


def run_calibrate(args) -> int:
    from rodload.vision import calibrate_stereo

    directory = Path(args.directory)
    if not directory.is_dir():
        raise CliError(f"board views: {directory} is not a directory")
    output = check_output_file(args.output, "-o")
    lefts = sorted(directory.glob("left_*.png"))
    if not lefts:
        raise CliError(f"board views: expected {directory}/left_KK.png and right_KK.png "
                       "(as `rodload render-calibration` writes them), found none")
    board, pose = _board(args, directory)
    pairs = []
    for left in lefts:
        right = left.with_name("right_" + left.name[len("left_"):])
        if not right.is_file():
            raise CliError(f"missing image: {right} (the partner of {left.name})")
        pairs.append((read_image(left), read_image(right)))
    world = {}
    for side in ("left", "right"):
        path = directory / f"world_{side}.png"
        world[side] = read_image(path) if path.exists() else None
    say("calibrate", f"calibrating from {len(pairs)} view pairs ...")
    calibration = calibrate_stereo(
        [p[0] for p in pairs], [p[1] for p in pairs], board, world["left"], world["right"],
        world_board_pose=pose, min_views=args.min_views,
    )
    data = calibration.to_dict()
    data["board"] = {"columns": board.columns, "rows": board.rows, "square": board.square}
    write_output(output, json.dumps(data, indent=2) + "\n")
    world_note = ("world pose from the world board (RMS "
                  f"{calibration.rms_world:.4f} px)" if world["left"] is not None
                  or world["right"] is not None else "no world board: world = left camera")
    print(f"calibrated from {calibration.n_views} of {len(pairs)} views: RMS reprojection "
          f"left {calibration.rms_left:.4f} px, right {calibration.rms_right:.4f} px, stereo "
          f"{calibration.rms_stereo:.4f} px; baseline {calibration.baseline * 1e3:.3f} mm; "
          f"{world_note}", file=sys.stderr)
    say("calibrate", f"wrote {output}")
    return 0


def read_calibration(path: str | Path):
    from rodload.vision import StereoCalibration

    path = Path(path)
    if not path.is_file():
        raise CliError(f"calibration: {path} does not exist")
    try:
        data = json.loads(path.read_text())
    except json.JSONDecodeError as exc:
        raise CliError(f"calibration {path}: expected JSON, got {exc}") from None
    return StereoCalibration.from_dict(data)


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
