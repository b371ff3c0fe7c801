"""What a careless user feeds rodload: each case gives a clear message and a distinct exit
status (or exception), never a wrong result with exit 0, and writes nothing it should not.

Cases: points in millimetres or centimetres, tip to clamp, cut short, from swapped images, half
a shape, a points file that says it is incomplete, points in another frame than the clamp's;
an implausible rod (thick, E or G in GPa, density in g/cm^3, G below E / 3); tubes; damaged,
garbage, foreign, read-only and directory result stores; infrastructure errors in a sweep; a
corrupt calibration cache; negative numbers in exponent notation; outputs onto inputs or
directories; binary, header-only, BOM and empty files; Ctrl-C on a Dask sweep.

The shapes are the Kirchhoff equilibria of `sim` (shooting solver) of the paper's rod
(L 0.26 m, r 0.5 mm, E 81 GPa), clamp at the origin along +x, 60 points, so that "the result is
right" can be checked against the applied tip wrench.
"""

from __future__ import annotations

import dataclasses
import json
import os
import re
import signal
import sqlite3
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import numpy as np
import pytest

import rodload
from rodload import PartialShapeError, PointsFile, Rod, estimate_tip_wrench, write_points_file
from rodload_cli.main import main

ROOT = Path(__file__).resolve().parent.parent
ROD_FILE = ROOT / "scenarios" / "rods" / "paper_sim.toml"
ROD = rodload.load_rod(ROD_FILE)
FORCE, MOMENT = np.array([0.0, -0.5, -1.0]), np.array([0.01, 0.02, -0.01])
N = 60


@pytest.fixture(scope="module")
def shape():
    """60 points of the equilibrium under FORCE, MOMENT and gravity, clamp to tip."""
    sim = pytest.importorskip("sim")
    eq = sim.solve_rod(ROD, FORCE, MOMENT, solver="kirchhoff")
    return eq.sample(N).positions


def files_in(folder: Path) -> dict[str, bytes]:
    """Every file under `folder` with its bytes (to show that nothing was written)."""
    return {str(p.relative_to(folder)): p.read_bytes() for p in sorted(folder.rglob("*"))
            if p.is_file()}


def write_csv(path: Path, points, header="x,y,z") -> str:
    lines = [header] + [",".join(repr(float(v)) for v in p) for p in points]
    path.write_text("\n".join(lines) + "\n")
    return str(path)


def failed(out: str, status: int) -> str:
    """The message of the one JSON error object --json prints on standard output."""
    data = json.loads(out)
    assert set(data) == {"status", "exit_status", "message"}, data
    assert data["exit_status"] == status and data["status"] == {
        2: "bad input", 3: "singular", 4: "partial", 5: "not converged"}[status]
    return data["message"]


def estimate(capsys, tmp_path, points_path, *extra, rod=ROD_FILE):
    """Run `rodload estimate --json`; returns status, stdout, stderr and asserts that the
    folder of the inputs holds the same files, byte for byte, afterwards."""
    before = files_in(tmp_path)
    status = main(["estimate", "--points", str(points_path), "--rod", str(rod), "--json",
                   *extra])
    out, err = capsys.readouterr()
    assert files_in(tmp_path) == before
    return status, out, err


# --- 1. units ----------------------------------------------------------------------------------

@pytest.mark.parametrize(("scale", "unit"), [(1000, "millimetres"), (100, "centimetres")])
def test_points_in_another_unit_name_it_exit_2(tmp_path, capsys, shape, scale, unit):
    csv = write_csv(tmp_path / "p.csv", shape * scale)
    status, out, err = estimate(capsys, tmp_path, csv)
    assert status == 2 and failed(out, 2)
    assert f"are the points in {unit}? expected metres" in err and "p.csv" in err
    with pytest.raises(ValueError, match=f"longer: the points span .* m along the curve.*{unit}"):
        estimate_tip_wrench(shape * scale, ROD)


def test_rod_length_in_millimetres_is_named(shape):
    rod = dataclasses.replace(ROD, length=260.0)
    with pytest.raises(ValueError, match="another unit \\(millimetres vs metres\\)") as info:
        estimate_tip_wrench(shape, rod)
    assert not isinstance(info.value, PartialShapeError)


def test_noise_does_not_make_points_longer_than_the_rod(shape):
    # 2000 points 0.13 mm apart with 50 um noise: their polyline is 29 % longer than the rod;
    # the noise-corrected arc length is within 1 % of it, so the shape is taken as whole.
    sim = pytest.importorskip("sim")
    eq = sim.solve_rod(ROD, FORCE, MOMENT, solver="kirchhoff")
    dense = eq.sample(2000).positions
    noisy = dense + np.random.default_rng(3).normal(0, 50e-6, dense.shape)
    raw = np.linalg.norm(np.diff(noisy, axis=0), axis=1).sum()
    assert raw > 1.2 * ROD.length
    cover = rodload.coverage_of_points(noisy[None], ROD.length, rodload.clamp_pose())
    assert cover.length[0] == pytest.approx(ROD.length, rel=0.01)
    assert cover.at_tip[0] and cover.s_start[0] == 0


