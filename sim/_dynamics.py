"""Dynamics of the clamped rod: Exudyn time integration of the static model's beam elements.

The model is the static one of `sim._exudyn_rod` (the same `ObjectBeamGeometricallyExact`
elements, nodes, section, clamp, dead tip loads and self-weight), with the elements' mass
(rho A per length and the section's rotary inertia rho diag(J, I, I)) and a stiffness-
proportional material damping of bending and torsion: the section moments are
diag(GJ, EI, EI) (kappa + beta d kappa / dt) (Kelvin-Voigt on the curvature rates), so in
small vibrations every bending mode has the damping ratio zeta_i = beta omega_i / 2.
Exudyn's `ObjectBeamGeometricallyExact` takes no damping (it drops the section's
`dampingMatrix`), so the damping is a rotational damper between the two nodes of every
element (`ObjectConnectorRigidBodySpringDamper`, no stiffness, damping
beta diag(GJ, EI, EI) / l_e on the nodes' relative angular velocity in the first node's
frame): the element's curvature is the relative rotation over l_e, so the damper's moment
is beta times the element's own moment rate. Axial and shear strains are not damped (their
modes, above 6 kHz, are damped by the integrator).
On a rod of sections the mesh has a node on every section boundary and each element's mass,
rotary inertia and damper are its section's (at its midpoint, as its stiffness).
The rod starts at rest in the static equilibrium of the load at the start time (and
self-weight) on the same mesh; Exudyn's generalized-alpha integrator (index-3 constraints,
constant step) then runs to every output time in turn.
"""

from __future__ import annotations

import functools
import time
from dataclasses import dataclass, field

import numpy as np
import numpy.typing as npt

from rodload import Rod
from rodload._inputs import vector3
from sim._equilibrium import RodEquilibrium
from sim._loads import TipLoad
from sim._solve import _rotation
from sim._solver_common import SolverDidNotConverge

STEPS_PER_PERIOD = 400
"""Default time steps per period of the rod's first bending mode (docs/simulator.md)."""

STEPS_PER_SINE_PERIOD = 40
"""Default time steps (at least) per period of a sine load."""

DEFAULT_SPECTRAL_RADIUS = 0.9
"""Default spectral radius rho_inf of the generalized-alpha integrator (Exudyn's default)."""

_NEWTON_TOLERANCE = 1e-8


def clamped_free_roots(modes: int) -> np.ndarray:
    """The roots beta_n L of cos(x) cosh(x) = -1 (a clamped-free beam), shape (modes,).

    1.87510, 4.69409, 7.85476, ...; the n-th root lies within 0.02 of (n - 1/2) pi from n = 3.
    """
    from scipy.optimize import brentq

    if isinstance(modes, bool) or not isinstance(modes, int | np.integer) or modes < 1:
        raise ValueError(f"modes: expected a whole number >= 1, got {modes!r}")

    def char(x: float) -> float:  # cos x cosh x + 1, scaled by 1/cosh x against overflow
        return np.cos(x) + 1.0 / np.cosh(x)

    return np.array([brentq(char, (n - 0.5) * np.pi - 0.5, (n - 0.5) * np.pi + 0.5,
                            xtol=1e-14) for n in range(1, int(modes) + 1)])


def bending_frequencies(rod: Rod, modes: int = 2) -> np.ndarray:
    """Natural bending frequencies of the clamped-free Euler-Bernoulli rod, shape (modes,).

    Uniform rod: f_n = (beta_n L)^2 / (2 pi L^2) sqrt(EI / (rho A)) [Hz]. A rod of sections
    or a taper: the roots of the frequency equation of (EI w'')'' = rho A omega^2 w,
    `_stepped_frequencies`. Unloaded, without gravity (each a double frequency: the round
    section bends alike about both axes).

    References
    ----------
    Meirovitch, L., Fundamentals of Vibrations (2001), Sec. 8.5 (cantilever beam).
    """
    if not isinstance(rod, Rod):
        raise ValueError(f"rod: expected a rodload.Rod, got {type(rod).__name__}")
    if isinstance(modes, bool) or not isinstance(modes, int | np.integer) or modes < 1:
        raise ValueError(f"modes: expected a whole number >= 1, got {modes!r}")
    if not rod.uniform:
        return _stepped_frequencies(rod, int(modes)).copy()
    bl = clamped_free_roots(modes)
    return bl**2 / (2 * np.pi * rod.length**2) * np.sqrt(rod.bending_stiffness
                                                        / rod.mass_per_length)


