"""`rodload estimate --points DIR` (or a glob): one row per points file, in one process.

Known answers: points of the Kirchhoff rod's own shapes (`kirchhoff_shape_from_tip_wrench`)
for two tip wrenches, a file that is not points, and a straight rod (singular); each row
equals the single-file command's estimate.
"""

import csv
import io
import json

import numpy as np
import pytest

import rodload
from rodload_cli.main import main

ROD_FILE = "scenarios/rods/paper_sim.toml"
ROD = rodload.load_rod(ROD_FILE)
WRENCHES = {"a.csv": ((0.0, -0.3, -0.5), (0.01, 0.0, 0.005)),
            "b.csv": ((0.2, 0.1, -0.4), (0.0, 0.01, 0.0))}


@pytest.fixture(scope="module")
def folder(tmp_path_factory):
    root = tmp_path_factory.mktemp("points")
    s = np.linspace(0, ROD.length, 60)
    for name, (force, moment) in WRENCHES.items():
        shape = rodload.kirchhoff_shape_from_tip_wrench(ROD, force, moment, gravity=(0, 0, 0))
        np.savetxt(root / name, shape.positions(s), delimiter=",", header="x,y,z",
                   comments="")
    (root / "c.csv").write_text("x,y,z\nnot,a,number\n")
    straight = np.column_stack([s, np.zeros_like(s), np.zeros_like(s)])
    np.savetxt(root / "d.csv", straight, delimiter=",", header="x,y,z", comments="")
    (root / "notes.txt").write_text("not a points file: not read\n")
    return root


def test_a_folder_gives_one_row_per_csv_file(folder, capsys):
    status = main(["estimate", "--points", str(folder), "--rod", ROD_FILE,
                   "--gravity", "0", "0", "0"])
    captured = capsys.readouterr()
    assert status == 6
    rows = list(csv.DictReader(io.StringIO(captured.out)))
    assert [r["file"].rsplit("/", 1)[1] for r in rows] == ["a.csv", "b.csv", "c.csv", "d.csv"]
    assert [r["exit_status"] for r in rows] == ["0", "0", "2", "3"]
    assert [r["status"] for r in rows] == ["done", "done", "failed", "singular"]
    assert "line 2" in rows[2]["reason"] and rows[2]["fx"] == ""
    assert rows[3]["reason"].startswith("no estimate (singular)")
    for row, (force, moment) in zip(rows[:2], WRENCHES.values(), strict=False):
        w = np.array([float(row[k]) for k in ("fx", "fy", "fz", "mx", "my", "mz")])
        err = np.abs(w - np.r_[force, moment])
        print(row["file"], np.round(err, 6))
        # measured at most 2.4e-4 N and 1.1e-5 N m (kirchhoff on exact points, 60 of them)
        assert np.all(err[:3] < 5e-4) and np.all(err[3:] < 2.5e-5)
    assert ("rodload estimate: 4 files: 2 done and reliable, 2 flagged, singular or failed"
            in captured.err)


def test_each_row_equals_the_single_file_estimate(folder, capsys):
    assert main(["estimate", "--points", str(folder / "*.csv"), "--rod", ROD_FILE,
                 "--json"]) == 6
    many = [json.loads(line) for line in capsys.readouterr().out.splitlines()]
    assert len(many) == 4
    for row in many[:2]:
        assert main(["estimate", "--points", row["file"], "--rod", ROD_FILE, "--json"]) == 0
        one = json.loads(capsys.readouterr().out)
        assert row["force"] == one["force"] and row["moment"] == one["moment"]
        assert row["force_std"] == one["force_std"]


def test_a_folder_or_pattern_without_files_is_bad_input(tmp_path, capsys):
    assert main(["estimate", "--points", str(tmp_path / "*.csv"), "--rod", ROD_FILE]) == 2
    assert "got a pattern that matches no file" in capsys.readouterr().err