# --- 2. order ----------------------------------------------------------------------------------

@pytest.mark.parametrize("method", rodload.METHODS)
def test_points_from_tip_to_clamp_are_refused_exit_2(tmp_path, capsys, shape, method):
    csv = write_csv(tmp_path / "p.csv", shape[::-1])
    status, out, err = estimate(capsys, tmp_path, csv, "--method", method)
    assert status == 2 and failed(out, 2)
    assert "got them reversed" in err and "reverse the rows" in err
    with pytest.raises(ValueError, match="ordered from the clamp to the tip, got them reversed"):
        estimate_tip_wrench(shape[::-1], ROD, method=method)


def test_points_in_another_frame_than_the_clamps_are_refused(shape):
    with pytest.raises(ValueError, match="is the clamp elsewhere"):
        estimate_tip_wrench(shape + [0.0, 0.0, 0.05], ROD)


def test_a_clamp_given_elsewhere_gives_the_same_wrench(tmp_path, capsys, shape):
    offset = np.array([0.1, -0.2, 0.3])
    csv = write_csv(tmp_path / "p.csv", shape + offset)
    status, out, _ = estimate(capsys, tmp_path, csv, "--clamp-position", *map(str, offset))
    assert status == 0
    np.testing.assert_allclose(json.loads(out)["force"], estimate_tip_wrench(shape, ROD).force,
                               rtol=1e-9)


# --- 3. completeness ---------------------------------------------------------------------------

@pytest.mark.parametrize(("cut", "what"), [
    (slice(0, 45), "cut short: 197 of 260 mm"),
    (slice(0, 30), "half the points"),
    (slice(11, 40), "a curve starting 48 mm from the clamp (swapped images)"),
])
def test_points_without_the_tip_exit_4_unless_allowed(tmp_path, capsys, shape, cut, what):
    csv = write_csv(tmp_path / "p.csv", shape[cut])
    status, out, err = estimate(capsys, tmp_path, csv)
    assert status == 4 and failed(out, 4), what
    assert "partial shape refused" in err and "the tip is missing" in err
    assert "--allow-partial" in err
    status, out, _ = estimate(capsys, tmp_path, csv, "--allow-partial")
    data = json.loads(out)
    assert status == 0 and data["at"] == "last point"
    assert data["units"]["moment"] == "N m (about the last point)"
    with pytest.raises(PartialShapeError, match="the tip is missing: the points end at arc"):
        estimate_tip_wrench(shape[cut], ROD)
    assert not estimate_tip_wrench(shape[cut], ROD, allow_partial=True).at_tip


def test_the_wrench_at_the_last_point_is_the_internal_one(shape):
    # The internal wrench at s: f(s) = F + weight of [s, L]; m(s) = M + (p(L) - p(s)) x F +
    # moment of that weight (paper Eq. (4)). sim's equilibrium gives it at the last point.
    sim = pytest.importorskip("sim")
    eq = sim.solve_rod(ROD, FORCE, MOMENT, solver="kirchhoff")
    s = np.linspace(0, ROD.length, N)[:45]
    est = estimate_tip_wrench(shape[:45], ROD, allow_partial=True)
    np.testing.assert_allclose(est.moment, eq.at([s[-1]]).moments[0], atol=0.005 * 0.05)


def test_points_without_the_base_give_the_tip_wrench_and_say_where_they_start(
        tmp_path, capsys, shape):
    csv = write_csv(tmp_path / "p.csv", shape[12:])
    status, out, _ = estimate(capsys, tmp_path, csv)
    data = json.loads(out)
    assert status == 0 and data["at"] == "tip"
    s_start = 12 / (N - 1) * ROD.length  # 52.9 mm
    assert data["s_start"] == pytest.approx(s_start, abs=0.01 * ROD.length)
    # the balance (4) needs only the distal part: the tip wrench within the estimator's error
    # on whole exact shapes (0.5 % of the load, test_cli_estimate)
    np.testing.assert_allclose(data["force"], FORCE, atol=0.005 * np.linalg.norm(FORCE))
    np.testing.assert_allclose(data["moment"], MOMENT, atol=0.01 * np.linalg.norm(MOMENT))


def test_a_reconstruction_a_little_short_is_whole_a_lot_short_is_not(shape):
    # the studies' reconstructions are up to 1.3 % short (rodload.LENGTH_TOLERANCE: 3 %)
    sim = pytest.importorskip("sim")
    eq = sim.solve_rod(ROD, FORCE, MOMENT, solver="kirchhoff")
    for short, whole in ((0.013, True), (0.05, False)):
        pts = eq.at(np.linspace(0, (1 - short) * ROD.length, N)).positions
        cover = rodload.coverage_of_points(pts[None], ROD.length, rodload.clamp_pose(),
                                           allow_partial=True)
        assert bool(cover.at_tip[0]) is whole, short


