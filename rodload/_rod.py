"""The rod: geometry and material of a straight, isotropic rod of circular or tubular section.

A rod is checked for what the model assumes and for values a material can have
(docs/conventions.md, "Plausibility"): slender (`MAX_RADIUS_RATIO`), E, G and density in
`PHYSICAL_RANGES`, a Poisson's ratio E / 2G - 1 in [-1, 0.5] (E and G in the same unit).
"""

from __future__ import annotations

import math
import numbers
import tomllib
from dataclasses import dataclass, fields
from pathlib import Path

from rodload._inputs import read_text

STANDARD_GRAVITY = 9.80665  # [m/s^2], only for `weight_per_length`

_ROD_KEYS = ("length", "radius", "young_modulus", "shear_modulus", "density")
REL_STD_KEYS = ("young_modulus_rel_std", "shear_modulus_rel_std", "radius_rel_std")
_OPTIONAL_KEYS = ("inner_radius", "natural_curvature", *REL_STD_KEYS)  # may be left out
MAX_REL_STD = 0.5
"""Largest relative standard deviation of E, G or the radius a rod may state; above it the
value is almost surely in percent (5 for 5 %), and the linear propagation would not hold."""

MAX_RADIUS_RATIO = 0.05
"""Largest radius over length of a rod the model (inextensible, unshearable: Kirchhoff) holds
for. At r / L = 0.05 the shear deflection of a cantilever is 3 EI / (kappa G A L^2) =
3 E r^2 / (4 kappa G L^2), about 0.5 % of the bending deflection for E / G = 2.6 (Timoshenko);
the paper's rods have r / L = 0.002."""

PHYSICAL_RANGES = {
    "young_modulus": (1e4, 1.2e12, "Pa"),  # soft silicone (~10 kPa) to diamond (~1.1 TPa)
    "shear_modulus": (3e3, 6e11, "Pa"),  # E / 3 of the softest to E / 2 of the stiffest
    "density": (10.0, 25000.0, "kg/m^3"),  # foams to osmium (22,600 kg/m^3)
}
"""Closed ranges [low, high] of the material values a rod may have; outside them a value is
almost surely in another unit (GPa for Pa, g/cm^3 for kg/m^3)."""

_UNIT_HINTS = {  # (factor to SI, name) of the units a value outside its range is likely in
    "young_modulus": ((1e9, "GPa"), (1e6, "MPa")),
    "shear_modulus": ((1e9, "GPa"), (1e6, "MPa")),
    "density": ((1e3, "g/cm^3"),),
}


