import os
import sys

import cloudpickle
import numpy as np

from scenarios import ResultStore, case_hash, run_cases

# The workers are separate processes that cannot import this test module: ship it by value.
cloudpickle.register_pickle_by_value(sys.modules[__name__])


def measure(case):
    # A known answer: the least-squares slope of seeded points on a line of slope `a`.
    import time

    time.sleep(case.get("sleep", 0.0))
    rng = np.random.default_rng(case["seed"])
    x = np.linspace(0, 1, 50)
    y = case["a"] * x + rng.normal(0, 1e-3, x.size)
    slope = np.polyfit(x, y, 1)[0]
    if case["a"] < 0:
        return {"status": "failed", "reason": "negative slope", "result": None}
    return {"status": "ok", "reason": None, "result": {"slope": slope, "pid": os.getpid()}}


def test_sweep_on_a_local_dask_cluster_with_two_worker_processes(tmp_path):
    # 20 ms a case: the sweep outlasts a worker's first import, so both workers take cases
    cases = [{"study": "toy", "a": float(a), "seed": s, "sleep": 0.02}
             for a in range(-2, 20) for s in range(4)]
    with ResultStore(tmp_path / "s.sqlite") as store:
        summary = run_cases(cases, store, measure, workers=2, progress=False, code="t")
        rows = store.get(store.keys())
        assert store.count() == len(cases)
        again = run_cases(cases, store, measure, workers=2, progress=False, code="t")
    assert (summary.total, summary.ok, summary.failed, summary.errors) == (88, 80, 8, 0)
    assert again.skipped == 88 and again.ok == 0
    pids = set()
    for case in cases:
        row = rows[case_hash(case)]
        if case["a"] < 0:
            assert (row["status"], row["reason"]) == ("failed", "negative slope")
            continue
        assert abs(row["result"]["slope"] - case["a"]) < 5e-3
        pids.add(row["result"]["pid"])
    assert os.getpid() not in pids
    assert len(pids) == 2


def test_sweep_on_an_existing_scheduler_by_address(tmp_path):
    import logging

    from distributed import LocalCluster

    cases = [{"study": "toy", "a": float(a), "seed": 0} for a in range(6)]
    with LocalCluster(n_workers=1, threads_per_worker=1, processes=True,
                      dashboard_address=None, silence_logs=logging.ERROR,
                      scheduler_kwargs={"dashboard_address": ":0"}) as cluster, \
            ResultStore(tmp_path / "s.sqlite") as store:
        summary = run_cases(cases, store, measure, scheduler=cluster.scheduler_address,
                            progress=False, code="t")
        rows = store.get(store.keys())
    assert summary.ok == 6
    for case in cases:
        assert abs(rows[case_hash(case)]["result"]["slope"] - case["a"]) < 5e-3


def measure_cancelling_itself_once(case):
    # The first run of the case marked "cancel" cancels its own task on the scheduler, as Dask
    # does to every future of a client that lost its scheduler connection.
    from pathlib import Path

    from distributed import Future, get_client, get_worker

    marker = Path(case["marker"])
    if case.get("cancel") and not marker.exists():
        marker.write_text("cancelled once")
        key = get_worker().get_current_task()
        get_client().cancel([Future(key)], force=True)
        import time

        time.sleep(0.5)
    return measure(case)


def test_cases_cancelled_by_dask_are_sent_again_not_stored_as_errors(tmp_path):
    import logging

    from distributed import LocalCluster

    marker = str(tmp_path / "marker")
    cases = [{"study": "toy", "a": float(a), "seed": 0, "marker": marker, "cancel": a == 2}
             for a in range(6)]
    with LocalCluster(n_workers=1, threads_per_worker=1, processes=True,
                      dashboard_address=None, silence_logs=logging.CRITICAL,
                      scheduler_kwargs={"dashboard_address": ":0"}) as cluster, \
            ResultStore(tmp_path / "s.sqlite") as store:
        summary = run_cases(cases, store, measure_cancelling_itself_once,
                            scheduler=cluster.scheduler_address, progress=False, code="t")
        rows = store.get(store.keys())
    assert os.path.exists(marker)  # the cancellation happened
    assert (summary.ok, summary.errors) == (6, 0)
    assert {row["status"] for row in rows.values()} == {"ok"}
    for case in cases:
        assert abs(rows[case_hash(case)]["result"]["slope"] - case["a"]) < 5e-3
