import json
import re

import pytest

from scenarios import (
    METHODS,
    ScenarioError,
    case_hash,
    load_scenario,
    scenario_paths,
)

BASE = """
title = "t"
rod = "rods/paper_sim.toml"
methods = ["paper", "kirchhoff"]
windows = [2, "default"]
seeds = 3

[[load]]
name = "a"
force = [0.0, 0.1, 0.0]

[[load]]
name = "b"
mass = 0.01

[[measurement]]
kind = "exact"

[[measurement]]
kind = "noisy"
n_points = [25, 50]
noise = [0.0, 1e-5]

[smoke]
loads = ["b"]
seeds = 1
"""

STUDIES = {"fig5_fig6_simulated_rods", "fig9_internal_moments", "fig11_cantilevers",
           "fig12_c_s_shapes", "sensitivity_noise_window", "vision_sensitivity",
           "singular_configurations", "coverage_noise", "model_mismatch", "stepped_rods",
           "rig_robustness", "moving_rods"}


def write(tmp_path, text, name="s.toml"):
    path = tmp_path / name
    path.write_text(text)
    return path


def test_expansion_is_the_product_of_loads_axes_and_seeds(tmp_path):
    s = load_scenario(write(tmp_path, BASE))
    # per load: exact (1 seed) + noisy n=25,50 x noise 0 (1 seed) + noise 1e-5 (3 seeds)
    assert len(s.cases) == 2 * (1 + 2 * (1 + 3))
    assert {c["seed"] for c in s.cases} == {0, 1, 2}
    noisy = [c for c in s.cases if c["measurement"]["kind"] == "noisy"
             and c["measurement"]["noise"] > 0]
    assert sorted({c["seed"] for c in noisy}) == [0, 1, 2]
    assert all(c["estimators"] == [["paper", 2], ["paper", None], ["kirchhoff", 2],
                                   ["kirchhoff", None]] for c in s.cases)
    assert len({case_hash(c) for c in s.cases}) == len(s.cases)


def test_bspline_has_no_window_and_runs_once(tmp_path):
    s = load_scenario(write(tmp_path, BASE.replace('["paper", "kirchhoff"]',
                                                   '["paper", "bspline"]')))
    assert s.cases[0]["estimators"] == [["paper", 2], ["paper", None], ["bspline", None]]


def test_hanging_mass_adds_its_weight_and_rod_comes_from_the_file(tmp_path):
    s = load_scenario(write(tmp_path, BASE))
    b = next(ld for ld in s.loads if ld["name"] == "b")
    assert b["force"] == pytest.approx([0.0, 0.0, -0.0981])
    assert s.rod == {"length": 0.26, "radius": 0.0005, "young_modulus": 81e9,
                     "shear_modulus": 32e9, "density": 2000.0}


def test_smoke_reduces_loads_and_seeds(tmp_path):
    s = load_scenario(write(tmp_path, BASE), smoke=True)
    assert {c["load"]["name"] for c in s.cases} == {"b"}
    assert len(s.cases) == 1 + 2 * 2


def test_case_hash_is_stable_and_content_addressed(tmp_path):
    a = load_scenario(write(tmp_path, BASE)).cases
    b = load_scenario(write(tmp_path, BASE, "other.toml")).cases
    # the study name (file stem) is part of a case
    assert case_hash(a[0]) != case_hash(b[0])
    again = load_scenario(write(tmp_path, BASE)).cases
    assert [case_hash(c) for c in a] == [case_hash(c) for c in again]
    changed = json.loads(json.dumps(a[0]))
    changed["seed"] += 1
    assert case_hash(changed) != case_hash(a[0])


