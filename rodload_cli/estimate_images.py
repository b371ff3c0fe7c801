"""`rodload estimate --calib CALIB.json --image A.png --image B.png --rod ROD.toml`.

The tip wrench from one image per camera: by default the rod model fitted to every view at
once (`rodload.vision.estimate_from_images`, method image); with --method
kirchhoff|paper|bspline|model the two stages (the curve reconstruction, then that method on
its points), for comparison. --shape-out writes the fitted shape as a points file.
"""

from __future__ import annotations

import json
import math
import sys

from rodload_cli._common import CliError, check_output_file, say, write_output

# rodload.vision's defaults, written here so that `--help` needs no numpy;
# tests/test_cli_estimate_images.py checks they are rodload's
CLAMP_POSITION_STD = 0.5e-3  # rodload.vision._image_fit.CLAMP_POSITION_STD [m]
CLAMP_ANGLE_STD_DEG = 1.0  # rodload.vision._image_fit.CLAMP_ANGLE_STD [deg]


def add_image_options(p) -> None:
    """The image options of `rodload estimate`."""
    g = p.add_argument_group("from images (instead of --points)")
    g.add_argument("--calib", default=None, metavar="CALIB.json",
                   help="calibration file of the cameras (default: none, the input is --points)")
    g.add_argument("--left", default=None, metavar="L.png",
                   help="image of the first camera (default: none, --image per camera)")
    g.add_argument("--right", default=None, metavar="R.png",
                   help="image of the second camera (default: none, --image per camera)")
    g.add_argument("--image", action="append", default=None, metavar="PATH",
                   help="image of the next camera, in the calibration's order (repeat; "
                        "default: none, --left and --right)")
    g.add_argument("--fix-clamp", action="store_true",
                   help="image method: hold the clamp at the given pose (default: fitted, the "
                        "given pose a prior of --clamp-position-std and --clamp-angle-std)")
    g.add_argument("--clamp-position-std", type=float, default=CLAMP_POSITION_STD,
                   metavar="METRES",
                   help="image method: the given clamp position's standard deviation per "
                        f"coordinate [m] (default {CLAMP_POSITION_STD:g})")
    g.add_argument("--clamp-angle-std", type=float, default=CLAMP_ANGLE_STD_DEG,
                   metavar="DEGREES",
                   help="image method: the given clamp direction's standard deviation per "
                        f"tilt axis [deg] (default {CLAMP_ANGLE_STD_DEG:g})")
    g.add_argument("--shape-out", default=None, metavar="POINTS.csv",
                   help="write the fitted shape (image method) or the reconstructed points "
                        "(the others) as a points file (default: not written)")


def uses_images(args) -> bool:
    """Whether `estimate` was given images; CliError when both or neither input is given."""
    images = args.calib is not None or args.left is not None or args.right is not None \
        or args.image
    if images and args.points is not None:
        raise CliError("--points and --calib/--image: expected one input, got both")
    if not images and args.points is None:
        raise CliError("input: expected --points POINTS.csv, or --calib CALIB.json with "
                       "--left/--right or --image per camera; got neither")
    if images and args.calib is None:
        raise CliError("--calib: expected the calibration file with the images, got none")
    return bool(images)


def _clamp(args, calib_path):
    """The clamp pose prior: the options, else the clamp frame of the calibration."""
    import numpy as np

    from rodload_cli.vision import in_clamp_frame

    position = None if args.clamp_position is None else np.asarray(args.clamp_position, float)
    direction = None if args.clamp_direction is None else np.asarray(args.clamp_direction,
                                                                     float)
    if direction is not None and position is None:
        raise CliError("--clamp-direction: expected with --clamp-position, got it alone")
    if position is None:
        if not in_clamp_frame(calib_path):
            raise CliError(f"{calib_path}: its world frame is not the clamp's (no \"world\": "
                           f"\"clamp\"): give --clamp-position and --clamp-direction in its "
                           f"world frame")
        position = np.zeros(3)
    if direction is None:
        direction = np.array([1.0, 0.0, 0.0])
    return position, direction


