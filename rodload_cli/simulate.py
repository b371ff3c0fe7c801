"""`rodload simulate`: the ground-truth shape of a clamped rod under a tip wrench, as CSV.

Columns: s, x, y, z [m], mx, my, mz [N m] (internal moment of paper Eq. (4), world frame),
then the curvature vector ux, uy, uz [1/m] and the material frame d1 (tangent), d2, d3.
The clamp is at the origin with the rod along +x (docs/conventions.md). Exit status 5 if the
solver does not converge (nothing is written).
"""

from __future__ import annotations

from rodload_cli._common import (
    add_vector,
    check_output_file,
    int_at_least,
    positive_int,
    say,
    write_output,
)

# sim's discretisations, here so that --help needs no sim (tests/test_cli_simulate.py checks)
DEFAULT_ELEMENTS = 32  # sim.DEFAULT_ELEMENTS (Exudyn)
DEFAULT_KNOTS = 128  # sim's DEFAULT_KNOTS (Kirchhoff output)

COLUMNS = ("s", "x", "y", "z", "mx", "my", "mz", "ux", "uy", "uz",
           "d1x", "d1y", "d1z", "d2x", "d2y", "d2z", "d3x", "d3y", "d3z")


def register(sub) -> None:
    p = sub.add_parser("simulate", help="solve a clamped rod under a tip wrench and write CSV",
                       description=__doc__)
    p.add_argument("--rod", required=True, metavar="ROD.toml", help="rod file (SI units)")
    add_vector(p, "--force", None, "tip force, world frame [N]", required=True)
    add_vector(p, "--moment", None, "tip moment about the tip point, world frame [N m]",
               required=True)
    add_vector(p, "--gravity", [0.0, 0.0, -9.81], "gravity [m/s^2]")
    p.add_argument("--points", type=int_at_least(2), default=50, metavar="N",
                   help="samples equally spaced in arc length, clamp to tip (>= 2)")
    p.add_argument("--elements", type=positive_int, default=None, metavar="N",
                   help=f"Exudyn elements (or Kirchhoff output knots) (default "
                        f"{DEFAULT_ELEMENTS} elements, {DEFAULT_KNOTS} knots)")
    p.add_argument("--solver", choices=("exudyn", "kirchhoff"), default="exudyn",
                   help="exudyn or kirchhoff")
    p.add_argument("-o", "--output", required=True, metavar="SHAPE.csv", help="output CSV")
    p.set_defaults(func=run)


def run(args) -> int:
    import io

    import numpy as np

    import sim
    from rodload import load_rod

    output = check_output_file(args.output, "-o", [("--rod", args.rod)])
    rod = load_rod(args.rod)
    say("simulate", f"solving with {args.solver} ...")
    # sim.SolverDidNotConverge is a rodload.DidNotConverge: exit status 5, nothing written
    eq = sim.solve_rod(rod, args.force, args.moment, args.gravity, solver=args.solver,
                       elements=args.elements)
    smp = eq.sample(args.points)
    table = np.column_stack([smp.s, smp.positions, smp.moments, smp.curvature,
                             smp.frames[:, :, 0], smp.frames[:, :, 1], smp.frames[:, :, 2]])
    text = io.StringIO()
    np.savetxt(text, table, delimiter=",", header=",".join(COLUMNS), comments="", fmt="%.12g")
    write_output(output, text.getvalue())
    tip = smp.positions[-1]
    say("simulate", f"wrote {output}: {args.points} points, clamp to tip, tip at "
                    f"({tip[0]:.4g}, {tip[1]:.4g}, {tip[2]:.4g}) m")
    return 0


def bench(quick: bool) -> list[dict]:
    """One static solve at the default discretisation, and a batch's solves per second.

    The load is a 3D wrench with self-weight on the paper's rod (L 0.26 m, r 0.5 mm):
    F = (0, -0.4, 0.3) N, M = (0.02, 0.01, -0.015) N m, g = (0, 0, -9.81) m/s^2. Wall-clock
    and CPU time are both reported: on a shared machine the wall clock includes waiting.
    """
    import time

    import numpy as np

    import sim
    from rodload import Rod

    rod = Rod(0.26, 0.0005, 81e9, 32e9, 2000.0)
    force = np.array([0.0, -0.4, 0.3])
    moment = np.array([0.02, 0.01, -0.015])
    repeats = 3 if quick else 10
    sim.solve_rod(rod, force, moment)  # warm-up (imports)
    times, cpu = [], []
    for _ in range(repeats):
        t0, c0 = time.perf_counter(), time.process_time()
        sim.solve_rod(rod, force, moment)
        times.append(time.perf_counter() - t0)
        cpu.append(time.process_time() - c0)
    rng = np.random.default_rng(0)
    batch = 5 if quick else 20
    t0 = time.perf_counter()
    for _ in range(batch):
        scale = rng.uniform(0.25, 1.0)
        sim.solve_rod(rod, scale * force * rng.uniform(0.5, 1.5, 3),
                      scale * moment * rng.uniform(0.5, 1.5, 3))
    rate = batch / (time.perf_counter() - t0)
    t0 = time.perf_counter()
    k_solves = 1 if quick else 3
    for _ in range(k_solves):
        sim.solve_rod(rod, force, moment, solver="kirchhoff")
    kirchhoff = (time.perf_counter() - t0) / k_solves
    return [
        {"name": f"exudyn solve, {sim.DEFAULT_ELEMENTS} elements, 3D wrench + weight (median)",
         "value": 1e3 * float(np.median(times)), "unit": "ms", "goal": "< 50 ms"},
        {"name": "  the same, CPU time of this process (median)",
         "value": 1e3 * float(np.median(cpu)), "unit": "ms", "goal": "< 50 ms on one core"},
        {"name": f"exudyn batch of {batch} random 3D wrenches + weight", "value": rate,
         "unit": "solves/s", "goal": "> 20 solves/s"},
        {"name": "kirchhoff shooting solve, same wrench", "value": 1e3 * kirchhoff,
         "unit": "ms", "goal": "(cross-check only)"},
    ]