def test_clamp_unknown_a_short_shape_is_refused_saying_why(tmp_path, capsys, shape):
    csv = write_csv(tmp_path / "p.csv", shape[12:])
    status, out, err = estimate(capsys, tmp_path, csv, "--clamp-unknown")
    assert status == 4 and failed(out, 4)
    assert "cannot tell a missing base" in err and "give the clamp's position" in err
    status, out, _ = estimate(capsys, tmp_path, csv, "--clamp-unknown", "--allow-partial")
    data = json.loads(out)
    assert status == 0 and data["at"] == "last point" and data["s_start"] is None
    est = estimate_tip_wrench(shape, ROD, clamp_position=rodload.CLAMP_UNKNOWN)
    assert est.at_tip and est.s_start == 0


def test_clamp_unknown_with_a_position_is_a_contradiction(tmp_path, capsys, shape):
    csv = write_csv(tmp_path / "p.csv", shape)
    status, _, err = estimate(capsys, tmp_path, csv, "--clamp-unknown", "--clamp-position",
                              "0", "0", "0")
    assert status == 2 and "--clamp-unknown: expected it alone" in err


@pytest.mark.parametrize("value", ["somewhere", [0, 0], [0, np.nan, 0]])
def test_bad_clamp_values_are_named(shape, value):
    with pytest.raises(ValueError, match="clamp_position: expected 3"):
        estimate_tip_wrench(shape, ROD, clamp_position=value)


def test_points_file_that_says_incomplete_exits_4_unless_allowed(tmp_path, capsys, shape):
    path = tmp_path / "p.csv"
    write_points_file(path, PointsFile(shape, complete=False,
                                       missing="view 2 loses the rod 40 mm before its end"))
    status, out, err = estimate(capsys, tmp_path, path)
    assert status == 4 and failed(out, 4)
    assert "not complete (missing: view 2 loses the rod 40 mm before its end)" in err
    status, out, _ = estimate(capsys, tmp_path, path, "--allow-partial")
    assert status == 0 and json.loads(out)["at"] == "last point"


def test_points_file_clamp_pose_is_used(tmp_path, capsys, shape):
    path = tmp_path / "p.csv"
    offset = np.array([0.0, 0.05, 0.0])
    write_points_file(path, PointsFile(shape + offset, complete=True, clamp_position=offset,
                                       clamp_direction=[1, 0, 0]))
    status, out, _ = estimate(capsys, tmp_path, path)
    assert status == 0 and json.loads(out)["at"] == "tip"


# --- 4. rods -----------------------------------------------------------------------------------

PAPER = dict(length=0.26, radius=0.5e-3, young_modulus=81e9, shear_modulus=32e9, density=2000.0)


@pytest.mark.parametrize(("change", "message"), [
    ({"radius": 0.5}, r"Rod.radius: expected a slender rod, radius at most 0.05 of the length"),
    ({"young_modulus": 81.0}, r"Rod.young_modulus: expected a value in \[1e\+04, 1.2e\+12\] Pa, "
                              r"got 81.0; is it in GPa"),
    ({"density": 7.85}, r"Rod.density: .* is it in g/cm\^3"),
    ({"shear_modulus": 20e9},
     r"Rod.shear_modulus: expected E / 3 <= G .* \(Poisson's ratio 1.02\)"),
    ({"shear_modulus": 32.0}, r"Rod.shear_modulus: .* is it in GPa"),
    ({"inner_radius": 0.5e-3}, r"Rod.inner_radius: expected a value below the radius"),
    ({"inner_radius": -1e-4}, r"Rod.inner_radius: expected a finite value >= 0"),
    ({"length": "0.26"}, r"Rod.length: expected a number, got '0.26'"),
    ({"density": np.bool_(True)}, r"Rod.density: expected a number"),
])
def test_implausible_rods_are_refused_naming_the_field(change, message):
    with pytest.raises(ValueError, match=message):
        Rod(**{**PAPER, **change})


def test_thick_rod_file_exits_2_before_estimating(tmp_path, capsys, shape):
    rod = tmp_path / "rod.toml"
    rod.write_text(rodload.rod_to_toml(ROD).replace("radius = 0.0005", "radius = 0.5"))
    csv = write_csv(tmp_path / "p.csv", shape)
    status, out, err = estimate(capsys, tmp_path, csv, rod=rod)
    assert status == 2 and failed(out, 2) and "rod.toml: Rod.radius: expected a slender rod" in err


def test_numpy_scalars_are_accepted():
    rod = Rod(np.float32(0.26), np.float64(0.5e-3), np.int64(81_000_000_000),
              np.float32(32e9), np.int64(2000))
    assert rod.length == pytest.approx(0.26) and type(rod.young_modulus) is float
    assert rod == Rod(float(np.float32(0.26)), 0.5e-3, 81e9, float(np.float32(32e9)), 2000.0)


