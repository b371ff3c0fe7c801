"""The command line as a whole: option syntax shared by every command, help, --version,
--json errors and the cost of starting."""

from __future__ import annotations

import argparse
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
            "reconstruct": ["--calib", "c", "-o", "o"]}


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
