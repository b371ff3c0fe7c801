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
                "fig12_c_s_shapes", "sensitivity", "vision_sensitivity", "singular", "coverage",
                "model_mismatch"):
        assert (rep / f"{png}.png").stat().st_size > 10_000, png
        assert (rep / f"{png}.csv").exists() or png == "sensitivity", png
        assert f"({png}.png)" in text
    for name in STUDIES:
        assert (rep / f"{name}_cases.csv").exists()


def test_every_figure_fits_a_laptop_screen(smoke):
    """At most 1,600 px wide at the saved resolution (docs/study.md, "Figures")."""
    import struct

    for png in sorted((smoke["root"] / "rep").glob("*.png")):
        width, height = struct.unpack(">II", png.read_bytes()[16:24])
        assert 400 <= width <= 1600 and 300 <= height <= 1400, (png.name, width, height)


REPORT_TEXT = ("study.md", "summary.json", "*.csv")


def report_files(folder):
    """The report's text files (study.md, summary.json, every CSV) by name: their bytes."""
    return {p.name: p.read_bytes() for pattern in REPORT_TEXT for p in folder.glob(pattern)}


def test_report_rebuilds_identically_without_recomputing(smoke):
    root = smoke["root"]
    with ResultStore(root / "r.sqlite") as store:
        before = {k: r["written"] for k, r in store.get(store.keys()).items()}
    first = report_files(root / "rep")
    assert main(["report", "--smoke", "--store", str(root / "r.sqlite"), "--out",
                 str(root / "rep")]) == 0
    assert report_files(root / "rep") == first
    with ResultStore(root / "r.sqlite") as store:
        assert {k: r["written"] for k, r in store.get(store.keys()).items()} == before


def test_study_twice_gives_a_byte_identical_report(smoke, tmp_path):
    # the second run reuses every case: a report that timed anything would differ
    root = smoke["root"]
    assert main(["study", "--smoke", "--store", str(root / "r.sqlite"), "--out",
                 str(tmp_path / "again"), "--workers", "1", "--cache", str(root / "cache"),
                 "--no-progress"]) == 0
    first, again = report_files(root / "rep"), report_files(tmp_path / "again")
    assert {"study.md", "summary.json"} <= set(first)
    assert again == first
    text = first["study.md"].decode()
    for timed in ("wall time", "Hz", "time_median", "seconds"):
        assert timed not in text, timed


@pytest.mark.slow
def test_study_from_an_empty_store_gives_the_same_report(smoke, tmp_path):
    # every case computed again (shapes and calibrations from the cache): the same bytes
    root = smoke["root"]
    assert main(["study", "--smoke", "--store", str(tmp_path / "fresh.sqlite"), "--out",
                 str(tmp_path / "fresh"), "--workers", "1", "--cache", str(root / "cache"),
                 "--no-progress"]) == 0
    assert report_files(tmp_path / "fresh") == report_files(root / "rep")


def _copy_report(smoke, tmp_path):
    import shutil

    rep = tmp_path / "rep"
    shutil.copytree(smoke["root"] / "rep", rep)
    return rep


def _store_without(smoke, tmp_path, study):
    """A copy of the smoke store without the rows of one study."""
    import sqlite3

    with ResultStore(smoke["root"] / "r.sqlite") as store:
        rows = store.get(store.keys())
    path = tmp_path / "partial.sqlite"
    with ResultStore(path) as partial:
        for key, row in rows.items():
            if row["case"]["study"] != study:
                partial.put(key, row["case"], row["status"], row["result"], row["reason"],
                            row["seconds"], row["code"])
    with sqlite3.connect(path) as db:
        assert db.execute("SELECT COUNT(*) FROM results WHERE study = ?", (study,)
                          ).fetchone()[0] == 0
    return path


def test_report_refuses_to_replace_a_report_with_a_partial_one(smoke, tmp_path, capsys):
    rep = _copy_report(smoke, tmp_path)
    before = report_files(rep)
    partial = _store_without(smoke, tmp_path, "fig11_cantilevers")
    args = ["report", "--smoke", "--store", str(partial), "--out", str(rep)]
    assert main(args) == 4
    err = capsys.readouterr().err
    assert "not replacing the report in" in err and "are not in the store" in err, err
    assert "--allow-partial" in err and "--out DIR" in err
    assert report_files(rep) == before
    # --only leaves studies out: refused too
    assert main(["report", "--smoke", "--store", str(smoke["root"] / "r.sqlite"), "--out",
                 str(rep), "--only", "singular_configurations"]) == 4
    assert "it leaves out fig5_fig6_simulated_rods" in capsys.readouterr().err
    assert report_files(rep) == before
    # into another folder it is written, and says that it is partial
    assert main(["report", "--smoke", "--store", str(partial), "--out",
                 str(tmp_path / "elsewhere")]) == 0
    assert "**Partial report**" in (tmp_path / "elsewhere" / "study.md").read_text()
    # with --allow-partial it replaces the report, and says so
    assert main([*args, "--allow-partial"]) == 0
    summary = json.loads((rep / "summary.json").read_text())
    assert summary["coverage"]["complete"] is False
    assert summary["fig11_cantilevers"]["missing_cases"] == summary["fig11_cantilevers"]["cases"]
    assert "**Partial report**" in (rep / "study.md").read_text()


