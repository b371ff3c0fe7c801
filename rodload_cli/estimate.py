"""`rodload estimate`: tip force and moment from a CSV of centreline points."""

from __future__ import annotations

import csv
import json
import math
import sys

from rodload_cli._common import CliError, add_vector


def register(sub) -> None:
    p = sub.add_parser("estimate", help="estimate the tip force and moment from rod points (CSV)",
                       description=__doc__)
    p.add_argument("--points", required=True, metavar="POINTS.csv",
                   help="CSV with a header row and columns x, y, z [m], clamp to tip (other "
                        "columns ignored; `rodload simulate` output works as is)")
    p.add_argument("--rod", required=True, metavar="ROD.toml", help="rod file (SI units)")
    add_vector(p, "--gravity", (0.0, 0.0, -9.81),
               "gravity in the points' frame [m/s^2] (default 0 0 -9.81)")
    p.add_argument("--method", choices=("kirchhoff", "paper", "bspline"), default="kirchhoff",
                   help="kirchhoff (default), paper (Eq. 11 as written) or bspline (baseline)")
    p.add_argument("--window", type=int, default=None, metavar="K",
                   help="half-width k of the sliding window (2k+1 points); default "
                        "rodload.DEFAULT_WINDOW; not for bspline")
    p.add_argument("--min-deflection", type=float, default=None, metavar="RATIO",
                   help="deflection ratio below which the rod is straight (default 0.002)")
    p.add_argument("--frames", choices=("literal", "corrected"), default=None,
                   help="robust frames as the paper writes them (literal: the paper method's "
                        "default) or with this project's corrections (kirchhoff's default)")
    p.add_argument("--json", action="store_true", help="print one JSON object (the default "
                   "output is the same object; the flag is accepted for scripts)")
    p.set_defaults(func=run)


def read_points(path: str):
    """Columns x, y, z of a CSV with a header row, as an (n, 3) float array."""
    import numpy as np

    try:
        with open(path, newline="") as fh:
            rows = list(csv.reader(fh))
    except OSError as exc:
        raise CliError(f"{path}: cannot read points ({exc.strerror})") from None
    if not rows:
        raise CliError(f"{path}: expected a header row with columns x, y, z, got an empty file")
    if rows[0] and rows[0][0].strip().lower().startswith("# rodload points"):
        from rodload import read_points_file

        pf = read_points_file(path)  # a ValueError names the file and line: exit 2
        if pf.complete is False:
            why = pf.missing or "no reason given"
            raise CliError(f"{path}: the points are marked incomplete ({why}); the estimate "
                           "needs the whole rod", status=4)
        return pf.points
    header = [h.strip().lower() for h in rows[0]]
    missing = [c for c in ("x", "y", "z") if c not in header]
    if missing:
        raise CliError(f"{path}: expected columns x, y, z in the header, missing {missing} "
                       f"(header: {rows[0]})")
    cols = [header.index(c) for c in ("x", "y", "z")]
    points = []
    for line, row in enumerate(rows[1:], start=2):
        if not row or all(not cell.strip() for cell in row):
            continue
        try:
            points.append([float(row[c]) for c in cols])
        except (ValueError, IndexError):
            raise CliError(f"{path}: line {line}: expected numbers in columns x, y, z, got "
                           f"{row}") from None
    return np.array(points, dtype=float).reshape(-1, 3)


def run(args) -> int:
    import numpy as np

    import rodload

    points = read_points(args.points)
    rod = rodload.load_rod(args.rod)
    kwargs = {}
    if args.min_deflection is not None:
        kwargs["min_deflection"] = args.min_deflection
    try:
        result = rodload.estimate_tip_wrench(points, rod, tuple(args.gravity), method=args.method,
                                             window=args.window,
                                             frames=args.frames, **kwargs)
    except ValueError as exc:
        raise CliError(f"{args.points}: {exc}") from None
    if not result:
        out = {"singular": True, "reason": result.reason,
               "deflection_ratio": result.deflection_ratio, "method": result.method,
               "window": result.window, "force": None, "moment": None, "residual": None}
        print(json.dumps(out))
        return 3
    out = {
        "singular": False,
        "force": [float(v) for v in result.force],
        "moment": [float(v) for v in result.moment],
        "method": result.method,
        "window": result.window,
        "frames": args.frames or {"paper": "literal", "kirchhoff": "corrected"}.get(args.method),
        "residual": result.residual,
        "condition": result.condition,
        "force_std": [float(math.sqrt(v)) for v in np.diag(result.covariance)[:3]],
        "moment_std": [float(math.sqrt(v)) for v in np.diag(result.covariance)[3:]],
        "points": int(len(points)),
        "used": [int(result.used[0]), int(result.used[-1])],
        "units": {"force": "N", "moment": "N m (about the tip point)", "residual": "N m"},
    }
    print(json.dumps(out))
    sys.stdout.flush()
    return 0


def bench(quick: bool) -> list[dict]:
    """Single-shape latency (n = 50) and batched throughput on one core, per method.

    Times are CPU time of this process (`time.process_time`, one BLAS thread): on a shared
    machine the wall clock also counts other processes' turns. Each figure is the best of three
    runs.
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
    rows = []
    for method in rodload.METHODS:
        single = shapes[0]
        rodload.estimate_tip_wrench(single, rod, method=method)
        reps = 50 if quick else 300
        if method == "bspline":
            reps = max(10, reps // 10)
        best = math.inf
        for _ in range(3):
            t0 = time.process_time()
            for _ in range(reps):
                rodload.estimate_tip_wrench(single, rod, method=method)
            best = min(best, (time.process_time() - t0) / reps)
        rows.append({"name": f"estimate {method}: single shape, n = 50", "value": best * 1e6,
                     "unit": "us cpu", "goal": "< 200 us"})
        n_batch = batch_size if method != "bspline" else batch_size // 10
        rate = 0.0
        for _ in range(3):  # the best of three, as for the single shape
            t0 = time.process_time()
            rodload.estimate_tip_wrenches(shapes[:n_batch], rod, method=method)
            rate = max(rate, n_batch / (time.process_time() - t0))
        rows.append({"name": f"estimate {method}: batched, n = 50", "value": rate,
                     "unit": "shapes/s cpu", "goal": "> 20000 shapes/s"})
    return rows