def run_images(args) -> int:
    """`rodload estimate` from images."""
    import numpy as np

    import rodload
    from rodload import ExitStatus, PointsFile, points_to_csv
    from rodload.vision import reconstruct
    from rodload.vision._estimate_images import estimate_from_images
    from rodload_cli.vision import read_calibration, read_image

    method = args.method or "image"
    paths = [p for p in (args.left, args.right) if p is not None] + list(args.image or [])
    inputs = [("--calib", args.calib), ("--rod", args.rod), *(("image", p) for p in paths)]
    shape_out = None if args.shape_out is None else check_output_file(
        args.shape_out, "--shape-out", inputs=inputs)
    from rodload_cli._plot import check_plot_path

    plot = check_plot_path(args.plot, inputs)
    if (args.left is None) != (args.right is None):
        raise CliError("--left/--right: expected both (or --image per camera), got one")
    for option in ("window", "frames", "noise", "min_deflection"):
        if method == "image" and getattr(args, option) is not None:
            raise CliError(f"--{option.replace('_', '-')}: not for the image method")
    if args.fit_clamp and method != "model":
        raise CliError(f"--fit-clamp: only for --method model, got --method {method}")
    for option, value in (("--clamp-position-std", args.clamp_position_std),
                          ("--clamp-angle-std", args.clamp_angle_std)):
        if not (math.isfinite(value) and value > 0):
            raise CliError(f"{option}: expected a standard deviation > 0, got {value}")
    cameras = read_calibration(args.calib)
    if len(paths) != len(cameras):
        raise CliError(f"images: expected {len(cameras)} (one per camera of {args.calib}: "
                       f"{', '.join(cameras.names)}), got {len(paths)}")
    images = [read_image(p) for p in paths]
    rod = rodload.load_rod(args.rod)
    position, direction = _clamp(args, args.calib)
    # the world frame's gravity by default (docs/conventions.md), as `estimate --points`
    g = tuple(args.gravity) if args.gravity is not None else (0.0, 0.0, -9.81)
    notes = []
    if method == "image":
        say("estimate", f"fitting the rod model to {len(images)} views ...")
        try:
            result = estimate_from_images(
                images, cameras, rod, g, clamp_position=position, clamp_direction=direction,
                fix_clamp=args.fix_clamp, clamp_position_std=args.clamp_position_std,
                clamp_angle_std=math.radians(args.clamp_angle_std))
        except ValueError as exc:
            if isinstance(exc, rodload.PartialShapeError | rodload.DidNotConverge):
                raise
            raise CliError(str(exc)) from None
        fit = result.fit
        notes += list(fit.notes)
        shape = PointsFile(points=fit.points, frame="world", complete=True,
                           clamp_position=fit.clamp_position,
                           clamp_direction=fit.clamp_direction, length=rod.length,
                           reliable=result.reliable, flags="; ".join(result.flags) or None,
                           source="rodload estimate --method image (the fitted rod model)")
    else:
        say("estimate", f"reconstructing the rod's curve from {len(images)} views, then "
                        f"{method} on its points ...")
        rec = reconstruct(images, cameras, "curve", length=rod.length,
                          clamp_position=position, clamp_direction=direction)
        if not rec.complete:
            raise rodload.PartialShapeError("reconstruction incomplete: "
                                            + "; ".join(rec.missing))
        kwargs = {"fit_clamp": args.fit_clamp} if method == "model" else {}
        try:
            result = rodload.estimate_tip_wrench(
                rec.points, rod, g, method=method, window=args.window, frames=args.frames,
                clamp_position=position, clamp_direction=direction, **kwargs)
        except ValueError as exc:
            if isinstance(exc, rodload.PartialShapeError | rodload.DidNotConverge):
                raise
            raise CliError(str(exc)) from None
        if not result:
            if plot is not None:
                say("estimate", f"no plot written to {plot}: no estimate (singular)")
            print(json.dumps({"singular": True, "reason": result.reason}) if args.json
                  else f"no estimate (singular): {result.reason}")
            return int(ExitStatus.SINGULAR)
        notes.append("two stages: the points' errors are correlated along the rod, which the "
                     "interval does not hold")
        flags = list(rec.flags)
        shape = PointsFile(points=rec.points, std=rec.std, frame="world", complete=True,
                           clamp_position=rec.clamp_position,
                           clamp_direction=rec.clamp_direction, length=rec.length,
                           reliable=rec.reliable, flags="; ".join(flags) or None,
                           source="rodload estimate (the curve reconstruction)")
    flags = list(result.flags) + ([] if method == "image" or shape.reliable else
                                  [f"the reconstruction is flagged: {shape.flags}"])
    out = {
        "singular": False, "method": method,
        "force": [float(v) for v in result.force],
        "moment": [float(v) for v in result.moment],
        "at": "tip",
        "force_std": [float(v) for v in result.std[:3]],
        "moment_std": [float(v) for v in result.std[3:]],
        "force_interval95": result.interval95[:3].tolist(),
        "moment_interval95": result.interval95[3:].tolist(),
        "covariance": np.asarray(result.covariance).tolist(),
        "reliable": not flags, "flags": flags, "notes": notes,
        "views": cameras.names,
        "units": {"force": "N", "moment": "N m (about the tip point)", "covariance": "SI"},
    }
    if method == "image":
        out["image_fit"] = {
            "evaluations": fit.nfev, "message": fit.message, "chi2": fit.chi2, "dof": fit.dof,
            "clamp_position": fit.clamp_position.tolist(),
            "clamp_direction": fit.clamp_direction.tolist(),
            "clamp_force": fit.clamp_force.tolist(), "clamp_moment": fit.clamp_moment.tolist(),
            "view_rms_px": fit.view_rms, "pixel_noise_px": fit.pixel_noise,
            "variance_inflation": fit.inflation}
    if plot is not None:
        _plot_images(plot, out, images, cameras, shape, fit.points if method == "image"
                     else None, rod, g)
    if shape_out is not None:
        write_output(shape_out, points_to_csv(shape), "--shape-out")
        kind = "fitted" if method == "image" else "reconstructed"
        say("estimate", f"wrote {shape_out}: the {kind} shape, {len(shape.points)} points")
    if args.json:
        print(json.dumps(out))
    else:
        print(_summary(out, fit if method == "image" else None))
    sys.stdout.flush()
    return int(ExitStatus.DONE if out["reliable"] else ExitStatus.UNRELIABLE)


