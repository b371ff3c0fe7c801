"""The rod: geometry and material of a straight, isotropic rod of circular or tubular section.

A rod is uniform or made of sections in order from the clamp (`RodSection`), each with its
own radius (optionally tapered linearly within it), material and natural curvature. A rod is
checked for what the model assumes and for values a material can have (docs/conventions.md,
"Plausibility"), section by section: slender against the rod's whole length
(`MAX_RADIUS_RATIO`), E, G and density in `PHYSICAL_RANGES`, a Poisson's ratio E / 2G - 1 in
[-1, 0.5] (E and G in the same unit).

The stiffness and weight along the rod are functions of the arc length s from the clamp
(`Rod.bending_stiffness_at`, `torsional_stiffness_at`, `mass_per_length_at`, `radius_at`, ...),
defined on every rod. The scalar properties (`Rod.bending_stiffness`, `radius`, ...) are the
uniform rod's and raise `NonUniformRodError` on a rod of several sections or a taper.
"""

from __future__ import annotations

import math
import numbers
import tomllib
from dataclasses import dataclass, fields
from pathlib import Path

import numpy as np
import numpy.typing as npt

from rodload._inputs import read_text

STANDARD_GRAVITY = 9.80665  # [m/s^2], only for `weight_per_length`

_ROD_KEYS = ("length", "radius", "young_modulus", "shear_modulus", "density")
REL_STD_KEYS = ("young_modulus_rel_std", "shear_modulus_rel_std", "radius_rel_std")
_OPTIONAL_KEYS = ("inner_radius", "natural_curvature", *REL_STD_KEYS)  # may be left out
_SECTION_KEYS = _ROD_KEYS
_SECTION_OPTIONAL_KEYS = ("inner_radius", "natural_curvature", "end_radius")
MAX_REL_STD = 0.5
"""Largest relative standard deviation of E, G or the radius a rod may state; above it the
value is almost surely in percent (5 for 5 %), and the linear propagation would not hold."""

MAX_RADIUS_RATIO = 0.05
"""Largest radius over length of a rod the model (inextensible, unshearable: Kirchhoff) holds
for. At r / L = 0.05 the shear deflection of a cantilever is 3 EI / (kappa G A L^2) =
3 E r^2 / (4 kappa G L^2), about 0.5 % of the bending deflection for E / G = 2.6 (Timoshenko);
the paper's rods have r / L = 0.002. A section is held to it against the rod's whole length."""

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

# Gauss-Legendre nodes and weights on [0, 1], exact for the section integrals of r^4 (a
# quartic in s for a linear taper)
_GL_X, _GL_W = np.polynomial.legendre.leggauss(3)
_GL_X, _GL_W = (_GL_X + 1) / 2, _GL_W / 2


class NonUniformRodError(ValueError):
    """A scalar property (one EI, one radius, ...) asked of a rod whose values vary along it."""


@dataclass(frozen=True)
class RodSection:
    """One section of a rod, with constant material and a radius linear in s within it.

    Parameters
    ----------
    length : float
        Undeformed length of the section [m].
    radius : float
        Outer radius at the section's proximal end (towards the clamp) [m].
    young_modulus, shear_modulus : float
        E and G [Pa].
    density : float
        [kg/m^3].
    inner_radius : float
        Inner radius of a tube [m], constant along the section; 0 for a solid section.
    natural_curvature : tuple of 2 floats
        Curvature of the unloaded section about d2 and d3 [1/m] (Exudyn ground truth only).
    end_radius : float or None
        Outer radius at the section's distal end [m] (a linear taper); None: `radius`.

    Built and checked by `Rod` (a section alone is not validated).
    """

    length: float
    radius: float
    young_modulus: float
    shear_modulus: float
    density: float
    inner_radius: float = 0.0
    natural_curvature: tuple[float, float] = (0.0, 0.0)
    end_radius: float | None = None

    @property
    def tapered(self) -> bool:
        """Whether the radius changes along the section."""
        return self.end_radius is not None and self.end_radius != self.radius

    @property
    def distal_radius(self) -> float:
        """The outer radius at the distal end [m]."""
        return self.radius if self.end_radius is None else self.end_radius

    def as_dict(self) -> dict:
        """The defining values, keyed as in a rod file's ``[[section]]`` table."""
        out = {f.name: getattr(self, f.name) for f in fields(self)}
        if out["inner_radius"] == 0:
            del out["inner_radius"]
        if not any(self.natural_curvature):
            del out["natural_curvature"]
        else:
            out["natural_curvature"] = list(self.natural_curvature)
        if not self.tapered:
            del out["end_radius"]
        return out


