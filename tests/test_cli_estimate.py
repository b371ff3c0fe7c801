"""`rodload estimate`: CSV in, one JSON object out, exit statuses 0 / 2 / 3."""

import json
from pathlib import Path

import numpy as np
import pytest

from rodload import estimate_tip_wrench, load_rod
from rodload_cli.main import main

ROD_FILE = Path(__file__).parents[1] / "scenarios" / "rods" / "paper_sim.toml"


def bent_points(n=50):
    """n exact points of the paper's rod under a 3D tip load (the estimator's own model).

    A rod's shape: a curve no rod takes (an analytic helix-like curve) is flagged as smoothed
    points when its noise is estimated (the rod model's residual far above the sixth
    differences' noise, docs/estimator.md).
    """
    from rodload import kirchhoff_shape_from_tip_wrench

    rod = load_rod(ROD_FILE)
    shape = kirchhoff_shape_from_tip_wrench(rod, (0.2, 0.4, -0.3), (0.01, 0.0, 0.02),
                                            extensible=True)
    return shape.positions(np.linspace(0, rod.length, n))


def write_csv(path, points, header="s,x,y,z,extra"):
    cols = header.split(",")
    with open(path, "w") as fh:
        fh.write(header + "\n")
        for i, p in enumerate(points):
            values = {"x": p[0], "y": p[1], "z": p[2], "s": i * 0.01, "extra": 7}
            fh.write(",".join(repr(float(values.get(c, 0))) for c in cols) + "\n")
    return str(path)


def run(capsys, *argv):
    status = main(["estimate", *argv])
    out, err = capsys.readouterr()
    return status, out, err


def test_json_matches_library(tmp_path, capsys):
    points = bent_points()
    csv = write_csv(tmp_path / "p.csv", points)
    status, out, _ = run(capsys, "--points", csv, "--rod", str(ROD_FILE), "--json",
                         "--method", "paper", "--window", "3", "--gravity", "0", "-9.81", "0")
    assert status == 0
    data = json.loads(out)
    ref = estimate_tip_wrench(points, load_rod(ROD_FILE), (0, -9.81, 0), method="paper", window=3)
    np.testing.assert_allclose(data["force"], ref.force, rtol=1e-12)
    np.testing.assert_allclose(data["moment"], ref.moment, rtol=1e-12)
    assert data["method"] == "paper" and data["window"] == 3 and data["singular"] is False
    assert data["residual"] == pytest.approx(ref.residual)
    assert len(data["force_std"]) == 3


def test_default_method_and_columns_in_any_order(tmp_path, capsys):
    csv = write_csv(tmp_path / "p.csv", bent_points(), header="z,extra,y,x")
    status, out, _ = run(capsys, "--points", csv, "--rod", str(ROD_FILE), "--json")
    data = json.loads(out)
    ref = estimate_tip_wrench(bent_points(), load_rod(ROD_FILE))
    assert status == 0 and data["method"] == "kirchhoff"
    np.testing.assert_allclose(data["force"], ref.force, rtol=1e-12)


def test_reads_simulate_output(tmp_path, capsys):
    pytest.importorskip("sim")
    shape = tmp_path / "shape.csv"
    assert main(["simulate", "--rod", str(ROD_FILE), "--force", "0.2", "0.4", "-0.3",
                 "--moment", "0.03", "0.04", "0.05", "--solver", "kirchhoff",
                 "-o", str(shape)]) == 0
    capsys.readouterr()
    status, out, _ = run(capsys, "--points", str(shape), "--rod", str(ROD_FILE), "--json")
    data = json.loads(out)
    assert status == 0
    np.testing.assert_allclose(data["force"], [0.2, 0.4, -0.3], atol=0.005 * 0.583)
    np.testing.assert_allclose(data["moment"], [0.03, 0.04, 0.05], atol=0.005 * 0.0707)


