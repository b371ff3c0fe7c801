"""The coverage study: its summary module against hand-made rows, and its smoke version."""

from pathlib import Path

import numpy as np
import pytest
from scipy.stats import binomtest

from scenarios import load_scenario
from scenarios._measure import measure_case
from scenarios._report import flat_rows
from scenarios._scenario import case_hash
from scenarios.studies import StudyData
from scenarios.studies._common import write_csv
from scenarios.studies.coverage_noise import (
    COMPONENTS,
    CoverageNoise,
    coverage_summary,
    coverage_table,
    estimate_rows,
    wilson_interval,
)

SCENARIO = Path(__file__).parents[1] / "scenarios" / "coverage_noise.toml"


@pytest.mark.parametrize("hits, n", [(95, 100), (1190, 1260), (0, 20), (20, 20)])
def test_wilson_interval_matches_scipy(hits, n):
    ci = binomtest(hits, n).proportion_ci(confidence_level=0.95, method="wilson")
    np.testing.assert_allclose(wilson_interval(hits, n, z=1.959963984540054),
                               (ci.low, ci.high), rtol=1e-9, atol=1e-12)


def row(kind, noise, method, error, std, reliable=True, calibrated=True):
    truth = {"force": [1.0, 2.0, 3.0], "moment": [0.1, 0.2, 0.3]}
    wrench = np.r_[truth["force"], truth["moment"]] + np.asarray(error, float)
    return {"kind": kind, "noise": noise, "method": method, "ok": True, "load": "a", "seed": 0,
            "_truth": truth, "_est": {"force": wrench[:3].tolist(), "moment": wrench[3:].tolist(),
                                      "std": [std] * 6, "reliable": reliable,
                                      "calibrated": calibrated}}


def test_rows_inside_their_intervals_and_groups():
    rows = [row("noisy", 1e-5, "kirchhoff", [0.0] * 6, 0.1),  # inside
            row("noisy", 1e-5, "kirchhoff", [0.19] * 3 + [0.2] * 3, 0.1),  # 1.9 in, 2.0 out
            row("noisy", 0.0, "kirchhoff", [0.0] * 6, 0.1),  # no noise: left out
            row("exact", None, "kirchhoff", [0.0] * 6, 0.1),  # exact: left out
            row("stereo", None, "paper", [1.0] * 6, 0.1, reliable=False)]
    est = estimate_rows(rows)
    assert [e["group"] for e in est] == ["independent noise"] * 2 + ["stereo"]
    table = {(t["group"], t["method"], t["component"]): t for t in coverage_table(est)}
    assert table[("independent noise", "kirchhoff", "fx")]["coverage"] == 1.0
    assert table[("independent noise", "kirchhoff", "mx")]["coverage"] == 0.5
    assert table[("stereo", "paper", "fx")]["covered"] == 0
    assert table[("stereo", "paper", "fx")]["unflagged"] == 0
    summary = coverage_summary(rows)
    assert summary["independent noise"]["kirchhoff"]["estimates"] == 2
    assert summary["independent noise"]["kirchhoff"]["by_noise"]["10 um"]["mz"] == 0.5


@pytest.mark.slow
def test_smoke_study_coverage(tmp_path):
    scenario = load_scenario(SCENARIO, smoke=True)
    stored = {case_hash(c): measure_case(c, cache_dir=None) for c in scenario.cases}
    rows, failures = flat_rows(scenario, stored)
    assert not failures
    study, data = CoverageNoise(), StudyData(scenario, rows, failures)
    summary = study.summarise(data)
    tables = study.tables(data)
    for stem, table in tables.items():  # as the report writes them
        write_csv(tmp_path / f"{stem}.csv", table)
    assert study.figures(data, tables, tmp_path) == ["![coverage](coverage.png) ([table]"
                                                     "(coverage.csv))"]
    text = "\n".join(study.results(data, summary, tables))
    cells = summary["coverage"]["independent noise"]
    # 2 loads x 2 noise levels x 4 seeds, every method of rodload on the same points
    assert {m: c["estimates"] for m, c in cells.items()} == {
        "kirchhoff": 16, "paper": 16, "bspline": 16, "model": 16}
    # measured on this smoke set: kirchhoff 81 % to 88 % per component (the full study: 87 %
    # to 94 %, 1,260 estimates), paper 0 % except mz 50 % (its bias on 3D shapes), bspline 0 %
    # to 6 %. With 16 estimates a binomial 95 % has a standard deviation of 5 %: the bounds
    # say that kirchhoff's intervals hold most true values and paper's most do not
    assert min(cells["kirchhoff"]["coverage"].values()) >= 0.7
    # model: measured 75 % to 100 % per component (fy 75 %, 12 of 16)
    assert min(cells["model"]["coverage"].values()) >= 0.6
    assert max(cells["paper"]["coverage"].values()) <= 0.6
    assert not cells["bspline"]["calibrated"] and cells["bspline"]["unflagged"] == 0
    assert (tmp_path / "coverage.png").stat().st_size > 10_000
    lines = (tmp_path / "coverage.csv").read_text().splitlines()
    assert lines[0].startswith("group,method,noise,component,estimates,covered,coverage")
    assert len(lines) == 1 + 4 * len(COMPONENTS) * 3  # 4 methods, overall and two noise levels
    assert "| independent noise | kirchhoff | 16 |" in text
    assert "| independent noise | model | 16 |" in text
