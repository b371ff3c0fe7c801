"""`rodload simulate`: the ground-truth shape of a clamped rod under a tip wrench, as CSV.

Columns: s, x, y, z [m], mx, my, mz [N m] (internal moment of paper Eq. (4), world frame),
then the curvature vector ux, uy, uz [1/m] and the material frame d1 (tangent), d2, d3.
"""

from __future__ import annotations

from rodload_cli._common import CliError, add_vector, positive_int

COLUMNS = ("s", "x", "y", "z", "mx", "my", "mz", "ux", "uy", "uz",
           "d1x", "d1y", "d1z", "d2x", "d2y", "d2z", "d3x", "d3y", "d3z")


def register(sub) -> None:
    p = sub.add_parser("simulate", help="solve a clamped rod under a tip wrench and write CSV",
                       description=__doc__.splitlines()[0])
    p.add_argument("--rod", required=True, metavar="ROD.toml", help="rod file (SI units)")
    add_vector(p, "--force", None, "tip force, world frame [N]")
    add_vector(p, "--moment", None, "tip moment about the tip point, world frame [N m]")
    add_vector(p, "--gravity", [0.0, 0.0, -9.81], "gravity [m/s^2] (default 0 0 -9.81)")
    p.add_argument("--points", type=positive_int, default=50, metavar="N",
                   help="samples equally spaced in arc length, clamp to tip (default 50, >= 2)")
    p.add_argument("--elements", type=positive_int, default=None, metavar="N",
                   help="Exudyn elements (or Kirchhoff output knots); default the simulator's")
    p.add_argument("--solver", choices=("exudyn", "kirchhoff"), default="exudyn",
                   help="exudyn (default) or kirchhoff")
    p.add_argument("-o", "--output", required=True, metavar="SHAPE.csv", help="output CSV")
    p.set_defaults(func=run)


def run(args) -> int:
    import numpy as np

    import sim
    from rodload import load_rod

    if args.force is None or args.moment is None:
        missing = "--force FX FY FZ" if args.force is None else "--moment MX MY MZ"
        raise CliError(f"expected {missing} (three numbers)")
    if args.points < 2:
        raise CliError(f"--points: expected a whole number >= 2, got {args.points}")
    rod = load_rod(args.rod)
    # sim.SolverDidNotConverge is a rodload.DidNotConverge: main() exits 5 with its message
    eq = sim.solve_rod(rod, args.force, args.moment, args.gravity, solver=args.solver,
                       elements=args.elements)
    smp = eq.sample(args.points)
    table = np.column_stack([smp.s, smp.positions, smp.moments, smp.curvature,
                             smp.frames[:, :, 0], smp.frames[:, :, 1], smp.frames[:, :, 2]])
    try:
        np.savetxt(args.output, table, delimiter=",", header=",".join(COLUMNS), comments="",
                   fmt="%.12g")
    except OSError as exc:
        raise CliError(f"cannot write {args.output}: {exc.strerror}") from None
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