def _number(value, where: str) -> float:
    if (isinstance(value, bool) or not isinstance(value, numbers.Real)
            or type(value).__name__ == "bool_"):
        raise ValueError(f"{where}: expected a number, got {value!r}")
    return float(value)


def _positive(value, where: str) -> float:
    value = _number(value, where)
    if not math.isfinite(value) or value <= 0:
        raise ValueError(f"{where}: expected a finite value > 0, got {value!r}")
    return value


def _checked_section(sec: RodSection, prefix: str, total_length: float | None) -> RodSection:
    """`sec` with its values as floats, checked; `prefix` names it in messages ("Rod.")."""
    values = {}
    for name in _ROD_KEYS:
        values[name] = _positive(getattr(sec, name), f"{prefix}{name}")
    ri = _number(sec.inner_radius, f"{prefix}inner_radius")
    if not math.isfinite(ri) or ri < 0:
        raise ValueError(f"{prefix}inner_radius: expected a finite value >= 0 [m], got {ri!r}")
    end = None if sec.end_radius is None else _positive(sec.end_radius, f"{prefix}end_radius")
    curvature = sec.natural_curvature
    ok = isinstance(curvature, list | tuple) and len(curvature) == 2 and all(
        not isinstance(v, bool) and type(v).__name__ != "bool_" and isinstance(v, numbers.Real)
        and math.isfinite(v) for v in curvature)
    if not ok:
        raise ValueError(f"{prefix}natural_curvature: expected 2 finite numbers [1/m] (about d2 "
                         f"and d3), got {curvature!r}")
    r = values["radius"]
    r_min = r if end is None else min(r, end)
    r_max = r if end is None else max(r, end)
    if ri >= r_min:
        name = "radius" if end is None or r <= end else "end_radius"
        raise ValueError(f"{prefix}inner_radius: expected a value below the {name} "
                         f"{r_min!r} m, got {ri!r}")
    length = values["length"] if total_length is None else total_length
    if r_max > MAX_RADIUS_RATIO * length:
        name = "radius" if end is None or r >= end else "end_radius"
        whole = "" if total_length is None else " of the whole rod"
        raise ValueError(
            f"{prefix}{name}: expected a slender rod, radius at most {MAX_RADIUS_RATIO} of the "
            f"length{whole} ({MAX_RADIUS_RATIO * length:.4g} m for a length of "
            f"{length:.4g} m), got {r_max!r} m (radius / length "
            f"{r_max / length:.3g}); are radius and length in metres?")
    for name, (low, high, unit) in PHYSICAL_RANGES.items():
        value = values[name]
        if not low <= value <= high:
            hint = next((f"; is it in {u} ({value:g} {u} = {value * k:g} {unit})?"
                         for k, u in _UNIT_HINTS[name] if low <= value * k <= high), "")
            raise ValueError(f"{prefix}{name}: expected a value in [{low:.3g}, {high:.3g}] "
                             f"{unit}, got {value!r}{hint}")
    poisson = values["young_modulus"] / (2 * values["shear_modulus"]) - 1
    if not -1 <= poisson <= 0.5:
        raise ValueError(
            f"{prefix}shear_modulus: expected E / 3 <= G (a Poisson's ratio E / 2G - 1 in "
            f"[-1, 0.5], E and G in the same unit), got G = {values['shear_modulus']!r} Pa for "
            f"E = {values['young_modulus']!r} Pa (Poisson's ratio {poisson:.3g})")
    return RodSection(**values, inner_radius=ri,
                      natural_curvature=(float(curvature[0]), float(curvature[1])),
                      end_radius=None if end is None or end == r else end)