@dataclass(frozen=True)
class Rod:
    """A straight, homogeneous, isotropic rod of circular (or tubular) section.

    Parameters
    ----------
    length : float
        Undeformed length L [m].
    radius : float
        Section radius r [m] (the outer radius of a tube), at most `MAX_RADIUS_RATIO` L.
    young_modulus : float
        Young's modulus E [Pa].
    shear_modulus : float
        Shear modulus G [Pa].
    density : float
        Volumetric mass density rho [kg/m^3].
    inner_radius : float
        Inner radius r_i of a tube [m], 0 <= r_i < r; 0 (the default) for a solid rod.
    natural_curvature : tuple of 2 floats
        Curvature of the unloaded rod about its material axes d2 and d3 at the clamp [1/m];
        (0, 0), the default, is a straight rod. A rod with a natural curvature is, unloaded,
        the circular arc of that curvature in the plane of d1 and the curvature's normal
        (ground truth of the model-mismatch study; the curvature methods model straight
        rods and refuse it).
    young_modulus_rel_std, shear_modulus_rel_std, radius_rel_std : float
        Relative standard deviation of E, G and the radius (0.05: 5 %), in [0, `MAX_REL_STD`];
        0, the default, takes the value as exact. Every estimate's covariance carries them
        (`TipWrench.rod_covariance`).

    Values may be any real numbers (Python or numpy scalars); they are stored as float.

    Raises
    ------
    ValueError
        If a value is not a finite number, is not positive (`inner_radius`: negative or not
        below `radius`), the rod is not slender (`MAX_RADIUS_RATIO`) or a material value is
        outside `PHYSICAL_RANGES`; the message names the field, what was expected and what
        came.
    """

    length: float
    radius: float
    young_modulus: float
    shear_modulus: float
    density: float
    inner_radius: float = 0.0
    natural_curvature: tuple[float, float] = (0.0, 0.0)
    young_modulus_rel_std: float = 0.0
    shear_modulus_rel_std: float = 0.0
    radius_rel_std: float = 0.0

    def __post_init__(self) -> None:
        _check_natural_curvature(self)
        for f in fields(self):
            if f.name == "natural_curvature":  # a pair, checked above
                continue
            value = getattr(self, f.name)
            if (isinstance(value, bool) or not isinstance(value, numbers.Real)
                    or type(value).__name__ == "bool_"):
                raise ValueError(f"Rod.{f.name}: expected a number, got {value!r}")
            value = float(value)
            if f.name in REL_STD_KEYS:
                if not (math.isfinite(value) and 0 <= value <= MAX_REL_STD):
                    hint = (f" (in percent? {value:g} % is {value / 100:g})"
                            if math.isfinite(value) and MAX_REL_STD < value <= 100 else "")
                    raise ValueError(f"Rod.{f.name}: expected a relative standard deviation in "
                                     f"[0, {MAX_REL_STD:g}] (0.05 for 5 %), got {value!r}{hint}")
            elif f.name == "inner_radius":
                if not math.isfinite(value) or value < 0:
                    raise ValueError(f"Rod.inner_radius: expected a finite value >= 0 [m], "
                                     f"got {value!r}")
            elif not math.isfinite(value) or value <= 0:
                raise ValueError(f"Rod.{f.name}: expected a finite value > 0, got {value!r}")
            object.__setattr__(self, f.name, value)
        if self.inner_radius >= self.radius:
            raise ValueError(f"Rod.inner_radius: expected a value below the radius "
                             f"{self.radius!r} m, got {self.inner_radius!r}")
        if self.radius > MAX_RADIUS_RATIO * self.length:
            raise ValueError(
                f"Rod.radius: expected a slender rod, radius at most {MAX_RADIUS_RATIO} of the "
                f"length ({MAX_RADIUS_RATIO * self.length:.4g} m for a length of "
                f"{self.length:.4g} m), got {self.radius!r} m (radius / length "
                f"{self.radius / self.length:.3g}); are radius and length in metres?")
        for name, (low, high, unit) in PHYSICAL_RANGES.items():
            value = getattr(self, name)
            if not low <= value <= high:
                hint = next((f"; is it in {u} ({value:g} {u} = {value * k:g} {unit})?"
                             for k, u in _UNIT_HINTS[name] if low <= value * k <= high), "")
                raise ValueError(f"Rod.{name}: expected a value in [{low:.3g}, {high:.3g}] "
                                 f"{unit}, got {value!r}{hint}")
        poisson = self.young_modulus / (2 * self.shear_modulus) - 1
        if not -1 <= poisson <= 0.5:
            raise ValueError(
                f"Rod.shear_modulus: expected E / 3 <= G (a Poisson's ratio E / 2G - 1 in "
                f"[-1, 0.5], E and G in the same unit), got G = {self.shear_modulus!r} Pa for "
                f"E = {self.young_modulus!r} Pa (Poisson's ratio {poisson:.3g})")

    @property
    def area(self) -> float:
        """Section area A = pi (r^2 - r_i^2) [m^2]."""
        return math.pi * (self.radius**2 - self.inner_radius**2)

    @property
    def second_moment(self) -> float:
        """Second moment of area about a diameter I = pi (r^4 - r_i^4) / 4 [m^4]."""
        return math.pi * (self.radius**4 - self.inner_radius**4) / 4

    @property
    def polar_moment(self) -> float:
        """Polar moment (torsion constant of a circle or tube) J = 2 I [m^4]."""
        return math.pi * (self.radius**4 - self.inner_radius**4) / 2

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
        """The defining values, keyed as in a rod file (no zero inner radius or curvature)."""
        out = {f.name: getattr(self, f.name) for f in fields(self)}
        for name in ("inner_radius", *REL_STD_KEYS):
            if out[name] == 0:
                del out[name]
        if not any(self.natural_curvature):
            del out["natural_curvature"]
        else:
            out["natural_curvature"] = list(self.natural_curvature)
        return out


def _check_natural_curvature(rod: Rod) -> None:
    """Validate `Rod.natural_curvature` and store it as a tuple of 2 floats."""
    value = rod.natural_curvature
    ok = isinstance(value, list | tuple) and len(value) == 2 and all(
        not isinstance(v, bool) and type(v).__name__ != "bool_" and isinstance(v, numbers.Real)
        and math.isfinite(v)
        for v in value)
    if not ok:
        raise ValueError(f"Rod.natural_curvature: expected 2 finite numbers [1/m] (about d2 "
                         f"and d3), got {value!r}")
    object.__setattr__(rod, "natural_curvature", (float(value[0]), float(value[1])))


def rod_from_dict(values: dict, source: str = "rod") -> Rod:
    """Build a `Rod` from a mapping with the keys of a rod file.

    Raises
    ------
    ValueError
        On a missing or unknown key (named in the message) or a bad value.
    """
    allowed = (*_ROD_KEYS, *_OPTIONAL_KEYS)
    unknown = sorted(set(values) - set(allowed))
    missing = [k for k in _ROD_KEYS if k not in values]
    expected = f"expected {list(_ROD_KEYS)} and optionally {list(_OPTIONAL_KEYS)}"
    if unknown:
        raise ValueError(f"{source}: unknown key(s) {unknown}; {expected}")
    if missing:
        raise ValueError(f"{source}: missing key(s) {missing}; {expected}")
    try:
        return Rod(**{k: values[k] for k in allowed if k in values})
    except ValueError as exc:
        raise ValueError(f"{source}: {exc}") from None


def load_rod(path: str | Path) -> Rod:
    """Read a rod file.

    A rod file is UTF-8 TOML with the keys `length`, `radius`, `young_modulus`,
    `shear_modulus` and `density`, and optionally `inner_radius` (a tube),
    `natural_curvature` (two numbers [1/m]) and the relative standard deviations
    `young_modulus_rel_std`, `shear_modulus_rel_std`, `radius_rel_std` (0.05 for 5 %), in SI
    units.
    """
    text = read_text(path, "a rod file (TOML)", "a rod file (TOML text)", "rod file")
    try:
        values = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ValueError(f"{path}: not valid TOML ({exc})") from None
    return rod_from_dict(values, source=str(path))


def rod_to_toml(rod: Rod) -> str:
    """The text of a rod file for `rod`."""
    return "".join(f"{k} = {v!r}\n" for k, v in rod.as_dict().items())