_TAPER_PIECES = 32
"""Pieces of a tapered section in `_stepped_frequencies` (fourth-order Magnus steps)."""


@functools.lru_cache(maxsize=64)
def _stepped_frequencies(rod: Rod, modes: int) -> np.ndarray:
    """Bending frequencies [Hz] of a clamped-free Euler-Bernoulli rod of sections.

    The state y = (w, w', EI w'', (EI w'')') obeys y' = A(s) y with
    A = [[0, 1, 0, 0], [0, 0, 1 / EI, 0], [0, 0, 0, 1], [rho A omega^2, 0, 0, 0]]. The
    transfer matrix of a section of constant A is expm(A l); a tapered section is cut into
    `_TAPER_PIECES` pieces, each the fourth-order Magnus step
    expm(h (A_1 + A_2) / 2 + sqrt(3) h^2 (A_2 A_1 - A_1 A_2) / 12) with A at the piece's two
    Gauss points (on the rod of scenarios/rods/tapered.toml, EI 9.4 : 1, the first two
    frequencies within 5e-7 of those with 4 times the pieces). From the clamp's two free
    states (bending moment, shear) the free end's moment and shear form a 2 x 2 matrix whose
    determinant vanishes at a natural frequency; its sign changes are found on a grid of
    x = (omega^2 rho A_m / EI_m)^(1/4) L (the length-weighted means: a uniform rod's beta L)
    with steps of 0.05 and refined by brentq.
    """
    from scipy.linalg import expm
    from scipy.optimize import brentq

    gauss = np.array([0.5 - np.sqrt(3) / 6, 0.5 + np.sqrt(3) / 6])
    pieces = []  # (length, (EI, rho A) at the two Gauss points)
    for a, b, sec in zip(rod.section_bounds[:-1], rod.section_bounds[1:], rod.sections,
                         strict=True):
        k = _TAPER_PIECES if sec.tapered else 1
        h = (b - a) / k
        for x in a + h * (np.arange(k)[:, None] + gauss[None, :]):
            pieces.append((h, [(float(rod.bending_stiffness_at(xi)),
                                float(rod.mass_per_length_at(xi))) for xi in x]))
    length = rod.length
    ei_m = sum(h * (p[0][0] + p[1][0]) / 2 for h, p in pieces) / length
    mu_m = sum(h * (p[0][1] + p[1][1]) / 2 for h, p in pieces) / length

    def system(ei: float, mu: float, w2: float) -> np.ndarray:
        a = np.zeros((4, 4))
        a[0, 1], a[1, 2], a[2, 3], a[3, 0] = 1.0, 1.0 / ei, 1.0, mu * w2
        return a

    def det(x: float) -> float:
        w2 = (x / length) ** 4 * ei_m / mu_m  # omega^2
        t = np.eye(4)
        for h, ((ei1, mu1), (ei2, mu2)) in pieces:
            a1, a2 = system(ei1, mu1, w2), system(ei2, mu2, w2)
            omega = h * (a1 + a2) / 2 + np.sqrt(3) * h**2 / 12 * (a2 @ a1 - a1 @ a2)
            t = expm(omega) @ t
        end = t[2:, 2:]  # moment and shear at the free end from those at the clamp
        return float(np.linalg.det(end) / max(np.abs(end).max() ** 2, 1e-300))

    roots, x, step = [], 0.3, 0.05
    d = det(x)
    while len(roots) < modes:
        x_next = x + step
        d_next = det(x_next)
        if d * d_next < 0:
            roots.append(brentq(det, x, x_next, xtol=1e-13))
        x, d = x_next, d_next
    x = np.array(roots)
    return x**2 / (2 * np.pi * length**2) * np.sqrt(ei_m / mu_m)


