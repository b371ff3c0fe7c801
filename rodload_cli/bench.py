"""`rodload bench`: speed and memory figures, one section per part of the project.

Each part contributes ``bench(quick: bool) -> list[dict]`` in its command module; a row is
``{"name": str, "value": float, "unit": str, "goal": str}``.
"""

from __future__ import annotations

import importlib
import json

SECTIONS = {
    "simulate": "rodload_cli.simulate",
    "estimate": "rodload_cli.estimate",
    "render": "rodload_cli.render",
    "vision": "rodload_cli.vision",
    "study": "rodload_cli.study",
}


def register(sub) -> None:
    p = sub.add_parser("bench", help="measure speed against the project's goals",
                       description=__doc__.split("\n\n")[0] + "\n\nPrints one row per "
                       "figure as it is measured (section, name, value, unit, goal), or the "
                       "rows as one JSON list with --json. Runs on one core (one BLAS thread).")
    p.add_argument("--only", choices=sorted(SECTIONS), action="append",
                   help="run only this section (repeatable)")
    p.add_argument("--quick", action="store_true", help="fewer repetitions")
    p.add_argument("--json", action="store_true",
                   help="print the rows as one JSON list instead of the table")
    p.set_defaults(func=run)


def run(args) -> int:
    import os

    # One core, as the goals are stated (set before numpy/BLAS load in the sections).
    for var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
        os.environ.setdefault(var, "1")
    rows = []
    for section in args.only or SECTIONS:
        try:
            module = importlib.import_module(SECTIONS[section])
        except ModuleNotFoundError:
            continue
        if hasattr(module, "bench"):
            for row in module.bench(args.quick):
                rows.append({"section": section, **row})
                if not args.json:
                    print(f"{section:9s} {row['name']:55s} {row['value']:12.4g} {row['unit']:10s}"
                          f" goal: {row.get('goal', '')}", flush=True)
    if args.json:
        print(json.dumps(rows, indent=2))
    return 0