def test_a_tube_has_the_stiffness_and_weight_of_its_section(tmp_path, shape):
    ri, r = 0.3e-3, 0.5e-3
    rod_file = tmp_path / "tube.toml"
    rod_file.write_text(rodload.rod_to_toml(ROD) + f"inner_radius = {ri}\n")
    tube = rodload.load_rod(rod_file)
    assert tube.second_moment == pytest.approx(np.pi * (r**4 - ri**4) / 4, rel=1e-14)
    assert tube.polar_moment == pytest.approx(2 * tube.second_moment, rel=1e-14)
    assert tube.mass_per_length == pytest.approx(2000 * np.pi * (r**2 - ri**2), rel=1e-14)
    assert rodload.load_rod(tmp_path / "tube.toml") == tube
    assert "inner_radius" in tube.as_dict() and "inner_radius" not in ROD.as_dict()
    # Without gravity the balance is linear in EI: the tube's wrench is the rod's times the
    # ratio of their second moments.
    solid = estimate_tip_wrench(shape, ROD, (0, 0, 0))
    hollow = estimate_tip_wrench(shape, tube, (0, 0, 0))
    ratio = 1 - (ri / r) ** 4
    np.testing.assert_allclose(hollow.force, ratio * solid.force, rtol=1e-10)
    np.testing.assert_allclose(hollow.moment, ratio * solid.moment, rtol=1e-10, atol=1e-15)
    rod_file.write_text(rodload.rod_to_toml(ROD) + "outer_radius = 0.0005\n")
    with pytest.raises(ValueError, match=r"unknown key\(s\) \['outer_radius'\]"):
        rodload.load_rod(rod_file)


# --- 6. store, runner and cache: infrastructure errors are never results ------------------------

def toy_cases(n):
    return [{"study": "toy", "name": f"c{i}", "x": i} for i in range(n)]


def test_an_infrastructure_error_stops_the_sweep_and_is_not_stored(tmp_path):
    from scenarios import InfrastructureError, ResultStore, run_cases

    calls = []

    def measure(case):
        calls.append(case["x"])
        if case["x"] == 3 and not (tmp_path / "fixed").exists():
            raise OSError(28, "No space left on device")
        return {"status": "ok", "reason": None, "result": {"x": case["x"]}}

    with ResultStore(tmp_path / "s.sqlite") as store:
        with pytest.raises(InfrastructureError, match="No space left on device; nothing of it "
                                                      "was stored \\(3 case\\(s\\) stored"):
            run_cases(toy_cases(6), store, measure, workers=1, progress=False)
        assert store.count() == 3 and calls == [0, 1, 2, 3]
        (tmp_path / "fixed").touch()
        summary = run_cases(toy_cases(6), store, measure, workers=1, progress=False)
        assert (summary.skipped, summary.ok, store.count()) == (3, 3, 6)


def test_a_rig_that_cannot_be_loaded_is_not_a_failed_case(tmp_path):
    from scenarios import InfrastructureError
    from scenarios._measure import stereo_rig

    with pytest.raises(InfrastructureError, match="rig 'papr' cannot be used"):
        stereo_rig({"rig": "papr", "resolution": 1.0, "stereo_angle": None})


def fake_calibration():
    sim = pytest.importorskip("sim")
    return sim.load_rig("paper").camera_set()