def test_singular_exits_3(tmp_path, capsys):
    x = np.linspace(0, 0.26, 50)
    csv = write_csv(tmp_path / "p.csv", np.stack([x, 1e-5 * x**2, 0 * x], -1))
    status, out, _ = run(capsys, "--points", csv, "--rod", str(ROD_FILE), "--json")
    data = json.loads(out)
    assert status == 3 and data["singular"] is True
    assert "straight rod" in data["reason"] and data["deflection_ratio"] < 0.002


def edit_nan(p):
    p = p.copy()
    p[4, 1] = np.nan
    return p


BAD = [
    (edit_nan, [], "line 6: expected finite numbers in columns x, y, z, got ["),
    (lambda p: p[:10], ["--window", "4"], "too few points for the window"),
    (lambda p: np.insert(p, 3, p[3], axis=0), [], "repeated points at indices 3 and 4"),
    (lambda p: p[::-1][[0, 2, 1, *range(3, 50)]], [], "points out of order"),
    (lambda p: p[:7], ["--window", "4"], "wider than the rod's 7 points"),
]


@pytest.mark.parametrize(("edit", "extra", "message"), BAD)
def test_bad_input_exits_2(tmp_path, capsys, edit, extra, message):
    csv = write_csv(tmp_path / "p.csv", edit(bent_points()))
    status, out, err = run(capsys, "--points", csv, "--rod", str(ROD_FILE), "--json", *extra)
    data = json.loads(out)  # the error as JSON on standard output, and on standard error
    assert status == 2 and data == {"status": "bad input", "exit_status": 2,
                                    "message": data["message"]}
    assert message in data["message"] and message in err


def test_missing_column_exits_2(tmp_path, capsys):
    csv = write_csv(tmp_path / "p.csv", bent_points(), header="x,y,w")
    status, _, err = run(capsys, "--points", csv, "--rod", str(ROD_FILE))
    assert status == 2 and "expected columns x, y, z" in err and "missing ['z']" in err


def test_bad_number_exits_2(tmp_path, capsys):
    path = tmp_path / "p.csv"
    path.write_text("x,y,z\n0,0,0\n1,abc,0\n")
    status, _, err = run(capsys, "--points", str(path), "--rod", str(ROD_FILE))
    assert status == 2 and "line 3: expected numbers in columns x, y, z" in err


def test_missing_file_exits_2(tmp_path, capsys):
    status, _, err = run(capsys, "--points", str(tmp_path / "none.csv"), "--rod", str(ROD_FILE))
    assert status == 2 and "cannot read points" in err


def test_bench_rows():
    from rodload_cli.estimate import bench

    rows = bench(quick=True)
    names = [r["name"] for r in rows]
    assert len(rows) == 11 and all(r["value"] > 0 for r in rows)
    assert "estimate kirchhoff: single shape, n = 50" in names
    assert "estimate bspline: one shape, n = 100000, basis cached" in names
    assert "estimate bspline: its covariance, n = 100000" in names
    assert "estimate model: single shape, n = 50 (median)" in names
    assert {r["unit"] for r in rows} == {"us cpu", "shapes/s cpu", "s cpu", "ms cpu",
                                         "evaluations"}


@pytest.mark.parametrize("method, frames, expected", [("paper", None, "literal"),
                                                      ("kirchhoff", None, "corrected"),
                                                      ("kirchhoff", "literal", "literal")])
def test_frames_option(tmp_path, capsys, method, frames, expected):
    points = bent_points()
    csv = write_csv(tmp_path / "p.csv", points)
    extra = ["--frames", frames] if frames else []
    status, out, _ = run(capsys, "--points", csv, "--rod", str(ROD_FILE), "--method", method,
                         *extra, "--json")
    assert status == 0
    result = json.loads(out)
    lib = estimate_tip_wrench(points, load_rod(ROD_FILE), method=method, frames=frames)
    assert result["frames"] == expected == lib.frames
    np.testing.assert_allclose(result["force"], lib.force, rtol=1e-12)


