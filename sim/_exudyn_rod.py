"""Static Exudyn model of a clamped rod: geometrically exact (Simo-Reissner) beam elements.

ObjectBeamGeometricallyExact elements (constant strain per element) between NodeRigidBodyEP
nodes; the first node clamped to the ground by a generic joint fixing all six axes; dead tip
force and tip moment (global frame) on the last node; self-weight by LoadMassProportional on
every element; axial, shear, torsional and bending stiffness diag(EA, GA, GA, GJ, EI, EI).
On a rod of sections each element takes its section's values at its midpoint (a taper:
piecewise constant, an O(h^2) error like the elements' own) and every section boundary is
a node (`element_knots`).
Each static solve is Exudyn's Newton method with the sparse linear solver (console output
silenced) under the full load of its step, started from a predicted shape:

* load path: adaptive continuation in the load fraction on the coarsest mesh of a halving
  sequence; the start of each step is the linear extrapolation of the last two equilibria in
  strain space (element curvatures and stretches, rebuilt into node poses), which is much
  closer to the path than Exudyn's own load steps (they restart Newton from the previous
  shape and need tiny steps on a slender rod);
* refinement: each finer mesh starts from the coarser equilibrium (its arc field at the new
  nodes) under the full load, falling back on its own continuation if that fails;
* optionally the two finest meshes are Richardson-extrapolated.
"""

from __future__ import annotations

import threading
import time
from dataclasses import dataclass

import numpy as np

from rodload import Rod
from sim._equilibrium import (
    RodEquilibrium,
    _exp_and_integral,
    arc_strains,
    knots_from_strains,
    rotation_log,
)
from sim._solver_common import SolverDidNotConverge, load_size

DEFAULT_ELEMENTS = 32
"""Default element count, from the convergence study in docs/simulator.md: plain elements meet
0.1 % of L over the paper's load range from 32 on; with the default Richardson extrapolation
(32 and 16 elements) the error is below 5e-5 L there."""

_NEWTON_TOLERANCE = 1e-8
_MAX_NEWTON = 15
_MIN_STEP = 1e-4
_FIRST_STEP = 0.5  # [rad] of dimensionless load in the first continuation step
_COARSEST = 4  # elements of the mesh that follows the load path
_DENSE_UP_TO = 8  # elements; EigenDense up to here, EigenSparse above
_FAST = 6  # Newton iterations of a step below which the next step doubles


def _section(rod: Rod, s: float):
    """Exudyn's beam section of `rod` at arc length s [m] (an element's midpoint)."""
    import exudyn as exu

    section = exu.BeamSection()
    ea, ga = float(rod.axial_stiffness_at(s)), float(rod.shear_stiffness_at(s))
    gj, ei = float(rod.torsional_stiffness_at(s)), float(rod.bending_stiffness_at(s))
    section.stiffnessMatrix = np.diag([ea, ga, ga, gj, ei, ei])
    section.massPerLength = float(rod.mass_per_length_at(s))
    rho = float(rod.density_at(s))
    i2, j = float(rod.second_moment_at(s)), float(rod.polar_moment_at(s))
    section.inertia = np.diag([rho * j, rho * i2, rho * i2])
    return section


