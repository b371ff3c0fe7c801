"""Result of a rod solve: the equilibrium shape and its fields at any arc length.

A solver hands over knots (material arc length, position, material frame). Between two knots
the shape is the constant-strain arc through both: the frame turns at the constant material
curvature ``kappa = log(R_a^T R_b) / h`` and the centreline follows it with the constant
stretch vector that lands exactly on the next knot. This is the field of Exudyn's
geometrically exact element (constant strain per element, a circular arc represented
exactly); for the Kirchhoff solver the knots are dense, so the arcs are an interpolant of
error far below the solver tolerance.

The internal moment is the balance of paper Eq. (4) on this shape, with the distributed
self-weight integrated by Gauss-Legendre quadrature over the arcs; the curvature vector is
the shape's own (the element curvatures, linear between element midpoints).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import numpy.typing as npt

from rodload import Rod

# Gauss-Legendre nodes and weights on [0, 1] for the self-weight integrals (exact for
# polynomials of degree 7; an arc of angle theta is integrated with error ~ theta^8).
_GL_X, _GL_W = np.polynomial.legendre.leggauss(4)
_GL_X = 0.5 * (_GL_X + 1.0)
_GL_W = 0.5 * _GL_W


def hat(v: np.ndarray) -> np.ndarray:
    """Skew matrices of vectors, shape (..., 3) -> (..., 3, 3), hat(a) @ b = a x b."""
    v = np.asarray(v, dtype=float)
    out = np.zeros(v.shape + (3,))
    out[..., 0, 1], out[..., 0, 2] = -v[..., 2], v[..., 1]
    out[..., 1, 0], out[..., 1, 2] = v[..., 2], -v[..., 0]
    out[..., 2, 0], out[..., 2, 1] = -v[..., 1], v[..., 0]
    return out


def _arc_coefficients(k: np.ndarray, x: np.ndarray) -> tuple[np.ndarray, ...]:
    """Coefficients of exp(x K) = I + a K + b K^2 and its integral c I + d K + e K^2.

    k : shape (..., 3) curvature [1/m]; x : shape (...) arc length [m]. Series near zero.
    """
    kn = np.linalg.norm(k, axis=-1)
    th = kn * x
    small = th < 0.05
    kk = np.where(small, 1.0, kn)
    t2 = th * th
    with np.errstate(divide="ignore", invalid="ignore"):
        a = np.where(small, x * (1 - t2 / 6 + t2 * t2 / 120), np.sin(th) / kk)
        b = np.where(small, x * x * (0.5 - t2 / 24 + t2 * t2 / 720), (1 - np.cos(th)) / kk**2)
        d = np.where(small, x * x * (0.5 - t2 / 24 + t2 * t2 / 720), (1 - np.cos(th)) / kk**2)
        e = np.where(small, x**3 * (1 / 6 - t2 / 120 + t2 * t2 / 5040),
                     (x - np.sin(th) / kk) / kk**2)
    return a, b, x, d, e


def _exp_and_integral(k: np.ndarray, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """exp(x hat(k)) and its integral over [0, x], both shape (..., 3, 3)."""
    a, b, c, d, e = _arc_coefficients(k, x)
    kh = hat(k)
    k2 = kh @ kh
    eye = np.eye(3)
    ex = eye + a[..., None, None] * kh + b[..., None, None] * k2
    integral = c[..., None, None] * eye + d[..., None, None] * kh + e[..., None, None] * k2
    return ex, integral


def rotation_log(r: np.ndarray) -> np.ndarray:
    """Rotation vectors of rotation matrices, shape (..., 3, 3) -> (..., 3); angle < pi."""
    r = np.asarray(r, dtype=float)
    cos = np.clip((np.trace(r, axis1=-2, axis2=-1) - 1) / 2, -1.0, 1.0)
    th = np.arccos(cos)
    axial = 0.5 * np.stack([r[..., 2, 1] - r[..., 1, 2], r[..., 0, 2] - r[..., 2, 0],
                            r[..., 1, 0] - r[..., 0, 1]], axis=-1)
    sin = np.sin(th)
    small = th < 1e-4
    with np.errstate(divide="ignore", invalid="ignore"):
        scale = np.where(small, 1 + th * th / 6, th / np.where(small, 1.0, sin))
    return axial * scale[..., None]


def arc_strains(s: np.ndarray, positions: np.ndarray,
                frames: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Constant strains of the arcs between knots.

    Parameters
    ----------
    s : ndarray, shape (k,)
        Knot arc lengths [m].
    positions : ndarray, shape (k, 3)
        Knot positions [m].
    frames : ndarray, shape (k, 3, 3)
        Knot material frames.

    Returns
    -------
    kappa : ndarray, shape (k - 1, 3)
        Material curvature of each arc, log(R_a^T R_b) / h [1/m].
    stretch : ndarray, shape (k - 1, 3)
        Material stretch vector of each arc (e1 for an inextensible, unshearable rod), the
        one that lands exactly on the next knot.
    """
    h = np.diff(s)
    r_a = frames[:-1]
    kappa = rotation_log(np.swapaxes(r_a, -1, -2) @ frames[1:]) / h[:, None]
    _, integral = _exp_and_integral(kappa, h)
    chord = positions[1:] - positions[:-1]
    stretch = np.linalg.solve(r_a @ integral, chord[..., None])[..., 0]
    return kappa, stretch


