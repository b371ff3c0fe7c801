"""Static Exudyn model of a clamped rod: geometrically exact (Simo-Reissner) beam elements.

ObjectBeamGeometricallyExact elements (constant strain per element) between NodeRigidBodyEP
nodes; the first node clamped to the ground by a generic joint fixing all six axes; dead tip
force and tip moment (global frame) on the last node; self-weight by LoadMassProportional on
every element. Solved by Exudyn's static solver with adaptive load steps and the sparse
linear solver; console output silenced.
"""

from __future__ import annotations

import time

import numpy as np

from rodload import Rod
from sim._equilibrium import RodEquilibrium

DEFAULT_ELEMENTS = 16
"""Default element count: the smallest power of two that meets 0.1 % of L (docs/simulator.md)."""

_NEWTON_TOLERANCE = 1e-8
_MIN_STEP = 1e-4


class SolverDidNotConverge(RuntimeError):
    """A static solve failed; `load_fraction` is the fraction of the loads it reached."""

    def __init__(self, message: str, load_fraction: float) -> None:
        super().__init__(message)
        self.load_fraction = float(load_fraction)


def load_steps(rod: Rod, force: np.ndarray, moment: np.ndarray, gravity: np.ndarray) -> int:
    """Initial number of load steps from the load's size in the rod's own units.

    The dimensionless load ``|f| L^2 / EI + |m| L / EI + rho A |g| L^3 / EI`` is about the
    tip rotation of a small-deflection solve [rad]; one step for each 0.5 rad, 2 to 20.
    """
    ei = rod.bending_stiffness
    size = (np.linalg.norm(force) * rod.length**2 + np.linalg.norm(moment) * rod.length
            + rod.mass_per_length * np.linalg.norm(gravity) * rod.length**3) / ei
    return int(np.clip(np.ceil(size / 0.5), 2, 20))


def _section(rod: Rod):
    import exudyn as exu

    section = exu.BeamSection()
    ea, ga = rod.axial_stiffness, rod.shear_stiffness
    gj, ei = rod.torsional_stiffness, rod.bending_stiffness
    section.stiffnessMatrix = np.diag([ea, ga, ga, gj, ei, ei])
    section.massPerLength = rod.mass_per_length
    rho = rod.density
    section.inertia = np.diag([rho * rod.polar_moment, rho * rod.second_moment,
                               rho * rod.second_moment])
    return section


def _euler_parameters(r: np.ndarray) -> list[float]:
    from exudyn.rigidBodyUtilities import RotationMatrix2EulerParameters

    return list(RotationMatrix2EulerParameters(r))


def solve_exudyn(rod: Rod, force: np.ndarray, moment: np.ndarray, gravity: np.ndarray,
                 elements: int, clamp_position: np.ndarray,
                 clamp_rotation: np.ndarray) -> RodEquilibrium:
    """Solve the static equilibrium with `elements` Exudyn beam elements.

    Parameters are as for `sim.solve_rod` (validated there): world frame, SI units;
    `clamp_rotation` (3, 3) maps the rod's reference frame (undeformed along +x) to the world.

    Raises
    ------
    SolverDidNotConverge
        With the load fraction reached, if the static solver fails.
    """
    import exudyn as exu
    import exudyn.itemInterface as eii

    exu.config.printToConsole = False
    t0 = time.perf_counter()
    sc = exu.SystemContainer()
    mbs = sc.AddSystem()
    section = _section(rod)
    le = rod.length / elements
    ep0 = _euler_parameters(clamp_rotation)
    axis = clamp_rotation[:, 0]
    nodes = []
    for i in range(elements + 1):
        p = clamp_position + i * le * axis
        nodes.append(mbs.AddNode(eii.NodeRigidBodyEP(referenceCoordinates=list(p) + ep0)))
    elems = []
    for i in range(elements):
        elems.append(mbs.AddObject(eii.ObjectBeamGeometricallyExact(
            nodeNumbers=[nodes[i], nodes[i + 1]], length=le, sectionData=section)))
    ground = mbs.AddObject(eii.ObjectGround())
    # the clamp frame as marker 0's local frame on the ground; node 0 starts in that frame
    m_ground = mbs.AddMarker(eii.MarkerBodyRigid(bodyNumber=ground, localHT=exu.HT(
        rotation=clamp_rotation, translation=clamp_position)))
    m_clamp = mbs.AddMarker(eii.MarkerNodeRigid(nodeNumber=nodes[0]))
    mbs.AddObject(eii.GenericJoint(markerNumbers=[m_ground, m_clamp], constrainedAxes=[1] * 6))
    m_tip = mbs.AddMarker(eii.MarkerNodeRigid(nodeNumber=nodes[-1]))
    if np.any(force):
        mbs.AddLoad(eii.LoadForceVector(markerNumber=m_tip, loadVector=list(force)))
    if np.any(moment):
        mbs.AddLoad(eii.LoadTorqueVector(markerNumber=m_tip, loadVector=list(moment)))
    if np.any(gravity):
        for e in elems:
            m_mass = mbs.AddMarker(eii.MarkerBodyMass(bodyNumber=e))
            mbs.AddLoad(eii.LoadMassProportional(markerNumber=m_mass, loadVector=list(gravity)))
    mbs.Assemble()

    steps = load_steps(rod, force, moment, gravity)
    t1 = time.perf_counter()
    settings = exu.SimulationSettings()
    settings.solution.file.write = False
    settings.solution.sensors.active = False
    settings.linearSolver.solverType = exu.LinearSolverType.EigenSparse
    settings.linearSolver.reuseAnalyzedPattern = True
    st = settings.staticSolver
    st.verboseMode = 0
    st.numberOfLoadSteps = steps
    st.adaptiveStep = True
    st.minimumStepSize = _MIN_STEP
    st.newton.relativeTolerance = _NEWTON_TOLERANCE
    st.newton.absoluteTolerance = _NEWTON_TOLERANCE
    try:
        ok = mbs.SolveStatic(settings, storeSolver=True)
    except exu.SolverError:  # pragma: no cover - depends on the Exudyn build
        ok = False
    solver = mbs.sys.get("staticSolver")
    if not ok:
        # the solver's time is the load factor; it holds the last accepted one
        fraction = float(solver.it.currentTime) if solver is not None else 0.0
        raise SolverDidNotConverge(
            f"Exudyn static solve did not converge: reached load fraction {fraction:.4g} of 1 "
            f"({elements} elements, {steps} initial load steps)", fraction)
    out = exu.OutputVariableType
    pos = np.array([mbs.GetNodeOutput(n, out.Position) for n in nodes])
    rot = np.array([np.asarray(mbs.GetNodeOutput(n, out.RotationMatrix)).reshape(3, 3)
                    for n in nodes])
    info = {"seconds": time.perf_counter() - t0, "build": t1 - t0, "load_steps": steps,
            "newton_iterations": int(getattr(getattr(solver, "it", None), "newtonStepsCount", -1)
                                     if solver is not None else -1)}
    return RodEquilibrium(
        rod=rod, force=force, moment=moment, gravity=gravity, solver="exudyn",
        knot_s=np.linspace(0.0, rod.length, elements + 1), knot_positions=pos,
        knot_frames=rot, settings=exudyn_settings(elements), info=info)


def exudyn_settings(elements: int) -> dict:
    """The settings that define an Exudyn solve (part of the cache key)."""
    return {"elements": int(elements), "newton_tolerance": _NEWTON_TOLERANCE,
            "minimum_step": _MIN_STEP, "node": "NodeRigidBodyEP", "linear_solver": "EigenSparse",
            "element": "ObjectBeamGeometricallyExact"}


