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
    (edit_nan, [], "non-finite values"),
    (lambda p: p[:10], ["--window", "4"], "too few points for the window"),
    (lambda p: np.insert(p, 3, p[3], axis=0), [], "repeated points at indices 3 and 4"),
    (lambda p: p[::-1][[0, 2, 1, *range(3, 50)]], [], "points out of order"),
    (lambda p: p[:7], ["--window", "4"], "wider than the rod's 7 points"),
]


@pytest.mark.parametrize(("edit", "extra", "message"), BAD)
def test_bad_input_exits_2(tmp_path, capsys, edit, extra, message):
    csv = write_csv(tmp_path / "p.csv", edit(bent_points()))
    status, out, err = run(capsys, "--points", csv, "--rod", str(ROD_FILE), "--json", *extra)
    assert status == 2 and out == ""
    assert message in err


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
    assert len(rows) == 10 and all(r["value"] > 0 for r in rows)
    assert "estimate kirchhoff: single shape, n = 50" in names
    assert "estimate bspline: one shape, n = 100000, basis cached" in names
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
