"""The moving-rods study: break-even interpolation, lag, scenario checks, a small store."""

import math
from pathlib import Path

import numpy as np
import pytest

from scenarios import (
    ResultStore,
    ScenarioError,
    case_hash,
    load_scenario,
    measure_case,
    prepare,
    prepare_items,
    run_cases,
)
from scenarios._measure_dynamic import _read, best_lag, frame_times
from scenarios.studies import StudyData, flat_rows
from scenarios.studies.moving_rods import MovingRods, break_even

SCENARIO = "scenarios/moving_rods.toml"


def test_break_even_interpolates_in_log_ratio():
    ratios, errors = [0.4, 0.1, 0.2], [8.0, 0.5, 2.0]  # any order
    one = break_even(ratios, errors, 1.0)
    assert one["status"] == "interpolated"
    assert one["ratio"] == pytest.approx(0.1 * 2 ** (1 / 3), rel=1e-12)
    five = break_even(ratios, errors, 5.0)
    assert five["ratio"] == pytest.approx(0.2 * math.sqrt(2), rel=1e-12)


def test_break_even_outside_the_range_and_missing_values():
    assert break_even([0.1, 0.3], [2.0, 3.0], 1.0) == {"ratio": 0.1,
                                                       "status": "below the range"}
    assert break_even([0.1, 0.3], [0.2, 0.4], 1.0) == {"ratio": None, "status": "not reached"}
    assert break_even([0.1, 0.3], [None, float("nan")], 1.0)["status"] == "no data"
    # a missing value is left out: the crossing between the neighbours
    got = break_even([0.1, 0.2, 0.4], [0.0, None, 2.0], 1.0)
    assert got["ratio"] == pytest.approx(0.2, rel=1e-12)


def test_break_even_refuses_bad_input():
    with pytest.raises(ValueError, match="errors: expected one per ratio"):
        break_even([0.1, 0.2], [1.0], 1.0)
    with pytest.raises(ValueError, match="ratios: expected numbers > 0"):
        break_even([0.0, 0.2], [1.0, 2.0], 1.0)


def test_best_lag_recovers_a_known_shift():
    f = 4.0
    t = np.linspace(0.0, 0.1, 9)
    def truth(x):
        return np.sin(2 * np.pi * f * x)
    assert best_lag(t, truth(t - 0.0123), truth, 0.05) == pytest.approx(0.0123, abs=1e-6)
    assert best_lag(t, truth(t + 0.004), truth, 0.05) == pytest.approx(-0.004, abs=1e-6)
    values = truth(t - 0.002)
    values[3] = np.nan  # a frame without an estimate is left out
    assert best_lag(t, values, truth, 0.05) == pytest.approx(0.002, abs=1e-6)
    assert best_lag(t[:2], truth(t[:2]), truth, 0.05) is None
    with pytest.raises(ValueError, match="bound: expected a number > 0"):
        best_lag(t, truth(t), truth, 0.0)


def test_frame_times_lie_on_a_common_grid():
    for fps, n in ((15.0, 4), (40.0, 10), (120.0, 30)):
        mids = frame_times(fps, 0.5 / fps, 0.5, 0.25)
        assert len(mids) == n
        assert np.allclose(mids * 120 - np.round(mids * 120), 0.0)
        assert mids[-1] + 0.25 / fps <= 0.75 + 1e-12


def test_scenario_expands_and_checks_the_motion(tmp_path):
    sc = load_scenario(SCENARIO)
    kinds = [c["measurement"]["kind"] for c in sc.cases]
    assert kinds.count("dynamic") == 21 and kinds.count("dynamic_images") == 6
    assert all(c["estimators"] == [["image", None]] for c in sc.cases
               if c["measurement"]["kind"] == "dynamic_images")
    text = Path(SCENARIO).read_text()
    bad = tmp_path / "bad.toml"
    bad.write_text(text.replace('kind = "sine", frequency_ratio = 0.3',
                                'kind = "wobble", frequency_ratio = 0.3'))
    with pytest.raises(ScenarioError, match=r"load\[2\]\.motion\.kind: expected one of"):
        load_scenario(bad)
    bad.write_text(text.replace('motion = { kind = "sine", frequency_ratio = 0.1, '
                                'force = [0.0, 0.0, -0.01] }', ""))
    with pytest.raises(ScenarioError, match=r"load\[1\]\.motion: expected a \[load\.motion\]"):
        load_scenario(bad)
    bad.write_text(text.replace('kind = "dynamic"\nfps', 'kind = "dynamic"\nn_points = 50\nfps'))
    with pytest.raises(ScenarioError, match=r"n_points: expected a count n with n - 1 "
                                            r"dividing 400"):
        load_scenario(bad)


def test_a_corrupt_cached_motion_is_not_read(tmp_path):
    path = tmp_path / "m.v1.npz"
    path.write_bytes(b"not an npz")
    path.with_suffix(".json").write_text('{"sha256": "0", "info": {}}')
    assert _read(path) is None
    assert _read(tmp_path / "missing.v1.npz") is None