def test_bspline_on_many_points(tmp_path, capsys):
    # the B-spline baseline at any size: linear in the number of points (1e5 points in
    # tests/test_bspline.py; the time in `rodload bench --only estimate`); through the command
    # line (2e4 points, to keep the CSV small) the same answer as the library, exit 6: every
    # bspline estimate is flagged, its bootstrap covariance not being calibrated
    points = bent_points(20_000) + np.random.default_rng(3).normal(0, 1e-6, (20_000, 3))
    path = tmp_path / "long.csv"
    np.savetxt(path, points, delimiter=",", header="x,y,z", comments="")
    status, out, _ = run(capsys, "--points", str(path), "--rod", str(ROD_FILE), "--json",
                         "--method", "bspline")
    assert status == 6
    got = json.loads(out)
    assert not got["reliable"] and got["flags"][0].startswith("uncalibrated: the bspline")
    want = estimate_tip_wrench(np.loadtxt(path, delimiter=",", skiprows=1),
                               load_rod(ROD_FILE), gravity=(0, 0, -9.81), method="bspline")
    assert got["points"] == 20_000
    np.testing.assert_allclose(got["force"], want.force, rtol=1e-9, atol=1e-12)


def test_model_method_reads_the_points_files_std_and_flags_with_exit_6(tmp_path, capsys):
    from rodload import PointsFile, kirchhoff_shape_from_tip_wrench, write_points_file

    rod = load_rod(ROD_FILE)
    shape = kirchhoff_shape_from_tip_wrench(rod, (0.3, -0.2, 0.5), (0.01, 0.02, -0.01),
                                            extensible=True)
    points = shape.positions(np.linspace(0, rod.length, 50))
    noisy = points + np.random.default_rng(1).normal(0, 2e-5, points.shape)
    for std, status_expected in ((2e-5, 0), (2e-6, 6)):  # the right sigma, then 10x too small
        path = tmp_path / f"p{std}.csv"
        write_points_file(path, PointsFile(points=noisy, std=np.full(50, std), complete=True,
                                           clamp_position=np.zeros(3),
                                           clamp_direction=np.array([1.0, 0, 0])))
        status, out, _ = run(capsys, "--points", str(path), "--rod", str(ROD_FILE),
                             "--method", "model", "--json")
        result = json.loads(out)
        assert status == status_expected
        assert result["method"] == "model" and result["model_fit"]["noise_given"]
        want = estimate_tip_wrench(noisy, rod, method="model", point_std=np.full(50, std))
        np.testing.assert_allclose(result["force"], want.force, rtol=1e-12)
        assert bool(result["flags"]) == (status == 6)


def test_fit_clamp_is_for_the_model_only(tmp_path, capsys):
    csv = write_csv(tmp_path / "p.csv", bent_points())
    status, _, err = run(capsys, "--points", csv, "--rod", str(ROD_FILE), "--fit-clamp")
    assert status == 2 and "--fit-clamp: only for --method model" in err


# --- the command line's copies of rodload's defaults -------------------------------------------

def test_the_help_defaults_are_rodloads():
    import rodload
    from rodload_cli import estimate

    assert estimate.DEFAULT_WINDOW == rodload.DEFAULT_WINDOW
    assert estimate.MIN_DEFLECTION == rodload.MIN_DEFLECTION
    assert estimate.DEFAULT_GRAVITY == (0.0, 0.0, -9.81)


# --- JSON: covariance, version, inputs, rod ---------------------------------------------------

def test_json_carries_the_covariance_the_version_the_inputs_and_the_rod(tmp_path, capsys):
    from importlib import metadata

    points = bent_points() + np.random.default_rng(2).normal(0, 1e-6, (50, 3))
    csv = write_csv(tmp_path / "p.csv", points)
    status, out, _ = run(capsys, "--points", csv, "--rod", str(ROD_FILE), "--json")
    data = json.loads(out)
    lib = estimate_tip_wrench(points, load_rod(ROD_FILE))
    assert data["status"] == {0: "done", 6: "unreliable"}[status]
    assert data["exit_status"] == status
    np.testing.assert_allclose(data["covariance"], lib.covariance, rtol=1e-9)
    np.testing.assert_allclose(np.sqrt(np.diag(data["covariance"])),
                               data["force_std"] + data["moment_std"], rtol=1e-12)
    assert data["rodload"] == metadata.version("rodload")
    assert data["inputs"] == {"points": csv, "rod": str(ROD_FILE)}
    assert data["rod"] == load_rod(ROD_FILE).as_dict() and data["gravity"] == [0, 0, -9.81]


