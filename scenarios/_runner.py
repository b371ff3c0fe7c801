"""Run cases on Dask (or in this process) and write each result to the store as it finishes.

The client submits every case not yet stored, then writes each future's result to the
`ResultStore` as it completes (``distributed.as_completed``), so a killed sweep loses only
the cases that were running. A measurement function takes a case dict and returns
``{"status": "ok" | "failed", "reason": str | None, "result": dict}``; an exception it
raises is stored as status "error" (recomputed on the next run) and the sweep goes on.

An infrastructure error (an `InfrastructureError`, an `OSError` such as a full disk or an
unreadable file, a `MemoryError`, the store failing) is not a property of the case: it is
never stored; the sweep stops with `InfrastructureError` saying which case met it and why,
and the cases stored before it are kept. Cases that Dask cancels (a client that lost its
scheduler connection, as on a machine so loaded that an event loop stalls) are not stored
either: the sweep sends every case still out again, up to `_RESUBMITS` times, then stops
with `InfrastructureError`. Dask's worker processes ignore SIGINT, so Ctrl-C
stops the sweep in the client alone, with one line and no worker tracebacks.
"""

from __future__ import annotations

import contextlib
import hashlib
import logging
import os
import signal
import time
from collections.abc import Callable, Iterable
from concurrent.futures import CancelledError
from dataclasses import dataclass
from pathlib import Path

from scenarios._scenario import case_hash
from scenarios._store import ResultStore, StoreError

_ROOT = Path(__file__).resolve().parent.parent
# The code whose change makes stored results stale: estimator, simulator, measurement.
_FINGERPRINTED = ("rodload", "sim", "scenarios/_measure.py", "scenarios/_measure_truth.py",
                  "scenarios/_measure_stereo.py", "scenarios/_measure_images.py",
                  "scenarios/_measure_dynamic.py", "scenarios/_motion.py", "scenarios/_cases.py",
                  "scenarios/_geometry.py", "scenarios/_scores.py", "scenarios/_measure_rigs.py")


def code_fingerprint(paths: Iterable[str] = _FINGERPRINTED) -> str:
    """SHA-256 (16 hex digits) of the Python sources of the estimator, simulator and scoring.

    A stored row computed by other code is stale: `rodload study` recomputes it.
    """
    digest = hashlib.sha256()
    for rel in paths:
        base = _ROOT / rel
        files = [base] if base.is_file() else sorted(base.rglob("*.py"))
        for f in files:
            digest.update(str(f.relative_to(_ROOT)).encode())
            digest.update(f.read_bytes())
    return digest.hexdigest()[:16]


@dataclass(frozen=True)
class SweepSummary:
    """What a sweep did.

    Attributes
    ----------
    total : int
        Cases asked for.
    skipped : int
        Cases already stored (not recomputed).
    ok, failed, errors : int
        Cases computed in this sweep, by status.
    seconds : float
        Wall time of the sweep [s].
    """

    total: int
    skipped: int
    ok: int
    failed: int
    errors: int
    seconds: float


class InfrastructureError(Exception):
    """Something around the computation failed (a file, the disk, the store, a bad setting).

    Not a result of the case: never stored; it stops the sweep with its message.
    """


_INFRASTRUCTURE = (InfrastructureError, OSError, MemoryError, StoreError)
# Times a sweep sends its outstanding cases again after Dask cancelled them.
_RESUBMITS = 3


def run_one(measure: Callable[[dict], dict], case: dict) -> tuple[dict, float]:
    """Run one case, turning an unexpected exception into an "error" outcome.

    Returns the outcome ``{"status", "reason", "result"}`` and the run time [s]. An
    infrastructure error (`InfrastructureError`, `OSError`, `MemoryError`) gives status
    "infrastructure", which `run_cases` never stores.
    """
    start = time.perf_counter()
    try:
        outcome = measure(case)
    except _INFRASTRUCTURE as exc:
        outcome = {"status": "infrastructure", "reason": f"{type(exc).__name__}: {exc}",
                   "result": None}
    except Exception as exc:  # noqa: BLE001 - stored with its reason, the sweep goes on
        outcome = {"status": "error", "reason": f"{type(exc).__name__}: {exc}", "result": None}
    return outcome, time.perf_counter() - start


