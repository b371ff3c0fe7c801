"""`rodload estimate`: the tip force and moment of a rod from its points (a points file or CSV).

Reads a points file (`rodload reconstruct`'s, with its header block: complete, clamp pose,
std) or a plain CSV with columns x, y, z [m] (`rodload simulate`'s works as is), rows from the
clamp to the tip, and prints the tip wrench: a readable summary, or one JSON object with
--json. The points are checked against the rod first (docs/conventions.md, "Plausibility of
points"): longer than the rod (units?), reversed, or the tip missing are refused.

With images instead (--calib CALIB.json and --left/--right or --image per camera), the rod
model is fitted to every view's centreline samples at once (method image, the default there:
`rodload.vision.estimate_from_images`); --method kirchhoff|paper|bspline|model runs the two
stages instead (the curve reconstruction, then that method on its points).

Exit status: 0 done, 2 bad input, 3 singular (no estimate; the reason is printed),
4 partial shape refused (the tip missing, or a points file that says `complete: false`;
--allow-partial accepts it and the output says the wrench is the internal one at the last
point), 6 done but flagged unreliable (the flags are printed).

The uncertainty propagates the point noise: --noise if given, else the points file's
covariance block (errors correlated along the rod), else its std column, else the noise
estimated from the points; and the rod's own uncertainty (its file's relative standard
deviations of E, G and the radius).

With --points DIR (its *.csv files) or a quoted glob ('shapes/*.csv'), every file is
estimated in this one process with the same options: one CSV row per file on standard
output (file, status, exit_status, fx fy fz mx my mz, std_fx ... std_mz, reliable, reason),
or one JSON object per line with --json; a file that fails is a row with its exit status
and reason. Exit status 0 if every file was done and reliable, else 6.
"""

from __future__ import annotations

import json
import math
import sys

from rodload_cli._common import CliError, add_vector, rodload_version, say

# rodload's defaults, written here so that `rodload estimate --help` needs no numpy (importing
# rodload costs about a second); tests/test_cli_estimate.py checks they are rodload's.
DEFAULT_WINDOW = 4  # rodload.DEFAULT_WINDOW
MIN_DEFLECTION = 0.002  # rodload.MIN_DEFLECTION
DEFAULT_GRAVITY = (0.0, 0.0, -9.81)  # the world frame's (docs/conventions.md) [m/s^2]


def register(sub) -> None:
    p = sub.add_parser("estimate", help="estimate the tip force and moment from rod points (CSV)",
                       description=__doc__)
    p.add_argument("--points", default=None, metavar="POINTS.csv",
                   help="points file or CSV with columns x, y, z [m] (or the unit in the "
                        "header: 'x [mm]'), separated by commas, semicolons, tabs or spaces, "
                        "clamp to tip (other columns ignored); a folder (its *.csv) or a "
                        "quoted glob estimates each file, one CSV row per file; default none: "
                        "give images with --calib instead")
    p.add_argument("--rod", required=True, metavar="ROD.toml", help="rod file (SI units)")
    add_vector(p, "--gravity", None, "gravity in the points' frame [m/s^2] (default 0 0 -9.81, "
               "the world frame's; a warning when the points' frame may not be the world's)")
    p.add_argument("--method", choices=("kirchhoff", "paper", "bspline", "model", "image"),
                   default=None,
                   help="kirchhoff (the default with --points), paper (Eq. 11 as written), "
                        "bspline (baseline), model (the Kirchhoff rod fitted to the points; it "
                        "takes the points file's std and clamp pose when given) or image (the "
                        "rod model fitted to the images: the default with --calib; the others "
                        "then run on the curve reconstruction's points)")
    p.add_argument("--fit-clamp", action="store_true",
                   help="model only: fit the clamp's position and direction too")
    p.add_argument("--window", type=int, default=None, metavar="K",
                   help=f"half-width k of the sliding window (2k+1 points); default "
                        f"{DEFAULT_WINDOW}; not for bspline")
    p.add_argument("--min-deflection", type=float, default=None, metavar="RATIO",
                   help=f"deflection ratio below which the rod is straight (default "
                        f"{MIN_DEFLECTION:g})")
    p.add_argument("--frames", choices=("literal", "corrected"), default=None,
                   help="robust frames as the paper writes them (literal: the paper method's "
                        "default) or with this project's corrections (kirchhoff's default)")
    p.add_argument("--noise", type=float, default=None, metavar="SIGMA",
                   help="point noise standard deviation per coordinate [m] for the "
                        "uncertainty (default: the points file's std column, else estimated "
                        "from the points)")
    add_vector(p, "--clamp-position", None, "clamp position in the points' frame [m] (default: "
               "the points file's, else the origin of docs/conventions.md)")
    add_vector(p, "--clamp-direction", None, "rod's tangent at the clamp (default: the points "
               "file's, else +x)")
    p.add_argument("--clamp-unknown", action="store_true",
                   help="the clamp's pose is not known: a shape shorter than the rod is then "
                        "refused unless --allow-partial (the missing end cannot be told)")
    p.add_argument("--allow-partial", action="store_true",
                   help="accept points without the tip (or a file saying complete: false); the "
                        "wrench is then the internal wrench at the last point, and the output "
                        "says so")
    p.add_argument("--drop-invalid-rows", action="store_true",
                   help="leave out rows of the points file whose x, y, z (or std) are missing, "
                        "not numbers or not finite, and say how many (else such a row is an "
                        "error naming its line)")
    p.add_argument("--json", action="store_true",
                   help="print one JSON object instead of the readable summary (errors too: "
                        "status, exit_status, message)")
    p.add_argument("--plot", default=None, metavar="FILE.png",
                   help="draw the estimate: the points and the rod model under the estimated "
                        "wrench in 3D, for images each view with the rod's samples and the "
                        "fitted curve projected, and the six components with their 95 %% "
                        "intervals (default: no figure)")
    from rodload_cli.estimate_images import add_image_options

    add_image_options(p)
    p.set_defaults(func=run)