@pytest.mark.parametrize(("edit", "message"), [
    (('title = "t"', ""), r"title: missing"),
    (('seeds = 3', 'seeds = 3\ncolour = "red"'), r"top level: unknown key\(s\) \['colour'\]"),
    (('methods = ["paper", "kirchhoff"]', 'methods = ["paper", "magic"]'),
     r"methods\[1\]: expected one of \['paper', 'bspline', 'kirchhoff', 'model', 'image'\], "
     r"got 'magic'"),
    (('kind = "exact"', 'kind = "stereo"\ncalibration_seed = -1'),
     r"measurement\[0\]\.calibration_seed: expected a whole number >= 0, got -1"),
    (("force = [0.0, 0.1, 0.0]", "force = [0.0, 0.1]"),
     r"load\[0\]\.force: expected a list of 3 numbers, got \[0\.0, 0\.1\]"),
    (('kind = "exact"', 'kind = "lidar"'),
     r"measurement\[0\]\.kind: expected one of \['exact', 'noisy', 'stereo', 'rig', "
     r"'dynamic', 'dynamic_images'\], got 'lidar'"),
    (("noise = [0.0, 1e-5]", "noise = [0.0, -1e-5]"),
     r"measurement\[1\]\.noise: expected a number >= 0.0, got -1e-05"),
    (("windows = [2, \"default\"]", "windows = [0]"),
     r"windows\[0\]: expected a whole number >= 1, got 0"),
    (('loads = ["b"]', 'loads = ["zz"]'),
     r"smoke\.loads\[0\]: expected one of the load names \['a', 'b'\], got 'zz'"),
    (('name = "b"', 'name = "a"'), r"load\[1\]\.name: expected a name not used"),
    (('rod = "rods/paper_sim.toml"', 'rod = "rods/nope.toml"'), r"rod: .*cannot read rod file"),
    (('kind = "exact"', 'kind = "exact"\nnoise = 1e-5'),
     r"measurement\[0\]: unknown key\(s\) \['noise'\]"),
    (('kind = "exact"', 'kind = "stereo"\nrig = "papr"'),
     r"measurement\[0\]\.rig: expected one of the rigs \['paper', 'biplane', 'trinocular'\]"
     r" or the path of a rig file \(\.toml\), got 'papr'"),
    (('kind = "exact"', 'kind = "stereo"\nrig = "no_such_rig.toml"'),
     r"measurement\[0\]\.rig: .*no_such_rig\.toml: cannot read rig file"),
])
def test_invalid_files_name_the_file_the_key_and_what_was_expected(tmp_path, edit, message):
    old, new = edit
    assert old in BASE
    path = write(tmp_path, BASE.replace(old, new, 1))
    with pytest.raises(ScenarioError, match=re.escape(str(path)) + ": " + message):
        load_scenario(path)


def test_a_rig_file_is_read_relative_to_the_scenario_and_checked(tmp_path):
    import sim

    (tmp_path / "my_rig.toml").write_text(sim.rig_to_toml(sim.load_rig("biplane")))
    text = BASE.replace('kind = "exact"', 'kind = "stereo"\nrig = ["paper", "my_rig.toml"]', 1)
    scenario = load_scenario(write(tmp_path, text))
    rigs = {c["measurement"]["rig"] for c in scenario.cases if c["measurement"]["kind"]
            == "stereo"}
    assert rigs == {"paper", str((tmp_path / "my_rig.toml").resolve())}
    (tmp_path / "my_rig.toml").write_text("[[camera]]\nname = 'a'\n")
    with pytest.raises(ScenarioError, match=r"measurement\[0\]\.rig: .*my_rig\.toml: expected"
                       r" two or more \[\[camera\]\] tables, got 1"):
        load_scenario(write(tmp_path, text))


def test_not_toml_is_reported(tmp_path):
    path = write(tmp_path, "title = ")
    with pytest.raises(ValueError, match=re.escape(str(path)) + r": not valid TOML"):
        load_scenario(path)


def test_every_study_file_loads_full_and_smoke():
    paths = scenario_paths()
    assert {p.stem for p in paths} == STUDIES
    for path in paths:
        full = load_scenario(path)
        smoke = load_scenario(path, smoke=True)
        assert set(full.methods) == set(METHODS), path.name
        assert 0 < len(smoke.cases) < len(full.cases), path.name


def test_sensitivity_study_has_the_asked_cells():
    s = load_scenario(next(p for p in scenario_paths() if p.stem == "sensitivity_noise_window"))
    noises = sorted({c["measurement"]["noise"] for c in s.cases})
    assert noises == [0.0, 5e-6, 1e-5, 2e-5, 5e-5, 1e-4]
    assert sorted({c["measurement"]["n_points"] for c in s.cases}) == [25, 50, 100, 200]
    windows = [e[1] for e in s.cases[0]["estimators"]]
    assert windows == [*range(1, 11), None, *range(1, 11), None]  # paper, bspline, kirchhoff,
    # model
    for noise in noises[1:]:
        cell = [c for c in s.cases if c["measurement"]["noise"] == noise
                and c["measurement"]["n_points"] == 50 and c["load"]["name"] == "3d-2"]
        assert len(cell) >= 20