def _plot_images(plot, out: dict, images, cameras, shape, fitted, rod, gravity) -> None:
    """Write --plot for an estimate from images.

    The views with their centreline samples and the fitted curve projected (the image fit's
    model curve; for two stages, the rod model under the estimated wrench from the
    reconstruction's clamp), the shape in 3D and the wrench with its 95 % intervals.
    """
    import numpy as np

    from rodload.vision._centreline import centreline_from_image
    from rodload_cli._plot import EstimatePicture, View, estimate_png, model_centreline

    two_stage = fitted is None
    points = shape.points
    if two_stage:
        fitted = model_centreline(rod, out["force"], out["moment"], gravity,
                                  shape.clamp_position, shape.clamp_direction)
    views = []
    for cam, image in zip(cameras, images, strict=True):
        try:
            samples = centreline_from_image(image, view=cam.name).points
        except ValueError:
            samples = np.zeros((0, 2))
        curve = cam.project(fitted) if fitted is not None else np.zeros((0, 2))
        views.append(View(cam.name, image, samples, curve))
    pic = EstimatePicture(
        force=np.array(out["force"]), moment=np.array(out["moment"]),
        force_std=np.array(out["force_std"]), moment_std=np.array(out["moment_std"]),
        method=out["method"], points=points if two_stage else None, fitted=fitted,
        fitted_label=("the rod model under the estimate" if two_stage
                      else "the fitted rod model"), views=views,
        title=f"rodload estimate --method {out['method']} from {len(views)} views"
              + ("" if out["reliable"] else " (flagged unreliable)"))
    write_output(plot, estimate_png(pic), "--plot")
    say("estimate", f"wrote {plot}")


