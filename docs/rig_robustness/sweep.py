"""A seeded sweep of the rig-robustness cases, resumable, and its outcome table by feature.

    python docs/rig_robustness/sweep.py OUT.jsonl START STOP [--timeout S]
    python docs/rig_robustness/sweep.py OUT.jsonl --table

Each seed in [START, STOP) is drawn (`scenarios._measure_rigs.draw_case`), reconstructed and
scored (`measure_case`) at the drawn image size, and its row appended to OUT.jsonl; seeds
already there are skipped. A case that takes longer than the timeout (default 90 s) is
recorded as "timeout". ``--table`` prints the outcome table by feature of OUT.jsonl.
"""

import argparse
import json
import signal
import sys
import traceback
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[2]))

from scenarios._measure_rigs import OUTCOMES, draw_case, measure_case, outcome_table  # noqa: E402


class _Timeout(Exception):
    pass


def _alarm(*_):
    raise _Timeout


def sweep(out: Path, start: int, stop: int, timeout: int) -> None:
    """Measure the seeds [start, stop) not yet in `out`, appending a row each."""
    done = {json.loads(line)["seed"] for line in out.open()} if out.exists() else set()
    signal.signal(signal.SIGALRM, _alarm)
    for seed in range(start, stop):
        if seed in done:
            continue
        signal.alarm(timeout)
        try:
            row = measure_case(draw_case(seed))
        except _Timeout:
            row = {"seed": seed, "outcome": "timeout"}
        except Exception:  # noqa: BLE001 - a sweep records what broke and goes on
            row = {"seed": seed, "outcome": "error", "error": traceback.format_exc()[-600:]}
        signal.alarm(0)
        with out.open("a") as f:
            f.write(json.dumps(row, default=str) + "\n")


def table(out: Path) -> None:
    """Print the outcome table by feature of the rows in `out` (markdown)."""
    rows = [json.loads(line) for line in out.open()]
    other = [(r["seed"], r["outcome"]) for r in rows if "cameras" not in r]
    rows = [r for r in rows if "cameras" in r]
    print(f"not measured (timeout or error): {other}")
    print("| feature | value | cases | " + " | ".join(OUTCOMES) + " |")
    print("| --- | --- | --- |" + " --- |" * len(OUTCOMES))
    for t in outcome_table(rows):
        print(f"| {t['feature']} | {t['value']} | {t['cases']} | "
              + " | ".join(str(t[o]) for o in OUTCOMES) + " |")


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("out", type=Path)
    parser.add_argument("start", type=int, nargs="?")
    parser.add_argument("stop", type=int, nargs="?")
    parser.add_argument("--timeout", type=int, default=90)
    parser.add_argument("--table", action="store_true")
    args = parser.parse_args()
    if args.table:
        table(args.out)
    else:
        sweep(args.out, args.start, args.stop, args.timeout)
