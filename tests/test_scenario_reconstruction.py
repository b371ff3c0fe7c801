"""The stereo measurement's reconstruction method in scenario files."""

import re

import pytest

from scenarios import ScenarioError, case_hash, load_scenario
from scenarios._scenario import RECONSTRUCTIONS

STEREO = """
title = "t"
rod = "rods/paper_sim.toml"
methods = ["kirchhoff"]
windows = ["default"]
seeds = 1

[[load]]
name = "a"
force = [0.0, 0.1, 0.0]

[[measurement]]
kind = "stereo"
"""


def cases(tmp_path, extra=""):
    path = tmp_path / "s.toml"
    path.write_text(STEREO + extra)
    return load_scenario(path).cases


def test_the_methods_are_the_vision_modules():
    from rodload.vision import METHODS

    assert RECONSTRUCTIONS == METHODS


def test_curve_is_the_default_and_epipolar_keeps_the_old_case(tmp_path):
    default = cases(tmp_path)[0]
    assert default["measurement"]["reconstruction"] == "curve"
    epipolar = cases(tmp_path, 'reconstruction = "epipolar"\n')[0]
    # an epipolar case is the stereo case as written before the key existed: same hash
    assert "reconstruction" not in epipolar["measurement"]
    old = dict(default, measurement={k: v for k, v in default["measurement"].items()
                                     if k != "reconstruction"})
    assert case_hash(epipolar) == case_hash(old) != case_hash(default)
    both = cases(tmp_path, 'reconstruction = ["curve", "epipolar"]\n')
    assert len({case_hash(c) for c in both}) == 2


def test_an_unknown_method_is_named(tmp_path):
    with pytest.raises(ScenarioError, match=re.escape(
            "measurement[0].reconstruction: expected one of ['curve', 'epipolar'], got 'magic'")):
        cases(tmp_path, 'reconstruction = "magic"\n')
