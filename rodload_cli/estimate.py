"""`rodload estimate`: the tip force and moment of a rod from its points (a points file or CSV).

Reads a points file (`rodload reconstruct`'s, with its header block: complete, clamp pose,
std) or a plain CSV with columns x, y, z [m] (`rodload simulate`'s works as is), rows from the
clamp to the tip, and prints the tip wrench: a readable summary, or one JSON object with
--json. The points are checked against the rod first (docs/conventions.md, "Plausibility of
points"): longer than the rod (units?), reversed, or the tip missing are refused.

Exit status: 0 done, 2 bad input, 3 singular (no estimate; the reason is printed),
4 partial shape refused (the tip missing, or a points file that says `complete: false`;
--allow-partial accepts it and the output says the wrench is the internal one at the last
point), 6 done but flagged unreliable (the flags are printed).

The uncertainty propagates the point noise: --noise if given, else the points file's
covariance block (errors correlated along the rod), else its std column, else the noise
estimated from the points; and the rod's own uncertainty (its file's relative standard
deviations of E, G and the radius).
"""

from __future__ import annotations

import json
import math
import sys

from rodload_cli._common import CliError, add_vector


def register(sub) -> None:
    from rodload import DEFAULT_WINDOW, MIN_DEFLECTION

    p = sub.add_parser("estimate", help="estimate the tip force and moment from rod points (CSV)",
                       description=__doc__)
    p.add_argument("--points", required=True, metavar="POINTS.csv",
                   help="points file or CSV with columns x, y, z [m], clamp to tip (other "
                        "columns ignored)")
    p.add_argument("--rod", required=True, metavar="ROD.toml", help="rod file (SI units)")
    add_vector(p, "--gravity", (0.0, 0.0, -9.81), "gravity in the points' frame [m/s^2]")
    p.add_argument("--method", choices=("kirchhoff", "paper", "bspline", "model"),
                   default="kirchhoff",
                   help="kirchhoff, paper (Eq. 11 as written), bspline (baseline) or model (the "
                        "Kirchhoff rod fitted to the points; it takes the points file's std and "
                        "clamp pose when given)")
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
    p.add_argument("--json", action="store_true",
                   help="print one JSON object instead of the readable summary")
    p.set_defaults(func=run)


def read_points(path: str):
    """The points file at `path` (`rodload.read_points_file`); CliError naming it if bad."""
    import rodload

    try:
        return rodload.read_points_file(path)
    except ValueError as exc:
        raise CliError(str(exc)) from None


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
    import numpy as np

    import rodload
    from rodload import ExitStatus

    pf = read_points(args.points)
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
            points, rod, tuple(args.gravity), method=args.method, window=args.window,
            frames=args.frames, clamp_position=position, clamp_direction=direction,
            allow_partial=args.allow_partial or pf.complete is False, **kwargs)
    except rodload.PartialShapeError as exc:  # the API's advice in the command line's words
        advice = str(exc).replace("allow a partial shape", "give --allow-partial")
        raise rodload.PartialShapeError(f"{args.points}: {advice}") from None
    except ValueError as exc:
        raise CliError(f"{args.points}: {exc}") from None
    if not result:
        out = {"singular": True, "reason": result.reason,
               "deflection_ratio": result.deflection_ratio, "method": result.method,
               "window": result.window, "force": None, "moment": None, "residual": None}
        if args.json:
            print(json.dumps(out))
        else:
            print(f"no estimate (singular): {result.reason}")
        return 3
    at_tip = bool(result.at_tip) and pf.complete is not False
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
        "force_interval95": result.interval95[:3].tolist(),
        "moment_interval95": result.interval95[3:].tolist(),
        "noise": float(np.median(result.point_noise)),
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
                  "s_start": "m", "noise": "m"},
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
    if args.json:
        print(json.dumps(out))
    else:
        print(_summary(out))
    sys.stdout.flush()
    return int(ExitStatus.DONE if out["reliable"] else ExitStatus.UNRELIABLE)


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
        f"used {out['used'][0]} to {out['used'][1]}; residual {out['residual']:.3g} N m, "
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
        rodload.estimate_tip_wrench(long, rod, method="bspline")
        rows.append({"name": f"estimate bspline: one shape, n = {n_long}, {label}",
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
