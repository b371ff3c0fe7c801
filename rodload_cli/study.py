"""`rodload study`, `rodload report`, `rodload sweep`: the validation study and its report."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from rodload_cli._common import CliError, positive_int

STUDY_DESCRIPTION = """Run every study of scenarios/*.toml and write the report.

Cases already in the result store (computed by the same code) are reused; each new case is
stored as it finishes, so an interrupted study resumes where it stopped. Writes
OUT/study.md, OUT/summary.json and a PNG and a CSV per figure. A store that cannot be used
(damaged, read-only, a directory) is reported before any case is computed; an
infrastructure error (an unreadable file, a full disk, a rig that cannot be loaded) stops the
run and is not stored.
"""

REPORT_DESCRIPTION = """Rebuild the report from the result store alone (no computing).

Reads the store (read-only) and writes OUT/study.md, OUT/summary.json and the figures.

With --check REFERENCE.json it writes nothing: it computes the summary from the store and
compares every figure of REFERENCE.json (a summary.json: the committed reports/summary.json,
or a smoke report's) with it; exit status 0 when none moved beyond its tolerance, 6 with the
list of what moved and by how much (counts and words must be equal; a number may move by
1e-3 of itself, at least 1e-12, and a headline mean by at most a tenth of its seed-to-seed
spread; docs/study.md, "Regression check").
"""

SWEEP_DESCRIPTION = """Run one scenario file's cases into the result store (no report).

Cases already stored by the same code are reused; each new case is stored as it finishes.
"""

DEFAULT_STORE = Path(".rodload") / "results.sqlite"
DEFAULT_OUT = Path("reports")


def _common(p: argparse.ArgumentParser, *, run: bool = True) -> None:
    p.add_argument("--store", type=Path, default=DEFAULT_STORE,
                   help="SQLite result store")
    p.add_argument("--smoke", action="store_true",
                   help="the reduced versions of the studies (each file's [smoke] table)")
    if run:
        p.add_argument("--workers", type=positive_int, default=None,
                       help="worker processes of the local Dask cluster (default: the "
                            "machine's cores); 1 runs in this process without Dask")
        p.add_argument("--scheduler", metavar="ADDRESS", default=None,
                       help="address of an existing Dask scheduler (e.g. tcp://host:8786; "
                        "default none: a local cluster of --workers processes)")
        p.add_argument("--cache", type=Path, default=None,
                       help="shape and calibration cache (default: the folder 'cache' in the "
                            "store's folder, .rodload/cache for the default store)")
        p.add_argument("--no-progress", action="store_true", help="no progress bar")


def _report_options(p: argparse.ArgumentParser) -> None:
    p.add_argument("--out", type=Path, default=DEFAULT_OUT,
                   help=f"report folder (default {DEFAULT_OUT})")
    p.add_argument("--allow-partial", action="store_true",
                   help="write the report even if it covers less than the one in the folder "
                        "(cases not in the store, studies left out by --only, a smoke report "
                        "over a full one); without it such a report exits with status 4 and "
                        "writes nothing")


def register(sub) -> None:
    p = sub.add_parser("study", help="run every study (reusing stored results), write reports/",
                       description=STUDY_DESCRIPTION)
    _common(p)
    p.add_argument("--only", action="append", metavar="NAME",
                   help="only this study (a scenario file's stem; repeatable; default: "
                        "every study)")
    _report_options(p)
    p.set_defaults(func=run_study)

    p = sub.add_parser("report", help="rebuild reports/ from the result store (no computing)",
                       description=REPORT_DESCRIPTION)
    _common(p, run=False)
    p.add_argument("--only", action="append", metavar="NAME",
                   help="only this study (repeatable; default: every study)")
    _report_options(p)
    p.add_argument("--check", type=Path, default=None, metavar="REFERENCE.json",
                   help="compare the store's figures with this summary.json instead of "
                        "writing the report: exit 0, or 6 with what moved (default: write "
                        "the report)")
    p.add_argument("--rtol", type=float, default=None, metavar="R",
                   help="--check: the relative tolerance of a number (default 1e-3)")
    p.set_defaults(func=run_report)

    p = sub.add_parser("sweep", help="run one scenario file into the result store",
                       description=SWEEP_DESCRIPTION)
    p.add_argument("scenario", type=Path, help="scenario TOML file")
    _common(p)
    p.set_defaults(func=run_sweep)


def _check_only(only) -> list[str] | None:
    from scenarios import scenario_paths

    if not only:
        return None
    names = [p.stem for p in scenario_paths()]
    for name in only:
        if name not in names:
            raise CliError(f"--only: expected one of {names}, got {name!r}")
    return list(only)


def _sweep(cases, args, label: str):
    import functools

    from scenarios import (
        InfrastructureError,
        ResultStore,
        code_fingerprint,
        measure_case,
        prepare,
        prepare_items,
        run_cases,
    )

    cache = args.cache or args.store.parent / "cache"
    if cache.exists() and not cache.is_dir():
        raise CliError(f"--cache: {cache} is a file; expected a directory")
    # The slow (stereo) cases first, so that the workers finish together.
    cases = sorted(cases, key=lambda c: c["measurement"]["kind"] != "stereo")
    code = code_fingerprint()
    with ResultStore(args.store) as store:  # StoreError (exit 2) before any case is computed
        try:
            summary = run_cases(
                cases, store, functools.partial(measure_case, cache_dir=cache),
                workers=args.workers, scheduler=args.scheduler,
                prepare=functools.partial(prepare, cache_dir=cache),
                prepare_items=prepare_items(_not_stored(cases, store, code)), code=code,
                progress=not args.no_progress, label=label)
        except InfrastructureError as exc:
            raise CliError(str(exc)) from None
    print(f"rodload {label}: {summary.total} cases: {summary.skipped} reused, {summary.ok} ok, "
          f"{summary.failed} failed, {summary.errors} errors, {summary.seconds:.1f} s")
    return summary, code


def _not_stored(cases, store, code):
    from scenarios import case_hash

    done = store.done_keys(code)
    return [c for c in cases if case_hash(c) not in done]


def _status(summary, command: str) -> int:
    """0, or 6 when cases raised an unexpected error (stored as errors, recomputed next run)."""
    if not summary.errors:
        return 0
    from rodload import ExitStatus

    print(f"rodload {command}: {summary.errors} cases raised an error (stored as errors with "
          f"their reason, recomputed by the next run; the report counts them as failed)",
          file=sys.stderr, flush=True)
    return ExitStatus.UNRELIABLE


def _write_report(store_path: Path, args, only, readonly: bool = False) -> None:
    """Write the report with progress per study; a smaller report refused is exit 4."""
    import sys

    from scenarios import PartialReportRefused, ResultStore, write_report

    def progress(i: int, n: int, name: str) -> None:
        print(f"rodload {args.command}: report {i}/{n}: {name}", file=sys.stderr, flush=True)

    with ResultStore(store_path, readonly=readonly) as store:
        try:
            write_report(store, args.out, smoke=args.smoke, only=only, partial=args.allow_partial,
                         progress=None if getattr(args, "no_progress", False) else progress)
        except PartialReportRefused as exc:
            raise CliError(str(exc), status=4) from None


def run_study(args) -> int:
    import time

    from scenarios import load_scenario, scenario_paths

    only = _check_only(args.only)
    start = time.perf_counter()
    cases = []
    for path in scenario_paths():
        if only is None or path.stem in only:
            cases += load_scenario(path, smoke=args.smoke).cases
    summary, _ = _sweep(cases, args, "study")
    # The report covers every study (what --only left out is reported from the store).
    _write_report(args.store, args, None)
    total = time.perf_counter() - start
    print(f"rodload study: report written to {args.out}/study.md ({total:.1f} s in all)")
    return _status(summary, args.command)


def run_report(args) -> int:
    only = _check_only(args.only)
    if not args.store.exists():
        raise CliError(f"--store: no result store at {args.store}; run `rodload study` first")
    if args.check is not None:
        return _run_check(args, only)
    if args.rtol is not None:
        raise CliError("--rtol: only with --check")
    _write_report(args.store, args, only, readonly=True)
    print(f"rodload report: written to {args.out}/study.md")
    return 0


def _run_check(args, only) -> int:
    """`rodload report --check REFERENCE.json`: exit 0, or 6 with the figures that moved."""
    import json
    import math

    from scenarios import RTOL, ResultStore, check_summary, summary_from_store

    rtol = RTOL if args.rtol is None else args.rtol
    if not (math.isfinite(rtol) and rtol >= 0):
        raise CliError(f"--rtol: expected a relative tolerance >= 0, got {args.rtol}")
    try:
        reference = json.loads(args.check.read_text())
    except OSError as exc:
        raise CliError(f"--check: cannot read {args.check}: {exc.strerror or exc}") from None
    except ValueError as exc:
        raise CliError(f"--check: {args.check}: expected a summary.json, got {exc}") from None
    if not isinstance(reference, dict) or "coverage" not in reference:
        raise CliError(f"--check: {args.check}: expected a report's summary.json (with its "
                       f"'coverage'), got another JSON document")
    with ResultStore(args.store, readonly=True) as store:
        current, spreads = summary_from_store(store, smoke=args.smoke, only=only)
    if only:  # the studies asked for, without the whole report's coverage
        current.pop("coverage", None)
        reference = {k: v for k, v in reference.items() if k in current}
    moved, compared = check_summary(reference, current, spreads, rtol=rtol)
    spread = sum(1 for k in spreads if k.split(".", 1)[0] in reference)
    print(f"rodload report: checked {compared} figures of {args.check} against {args.store}"
          f"{' (smoke)' if args.smoke else ''}: {len(moved)} moved (tolerance: counts and "
          f"words equal, numbers within {rtol:g} of themselves, at least 1e-12; the "
          f"{spread} headline means with a measurable seed-to-seed spread also within a "
          f"tenth of it)")
    for m in moved:
        print(f"  moved: {m}")
    return 6 if moved else 0


def run_sweep(args) -> int:
    from scenarios import load_scenario

    scenario = load_scenario(args.scenario, smoke=args.smoke)
    summary, _ = _sweep(scenario.cases, args, f"sweep {scenario.name}")
    return _status(summary, args.command)


def bench(quick: bool) -> list[dict]:
    """Cases per second of a small noise sweep (shapes cached): in one process and on Dask."""
    import functools
    import tempfile
    import time

    from scenarios import ResultStore, load_scenario, measure_case, run_cases, scenario_paths

    path = next(p for p in scenario_paths() if p.stem == "sensitivity_noise_window")
    cases = [c for c in load_scenario(path).cases if c["load"]["name"] == "3d-2"
             and c["measurement"]["n_points"] == 50][: 40 if quick else 101]
    estimates = sum(len(c["estimators"]) for c in cases)
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        measure = functools.partial(measure_case, cache_dir=Path(tmp) / "cache")
        with ResultStore(Path(tmp) / "warm.sqlite") as store:   # solve the shape once
            run_cases(cases[:1], store, measure, workers=1, progress=False)
        times = {}
        for workers in (1, 2):
            with ResultStore(Path(tmp) / f"b{workers}.sqlite") as store:
                start = time.perf_counter()
                run_cases(cases, store, measure, workers=workers, progress=False)
                times[workers] = time.perf_counter() - start
    rows.append({"name": f"sweep: noisy 50-point cases per second, 1 process ({len(cases)} "
                         f"cases x {len(cases[0]['estimators'])} estimates)",
                 "value": len(cases) / times[1], "unit": "cases/s", "goal": ">= 5"})
    rows.append({"name": "sweep: estimates per second incl. noise, scoring, store (1 process)",
                 "value": estimates / times[1], "unit": "1/s", "goal": ">= 100"})
    rows.append({"name": "sweep: the same on a local Dask cluster of 2 workers (incl. start)",
                 "value": len(cases) / times[2], "unit": "cases/s", "goal": ">= 2"})
    return rows