def read_points(path: str, drop_invalid_rows: bool = False):
    """The points file at `path` (`rodload.read_points_file`); CliError naming it if bad.

    What reading changed (units converted, rows dropped) is said on standard error.
    """
    import rodload

    try:
        pf = rodload.read_points_file(path, drop_invalid_rows=drop_invalid_rows)
    except ValueError as exc:
        raise CliError(str(exc).replace("drop_invalid_rows=True", "--drop-invalid-rows")) \
            from None
    for note in pf.notes:
        say("estimate", f"{path}: {note}")
    return pf


def _gravity_warning(args, pf, position, direction) -> str | None:
    """Why the default gravity may be wrong for these points (None: no reason to think so).

    The default is the world frame's (docs/conventions.md: clamp at the origin along +x,
    gravity along -z); points in another frame, or with the clamp elsewhere, are likely in a
    frame whose gravity differs (a camera's).
    """
    import numpy as np

    if args.gravity is not None:
        return None
    if pf.frame != "world":
        why = f"the points are in frame {pf.frame!r}"
    elif isinstance(position, str):
        why = "the clamp's pose is unknown"
    elif position is not None and not np.allclose(position, 0.0, atol=1e-9):
        why = f"the clamp is at ({', '.join(f'{v:.4g}' for v in position)}) m, not the origin"
    elif direction is not None and not isinstance(direction, str) and not np.allclose(
            np.asarray(direction) / np.linalg.norm(direction), (1.0, 0.0, 0.0), atol=1e-6):
        why = (f"the clamp's direction is ({', '.join(f'{v:.4g}' for v in direction)}), "
               f"not +x")
    else:
        return None
    return (f"gravity is the default (0, 0, -9.81) m/s^2 of the world frame, but {why}: if the "
            f"points' frame is not the world's, give --gravity in the points' frame")


def _clamp(args, pf):
    """(clamp_position, clamp_direction) from the options, else the file, else the default."""
    if args.clamp_unknown:
        if args.clamp_position is not None or args.clamp_direction is not None:
            raise CliError("--clamp-unknown: expected it alone, got it with "
                           "--clamp-position/--clamp-direction")
        return "unknown", "unknown"
    position = args.clamp_position if args.clamp_position is not None else pf.clamp_position
    direction = args.clamp_direction if args.clamp_direction is not None else pf.clamp_direction
    if direction is None and position is not None and pf.clamp_position is not None \
            and args.clamp_position is None:
        direction = "unknown"  # a file that gives the position but not the direction
    return position, direction


