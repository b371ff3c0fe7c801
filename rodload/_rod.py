"""The rod: geometry and material of a straight, isotropic, circular rod (SI units)."""

from __future__ import annotations

import math
import tomllib
from dataclasses import asdict, dataclass, fields
from pathlib import Path

STANDARD_GRAVITY = 9.80665  # [m/s^2], only for `weight_per_length`

_ROD_KEYS = ("length", "radius", "young_modulus", "shear_modulus", "density")
_OPTIONAL_KEYS = ("natural_curvature",)  # may be left out of a rod file


@dataclass(frozen=True)
class Rod:
    """A straight, homogeneous, isotropic rod of circular section.

    Parameters
    ----------
    length : float
        Undeformed length L [m].
    radius : float
        Section radius r [m].
    young_modulus : float
        Young's modulus E [Pa].
    shear_modulus : float
        Shear modulus G [Pa].
    density : float
        Volumetric mass density rho [kg/m^3].
    natural_curvature : tuple of 2 floats
        Curvature of the unloaded rod about its material axes d2 and d3 at the clamp [1/m];
        (0, 0), the default, is a straight rod. A rod with a natural curvature is, unloaded,
        the circular arc of that curvature in the plane of d1 and the curvature's normal
        (ground truth of the model-mismatch study; the curvature methods model straight
        rods and refuse it).

    Raises
    ------
    ValueError
        If a value is not a finite positive number; the message names the field.
    """

    length: float
    radius: float
    young_modulus: float
    shear_modulus: float
    density: float
    natural_curvature: tuple[float, float] = (0.0, 0.0)

    def __post_init__(self) -> None:
        _check_natural_curvature(self)
        for f in fields(self):
            if f.name not in _ROD_KEYS:
                continue
            value = getattr(self, f.name)
            if isinstance(value, bool) or not isinstance(value, int | float):
                raise ValueError(f"Rod.{f.name}: expected a number, got {value!r}")
            if not math.isfinite(value) or value <= 0:
                raise ValueError(f"Rod.{f.name}: expected a finite value > 0, got {value!r}")
            object.__setattr__(self, f.name, float(value))

    @property
    def area(self) -> float:
        """Section area A = pi r^2 [m^2]."""
        return math.pi * self.radius**2

    @property
    def second_moment(self) -> float:
        """Second moment of area about a diameter I = pi r^4 / 4 [m^4]."""
        return math.pi * self.radius**4 / 4

    @property
    def polar_moment(self) -> float:
        """Polar moment (torsion constant of a circle) J = pi r^4 / 2 [m^4]."""
        return math.pi * self.radius**4 / 2

    @property
    def bending_stiffness(self) -> float:
        """EI [N m^2]."""
        return self.young_modulus * self.second_moment

    @property
    def torsional_stiffness(self) -> float:
        """GJ [N m^2]."""
        return self.shear_modulus * self.polar_moment

    @property
    def axial_stiffness(self) -> float:
        """EA [N]."""
        return self.young_modulus * self.area

    @property
    def shear_stiffness(self) -> float:
        """GA [N] (no shear correction factor)."""
        return self.shear_modulus * self.area

    @property
    def mass_per_length(self) -> float:
        """Rho A [kg/m]."""
        return self.density * self.area

    @property
    def weight_per_length(self) -> float:
        """Rho A g0 [N/m] under standard gravity g0 = 9.80665 m/s^2."""
        return self.mass_per_length * STANDARD_GRAVITY

    def as_dict(self) -> dict:
        """The defining values, keyed as in a rod file (a zero natural curvature left out)."""
        values = asdict(self)
        if not any(self.natural_curvature):
            del values["natural_curvature"]
        else:
            values["natural_curvature"] = list(self.natural_curvature)
        return values


def _check_natural_curvature(rod: Rod) -> None:
    """Validate `Rod.natural_curvature` and store it as a tuple of 2 floats."""
    value = rod.natural_curvature
    ok = isinstance(value, list | tuple) and len(value) == 2 and all(
        not isinstance(v, bool) and isinstance(v, int | float) and math.isfinite(v)
        for v in value)
    if not ok:
        raise ValueError(f"Rod.natural_curvature: expected 2 finite numbers [1/m] (about d2 "
                         f"and d3), got {value!r}")
    object.__setattr__(rod, "natural_curvature", (float(value[0]), float(value[1])))


def rod_from_dict(values: dict, source: str = "rod") -> Rod:
    """Build a `Rod` from a mapping with exactly the keys of a rod file.

    Raises
    ------
    ValueError
        On a missing or unknown key (named in the message) or a bad value.
    """
    unknown = sorted(set(values) - set(_ROD_KEYS) - set(_OPTIONAL_KEYS))
    missing = [k for k in _ROD_KEYS if k not in values]
    if unknown:
        raise ValueError(f"{source}: unknown key(s) {unknown}; expected exactly "
                         f"{list(_ROD_KEYS)} (optionally {list(_OPTIONAL_KEYS)})")
    if missing:
        raise ValueError(f"{source}: missing key(s) {missing}; expected exactly {list(_ROD_KEYS)}")
    try:
        return Rod(**{k: values[k] for k in (*_ROD_KEYS, *_OPTIONAL_KEYS) if k in values})
    except ValueError as exc:
        raise ValueError(f"{source}: {exc}") from None


def load_rod(path: str | Path) -> Rod:
    """Read a rod file.

    A rod file is TOML with exactly the keys `length`, `radius`, `young_modulus`,
    `shear_modulus` and `density`, in SI units, and optionally `natural_curvature`
    (two numbers [1/m]).
    """
    path = Path(path)
    try:
        text = path.read_text()
    except OSError as exc:
        raise ValueError(f"{path}: cannot read rod file ({exc.strerror})") from None
    try:
        values = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ValueError(f"{path}: not valid TOML ({exc})") from None
    return rod_from_dict(values, source=str(path))


def rod_to_toml(rod: Rod) -> str:
    """The text of a rod file for `rod`."""
    return "".join(f"{k} = {v!r}\n" for k, v in rod.as_dict().items())
