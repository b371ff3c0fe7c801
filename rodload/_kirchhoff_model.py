"""The Kirchhoff rod as an initial-value problem from the clamp, with its sensitivities.

An inextensible, unshearable, isotropic rod, straight when unloaded, under its own weight and
dead loads at the tip. In the world frame, with the material arc length s from the clamp and
' = d/ds (docs/conventions.md)::

    p' = d,   d' = u x d,   m' = -p' x n = n x d,   n(s) = n(0) - q s

where d is the tangent (the material frame's d1), n(s) the force and m(s) the moment about
p(s) of every load on the distal part [s, L] (paper Eq. (4) differentiated: the internal
moment of docs/conventions.md), q = rho A g the weight per length and u the Darboux vector.
For an isotropic rod u = m / EI + (1 / GJ - 1 / EI) (m . d) d; the twisting part is along d
and drops out of u x d, so the centreline needs only EI and the states (p, d, m). The
material frame's d2 (only for a caller who wants the frames) obeys d2' = u x d2.

A rod of sections (`Rod.sections`) has EI(s), GJ(s) and q(s) = rho A(s) g piecewise, and
n(s) = n(0) - g M(s) with M(s) the mass of [0, s]; it is integrated section by section, each
from the previous one's end state, so that no step straddles a jump of EI (the states are
continuous there, their derivative d' = m x d / EI is not).

Given the clamp pose and the clamp wrench (n(0), m(0)) the shape is an initial-value problem:
no shooting. The tip wrench is its end: f(L) = n(L), m(L). The first-order sensitivities of
(p, d, m) to the clamp wrench and to the clamp direction follow the variational equations::

    dp' = dd,   dd' = m x dd - d x dm,   dm' = n x dd - d x dn

integrated alongside by DOP853 (`rodload._dop853`: SciPy's method and step control, dense
output for any s, without `solve_ivp`'s per-step overhead). The states are made
dimensionless with L, EI / L and EI / L^2 (EI the rod's `Rod.mean_bending_stiffness`), so
one tolerance fits them all.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from rodload._dop853 import integrate
from rodload._inputs import unit_vector3 as _unit
from rodload._inputs import vector3 as _vector3
from rodload._rod import Rod

RTOL = 1e-10
"""Relative and absolute tolerance of DOP853 on the dimensionless states."""


def perpendicular_axes(direction: np.ndarray) -> np.ndarray:
    """Two unit vectors completing the unit `direction` to a right-handed frame, shape (2, 3).

    The frame is the rotation of the world's (x, y, z) that takes x onto `direction` by the
    shortest turn (the identity for +x), so the default clamp gives the world's y and z.
    """
    dx, dy, dz = (float(v) for v in direction)
    if dx < -1 + 1e-12:  # opposite to x: the turn about z, diag(-1, -1, 1)
        return np.array([[0.0, -1.0, 0.0], [0.0, 0.0, 1.0]])
    # columns 2 and 3 of Rodrigues' I + K + K^2 / (1 + c), K = hat(x cross direction),
    # c = x . direction, written out
    f = 1.0 / (1.0 + dx)
    return np.array([[-dy, 1.0 - dy * dy * f, -dy * dz * f],
                     [-dz, -dy * dz * f, 1.0 - dz * dz * f]])


def _flat(rows: range, cols: range, skip_diagonal: bool = False) -> list[int]:
    """Flat indices in the (9, 12) operator of a 3 x 3 block, row by row."""
    return [r * 12 + c for i, r in enumerate(rows) for j, c in enumerate(cols)
            if not (skip_diagonal and i == j)]


_P, _D, _M, _N = range(0, 3), range(3, 6), range(6, 9), range(9, 12)
# The entries of A(s) that change along the rod, in the order `_Rhs` writes them: the
# inextensible rod's m x . and -d x . (rows of d), n x . and -d x . (rows of m); the
# extensible rod's Pd, m x ., -d x ., e hat(n) + c w n^T, Pn and c w d^T - e hat(d).
_A_INDEX = np.array(_flat(_D, _D, True) + _flat(_D, _M, True) + _flat(_M, _D, True)
                    + _flat(_M, _N, True))
_A_INDEX_EXTENSIBLE = np.array(_flat(_P, _D) + _flat(_D, _D, True) + _flat(_D, _M, True)
                               + _flat(_M, _D) + _flat(_P, _N) + _flat(_M, _N))


class _Rhs:
    """Right-hand side of the dimensionless states and their sensitivities (internal).

    y = (Y, [d2]) with Y, shape (9, 1 + k), column 0 the states (p, d, m) and columns 1..k
    their sensitivities to k parameters whose effect on n(0) is the constant columns `dn`.
    The sensitivities obey the variational equations Y_k' = A(s) (Y_k, dn_k), one (9, 12)
    operator A(s) acting on each column stacked with its dn (rows 9-11 of a buffer that
    holds them once), so that a single matrix product gives them all; the states' own
    derivatives (column 0) are written after it.
    """

    def __init__(self, n0: np.ndarray, q: np.ndarray, dn: np.ndarray | None, frames: bool,
                 twist_factor: float, compliance: tuple[float, float] | None = None) -> None:
        self.n0, self.q = n0.tolist(), q.tolist()
        self.compliance = compliance  # (EI / (EA L^2), EI / (GA L^2)) or None: inextensible
        self.k = 0 if dn is None else dn.shape[1]
        self.dn = np.zeros((3, 0)) if dn is None else dn
        self.frames = frames
        self.twist_factor = twist_factor  # EI / GJ - 1
        # a section of a rod of sections: d' scaled by EI_ref / EI(s) (`bend`, or
        # `bend_of(s)` for a taper) and n(s) = n0 - weight(s) when `weight` is given
        self.bend = 1.0
        self.bend_of = None
        self.weight = None
        self.compliance_of = None  # a taper: s -> (EI_ref / (EA L^2), EI_ref / (GA L^2))
        self.size = 9 * (1 + self.k)
        self.a = np.zeros((9, 12))  # the operator A(s), its constant entries set once
        self._a_flat = self.a.reshape(-1)  # a view: its entries set by index, without a.flat
        if compliance is None:
            self.a[0:3, 3:6] = np.eye(3)
        self.stacked = np.zeros((12, 1 + self.k))  # (Y, dn) stacked; rows 9-11 constant
        self.stacked[9:12, 1:] = self.dn
        self._states_in = self.stacked.reshape(-1)[:self.size]  # rows 0-8, flat (a view)

    def __call__(self, s: float, y: np.ndarray) -> np.ndarray:
        k1 = 1 + self.k
        dx, dy, dz, mx, my, mz = y[3 * k1:self.size:k1].tolist()
        n0x, n0y, n0z = self.n0
        if self.weight is None:
            qx, qy, qz = self.q
            nx, ny, nz = n0x - qx * s, n0y - qy * s, n0z - qz * s
        else:  # a tapered section: n(s) = n0 - g M(s)
            gx, gy, gz = self.weight(s).tolist()
            nx, ny, nz = n0x - gx, n0y - gy, n0z - gz
        # m x d and n x d (the states' d' and the inextensible m')
        ux, uy, uz = my * dz - mz * dy, mz * dx - mx * dz, mx * dy - my * dx
        wx, wy, wz = ny * dz - nz * dy, nz * dx - nx * dz, nx * dy - ny * dx
        a = self.a
        if self.compliance is None:
            self._a_flat[_A_INDEX] = (-mz, my, mz, -mx, -my, mx,  # m x .
                                dz, -dy, -dz, dx, dy, -dx,  # -d x .
                                -nz, ny, nz, -nx, -ny, nx,  # n x .
                                dz, -dy, -dz, dx, dy, -dx)  # -d x dn
            column0 = (dx, dy, dz, ux, uy, uz, wx, wy, wz)
        else:
            # p' = d + n / GA + c (n . d) d, c = 1 / EA - 1 / GA, e = 1 + c n . d, w = n x d;
            # m' = n x p' = e w; dp' = Pd dd + Pn dn with Pd = e I + c d n^T,
            # Pn = I / GA + c d d^T; dm' = n x dp' - p' x dn = (e hat(n) + c w n^T) dd
            # + (c w d^T - e hat(d)) dn
            ea, ga = self.compliance if self.compliance_of is None else self.compliance_of(s)
            c = ea - ga
            e = 1.0 + c * (nx * dx + ny * dy + nz * dz)
            cdx, cdy, cdz, cwx, cwy, cwz = c * dx, c * dy, c * dz, c * wx, c * wy, c * wz
            enx, eny, enz, edx, edy, edz = e * nx, e * ny, e * nz, e * dx, e * dy, e * dz
            self._a_flat[_A_INDEX_EXTENSIBLE] = (
                e + cdx * nx, cdx * ny, cdx * nz,  # Pd
                cdy * nx, e + cdy * ny, cdy * nz,
                cdz * nx, cdz * ny, e + cdz * nz,
                -mz, my, mz, -mx, -my, mx,  # m x .
                dz, -dy, -dz, dx, dy, -dx,  # -d x .
                cwx * nx, cwx * ny - enz, cwx * nz + eny,  # e hat(n) + c w n^T
                cwy * nx + enz, cwy * ny, cwy * nz - enx,
                cwz * nx - eny, cwz * ny + enx, cwz * nz,
                ga + cdx * dx, cdx * dy, cdx * dz,  # Pn
                cdy * dx, ga + cdy * dy, cdy * dz,
                cdz * dx, cdz * dy, ga + cdz * dz,
                cwx * dx, cwx * dy + edz, cwx * dz - edy,  # c w d^T - e hat(d)
                cwy * dx - edz, cwy * dy, cwy * dz + edx,
                cwz * dx + edy, cwz * dy - edx, cwz * dz)
            column0 = (edx + ga * nx, edy + ga * ny, edz + ga * nz, ux, uy, uz,
                       e * wx, e * wy, e * wz)
        self._states_in[:] = y[:self.size]
        out = np.empty_like(y)
        dY = out[:self.size].reshape(9, k1)
        np.matmul(a, self.stacked, out=dY)
        dY[:, 0] = column0
        bend = self.bend if self.bend_of is None else self.bend_of(s)
        if bend != 1.0:  # a section's d' = (EI_ref / EI(s)) m x d, and its variations
            dY[3:6] *= bend
        if self.frames:
            # d2' = u x d2 with u = (EI_ref / EI) (m + (EI / GJ - 1) (m . d) d)
            t = self.twist_factor * (mx * dx + my * dy + mz * dz)
            vx, vy, vz = bend * (mx + t * dx), bend * (my + t * dy), bend * (mz + t * dz)
            ax, ay, az = y[self.size:].tolist()
            out[self.size:] = (vy * az - vz * ay, vz * ax - vx * az, vx * ay - vy * ax)
        return out


class _Piecewise:
    """Dense output of a rod integrated section by section: sol(x) for x in [0, 1]."""

    def __init__(self, bounds: np.ndarray, pieces: list) -> None:
        self.bounds, self.pieces = bounds, pieces

    def __call__(self, x: np.ndarray) -> np.ndarray:
        x = np.asarray(x, dtype=float)
        i = np.clip(np.searchsorted(self.bounds[1:-1], x, side="right"), 0,
                    len(self.pieces) - 1)
        first = self.pieces[0](x[:1])
        out = np.empty((first.shape[0], x.size))
        for k in np.unique(i):
            mask = i == k
            out[:, mask] = self.pieces[k](x[mask])
        return out


@dataclass(frozen=True)
class KirchhoffShape:
    """The equilibrium of a clamped Kirchhoff rod integrated from its clamp wrench.

    Evaluate it at any material arc lengths in [0, L] (dense output of DOP853). World frame,
    SI units. Build it with `kirchhoff_shape`.

    Attributes
    ----------
    rod : Rod
    gravity : ndarray, shape (3,)
        [m/s^2].
    clamp_position, clamp_direction : ndarray, shape (3,)
        p(0) [m] and the unit tangent d(0).
    clamp_force, clamp_moment : ndarray, shape (3,)
        n(0) [N] and m(0) [N m]: the force and the moment about p(0) that the rod exerts on
        the clamp's side, i.e. all the loads on [0, L] (paper Eq. (4) at s = 0).
    parameters : tuple of str
        Names of the sensitivity columns: "force0_x".. (n(0)), "moment0_x".. (m(0)),
        "direction_a", "direction_b" (d(0) tilted about `perpendicular_axes`), or ().
    """

    rod: Rod
    gravity: np.ndarray
    clamp_position: np.ndarray
    clamp_direction: np.ndarray
    clamp_force: np.ndarray
    clamp_moment: np.ndarray
    parameters: tuple
    _solution: object
    _rhs: _Rhs
    _scales: np.ndarray  # (k,) SI value of one dimensionless unit of each parameter

    @property
    def length(self) -> float:
        """L [m]."""
        return self.rod.length

    def _states(self, s: npt.ArrayLike) -> np.ndarray:
        """Dimensionless states at s, shape (9 (1 + k) [+ 3], m)."""
        s = np.atleast_1d(np.asarray(s, dtype=float))
        return self._solution(s / self.rod.length)

    def _column0(self, s: npt.ArrayLike) -> np.ndarray:
        """The states (p, d, m) at s, dimensionless, shape (9, m)."""
        return self._states(s)[0:9 * (1 + len(self.parameters)):1 + len(self.parameters)]

    def positions(self, s: npt.ArrayLike) -> np.ndarray:
        """p(s), shape (m, 3) [m]."""
        y = self._column0(s)
        return self.clamp_position + self.rod.length * y[0:3].T

    def tangents(self, s: npt.ArrayLike) -> np.ndarray:
        """d(s), shape (m, 3) (unit to the tolerance)."""
        return self._column0(s)[3:6].T.copy()

    def moments(self, s: npt.ArrayLike) -> np.ndarray:
        """Internal moment m(s) about p(s), shape (m, 3) [N m]."""
        return self._column0(s)[6:9].T * (self.rod.mean_bending_stiffness / self.rod.length)

    def forces(self, s: npt.ArrayLike) -> np.ndarray:
        """Internal force n(s), shape (m, 3) [N]."""
        s = np.atleast_1d(np.asarray(s, dtype=float))
        return self.clamp_force - np.outer(self.rod.mass_from_clamp(s), self.gravity)

    def frames(self, s: npt.ArrayLike) -> np.ndarray:
        """Material frames, columns (d1, d2, d3), shape (m, 3, 3) (orthonormalised).

        Only for a shape built with ``frames=True``.
        """
        if not self._rhs.frames:
            raise ValueError("frames: this shape was integrated without frames; build it with "
                             "kirchhoff_shape(..., frames=True)")
        y = self._states(s)
        k1 = 1 + len(self.parameters)
        d1 = y[3 * k1:6 * k1:k1].T
        d1 = d1 / np.linalg.norm(d1, axis=1, keepdims=True)
        d2 = y[9 * k1:].T
        d2 = d2 - np.sum(d2 * d1, axis=1, keepdims=True) * d1
        d2 = d2 / np.linalg.norm(d2, axis=1, keepdims=True)
        return np.stack([d1, d2, np.cross(d1, d2)], axis=-1)

    @property
    def tip_position(self) -> np.ndarray:
        """p(L), shape (3,) [m]."""
        return self.positions(self.rod.length)[0]

    @property
    def tip_force(self) -> np.ndarray:
        """f(L) = n(L), the applied tip force, shape (3,) [N]."""
        return self.forces(self.rod.length)[0]

    @property
    def tip_moment(self) -> np.ndarray:
        """m(L), the applied tip moment about p(L), shape (3,) [N m]."""
        return self.moments(self.rod.length)[0]

    def _sensitivities(self, s: npt.ArrayLike) -> np.ndarray:
        """Dimensionless d(p, d, m)/d(parameter), shape (m, 9, k)."""
        if not self.parameters:
            raise ValueError("sensitivities: this shape was integrated without them; build it "
                             "with kirchhoff_shape(..., sensitivities=...)")
        k1 = 1 + len(self.parameters)
        y = self._states(s)[:9 * k1]
        return y.T.reshape(-1, 9, k1)[:, :, 1:]

    def position_jacobian(self, s: npt.ArrayLike) -> np.ndarray:
        """dp(s)/d(parameters), shape (m, 3, k) [m per SI unit of each parameter]."""
        return self._sensitivities(s)[:, 0:3] * (self.rod.length / self._scales)

    def positions_and_jacobian(self, s: npt.ArrayLike) -> tuple[np.ndarray, np.ndarray]:
        """`positions` and `position_jacobian` at s from one evaluation of the solution.

        Returns p(s), shape (m, 3) [m], and dp(s)/d(parameters), shape (m, 3, k).
        """
        if not self.parameters:
            raise ValueError("positions_and_jacobian: this shape was integrated without "
                             "sensitivities; build it with kirchhoff_shape(..., "
                             "sensitivities=...)")
        k1 = 1 + len(self.parameters)
        y = self._states(s)[:3 * k1].T.reshape(-1, 3, k1)  # rows p, columns (p, dp/d.)
        L = self.rod.length
        return self.clamp_position + L * y[:, :, 0], y[:, :, 1:] * (L / self._scales)

    def tip_wrench_jacobian(self) -> np.ndarray:
        """d(f(L), m(L))/d(parameters), shape (6, k) [SI]."""
        S = self._sensitivities(self.rod.length)[0]
        out = np.zeros((6, len(self.parameters)))
        ei = self.rod.mean_bending_stiffness
        out[0:3] = self._rhs.dn * (ei / self.rod.length**2)
        out[3:6] = S[6:9] * (ei / self.rod.length)
        return out / self._scales


SENSITIVITIES = ("wrench", "wrench+direction", "moment")


def _taper(rod: Rod, k: int, ei_ref: float, g_unit: np.ndarray, length: float):
    """Functions of the dimensionless s on tapered section k, in plain floats (the RHS's).

    Returns weight(x) = g M(s) / (EI_ref / L^2), shape (3,); EI_ref / EI(s); and
    (EI_ref / (EA L^2), EI_ref / (GA L^2)) at s = x L, the radius linear in s.
    """
    sec = rod.sections[k]
    s0 = float(rod.section_bounds[k])
    r0, ri, span = sec.radius, sec.inner_radius, sec.length
    a = (sec.distal_radius - r0) / span
    e, g_mod, rho = sec.young_modulus, sec.shear_modulus, sec.density
    m0 = float(rod.mass_from_clamp(s0))
    ri2, ri4 = ri * ri, ri**4

    def local(x):
        return min(max(x * length - s0, 0.0), span)

    def weight(x):
        u = local(x)
        mass = m0 + rho * math.pi * (r0 * r0 * u + r0 * a * u * u + a * a * u**3 / 3 - ri2 * u)
        return mass * g_unit

    def bend(x):
        r = r0 + a * local(x)
        return ei_ref / (e * math.pi * (r**4 - ri4) / 4)

    def compliance(x):
        r = r0 + a * local(x)
        area = math.pi * (r * r - ri2) * length**2
        return ei_ref / (e * area), ei_ref / (g_mod * area)

    return weight, bend, compliance


def kirchhoff_shape(rod: Rod, clamp_force: npt.ArrayLike, clamp_moment: npt.ArrayLike,
                    gravity: npt.ArrayLike = (0, 0, -9.81), *,
                    clamp_position: npt.ArrayLike = (0, 0, 0),
                    clamp_direction: npt.ArrayLike = (1, 0, 0),
                    clamp_rotation: npt.ArrayLike | None = None,
                    sensitivities: str | None = None, frames: bool = False,
                    rtol: float = RTOL, extensible: bool = False) -> KirchhoffShape:
    """Integrate the Kirchhoff rod from its clamp wrench (an initial-value problem).

    Parameters
    ----------
    rod : Rod
        Geometry and material (EI; GJ only for the frames; rho A for the weight); a rod of
        sections is integrated section by section.
    clamp_force : array_like, shape (3,)
        n(0): the sum of all loads on the rod (tip force plus weight) [N], world frame.
    clamp_moment : array_like, shape (3,)
        m(0): their moment about the clamp point p(0) [N m], world frame.
    gravity : array_like, shape (3,)
        [m/s^2], world frame.
    clamp_position : array_like, shape (3,)
        p(0) [m]; default the origin (docs/conventions.md).
    clamp_direction : array_like, shape (3,)
        The tangent d(0) at the clamp (normalised here); default +x.
    clamp_rotation : array_like, shape (3, 3), optional
        The clamp's material frame (columns d1, d2, d3); its first column replaces
        `clamp_direction`. Only the frames depend on d2, d3.
    sensitivities : {None, "wrench", "wrench+direction", "moment"}
        Integrate the sensitivities to (n(0), m(0)) (6 columns), to those and the clamp
        direction (8), or to m(0) only (3), for `KirchhoffShape.position_jacobian` and
        `tip_wrench_jacobian`.
    frames : bool
        Integrate d2 too, for `KirchhoffShape.frames`.
    rtol : float
        Relative and absolute tolerance of DOP853 on the dimensionless states.
    extensible : bool
        The extensible, shearable rod instead (the Simo-Reissner rod of Exudyn's beam):
        p' = d + n / GA + (1 / EA - 1 / GA) (n . d) d with EA, GA of `rod`, m' = n x p'. Its
        shape differs from the Kirchhoff rod's by the strains |n| / EA, |n| / GA (about 1e-5
        for the paper's rod at 1 N).

    Returns
    -------
    KirchhoffShape

    Raises
    ------
    ValueError
        On bad input, or if the integration fails (the message says where it stopped).

    References
    ----------
    Paper Eq. (4); docs/conventions.md (internal moment); Antman, Nonlinear Problems of
    Elasticity (2005), ch. 8 (the Kirchhoff rod's equilibrium equations).
    """
    if not isinstance(rod, Rod):
        raise ValueError(f"rod: expected a rodload.Rod, got {type(rod).__name__}")
    n0 = _vector3(clamp_force, "clamp_force")
    m0 = _vector3(clamp_moment, "clamp_moment")
    g = _vector3(gravity, "gravity")
    p0 = _vector3(clamp_position, "clamp_position")
    if clamp_rotation is not None:
        r0 = np.asarray(clamp_rotation, dtype=float)
        if r0.shape != (3, 3) or not np.isfinite(r0).all():
            raise ValueError(f"clamp_rotation: expected a (3, 3) rotation matrix, got shape "
                             f"{r0.shape}")
        d0, d20 = _unit(r0[:, 0], "clamp_rotation[:, 0]"), r0[:, 1]
    else:
        d0 = _unit(clamp_direction, "clamp_direction")
        d20 = perpendicular_axes(d0)[0]
    if sensitivities not in (None, *SENSITIVITIES):
        raise ValueError(f"sensitivities: expected None or one of {list(SENSITIVITIES)}, got "
                         f"{sensitivities!r}")
    length, ei = rod.length, rod.mean_bending_stiffness
    force_unit, moment_unit = ei / length**2, ei / length
    base = np.concatenate([np.zeros(3), d0, m0 / moment_unit])
    names: tuple = ()
    dn = None
    scales = np.zeros(0)
    if sensitivities is not None:
        axes = ["x", "y", "z"]
        force_cols = sensitivities != "moment"
        k = {"wrench": 6, "wrench+direction": 8, "moment": 3}[sensitivities]
        S0 = np.zeros((9, k))
        dn = np.zeros((3, k))
        names_list = []
        c = 0
        if force_cols:
            dn[:, 0:3] = np.eye(3)
            names_list += [f"force0_{a}" for a in axes]
            c = 3
        S0[6:9, c:c + 3] = np.eye(3)
        names_list += [f"moment0_{a}" for a in axes]
        scales_list = [force_unit] * c + [moment_unit] * 3
        if sensitivities == "wrench+direction":
            # d(0) = (d + a e_a + b e_b) / |...| about the current d: dd(0)/da = e_a at a = 0
            S0[3:6, 6:8] = perpendicular_axes(d0).T
            names_list += ["direction_a", "direction_b"]
            scales_list += [1.0, 1.0]
        names, scales = tuple(names_list), np.array(scales_list)
        base = np.column_stack([base, S0])
    y0 = np.concatenate([base.ravel()] + ([d20] if frames else []))
    bounds = rod.section_bounds / length
    bounds[-1] = 1.0
    pieces, rhs = [], None
    for k, sec in enumerate(rod.sections):
        mid = 0.5 * (bounds[k] + bounds[k + 1]) * length
        compliance = ((ei / (float(rod.axial_stiffness_at(mid)) * length**2),
                       ei / (float(rod.shear_stiffness_at(mid)) * length**2))
                      if extensible else None)
        twist = sec.young_modulus / (2 * sec.shear_modulus) - 1.0  # EI / GJ - 1 (J = 2 I)
        q = float(rod.mass_per_length_at(mid)) * g / force_unit * length  # q L^3 / EI
        rhs = _Rhs(n0 / force_unit, q, dn, frames, twist, compliance)
        if not rod.uniform:
            start = bounds[k]
            carried = float(rod.mass_from_clamp(start * length)) * g / force_unit
            rhs.n0 = (n0 / force_unit - carried + q * start).tolist()
            rhs.bend = ei / float(rod.bending_stiffness_at(mid))
            if sec.tapered:
                rhs.n0 = (n0 / force_unit).tolist()
                rhs.weight, rhs.bend_of, compliance_of = _taper(
                    rod, k, ei, g / force_unit, length)
                if extensible:
                    rhs.compliance_of = compliance_of
        try:
            sol = integrate(rhs, (bounds[k], bounds[k + 1]), y0, rtol=rtol, atol=rtol)
        except ValueError as exc:
            raise ValueError(f"kirchhoff_shape: the integration failed ({exc}; s in units "
                             f"of the length {length:.6g} m)") from exc
        pieces.append(sol)
        y0 = sol.y_end
    solution = pieces[0] if len(pieces) == 1 else _Piecewise(bounds, pieces)
    return KirchhoffShape(rod=rod, gravity=g, clamp_position=p0, clamp_direction=d0,
                          clamp_force=n0, clamp_moment=m0, parameters=names,
                          _solution=solution, _rhs=rhs, _scales=scales)