@pytest.mark.parametrize("damage", [
    lambda text: text[: len(text) // 2],                     # truncated
    lambda text: text.replace("0.", "9.", 1),                # edited: the checksum differs
    lambda text: "\x00\xff garbage",                          # not JSON
    lambda text: json.dumps(json.loads(text)["calibration"]),  # the unchecked file format
])
def test_a_corrupt_calibration_cache_entry_is_recalibrated(tmp_path, monkeypatch, damage):
    import sim
    from rodload import vision
    from scenarios import _measure, _measure_stereo

    calls = []
    calib = fake_calibration()
    monkeypatch.setattr(sim, "render_calibration_views", lambda *a, **k: calls.append(1) or
                        type("V", (), {"board": sim.load_rig("paper").board, "views": {},
                                       "world": {}, "world_pose": None})())
    monkeypatch.setattr(vision, "calibrate_cameras", lambda *a, **k: calib)
    monkeypatch.setattr(_measure_stereo, "_CALIBRATIONS", {})
    m = {"rig": "paper", "resolution": 1.0, "stereo_angle": None}
    first = _measure.calibration(m, tmp_path)
    (entry,) = (tmp_path / "calibrations").glob("*.json")
    assert len(calls) == 1
    monkeypatch.setattr(_measure_stereo, "_CALIBRATIONS", {})
    assert _measure.calibration(m, tmp_path).to_dict() == first.to_dict() and len(calls) == 1
    entry.write_text(damage(entry.read_text()))
    monkeypatch.setattr(_measure_stereo, "_CALIBRATIONS", {})
    again = _measure.calibration(m, tmp_path)
    assert len(calls) == 2 and again.to_dict() == calib.to_dict()
    assert _measure._read_cached_calibration(entry) is not None  # overwritten whole


# --- 9. stores that cannot be used: a message before any work -----------------------------------

SMOKE = ROOT / "scenarios" / "singular_configurations.toml"


def make_store(path: Path) -> bytes:
    from scenarios import ResultStore

    with ResultStore(path) as store:
        store.put("k", {"study": "toy"}, "ok", {"x": 1})
    return path.read_bytes()


@pytest.mark.parametrize(("make", "message"), [
    (lambda p: p.write_bytes(make_store(p)[:3000]), "damaged|SQLite cannot use"),
    (lambda p: p.write_bytes(os.urandom(4096)), "file SQLite cannot use"),
    (lambda p: p.write_text("hash,study,status\nabc,toy,ok\n"), "file SQLite cannot use"),
    (lambda p: p.mkdir(), "expected a result store file \\(SQLite\\), got a directory"),
    (lambda p: sqlite3.connect(p).execute("CREATE TABLE other (a)").connection.commit(),
     "an SQLite database without its table"),
])
@pytest.mark.parametrize("command", ["sweep", "report"])
def test_unusable_stores_exit_2_before_any_work(tmp_path, capsys, monkeypatch, make, message,
                                                command):
    from scenarios import _runner

    store = tmp_path / "results.sqlite"
    make(store)
    before = files_in(tmp_path)
    monkeypatch.setattr(_runner, "run_cases", lambda *a, **k: pytest.fail("work was done"))
    argv = ["sweep", str(SMOKE)] if command == "sweep" else ["report", "--out",
                                                              str(tmp_path / "out")]
    status = main([*argv, "--smoke", "--store", str(store), "--workers", "1"][
        : None if command == "sweep" else -2])
    _, err = capsys.readouterr()
    assert status == 2
    assert str(store) in err and re.search(message, err)
    assert files_in(tmp_path) == before


@pytest.mark.skipif(os.geteuid() == 0, reason="root writes read-only files")
def test_read_only_store_exits_2_before_any_work(tmp_path, capsys, monkeypatch):
    from scenarios import _runner

    store = tmp_path / "results.sqlite"
    make_store(store)
    store.chmod(0o444)
    monkeypatch.setattr(_runner, "run_cases", lambda *a, **k: pytest.fail("work was done"))
    status = main(["sweep", str(SMOKE), "--smoke", "--store", str(store), "--workers", "1"])
    assert status == 2 and "read-only" in capsys.readouterr().err


def test_read_only_store_message_even_for_root(tmp_path, capsys, monkeypatch):
    # root may write a 0o444 file; the check is the same os.access test, made to answer no
    from scenarios import _runner, _store

    store = tmp_path / "results.sqlite"
    make_store(store)
    real = os.access
    monkeypatch.setattr(_store.os, "access", lambda p, mode: False if Path(p) == store and
                        mode & os.W_OK else real(p, mode))
    monkeypatch.setattr(_runner, "run_cases", lambda *a, **k: pytest.fail("work was done"))
    status = main(["sweep", str(SMOKE), "--smoke", "--store", str(store), "--workers", "1"])
    assert status == 2 and "the result store is read-only or unreadable" in \
        capsys.readouterr().err
    from scenarios import ResultStore

    with ResultStore(store, readonly=True) as ro:  # what `rodload report` opens: it reads
        assert ro.count() == 1


def test_cache_that_is_a_file_exits_2(tmp_path, capsys):
    (tmp_path / "cache").write_text("")
    status = main(["sweep", str(SMOKE), "--smoke", "--store", str(tmp_path / "s.sqlite"),
                   "--cache", str(tmp_path / "cache"), "--workers", "1"])
    assert status == 2 and "--cache: " in capsys.readouterr().err


def test_estimate_tip_wrenches_on_zero_shapes_is_an_empty_list():
    assert rodload.estimate_tip_wrenches(np.zeros((0, 50, 3)), ROD) == []
    with pytest.raises(ValueError, match="method: expected one of"):
        rodload.estimate_tip_wrenches(np.zeros((0, 50, 3)), ROD, method="nope")


def test_a_batch_names_the_implausible_shape(shape):
    batch = np.stack([shape, shape[::-1]])
    with pytest.raises(ValueError, match="shape 1: expected points ordered from the clamp"):
        rodload.estimate_tip_wrenches(batch, ROD)


# --- 10. command line: negative numbers, required options ---------------------------------------

def test_negative_numbers_in_exponent_notation(tmp_path, capsys):
    pytest.importorskip("sim")
    out = tmp_path / "shape.csv"
    status = main(["simulate", "--rod", str(ROD_FILE), "--force", "-1e-1", "0", "-.05",
                   "--moment", "0", "-2e-2", "0", "--gravity", "0", "0", "-9.81e0",
                   "--solver", "kirchhoff", "--points", "20", "-o", str(out)])
    assert status == 0
    table = np.loadtxt(out, delimiter=",", skiprows=1)
    np.testing.assert_allclose(table[-1, 4:7], [0, -2e-2, 0], atol=1e-12)  # m(L)
    capsys.readouterr()


@pytest.mark.parametrize("text", ["-1e-2", "-2.5E+3", "-.5", "-7", "-inf"])
def test_the_parser_reads_negative_numbers(text):
    from rodload_cli._common import NEGATIVE_NUMBER

    assert NEGATIVE_NUMBER.match(text)
    assert not NEGATIVE_NUMBER.match("-o") and not NEGATIVE_NUMBER.match("--force")


def test_required_options_are_shown_as_required(capsys):
    with pytest.raises(SystemExit):
        main(["simulate", "--help"])
    usage = capsys.readouterr().out.split("\n\n")[0]
    assert "--force X Y Z" in usage and "[--force" not in usage
    assert "[--gravity X Y Z]" in usage


def test_defaults_are_shown_as_values(capsys):
    with pytest.raises(SystemExit):
        main(["estimate", "--help"])
    text = " ".join(capsys.readouterr().out.split())
    assert f"default {rodload.DEFAULT_WINDOW};" in text and "(default 0 0 -9.81," in text
    assert "kirchhoff (the default with --points)" in text and "DEFAULT_WINDOW" not in text
    assert "image (the rod model fitted to the images: the default with --calib" in text


@pytest.mark.parametrize("command", ["simulate", "estimate", "render", "render-calibration",
                                     "calibrate", "study", "report", "sweep", "bench"])
def test_every_command_has_a_description(capsys, command):
    with pytest.raises(SystemExit):
        main([command, "--help"])
    text = capsys.readouterr().out
    assert len(text.split("\n\n")[1].split()) >= 8  # a paragraph between usage and options


# --- 11. outputs never overwrite inputs --------------------------------------------------------

@pytest.mark.parametrize("spelling", ["rod.toml", "./rod.toml", "sub/../rod.toml"])
def test_simulate_never_overwrites_its_rod_file(tmp_path, capsys, monkeypatch, spelling):
    monkeypatch.chdir(tmp_path)
    (tmp_path / "sub").mkdir()
    (tmp_path / "rod.toml").write_text(rodload.rod_to_toml(ROD))
    before = files_in(tmp_path)
    status = main(["simulate", "--rod", "rod.toml", "--force", "0", "0", "0", "--moment", "0",
                   "0", "0", "--solver", "kirchhoff", "-o", spelling])
    assert status == 2 and "would overwrite its own input" in capsys.readouterr().err
    assert files_in(tmp_path) == before


def test_simulate_onto_a_directory_exits_2_before_solving(tmp_path, capsys, monkeypatch):
    sim = pytest.importorskip("sim")
    monkeypatch.setattr(sim, "solve_rod", lambda *a, **k: pytest.fail("solved"))
    status = main(["simulate", "--rod", str(ROD_FILE), "--force", "0", "0", "0", "--moment",
                   "0", "0", "0", "-o", str(tmp_path)])
    assert status == 2 and "is a directory; expected the path of a file" in \
        capsys.readouterr().err


def test_simulate_says_what_it_wrote_into_a_new_directory(tmp_path, capsys):
    pytest.importorskip("sim")
    out = tmp_path / "new" / "deeper" / "s.csv"
    assert main(["simulate", "--rod", str(ROD_FILE), "--force", "0", "0", "0", "--moment", "0",
                 "0", "0", "--solver", "kirchhoff", "-o", str(out)]) == 0
    assert f"wrote {out}: 50 points" in capsys.readouterr().err
    assert sorted(files_in(tmp_path)) == ["new/deeper/s.csv"]  # no temporary file left


def test_simulate_that_does_not_converge_exits_5_and_writes_nothing(tmp_path, capsys,
                                                                     monkeypatch):
    sim = pytest.importorskip("sim")

    def fail(*args, **kwargs):
        raise sim.SolverDidNotConverge("stopped at 40 % of the load", 0.4)

    monkeypatch.setattr(sim, "solve_rod", fail)
    status = main(["simulate", "--rod", str(ROD_FILE), "--force", "0", "0", "0", "--moment",
                   "0", "0", "0", "-o", str(tmp_path / "s.csv")])
    assert status == 5 and "did not converge" in capsys.readouterr().err
    assert files_in(tmp_path) == {}


def test_calibrate_onto_a_directory_or_from_an_empty_one(tmp_path, capsys):
    (tmp_path / "views").mkdir()
    status = main(["calibrate", str(tmp_path / "views"), "-o", str(tmp_path)])
    assert status == 2 and "is a directory; expected the path of a file" in \
        capsys.readouterr().err
    status = main(["calibrate", str(tmp_path / "views"), "-o", str(tmp_path / "c.json")])
    err = capsys.readouterr().err
    assert status == 2 and "expected" in err and "found no CAMERA_KK.png" in err
    assert files_in(tmp_path) == {}


@pytest.mark.parametrize(("board", "message"), [
    ({"columns": "eleven", "rows": 8, "square": 0.02},
     "board.json: 'columns': expected a whole number >= 1 (inner corners), got 'eleven'"),
    ({"columns": 11, "rows": 8, "square": -0.02},
     "board.json: 'square': expected a side > 0 [m], got -0.02"),
    ([1, 2, 3], "expected a JSON object with columns, rows, square, got list"),
])
def test_calibration_values_are_checked_naming_file_and_key(tmp_path, capsys, board, message):
    views = tmp_path / "views"
    views.mkdir()
    for name in ("left_00.png", "right_00.png"):
        (views / name).write_bytes(b"")
    (views / "board.json").write_text(json.dumps(board))
    status = main(["calibrate", str(views), "-o", str(tmp_path / "c.json")])
    assert status == 2 and message in capsys.readouterr().err
    assert not (tmp_path / "c.json").exists()


# --- 12. files that are not what they should be -----------------------------------------------

def test_binary_points_file_names_the_file(tmp_path, capsys):
    path = tmp_path / "p.csv"
    path.write_bytes(b"\x89PNG\r\n\x1a\n\xf4\x00\x01" * 20)
    status, out, err = estimate(capsys, tmp_path, path)
    assert status == 2 and failed(out, 2)
    assert f"{path}: expected a CSV text file of points, got binary data" in err


def test_binary_rod_file_names_the_file(tmp_path, capsys, shape):
    rod = tmp_path / "rod.toml"
    rod.write_bytes(b"\xf4\xff\x00binary")
    status, _, err = estimate(capsys, tmp_path, write_csv(tmp_path / "p.csv", shape), rod=rod)
    assert status == 2 and f"{rod}: expected a rod file (TOML text), got binary data" in err


@pytest.mark.parametrize(("text", "message"), [
    ("x,y,z\n", "expected rows of points x, y, z [m] below the header row, got none"),
    ("", "expected rows of points x, y, z [m], got none"),
    ("# rodload points 1\n# frame: world\n# complete: true\ns,x,y,z\n",
     "expected rows of points x, y, z [m] below the header row, got none"),
])
def test_empty_and_header_only_points_files(tmp_path, capsys, text, message):
    path = tmp_path / "p.csv"
    path.write_text(text)
    status, out, err = estimate(capsys, tmp_path, path)
    assert status == 2 and failed(out, 2) and f"{path}: {message}" in err


def test_points_file_with_a_utf8_bom_reads(tmp_path, capsys, shape):
    path = tmp_path / "p.csv"
    path.write_bytes(b"\xef\xbb\xbf" + Path(write_csv(path, shape)).read_bytes())
    status, out, _ = estimate(capsys, tmp_path, path)
    assert status == 0 and json.loads(out)["at"] == "tip"


def test_rod_file_with_a_utf8_bom_reads(tmp_path):
    path = tmp_path / "rod.toml"
    path.write_bytes(b"\xef\xbb\xbf" + rodload.rod_to_toml(ROD).encode())
    assert rodload.load_rod(path) == ROD


@pytest.mark.parametrize("option", ["--points", "--rod"])
def test_a_directory_given_as_an_input_file(tmp_path, capsys, shape, option):
    csv = write_csv(tmp_path / "p.csv", shape)
    (tmp_path / "d").mkdir()
    argv = {"--points": csv, "--rod": str(ROD_FILE), option: str(tmp_path / "d")}
    status = main(["estimate", *[x for kv in argv.items() for x in kv]])
    assert status == 2 and "got a directory" in capsys.readouterr().err


def test_readable_summary_unless_json(tmp_path, capsys, shape):
    csv = write_csv(tmp_path / "p.csv", shape)
    assert main(["estimate", "--points", csv, "--rod", str(ROD_FILE)]) == 0
    out = capsys.readouterr().out
    assert out.startswith("force  (tip): ") and "N m" in out and "{" not in out
    with pytest.raises(json.JSONDecodeError):
        json.loads(out)


# --- Ctrl-C on a Dask sweep: one line ---------------------------------------------------------

SWEEP = textwrap.dedent("""
    import sys, time
    from scenarios import ResultStore, run_cases

    def measure(case):
        time.sleep(0.5)
        return {"status": "ok", "reason": None, "result": {"x": case["x"]}}

    if __name__ == "__main__":
        cases = [{"study": "toy", "x": i} for i in range(400)]
        try:
            with ResultStore(sys.argv[1]) as store:
                print("started", flush=True)
                run_cases(cases, store, measure, workers=2, progress=False, code="t")
        except KeyboardInterrupt:
            print("interrupted", file=sys.stderr)
            sys.exit(130)
""")


@pytest.mark.slow
def test_ctrl_c_on_a_dask_sweep_prints_one_line(tmp_path):
    script = tmp_path / "sweep.py"
    script.write_text(SWEEP)
    db = tmp_path / "s.sqlite"
    env = {**os.environ, "PYTHONPATH": f"{ROOT}:{tmp_path}"}
    proc = subprocess.Popen([sys.executable, str(script), str(db)], env=env,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            start_new_session=True)
    from scenarios import ResultStore, StoreError

    try:
        deadline = time.monotonic() + 120
        while time.monotonic() < deadline:  # interrupt once cases are being stored
            try:
                with ResultStore(db, readonly=True) as store:
                    if store.count() >= 2:
                        break
            except StoreError:  # not there yet, or its schema not yet written
                pass
            time.sleep(0.2)
        os.killpg(proc.pid, signal.SIGINT)  # as the terminal does: the whole process group
        _, err = proc.communicate(timeout=60)
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.communicate()
    assert proc.returncode == 130
    assert err.splitlines() == ["interrupted"], err[-2000:]


def test_an_infrastructure_error_in_a_preparation_stops_before_the_cases(tmp_path):
    from scenarios import InfrastructureError, ResultStore, run_cases

    def prepare(item):
        raise PermissionError(13, "Permission denied", str(tmp_path / "cache"))

    with ResultStore(tmp_path / "s.sqlite") as store:
        with pytest.raises(InfrastructureError, match="preparing shape .*Permission denied"):
            run_cases(toy_cases(3), store, lambda c: pytest.fail("a case ran"), workers=1,
                      prepare=prepare, prepare_items=[{"what": "shape"}], progress=False)
        assert store.count() == 0


def test_points_and_rod_files_swapped(tmp_path, capsys, shape):
    csv = write_csv(tmp_path / "p.csv", shape)
    status = main(["estimate", "--points", str(ROD_FILE), "--rod", csv])
    err = capsys.readouterr().err
    assert status == 2 and f"{ROD_FILE}: line " in err and "expected columns x, y, z" in err


@pytest.mark.parametrize("delimiter", [";", "\t", " ", ", "])
@pytest.mark.parametrize("header", [True, False])
def test_semicolon_tab_or_space_separated_points_read_as_commas(tmp_path, capsys, shape,
                                                                delimiter, header):
    path = tmp_path / "p.csv"
    head = [delimiter.join("xyz")] if header else []
    rows = [delimiter.join(repr(float(v)) for v in p) for p in shape]
    path.write_text("\n".join(head + rows) + "\n")
    status, out, err = estimate(capsys, tmp_path, path)
    commas = write_csv(tmp_path / "c.csv", shape)
    assert status == 0, err
    assert main(["estimate", "--points", commas, "--rod", str(ROD_FILE), "--json"]) == 0
    reference = json.loads(capsys.readouterr().out)
    assert json.loads(out)["force"] == reference["force"]


def test_points_with_another_separator_name_how_they_were_read(tmp_path, capsys, shape):
    path = tmp_path / "p.csv"
    path.write_text("x|y|z\n" + "\n".join("|".join(map(str, p)) for p in shape) + "\n")
    status, out, err = estimate(capsys, tmp_path, path)
    assert status == 2 and "expected columns x, y, z" in failed(out, 2)
    assert "header read as whitespace-separated: ['x|y|z']; columns are separated by commas, " \
           "semicolons, tabs or spaces" in err


def test_rod_file_naming_a_key_twice_or_in_a_table(tmp_path, capsys, shape):
    rod = tmp_path / "rod.toml"
    rod.write_text("[rod]\n" + rodload.rod_to_toml(ROD))
    status, _, err = estimate(capsys, tmp_path, write_csv(tmp_path / "p.csv", shape), rod=rod)
    assert status == 2 and "unknown key(s) ['rod']" in err and "missing" not in err


def test_a_rod_curled_back_to_its_clamp_is_told_from_its_reverse():
    # A planar circle of 0.98 of a turn: the tip ends 5 mm from the clamp (within the
    # tolerance), so only the clamp's direction tells the base from the tip.
    s = np.linspace(0, ROD.length, N)
    radius = ROD.length / (2 * np.pi * 0.98)
    curl = np.stack([radius * np.sin(s / radius), radius * (1 - np.cos(s / radius)),
                     0 * s], -1)
    assert np.linalg.norm(curl[-1]) < rodload.LENGTH_TOLERANCE * ROD.length
    cover = rodload.coverage_of_points(curl[None], ROD.length, rodload.clamp_pose())
    assert cover.at_tip[0] and cover.s_start[0] == 0
    with pytest.raises(ValueError, match="got them reversed"):
        rodload.coverage_of_points(curl[::-1][None], ROD.length, rodload.clamp_pose())


@pytest.mark.parametrize("n", [8, 11, 50])
def test_few_points_on_a_strongly_bent_rod_measure_its_length(n):
    from rodload._plausibility import arc_length_of_noisy_points

    # One full turn of a circle: the chords of 8 points are 3.3 % short of the arc, of 11
    # points 1.6 %; each chord taken as the arc that turns by its neighbours' angle is exact
    # on a circle sampled evenly.
    s = np.linspace(0, ROD.length, n)
    radius = ROD.length / (2 * np.pi)
    circle = np.stack([radius * np.sin(s / radius), radius * (1 - np.cos(s / radius)),
                       0 * s], -1)
    assert arc_length_of_noisy_points(circle[None], np.zeros(1))[0] == pytest.approx(
        ROD.length, rel=1e-12)
    # A clothoid (curvature 80 s, to 21 1/m at the tip), 11 points: chords 0.40 % short,
    # corrected 1.1e-4 short (bound twice that).
    fine = np.linspace(0, ROD.length, 200001)
    theta = 40 * fine**2
    xy = np.concatenate([[[0, 0]], np.cumsum(np.stack([np.cos(theta[:-1]), np.sin(theta[:-1])],
                                                      -1) * np.diff(fine)[:, None], 0)])
    pts = np.column_stack([xy[np.linspace(0, 200000, 11).astype(int)], np.zeros(11)])
    length = arc_length_of_noisy_points(pts[None], np.zeros(1))[0]
    assert abs(length / ROD.length - 1) < 2.2e-4