def _infrastructure(outcome) -> bool:
    """Whether `run_one` met an infrastructure error (a preparation returns None when done)."""
    return isinstance(outcome, dict) and outcome.get("status") == "infrastructure"


def _stop(what: str, outcome: dict, stored: int) -> InfrastructureError:
    return InfrastructureError(
        f"stopped: {what} met an infrastructure error, not a result of the case: "
        f"{outcome.get('reason')}; nothing of it was stored ({stored} case(s) stored before it "
        f"are kept); fix it and run again")


@contextlib.contextmanager
def _sigint_ignored():
    """SIGINT ignored while worker processes start, so that they inherit it ignored."""
    try:
        previous = signal.signal(signal.SIGINT, signal.SIG_IGN)
    except ValueError:  # not the main thread: nothing to do
        yield
        return
    try:
        yield
    finally:
        signal.signal(signal.SIGINT, previous)


def _progress(total: int, label: str, enabled: bool):
    from tqdm import tqdm

    return tqdm(total=total, desc=label, unit="case", disable=not enabled, dynamic_ncols=True,
                smoothing=0.05)


@contextlib.contextmanager
def _interrupt_at_safe_points():
    """Within: Ctrl-C (SIGINT) sets the event yielded instead of raising where it lands.

    The caller raises KeyboardInterrupt when it next looks. Outside the main thread, where
    Python delivers no signal, the event is never set and SIGINT keeps its handler.
    """
    import threading

    stop = threading.Event()
    if threading.current_thread() is not threading.main_thread():
        yield stop
        return
    previous = signal.signal(signal.SIGINT, lambda signum, frame: stop.set())
    try:
        yield stop
    finally:
        signal.signal(signal.SIGINT, previous)


def _local_cluster(workers: int):
    from distributed import Client, LocalCluster

    # One BLAS thread per worker process: the processes already fill the cores.
    for var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
        os.environ.setdefault(var, "1")
    # No dashboard; the scheduler's HTTP server on a free port (not 8787, which another
    # cluster on this machine may hold).
    # Worker processes log at CRITICAL only: a worker's heartbeat that meets the scheduler
    # already closed at the end of a sweep logs a traceback at ERROR, which is not news (a
    # case's own error reaches the client through its future).
    with _sigint_ignored():  # Ctrl-C is the client's to handle: no worker tracebacks
        cluster = LocalCluster(n_workers=workers, threads_per_worker=1, processes=True,
                               dashboard_address=None, silence_logs=logging.CRITICAL,
                               scheduler_kwargs={"dashboard_address": ":0"})
    return cluster, Client(cluster)