def run(args) -> int:

    from rodload_cli.estimate_images import run_images, uses_images

    if uses_images(args):
        return run_images(args)
    if args.method == "image":
        raise CliError("--method image: expected images (--calib with --left/--right or "
                       "--image), got --points")
    args.method = args.method or "kirchhoff"
    files = many_points_files(args.points)
    if files is not None:
        if args.plot is not None:
            raise CliError(f"--plot: expected one points file, got {args.points} (many files); "
                           f"plot them one at a time")
        return run_many(args, files)
    from rodload_cli._plot import check_plot_path

    plot = check_plot_path(args.plot, [("--points", args.points), ("--rod", args.rod)])
    kept = {}
    out = estimate_points(args, kept)
    if plot is not None:
        _plot_points(plot, out, kept)
    if args.json:
        print(json.dumps(out))
    elif out["singular"]:
        print(out["message"])
    else:
        print(_summary(out))
    sys.stdout.flush()
    return out["exit_status"]


def _plot_points(plot, out: dict, kept: dict) -> None:
    """Write --plot for an estimate from points (nothing but a message if it is singular)."""
    import numpy as np

    from rodload_cli._common import write_output
    from rodload_cli._plot import EstimatePicture, estimate_png, model_centreline

    if out["singular"]:
        say("estimate", f"no plot written to {plot}: no estimate (singular)")
        return
    fitted = model_centreline(kept["rod"], out["force"], out["moment"], kept["gravity"],
                              kept["position"], kept["direction"])
    pic = EstimatePicture(
        force=np.array(out["force"]), moment=np.array(out["moment"]),
        force_std=np.array(out["force_std"]), moment_std=np.array(out["moment_std"]),
        method=out["method"], points=kept["points"], fitted=fitted,
        title=f"rodload estimate --method {out['method']}: {kept['source']}"
              + ("" if out["reliable"] else " (flagged unreliable)"))
    write_output(plot, estimate_png(pic), "--plot")
    say("estimate", f"wrote {plot}" + ("" if fitted is not None else
                                        " (without the model's shape: the clamp pose is "
                                        "unknown or the rod model could not be integrated)"))