def element_knots(rod: Rod, elements: int, coarsest: int) -> np.ndarray:
    """Node arc lengths of a mesh of about `elements` elements, shape (elements + 1,) [m].

    Uniform on a uniform rod. On a rod of sections every section boundary is a node: the
    coarsest mesh of the halving sequence (`coarsest` elements) shares them out by length,
    at least one a section (largest remainders), and each finer mesh halves its elements,
    so that the meshes nest (Richardson).
    """
    if len(rod.sections) == 1:
        return np.linspace(0.0, rod.length, elements + 1)
    bounds = rod.section_bounds
    lengths = np.diff(bounds)
    n_sec = len(lengths)
    base = max(coarsest, n_sec)
    ideal = base * lengths / rod.length
    counts = np.maximum(1, np.floor(ideal).astype(int))
    while counts.sum() < base:
        counts[np.argmax(ideal - counts)] += 1
    while counts.sum() > base:
        k = np.argmax(np.where(counts > 1, counts - ideal, -np.inf))
        counts[k] -= 1
    counts = counts * max(1, elements // coarsest)
    s = np.concatenate([np.linspace(a, b, c + 1)[:-1]
                        for a, b, c in zip(bounds[:-1], bounds[1:], counts, strict=True)]
                       + [[rod.length]])
    return s


def _ep_from_matrix(r: np.ndarray) -> np.ndarray:
    """Euler parameters (e0 scalar first), shape (n, 4), of rotation matrices (n, 3, 3)."""
    tr = np.trace(r, axis1=1, axis2=2)
    cand = np.stack([1 + tr, 1 + 2 * r[:, 0, 0] - tr, 1 + 2 * r[:, 1, 1] - tr,
                     1 + 2 * r[:, 2, 2] - tr], axis=1)
    q = np.empty((len(r), 4))
    for k, (m, i) in enumerate(zip(r, np.argmax(cand, axis=1), strict=True)):
        c = 0.5 * np.sqrt(cand[k, i])  # Shepperd's method: divide by the largest component
        d = 4 * c
        if i == 0:
            q[k] = [c, (m[2, 1] - m[1, 2]) / d, (m[0, 2] - m[2, 0]) / d, (m[1, 0] - m[0, 1]) / d]
        elif i == 1:
            q[k] = [(m[2, 1] - m[1, 2]) / d, c, (m[0, 1] + m[1, 0]) / d, (m[0, 2] + m[2, 0]) / d]
        elif i == 2:
            q[k] = [(m[0, 2] - m[2, 0]) / d, (m[0, 1] + m[1, 0]) / d, c, (m[1, 2] + m[2, 1]) / d]
        else:
            q[k] = [(m[1, 0] - m[0, 1]) / d, (m[0, 2] + m[2, 0]) / d, (m[1, 2] + m[2, 1]) / d, c]
    return q


def _matrix_from_ep(q: np.ndarray) -> np.ndarray:
    """Rotation matrices (n, 3, 3) of Euler parameters (n, 4), normalised first."""
    q = q / np.linalg.norm(q, axis=1, keepdims=True)
    w, x, y, z = q.T
    return np.stack([
        np.stack([1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)], -1),
        np.stack([2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)], -1),
        np.stack([2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)], -1),
    ], axis=1)


@dataclass(frozen=True)
class Imperfections:
    """What a laboratory's rod model leaves out (all off by default; the model-mismatch study).

    Attributes
    ----------
    natural_curvature : tuple of 2 floats
        Curvature of the unloaded rod about its material axes d2 and d3 [1/m]: the stress-free
        rod is the circular arc from the clamp with material curvature (0, k2, k3) and no twist.
        In the Exudyn model it is the elements' reference configuration (the initial nodes).
    mid_force : tuple of 3 floats
        A dead point force at mid-length (s = L/2), world frame [N].
    clamp_stiffness : float or None
        Rotational stiffness of the clamp [N m/rad], the same about every axis (a spring
        between the clamp frame and the rod's first node, whose position stays fixed); None
        is a rigid clamp.
    """

    natural_curvature: tuple = (0.0, 0.0)
    mid_force: tuple = (0.0, 0.0, 0.0)
    clamp_stiffness: float | None = None

    @property
    def any(self) -> bool:
        """Whether any imperfection is on."""
        return (any(self.natural_curvature) or any(self.mid_force)
                or self.clamp_stiffness is not None)

    def reference_strains(self, elements: int) -> np.ndarray:
        """Material curvature of every element of the unloaded rod, shape (elements, 3)."""
        return np.tile([0.0, *self.natural_curvature], (elements, 1))


