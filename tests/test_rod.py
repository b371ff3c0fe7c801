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


# -- rods of sections ----------------------------------------------------------------------

import numpy as np  # noqa: E402

from rodload import NonUniformRodError, RodSection  # noqa: E402

STEPPED = """
[[section]]
length = 0.1
radius = 0.8e-3
young_modulus = 70e9
shear_modulus = 26e9
density = 2700.0

[[section]]
length = 0.06
radius = 0.5e-3
inner_radius = 0.2e-3
young_modulus = 81e9
shear_modulus = 32e9
density = 2000.0
end_radius = 0.4e-3
"""


def _stepped(tmp_path):
    path = tmp_path / "stepped.toml"
    path.write_text(STEPPED)
    return load_rod(path)


def test_sections_give_the_values_along_the_rod(tmp_path):
    rod = _stepped(tmp_path)
    assert rod.length == pytest.approx(0.16) and not rod.uniform
    s = np.array([0.0, 0.05, 0.1, 0.13, 0.16])
    r = rod.radius_at(s)
    assert r == pytest.approx([0.8e-3, 0.8e-3, 0.5e-3, 0.45e-3, 0.4e-3])
    ei = rod.bending_stiffness_at(s)
    assert ei[1] == pytest.approx(70e9 * math.pi * 0.8e-3**4 / 4)
    assert ei[3] == pytest.approx(81e9 * math.pi * (0.45e-3**4 - 0.2e-3**4) / 4)
    assert rod.torsional_stiffness_at(0.13) == pytest.approx(
        32e9 * math.pi * (0.45e-3**4 - 0.2e-3**4) / 2)
    assert rod.mass_per_length_at(0.13) == pytest.approx(
        2000 * math.pi * (0.45e-3**2 - 0.2e-3**2))
    assert rod.bending_stiffness_at(s.reshape(5, 1)).shape == (5, 1)  # any shape
    x = np.linspace(0, 0.16, 200001)
    assert rod.mass == pytest.approx(np.trapezoid(rod.mass_per_length_at(x), x), rel=1e-4)
    assert rod.mass_from_clamp(0.1) == pytest.approx(2700 * math.pi * 0.8e-3**2 * 0.1)
    assert rod.mean_bending_stiffness == pytest.approx(
        np.trapezoid(rod.bending_stiffness_at(x), x) / 0.16, rel=1e-4)


def test_a_uniform_rod_is_one_section_and_its_functions_are_constant():
    rod = Rod(**PAPER)
    assert rod.uniform and len(rod.sections) == 1
    assert rod.bending_stiffness_at([0.0, 0.26]) == pytest.approx([rod.bending_stiffness] * 2)
    assert rod.mass_from_clamp(0.26) == pytest.approx(rod.mass_per_length * 0.26)
    assert rod.mean_bending_stiffness == rod.bending_stiffness
    one = Rod(sections=[RodSection(0.26, 0.5e-3, 81e9, 32e9, 2000)])
    assert one == rod


def test_scalar_properties_raise_on_a_rod_of_sections(tmp_path):
    rod = _stepped(tmp_path)
    for name in ("bending_stiffness", "radius", "mass_per_length", "torsional_stiffness",
                 "young_modulus", "natural_curvature", "weight_per_length"):
        with pytest.raises(NonUniformRodError, match=rf"Rod\.{name}: defined for a uniform "
                                                     rf"rod, this one has 2 sections"):
            getattr(rod, name)


def test_rod_file_with_sections_round_trips(tmp_path):
    rod = _stepped(tmp_path)
    path = tmp_path / "again.toml"
    path.write_text(rod_to_toml(rod))
    assert load_rod(path) == rod
    assert rod_from_dict(rod.as_dict()) == rod


def test_each_section_is_checked_and_named():
    good = dict(length=0.1, radius=0.5e-3, young_modulus=70e9, shear_modulus=26e9,
                density=2700.0)
    with pytest.raises(ValueError, match=r"section 2 of 2 \(from the clamp\): young_modulus: "
                                         r"expected a value in .*GPa"):
        rod_from_dict({"section": [good, {**good, "young_modulus": 70.0}]})
    with pytest.raises(ValueError, match=r"section 1 of 2 \(from the clamp\): unknown key"):
        rod_from_dict({"section": [{**good, "colour": 1}, good]})
    with pytest.raises(ValueError, match=r"section 2 of 2 .*inner_radius: expected a value "
                                         r"below the end_radius"):
        rod_from_dict({"section": [good, {**good, "inner_radius": 0.3e-3,
                                          "end_radius": 0.2e-3}]})
    # slender against the whole rod: a short section of a long rod is fine
    short = {**good, "length": 0.005, "radius": 1e-3}
    assert rod_from_dict({"section": [good, short]}).length == pytest.approx(0.105)
    with pytest.raises(ValueError, match=r"section 2 of 2 .*radius: expected a slender rod"):
        rod_from_dict({"section": [good, {**short, "radius": 6e-3}]})
