"""A small version of every study, end to end through the command line, with regression
thresholds on its headline numbers: a test here fails when an estimator (or the vision
pipeline) gets worse. The thresholds sit at about 1.5 to 2 times the values measured when
they were set (seeded, so the values are reproducible); see each comment."""

import json

import pytest

from rodload_cli.main import main
from scenarios import ResultStore, load_scenario, scenario_paths

STUDIES = [p.stem for p in scenario_paths()]


@pytest.fixture(scope="module")
def smoke(tmp_path_factory):
    root = tmp_path_factory.mktemp("smoke")
    args = ["--smoke", "--store", str(root / "r.sqlite"), "--out", str(root / "rep")]
    # In this process (warnings are errors here), the production path otherwise.
    status = main(["study", *args, "--workers", "1", "--cache", str(root / "cache"),
                   "--no-progress"])
    summary = json.loads((root / "rep" / "summary.json").read_text())
    return {"root": root, "args": args, "status": status, "summary": summary}


def methods(summary, study, label):
    return summary[study]["methods"][label]


def test_every_smoke_case_ran_without_error(smoke):
    assert smoke["status"] == 0
    total = sum(len(load_scenario(p, smoke=True).cases) for p in scenario_paths())
    with ResultStore(smoke["root"] / "r.sqlite") as store:
        assert store.count() == total
        rows = store.get(store.keys())
    assert {r["status"] for r in rows.values()} == {"ok"}, {
        r["reason"] for r in rows.values() if r["status"] != "ok"}
    for name in STUDIES:
        assert smoke["summary"][name]["failed_cases"] == 0, name


def test_report_files_are_written(smoke):
    rep = smoke["root"] / "rep"
    text = (rep / "study.md").read_text()
    assert "## Paper vs ours" in text
    for png in ("fig5_shapes", "fig6_wrench", "fig9_moments", "fig11_cantilevers",
                "fig12_c_s_shapes", "sensitivity", "vision_sensitivity", "singular"):
        assert (rep / f"{png}.png").stat().st_size > 10_000, png
        assert (rep / f"{png}.csv").exists() or png == "sensitivity", png
        assert f"({png}.png)" in text
    for name in STUDIES:
        assert (rep / f"{name}_cases.csv").exists()


def test_report_rebuilds_identically_without_recomputing(smoke):
    root = smoke["root"]
    with ResultStore(root / "r.sqlite") as store:
        before = {k: r["written"] for k, r in store.get(store.keys()).items()}
    first = (root / "rep" / "summary.json").read_text()
    assert main(["report", "--smoke", "--store", str(root / "r.sqlite"), "--out",
                 str(root / "rep")]) == 0
    assert (root / "rep" / "summary.json").read_text() == first
    with ResultStore(root / "r.sqlite") as store:
        assert {k: r["written"] for k, r in store.get(store.keys()).items()} == before


def test_fig5_exact_points(smoke):
    m = methods(smoke["summary"], "fig5_fig6_simulated_rods", "exact")
    # set at kirchhoff 0.0013 N / 8.4e-5 N m; paper 0.19 N (Eq. 11 in 3D); bspline 0.25 N (the
    # penalised spline; 0.27 N with FITPACK's)
    assert m["kirchhoff"]["force_mean_N"] < 0.004
    assert m["kirchhoff"]["moment_mean_Nm"] < 3e-4
    assert m["paper"]["force_mean_N"] < 0.3
    assert m["bspline"]["force_mean_N"] < 0.4
    # the default method is at or below the paper's own simulated numbers
    assert m["kirchhoff"]["force_mean_N"] <= 0.062
    assert m["kirchhoff"]["moment_mean_Nm"] <= 0.0044


def test_fig9_internal_moments(smoke):
    per = smoke["summary"]["fig9_internal_moments"]["internal_moments"]["noisy 20 um"]
    # set at kirchhoff 3.2 mN m mean; the Eq. (11) methods carry GJ tau t of noisy torsion:
    # paper 412 (literal frames), bspline 4.1 (the penalised spline; FITPACK's gave 200)
    assert per["kirchhoff"]["mean_mNm"] < 5.0
    assert per["kirchhoff"]["mean_mNm"] < per["paper"]["mean_mNm"]
    assert per["paper"]["mean_mNm"] < 650
    assert per["bspline"]["mean_mNm"] < 10


def test_fig11_cantilevers(smoke):
    exact = methods(smoke["summary"], "fig11_cantilevers", "exact")
    stereo = methods(smoke["summary"], "fig11_cantilevers", "stereo")
    # exact points: set at kirchhoff 0.055 %; paper 0.22 % (since the paper method runs on
    # the paper's literal frames, Eq. (14) torsion, without bias correction); bspline 0.36 %
    # (the penalised spline; 0.75 % with FITPACK's)
    assert exact["kirchhoff"]["force_mean_pct"] < 0.15
    assert exact["paper"]["force_mean_pct"] < 0.4
    assert exact["bspline"]["force_mean_pct"] < 0.75
    # stereo at half resolution (smoke): set at kirchhoff 2.0 % force, 5.2 % moment
    assert stereo["kirchhoff"]["force_mean_pct"] < 3.5
    assert stereo["kirchhoff"]["moment_mean_pct"] < 8.5
    assert stereo["kirchhoff"]["no_estimate"] == 0