def test_a_smoke_report_does_not_replace_a_full_one(smoke, tmp_path, capsys):
    rep = _copy_report(smoke, tmp_path)
    summary = json.loads((rep / "summary.json").read_text())
    summary["coverage"]["smoke"] = False  # as if the folder held the full study's report
    (rep / "summary.json").write_text(json.dumps(summary))
    before = report_files(rep)
    assert main(["report", "--smoke", "--store", str(smoke["root"] / "r.sqlite"), "--out",
                 str(rep)]) == 4
    assert "it is a smoke report and the folder holds a full one" in capsys.readouterr().err
    assert report_files(rep) == before


def test_estimates_on_points_the_reconstruction_flagged_count_as_flagged(smoke, tmp_path):
    # a stereo case whose reconstruction said "unreliable": every estimate on its points is
    # counted flagged (as `rodload estimate` exits 6 on such a points file), with the reason;
    # the image fit's not (it does not estimate from them)
    import shutil

    store_path = tmp_path / "flagged.sqlite"
    shutil.copy(smoke["root"] / "r.sqlite", store_path)
    with ResultStore(store_path) as store:
        rows = store.get(store.keys())
        key = sorted(k for k, r in rows.items() if r["case"]["study"] == "fig11_cantilevers"
                     and r["case"]["measurement"]["kind"] == "stereo")[0]
        row = rows[key]
        result = row["result"]
        result["measurement"] = {**result["measurement"], "reliable": False,
                                 "flags": ["view right: reprojection RMS 3 px"]}
        store.put(key, row["case"], "ok", result, None, row["seconds"], row["code"])
    out = tmp_path / "rep"
    assert main(["report", "--smoke", "--store", str(store_path), "--out", str(out)]) == 0
    before = smoke["summary"]["fig11_cantilevers"]["methods"]["stereo"]
    after = json.loads((out / "summary.json").read_text())["fig11_cantilevers"]["methods"]
    for method, h in after["stereo"].items():  # the case's estimate is flagged now
        if method == "image":  # it estimates from the images, not those points: its own verdict
            assert h["flagged"] == before[method]["flagged"]
            continue
        assert h["flagged"] >= max(1, before[method]["flagged"]), method
    two_stage = [m for m in before if m != "image"]  # the methods that take the points
    assert sum(after["stereo"][m]["flagged"] for m in two_stage) > sum(
        before[m]["flagged"] for m in two_stage) or all(
        before[m]["flagged"] == before[m]["estimates"] for m in two_stage)
    text = (out / "fig11_cantilevers_cases.csv").read_text()
    assert "the points are flagged unreliable by the reconstruction: view right: " \
           "reprojection RMS 3 px" in text


def test_study_with_failed_cases_says_so_in_its_verdicts(smoke, tmp_path):
    # one of the two stereo cantilever cases failed: its rows may not read "at or below"
    import shutil

    store_path = tmp_path / "failed.sqlite"
    shutil.copy(smoke["root"] / "r.sqlite", store_path)
    with ResultStore(store_path) as store:
        rows = store.get(store.keys())
        stereo = sorted(k for k, r in rows.items() if r["case"]["study"] == "fig11_cantilevers"
                        and r["case"]["measurement"]["kind"] == "stereo")
        assert len(stereo) == 2
        row = rows[stereo[0]]
        store.put(stereo[0], row["case"], "failed", None, "vision failure: made for the test",
                  row["seconds"], row["code"])
    out = tmp_path / "rep"
    assert main(["report", "--smoke", "--store", str(store_path), "--out", str(out)]) == 0
    text = (out / "study.md").read_text()
    lines = [ln for ln in text.splitlines() if ln.startswith("| Fig. 11")
             and "stereo points" in ln]
    assert len(lines) == 4, lines
    for line in lines:
        assert "| 1 of 2 |" in line, line
        assert "at or below the paper |" not in line.replace("estimated: at or below", ""), line
        assert "not shown: 1 of 2 cases without an estimate" in line or "above the paper" in line
    exact = [ln for ln in text.splitlines() if ln.startswith("| Fig. 11") and "exact" in ln]
    assert all(ln.endswith("| at or below the paper |") for ln in exact), exact
    summary = json.loads((out / "summary.json").read_text())
    assert summary["fig11_cantilevers"]["cases_by_label"]["stereo"] == {"cases": 2, "failed": 1}
    assert "1 of 2 cases failed" in text
    assert (out / "fig11_cantilevers_failed.csv").exists()
    # the failed case run again: the next report in the same folder lists no failures
    with ResultStore(store_path) as store:
        store.put(stereo[0], row["case"], "ok", row["result"], None, row["seconds"], row["code"])
    assert main(["report", "--smoke", "--store", str(store_path), "--out", str(out)]) == 0
    assert not (out / "fig11_cantilevers_failed.csv").exists()


