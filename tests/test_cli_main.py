"""The command line as a whole: option syntax shared by every command, help, --version,
--json errors and the cost of starting."""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

from rodload_cli._common import VectorAction
from rodload_cli.main import build_parser, main

ROOT = Path(__file__).resolve().parent.parent
ROD_FILE = ROOT / "scenarios" / "rods" / "paper_sim.toml"


def subparsers(parser: argparse.ArgumentParser) -> dict[str, argparse.ArgumentParser]:
    action = next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction))
    return dict(action.choices)


def vector_options() -> list[tuple[str, str]]:
    """(command, option) of every 3-vector option of every command."""
    return [(name, a.option_strings[0]) for name, p in subparsers(build_parser()).items()
            for a in p._actions if isinstance(a, VectorAction)]


# --- item 3: one syntax for a 3-vector, every command ----------------------------------------

def test_every_three_number_option_is_a_vector_option():
    """No option of any command takes three numbers other than through `VectorAction`
    (nargs=3, or a string parsed later, as reconstruct's clamp options were)."""
    found = set(vector_options())
    assert {("simulate", "--force"), ("simulate", "--moment"), ("simulate", "--gravity"),
            ("estimate", "--gravity"), ("estimate", "--clamp-position"),
            ("estimate", "--clamp-direction"), ("reconstruct", "--clamp-position"),
            ("reconstruct", "--clamp-direction")} <= found
    for name, p in subparsers(build_parser()).items():
        for a in p._actions:
            if isinstance(a, VectorAction):
                continue
            assert a.nargs != 3 and "X,Y,Z" not in str(a.metavar), (name, a.option_strings)


REQUIRED = {"simulate": ["--rod", "r", "--force", "0", "0", "0", "--moment", "0", "0", "0",
                         "-o", "o"],
            "estimate": ["--points", "p", "--rod", "r"],
            "reconstruct": ["--calib", "c", "-o", "o"],
            "track": ["--calib", "c", "--rod", "r", "--frames", "d", "-o", "o"]}


@pytest.mark.parametrize(("command", "option"), vector_options())
@pytest.mark.parametrize("words", [["-2e-2", "0", "1.5"], ["-2e-2,0,1.5"], ["-2e-2, 0, 1.5"],
                                   ["-2e-2,", "0,", "1.5"], ["=-2e-2,0,1.5"]])
def test_a_vector_reads_as_x_y_z_or_x_comma_y_comma_z(command, option, words):
    argv = [command, *REQUIRED[command]]
    argv += [option + words[0]] if words[0].startswith("=") else [option, *words]
    args = build_parser().parse_args(argv)
    assert getattr(args, option[2:].replace("-", "_")) == (-2e-2, 0.0, 1.5)


@pytest.mark.parametrize(("command", "option"), vector_options())
def test_a_vector_of_two_numbers_names_the_option_and_both_forms(capsys, command, option):
    with pytest.raises(SystemExit) as info:
        main([command, *REQUIRED[command], option, "1,2"])
    err = capsys.readouterr().err
    assert info.value.code == 2
    assert f"usage: rodload {command}" in err and "unrecognized arguments" not in err
    assert f"argument {option}: expected three numbers, as X Y Z or X,Y,Z, got 2 ('1,2')" in err


def test_reconstructs_clamp_pose_takes_the_parsed_vectors():
    from rodload_cli.vision import clamp_pose

    args = build_parser().parse_args(["reconstruct", "--calib", "c", "-o", "o",
                                      "--clamp-position", "0.1", "-2e-2", "0",
                                      "--clamp-direction", "0,0,-1"])
    position, direction = clamp_pose(args, None)
    assert position.tolist() == [0.1, -0.02, 0.0] and direction.tolist() == [0.0, 0.0, -1.0]


# --- item 5: --json errors, --version --------------------------------------------------------

def test_version_is_the_package_metadatas(capsys):
    from importlib import metadata

    with pytest.raises(SystemExit) as info:
        main(["--version"])
    assert info.value.code == 0
    assert capsys.readouterr().out == f"rodload {metadata.version('rodload')}\n"


@pytest.mark.parametrize("argv", [["estimate", "--json", "--points", "p.csv"],
                                  ["estimate", "--json", "--points", "p", "--rod", "r",
                                   "--gravity", "1,2"],
                                  ["bench", "--json", "--only", "nothing"]])
def test_json_reports_a_refused_command_line_on_stdout(capsys, argv):
    with pytest.raises(SystemExit) as info:
        main(argv)
    out, err = capsys.readouterr()
    data = json.loads(out)
    assert info.value.code == 2 and data["status"] == "bad input" and data["exit_status"] == 2
    assert data["message"] in err and "usage:" in err