def estimate_points(args, kept: dict | None = None) -> dict:
    """The JSON object of `rodload estimate --points` for one file (`args.points`).

    Its "exit_status" is 0 done, 3 singular or 6 flagged; bad input raises (CliError,
    ValueError, PartialShapeError). `kept`, if given, receives what a plot needs: the
    points, rod, gravity, clamp position and direction, and the file's name.
    """
    import numpy as np

    import rodload
    from rodload import ExitStatus

    pf = read_points(args.points, args.drop_invalid_rows)
    rod = rodload.load_rod(args.rod)
    if pf.complete is False and not args.allow_partial:
        missing = f" (missing: {pf.missing})" if pf.missing else ""
        raise rodload.PartialShapeError(f"{args.points}: the file says the shape is not "
                                        f"complete{missing}; give --allow-partial to estimate "
                                        f"the wrench at its last point anyway")
    if pf.frame != "world" and args.clamp_position is None and pf.clamp_position is None \
            and not args.clamp_unknown:
        raise CliError(f"{args.points}: the points are in frame {pf.frame!r}, not the world "
                       f"frame: give --clamp-position and --clamp-direction in that frame, or "
                       f"--clamp-unknown")
    position, direction = _clamp(args, pf)
    warning = _gravity_warning(args, pf, position, direction)
    if warning:
        say("estimate", f"warning: {warning}")
    gravity = DEFAULT_GRAVITY if args.gravity is None else tuple(args.gravity)
    points = pf.points
    kwargs = {}
    if args.method == "model":  # the clamp pose anchors the fit (fitted too with --fit-clamp)
        kwargs["fit_clamp"] = args.fit_clamp
    elif args.fit_clamp:
        raise CliError(f"--fit-clamp: only for --method model, got --method {args.method}")
    if args.min_deflection is not None:
        kwargs["min_deflection"] = args.min_deflection
    if args.noise is not None:
        if not (math.isfinite(args.noise) and args.noise >= 0):
            raise CliError(f"--noise: expected a standard deviation >= 0 [m], got {args.noise}")
        kwargs["noise"] = args.noise
    elif pf.covariance is not None:  # errors correlated along the rod (a reconstruction's)
        kwargs["point_covariance"] = pf.covariance
    elif pf.std is not None:
        kwargs["point_std"] = pf.std
    try:
        result = rodload.estimate_tip_wrench(
            points, rod, gravity, method=args.method, window=args.window,
            frames=args.frames, clamp_position=position, clamp_direction=direction,
            allow_partial=args.allow_partial or pf.complete is False, **kwargs)
    except rodload.PartialShapeError as exc:  # the API's advice in the command line's words
        advice = str(exc).replace("allow a partial shape", "give --allow-partial")
        raise rodload.PartialShapeError(f"{args.points}: {advice}") from None
    except ValueError as exc:
        raise CliError(f"{args.points}: {exc}") from None
    if kept is not None:
        kept.update(points=points, rod=rod, gravity=gravity, position=position,
                    direction=direction, source=args.points)
    about = {"rodload": rodload_version(),
             "inputs": {"points": args.points, "rod": args.rod},
             "rod": rod.as_dict(), "gravity": list(gravity),
             "warnings": [warning] if warning else [],
             "notes": list(pf.notes)}
    if not result:
        out = {"status": "singular", "exit_status": int(ExitStatus.SINGULAR),
               "message": f"no estimate (singular): {result.reason}",
               "singular": True, "reason": result.reason,
               "deflection_ratio": result.deflection_ratio, "method": result.method,
               "window": result.window, "force": None, "moment": None, "residual": None,
               **about}
        return out
    at_tip = bool(result.at_tip) and pf.complete is not False
    # the noise the uncertainty used: the model fit's sigma (the given one, or the one its
    # residual rescaled the sample noise to), else the points' `point_noise`
    noise = result.fit.sigma if result.method == "model" else result.point_noise
    out = {
        "singular": False,
        "force": [float(v) for v in result.force],
        "moment": [float(v) for v in result.moment],
        "at": "tip" if at_tip else "last point",
        "s_start": None if math.isnan(result.s_start) else float(result.s_start),
        "method": result.method,
        "window": result.window,
        "frames": result.frames,
        "residual": result.residual,
        "condition": result.condition,
        "force_std": [float(v) for v in result.std[:3]],
        "moment_std": [float(v) for v in result.std[3:]],
        "covariance": result.covariance.tolist(),
        "force_interval95": result.interval95[:3].tolist(),
        "moment_interval95": result.interval95[3:].tolist(),
        "noise": float(np.median(noise)),
        "uncertainty": ("point errors propagated with the points file's covariance "
                        "(correlated along the rod)" if result.point_covariance is not None
                        else "point noise propagated (independent Gaussian noise of std "
                             "`noise`)")
                       + ("; the rod's stated uncertainty of E, G and r included"
                          if np.any(result.rod_covariance) else "")
                       + "; the method's bias on exact points is not included",
        "reliable": result.reliable and pf.reliable is not False,
        "flags": list(result.flags) + ([f"the points are flagged unreliable: "
                                         f"{pf.flags or 'no reason given'}"]
                                        if pf.reliable is False else []),
        "points": int(len(points)),
        "used": [int(result.used[0]), int(result.used[-1])],
        "units": {"force": "N", "moment": "N m (about the tip point)", "residual": "N m",
                  "s_start": "m", "noise": "m",
                  "covariance": "(fx, fy, fz, mx, my, mz): N^2, N^2 m, N^2 m^2"},
        **about,
    }
    if not at_tip:
        out["units"]["moment"] = "N m (about the last point)"
    if result.method == "model":
        fit = result.fit
        out["units"]["residual"] = "m"
        out["model_fit"] = {
            "chi2": fit.chi2, "dof": fit.dof, "p_value": fit.p_value,
            "noise_given": fit.p_value is not None, "start": fit.start, "evaluations": fit.nfev,
            "clamp_force": fit.clamp_force.tolist(), "clamp_moment": fit.clamp_moment.tolist(),
            "clamp_position": fit.clamp_position.tolist(),
            "clamp_direction": fit.clamp_direction.tolist()}
    status = ExitStatus.DONE if out["reliable"] else ExitStatus.UNRELIABLE
    return {"status": "done" if out["reliable"] else "unreliable", "exit_status": int(status),
            **out}


def many_points_files(given: str) -> list[str] | None:
    """The files of --points when it names many (a folder's *.csv, or a glob); else None.

    Raises
    ------
    CliError
        A folder or a pattern that matches no file.
    """
    import glob
    from pathlib import Path

    path = Path(given)
    if path.is_dir():
        files = sorted(str(f) for f in path.iterdir() if f.is_file() and f.suffix == ".csv")
        what = f"got a directory with no .csv files ({given})"
    elif any(c in given for c in "*?[") and not path.exists():
        files = sorted(f for f in glob.glob(given) if Path(f).is_file())
        what = f"got a pattern that matches no file ({given!r})"
    else:
        return None
    if not files:
        raise CliError(f"--points: expected a points file, or a folder or pattern of them; "
                       f"{what}")
    return files


