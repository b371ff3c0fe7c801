import os
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import pytest

from scenarios import ResultStore, case_hash, run_cases

ROOT = Path(__file__).resolve().parent.parent

# A tiny measurement: the square of the case's number, slowly; numbers divisible by 7 fail
# with a reason, like a solver that did not converge. Every computation is logged.
SWEEP = textwrap.dedent("""
    import os, sys, time
    from scenarios import ResultStore, run_cases

    LOG = sys.argv[2]

    def measure(case):
        with open(LOG, "a") as f:
            f.write(case["name"] + "\\n")
        time.sleep(0.04)
        if case["x"] % 7 == 0:
            return {"status": "failed", "reason": "solver did not converge", "result": None}
        return {"status": "ok", "reason": None, "result": {"square": case["x"] ** 2}}

    cases = [{"study": "toy", "name": f"c{i}", "x": i} for i in range(int(sys.argv[3]))]
    with ResultStore(sys.argv[1]) as store:
        run_cases(cases, store, measure, workers=1, progress=False, code="toy-1")
""")

N = 60


def toy_cases(n=N):
    return [{"study": "toy", "name": f"c{i}", "x": i} for i in range(n)]


def run_script(tmp_path, n=N):
    script = tmp_path / "sweep.py"
    script.write_text(SWEEP)
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    return subprocess.Popen([sys.executable, str(script), str(tmp_path / "store.sqlite"),
                             str(tmp_path / "log.txt"), str(n)], env=env,
                            start_new_session=True)


def stored_rows(path):
    with ResultStore(path) as store:
        return store.get(store.keys())


def test_a_killed_sweep_resumes_and_stores_every_case_exactly_once(tmp_path):
    db = tmp_path / "store.sqlite"
    proc = run_script(tmp_path)
    deadline = time.monotonic() + 60
    while True:
        if db.exists():
            with ResultStore(db) as store:
                if store.count() >= 15:
                    break
        assert proc.poll() is None, "the sweep finished before it could be killed"
        assert time.monotonic() < deadline
        time.sleep(0.02)
    os.killpg(proc.pid, signal.SIGKILL)  # a real kill: no clean-up runs
    assert proc.wait(timeout=10) == -signal.SIGKILL
    before = stored_rows(db)
    assert 15 <= len(before) < N
    first_log = (tmp_path / "log.txt").read_text().split()

    # Resume in a new process, to the end.
    assert run_script(tmp_path).wait(timeout=120) == 0
    rows = stored_rows(db)
    cases = {case_hash(c): c for c in toy_cases()}
    assert set(rows) == set(cases)                      # every case stored ...
    with ResultStore(db) as store:                      # ... exactly once
        assert store.count() == N == len(store.keys())
    for key, row in rows.items():
        x = cases[key]["x"]
        if x % 7 == 0:
            assert (row["status"], row["reason"]) == ("failed", "solver did not converge")
        else:
            assert row["status"] == "ok" and row["result"] == {"square": x * x}
    # What was stored before the kill was not recomputed (same row, same write time) ...
    for key, row in before.items():
        assert rows[key]["written"] == row["written"]
    log = (tmp_path / "log.txt").read_text().split()
    second = log[len(first_log):]
    assert not {cases[k]["name"] for k in before} & set(second)
    # ... and the resumed run computed only the rest (at most the one killed mid-case twice).
    assert len(second) == N - len(before)
    assert len(log) - N <= 1


def test_stale_and_error_rows_are_recomputed_and_failed_rows_are_kept(tmp_path):
    calls = []

    def measure(case):
        calls.append(case["x"])
        if case["x"] == 3:
            raise RuntimeError("boom")
        if case["x"] == 4:
            return {"status": "failed", "reason": "singular", "result": None}
        return {"status": "ok", "reason": None, "result": {"x": case["x"]}}

    cases = toy_cases(6)
    with ResultStore(tmp_path / "s.sqlite") as store:
        summary = run_cases(cases, store, measure, workers=1, progress=False, code="v1")
        assert (summary.ok, summary.failed, summary.errors, summary.skipped) == (4, 1, 1, 0)
        row = store.get([case_hash(cases[3])])[case_hash(cases[3])]
        assert (row["status"], row["reason"]) == ("error", "RuntimeError: boom")
        calls.clear()
        summary = run_cases(cases, store, measure, workers=1, progress=False, code="v1")
        assert calls == [3] and summary.skipped == 5          # only the error row again
        calls.clear()
        run_cases(cases, store, measure, workers=1, progress=False, code="v2")
        assert sorted(calls) == list(range(6))                # new code: all stale
        assert store.count() == 6


def test_store_rejects_an_unknown_status(tmp_path):
    with ResultStore(tmp_path / "s.sqlite") as store, pytest.raises(
            ValueError, match=r"status: expected one of \['ok', 'failed', 'error'\], got 'meh'"):
        store.put("k", {"study": "toy"}, "meh")


def test_store_is_in_wal_mode(tmp_path):
    import sqlite3

    ResultStore(tmp_path / "s.sqlite").close()
    db = sqlite3.connect(tmp_path / "s.sqlite")
    assert db.execute("PRAGMA journal_mode").fetchone()[0] == "wal"
    db.close()