_UNIFORM_ONLY = ("radius", "young_modulus", "shear_modulus", "density", "inner_radius",
                 "natural_curvature")


@dataclass(frozen=True, init=False)
class Rod:
    """A straight (when unloaded) isotropic rod of circular or tubular section.

    Uniform, ``Rod(length, radius, young_modulus, shear_modulus, density, ...)``, or made of
    sections from the clamp, ``Rod(sections=[RodSection(...), ...])``.

    Parameters
    ----------
    length : float
        Undeformed length L [m]; for a rod of sections the sum of their lengths (may be left
        out).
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
        (`TipWrench.rod_covariance`); on a rod of sections they scale every section together.
    sections : sequence of RodSection, optional
        The sections in order from the clamp, instead of the uniform values; each is checked
        as a uniform rod is (slender against the whole length), the message naming it. A
        single untapered section is a uniform rod.

    Values may be any real numbers (Python or numpy scalars); they are stored as float.

    Raises
    ------
    ValueError
        If a value is not a finite number, is not positive (`inner_radius`: negative or not
        below `radius`), the rod is not slender (`MAX_RADIUS_RATIO`) or a material value is
        outside `PHYSICAL_RANGES`; the message names the field (and the section), what was
        expected and what came.
    """

    length: float
    sections: tuple
    young_modulus_rel_std: float
    shear_modulus_rel_std: float
    radius_rel_std: float

    def __init__(self, length=None, radius=None, young_modulus=None, shear_modulus=None,
                 density=None, inner_radius=None, natural_curvature=None,
                 young_modulus_rel_std=0.0, shear_modulus_rel_std=0.0, radius_rel_std=0.0, *,
                 sections=None) -> None:
        uniform = dict(radius=radius, young_modulus=young_modulus,
                       shear_modulus=shear_modulus, density=density,
                       inner_radius=inner_radius, natural_curvature=natural_curvature)
        given = {k: v for k, v in uniform.items() if v is not None}
        if sections is not None:
            sections = tuple(sections)
            if not sections or not all(isinstance(s, RodSection) for s in sections):
                raise ValueError(f"Rod.sections: expected a non-empty sequence of "
                                 f"rodload.RodSection, got {sections!r}")
            if len(sections) == 1 and not sections[0].tapered:
                # one section is a uniform rod: its values overridden by those given
                # (dataclasses.replace(rod, young_modulus=...))
                base = sections[0].as_dict()
                section_length = base.pop("length")
                length = section_length if length is None else length
                given = {**base, **given}
                sections = None
            elif given:
                raise ValueError(f"Rod: a rod of sections takes its values per section, got "
                                 f"{sorted(given)} as well")
        if sections is None:
            length = _positive(length, "Rod.length")
            for name in _ROD_KEYS[1:]:
                if name not in given:
                    raise ValueError(f"Rod.{name}: expected a number, got None")
            values = {"inner_radius": 0.0, "natural_curvature": (0.0, 0.0), **given}
            sections = (_checked_section(RodSection(length=length, **values), "Rod.", None),)
        else:
            total = math.fsum(_positive(s.length, f"Rod section {i + 1} of {len(sections)} "
                                                  f"(from the clamp): length")
                              for i, s in enumerate(sections))
            if length is not None:
                length = _positive(length, "Rod.length")
                if abs(length - total) > 1e-9 * total:
                    raise ValueError(f"Rod.length: expected the sum of the sections' lengths "
                                     f"{total!r} m, got {length!r}")
            length = total
            sections = tuple(
                _checked_section(s, f"Rod section {i + 1} of {len(sections)} (from the "
                                    f"clamp): ", total)
                for i, s in enumerate(sections))
        object.__setattr__(self, "length", float(length))
        object.__setattr__(self, "sections", sections)
        for name, value in zip(REL_STD_KEYS, (young_modulus_rel_std, shear_modulus_rel_std,
                                               radius_rel_std), strict=True):
            value = _number(value, f"Rod.{name}")
            if not (math.isfinite(value) and 0 <= value <= MAX_REL_STD):
                hint = (f" (in percent? {value:g} % is {value / 100:g})"
                        if math.isfinite(value) and MAX_REL_STD < value <= 100 else "")
                raise ValueError(f"Rod.{name}: expected a relative standard deviation in "
                                 f"[0, {MAX_REL_STD:g}] (0.05 for 5 %), got {value!r}{hint}")
            object.__setattr__(self, name, value)

    # -- the rod along s -------------------------------------------------------------------

    @property
    def uniform(self) -> bool:
        """Whether the rod is one untapered section (its scalar properties are defined)."""
        return len(self.sections) == 1 and not self.sections[0].tapered

    @property
    def section_bounds(self) -> np.ndarray:
        """Arc lengths of the sections' ends from the clamp, shape (n_sections + 1,) [m]."""
        out = np.concatenate([[0.0], np.cumsum([s.length for s in self.sections])])
        out[-1] = self.length
        return out

    def section_index(self, s: npt.ArrayLike) -> np.ndarray:
        """Index of the section holding each arc length s [m] (a boundary: the distal one)."""
        s = np.asarray(s, dtype=float)
        return np.searchsorted(self.section_bounds[1:-1], s, side="right")

    def _table(self, name: str) -> np.ndarray:
        return np.array([getattr(sec, name) for sec in self.sections], dtype=float)

    def _radii(self, s: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(section index, outer radius, inner radius) at s."""
        i = self.section_index(s)
        start = self.section_bounds[:-1][i]
        r0 = self._table("radius")
        r1 = np.array([sec.distal_radius for sec in self.sections])
        lengths = self._table("length")
        r = r0[i] + (r1[i] - r0[i]) * (s - start) / lengths[i]
        return i, r, self._table("inner_radius")[i]

    def radius_at(self, s: npt.ArrayLike) -> np.ndarray:
        """Outer radius r(s) [m] at arc lengths s [m] (any shape)."""
        return self._radii(np.asarray(s, dtype=float))[1]

    def _at(self, s, modulus: str | None, kind: str) -> np.ndarray:
        i, r, ri = self._radii(np.asarray(s, dtype=float))
        if kind == "area":
            geo = math.pi * (r**2 - ri**2)
        else:
            geo = math.pi * (r**4 - ri**4) / (4 if kind == "second" else 2)
        return geo if modulus is None else self._table(modulus)[i] * geo

    def bending_stiffness_at(self, s: npt.ArrayLike) -> np.ndarray:
        """EI(s) [N m^2] at arc lengths s [m] (any shape; a boundary takes the distal section)."""
        return self._at(s, "young_modulus", "second")

    def torsional_stiffness_at(self, s: npt.ArrayLike) -> np.ndarray:
        """GJ(s) [N m^2] at arc lengths s [m]."""
        return self._at(s, "shear_modulus", "polar")

    def axial_stiffness_at(self, s: npt.ArrayLike) -> np.ndarray:
        """EA(s) [N] at arc lengths s [m]."""
        return self._at(s, "young_modulus", "area")

    def shear_stiffness_at(self, s: npt.ArrayLike) -> np.ndarray:
        """GA(s) [N] at arc lengths s [m] (no shear correction factor)."""
        return self._at(s, "shear_modulus", "area")

    def mass_per_length_at(self, s: npt.ArrayLike) -> np.ndarray:
        """Rho A(s) [kg/m] at arc lengths s [m]."""
        return self._at(s, "density", "area")

    def second_moment_at(self, s: npt.ArrayLike) -> np.ndarray:
        """I(s) = pi (r^4 - r_i^4) / 4 [m^4] at arc lengths s [m]."""
        return self._at(s, None, "second")

    def polar_moment_at(self, s: npt.ArrayLike) -> np.ndarray:
        """J(s) = 2 I(s) [m^4] at arc lengths s [m]."""
        return self._at(s, None, "polar")

    def density_at(self, s: npt.ArrayLike) -> np.ndarray:
        """Rho(s) [kg/m^3] at arc lengths s [m]."""
        return self._table("density")[self.section_index(s)]

    def mass_from_clamp(self, s: npt.ArrayLike) -> np.ndarray:
        """The mass of [0, s], integral of rho A from the clamp [kg], at arc lengths s [m]."""
        s = np.asarray(s, dtype=float)
        bounds = self.section_bounds
        i = self.section_index(s)
        r0, ri = self._table("radius"), self._table("inner_radius")
        a = (np.array([sec.distal_radius for sec in self.sections]) - r0) / self._table("length")
        rho = self._table("density")

        def partial(k, x):  # mass of the first x [m] of section k: r = r0 + a u
            return rho[k] * math.pi * (r0[k]**2 * x + r0[k] * a[k] * x**2 + a[k]**2 * x**3 / 3
                                       - ri[k]**2 * x)

        whole = np.concatenate([[0.0], np.cumsum(partial(np.arange(len(self.sections)),
                                                         np.diff(bounds)))])
        return whole[i] + partial(i, s - bounds[i])

    @property
    def mass(self) -> float:
        """The rod's whole mass [kg]."""
        return float(self.mass_from_clamp(self.length))

    @property
    def mean_bending_stiffness(self) -> float:
        """The length-weighted mean of EI(s) [N m^2]: EI of a uniform rod.

        The stiffness that sets the scales of a rod of sections: the estimates' unreliable
        flag (`TipWrench.flags`), the forward model's dimensionless units.
        """
        if self.uniform:
            return self.bending_stiffness
        total = 0.0
        for a, b in zip(self.section_bounds[:-1], self.section_bounds[1:], strict=True):
            x = a + (b - a) * _GL_X
            x = np.clip(x, a, np.nextafter(b, a))  # stay in this section
            total += (b - a) * float(_GL_W @ self.bending_stiffness_at(x))
        return total / self.length

    def uniform_equivalent(self) -> Rod:
        """The uniform rod a user who ignores the sections would take.

        The same length and mass, EI = `mean_bending_stiffness` and the length-weighted mean
        GJ, the length-weighted mean radius.
        """
        if self.uniform:
            return self
        x = np.linspace(0.0, self.length, 20001)
        gj = float(np.trapezoid(self.torsional_stiffness_at(x), x)) / self.length
        ei = self.mean_bending_stiffness
        r = float(np.trapezoid(self.radius_at(x), x)) / self.length
        rho = self.mass / (self.length * math.pi * r**2)
        e = ei / (math.pi * r**4 / 4)
        g = gj / (math.pi * r**4 / 2)
        return Rod(self.length, r, e, g, rho, young_modulus_rel_std=self.young_modulus_rel_std,
                   shear_modulus_rel_std=self.shear_modulus_rel_std,
                   radius_rel_std=self.radius_rel_std)

    @property
    def naturally_curved(self) -> bool:
        """Whether any section has a natural curvature."""
        return any(any(sec.natural_curvature) for sec in self.sections)

    def scaled(self, name: str, factor: float) -> Rod:
        """The rod with every section's value `name` times `factor`, not re-validated.

        `name` is "young_modulus", "shear_modulus" or "radius" (both ends of a taper).
        """
        out = object.__new__(Rod)
        for f in fields(self):
            object.__setattr__(out, f.name, getattr(self, f.name))
        secs = []
        for sec in self.sections:
            change = {name: getattr(sec, name) * factor}
            if name == "radius" and sec.end_radius is not None:
                change["end_radius"] = sec.end_radius * factor
            secs.append(RodSection(**{**{f.name: getattr(sec, f.name) for f in fields(sec)},
                                      **change}))
        object.__setattr__(out, "sections", tuple(secs))
        return out

    # -- the uniform rod's scalar values ---------------------------------------------------

    def _one(self, name: str) -> RodSection:
        if not self.uniform:
            what = (f"{len(self.sections)} sections" if len(self.sections) > 1
                    else "a tapered section")
            raise NonUniformRodError(
                f"Rod.{name}: defined for a uniform rod, this one has {what}; use the "
                f"functions of the arc length (Rod.bending_stiffness_at(s), "
                f"torsional_stiffness_at, mass_per_length_at, radius_at, ...) or "
                f"Rod.mean_bending_stiffness")
        return self.sections[0]

    @property
    def radius(self) -> float:
        """Section radius r [m] (uniform rods only)."""
        return self._one("radius").radius

    @property
    def young_modulus(self) -> float:
        """E [Pa] (uniform rods only)."""
        return self._one("young_modulus").young_modulus

    @property
    def shear_modulus(self) -> float:
        """G [Pa] (uniform rods only)."""
        return self._one("shear_modulus").shear_modulus

    @property
    def density(self) -> float:
        """Rho [kg/m^3] (uniform rods only)."""
        return self._one("density").density

    @property
    def inner_radius(self) -> float:
        """Inner radius r_i [m] (uniform rods only)."""
        return self._one("inner_radius").inner_radius

    @property
    def natural_curvature(self) -> tuple[float, float]:
        """Natural curvature about d2, d3 [1/m] (uniform rods only; `naturally_curved`)."""
        return self._one("natural_curvature").natural_curvature

    @property
    def area(self) -> float:
        """Section area A = pi (r^2 - r_i^2) [m^2]."""
        sec = self._one("area")
        return math.pi * (sec.radius**2 - sec.inner_radius**2)

    @property
    def second_moment(self) -> float:
        """Second moment of area about a diameter I = pi (r^4 - r_i^4) / 4 [m^4]."""
        sec = self._one("second_moment")
        return math.pi * (sec.radius**4 - sec.inner_radius**4) / 4

    @property
    def polar_moment(self) -> float:
        """Polar moment (torsion constant of a circle or tube) J = 2 I [m^4]."""
        sec = self._one("polar_moment")
        return math.pi * (sec.radius**4 - sec.inner_radius**4) / 2

    @property
    def bending_stiffness(self) -> float:
        """EI [N m^2]."""
        return self._one("bending_stiffness").young_modulus * self.second_moment

    @property
    def torsional_stiffness(self) -> float:
        """GJ [N m^2]."""
        return self._one("torsional_stiffness").shear_modulus * self.polar_moment

    @property
    def axial_stiffness(self) -> float:
        """EA [N]."""
        return self._one("axial_stiffness").young_modulus * self.area

    @property
    def shear_stiffness(self) -> float:
        """GA [N] (no shear correction factor)."""
        return self._one("shear_stiffness").shear_modulus * self.area

    @property
    def mass_per_length(self) -> float:
        """Rho A [kg/m]."""
        return self._one("mass_per_length").density * self.area

    @property
    def weight_per_length(self) -> float:
        """Rho A g0 [N/m] under standard gravity g0 = 9.80665 m/s^2."""
        self._one("weight_per_length")
        return self.mass_per_length * STANDARD_GRAVITY

    def as_dict(self) -> dict:
        """The defining values, keyed as in a rod file (no zero inner radius or curvature).

        A rod of sections: ``{"length": L, "section": [table, ...], ...}`` with the relative
        standard deviations beside.
        """
        if self.uniform:
            out = {"length": self.length, **self.sections[0].as_dict()}
            out.pop("end_radius", None)
            out = {k: out[k] for k in (*_ROD_KEYS, *_OPTIONAL_KEYS) if k in out}
        else:
            out = {"length": self.length, "section": [sec.as_dict() for sec in self.sections]}
        for name in REL_STD_KEYS:
            if getattr(self, name) != 0:
                out[name] = getattr(self, name)
        return out


def rod_from_dict(values: dict, source: str = "rod") -> Rod:
    """Build a `Rod` from a mapping with the keys of a rod file.

    Either the uniform keys or ``section``, a list of tables with the keys of `RodSection`,
    in order from the clamp (and optionally the relative standard deviations and the length,
    the sum of the sections', beside).

    Raises
    ------
    ValueError
        On a missing or unknown key (named in the message, with the section) or a bad value.
    """
    if "section" in values:
        allowed = ("section", "length", *REL_STD_KEYS)
        unknown = sorted(set(values) - set(allowed))
        if unknown:
            raise ValueError(f"{source}: unknown key(s) {unknown} beside [[section]] tables; "
                             f"expected the sections and optionally {list(allowed[1:])}")
        tables = values["section"]
        if not isinstance(tables, list) or not tables or not all(
                isinstance(t, dict) for t in tables):
            raise ValueError(f"{source}: section: expected one or more [[section]] tables, "
                             f"got {tables!r}")
        sections = []
        expected = (f"expected {list(_SECTION_KEYS)} and optionally "
                    f"{list(_SECTION_OPTIONAL_KEYS)}")
        for i, table in enumerate(tables):
            where = f"{source}: section {i + 1} of {len(tables)} (from the clamp)"
            unknown = sorted(set(table) - {*_SECTION_KEYS, *_SECTION_OPTIONAL_KEYS})
            missing = [k for k in _SECTION_KEYS if k not in table]
            if unknown:
                raise ValueError(f"{where}: unknown key(s) {unknown}; {expected}")
            if missing:
                raise ValueError(f"{where}: missing key(s) {missing}; {expected}")
            sections.append(RodSection(**table))
        try:
            return Rod(sections=sections,
                       **{k: values[k] for k in ("length", *REL_STD_KEYS) if k in values})
        except ValueError as exc:
            raise ValueError(f"{source}: {exc}") from None
    allowed = (*_ROD_KEYS, *_OPTIONAL_KEYS)
    unknown = sorted(set(values) - set(allowed))
    missing = [k for k in _ROD_KEYS if k not in values]
    expected = (f"expected {list(_ROD_KEYS)} and optionally {list(_OPTIONAL_KEYS)}, or "
                f"[[section]] tables")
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

    A rod file is UTF-8 TOML in SI units. A uniform rod has the keys `length`, `radius`,
    `young_modulus`, `shear_modulus` and `density`, and optionally `inner_radius` (a tube),
    `natural_curvature` (two numbers [1/m]) and the relative standard deviations
    `young_modulus_rel_std`, `shear_modulus_rel_std`, `radius_rel_std` (0.05 for 5 %). A rod of
    sections has instead ``[[section]]`` tables in order from the clamp, each with `length`,
    `radius`, `young_modulus`, `shear_modulus`, `density` and optionally `inner_radius`,
    `natural_curvature` and `end_radius` (the radius at its distal end: a linear taper).
    """
    text = read_text(path, "a rod file (TOML)", "a rod file (TOML text)", "rod file")
    try:
        values = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ValueError(f"{path}: not valid TOML ({exc})") from None
    return rod_from_dict(values, source=str(path))


def rod_to_toml(rod: Rod) -> str:
    """The text of a rod file for `rod`."""
    values = rod.as_dict()
    sections = values.pop("section", [])
    text = "".join(f"{k} = {v!r}\n" for k, v in values.items())
    for sec in sections:
        text += "\n[[section]]\n" + "".join(f"{k} = {v!r}\n" for k, v in sec.items())
    return text
