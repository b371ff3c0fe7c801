"""The model-mismatch study: its scenario keys, the estimator's rod models, its smoke version.

The smoke version (one 3D shape of the paper's rod, exact points) runs every method under one
mismatch at a time; each bound below states the value measured when it was set and why it
holds (a known answer where there is one).
"""

from pathlib import Path

import pytest

from scenarios import ScenarioError, load_scenario, scenario_paths
from scenarios._measure import measure_case, model_rod, truth_rod
from scenarios._report import flat_rows
from scenarios._scenario import case_hash
from scenarios.studies import StudyData
from scenarios.studies._common import write_csv
from scenarios.studies.model_mismatch import ModelMismatch, truth_mismatch

SCENARIO = Path(__file__).parents[1] / "scenarios" / "model_mismatch.toml"

BASE = """
title = "t"
rod = "rods/paper_sim.toml"
[[load]]
name = "a"
force = [0.0, 0.1, 0.0]
{extra}
[[measurement]]
kind = "exact"
"""


def write(tmp_path, text):
    path = tmp_path / "s.toml"
    path.write_text(text)
    (tmp_path / "rods").mkdir(exist_ok=True)
    src = Path(__file__).parents[1] / "scenarios" / "rods" / "paper_sim.toml"
    (tmp_path / "rods" / "paper_sim.toml").write_text(src.read_text())
    return path


def test_loads_without_imperfections_keep_their_keys():
    """Cases of the other studies hash as before: no new keys unless given."""
    for path in scenario_paths():
        if path.stem in ("model_mismatch", "stepped_rods"):  # both compare rod models
            continue
        if path.stem == "moving_rods":  # its loads are given their motion
            continue
        for case in load_scenario(path, smoke=True).cases:
            assert set(case["load"]) == {"name", "shape", "force", "moment", "mass"}
            assert "models" not in case


def test_imperfection_and_model_keys(tmp_path):
    extra = ('natural_curvature = [0.5, 0.0]\nmid_force = [0.0, 0.01, 0.0]\n'
             'clamp_stiffness = 2.0\n[[model]]\nname = "E -10 %"\nyoung_modulus_scale = 0.9\n'
             '[[model]]\nname = "dry"\nself_weight = false\n')
    s = load_scenario(write(tmp_path, BASE.format(extra=extra)))
    (case,) = s.cases
    assert case["load"]["natural_curvature"] == [0.5, 0.0]
    assert case["load"]["mid_force"] == [0.0, 0.01, 0.0]
    assert case["load"]["clamp_stiffness"] == 2.0
    assert [m["name"] for m in case["models"]] == ["E -10 %", "dry"]
    assert truth_rod(case).natural_curvature == (0.5, 0.0)
    rod, gravity = model_rod(case, case["models"][0])
    assert rod.natural_curvature == (0.0, 0.0)  # the laboratory's straight rod
    assert rod.young_modulus == pytest.approx(0.9 * truth_rod(case).young_modulus)
    assert rod.shear_modulus == pytest.approx(0.9 * truth_rod(case).shear_modulus)
    assert gravity == [0.0, 0.0, -9.81]
    assert model_rod(case, case["models"][1])[1] == [0.0, 0.0, 0.0]
    assert truth_mismatch({"force": [0.0, 0.1, 0.0], "imperfections": {
        "mid_force": [0.0, 0.01, 0.0]}}) == "mid-length force 10 %"


@pytest.mark.parametrize("extra, message", [
    ("clamp_stiffness = -1.0", r"load\[0\]\.clamp_stiffness: expected a number > 0"),
    ("natural_curvature = [0.5]", r"load\[0\]\.natural_curvature: expected a list of 2"),
    ('[[model]]\nname = "m"\nyoung = 1.0', r"model\[0\]: unknown key\(s\) \['young'\]"),
    ('[[model]]\nname = "m"\nself_weight = 1', r"model\[0\]\.self_weight: expected true or"),
    ('[[model]]\nyoung_modulus_scale = 0.9', r"model\[0\]\.name: missing"),
])
def test_bad_keys(tmp_path, extra, message):
    with pytest.raises(ScenarioError, match=message):
        load_scenario(write(tmp_path, BASE.format(extra=extra)))