def knots_from_strains(s: np.ndarray, position0: np.ndarray, frame0: np.ndarray,
                       kappa: np.ndarray, stretch: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Knot positions (k, 3) and frames (k, 3, 3) of arcs with the given strains.

    The inverse of `arc_strains`, starting from the clamp pose (position0, frame0).
    """
    ex, integral = _exp_and_integral(kappa, np.diff(s))
    step = (integral @ stretch[..., None])[..., 0]
    positions = [np.asarray(position0, dtype=float)]
    frames = [np.asarray(frame0, dtype=float)]
    for j in range(len(kappa)):
        positions.append(positions[-1] + frames[-1] @ step[j])
        frames.append(frames[-1] @ ex[j])
    return np.array(positions), np.array(frames)


@dataclass(frozen=True)
class RodSamples:
    """Fields of an equilibrium at given arc lengths (world frame, SI units).

    Attributes
    ----------
    s : ndarray, shape (m,)
        Material arc length from the clamp [m].
    positions : ndarray, shape (m, 3)
        Centreline points p(s) [m].
    frames : ndarray, shape (m, 3, 3)
        Material frames, columns (d1, d2, d3), d1 the tangent.
    curvature : ndarray, shape (m, 3)
        Darboux vector u(s), d_i' = u x d_i [1/m].
    moments : ndarray, shape (m, 3)
        Internal moment m(s) of paper Eq. (4) about p(s) [N m]; m(L) is the tip moment.
    """

    s: np.ndarray
    positions: np.ndarray
    frames: np.ndarray
    curvature: np.ndarray
    moments: np.ndarray


@dataclass(frozen=True)
class RodEquilibrium:
    """A solved static equilibrium of a clamped rod under dead tip loads and self-weight.

    Attributes
    ----------
    rod : Rod
    force, moment : ndarray, shape (3,)
        Tip force [N] and tip moment about the tip point [N m], world frame.
    gravity : ndarray, shape (3,)
        Gravitational acceleration [m/s^2], world frame.
    solver : str
        "exudyn" or "kirchhoff".
    knot_s : ndarray, shape (k,)
        Material arc length of the knots (element nodes or integration points) [m].
    knot_positions : ndarray, shape (k, 3)
        Positions of the knots [m].
    knot_frames : ndarray, shape (k, 3, 3)
        Material frames at the knots (columns d1, d2, d3).
    settings : dict
        The solver's settings (elements, tolerances, ...), as used for the cache key.
    info : dict
        Diagnostics (e.g. Newton iterations, load steps, seconds); not part of the result.
    """

    rod: Rod
    force: np.ndarray
    moment: np.ndarray
    gravity: np.ndarray
    solver: str
    knot_s: np.ndarray
    knot_positions: np.ndarray
    knot_frames: np.ndarray
    settings: dict = field(default_factory=dict)
    info: dict = field(default_factory=dict, compare=False)

    def __post_init__(self) -> None:
        kappa, stretch = arc_strains(self.knot_s, self.knot_positions, self.knot_frames)
        object.__setattr__(self, "_kappa", kappa)
        object.__setattr__(self, "_stretch", stretch)
        object.__setattr__(self, "_tail", None)
        object.__setattr__(self, "_tail_weighted", None)

    def _tail_p_integral(self) -> np.ndarray:
        """int_{s_j}^{L} p du at every knot j, shape (k, 3) (for w(s) of Eq. (4)); cached."""
        if self._tail is None:
            h = np.diff(self.knot_s)
            arcs = self._p_integral(np.arange(len(h)), np.zeros(len(h)), h)
            tail = np.concatenate([np.cumsum(arcs[::-1], axis=0)[::-1], np.zeros((1, 3))])
            object.__setattr__(self, "_tail", tail)
        return self._tail

    @property
    def length(self) -> float:
        """Rod length L [m] (material)."""
        return float(self.knot_s[-1])

    @property
    def tip_position(self) -> np.ndarray:
        """p(L) [m], shape (3,)."""
        return self.knot_positions[-1].copy()

    def _locate(self, s: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        j = np.clip(np.searchsorted(self.knot_s, s, side="right") - 1, 0, len(self.knot_s) - 2)
        return j, s - self.knot_s[j]

    def _pose(self, j: np.ndarray, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        ex, integral = _exp_and_integral(self._kappa[j], x)
        r_a = self.knot_frames[j]
        p = self.knot_positions[j] + (r_a @ integral @ self._stretch[j][..., None])[..., 0]
        return p, r_a @ ex

    def poses(self, s: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Positions (m, 3) and frames (m, 3, 3) at arc lengths s in [0, L] (no checks)."""
        return self._pose(*self._locate(np.asarray(s, dtype=float)))

    def _p_integral(self, j: np.ndarray, x0: np.ndarray, x1: np.ndarray) -> np.ndarray:
        """Integral of p over [s_j + x0, s_j + x1] within arc j, shape (m, 3)."""
        width = x1 - x0
        total = np.zeros((len(j), 3))
        for xg, wg in zip(_GL_X, _GL_W, strict=True):
            p, _ = self._pose(j, x0 + xg * width)
            total += (wg * width)[:, None] * p
        return total

    def _weighted(self, a: np.ndarray, b: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The integrals of rho A and of rho A p over [a, b], shapes (m,) and (m, 3).

        Each [a, b] lies within one arc and one section (Gauss-Legendre).
        """
        j, x0 = self._locate(a)
        width = b - a
        mass, first = np.zeros(len(a)), np.zeros((len(a), 3))
        for xg, wg in zip(_GL_X, _GL_W, strict=True):
            u = a + xg * width
            p, _ = self._pose(j, x0 + xg * width)
            q = wg * width * self.rod.mass_per_length_at(u)
            mass += q
            first += q[:, None] * p
        return mass, first

    def _weighted_tail(self, s: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """int_s^L rho A du (m,) and int_s^L rho A p du (m, 3) on a rod of sections."""
        if self._tail_weighted is None:
            grid = np.unique(np.concatenate([self.knot_s, self.rod.section_bounds]))
            grid = grid[grid <= self.length]
            mass, first = self._weighted(grid[:-1], grid[1:])
            tail_m = np.concatenate([np.cumsum(mass[::-1])[::-1], [0.0]])
            tail_p = np.concatenate([np.cumsum(first[::-1], axis=0)[::-1], np.zeros((1, 3))])
            object.__setattr__(self, "_tail_weighted", (grid, tail_m, tail_p))
        grid, tail_m, tail_p = self._tail_weighted
        k = np.clip(np.searchsorted(grid, s, side="right"), 1, len(grid) - 1)
        mass, first = self._weighted(s, grid[k])
        return tail_m[k] + mass, tail_p[k] + first

    def _curvature(self, s: np.ndarray) -> np.ndarray:
        """World Darboux vector, linear between arc midpoints (extrapolated at the ends)."""
        u_mid = (self.knot_frames[:-1] @ self._kappa[..., None])[..., 0]
        if len(u_mid) == 1:
            return np.repeat(u_mid, len(s), axis=0)
        s_mid = 0.5 * (self.knot_s[:-1] + self.knot_s[1:])
        i = np.clip(np.searchsorted(s_mid, s) - 1, 0, len(s_mid) - 2)
        t = (s - s_mid[i]) / (s_mid[i + 1] - s_mid[i])
        return (1 - t)[:, None] * u_mid[i] + t[:, None] * u_mid[i + 1]

    def at(self, s: npt.ArrayLike) -> RodSamples:
        """The fields at material arc lengths `s`.

        Parameters
        ----------
        s : array_like, shape (m,)
            Arc lengths in [0, L] [m].

        Returns
        -------
        RodSamples
        """
        s = np.atleast_1d(np.asarray(s, dtype=float))
        if s.ndim != 1 or not np.all(np.isfinite(s)):
            raise ValueError(f"s: expected a 1-D array of finite arc lengths, got shape {s.shape}")
        length = self.length
        tol = 1e-12 * length
        if np.any(s < -tol) or np.any(s > length + tol):
            raise ValueError(f"s: expected values in [0, {length}] m, got [{s.min()}, {s.max()}]")
        s = np.clip(s, 0.0, length)
        j, x = self._locate(s)
        p, frames = self._pose(j, x)
        # paper Eq. (4): m(s) = m(L) + d(s, L) x f(L) + w(s),
        # w(s) = rho A (int_s^L p du - (L - s) p(s)) x g
        part = self._p_integral(j, x, self.knot_s[j + 1] - self.knot_s[j])
        tail = self._tail_p_integral()[j + 1] + part
        if self.rod.uniform:
            w = self.rod.mass_per_length * np.cross(tail - (length - s)[:, None] * p,
                                                    self.gravity)
        else:  # w(s) = (int_s^L rho A p du - p(s) int_s^L rho A du) x g
            mass, first = self._weighted_tail(s)
            w = np.cross(first - mass[:, None] * p, self.gravity)
        moments = self.moment + np.cross(self.tip_position - p, self.force) + w
        mid = self.settings.get("imperfections", {}).get("mid_force")
        if mid is not None and any(mid):  # a point force at L/2 acts on the part before it
            p_mid = self.poses(np.array([0.5 * length]))[0][0]
            before = (s < 0.5 * length)[:, None]
            moments = moments + before * np.cross(p_mid - p, np.asarray(mid, dtype=float))
        return RodSamples(s=s, positions=p, frames=frames, curvature=self._curvature(s),
                          moments=moments)

    def sample(self, n_points: int = 50) -> RodSamples:
        """The fields at `n_points` equally spaced arc lengths from 0 to L."""
        if isinstance(n_points, bool) or not isinstance(n_points, int | np.integer) \
                or n_points < 2:
            raise ValueError(f"n_points: expected a whole number >= 2, got {n_points!r}")
        return self.at(np.linspace(0.0, self.length, int(n_points)))
