"""`rodload simulate`: CSV columns and rows, and exit status 2 with a message on bad input."""

import numpy as np
import pytest

from rodload import Rod, rod_to_toml
from rodload_cli.main import main

ROD = Rod(0.26, 0.0005, 81e9, 32e9, 2000.0)


@pytest.fixture()
def rod_file(tmp_path):
    path = tmp_path / "rod.toml"
    path.write_text(rod_to_toml(ROD))
    return str(path)


def read_csv(path):
    with open(path) as f:
        header = f.readline().strip().split(",")
    return header, np.loadtxt(path, delimiter=",", skiprows=1)


@pytest.mark.parametrize("solver", ["exudyn", "kirchhoff"])
def test_writes_one_row_per_sample(tmp_path, rod_file, solver):
    out = tmp_path / "shape.csv"
    status = main(["simulate", "--rod", rod_file, "--force", "0", "-0.1", "0.05",
                   "--moment", "0.01", "0", "-0.005", "--points", "21", "--solver", solver,
                   "-o", str(out)])
    assert status == 0
    header, table = read_csv(out)
    assert header[:7] == ["s", "x", "y", "z", "mx", "my", "mz"]
    assert header[7:10] == ["ux", "uy", "uz"] and len(header) == 19
    assert table.shape == (21, 19)
    np.testing.assert_allclose(table[:, 0], np.linspace(0, ROD.length, 21), atol=1e-15)
    np.testing.assert_allclose(table[0, 1:4], 0, atol=1e-12)  # clamp at the origin
    np.testing.assert_allclose(table[-1, 4:7], [0.01, 0, -0.005], atol=1e-12)  # m(L)
    steps = np.linalg.norm(np.diff(table[:, 1:4], axis=0), axis=1)
    assert steps == pytest.approx(ROD.length / 20, rel=1e-3)  # inextensible, nearly


def test_default_points_and_gravity(tmp_path, rod_file):
    out = tmp_path / "shape.csv"
    assert main(["simulate", "--rod", rod_file, "--force", "0", "0", "0", "--moment", "0", "0",
                 "0", "--solver", "kirchhoff", "-o", str(out)]) == 0
    _, table = read_csv(out)
    assert table.shape[0] == 50
    q = ROD.weight_per_length * 9.81 / 9.80665
    assert -table[-1, 3] == pytest.approx(q * ROD.length**4 / (8 * ROD.bending_stiffness),
                                          rel=1e-3)
    # clamp moment of the self-weight alone: (L/2) e_x x (q L) (-e_z) = (0, q L^2 / 2, 0)
    assert table[0, 5] == pytest.approx(q * ROD.length**2 / 2, rel=1e-3)


@pytest.mark.parametrize(("args", "message"), [
    (["--force", "0", "0"],
     "argument --force: expected three numbers, as X Y Z or X,Y,Z, got 2 ('0 0')"),
    (["--force", "0,0"], "argument --force: expected three numbers, as X Y Z or X,Y,Z, got 2"),
    (["--force", "0,0,0,1"], "argument --force: expected three numbers, as X Y Z or X,Y,Z, "
                             "got 4 ('0,0,0,1')"),
    (["--force", "0,,0"], "argument --force: expected a number, got ''"),
    (["--force", "0", "0", "x"], "argument --force: expected a number, got 'x'"),
    (["--force", "0", "0", "nan"], "expected a finite number, got 'nan'"),
    (["--force", "0,0,nan"], "argument --force: expected a finite number, got 'nan'"),
    (["--points", "0"], "argument --points: expected a whole number >= 2, got 0"),
    (["--points", "1"], "argument --points: expected a whole number >= 2, got 1"),
    (["--elements", "two"], "argument --elements: expected a whole number, got 'two'"),
    (["--solver", "ansys"], "argument --solver: invalid choice: 'ansys'"),
])
def test_bad_arguments_exit_2_with_a_message(tmp_path, rod_file, capsys, args, message):
    base = {"--force": ["0", "0", "0"], "--moment": ["0", "0", "0"]}
    argv = ["simulate", "--rod", rod_file, "-o", str(tmp_path / "x.csv")]
    for flag, values in base.items():
        if flag not in args:
            argv += [flag, *values]
    with pytest.raises(SystemExit) as info:
        main(argv + args)
    assert info.value.code == 2
    assert message in capsys.readouterr().err


def test_missing_force_exits_2_and_usage_shows_it_required(tmp_path, rod_file, capsys):
    with pytest.raises(SystemExit) as info:
        main(["simulate", "--rod", rod_file, "-o", str(tmp_path / "x.csv"), "--moment", "0",
              "0", "0"])
    err = capsys.readouterr().err
    assert info.value.code == 2
    assert "the following arguments are required: --force" in err
    usage = err.split("error:")[0]
    assert "--force X Y Z" in usage and "[--force" not in usage and "[--moment" not in usage


def test_bad_rod_file_exits_2_naming_the_key(tmp_path, capsys):
    bad = tmp_path / "bad.toml"
    bad.write_text(rod_to_toml(ROD).replace("density", "densty"))
    status = main(["simulate", "--rod", str(bad), "--force", "0", "0", "0", "--moment", "0", "0",
                   "0", "-o", str(tmp_path / "x.csv")])
    assert status == 2
    assert "unknown key(s) ['densty']" in capsys.readouterr().err


def test_output_into_a_missing_directory_creates_it(tmp_path, rod_file, capsys):
    out = tmp_path / "no" / "dir.csv"
    status = main(["simulate", "--rod", rod_file, "--force", "0", "0", "0", "--moment", "0", "0",
                   "0", "--solver", "kirchhoff", "-o", str(out)])
    assert status == 0 and out.is_file()
    assert f"wrote {out}: 50 points" in capsys.readouterr().err


def test_unwritable_output_exits_2(tmp_path, rod_file, capsys):
    blocker = tmp_path / "file"
    blocker.write_text("")
    status = main(["simulate", "--rod", rod_file, "--force", "0", "0", "0", "--moment", "0", "0",
                   "0", "--solver", "kirchhoff", "-o", str(blocker / "dir.csv")])
    assert status == 2
    assert "cannot write" in capsys.readouterr().err


def test_a_load_beyond_the_kirchhoff_bound_exits_5_at_once(tmp_path, rod_file, capsys):
    import time

    t0 = time.perf_counter()
    status = main(["simulate", "--rod", rod_file, "--solver", "kirchhoff", "--force", "0", "0",
                   "0", "--moment", "1e3", "0", "0", "-o", str(tmp_path / "x.csv")])
    assert status == 5
    assert "did not converge" in capsys.readouterr().err
    assert time.perf_counter() - t0 < 5.0  # refused before integrating (it took minutes)
    assert not (tmp_path / "x.csv").exists()


def test_elements_help_shows_the_simulators_defaults(capsys):
    import sim
    from rodload_cli.simulate import DEFAULT_ELEMENTS, DEFAULT_KNOTS
    from sim._kirchhoff import DEFAULT_KNOTS as SIM_KNOTS

    assert (DEFAULT_ELEMENTS, DEFAULT_KNOTS) == (sim.DEFAULT_ELEMENTS, SIM_KNOTS)
    with pytest.raises(SystemExit):
        main(["simulate", "--help"])
    text = " ".join(capsys.readouterr().out.split())
    assert f"(default {DEFAULT_ELEMENTS} elements, {DEFAULT_KNOTS} knots)" in text