def test_a_vision_level_on_fewer_cases_says_so():
    from scenarios.studies.vision_sensitivity import VisionSensitivity, factor_table, fewer_cases

    def row(load, resolution, method, force):
        return {"load": load, "kind": "stereo", "pixel_noise": None, "blur": None,
                "resolution": resolution, "stereo_angle": None, "calibration_error": 0.0,
                "rig": "paper", "method": method, "ok": True, "force_pct": force,
                "moment_pct": force, "point_rms": 1e-5}

    rows = [row(load, res, m, 1.0) for load in ("planar-1", "3d-2") for res in (0.5, 1.0)
            for m in ("paper", "bspline", "kirchhoff")]
    rows = [r for r in rows if not (r["load"] == "planar-1" and r["resolution"] == 0.5)]
    failures = [{**row("planar-1", 0.5, None, None), "status": "failed", "reason": "x"}]
    table = factor_table(rows, failures)
    few = fewer_cases(table)
    assert [(t["factor"], t["level"], t["estimates"], t["cases"]) for t in few] == [
        ("resolution", 0.5, 1, 2)]
    assert few[0]["failed_loads"] == "planar-1"

    class Data:
        pass

    text = "\n".join(VisionSensitivity().results(Data(), {}, {"vision_sensitivity": table}))
    assert "**Levels resting on fewer cases than the others** (2 estimates of `kirchhoff` " \
           "elsewhere): resolution 0.5: 1 of 2 (failed: planar-1)" in text


def test_report_cites_the_benchmark_file_and_times_nothing_itself(smoke, tmp_path):
    rep = _copy_report(smoke, tmp_path)
    assert "no benchmark file" in (rep / "study.md").read_text()
    machine = {"processor": "Test CPU 3000", "cores": 2, "python": "3.12.0", "date": "2026-12-15"}
    rows = [{"section": "estimate", "name": f"estimate {m}: single shape, n = 50",
             "value": v, "unit": "us cpu", "goal": "<= 1000 us"}
            for m, v in (("paper", 500.0), ("bspline", 2000.0), ("kirchhoff", 250.0),
                         ("model", 20000.0))]
    (rep / "bench.json").write_text(json.dumps({"machine": machine, "rows": rows}))
    assert main(["report", "--smoke", "--store", str(smoke["root"] / "r.sqlite"), "--out",
                 str(rep)]) == 0
    text = (rep / "study.md").read_text()
    # 1e6 / 500 us = 2000 Hz, 500 Hz, 4000 Hz, 50 Hz against the paper's 37 Hz; the image
    # fit's column empty (no row of it in this bench file)
    assert ("| estimation rate, one 50-point shape, one core (bench.json) | Hz |  | 37 | "
            "2e+03 | 500 | 4e+03 | 50 |  | faster |") in text
    assert "measured on: processor Test CPU 3000, cores 2, python 3.12.0, date 2026-12-15" \
        in text


def test_fig5_exact_points(smoke):
    m = methods(smoke["summary"], "fig5_fig6_simulated_rods", "exact")
    # set at kirchhoff 0.0013 N / 8.4e-5 N m; paper 0.19 N (Eq. 11 in 3D); bspline 0.25 N (the
    # GCV smoothing spline; Eq. 11's model error in 3D, as for paper)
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
    # paper 412 (literal frames), bspline 12.8 (the GCV smoothing spline, 3 seeds: its noisy
    # torsion where the curvature vanishes at the tip)
    assert per["kirchhoff"]["mean_mNm"] < 5.0
    assert per["kirchhoff"]["mean_mNm"] < per["paper"]["mean_mNm"]
    assert per["paper"]["mean_mNm"] < 650
    assert per["bspline"]["mean_mNm"] < 25