@pytest.fixture(scope="module")
def smoke(tmp_path_factory):
    scenario = load_scenario(SCENARIO, smoke=True)
    stored = {case_hash(c): measure_case(c, cache_dir=None) for c in scenario.cases}
    rows, failures = flat_rows(scenario, stored)
    assert not failures
    out = tmp_path_factory.mktemp("mismatch")
    study, data = ModelMismatch(), StudyData(scenario, rows, failures)
    summary = study.summarise(data)
    tables = study.tables(data)
    for stem, table in tables.items():  # as the report writes them
        write_csv(out / f"{stem}.csv", table)
    study.figures(data, tables, out)
    text = "\n".join(study.results(data, summary, tables))
    return {"summary": summary["mismatch"], "text": text, "out": out, "rows": rows}


def force(smoke, label, method="kirchhoff"):
    return smoke["summary"]["kinds"]["exact"][label][method]["force_pct_mean"]


def moment(smoke, label, method="kirchhoff"):
    return smoke["summary"]["kinds"]["exact"][label][method]["moment_pct_mean"]


def test_smoke_every_method_on_the_same_shapes(smoke):
    # 4 ground truths x 3 models x 4 methods, every method on each case's one set of points
    assert len(smoke["rows"]) == 48
    cells = smoke["summary"]["kinds"]["exact"]
    assert len(cells) == 6  # the nominal pair and five single mismatches
    assert all(set(v) == {"kirchhoff", "paper", "bspline", "model"} for v in cells.values())
    assert (smoke["out"] / "model_mismatch.png").stat().st_size > 10_000
    # the columns in the report's method order
    assert "| mismatch | paper force / moment [%] | bspline force / moment [%] | kirchhoff " \
        "force / moment [%] | model force / moment [%] |" in smoke["text"]


def test_smoke_nominal_and_youngs_modulus(smoke):
    # measured 0.044 % (the method's discretisation on exact points)
    assert force(smoke, "no mismatch") < 0.1
    # the bending moments EI kappa scale with E, the self-weight term does not: an estimate
    # off by just under 10 % (measured 9.90 % force, 10.19 % moment)
    assert 9.0 < force(smoke, "model: E -10 %") < 10.5
    assert 9.0 < moment(smoke, "model: E -10 %") < 11.0


def test_smoke_unmodelled_loads(smoke):
    # no self-weight: the rod's weight (4.0e-3 N, distributed) against a 0.62 N tip force;
    # measured 1.05 %
    assert 0.5 < force(smoke, "model: no self-weight") < 2.1
    # a mid-length force of 30 % of the tip force enters the balance of every point before
    # it: measured 54.7 % force error
    assert 27 < force(smoke, "mid-length force 30 %") < 110
    # a natural curvature of 0.5 1/m: measured 1.14 % force, 8.45 % moment (EI kappa0 =
    # 2.0e-3 N m read as a bending load: 8 % of the 0.0245 N m tip moment)
    assert force(smoke, "natural curvature 0.5 1/m") < 2.3
    assert 4.2 < moment(smoke, "natural curvature 0.5 1/m") < 17


def test_smoke_compliant_clamp_does_not_reach_the_curvature_methods(smoke):
    # the curvature methods use the shape, not the clamp: a turned base changes only the
    # shape's own discretisation error and its pose under gravity (measured: kirchhoff 0.0033
    # percentage points, paper and bspline 2.5 % and 2.1 % of their nominal error)
    nominal, clamp = force(smoke, "no mismatch"), force(smoke, "clamp spring 2 N m/rad")
    assert abs(clamp - nominal) < 0.01
    for method in ("paper", "bspline"):
        nominal = force(smoke, "no mismatch", method)
        assert abs(force(smoke, "clamp spring 2 N m/rad", method) - nominal) < 0.05 * nominal
    # the model fit does use the clamp: a turned base is a misfit of the whole rod (measured
    # 32.5 % force error against 0.0013 % without the spring), and on the nominal pair it is
    # the most accurate method (its forward model is the truth's, up to Exudyn's 1e-5 of L)
    assert force(smoke, "clamp spring 2 N m/rad", "model") > 15
    assert force(smoke, "no mismatch", "model") < 0.01
    assert smoke["summary"]["trust"]["no mismatch"]["method"] == "model"