def test_singular_json_says_status_3(tmp_path, capsys):
    x = np.linspace(0, 0.26, 50)
    csv = write_csv(tmp_path / "p.csv", np.stack([x, 1e-5 * x**2, 0 * x], -1))
    status, out, _ = run(capsys, "--points", csv, "--rod", str(ROD_FILE), "--json")
    data = json.loads(out)
    assert status == 3 and data["status"] == "singular" and data["exit_status"] == 3
    assert data["message"].startswith("no estimate (singular): ") and "straight rod" in data[
        "message"] and data["rodload"] and data["inputs"]["points"] == csv


def test_model_summary_gives_its_residual_in_metres_and_the_noise_it_used(tmp_path, capsys):
    from rodload import kirchhoff_shape_from_tip_wrench

    rod = load_rod(ROD_FILE)
    shape = kirchhoff_shape_from_tip_wrench(rod, (0.3, -0.2, 0.5), (0.01, 0.02, -0.01),
                                            extensible=True)
    points = shape.positions(np.linspace(0, rod.length, 50))
    points = points + np.random.default_rng(4).normal(0, 2e-5, points.shape)
    csv = write_csv(tmp_path / "p.csv", points)
    status, out, _ = run(capsys, "--points", csv, "--rod", str(ROD_FILE), "--method", "model")
    lib = estimate_tip_wrench(points, rod, method="model")
    used = float(np.median(lib.fit.sigma))  # the sample noise rescaled by chi2 / dof
    assert abs(used - float(np.median(lib.point_noise))) > 0.01 * used  # they differ here
    assert f"residual {lib.residual:.3g} m, " in out and "N m, condition" not in out
    assert f"; noise {used:.3g} m" in out
    status, out, _ = run(capsys, "--points", csv, "--rod", str(ROD_FILE), "--method", "model",
                         "--json")
    data = json.loads(out)
    assert data["units"]["residual"] == "m" and data["noise"] == pytest.approx(used, rel=1e-12)


# --- points files: units, invalid rows, gravity -----------------------------------------------

def nan_at(points, index):
    points = points.copy()
    points[index, 2] = np.nan
    return points


def test_an_invalid_row_is_named_by_its_line_in_the_file(tmp_path, capsys):
    csv = write_csv(tmp_path / "p.csv", nan_at(bent_points(), 20), header="x,y,z")
    status, _, err = run(capsys, "--points", csv, "--rod", str(ROD_FILE))
    assert status == 2 and "index" not in err
    assert f"{csv}: line 22: expected finite numbers in columns x, y, z, got [" in err
    assert "(--drop-invalid-rows leaves such rows out)" in err


def test_drop_invalid_rows_leaves_them_out_and_says_how_many(tmp_path, capsys):
    points = nan_at(nan_at(bent_points(), 20), 30)
    csv = write_csv(tmp_path / "p.csv", points, header="x,y,z")
    status, out, err = run(capsys, "--points", csv, "--rod", str(ROD_FILE), "--json",
                           "--drop-invalid-rows")
    kept = np.delete(bent_points(), [20, 30], axis=0)
    lib = estimate_tip_wrench(kept, load_rod(ROD_FILE))
    data = json.loads(out)
    assert status in (0, 6) and data["points"] == 48
    np.testing.assert_allclose(data["force"], lib.force, rtol=1e-12)
    note = ("dropped 2 invalid rows of 50 (lines 22, 32; the first, line 22: expected finite "
            "numbers")
    assert f"rodload estimate: {csv}: {note}" in err and data["notes"][0].startswith(note)


