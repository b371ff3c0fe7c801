"""`rodload track`: the tip wrench of every frame of a sequence, one process, warm-started.

The frames come from a folder with one sub-folder per camera of the calibration
(--frames DIR: DIR/CAMERA/*.png, the frames matched by file name across the cameras, taken
in the names' order) or from one video per camera (--video CAMERA=FILE, read by OpenCV, the
frames in step). Each frame's images go to the image fit (`rodload.vision.Tracker`:
`estimate_from_images`, started from the previous frame's fit); a frame that fails (the rod
lost, not seen whole, the fit not converged, a file that does not decode) is written with
its exit status and reason, and the next frame starts cold. One progress line per frame on
standard error.

The series (-o SERIES.csv) has one row per frame: frame (from 0), name (the file name, or
the video's frame number), time [s] (--fps, or --times FILE with one time per frame;
empty without either), fx fy fz [N], mx my mz [N m] (tip wrench in the calibration's world
frame, the moment about the tip), their standard deviations std_fx ... std_mz, reliable
(true/false), exit_status (0 done, 6 flagged, 4 partial, 5 not converged, 2 unreadable),
warm (started from the previous frame's fit), seconds (CPU time of the frame) and reason
(the flags or the failure). A failed frame's wrench is empty. --plot FILE.png draws the six
components with their 95 % intervals over time.

Exit status: 0 every frame done and reliable; 6 some flagged or failed, the series written
(the last line says how many); 2 bad input (nothing written).
"""

from __future__ import annotations

import math
import sys
from pathlib import Path

from rodload_cli._common import CliError, add_vector, check_output_file, say, write_output

IMAGE_SUFFIXES = (".png", ".tif", ".tiff", ".bmp", ".jpg", ".jpeg", ".pgm")
"""File endings of the frames in --frames DIR/CAMERA/ (any case)."""
COMPONENTS = ("fx", "fy", "fz", "mx", "my", "mz")
COLUMNS = ("frame", "name", "time", *COMPONENTS, *(f"std_{c}" for c in COMPONENTS),
           "reliable", "exit_status", "warm", "seconds", "reason")
"""The series file's columns, in order."""


def register(sub) -> None:
    p = sub.add_parser("track", help="the tip wrench of every frame of an image sequence",
                       description=__doc__)
    p.add_argument("--calib", required=True, metavar="CALIB.json", help="calibration file")
    p.add_argument("--rod", required=True, metavar="ROD.toml", help="rod file (SI units)")
    src = p.add_mutually_exclusive_group(required=True)
    src.add_argument("--frames", metavar="DIR",
                     help="folder with one sub-folder of frames per camera (DIR/CAMERA/*.png; "
                          "default none: --video)")
    src.add_argument("--video", action="append", metavar="CAMERA=FILE",
                     help="video file of one camera (repeat, one per camera of the "
                          "calibration; default none: --frames)")
    when = p.add_mutually_exclusive_group()
    when.add_argument("--fps", type=float, default=None, metavar="HZ",
                      help="frame rate: frame k at time k / HZ [s] (default: --times, else "
                           "no times)")
    when.add_argument("--times", default=None, metavar="TIMES.txt",
                      help="one time per frame [s], one a line (default: --fps, else no "
                           "times)")
    p.add_argument("-o", "--output", required=True, metavar="SERIES.csv",
                   help="the series to write, one row per frame")
    p.add_argument("--plot", default=None, metavar="FILE.png",
                   help="draw the six components with their 95 %% intervals over time "
                        "(default: no figure)")
    add_vector(p, "--gravity", None, "gravity in the calibration's world frame [m/s^2] "
               "(default 0 0 -9.81)")
    add_vector(p, "--clamp-position", None, "clamp position in the calibration's world frame "
               "[m] (default: the origin, when the calibration is in the clamp's frame)")
    add_vector(p, "--clamp-direction", None, "rod's tangent at the clamp (with "
               "--clamp-position; default +x)")
    p.add_argument("--fix-clamp", action="store_true",
                   help="hold the clamp at the given pose (default: fitted, the given pose a "
                        "prior)")
    p.set_defaults(func=run)