@pytest.fixture(scope="module")
def small_store(tmp_path_factory):
    """The smoke form (one sine at 0.3 f1, 15 fps, kirchhoff) in a store of its own."""
    tmp = tmp_path_factory.mktemp("moving")
    scenario = load_scenario(SCENARIO, smoke=True)
    cache = tmp / "cache"
    with ResultStore(tmp / "s.sqlite") as store:
        run_cases(scenario.cases, store, lambda c: measure_case(c, cache_dir=cache),
                  workers=1, progress=False, prepare=lambda i: prepare(i, cache_dir=cache),
                  prepare_items=prepare_items(scenario.cases))
        stored = store.get([case_hash(c) for c in scenario.cases])
    return scenario, stored, cache


def test_the_summary_of_a_small_store(small_store):
    scenario, stored, _ = small_store
    rows, failures = flat_rows(scenario, stored)
    assert not failures
    summary = MovingRods().summarise(StudyData(scenario, rows, failures))["moving"]
    assert summary["f1"] == pytest.approx(13.1702, abs=1e-4)
    assert summary["frames"] == {"15.0": 4}
    load = summary["loads"]["sine-0.3"]
    assert load["ratio"] == 0.3 and load["frequency"] == pytest.approx(0.3 * summary["f1"])
    # f / f1 = 0.3 with zeta = 0.1: the response lags the load by
    # atan(2 zeta r / (1 - r^2)) / omega = 2.65 ms for a tip load on one mode
    lag = summary["lag_ms"]["kirchhoff"]["sine-0.3"]["15.0"]
    assert 1.0 < lag < 5.0
    row = next(r for r in rows if r["method"] == "kirchhoff")
    est = row["_est"]
    # the dynamic error is the mid-exposure error above the static shape's, frame by frame
    fr = est["frames"]
    for a, b, d in zip(fr["mid"]["force_pct"], fr["static"]["force_pct"],
                       fr["mid"]["dynamic_force_pct"], strict=True):
        assert d == pytest.approx(a - b)
    assert est["dynamic_force_pct_mid"] == pytest.approx(max(fr["mid"]["dynamic_force_pct"]))
    # one sine, one ratio: a break-even is below the range or not reached, never interpolated
    assert {b["status"] for b in summary["break_even"]} <= {"below the range", "not reached"}


def test_the_motion_is_simulated_once_and_read_back(small_store):
    scenario, _, cache = small_store
    from scenarios import _measure_dynamic as md

    case = scenario.cases[0]
    md._MOTIONS.clear()  # an earlier test of this process may hold it in memory
    first = md.simulate_motion(case, cache)
    md._MOTIONS.clear()
    again = md.simulate_motion(case, cache)  # from the disk cache
    assert again.info == first.info
    np.testing.assert_array_equal(again.positions, first.positions)
    assert len(list((cache / "motions").glob("*.npz"))) == 1


def test_a_lag_needs_frames_that_determine_it():
    from scenarios._measure_dynamic import lag_undetermined

    sine = {"kind": "sine"}
    assert lag_undetermined(sine, [0.0, 0.1, 0.2], 4.0) is None  # 0.2 s of a 0.25 s period
    assert "quarter" in lag_undetermined(sine, [0.0, 0.02, 0.04], 4.0)
    assert lag_undetermined(sine, [0.0, 0.1], 4.0) == "fewer than 3 frames"
    ramp = {"kind": "ramp", "start": 0.05, "duration": 0.1}
    assert lag_undetermined(ramp, [0.05, 0.1, 0.2], None) is None
    assert "ramp's start and end" in lag_undetermined(ramp, [0.05, 0.1, 0.15], None)


def test_the_section_states_f1_and_the_counts(small_store):
    scenario, stored, _ = small_store
    rows, failures = flat_rows(scenario, stored)
    data = StudyData(scenario, rows, failures)
    study = MovingRods()
    summary = study.summarise(data)
    lines = study.results(data, summary, study.tables(data))
    text = "\n".join(lines)
    assert "f1 = 13.2 1/s unloaded" in text  # 13.17 printed to 3 digits (PRINTED_DIGITS)
    assert "Frames per load: 4 at 15 fps" in text
    assert "| sine-0.3 | 0.3 |" in text


def test_one_mode_lag_and_the_discussion(small_store):
    from scenarios.studies.moving_rods import one_mode_lag

    # r = 0.5, zeta_l = 0.1: atan(0.1 / 0.75) / (2 pi 5 Hz)
    assert one_mode_lag(5.0, 10.0, 10.0, 0.1) == pytest.approx(
        1e3 * math.atan(0.1 / 0.75) / (2 * math.pi * 5.0), rel=1e-12)
    scenario, stored, _ = small_store
    rows, failures = flat_rows(scenario, stored)
    data = StudyData(scenario, rows, failures)
    study = MovingRods()
    text = "\n".join(study.discussion(data, study.summarise(data)))
    assert "kirchhoff at f / f1 = " in text
