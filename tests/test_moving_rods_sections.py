"""The moving-rods study's stepped group: a rod of sections in motion, summarised apart."""

from pathlib import Path

import pytest

import sim
from rodload import load_rod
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
from scenarios.studies import StudyData, flat_rows
from scenarios.studies.moving_rods import MovingRods

SCENARIO = Path("scenarios/moving_rods.toml")
ROD_DIR = Path("scenarios/rods").resolve()
STEPPED = load_rod(ROD_DIR / "stepped_three.toml")


def test_the_stepped_loads_get_only_their_own_measurement():
    sc = load_scenario(SCENARIO)
    stepped = [c for c in sc.cases if c["load"]["name"].startswith("stepped-")]
    assert len(stepped) == 3
    assert all(c["measurement"]["kind"] == "dynamic" and c["measurement"]["fps"] == 40.0
               for c in stepped)
    assert all(len(c["rod"]["section"]) == 3 for c in stepped)  # the rod file's sections
    uniform = [c for c in sc.cases if c not in stepped]
    assert all("section" not in c["rod"] for c in uniform)


def test_a_measurement_naming_an_unknown_load_is_refused(tmp_path):
    text = SCENARIO.read_text().replace('loads = ["stepped-sine-0.1", "stepped-sine-0.3"',
                                        'loads = ["stepped-sine-0.2", "stepped-sine-0.3"')
    bad = tmp_path / "bad.toml"
    bad.write_text(text.replace('"rods/', f'"{ROD_DIR}/'))
    with pytest.raises(ScenarioError, match=r"measurement\.loads: expected names of the "
                                            r"scenario's loads"):
        load_scenario(bad)
    bad.write_text(text.replace('"rods/', f'"{ROD_DIR}/').replace(
        'loads = ["stepped-sine-0.2", "stepped-sine-0.3", "stepped-sine-0.6"]', "loads = []"))
    with pytest.raises(ScenarioError, match=r"loads: expected a non-empty list of load names"):
        load_scenario(bad)


@pytest.fixture(scope="module")
def stepped_store(tmp_path_factory):
    """One stepped sine (0.3 f1, 40 fps, kirchhoff) in a store of its own."""
    tmp = tmp_path_factory.mktemp("moving_stepped")
    text = SCENARIO.read_text().replace('"rods/', f'"{ROD_DIR}/')
    head, _ = text.split("[smoke]")
    path = tmp / "moving_rods.toml"
    path.write_text(head + '[smoke]\nloads = ["stepped-sine-0.3"]\nmethods = ["kirchhoff"]\n\n'
                    '[[smoke.measurement]]\nkind = "dynamic"\nfps = 40.0\n'
                    'methods = ["kirchhoff"]\n')
    scenario = load_scenario(path, smoke=True)
    cache = tmp / "cache"
    with ResultStore(tmp / "s.sqlite") as store:
        run_cases(scenario.cases, store, lambda c: measure_case(c, cache_dir=cache),
                  workers=1, progress=False, prepare=lambda i: prepare(i, cache_dir=cache),
                  prepare_items=prepare_items(scenario.cases))
        stored = store.get([case_hash(c) for c in scenario.cases])
    return scenario, stored


def test_the_stepped_group_is_summarised_with_its_own_f1(stepped_store):
    scenario, stored = stepped_store
    rows, failures = flat_rows(scenario, stored)
    assert not failures and len(rows) == 1
    data = StudyData(scenario, rows, failures)
    study = MovingRods()
    summary = study.summarise(data)
    stepped = summary["moving_stepped"]
    assert summary["moving"]["f1"] is None  # no uniform load here
    f1 = float(sim.bending_frequencies(STEPPED, 1)[0])
    assert stepped["f1"] == pytest.approx(f1, rel=1e-12)
    assert stepped["loads"]["stepped-sine-0.3"]["frequency"] == pytest.approx(0.3 * f1)
    est = rows[0]["_est"]
    # the static shapes of the frames' wrenches, estimated with the sections: kirchhoff's
    # error on exact points of this stepped rod is 0.33 % (measured; twice that allowed)
    assert est["force_pct_static"] < 0.66
    assert rows[0]["_truth"]["rod_sections"] == 3
    tables = study.tables(data)
    assert {t["rod_sections"] for t in tables["moving_rods"]} == {3}
    text = "\n".join(study.discussion(data, summary))
    assert f"On the rod of 3 sections (f1 = {f1:.3g} 1/s" in text  # printed to 3 digits
    assert "kirchhoff at f / f1 = " in text
    lines = "\n".join(study.results(data, summary, tables))
    assert "The stepped group, the rod of 3 sections" in lines
    assert "| stepped-sine-0.3 | 0.3 |" in lines