BATCH_COLUMNS = ("file", "status", "exit_status", "fx", "fy", "fz", "mx", "my", "mz",
                 "std_fx", "std_fy", "std_fz", "std_mx", "std_my", "std_mz", "reliable",
                 "reason")
"""The columns of `rodload estimate --points DIR` (one row per file)."""


def run_many(args, files: list[str]) -> int:
    """`rodload estimate --points DIR` (or a glob): one row per file, in one process.

    A CSV on standard output (`BATCH_COLUMNS`), or one JSON object per line with --json; a
    file that fails (bad input, partial, singular) is a row with its exit status and reason,
    and the next file goes on. Exit status 0 if every file was done and reliable, else 6
    (the last line on standard error says how many).
    """
    import copy
    import csv

    from rodload import DidNotConverge, ExitStatus, PartialShapeError

    writer = csv.writer(sys.stdout, lineterminator="\n")
    if not args.json:
        writer.writerow(BATCH_COLUMNS)
    done = 0
    for path in files:
        one = copy.copy(args)
        one.points = path
        try:
            out = estimate_points(one)
        except (CliError, ValueError, DidNotConverge) as exc:
            status = (exc.status if isinstance(exc, CliError) else ExitStatus.PARTIAL
                      if isinstance(exc, PartialShapeError) else ExitStatus.NOT_CONVERGED
                      if isinstance(exc, DidNotConverge) else ExitStatus.BAD_INPUT)
            out = {"status": "failed", "exit_status": int(status), "message": str(exc),
                   "singular": None, "force": None, "moment": None}
        done += out["exit_status"] == 0
        if args.json:
            print(json.dumps({"file": path, **out}))
        else:
            wrench = (out["force"] + out["moment"] + out["force_std"] + out["moment_std"]
                      if out["force"] is not None else [""] * 12)
            reason = ("; ".join(out["flags"]) if out["force"] is not None
                      else out.get("message", ""))
            reliable = "true" if out.get("reliable") else "false"
            writer.writerow([path, out["status"], out["exit_status"], *wrench, reliable,
                             reason])
        sys.stdout.flush()
    say("estimate", f"{len(files)} files: {done} done and reliable, {len(files) - done} "
                    f"flagged, singular or failed")
    return int(ExitStatus.DONE if done == len(files) else ExitStatus.UNRELIABLE)


def _summary(out: dict) -> str:
    """The readable form of the JSON object `run` prints with --json."""
    def vec(v, std, unit):
        return "  ".join(f"{x:+.5g}" for x in v) + f" {unit}   (std " + \
            "  ".join(f"{s:.2g}" for s in std) + ")"

    where = "tip" if out["at"] == "tip" else "internal, at the last point (the tip is missing)"
    start = ("unknown" if out["s_start"] is None else "the clamp" if out["s_start"] == 0
             else f"{out['s_start']:.4g} m from the clamp (the base is missing)")
    window = "" if out["window"] is None else f", window k = {out['window']}"
    frames = "" if out["frames"] is None else f", {out['frames']} frames"
    return "\n".join([
        f"force  ({where}): {vec(out['force'], out['force_std'], 'N')}",
        f"moment ({where}): {vec(out['moment'], out['moment_std'], 'N m')}",
        f"method {out['method']}{window}{frames}; points {out['points']} from {start}, "
        f"used {out['used'][0]} to {out['used'][1]}; residual {out['residual']:.3g} "
        f"{out['units']['residual']}, "
        f"condition {out['condition']:.3g}; noise {out['noise']:.3g} m",
        "reliable" if out["reliable"] else "UNRELIABLE: " + ", ".join(out["flags"]),
    ])


