"""`rodload render` and `rodload render-calibration`: images from a virtual camera rig.

`render` draws a shape written by `rodload simulate` (columns s, x, y, z, ...; x, y, z are
used) as one image per camera, DIR/CAMERA.png (DIR/left.png and DIR/right.png for the
paper's rig); `--silhouette` makes them binary (255 on the rod). `render-calibration` writes
the checkerboard views DIR/CAMERA_KK.png (view KK seen by each camera), the world board
DIR/world_CAMERA.png and the board geometry DIR/board.json. RIG is a preset's name (paper,
biplane, trinocular: sim/data/NAME_rig.toml) or the path of a rig file.
"""

from __future__ import annotations

from rodload_cli._common import (
    CliError,
    check_output_directory,
    make_output_directory,
    positive_int,
    say,
)

DEFAULT_BLUR = 0.7  # sim.RenderOptions().blur_sigma [px], here so that --help needs no sim;
# tests/test_cli_render.py checks it is the renderer's

RENDER_DESCRIPTION = """A shape seen by each camera of the virtual rig: DIR/CAMERA.png.

SHAPE.csv is what `rodload simulate` writes (columns s, x, y, z, ...; x, y, z are used); the
rod is drawn with the radius of ROD.toml. RIG is a preset (paper, biplane, trinocular:
sim/data/NAME_rig.toml) or the path of a rig file; the paper's rig writes DIR/left.png and
DIR/right.png. --silhouette makes binary images. DIR is created if missing.
"""

CALIBRATION_DESCRIPTION = """Checkerboard views of the virtual rig for `rodload calibrate`.

Writes DIR/CAMERA_KK.png (board pose KK as each camera sees it), the world board
DIR/world_CAMERA.png and the board geometry DIR/board.json. RIG is a preset (paper, biplane,
trinocular) or the path of a rig file. DIR is created if missing.
"""


def _add_image_options(p) -> None:
    p.add_argument("--rig", required=True, metavar="RIG",
                   help="a rig preset (paper, biplane, trinocular) or the path of a rig file"
                        " (TOML)")
    p.add_argument("-o", "--output", required=True, metavar="DIR", help="output directory")
    p.add_argument("--seed", type=int, default=0, help="seed of the sensor noise")
    p.add_argument("--no-noise", action="store_true", help="no sensor noise (8-bit only)")
    p.add_argument("--blur", type=float, default=None, metavar="SIGMA",
                   help=f"defocus blur, Gaussian sigma [px] (default {DEFAULT_BLUR:g}, the "
                        f"renderer's)")


def register(sub) -> None:
    p = sub.add_parser("render", help="render a shape as seen by each camera (CAMERA.png)",
                       description=RENDER_DESCRIPTION)
    _add_image_options(p)
    p.add_argument("--rod", required=True, metavar="ROD.toml", help="rod file (its radius)")
    p.add_argument("--shape", required=True, metavar="SHAPE.csv",
                   help="shape from `rodload simulate` (columns s, x, y, z, ...)")
    p.add_argument("--clamp", action="store_true", help="draw the clamp as a block")
    p.add_argument("--silhouette", action="store_true",
                   help="binary images: 255 where the rod covers half a pixel or more, else 0"
                        " (no shading, blur or noise)")
    p.set_defaults(func=run_render)
    q = sub.add_parser("render-calibration", help="render checkerboard views for calibration",
                       description=CALIBRATION_DESCRIPTION)
    _add_image_options(q)
    q.add_argument("--views", type=positive_int, default=16, metavar="N",
                   help="board poses, each seen by every camera it can be")
    q.set_defaults(func=run_calibration)


def _options(args, **extra):
    import dataclasses

    import sim

    changes = dict(extra)
    if args.no_noise:
        changes["noise"] = False
    if args.blur is not None:
        if not args.blur >= 0:
            raise CliError(f"--blur: expected a sigma >= 0 [px], got {args.blur}")
        changes["blur_sigma"] = args.blur
    return dataclasses.replace(sim.RenderOptions(), **changes)


def _rig(text: str):
    import sim

    try:
        return sim.load_rig(text)
    except ValueError as exc:
        raise CliError(f"--rig: {exc}") from None


def _output_dir(path: str):
    return make_output_directory(path, "-o")


def _write(path, image) -> int:
    """Write an image file; returns its size [bytes]."""
    import cv2

    if not cv2.imwrite(str(path), image):
        raise CliError(f"cannot write {path}")
    return path.stat().st_size


def amount(n_files: int, n_bytes: int) -> str:
    """How much was written, e.g. "34 files, 65.3 MB" (MB = 10^6 bytes)."""
    size = f"{n_bytes / 1e6:.1f} MB" if n_bytes >= 1e5 else f"{n_bytes / 1e3:.1f} kB"
    return f"{n_files} file{'s' if n_files != 1 else ''}, {size}"


