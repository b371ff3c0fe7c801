import math

import pytest

from rodload import Rod, load_rod, rod_from_dict, rod_to_toml

PAPER = dict(length=0.26, radius=0.5e-3, young_modulus=81e9, shear_modulus=32e9, density=2000)


def test_derived_quantities_of_a_circular_section():
    rod = Rod(**PAPER)
    r = 0.5e-3
    assert rod.area == pytest.approx(math.pi * r**2)
    assert rod.second_moment == pytest.approx(math.pi * r**4 / 4)
    assert rod.polar_moment == pytest.approx(2 * rod.second_moment)
    assert rod.bending_stiffness == pytest.approx(81e9 * math.pi * r**4 / 4)
    assert rod.torsional_stiffness == pytest.approx(32e9 * math.pi * r**4 / 2)
    assert rod.mass_per_length == pytest.approx(2000 * math.pi * r**2)


@pytest.mark.parametrize("field", sorted(PAPER))
@pytest.mark.parametrize("bad", [0.0, -1.0, float("nan"), float("inf")])
def test_bad_values_name_the_field(field, bad):
    with pytest.raises(ValueError, match=rf"Rod\.{field}: expected a finite value > 0, got"):
        Rod(**{**PAPER, field: bad})


def test_rod_file_round_trip(tmp_path):
    path = tmp_path / "rod.toml"
    path.write_text(rod_to_toml(Rod(**PAPER)))
    assert load_rod(path) == Rod(**PAPER)


def test_rod_file_unknown_and_missing_keys_are_named(tmp_path):
    with pytest.raises(ValueError, match=r"unknown key\(s\) \['colour'\]"):
        rod_from_dict({**PAPER, "colour": "red"})
    values = dict(PAPER)
    del values["density"]
    with pytest.raises(ValueError, match=r"missing key\(s\) \['density'\]"):
        rod_from_dict(values)
    path = tmp_path / "bad.toml"
    path.write_text("length = [")
    with pytest.raises(ValueError, match="not valid TOML"):
        load_rod(path)
    with pytest.raises(ValueError, match="cannot read rod file"):
        load_rod(tmp_path / "absent.toml")