def frame_names(directory: str | Path, cameras: list[str]) -> list[str]:
    """The frames' file names, one list for every camera's sub-folder of `directory`.

    Raises
    ------
    CliError
        A camera's folder missing, a folder without frames, or names that differ between
        the folders (the message names the first few and where).
    """
    root = Path(directory)
    if not root.is_dir():
        raise CliError(f"--frames: expected a folder of camera folders, got {root} "
                       f"({'a file' if root.exists() else 'missing'})")
    names = {}
    for cam in cameras:
        folder = root / cam
        if not folder.is_dir():
            found = sorted(d.name for d in root.iterdir() if d.is_dir())
            raise CliError(f"--frames: expected a folder {folder} for camera {cam!r} of the "
                           f"calibration (cameras {', '.join(cameras)}), got none; folders "
                           f"there: {', '.join(found) or 'none'}")
        names[cam] = sorted(f.name for f in folder.iterdir()
                            if f.is_file() and f.suffix.lower() in IMAGE_SUFFIXES)
        if not names[cam]:
            raise CliError(f"--frames: expected image files ({', '.join(IMAGE_SUFFIXES)}) in "
                           f"{folder}, got none")
    first = cameras[0]
    for cam in cameras[1:]:
        if names[cam] != names[first]:
            only_a = sorted(set(names[first]) - set(names[cam]))
            only_b = sorted(set(names[cam]) - set(names[first]))

            def some(items):
                return ", ".join(items[:3]) + (f" and {len(items) - 3} more"
                                               if len(items) > 3 else "")

            parts = ([f"{some(only_a)} only in {root / first}"] if only_a else []) + (
                [f"{some(only_b)} only in {root / cam}"] if only_b else [])
            raise CliError(f"--frames: expected the same file names in every camera's folder "
                           f"(frames are matched by name), got {'; '.join(parts)}")
    return names[first]


def read_times(path: str | Path) -> list[float]:
    """The times file: one time [s] per line; blank lines and '#' comments skipped."""
    path = Path(path)
    if not path.is_file():
        raise CliError(f"--times: {path} does not exist")
    times = []
    for number, line in enumerate(path.read_text().splitlines(), 1):
        text = line.split("#", 1)[0].strip().rstrip(",")
        if not text:
            continue
        try:
            value = float(text)
        except ValueError:
            raise CliError(f"--times: {path} line {number}: expected a time [s], got "
                           f"{text!r}") from None
        if not math.isfinite(value):
            raise CliError(f"--times: {path} line {number}: expected a finite time, got "
                           f"{text!r}")
        times.append(value)
    return times


def _videos(specs: list[str], cameras: list[str]) -> list:
    """One opened `cv2.VideoCapture` per camera, in the calibration's order."""
    import cv2

    given = {}
    for spec in specs:
        cam, sep, file = spec.partition("=")
        if not sep or not cam or not file:
            raise CliError(f"--video: expected CAMERA=FILE, got {spec!r}")
        if cam not in cameras:
            raise CliError(f"--video: expected a camera of the calibration "
                           f"({', '.join(cameras)}), got {cam!r}")
        if cam in given:
            raise CliError(f"--video: camera {cam!r} given twice")
        given[cam] = Path(file)
    missing = [c for c in cameras if c not in given]
    if missing:
        raise CliError(f"--video: expected one per camera of the calibration, got none for "
                       f"{', '.join(missing)}")
    captures = []
    for cam in cameras:
        if not given[cam].is_file():
            raise CliError(f"--video: {given[cam]} (camera {cam!r}) does not exist")
        cap = cv2.VideoCapture(str(given[cam]))
        if not cap.isOpened():
            raise CliError(f"--video: {given[cam]} (camera {cam!r}) is not a video OpenCV can "
                           f"read")
        captures.append(cap)
    return captures


def _video_frames(captures):
    """(name, images or None, reason) per frame, the videos in step, to the shortest's end."""
    import cv2

    k = 0
    while True:
        images = []
        for cap in captures:
            ok, image = cap.read()
            if not ok:
                return
            if image.ndim == 3:
                image = cv2.cvtColor(image, cv2.COLOR_BGR2GRAY)
            images.append(image)
        yield str(k), images, ""
        k += 1


def _folder_frames(root: Path, cameras: list[str], names: list[str]):
    """(name, images or None, reason) per frame of --frames DIR."""
    import cv2

    for name in names:
        images, reason = [], ""
        for cam in cameras:
            image = cv2.imread(str(root / cam / name), cv2.IMREAD_GRAYSCALE)
            if image is None:
                reason = f"{root / cam / name}: not an image file OpenCV can read"
                break
            images.append(image)
        yield name, (None if reason else images), reason