def test_fig12_c_and_s_shapes(smoke):
    m = methods(smoke["summary"], "fig12_c_s_shapes", "noisy 20 um")
    # set at kirchhoff 5.1 % / 1.8 %; paper 63 %; bspline 58 % (66 % with FITPACK's spline)
    assert m["kirchhoff"]["force_mean_pct"] < 8
    assert m["kirchhoff"]["moment_mean_pct"] < 3
    assert m["paper"]["force_mean_pct"] < 95
    assert m["bspline"]["force_mean_pct"] < 100


def test_sensitivity_best_windows(smoke):
    best = smoke["summary"]["sensitivity_noise_window"]["best_window_50_points"]
    # set at: noise-free kirchhoff 0.015 % (k = 2); 20 um: 0.43 % (k = 5)
    assert best["0 um"]["kirchhoff"]["force_mean_pct"] < 0.05
    assert best["20 um"]["kirchhoff"]["force_mean_pct"] < 0.8
    assert best["20 um"]["kirchhoff"]["window"] >= best["0 um"]["kirchhoff"]["window"]


def test_vision_sensitivity(smoke):
    m = methods(smoke["summary"], "vision_sensitivity", "stereo")
    # set at kirchhoff 4.7 % force, 6.1 % moment (half resolution, 0 and 2 px calibration error)
    assert m["kirchhoff"]["force_mean_pct"] < 7.5
    assert m["kirchhoff"]["moment_mean_pct"] < 10


def test_singular_configurations_are_no_estimates(smoke):
    rates = {(r["load"], r["kind"], r["method"]): r["no_estimate_rate"]
             for r in smoke["summary"]["singular_configurations"]["no_estimate_rates"]}
    assert len(rates) == 3 * 2 * 3, "a singular case did not run (see the first test)"
    for method in ("paper", "bspline", "kirchhoff"):
        for kind in ("exact", "noisy"):
            assert rates[("straight-0.025%", kind, method)] == 1.0
            assert rates[("compression-0.5", kind, method)] == 1.0
            assert rates[("straight-2%", kind, method)] == 0.0


def test_cli_rejects_bad_input_with_status_2(tmp_path, capsys):
    bad = tmp_path / "bad.toml"
    bad.write_text('title = "x"\nrod = "rods/paper_sim.toml"\n[[load]]\nname = "a"\n'
                   '[[measurement]]\nkind = "exact"\nn_points = 3\n')
    assert main(["sweep", str(bad), "--store", str(tmp_path / "s.sqlite")]) == 2
    assert "measurement[0].n_points: expected a whole number >= 5, got 3" in \
        capsys.readouterr().err
    assert main(["study", "--only", "fig99"]) == 2
    assert "--only: expected one of" in capsys.readouterr().err
    assert main(["report", "--store", str(tmp_path / "none.sqlite")]) == 2
    assert "no result store" in capsys.readouterr().err


def test_sweep_command_runs_one_scenario_file(tmp_path):
    path = next(p for p in scenario_paths() if p.stem == "fig5_fig6_simulated_rods")
    store = tmp_path / "s.sqlite"
    assert main(["sweep", str(path), "--smoke", "--workers", "1", "--store", str(store),
                 "--cache", str(tmp_path / "c"), "--no-progress"]) == 0
    with ResultStore(store) as s:
        assert s.count() == len(load_scenario(path, smoke=True).cases)


def test_study_only_one_study_reports_the_others_as_not_run(tmp_path):
    # a fresh store holding one study: the report says what is missing instead of failing
    out = tmp_path / "rep"
    assert main(["study", "--smoke", "--only", "singular_configurations", "--workers", "1",
                 "--store", str(tmp_path / "s.sqlite"), "--cache", str(tmp_path / "c"),
                 "--out", str(out), "--no-progress"]) == 0
    text = (out / "study.md").read_text()
    assert "No results in the store for this study yet: run `rodload study --only " \
           "sensitivity_noise_window`." in text
    assert "(singular.png)" in text


def test_studies_render_without_writing_into_their_data(smoke, tmp_path):
    import copy

    from scenarios._report import load_study
    from scenarios.studies import STUDIES

    with ResultStore(smoke["root"] / "r.sqlite") as store:
        for study in STUDIES:
            data = load_study(study, store, smoke=True)
            summary = study.summarise(data)
            before = copy.deepcopy((summary, data.rows, data.failures))
            tables = study.tables(data)
            study.figures(data, tables, tmp_path)
            study.results(data, summary, tables)
            study.discussion(data, summary)
            study.comparison(summary)
            assert (summary, data.rows, data.failures) == before, study.name


def test_every_scenario_has_one_study_and_every_method_its_style():
    from scenarios import METHODS
    from scenarios.studies import COLOURS, LABELS
    from scenarios.studies import STUDIES as REGISTRY

    assert sorted(study.name for study in REGISTRY) == sorted(STUDIES)
    assert set(METHODS) <= set(COLOURS) and set(METHODS) <= set(LABELS)