def test_fig11_cantilevers(smoke):
    exact = methods(smoke["summary"], "fig11_cantilevers", "exact")
    stereo = methods(smoke["summary"], "fig11_cantilevers", "stereo")
    # exact points: set at kirchhoff 0.055 %; paper 0.22 % (since the paper method runs on
    # the paper's literal frames, Eq. (14) torsion, without bias correction); bspline 0.12 %
    # (the GCV smoothing spline)
    assert exact["kirchhoff"]["force_mean_pct"] < 0.15
    assert exact["paper"]["force_mean_pct"] < 0.4
    assert exact["bspline"]["force_mean_pct"] < 0.25
    # stereo at half resolution (smoke): set at kirchhoff 2.0 % force, 5.2 % moment
    assert stereo["kirchhoff"]["force_mean_pct"] < 3.5
    assert stereo["kirchhoff"]["moment_mean_pct"] < 8.5
    assert stereo["kirchhoff"]["no_estimate"] == 0


def test_fig12_c_and_s_shapes(smoke):
    m = methods(smoke["summary"], "fig12_c_s_shapes", "noisy 20 um")
    # set at kirchhoff 5.1 % / 1.8 %; paper 63 %; bspline 58 % (the GCV smoothing spline)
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
    assert len(rates) == 3 * 2 * 4, "a singular case did not run (see the first test)"
    for method in ("paper", "bspline", "kirchhoff"):
        for kind in ("exact", "noisy"):
            assert rates[("straight-0.025%", kind, method)] == 1.0
            assert rates[("compression-0.5", kind, method)] == 1.0
            assert rates[("straight-2%", kind, method)] == 0.0
    # the model fit has no singular check: it estimates, and flags what its uncertainty
    # does not support (measured: every noisy estimate of the three configurations flagged)
    flagged = {(r["load"], r["kind"], r["method"]): r["flagged_rate"]
               for r in smoke["summary"]["singular_configurations"]["no_estimate_rates"]}
    for load in ("straight-0.025%", "straight-2%", "compression-0.5"):
        assert rates[(load, "noisy", "model")] == 0.0
        assert flagged[(load, "noisy", "model")] == 1.0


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


def _stored_estimates(smoke, study):
    with ResultStore(smoke["root"] / "r.sqlite") as store:
        rows = store.get(store.keys())
    return [(row["case"], row["result"], est) for row in rows.values()
            if row["case"]["study"] == study for est in row["result"]["estimates"]]


@pytest.mark.parametrize("study", STUDIES)
def test_flagged_counts_are_the_stored_flags(smoke, study):
    # the summary's flagged counts, per label and method, are the stored estimates whose
    # own verdict is "unreliable"; the unflagged errors leave exactly those out
    from scenarios.studies._common import case_label

    stored = _stored_estimates(smoke, study)
    summary = smoke["summary"][study]
    if study == "sensitivity_noise_window":  # per cell (noise, points, method, window)
        import csv

        with (smoke["root"] / "rep" / "sensitivity_cells.csv").open() as f:
            cells = list(csv.DictReader(f))
        assert cells
        for c in cells:
            sel = [est for case, _, est in stored if est["ok"] and est["method"] == c["method"]
                   and str(est["window"] if est["window"] is not None else "") == c["window"]
                   and case["measurement"]["n_points"] == int(c["n_points"])
                   and case["measurement"]["noise"] * 1e6 == pytest.approx(float(c["noise_um"]))]
            # a window without its uncertainty (not the case's `uncertain_window`) has no
            # verdict and counts as not flagged
            assert int(c["flagged"]) == sum(est.get("reliable") is False for est in sel), c
        return
    for label, per in summary["methods"].items():
        for method, h in per.items():
            sel = [est for case, _, est in stored if case_label(case["measurement"]) == label
                   and est["method"] == method and est["ok"]]
            assert h["estimates"] == len(sel), (label, method)
            assert h["flagged"] == sum(not est["reliable"] for est in sel), (label, method)
            unflagged = [est["force_err"] for est in sel if est["reliable"]]
            if unflagged:
                assert h["force_max_N_unflagged"] == pytest.approx(max(unflagged), rel=1e-5)
            else:
                assert h["force_max_N_unflagged"] is None