def bench(quick: bool) -> list[dict]:
    """Single-shape latency (n = 50) and batched throughput on one core, per method.

    Times are CPU time of this process (`time.process_time`, one BLAS thread): on a shared
    machine the wall clock also counts other processes' turns. Each figure is the best of three
    rounds over the methods (the batched rates: of six runs, two a round).
    """
    import time
    from pathlib import Path

    import numpy as np

    import rodload

    rod = rodload.load_rod(Path(__file__).parents[1] / "scenarios" / "rods" / "paper_sim.toml")
    # a bent 3D shape (a helix-like arc with growing curvature), 50 points, 20 um noise
    s = np.linspace(0, rod.length, 50)
    th = 6 * s
    base = np.stack([np.sin(th) / 6, (1 - np.cos(th)) / 6, 0.3 * s**2], -1)
    rng = np.random.default_rng(0)
    batch_size = 500 if quick else 4000
    shapes = base + rng.normal(0, 20e-6, (batch_size, 50, 3))
    curvature_methods = [m for m in rodload.METHODS if m != "model"]
    single_time = dict.fromkeys(curvature_methods, math.inf)
    batch_rate = dict.fromkeys(curvature_methods, 0.0)
    for method in curvature_methods:  # first calls (imports, caches) outside the timing
        rodload.estimate_tip_wrench(shapes[0], rod, method=method)
    # three rounds over the methods, each figure the best of its rounds: a round's CPU time
    # also grows with the other processes' use of the caches, which comes and goes
    for _ in range(3):
        for method in curvature_methods:
            reps = 50 if quick else 300
            if method == "bspline":
                reps = max(10, reps // 10)
            t0 = time.process_time()
            for _ in range(reps):
                rodload.estimate_tip_wrench(shapes[0], rod, method=method)
            single_time[method] = min(single_time[method], (time.process_time() - t0) / reps)
            n_batch = batch_size if method != "bspline" else batch_size // 10
            for _ in range(2):
                t0 = time.process_time()
                rodload.estimate_tip_wrenches(shapes[:n_batch], rod, method=method)
                batch_rate[method] = max(batch_rate[method],
                                         n_batch / (time.process_time() - t0))
    rows = []
    for method in rodload.METHODS:
        if method == "model":
            rows.extend(_bench_model(rod, quick))
            continue
        rows.append({"name": f"estimate {method}: single shape, n = 50",
                     "value": single_time[method] * 1e6, "unit": "us cpu",
                     "goal": "<= 1000 us"})
        rows.append({"name": f"estimate {method}: batched, n = 50", "value": batch_rate[method],
                     "unit": "shapes/s cpu", "goal": "> 20000 shapes/s"})
    # one long shape (the same curve, 1e5 points; noise well below the 2.6 um point spacing so
    # the points stay ordered): the first call builds the basis of that size, later ones reuse it
    n_long = 100_000
    s = np.linspace(0, rod.length, n_long)
    th = 6 * s
    long = np.stack([np.sin(th) / 6, (1 - np.cos(th)) / 6, 0.3 * s**2], -1)
    long += rng.normal(0, 0.2e-6, long.shape)
    for label in ("first call", "basis cached"):
        t0 = time.process_time()
        est = rodload.estimate_tip_wrench(long, rod, method="bspline")
        rows.append({"name": f"estimate bspline: one shape, n = {n_long}, {label}",
                     "value": time.process_time() - t0, "unit": "s cpu", "goal": "< 5 s"})
    t0 = time.process_time()
    est.covariance  # noqa: B018 - its bootstrap is what is timed
    rows.append({"name": f"estimate bspline: its covariance, n = {n_long}",
                 "value": time.process_time() - t0, "unit": "s cpu", "goal": "< 5 s"})
    return rows


def _bench_model(rod, quick: bool) -> list[dict]:
    """Time of one "model" fit, 50 points, one core: CPU time, the median of a few shapes.

    The shapes are the Kirchhoff rod's own under a 3D tip wrench (the one of the Monte-Carlo
    test, F = (0.3, -0.2, 0.5) N, M = (0.01, 0.02, -0.01) N m) with 20 um Gaussian noise of a
    known sigma, so the fit is the ordinary one (the kirchhoff start, no fall-back).
    """
    import time

    import numpy as np

    import rodload

    shape = rodload.kirchhoff_shape_from_tip_wrench(rod, (0.3, -0.2, 0.5), (0.01, 0.02, -0.01),
                                                     extensible=True)
    points = shape.positions(np.linspace(0, rod.length, 50))
    rng = np.random.default_rng(0)
    times, evaluations = [], []
    for _ in range(5 if quick else 20):
        noisy = points + rng.normal(0, 20e-6, points.shape)
        t0 = time.process_time()
        est = rodload.estimate_tip_wrench(noisy, rod, method="model", noise=20e-6)
        times.append(time.process_time() - t0)
        evaluations.append(est.fit.nfev)
    return [{"name": "estimate model: single shape, n = 50 (median)",
             "value": 1e3 * float(np.median(times)), "unit": "ms cpu", "goal": "<= 50 ms"},
            {"name": "estimate model: model evaluations a fit (median)",
             "value": float(np.median(evaluations)), "unit": "evaluations", "goal": ""}]