@dataclass(frozen=True)
class Damping:
    """Stiffness-proportional (Rayleigh beta) material damping, set by a damping ratio.

    The damping moment is beta times the rate of the section moment,
    beta diag(GJ, EI, EI) d kappa / dt (material frame), beta = 2 zeta / omega_ref =
    zeta / (pi f_ref): the bending mode of frequency `frequency` has the damping ratio
    `ratio`, and in small vibrations bending mode i has zeta_i = ratio f_i / frequency (no
    mass-proportional part; axial and shear strains undamped).

    Parameters
    ----------
    ratio : float
        Damping ratio zeta at `frequency`, in [0, 1).
    frequency : float, optional
        Reference frequency f_ref [Hz]; default the rod's first Euler-Bernoulli bending
        frequency (`bending_frequencies`).
    """

    ratio: float
    frequency: float | None = None

    def __post_init__(self) -> None:
        r = self.ratio
        if isinstance(r, bool) or not isinstance(r, int | float | np.floating) \
                or not 0.0 <= r < 1.0:
            raise ValueError(f"ratio: expected a damping ratio in [0, 1), got {r!r}")
        f = self.frequency
        if f is not None and (isinstance(f, bool) or not isinstance(f, int | float | np.floating)
                              or not np.isfinite(f) or f <= 0):
            raise ValueError(f"frequency: expected a finite number > 0 [Hz] or None, got {f!r}")

    def reference_frequency(self, rod: Rod) -> float:
        """f_ref [Hz]: `frequency`, or the rod's first bending frequency."""
        if self.frequency is not None:
            return float(self.frequency)
        return float(bending_frequencies(rod, 1)[0])

    def coefficient(self, rod: Rod) -> float:
        """The factor beta = zeta / (pi f_ref) [s] of the stiffness matrix."""
        return float(self.ratio) / (np.pi * self.reference_frequency(rod))


NO_DAMPING = Damping(0.0)


@dataclass(frozen=True, eq=False)
class DynamicResult:
    """The rod's motion at the output times (world frame, SI units, docs/conventions.md).

    Attributes
    ----------
    rod : Rod
    times : ndarray, shape (n_t,)
        Output times [s].
    s : ndarray, shape (m,)
        Material arc lengths of `positions` and `frames` [m].
    positions : ndarray, shape (n_t, m, 3)
        Centreline points p(s, t) [m] (the elements' constant-strain arcs between nodes).
    frames : ndarray, shape (n_t, m, 3, 3)
        Material frames, columns (d1, d2, d3), d1 the tangent.
    tip_wrench : ndarray, shape (n_t, 6)
        The applied tip wrench (fx, fy, fz, mx, my, mz), the moment about the tip [N, N m].
    knot_s : ndarray, shape (k,)
        Material arc length of the element nodes [m].
    knot_positions : ndarray, shape (n_t, k, 3)
        Node positions [m].
    knot_frames : ndarray, shape (n_t, k, 3, 3)
        Node frames (columns d1, d2, d3).
    knot_velocities : ndarray, shape (n_t, k, 3)
        Node velocities [m/s].
    gravity : ndarray, shape (3,)
        Gravitational acceleration [m/s^2].
    settings : dict
        What defines the simulation: elements, damping (ratio, reference frequency, beta),
        integrator, spectral radius, time step, Newton tolerance.
    info : dict
        Diagnostics: steps (as planned: each output interval cut into equal steps of at most
        the time step; a step whose Newton iteration fails is cut further, uncounted),
        Newton iterations, seconds (initial state, integration, total).
    """

    rod: Rod
    times: np.ndarray
    s: np.ndarray
    positions: np.ndarray
    frames: np.ndarray
    tip_wrench: np.ndarray
    knot_s: np.ndarray
    knot_positions: np.ndarray
    knot_frames: np.ndarray
    knot_velocities: np.ndarray
    gravity: np.ndarray
    settings: dict = field(default_factory=dict)
    info: dict = field(default_factory=dict)

    @property
    def tip_position(self) -> np.ndarray:
        """p(L, t) [m], shape (n_t, 3)."""
        return self.knot_positions[:, -1].copy()

    @property
    def tip_velocity(self) -> np.ndarray:
        """dp(L, t)/dt [m/s], shape (n_t, 3)."""
        return self.knot_velocities[:, -1].copy()


