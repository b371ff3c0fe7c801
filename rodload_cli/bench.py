"""`rodload bench`: speed and memory figures, one section per part of the project.

Each part contributes ``bench(quick: bool) -> list[dict]`` in its command module; a row is
``{"name": str, "value": float, "unit": str, "goal": str}``. ``-o FILE`` writes the rows with
the machine they were measured on (JSON): the report cites such a file rather than timing
anything itself, so that the report does not change with the machine's load.
"""

from __future__ import annotations

import importlib
import json

SECTIONS = {
    "simulate": "rodload_cli.simulate",
    "estimate": "rodload_cli.estimate",
    "render": "rodload_cli.render",
    "vision": "rodload_cli.vision",
    "image": "rodload_cli.estimate_images",
    "track": "rodload_cli.track",
    "study": "rodload_cli.study",
}


def register(sub) -> None:
    p = sub.add_parser("bench", help="measure speed against the project's goals",
                       description=__doc__.split("\n\n")[0] + "\n\nPrints one row per "
                       "figure as it is measured (section, name, value, unit, goal), or the "
                       "rows as one JSON list with --json. Runs on one core (one BLAS thread).")
    p.add_argument("--only", choices=sorted(SECTIONS), action="append",
                   help="run only this section (repeatable; default: every section)")
    p.add_argument("--quick", action="store_true", help="fewer repetitions")
    p.add_argument("--json", action="store_true",
                   help="print the rows as one JSON list instead of the table")
    p.add_argument("-o", "--output", default=None, metavar="BENCH.json",
                   help="also write the rows and the machine they were measured on (JSON; "
                        "default none: the rows are only printed)")
    p.set_defaults(func=run)


def run(args) -> int:
    # One core, as the goals are stated: `rodload_cli.main` sets the threads to 1 before
    # numpy loads (`ONE_CORE_COMMANDS`); a caller that loaded numpy first keeps its own.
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
    if args.output:
        from pathlib import Path

        record = {"machine": machine(), "rows": rows}
        Path(args.output).write_text(json.dumps(record, indent=1) + "\n")
        print(f"rodload bench: wrote {args.output}", flush=True)
    return 0


def machine() -> dict:
    """What the figures were measured on: processor, cores, memory, Python and libraries."""
    import datetime
    import os
    import platform

    import numpy as np
    import scipy

    memory = None
    try:
        with open("/proc/meminfo") as fh:
            memory = fh.readline().split(":")[1].strip()
    except OSError:
        pass
    processor = platform.processor()
    try:
        with open("/proc/cpuinfo") as fh:
            names = [line.split(":", 1)[1].strip() for line in fh if line.startswith("model name")]
        processor = names[0] if names else processor
    except OSError:
        pass
    return {"processor": processor, "cores": os.cpu_count(), "memory": memory,
            "system": platform.platform(), "python": platform.python_version(),
            "numpy": np.__version__, "scipy": scipy.__version__,
            "load_average": list(os.getloadavg()) if hasattr(os, "getloadavg") else None,
            "date": datetime.datetime.now(datetime.UTC).strftime("%Y-%m-%d")}