def _summary(out: dict, fit) -> str:
    """The readable form of `run_images`' JSON object."""
    def vec(v, std, unit):
        return "  ".join(f"{x:+.5g}" for x in v) + f" {unit}   (std " + \
            "  ".join(f"{s:.2g}" for s in std) + ")"

    lines = [f"force  (tip): {vec(out['force'], out['force_std'], 'N')}",
             f"moment (tip): {vec(out['moment'], out['moment_std'], 'N m')}"]
    if fit is not None:
        clamp = ", ".join(f"{1e3 * v:.3f}" for v in fit.clamp_position)
        rms = ", ".join(f"{k} {v:.3f} px" for k, v in fit.view_rms.items())
        lines.append(f"method image: {len(fit.view_rms)} views, {fit.nfev} evaluations; clamp "
                     f"at ({clamp}) mm; residual RMS {rms}")
    else:
        lines.append(f"method {out['method']} on the curve reconstruction's points")
    lines += [f"note: {n}" for n in out["notes"]]
    lines.append("reliable" if out["reliable"] else "UNRELIABLE: " + "; ".join(out["flags"]))
    return "\n".join(lines)


def bench(quick: bool) -> list[dict]:
    """The image fit on the paper's rig: cold frames, and a warm-started sequence.

    A 3D tip wrench on the paper's simulated rod (the README's), ramped by a tenth over the
    sequence, rendered as 2560 x 1920 pairs; the true cameras. Times are CPU time of this
    process (one core), the centreline samples included, PNG decoding not; each figure is
    the best of three rounds.
    """
    import time
    from pathlib import Path

    import cv2
    import numpy as np

    import rodload
    import sim
    from rodload.vision import estimate_from_images

    cv2.setNumThreads(1)
    rod = rodload.load_rod(Path(__file__).parents[1] / "scenarios" / "rods" / "paper_sim.toml")
    rig = sim.load_rig("paper")
    cams = rig.camera_set()
    n_frames = 5 if quick else 30
    force, moment = np.array([0.0, -0.5, -1.0]), np.array([0.02, 0.0, 0.01])
    frames = []
    for k in range(n_frames):
        scale = 1.0 + 0.1 * k / n_frames
        eq = sim.solve_rod(rod, force=scale * force, moment=scale * moment,
                           gravity=(0, 0, -9.81), solver="kirchhoff")
        dense = eq.sample(2001).positions
        frames.append(sim.render_views(rig, dense, sim.radius_along(rod, dense), seed=k))
    first = estimate_from_images(frames[0], cams, rod)  # warm-up (imports, first calls)
    repeats = 2 if quick else 5
    cold = warm = math.inf
    for _ in range(3):
        t0 = time.process_time()
        for _ in range(repeats):
            estimate_from_images(frames[0], cams, rod)
        cold = min(cold, (time.process_time() - t0) / repeats)
        est = first
        t0 = time.process_time()
        for images in frames:
            est = estimate_from_images(images, cams, rod, initial=est.fit)
        warm = min(warm, (time.process_time() - t0) / n_frames)
    return [
        {"name": "image fit, 2560x1920 pair, cold (one core, CPU time)",
         "value": 1e3 * cold, "unit": "ms cpu", "goal": "<= 300 ms"},
        {"name": f"image fit, warm-started, {n_frames} frames of a ramping load",
         "value": 1e3 * warm, "unit": "ms cpu", "goal": "<= 60 ms"},
    ]