def _check_times(times: npt.ArrayLike, start_time: float) -> np.ndarray:
    t = np.atleast_1d(np.asarray(times, dtype=float))
    if t.ndim != 1 or len(t) < 1 or not np.all(np.isfinite(t)):
        raise ValueError(f"times: expected a 1-D array of finite output times [s], got shape "
                         f"{t.shape}")
    if np.any(np.diff(t) <= 0):
        raise ValueError(f"times: expected strictly increasing times, got a step of "
                         f"{np.diff(t).min():g} s")
    if t[0] < start_time:
        raise ValueError(f"times: expected times >= start_time = {start_time:g} s, got "
                         f"{t[0]:g} s")
    return t


def _positive(value, name: str, unit: str) -> float:
    if isinstance(value, bool) or not isinstance(value, int | float | np.integer | np.floating) \
            or not np.isfinite(value) or value <= 0:
        raise ValueError(f"{name}: expected a finite number > 0{unit}, got {value!r}")
    return float(value)


def default_time_step(rod: Rod, load: TipLoad) -> float:
    """The default largest time step [s].

    1 / (`STEPS_PER_PERIOD` f_1) with f_1 the rod's first bending frequency, and at most
    1 / (`STEPS_PER_SINE_PERIOD` f) for a sine load of frequency f.
    """
    h = 1.0 / (STEPS_PER_PERIOD * float(bending_frequencies(rod, 1)[0]))
    if load.kind == "sine":
        h = min(h, 1.0 / (STEPS_PER_SINE_PERIOD * load.frequency))
    return h


def modal_frequencies(rod: Rod, count: int = 4, *, elements: int | None = None) -> np.ndarray:
    """The lowest natural frequencies of the Exudyn model of the unloaded clamped rod [Hz].

    Exudyn's `ComputeODE2Eigenvalues` on the straight rod without gravity (the mass and
    stiffness matrices projected on the null space of the clamp's and the Euler parameters'
    constraints); bending frequencies come in pairs (two axes).

    Parameters
    ----------
    rod : Rod
    count : int
        How many frequencies, lowest first.
    elements : int, optional
        Element count (default `DEFAULT_ELEMENTS`).

    Returns
    -------
    ndarray, shape (count,)
        Frequencies [Hz], ascending.
    """
    from sim._exudyn_rod import DEFAULT_ELEMENTS, _Model

    if not isinstance(rod, Rod):
        raise ValueError(f"rod: expected a rodload.Rod, got {type(rod).__name__}")
    n = _elements(elements, DEFAULT_ELEMENTS)
    if isinstance(count, bool) or not isinstance(count, int | np.integer) or count < 1:
        raise ValueError(f"count: expected a whole number >= 1, got {count!r}")
    model = _Model(rod, n, np.zeros(3), np.eye(3), False, _imperfections(rod))
    freqs, _ = model.mbs.ComputeODE2Eigenvalues(convert2Frequencies=True)
    freqs = np.sort(np.asarray(freqs))
    if count > len(freqs):
        raise ValueError(f"count: expected at most {len(freqs)} frequencies for {n} elements, "
                         f"got {count}")
    return freqs[:count]


def _imperfections(rod: Rod):
    """The Exudyn model's `Imperfections` of `rod`: a uniform rod's natural curvature.

    A rod of sections carries its sections' own (`sim._exudyn_rod._reference_strains`).
    """
    from sim._exudyn_rod import Imperfections

    return Imperfections(natural_curvature=rod.natural_curvature if rod.uniform
                         else (0.0, 0.0))


def _elements(elements, default: int) -> int:
    if elements is None:
        return default
    if isinstance(elements, bool) or not isinstance(elements, int | np.integer) or elements < 1:
        raise ValueError(f"elements: expected a whole number >= 1, got {elements!r}")
    return int(elements)