def run(args) -> int:
    import rodload
    from rodload import ExitStatus
    from rodload.vision import Tracker
    from rodload_cli.vision import read_calibration

    inputs = [("--calib", args.calib), ("--rod", args.rod), ("--times", args.times)]
    out = check_output_file(args.output, "-o", inputs=inputs)
    plot = None if args.plot is None else check_output_file(args.plot, "--plot",
                                                            inputs=inputs)
    if args.fps is not None and not (math.isfinite(args.fps) and args.fps > 0):
        raise CliError(f"--fps: expected a frame rate > 0 [Hz], got {args.fps:g}")
    cameras = read_calibration(args.calib)
    rod = rodload.load_rod(args.rod)
    position, direction = _clamp(args)
    times = read_times(args.times) if args.times is not None else None
    if args.frames is not None:
        names = frame_names(args.frames, cameras.names)
        if times is not None and len(times) != len(names):
            raise CliError(f"--times: expected one time per frame ({len(names)} frames in "
                           f"{args.frames}), got {len(times)}")
        frames, total = _folder_frames(Path(args.frames), cameras.names, names), len(names)
    else:
        frames, total = _video_frames(_videos(args.video, cameras.names)), None
    g = tuple(args.gravity) if args.gravity is not None else (0.0, 0.0, -9.81)
    tracker = Tracker(cameras, rod, g, clamp_position=position, clamp_direction=direction,
                      options={"fix_clamp": args.fix_clamp})
    rows = []
    for k, (name, images, reason) in enumerate(frames):
        if times is not None and k >= len(times):
            raise CliError(f"--times: expected one time per frame, got {len(times)} for more "
                           f"frames (the videos go on past frame {len(times) - 1})")
        t = times[k] if times is not None else (k / args.fps if args.fps else math.nan)
        result = tracker.update(images) if images is not None else tracker.fail(reason)
        frame = tracker.frames[-1]
        rows.append(_row(frame, name, t))
        state = ("reliable" if frame.status == ExitStatus.DONE else
                 "flagged" if result else f"failed ({int(frame.status)})")
        of = f"/{total}" if total else ""
        when = "" if math.isnan(t) else f", t = {t:.4g} s"
        say("track", f"frame {k + 1}{of} ({name}{when}): {state}, "
                     f"{'warm' if frame.warm else 'cold'}, {frame.seconds:.2f} s cpu"
            + ("" if frame.status == ExitStatus.DONE else f": {frame.reason}"))
    if not rows:
        raise CliError("frames: expected at least one, got none (the videos are empty)")
    if times is not None and len(times) != len(rows):
        raise CliError(f"--times: expected one time per frame ({len(rows)} frames), got "
                       f"{len(times)}")
    write_output(out, series_csv(rows), "-o")
    say("track", f"wrote {out}: {len(rows)} frames")
    if plot is not None:
        write_output(plot, plot_series(rows), "--plot")
        say("track", f"wrote {plot}")
    counts = tracker.counts
    n = len(rows)
    if counts["reliable"] == n:
        print(f"{n} frames, every one done and reliable")
        status = ExitStatus.DONE
    else:
        print(f"{n} frames: {counts['reliable']} reliable, {counts['flagged']} flagged "
              f"unreliable, {counts['failed']} failed (the series says why)")
        status = ExitStatus.UNRELIABLE
    sys.stdout.flush()
    return int(status)


def _clamp(args):
    """The clamp pose: the options, else the clamp frame of the calibration."""
    from rodload_cli.estimate_images import _clamp as clamp_of_estimate

    return clamp_of_estimate(args, args.calib)


def _row(frame, name: str, t: float) -> dict:
    """One row of the series (`COLUMNS`) from a `TrackedFrame`."""
    result = frame.result
    row = {"frame": frame.index, "name": name, "time": t, "reliable": bool(
        result and result.reliable), "exit_status": int(frame.status), "warm": frame.warm,
        "seconds": frame.seconds, "reason": frame.reason}
    for k, c in enumerate(COMPONENTS):
        row[c] = float(result.wrench[k]) if result else math.nan
        row[f"std_{c}"] = float(result.std[k]) if result else math.nan
    return row


def series_csv(rows: list[dict]) -> str:
    """The series file's text: a header of `COLUMNS`, one row per frame (NaN as empty)."""
    import csv
    import io

    def cell(v):
        if isinstance(v, bool):
            return "true" if v else "false"
        if isinstance(v, float):
            return "" if math.isnan(v) else repr(v)
        return v

    buf = io.StringIO()
    writer = csv.writer(buf, lineterminator="\n")
    writer.writerow(COLUMNS)
    for row in rows:
        writer.writerow([cell(row[c]) for c in COLUMNS])
    return buf.getvalue()