@pytest.mark.parametrize(("header", "scale"), [("x [mm],y [mm],z [mm]", 1e3),
                                               ("X (mm), Y (mm), Z (mm)", 1e3),
                                               ("x [m],y [m],z [m]", 1.0),
                                               ("x [cm];y [cm];z [cm]", 1e2)])
def test_units_in_the_header_are_converted_to_metres_and_said(tmp_path, capsys, header, scale):
    points = bent_points()
    path = tmp_path / "p.csv"
    sep = ";" if ";" in header else ","
    path.write_text(header + "\n" + "\n".join(sep.join(repr(float(v * scale)) for v in p)
                                              for p in points) + "\n")
    status, out, err = run(capsys, "--points", str(path), "--rod", str(ROD_FILE), "--json")
    lib = estimate_tip_wrench(points, load_rod(ROD_FILE))
    assert status in (0, 6)
    np.testing.assert_allclose(json.loads(out)["force"], lib.force, rtol=1e-9)
    unit = {1e3: "mm", 1e2: "cm"}.get(scale)
    if unit:
        assert f"x, y, z in {unit} (the header row's units): converted to metres" in err
    else:
        assert "converted" not in err


def test_a_unit_it_does_not_know_is_refused_with_the_forms_it_takes(tmp_path, capsys):
    csv = write_csv(tmp_path / "p.csv", bent_points(), header="x [in],y,z")
    status, _, err = run(capsys, "--points", csv, "--rod", str(ROD_FILE))
    assert status == 2
    assert ("line 1: column 'x [in]': expected a length unit of m, cm, mm or um (e.g. 'x', "
            "'x [m]', 'x [mm]' or 'x (mm)'), got 'in'") in err


def points_file_elsewhere(tmp_path, offset, **header):
    from rodload import PointsFile, write_points_file

    path = tmp_path / "p.csv"
    write_points_file(path, PointsFile(points=bent_points() + offset, complete=True, **header))
    return str(path)


def test_default_gravity_with_the_points_in_another_frame_is_warned(tmp_path, capsys):
    offset = np.array([0.1, -0.2, 0.3])
    csv = points_file_elsewhere(tmp_path, offset, clamp_position=offset,
                                clamp_direction=[1.0, 0, 0])
    status, out, err = run(capsys, "--points", csv, "--rod", str(ROD_FILE), "--json")
    warning = ("gravity is the default (0, 0, -9.81) m/s^2 of the world frame, but the clamp "
               "is at (0.1, -0.2, 0.3) m, not the origin: if the points' frame is not the "
               "world's, give --gravity in the points' frame")
    assert status in (0, 6) and f"rodload estimate: warning: {warning}" in err
    assert json.loads(out)["warnings"] == [warning]
    # the same with --gravity given (even the default's value): no warning
    status, out, err = run(capsys, "--points", csv, "--rod", str(ROD_FILE), "--json",
                           "--gravity", "0,0,-9.81")
    assert "warning" not in err and json.loads(out)["warnings"] == []


@pytest.mark.parametrize(("header", "extra", "why"), [
    ({"frame": "left camera"}, ["--clamp-position", "0", "0", "0"],
     "the points are in frame 'left camera'"),
    ({}, ["--clamp-direction", "0", "1", "0"], "the clamp's direction is (0, 1, 0), not +x"),
    ({}, ["--clamp-unknown"], "the clamp's pose is unknown"),
])
def test_default_gravity_warnings_name_why(tmp_path, capsys, header, extra, why):
    csv = points_file_elsewhere(tmp_path, np.zeros(3), **header)
    _, _, err = run(capsys, "--points", csv, "--rod", str(ROD_FILE), *extra)
    assert f"gravity is the default (0, 0, -9.81) m/s^2 of the world frame, but {why}: " in err


def test_no_gravity_warning_in_the_world_frame(tmp_path, capsys):
    csv = points_file_elsewhere(tmp_path, np.zeros(3), clamp_position=np.zeros(3),
                                clamp_direction=[1.0, 0, 0])
    status, _, err = run(capsys, "--points", csv, "--rod", str(ROD_FILE))
    assert status in (0, 6) and "warning" not in err