def _add_curvature_dampers(mbs, rod: Rod, knot_s: np.ndarray, beta: float) -> None:
    """Kelvin-Voigt damping of every element's curvature: beta diag(GJ, EI, EI) d kappa / dt.

    A rotational damper beta diag(GJ, EI, EI) / l_e on the relative angular velocity of the
    element's nodes (in the first node's material frame), no stiffness, GJ and EI those of
    the element (its section's at its midpoint, as `sim._exudyn_rod._section`); the nodes
    at the arc lengths `knot_s` (k,) [m] are numbered 0 ... k - 1 along the rod (as `_Model`
    adds them).
    """
    import exudyn.itemInterface as eii

    markers = [mbs.AddMarker(eii.MarkerNodeRigid(nodeNumber=i)) for i in range(len(knot_s))]
    for i, (a, b) in enumerate(zip(markers[:-1], markers[1:], strict=True)):
        le, mid = knot_s[i + 1] - knot_s[i], 0.5 * (knot_s[i] + knot_s[i + 1])
        gj, ei = float(rod.torsional_stiffness_at(mid)), float(rod.bending_stiffness_at(mid))
        damping = np.diag([0.0, 0.0, 0.0, *(beta / le * np.array([gj, ei, ei]))]).tolist()
        mbs.AddObject(eii.ObjectConnectorRigidBodySpringDamper(
            markerNumbers=[a, b], stiffness=np.zeros((6, 6)).tolist(), damping=damping))