def plot_series(rows: list[dict]) -> bytes:
    """PNG of the six components over time (frame number without times), 95 % bands."""
    import io

    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np

    t = np.array([r["time"] for r in rows], dtype=float)
    label = "time [s]"
    if np.all(np.isnan(t)):
        t, label = np.array([r["frame"] for r in rows], dtype=float), "frame"
    fig, axes = plt.subplots(2, 3, figsize=(11, 5.5), sharex=True, layout="constrained")
    for k, (ax, c) in enumerate(zip(axes.ravel(), COMPONENTS, strict=True)):
        v = np.array([r[c] for r in rows], dtype=float)
        s = np.array([r[f"std_{c}"] for r in rows], dtype=float)
        ax.fill_between(t, v - 1.96 * s, v + 1.96 * s, alpha=0.3, lw=0, label="95 %")
        ax.plot(t, v, ".-", ms=3, lw=1, label="estimate")
        bad = np.array([r["exit_status"] != 0 for r in rows])
        if np.any(bad & ~np.isnan(v)):
            ax.plot(t[bad], v[bad], "x", color="C3", label="flagged")
        ax.set_title(f"{c} [{'N' if k < 3 else 'N m'}]")
        if k >= 3:
            ax.set_xlabel(label)
    axes[0, 0].legend(fontsize=8)
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=110)
    plt.close(fig)
    return buf.getvalue()


def bench(quick: bool) -> list[dict]:
    """`rodload track` on a rendered sequence of the paper rig: frames per second.

    A 3D tip wrench on the paper's simulated rod (the README's) ramped by a tenth over the
    sequence (30 frames, 5 with `quick`), Kirchhoff shapes rendered as 2560 x 1920 pairs and
    written as PNG files (DIR/CAMERA/frame_NNN.png), the true cameras as the calibration.
    Two figures, CPU time of this process (one core), the first (cold) frame included, the
    best of three rounds (one with `quick`): the whole command in this process (PNG
    decoding, the centreline samples, the warm-started image fit, the series written), and
    the tracker alone on the decoded images.
    """
    import contextlib
    import io
    import tempfile
    import time

    import cv2
    import numpy as np

    import rodload
    import sim
    from rodload.vision import CameraSet, Tracker, save_calibration
    from rodload_cli.main import main

    cv2.setNumThreads(1)
    rod_file = Path(__file__).parents[1] / "scenarios" / "rods" / "paper_sim.toml"
    rod = rodload.load_rod(rod_file)
    rig = sim.load_rig("paper")
    cams = rig.camera_set()
    n_frames, rounds = (5, 1) if quick else (30, 3)
    force, moment = np.array([0.0, -0.5, -1.0]), np.array([0.02, 0.0, 0.01])
    with tempfile.TemporaryDirectory() as tmp:
        root = Path(tmp)
        save_calibration(root / "calib.json", CameraSet(cams.cameras, {"world": "clamp"}))
        decoded = []
        for k in range(n_frames):
            scale = 1.0 + 0.1 * k / n_frames
            eq = sim.solve_rod(rod, force=scale * force, moment=scale * moment,
                               gravity=(0, 0, -9.81), solver="kirchhoff")
            dense = eq.sample(2001).positions
            images = sim.render_views(rig, dense, sim.radius_along(rod, dense), seed=k)
            for name, image in zip(rig.names, images, strict=True):
                (root / "frames" / name).mkdir(parents=True, exist_ok=True)
                cv2.imwrite(str(root / "frames" / name / f"frame_{k:03d}.png"), image)
            decoded.append(images)
        argv = ["track", "--calib", str(root / "calib.json"), "--rod", str(rod_file),
                "--frames", str(root / "frames"), "--fps", "30", "-o", str(root / "s.csv")]
        Tracker(cams, rod).update(decoded[0])  # warm-up (imports, first calls)
        whole = alone = math.inf
        for _ in range(rounds):
            t0 = time.process_time()
            with contextlib.redirect_stderr(io.StringIO()), \
                    contextlib.redirect_stdout(io.StringIO()):
                status = main(argv)
            whole = min(whole, time.process_time() - t0)
            if status not in (0, 6):
                raise RuntimeError(f"bench: rodload track exited {status}")
            tracker = Tracker(cams, rod)
            t0 = time.process_time()
            for images in decoded:
                tracker.update(images)
            alone = min(alone, time.process_time() - t0)
    return [
        {"name": f"track, {n_frames} frames of 2560x1920 pairs, PNG decoding included",
         "value": n_frames / whole, "unit": "fps", "goal": ">= 10 fps"},
        {"name": f"track, {n_frames} frames, without the decoding (the tracker alone)",
         "value": n_frames / alone, "unit": "fps", "goal": ">= 15 fps"},
    ]