def read_shape(path: str):
    """The x, y, z columns of a shape CSV (header row with names), shape (n, 3) [m]."""
    import numpy as np

    try:
        with open(path) as f:
            header = f.readline().strip().split(",")
    except OSError as exc:
        raise CliError(f"--shape: cannot read {path} ({exc.strerror})") from None
    names = [h.strip() for h in header]
    missing = [c for c in ("x", "y", "z") if c not in names]
    if missing:
        raise CliError(f"--shape: {path}: expected columns x, y, z in the header, got {names}")
    try:
        table = np.loadtxt(path, delimiter=",", skiprows=1, ndmin=2)
    except ValueError as exc:
        raise CliError(f"--shape: {path}: expected numbers in every row ({exc})") from None
    if table.shape[0] < 2 or table.shape[1] != len(names):
        raise CliError(f"--shape: {path}: expected at least 2 rows of {len(names)} numbers,"
                       f" got shape {table.shape}")
    points = table[:, [names.index(c) for c in ("x", "y", "z")]]
    if not np.all(np.isfinite(points)):
        raise CliError(f"--shape: {path}: expected finite x, y, z")
    return points


def run_render(args) -> int:
    import sim
    from rodload import load_rod

    check_output_directory(args.output, "-o")
    rig = _rig(args.rig)
    try:
        rod = load_rod(args.rod)
    except ValueError as exc:
        raise CliError(f"--rod: {exc}") from None
    points = read_shape(args.shape)
    options = _options(args, clamp=args.clamp, silhouette=args.silhouette)
    say("render", f"rendering {len(rig.names)} views ...")
    images = sim.render_views(rig, points, sim.radius_along(rod, points), options,
                              seed=args.seed)
    out = _output_dir(args.output)
    written, n_bytes = [], 0
    for name, image in zip(rig.names, images, strict=True):
        n_bytes += _write(out / f"{name}.png", image)
        written.append(f"{name}.png")
    w, h = rig.cameras[0].image_size
    kind = "silhouettes" if args.silhouette else "grey images"
    say("render", f"wrote {len(written)} {kind} to {out}: {', '.join(written)} ({args.rig} rig,"
                  f" {w} x {h} px; {amount(len(written), n_bytes)})")
    return 0


def run_calibration(args) -> int:
    import json

    import sim

    check_output_directory(args.output, "-o")
    rig = _rig(args.rig)
    say("render-calibration", f"rendering {args.views} board poses for every camera (a few "
                              "seconds each) ...")
    try:
        views = sim.render_calibration_views(rig, n_views=args.views, seed=args.seed,
                                             options=_options(args))
    except ValueError as exc:
        raise CliError(f"--rig {args.rig}: {exc}") from None
    out = _output_dir(args.output)
    written, n_bytes = {}, 0
    for name in views.names:
        written[name] = 0
        for k, image in enumerate(views.views[name]):
            if image is not None:  # a board this camera does not see whole: no file
                n_bytes += _write(out / f"{name}_{k:02d}.png", image)
                written[name] += 1
    world = [name for name in views.names if views.world[name] is not None]
    for name in world:
        n_bytes += _write(out / f"world_{name}.png", views.world[name])
    board = out / "board.json"
    board.write_text(json.dumps(views.board_dict(), indent=2) + "\n")
    n_bytes += board.stat().st_size
    n_files = sum(written.values()) + len(world) + 1
    n_poses = len(views.poses)
    counts = ", ".join(f"{n} {c}" for n, c in written.items())
    say("render-calibration", f"wrote {n_poses} board views to {out} as CAMERA_KK.png, KK = 00 "
                              f"to {n_poses - 1:02d} (per camera: {counts}); the world board "
                              f"{', '.join(f'world_{n}.png' for n in world)}; board.json "
                              f"({amount(n_files, n_bytes)})")
    return 0


def bench(quick: bool) -> list[dict]:
    """Time to render a stereo pair of the paper's size (2560 x 1920) on the paper's rig."""
    import time

    import numpy as np

    import sim

    rig = sim.load_rig("paper")
    s = np.linspace(0, 0.26, 50)
    # a cantilever curling in 3D (deflections of ~0.1 m in y and z)
    centerline = np.stack([0.26 * np.sin(s / 0.26) * 0.95, 0.4 * s**2, -0.8 * s**2], axis=1)
    sim.render_stereo(rig, centerline, 0.0005)  # warm-up (imports)
    times = []
    for k in range(2 if quick else 5):
        t0 = time.perf_counter()
        sim.render_stereo(rig, centerline, 0.0005, seed=k)
        times.append(time.perf_counter() - t0)
    return [{"name": "render a stereo pair 2560x1920 (paper rig, default noise)",
             "value": float(np.median(times)), "unit": "s", "goal": "< 2 s"}]