def simulate_dynamic(rod: Rod, load: TipLoad, times: npt.ArrayLike, *,
                     damping: Damping = NO_DAMPING, gravity: npt.ArrayLike = (0, 0, -9.81),
                     s: npt.ArrayLike | None = None, elements: int | None = None,
                     time_step: float | None = None,
                     spectral_radius: float = DEFAULT_SPECTRAL_RADIUS,
                     start_time: float = 0.0, clamp_position: npt.ArrayLike = (0, 0, 0),
                     clamp_rotation: npt.ArrayLike | None = None) -> DynamicResult:
    """The motion of a clamped rod under a time-varying dead tip wrench and self-weight.

    The rod starts at rest at `start_time` in the static equilibrium (the same mesh, plain
    elements) of the load's wrench at that time and self-weight; Exudyn's generalized-alpha
    integrator then advances it with a constant step (each interval between output times cut
    into equal steps no longer than `time_step`), Newton's method (modified, tolerance 1e-8)
    in every step.

    Parameters
    ----------
    rod : Rod
        Geometry and material [SI]; a `natural_curvature` is the elements' stress-free arc.
    load : TipLoad
        The tip wrench as a function of time (world frame, the moment about the tip) [N, N m].
    times : array_like, shape (n_t,)
        Strictly increasing output times [s], >= `start_time`.
    damping : Damping
        Stiffness-proportional material damping (default none).
    gravity : array_like, shape (3,)
        Gravitational acceleration, world frame [m/s^2]; self-weight rho A g per length.
    s : array_like, shape (m,), optional
        Material arc lengths of the output centreline [m] in [0, L]; default the nodes.
    elements : int, optional
        Element count (default `DEFAULT_ELEMENTS`, as the static solver); on a rod of
        sections the mesh of `sim._exudyn_rod.element_knots` (a node on every section
        boundary; `elements` when it is a multiple of 4 and the sections at most 4).
    time_step : float, optional
        Largest time step [s]; default `default_time_step` (400 steps per first-mode period,
        at least 40 per period of a sine load).
    spectral_radius : float
        Generalized-alpha's spectral radius at infinite frequency rho_inf, in [0, 1) (1, the
        trapezoidal rule, is not stable with the clamp's index-3 constraints).
    start_time : float
        Time at which the rod is at rest in equilibrium [s].
    clamp_position : array_like, shape (3,)
        Clamp point p(0), world frame [m].
    clamp_rotation : array_like, shape (3, 3), optional
        Clamp frame (columns d1, d2, d3 at s = 0); default identity (rod along +x).

    Returns
    -------
    DynamicResult

    Raises
    ------
    ValueError
        On bad input (the message says what was expected and what came).
    SolverDidNotConverge
        If the initial static solve or a time step fails (with the time reached).
    """
    import exudyn as exu

    from sim._exudyn_rod import _COARSEST, DEFAULT_ELEMENTS, _Model, element_knots, solve_exudyn

    if not isinstance(rod, Rod):
        raise ValueError(f"rod: expected a rodload.Rod, got {type(rod).__name__}")
    if not isinstance(load, TipLoad):
        raise ValueError(f"load: expected a sim.TipLoad, got {type(load).__name__}")
    if not isinstance(damping, Damping):
        raise ValueError(f"damping: expected a sim.Damping, got {type(damping).__name__}")
    if isinstance(start_time, bool) or not isinstance(
            start_time, int | float | np.integer | np.floating) or not np.isfinite(start_time):
        raise ValueError(f"start_time: expected a finite number [s], got {start_time!r}")
    start_time = float(start_time)
    times = _check_times(times, start_time)
    gravity = vector3(gravity, "gravity", " [m/s^2]")
    clamp_position = vector3(clamp_position, "clamp_position", " [m]")
    clamp_rotation = _rotation(clamp_rotation)
    n = _elements(elements, DEFAULT_ELEMENTS)
    h_max = default_time_step(rod, load) if time_step is None else _positive(
        time_step, "time_step", " [s]")
    if isinstance(spectral_radius, bool) or not isinstance(
            spectral_radius, int | float | np.floating) or not 0.0 <= spectral_radius < 1.0:
        raise ValueError(f"spectral_radius: expected a number in [0, 1), got "
                         f"{spectral_radius!r}")
    # uniform, or with a node on every section boundary (as `_Model` builds it)
    knot_s = element_knots(rod, n, _COARSEST)
    s_out = knot_s.copy() if s is None else np.atleast_1d(np.asarray(s, dtype=float))
    if s_out.ndim != 1 or not np.all(np.isfinite(s_out)) or np.any(s_out < 0) \
            or np.any(s_out > rod.length * (1 + 1e-12)):
        raise ValueError(f"s: expected a 1-D array of arc lengths in [0, {rod.length}] m, got "
                         f"{np.asarray(s)!r}")
    s_out = np.clip(s_out, 0.0, rod.length)
    beta = damping.coefficient(rod)
    imperfections = _imperfections(rod)

    t_begin = time.perf_counter()
    model = _Model(rod, n, clamp_position, clamp_rotation, True, imperfections)
    assert np.array_equal(model.s, knot_s)
    mbs = model.mbs
    if beta > 0:
        _add_curvature_dampers(mbs, rod, knot_s, beta)
        mbs.Assemble()
    force0, moment0 = (np.asarray(v) for v in load.wrench_at(start_time))
    if force0.any() or moment0.any() or gravity.any() or rod.naturally_curved:
        eq = solve_exudyn(rod, force0, moment0, gravity, n, clamp_position, clamp_rotation,
                          False, imperfections)
        same_mesh = len(eq.knot_s) == len(knot_s) and np.allclose(eq.knot_s, knot_s,
                                                                   rtol=0, atol=1e-12)
        start = (eq.knot_positions, eq.knot_frames) if same_mesh else eq.poses(knot_s)
    else:
        start = model.ref_pos, np.tile(clamp_rotation, (len(knot_s), 1, 1))
    if not model.solve(force0, moment0, gravity, *start):  # the same equilibrium, this model
        raise SolverDidNotConverge("Exudyn static solve of the initial state did not converge",
                                   0.0)
    q0 = mbs.systemData.GetODE2Coordinates()
    t_static = time.perf_counter() - t_begin

    cache: dict = {}

    def wrench(t: float) -> tuple[list[float], list[float]]:
        if cache.get("t") != t:
            cache["t"], cache["w"] = t, load.wrench_at(t)
        return cache["w"]

    mbs.SetLoadParameter(model.force, "loadVectorUserFunction", lambda m, t, v: wrench(t)[0])
    mbs.SetLoadParameter(model.torque, "loadVectorUserFunction", lambda m, t, v: wrench(t)[1])
    for w in model.weights:
        mbs.SetLoadParameter(w, "loadVector", gravity.tolist())
    mbs.Assemble()
    initial = exu.ConfigurationType.Initial
    mbs.systemData.SetODE2Coordinates(q0, configuration=initial)
    mbs.systemData.SetODE2Coordinates_t([0.0] * len(q0), configuration=initial)

    settings = exu.SimulationSettings()
    settings.solution.file.write = False
    settings.solution.sensors.active = False
    settings.linearSolver.solverType = exu.LinearSolverType.EigenSparse
    ti = settings.timeIntegration
    ti.verboseMode = 0
    ti.startTime = start_time
    ti.endTime = float(times[-1])
    ti.numberOfSteps = max(1, int(np.ceil((times[-1] - start_time) / h_max - 1e-9)))
    # Exudyn's constant-step mode does not restart cleanly at a new end time; the adaptive
    # mode keeps the step we set (it cuts a step only when Newton fails, then grows it back
    # to at most (endTime - startTime) / numberOfSteps)
    ti.adaptiveStep = True
    ti.generalizedAlpha.spectralRadius = float(spectral_radius)
    ti.generalizedAlpha.computeInitialAccelerations = True
    ti.newton.relativeTolerance = _NEWTON_TOLERANCE
    ti.newton.absoluteTolerance = _NEWTON_TOLERANCE

    k = len(knot_s)
    n_t = len(times)
    knot_p = np.empty((n_t, k, 3))
    knot_r = np.empty((n_t, k, 3, 3))
    knot_v = np.empty((n_t, k, 3))
    solver = exu.MainSolverImplicitSecondOrder()
    t_integrate = time.perf_counter()
    steps = 0
    now = start_time
    if not solver.InitializeSolver(mbs, settings):
        raise SolverDidNotConverge("Exudyn dynamic solver did not initialise", 0.0)
    try:
        for i, t_out in enumerate(times):
            if t_out > now:
                m = max(1, int(np.ceil((t_out - now) / h_max - 1e-9)))
                solver.it.currentStepSize = (t_out - now) / m
                solver.it.endTime = float(t_out)
                if not solver.SolveSteps(mbs, settings):
                    raise SolverDidNotConverge(
                        f"Exudyn time integration did not converge: reached t = "
                        f"{solver.it.currentTime:.6g} s of {times[-1]:.6g} s",
                        (solver.it.currentTime - start_time) / (times[-1] - start_time))
                steps += m
                now = float(t_out)
            knot_p[i], knot_r[i] = model.state()
            v = np.asarray(mbs.systemData.GetODE2Coordinates_t()).reshape(-1, 7)
            knot_v[i] = v[:, :3]
    finally:
        solver.FinalizeSolver(mbs, settings)
    t_end = time.perf_counter()

    positions = np.empty((n_t, len(s_out), 3))
    frames = np.empty((n_t, len(s_out), 3, 3))
    for i in range(n_t):
        shape = RodEquilibrium(rod=rod, force=np.zeros(3), moment=np.zeros(3), gravity=gravity,
                               solver="exudyn", knot_s=knot_s, knot_positions=knot_p[i],
                               knot_frames=knot_r[i])
        positions[i], frames[i] = shape.poses(s_out)
    ref_f = damping.reference_frequency(rod)
    return DynamicResult(
        rod=rod, times=times, s=s_out, positions=positions, frames=frames,
        tip_wrench=load.wrench(times), knot_s=knot_s, knot_positions=knot_p,
        knot_frames=knot_r, knot_velocities=knot_v, gravity=gravity,
        settings={"elements": k - 1, "element": "ObjectBeamGeometricallyExact",
                  "damping": {"model": "stiffness-proportional, curvature rates",
                              "ratio": float(damping.ratio), "reference_frequency": ref_f,
                              "beta": beta},
                  "integrator": "generalized-alpha (Exudyn, index-3 constraints)",
                  "spectral_radius": float(spectral_radius), "time_step": h_max,
                  "newton_tolerance": _NEWTON_TOLERANCE, "start_time": start_time},
        info={"steps": steps, "newton_iterations": int(solver.it.newtonStepsCount),
              "seconds_static": t_static, "seconds_integration": t_end - t_integrate,
              "seconds": t_end - t_begin})