def test_json_reports_a_bad_input_file_on_stdout(tmp_path, capsys):
    missing = tmp_path / "none.csv"
    status = main(["estimate", "--json", "--points", str(missing), "--rod", str(ROD_FILE)])
    out, err = capsys.readouterr()
    assert status == 2 and json.loads(out) == {
        "status": "bad input", "exit_status": 2, "message": err.split("error: ", 1)[1].strip()}
    assert str(missing) in json.loads(out)["message"]


def test_without_json_errors_print_nothing_on_stdout(tmp_path, capsys):
    status = main(["estimate", "--points", str(tmp_path / "none.csv"), "--rod", str(ROD_FILE)])
    out, err = capsys.readouterr()
    assert status == 2 and out == "" and "none.csv" in err


# --- item 6: help ------------------------------------------------------------------------------

def test_every_option_that_takes_a_value_shows_its_default():
    """Each option with a value (not a flag, not required) says its default in its help."""
    missing = []
    for name, p in subparsers(build_parser()).items():
        formatter = p._get_formatter()
        for a in p._actions:
            if not a.option_strings or a.nargs == 0 or a.required:
                continue
            text = formatter._expand_help(a) if a.help else ""  # as --help prints it
            if "default" not in text:
                missing.append(f"{name} {a.option_strings[0]}: {text!r}")
    assert not missing, "\n".join(missing)


def test_study_cache_help_says_what_the_code_uses(tmp_path, capsys, monkeypatch):
    """The help's default is the folder the code uses (`cache` beside the store file)."""
    import rodload_cli.study as study

    with pytest.raises(SystemExit):
        main(["study", "--help"])
    text = " ".join(capsys.readouterr().out.split())
    assert "(default: the folder 'cache' in the store's folder, .rodload/cache for the " \
           "default store)" in text
    (tmp_path / "s").mkdir()
    (tmp_path / "s" / "cache").write_text("a file where the cache folder would be")
    status = main(["sweep", str(ROOT / "scenarios" / "fig9_internal_moments.toml"), "--store",
                   str(tmp_path / "s" / "r.sqlite"), "--workers", "1", "--no-progress"])
    assert status == 2
    assert f"--cache: {tmp_path / 's' / 'cache'} is a file" in capsys.readouterr().err
    assert study.DEFAULT_STORE.parent / "cache" == Path(".rodload") / "cache"


def test_readme_set_up_names_dev_py_rodload():
    readme = (ROOT / "README.md").read_text()
    setup = readme.split("## Set up and run", 1)[1].split("\n## ", 1)[0]
    assert "python3 dev.py rodload ARGS" in setup
    block = setup.split("```sh\n", 1)[1].split("```", 1)[0]
    assert block.count("python3 dev.py") == 2  # the two set-up commands, no third
    assert "rodload ARGS" in (ROOT / "dev.py").read_text()


def test_reconstruct_names_its_method_in_the_progress(tmp_path, capsys, monkeypatch):
    import numpy as np

    import rodload.vision
    import rodload_cli.vision as vision

    class Stop(Exception):
        pass

    class Cameras:
        names = ("left", "right")
        notes = {}

        def __len__(self):
            return 2

    def reconstruct(*args, **kwargs):
        raise Stop

    monkeypatch.setattr(vision, "read_calibration", lambda path: Cameras())
    monkeypatch.setattr(vision, "read_image", lambda path: np.zeros((4, 4), np.uint8))
    monkeypatch.setattr(vision, "in_clamp_frame", lambda path: True)
    monkeypatch.setattr(rodload.vision, "reconstruct", reconstruct)
    for method, doing in [("epipolar", "matching along epipolar lines and triangulating"),
                          ("curve", "fitting one curve to the rod in 2 views")]:
        with pytest.raises(Stop):
            main(["reconstruct", "--calib", "c.json", "--left", "l.png", "--right", "r.png",
                  "--method", method, "-o", str(tmp_path / "p.csv")])
        err = capsys.readouterr().err
        assert f"rodload reconstruct: {doing} (--method {method}) ..." in err
        assert "curve" not in err or method == "curve"


# --- item 6: what --help and --version import -------------------------------------------------

HEAVY = ("numpy", "scipy", "cv2", "matplotlib", "dask", "distributed", "exudyn", "rodload",
         "sim", "scenarios")


@pytest.mark.parametrize("argv", [["--help"], ["--version"], *[[c, "--help"] for c in (
    "simulate", "estimate", "render", "render-calibration", "calibrate", "reconstruct", "track",
    "study", "report", "sweep", "bench")]])
def test_help_and_version_import_no_numerical_library(argv):
    code = ("import sys\nfrom rodload_cli.main import main\ntry:\n    main(sys.argv[1:])\n"
            "except SystemExit as e:\n    assert e.code == 0, e.code\n"
            f"print(sorted(m for m in sys.modules if m.split('.')[0] in {HEAVY!r}))")
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    done = subprocess.run([sys.executable, "-c", code, *argv], env=env, cwd=ROOT,
                          capture_output=True, text=True, timeout=60)
    assert done.returncode == 0, done.stderr
    assert done.stdout.splitlines()[-1] == "[]"