def test_the_stored_bound_is_the_direct_one(smoke):
    # the bound is computed once per shape and point count at 1 um and scaled with sigma:
    # every stored one equals a direct tip_wrench_bound call at the case's own sigma
    import rodload
    from scenarios._measure import truth_rod

    seen = 0
    for study in ("fig9_internal_moments", "coverage_noise", "sensitivity_noise_window"):
        for case, result, _ in _stored_estimates(smoke, study)[::7]:
            m = case["measurement"]
            if m["kind"] != "noisy" or not m["noise"]:
                assert "bound" not in result
                continue
            b = rodload.tip_wrench_bound(truth_rod(case), m["noise"], force=case["load"]["force"],
                                         moment=case["load"]["moment"],
                                         gravity=case["gravity"], n_points=m["n_points"])
            assert result["bound"]["force_error"] == pytest.approx(b.force_error, rel=1e-6)
            assert result["bound"]["moment_error"] == pytest.approx(b.moment_error, rel=1e-6)
            seen += 1
    assert seen >= 3


def test_efficiency_against_the_bound(smoke):
    s = smoke["summary"]
    cells = {t["method"]: t for t in s["sensitivity_noise_window"]["efficiency"]}
    assert set(cells) == {"paper", "bspline", "kirchhoff", "model"}
    assert all(t["cases"] == 3 and t["estimates"] == 3 for t in cells.values())
    # set at model 1.22 (force) / 1.08 (moment), kirchhoff 3.05 at k = 5, 20 um, 50 points, 3
    # seeds: the RMS of 3 seeds scatters by about 20 % about the efficiency itself
    assert cells["model"]["force_efficiency"] < 2.0
    assert cells["model"]["moment_efficiency"] < 2.0
    assert cells["kirchhoff"]["force_efficiency"] < 6.0
    # no unbiased estimator beats the bound by much; 3 seeds may by chance (to about 0.6)
    assert cells["model"]["force_efficiency"] > 0.6
    target = s["sensitivity_noise_window"]["model_target"]
    assert target["cells"] == 1 and target["met"] == (target["worst_force_efficiency"] <= 1.3)
    # Fig. 9, 20 um: the bound is 22 % of the force, mostly along the clamp's axis
    fig9 = s["fig9_internal_moments"]
    bound = fig9["bound"]["noisy 20 um"]
    assert bound["relative_force_error"] == pytest.approx(0.218, rel=0.01)
    assert bound["force_std_axial_N"] > 4 * bound["force_std_across_N"]
    # set at model 1.34 (3 seeds)
    assert fig9["efficiency"]["noisy 20 um"]["model"]["force_efficiency"] < 2.2
    text = (smoke["root"] / "rep" / "study.md").read_text()
    assert "Why the bound is large here" in text
    # a table each in fig9, fig12, sensitivity, singular and coverage: 4 methods x 2 columns;
    # and the image fit's table (2 columns) in the two smoke studies with stereo cases
    # (fig11, vision sensitivity)
    assert text.count("(x bound)") == 5 * 4 * 2 + 2 * 2


def test_singular_within_three_sigma_counts(smoke):
    per = smoke["summary"]["singular_configurations"]["within_3_std"]
    assert set(per) == {"paper", "bspline", "kirchhoff", "model"}
    for method, w in per.items():
        assert w["cases"] == 6, method  # 3 configurations, 2 seeds
        assert w["flagged"] + w["unflagged"] == w["estimates"], method
        assert all(0 <= v <= w["unflagged"] for v in w["within"].values()), method
        assert (w["met"] is None) == (w["unflagged"] == 0), method


def test_efficiency_is_the_rms_ratio():
    from scenarios.studies._common import efficiency

    rows = [{"ok": True, "reliable": True, "force_err": 3.0, "moment_err": 0.3,
             "bound_force_err": 1.0, "bound_moment_err": 0.1},
            {"ok": True, "reliable": False, "force_err": 4.0, "moment_err": 0.4,
             "bound_force_err": 1.0, "bound_moment_err": 0.1},
            {"ok": False, "reliable": None, "force_err": None, "moment_err": None,
             "bound_force_err": 1.0, "bound_moment_err": 0.1},
            {"ok": True, "reliable": True, "force_err": 9.0, "moment_err": 0.9,
             "bound_force_err": None, "bound_moment_err": None}]
    e = efficiency(rows)
    assert (e["cases"], e["estimates"], e["flagged"]) == (3, 2, 1)
    assert e["force_rms_N"] == pytest.approx((12.5) ** 0.5)
    assert e["force_efficiency"] == pytest.approx(12.5 ** 0.5)
    assert e["moment_efficiency"] == pytest.approx(12.5 ** 0.5)