def _reference_strains(rod: Rod, s: np.ndarray, imperfections: Imperfections) -> np.ndarray:
    """The elements' unloaded material curvature, shape (elements, 3).

    The imperfections' on a uniform rod, each section's `natural_curvature` on a rod of
    sections.
    """
    if len(rod.sections) == 1:
        return imperfections.reference_strains(len(s) - 1)
    k = rod.section_index(0.5 * (s[:-1] + s[1:]))
    return np.array([[0.0, *rod.sections[i].natural_curvature] for i in k])


PERFECT = Imperfections()


class _Model:
    """An Exudyn rod model whose loads and Newton start are set before each static solve."""

    def __init__(self, rod: Rod, elements: int, clamp_position: np.ndarray,
                 clamp_rotation: np.ndarray, weight: bool,
                 imperfections: Imperfections = PERFECT, coarsest: int = _COARSEST) -> None:
        import exudyn as exu
        import exudyn.itemInterface as eii

        exu.config.printToConsole = False
        self.exu = exu
        self.sc = exu.SystemContainer()
        mbs = self.mbs = self.sc.AddSystem()
        self.s = element_knots(rod, elements, coarsest)
        elements = len(self.s) - 1
        # the stress-free configuration: straight along d1, or the natural arc
        self.kappa0 = _reference_strains(rod, self.s, imperfections)
        self.ref_pos, ref_frames = knots_from_strains(self.s, clamp_position, clamp_rotation,
                                                      self.kappa0,
                                                      np.tile([1.0, 0.0, 0.0], (elements, 1)))
        self.ep_ref = _ep_from_matrix(ref_frames)
        for i in range(1, len(self.ep_ref)):  # continuous signs along the rod
            if self.ep_ref[i] @ self.ep_ref[i - 1] < 0:
                self.ep_ref[i] *= -1
        uniform = rod.uniform
        section = _section(rod, 0.0) if uniform else None
        nodes = [mbs.AddNode(eii.NodeRigidBodyEP(referenceCoordinates=list(p) + list(e)))
                 for p, e in zip(self.ref_pos, self.ep_ref, strict=True)]
        elems = [mbs.AddObject(eii.ObjectBeamGeometricallyExact(
            nodeNumbers=[nodes[i], nodes[i + 1]], length=float(self.s[i + 1] - self.s[i]),
            sectionData=section if uniform else _section(rod, 0.5 * (self.s[i] + self.s[i + 1]))))
            for i in range(elements)]
        self.elements = elems  # object numbers, for reading element outputs
        ground = mbs.AddObject(eii.ObjectGround())
        # the clamp frame as marker 0's local frame on the ground; node 0 starts in that frame
        m_ground = mbs.AddMarker(eii.MarkerBodyRigid(bodyNumber=ground, localHT=exu.HT(
            rotation=clamp_rotation, translation=clamp_position)))
        m_clamp = mbs.AddMarker(eii.MarkerNodeRigid(nodeNumber=nodes[0]))
        if imperfections.clamp_stiffness is None:
            mbs.AddObject(eii.GenericJoint(markerNumbers=[m_ground, m_clamp],
                                           constrainedAxes=[1] * 6))
        else:  # the position fixed, the rotation held by a spring of equal axes
            k = float(imperfections.clamp_stiffness)
            mbs.AddObject(eii.GenericJoint(markerNumbers=[m_ground, m_clamp],
                                           constrainedAxes=[1, 1, 1, 0, 0, 0]))
            mbs.AddObject(eii.ObjectConnectorRigidBodySpringDamper(
                markerNumbers=[m_ground, m_clamp],
                stiffness=np.diag([0.0, 0.0, 0.0, k, k, k]).tolist(),
                damping=np.zeros((6, 6)).tolist()))
        m_tip = mbs.AddMarker(eii.MarkerNodeRigid(nodeNumber=nodes[-1]))
        # dead loads in the global frame; their vectors are set per solve
        self.force = mbs.AddLoad(eii.LoadForceVector(markerNumber=m_tip, loadVector=[0, 0, 0]))
        self.torque = mbs.AddLoad(eii.LoadTorqueVector(markerNumber=m_tip,
                                                       loadVector=[0, 0, 0]))
        self.mid_force = None
        if any(imperfections.mid_force):
            if elements % 2:
                raise ValueError(f"mid_force: expected an even element count (a node at "
                                 f"L/2), got {elements} elements")
            m_mid = mbs.AddMarker(eii.MarkerNodeRigid(nodeNumber=nodes[elements // 2]))
            self.mid_force = mbs.AddLoad(eii.LoadForceVector(markerNumber=m_mid,
                                                             loadVector=[0, 0, 0]))
        self.imperfections = imperfections
        self.weights = []
        if weight:
            for e in elems:
                m_mass = mbs.AddMarker(eii.MarkerBodyMass(bodyNumber=e))
                self.weights.append(mbs.AddLoad(eii.LoadMassProportional(
                    markerNumber=m_mass, loadVector=[0, 0, 0])))
        mbs.Assemble()
        settings = self.settings = exu.SimulationSettings()
        settings.solution.file.write = False
        settings.solution.sensors.active = False
        # dense LU is 2-3 times faster on the small load-path meshes, sparse from 16 on
        settings.linearSolver.solverType = (exu.LinearSolverType.EigenDense
                                            if elements <= _DENSE_UP_TO
                                            else exu.LinearSolverType.EigenSparse)
        settings.linearSolver.reuseAnalyzedPattern = True
        st = settings.staticSolver
        st.verboseMode = 0
        st.useLoadFactor = False  # the full load of the step, from the start we give
        st.numberOfLoadSteps = 1
        st.adaptiveStep = False
        st.newton.maxIterations = _MAX_NEWTON
        st.newton.relativeTolerance = _NEWTON_TOLERANCE
        st.newton.absoluteTolerance = _NEWTON_TOLERANCE
        self.iterations = 0
        self.solves = 0

    def solve(self, force, moment, gravity, positions, frames, fraction: float = 1.0) -> bool:
        """Static solve under these loads from the node poses (k, 3), (k, 3, 3).

        `fraction` scales the imperfections' mid-length force with the tip loads (the load
        path's parameter).
        """
        mbs, exu = self.mbs, self.exu
        mbs.SetLoadParameter(self.force, "loadVector", list(force))
        mbs.SetLoadParameter(self.torque, "loadVector", list(moment))
        if self.mid_force is not None:
            mbs.SetLoadParameter(self.mid_force, "loadVector",
                                 [fraction * f for f in self.imperfections.mid_force])
        for load in self.weights:
            mbs.SetLoadParameter(load, "loadVector", list(gravity))
        ep = _ep_from_matrix(frames)
        ep[np.einsum("ij,ij->i", ep, self.ep_ref) < 0] *= -1  # either sign: the same rotation
        q = np.hstack([positions - self.ref_pos, ep - self.ep_ref]).ravel()
        mbs.systemData.SetODE2Coordinates(q.tolist(), configuration=exu.ConfigurationType.Initial)
        self.solves += 1
        solver = exu.MainSolverStatic()  # directly: no error report on a failed step
        try:
            ok = bool(solver.SolveSystem(mbs, self.settings))
        except (exu.SolverError, RuntimeError):
            ok = False
        self.iterations += int(solver.it.newtonStepsCount)
        return ok

    def state(self) -> tuple[np.ndarray, np.ndarray]:
        """Node positions (k, 3) and frames (k, 3, 3) of the last solve."""
        q = np.asarray(self.mbs.systemData.GetODE2Coordinates()).reshape(-1, 7)
        return self.ref_pos + q[:, :3], _matrix_from_ep(self.ep_ref + q[:, 3:])


_MODELS = threading.local()  # per thread: built models, reused across solves
_MAX_MODELS = 8


def _model(rod: Rod, elements: int, clamp_position: np.ndarray, clamp_rotation: np.ndarray,
           weight: bool, imperfections: Imperfections = PERFECT,
           coarsest: int = _COARSEST) -> _Model:
    """A built model for these fixed inputs, reused when the same rod is solved again."""
    models = getattr(_MODELS, "models", None)
    if models is None:
        models = _MODELS.models = {}
    key = (rod, elements, tuple(clamp_position), tuple(clamp_rotation.ravel()), weight,
           imperfections, coarsest)
    model = models.pop(key, None)
    if model is None:
        model = _Model(rod, elements, clamp_position, clamp_rotation, weight, imperfections,
                       coarsest)
    models[key] = model  # most recently used last
    while len(models) > _MAX_MODELS:
        models.pop(next(iter(models)))
    model.iterations = model.solves = 0
    return model


def _continuation(model: _Model, size: float, force, moment, gravity):
    """Follow the load path from the straight rod; returns the final node poses."""
    s = model.s
    straight = (model.kappa0, np.tile([1.0, 0.0, 0.0], (len(s) - 1, 1)))  # the unloaded rod
    history = [(0.0, *straight)]
    position0, frame0 = model.ref_pos[0], _matrix_from_ep(model.ep_ref[:1])[0]
    lam, step = 0.0, min(1.0, _FIRST_STEP / max(size, 1e-300))
    while lam < 1.0:
        target = min(1.0, lam + step)
        if len(history) >= 2:  # linear extrapolation in strain space
            (la, ka, ga), (lb, kb, gb) = history[-2], history[-1]
            t = (target - lb) / (lb - la)
            kappa, stretch = kb + t * (kb - ka), gb + t * (gb - ga)
        else:
            kappa, stretch = straight
        start = knots_from_strains(s, position0, frame0, kappa, stretch)
        before = model.iterations
        if model.solve(target * force, target * moment, target * gravity, *start,
                       fraction=target):
            p, r = model.state()
            history = [history[-1], (target, *arc_strains(s, p, r))]
            lam = target
            used = model.iterations - before
            step *= 2.0 if used <= _FAST else (1.0 if used <= 7 else 0.5)
        else:
            step /= 4
            if step < _MIN_STEP:
                raise SolverDidNotConverge(
                    f"Exudyn static solve did not converge: reached load fraction {lam:.4g} "
                    f"of 1 ({len(s) - 1} elements, step below {_MIN_STEP})", lam)
    return model.state()


def solve_exudyn(rod: Rod, force: np.ndarray, moment: np.ndarray, gravity: np.ndarray,
                 elements: int, clamp_position: np.ndarray, clamp_rotation: np.ndarray,
                 richardson: bool = False,
                 imperfections: Imperfections = PERFECT) -> RodEquilibrium:
    """Solve the static equilibrium with `elements` Exudyn beam elements.

    The load path is followed on the coarsest mesh of the halving sequence `elements`,
    `elements` / 2, ... (>= `_COARSEST`); each finer mesh starts from the coarser equilibrium.
    With `richardson` (and an even `elements` >= 2 `_COARSEST`) the knots are the Richardson
    extrapolation of the last two meshes, which removes the 1/N^2 error term.

    Parameters are as for `sim.solve_rod` (validated there): world frame, SI units;
    `clamp_rotation` (3, 3) maps the rod's reference frame (undeformed along +x) to the world.
    `imperfections` adds what a laboratory's model leaves out (`Imperfections`).

    Raises
    ------
    SolverDidNotConverge
        With the load fraction reached, if the static solver fails.
    """
    t0 = time.perf_counter()
    levels = [elements]
    while levels[-1] % 2 == 0 and levels[-1] // 2 >= _COARSEST:
        levels.append(levels[-1] // 2)
    levels = levels[::-1]
    size = load_size(rod, force + np.asarray(imperfections.mid_force), moment, gravity)
    weight = bool(np.any(gravity))
    coarse = eq = None
    iterations = solves = 0
    seconds = []
    for n in levels:
        t_level = time.perf_counter()
        model = _model(rod, n, clamp_position, clamp_rotation, weight, imperfections,
                       levels[0])
        if eq is not None:
            warm = model.solve(force, moment, gravity, *eq.poses(model.s))
        if eq is None or not warm:
            _continuation(model, size, force, moment, gravity)
        p, r = model.state()
        iterations += model.iterations
        solves += model.solves
        seconds.append(round(time.perf_counter() - t_level, 5))
        coarse, eq = eq, RodEquilibrium(rod=rod, force=force, moment=moment, gravity=gravity,
                                        solver="exudyn", knot_s=model.s, knot_positions=p,
                                        knot_frames=r)
    knots_p, knots_r = eq.knot_positions, eq.knot_frames
    if richardson and coarse is not None:
        knots_p, knots_r = _richardson(eq, coarse)
    info = {"seconds": time.perf_counter() - t0, "levels": levels, "level_seconds": seconds,
            "newton_iterations": iterations, "static_solves": solves}
    return RodEquilibrium(
        rod=rod, force=force, moment=moment, gravity=gravity, solver="exudyn",
        knot_s=eq.knot_s, knot_positions=knots_p, knot_frames=knots_r,
        settings=exudyn_settings(elements, richardson, imperfections), info=info)


def _richardson(fine: RodEquilibrium, coarse: RodEquilibrium) -> tuple[np.ndarray, np.ndarray]:
    """Richardson extrapolation (error ~ 1/N^2) of the fine knots with the coarse mesh.

    At the shared nodes (every other fine node) the correction is (p_fine - p_coarse) / 3 for
    positions and log(R_coarse^T R_fine) / 3 (material frame) for frames, the same
    extrapolation on the rotation group; between them the smooth correction field is
    averaged from the two neighbours.
    """
    dp = (fine.knot_positions[::2] - coarse.knot_positions) / 3
    dr = rotation_log(np.swapaxes(coarse.knot_frames, 1, 2) @ fine.knot_frames[::2]) / 3
    n = len(fine.knot_s)
    corr_p, corr_r = np.empty((n, 3)), np.empty((n, 3))
    corr_p[::2], corr_r[::2] = dp, dr
    corr_p[1::2], corr_r[1::2] = (dp[:-1] + dp[1:]) / 2, (dr[:-1] + dr[1:]) / 2
    step, _ = _exp_and_integral(corr_r, np.ones(n))
    return fine.knot_positions + corr_p, fine.knot_frames @ step


def exudyn_settings(elements: int, richardson: bool = False,
                    imperfections: Imperfections = PERFECT) -> dict:
    """The settings that define an Exudyn solve (part of the cache key).

    The mid-length force and the clamp's stiffness appear only when one is on, so that the
    keys of solves without them stay as they were (the natural curvature is the rod's).
    """
    extrapolate = richardson and elements % 2 == 0 and elements // 2 >= _COARSEST
    return {"elements": int(elements), "richardson": bool(extrapolate),
            "newton_tolerance": _NEWTON_TOLERANCE, "max_newton": _MAX_NEWTON,
            "minimum_step": _MIN_STEP, "first_step": _FIRST_STEP, "coarsest": _COARSEST,
            "node": "NodeRigidBodyEP", "element": "ObjectBeamGeometricallyExact",
            "linear_solver": f"EigenDense up to {_DENSE_UP_TO} elements, EigenSparse above",
            "load_path": "strain-space continuation",
            **({"imperfections": {"mid_force": list(imperfections.mid_force),
                                  "clamp_stiffness": imperfections.clamp_stiffness}}
               if any(imperfections.mid_force) or imperfections.clamp_stiffness is not None
               else {})}