def test_a_study_may_list_the_model_method_once_without_a_window(tmp_path):
    from scenarios._scenario import SCENARIO_DIR
    from scenarios._scenario import load_scenario as load

    src = (SCENARIO_DIR / "fig9_internal_moments.toml").read_text()
    path = tmp_path / "fig9_internal_moments.toml"
    path.write_text(src.replace('methods = ["paper", "bspline", "kirchhoff", "model", "image"]',
                                'methods = ["kirchhoff", "model"]'))
    (tmp_path / "rods").mkdir()
    for rod in (SCENARIO_DIR / "rods").glob("*.toml"):
        (tmp_path / "rods" / rod.name).write_text(rod.read_text())
    scenario = load(path)
    assert ["model", None] in scenario.cases[0]["estimators"]
    assert sum(e[0] == "model" for e in scenario.cases[0]["estimators"]) == 1


def test_the_uncertain_window_is_the_default_or_the_nearest_run():
    from rodload import DEFAULT_WINDOW
    from scenarios._measure import uncertain_window

    k = DEFAULT_WINDOW
    assert uncertain_window([["paper", w] for w in range(1, 11)] + [["model", None]]) == k
    assert uncertain_window([["kirchhoff", k - 2], ["kirchhoff", k + 1]]) == k + 1
    assert uncertain_window([["kirchhoff", k - 1], ["kirchhoff", k + 1]]) == k + 1  # a tie
    assert uncertain_window([["bspline", None], ["model", None]]) is None


def test_the_image_fit_runs_once_on_stereo_cases_only(tmp_path):
    text = BASE.replace('methods = ["paper", "kirchhoff"]',
                        'methods = ["kirchhoff", "image"]') + """
[[measurement]]
kind = "stereo"
calibration_seed = [0, 3]
seeds = 2
"""
    s = load_scenario(write(tmp_path, text))
    stereo = [c for c in s.cases if c["measurement"]["kind"] == "stereo"]
    points = [c for c in s.cases if c["measurement"]["kind"] != "stereo"]
    assert all(c["estimators"] == [["kirchhoff", 2], ["kirchhoff", None], ["image", None]]
               for c in stereo)
    assert all(["image", None] not in c["estimators"] for c in points) and points
    # calibration seeds are an axis (2 loads x 2 calibrations x 2 image seeds); seed 0 is
    # the key's absence, so that a case of the default calibration keeps its hash
    assert len(stereo) == 2 * 2 * 2
    assert sorted(c["measurement"].get("calibration_seed", 0) for c in stereo) == [0] * 4 + [3] * 4
    assert sum("calibration_seed" in c["measurement"] for c in stereo) == 4
    assert len({case_hash(c) for c in stereo}) == len(stereo)


def test_a_measurement_may_run_a_subset_of_the_methods(tmp_path):
    text = BASE + """
[[measurement]]
kind = "stereo"
methods = ["kirchhoff"]
"""
    s = load_scenario(write(tmp_path, text))
    stereo = [c for c in s.cases if c["measurement"]["kind"] == "stereo"]
    assert stereo and all(c["estimators"] == [["kirchhoff", 2], ["kirchhoff", None]]
                          for c in stereo)
    # the other measurements keep the scenario's methods, and the key is not in the case
    assert all(["paper", 2] in c["estimators"] for c in s.cases if c not in stereo)
    assert all("methods" not in c["measurement"] for c in s.cases)
    with pytest.raises(ScenarioError, match=r"measurement.methods: expected methods of the "
                       r"scenario's \['paper', 'kirchhoff'\], got \['model'\]"):
        load_scenario(write(tmp_path, BASE + '[[measurement]]\nkind = "exact"\n'
                                              'methods = ["model"]\n', "t.toml"))


def test_a_load_may_have_its_own_rod_and_a_model_may_be_the_uniform_rod():
    from rodload import rod_from_dict
    from scenarios._measure import model_rod, truth_rod
    from scenarios._scenario import SCENARIO_DIR

    scenario = load_scenario(SCENARIO_DIR / "stepped_rods.toml")
    by_load = {c["load"]["name"]: c for c in scenario.cases}
    three, tapered = by_load["three-1"], by_load["tapered-1"]
    assert len(three["rod"]["section"]) == 3 and "rod" not in three["load"]
    assert rod_from_dict(tapered["rod"]).sections[0].tapered
    rod = truth_rod(three)
    sections, uniform = three["models"]
    assert model_rod(three, sections)[0] == rod
    flat = model_rod(three, uniform)[0]
    assert flat.uniform and flat.bending_stiffness == pytest.approx(rod.mean_bending_stiffness)
    assert flat.mass == pytest.approx(rod.mass)