def run_cases(cases: list[dict], store: ResultStore, measure: Callable[[dict], dict], *,
              workers: int | None = None, scheduler: str | None = None,
              prepare: Callable | None = None, prepare_items: list | None = None,
              code: str | None = None, progress: bool = True,
              label: str = "sweep") -> SweepSummary:
    """Compute every case not yet in `store` and write each result as it finishes.

    Parameters
    ----------
    cases : list of dict
        Cases from `load_scenario(...).cases`; keyed by `case_hash`.
    store : ResultStore
    measure : callable
        ``measure(case) -> {"status", "reason", "result"}``; must be importable or picklable
        (it runs on the Dask workers).
    workers : int, optional
        Worker processes of the local cluster (default: this machine's cores). 1 without a
        scheduler runs everything in this process, without Dask (for debugging).
    scheduler : str, optional
        Address of an existing Dask scheduler ("tcp://host:8786"); `workers` is then ignored.
    prepare, prepare_items : optional
        ``prepare(item)`` is run for every item before the cases (e.g. solving each ground
        truth shape once into the shared cache, calibrating each rig once); its failures are
        left to the cases, which meet them again and store them with their reason.
    code : str, optional
        Code fingerprint stored with each row; rows of another fingerprint are recomputed.
    progress : bool
        Show a progress bar (cases done, failed, time left).
    label : str
        The progress bar's label.

    Returns
    -------
    SweepSummary

    Raises
    ------
    InfrastructureError
        A case or a preparation met an infrastructure error (see the module docstring); the
        cases stored before it are kept, it and the rest are not run.
    """
    start = time.perf_counter()
    keyed = {}
    for case in cases:
        keyed.setdefault(case_hash(case), case)
    done = store.done_keys(code)
    todo = {k: c for k, c in keyed.items() if k not in done}
    counts = {"ok": 0, "failed": 0, "error": 0}
    if not todo:
        return SweepSummary(len(keyed), len(keyed), 0, 0, 0, time.perf_counter() - start)

    def record(key: str, outcome: dict, seconds: float, bar) -> None:
        status = outcome.get("status", "error")
        if status == "infrastructure":
            raise _stop(f"case {key} ({todo[key].get('study')})", outcome, sum(counts.values()))
        if status not in counts:
            outcome = {"status": "error", "reason": f"measure returned status {status!r}"}
            status = "error"
        store.put(key, todo[key], status, outcome.get("result"), outcome.get("reason"),
                  seconds, code)
        counts[status] += 1
        bar.update(1)
        bar.set_postfix(failed=counts["failed"], errors=counts["error"], refresh=False)

    items = prepare_items or []
    if workers is None:
        workers = os.cpu_count() or 1
    if scheduler is None and workers == 1:
        with _progress(len(items), f"{label}: prepare", progress and bool(items)) as bar:
            for item in items:
                outcome, _ = run_one(prepare, item)
                if _infrastructure(outcome):
                    raise _stop(f"preparing {item.get('what', 'an item')}", outcome, 0)
                bar.update(1)
        with _progress(len(todo), label, progress) as bar:
            for key, case in todo.items():
                outcome, seconds = run_one(measure, case)
                record(key, outcome, seconds, bar)
    else:
        from distributed import Client, as_completed

        if scheduler is None:
            cluster, client = _local_cluster(workers)
        else:
            cluster, client = None, Client(scheduler)
        try:
            if items:
                with _progress(len(items), f"{label}: prepare", progress) as bar:
                    for future in as_completed(client.map(run_one, [prepare] * len(items),
                                                          items, pure=False)):
                        try:
                            outcome, _ = future.result()
                        except CancelledError:  # left to the cases, which prepare it again
                            outcome = None
                        if _infrastructure(outcome):
                            raise _stop("a preparation", outcome, 0)
                        bar.update(1)
            futures = {}
            rounds = 0

            def submit(keys) -> as_completed:
                # A new key per round: the scheduler may still hold a cancelled round's task
                for key in keys:
                    futures[client.submit(run_one, measure, todo[key],
                                          key=f"case-{key}-{rounds}", pure=False)] = key
                return as_completed(list(futures))

            results = submit(list(todo))
            with _progress(len(todo), label, progress) as bar, _interrupt_at_safe_points() as stop:
                while futures:
                    # Ctrl-C is taken here, between results: raised inside the client's
                    # machinery (a lock, its event loop) it could leave the close below hung
                    if stop.is_set():
                        raise KeyboardInterrupt
                    batch = results.next_batch(block=False)
                    if not batch:
                        time.sleep(0.05)
                        continue
                    cancelled = False
                    for future in batch:
                        if future not in futures:  # of a round already resubmitted
                            continue
                        try:
                            outcome, seconds = future.result()
                        except CancelledError:
                            cancelled = True
                            continue
                        except Exception as exc:  # noqa: BLE001 - a worker process died
                            outcome = {"status": "error",
                                       "reason": f"{type(exc).__name__}: {exc}"}
                            seconds = None
                        record(futures.pop(future), outcome, seconds, bar)
                    if cancelled:
                        # Dask cancels every future of a client that lost its scheduler
                        # connection (and some it never reports again): not the cases'
                        # doing, so nothing is stored and every case still out is sent again.
                        rounds += 1
                        if rounds > _RESUBMITS:
                            raise _stop(f"the Dask cluster (cases cancelled {rounds} times)",
                                        {"reason": "its futures were cancelled, e.g. the "
                                         "client lost its scheduler connection"},
                                        sum(counts.values()))
                        keys = list(futures.values())
                        client.cancel(list(futures))
                        futures.clear()
                        results = submit(keys)
        finally:
            # Closing while cases run (Ctrl-C, a stop) logs every cancelled task: not news.
            log = logging.getLogger("distributed")
            level = log.level
            log.setLevel(logging.CRITICAL)
            try:
                with contextlib.suppress(Exception):
                    client.close()
                    if cluster is not None:
                        cluster.close()
            finally:
                log.setLevel(level)
    return SweepSummary(len(keyed), len(keyed) - len(todo), counts["ok"], counts["failed"],
                        counts["error"], time.perf_counter() - start)
