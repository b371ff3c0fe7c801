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
from sim._equilibrium import RodEquilibrium, _exp_and_integral, rotation_log

DEFAULT_ELEMENTS = 32
"""Default element count, from the convergence study in docs/simulator.md: plain elements meet
0.1 % of L over the paper's load range from 32 on; with the default Richardson extrapolation
(32 and 16 elements) the error is below 5e-5 L there."""

_NEWTON_TOLERANCE = 1e-8
_MIN_STEP = 1e-4
_COARSEST = 4  # elements of the mesh that takes the load steps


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
                 elements: int, clamp_position: np.ndarray, clamp_rotation: np.ndarray,
                 richardson: bool = False) -> RodEquilibrium:
    """Solve the static equilibrium with `elements` Exudyn beam elements.

    The loads are reached by adaptive load steps on the coarsest mesh of a halving sequence
    (`elements`, `elements` / 2, ... down to `_COARSEST` elements); each finer mesh starts
    from the coarser equilibrium, interpolated by its arc field, under the full load (a warm
    start that does not converge falls back on load stepping from the straight rod).
    With `richardson` (and an even `elements` >= 2 `_COARSEST`), the knots are the Richardson
    extrapolation of the last two meshes, which removes the 1/N^2 error term.

    Parameters are as for `sim.solve_rod` (validated there): world frame, SI units;
    `clamp_rotation` (3, 3) maps the rod's reference frame (undeformed along +x) to the world.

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
    coarse = eq = None
    iterations = 0
    for n in levels:
        coarse = eq
        eq = _solve_mesh(rod, force, moment, gravity, n, clamp_position, clamp_rotation, eq)
        iterations += eq.info["newton_iterations"]
    info = {"seconds": 0.0, "levels": levels, "newton_iterations": iterations}
    knots_p, knots_r = eq.knot_positions, eq.knot_frames
    extrapolated = richardson and coarse is not None
    if extrapolated:
        knots_p, knots_r = _richardson(eq, coarse)
    info["seconds"] = time.perf_counter() - t0
    return RodEquilibrium(
        rod=rod, force=force, moment=moment, gravity=gravity, solver="exudyn",
        knot_s=eq.knot_s, knot_positions=knots_p, knot_frames=knots_r,
        settings=exudyn_settings(elements, richardson), info=info)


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


def _start_coordinates(start: RodEquilibrium, s: np.ndarray, ref_pos: np.ndarray,
                       ep_ref: np.ndarray) -> list[list[float]]:
    """Initial node coordinates (displacement, Euler-parameter increment) from `start`."""
    smp = start.at(s)
    out = []
    previous = ep_ref
    for p, r, p0 in zip(smp.positions, smp.frames, ref_pos, strict=True):
        ep = np.asarray(_euler_parameters(r))
        if ep @ previous < 0:  # keep the sign continuous along the rod
            ep = -ep
        previous = ep
        out.append(list(p - p0) + list(ep - ep_ref))
    return out


def _solve_mesh(rod: Rod, force: np.ndarray, moment: np.ndarray, gravity: np.ndarray,
                elements: int, clamp_position: np.ndarray, clamp_rotation: np.ndarray,
                start: RodEquilibrium | None) -> RodEquilibrium:
    import exudyn as exu
    import exudyn.itemInterface as eii

    exu.config.printToConsole = False
    sc = exu.SystemContainer()
    mbs = sc.AddSystem()
    section = _section(rod)
    le = rod.length / elements
    ep0 = np.asarray(_euler_parameters(clamp_rotation))
    s_nodes = np.linspace(0.0, rod.length, elements + 1)
    ref_pos = clamp_position + s_nodes[:, None] * clamp_rotation[:, 0]
    initial = (_start_coordinates(start, s_nodes, ref_pos, ep0) if start is not None
               else [[0.0] * 7] * (elements + 1))
    nodes = [mbs.AddNode(eii.NodeRigidBodyEP(referenceCoordinates=list(p) + list(ep0),
                                             initialCoordinates=q))
             for p, q in zip(ref_pos, initial, strict=True)]
    elems = [mbs.AddObject(eii.ObjectBeamGeometricallyExact(
        nodeNumbers=[nodes[i], nodes[i + 1]], length=le, sectionData=section))
        for i in range(elements)]
    ground = mbs.AddObject(eii.ObjectGround())
    # the clamp frame as marker 0's local frame on the ground; node 0 starts in that frame
    m_ground = mbs.AddMarker(eii.MarkerBodyRigid(bodyNumber=ground, localHT=exu.HT(
        rotation=clamp_rotation, translation=clamp_position)))
    m_clamp = mbs.AddMarker(eii.MarkerNodeRigid(nodeNumber=nodes[0]))
    mbs.AddObject(eii.GenericJoint(markerNumbers=[m_ground, m_clamp], constrainedAxes=[1] * 6))
    m_tip = mbs.AddMarker(eii.MarkerNodeRigid(nodeNumber=nodes[-1]))
    # dead loads in the global frame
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
    settings = exu.SimulationSettings()
    settings.solution.file.write = False
    settings.solution.sensors.active = False
    settings.linearSolver.solverType = exu.LinearSolverType.EigenSparse
    settings.linearSolver.reuseAnalyzedPattern = True
    st = settings.staticSolver
    st.verboseMode = 0
    st.adaptiveStep = True
    st.minimumStepSize = _MIN_STEP
    st.newton.relativeTolerance = _NEWTON_TOLERANCE
    st.newton.absoluteTolerance = _NEWTON_TOLERANCE
    if start is not None:  # full load at once from the coarse equilibrium
        st.useLoadFactor = False
        st.numberOfLoadSteps = 1
        st.newton.maxIterations = 12
        if _solve(mbs, settings):
            return _result(mbs, nodes, rod, force, moment, gravity, elements, "warm start")
        return _solve_mesh(rod, force, moment, gravity, elements, clamp_position,
                           clamp_rotation, None)
    st.numberOfLoadSteps = steps
    if not _solve(mbs, settings):
        solver = mbs.sys.get("staticSolver")
        # the solver's time is the load factor; it holds the last accepted one
        fraction = float(solver.it.currentTime) if solver is not None else 0.0
        raise SolverDidNotConverge(
            f"Exudyn static solve did not converge: reached load fraction {fraction:.4g} of 1 "
            f"({elements} elements, {steps} initial load steps)", fraction)
    return _result(mbs, nodes, rod, force, moment, gravity, elements, f"{steps} load steps")


def _solve(mbs, settings) -> bool:
    import exudyn as exu

    try:
        return bool(mbs.SolveStatic(settings, storeSolver=True))
    except exu.SolverError:
        return False


def _result(mbs, nodes, rod, force, moment, gravity, elements, how) -> RodEquilibrium:
    import exudyn as exu

    out = exu.OutputVariableType
    pos = np.array([mbs.GetNodeOutput(n, out.Position) for n in nodes])
    rot = np.array([np.asarray(mbs.GetNodeOutput(n, out.RotationMatrix)).reshape(3, 3)
                    for n in nodes])
    solver = mbs.sys.get("staticSolver")
    info = {"newton_iterations": int(solver.it.newtonStepsCount), "start": how}
    return RodEquilibrium(
        rod=rod, force=force, moment=moment, gravity=gravity, solver="exudyn",
        knot_s=np.linspace(0.0, rod.length, elements + 1), knot_positions=pos,
        knot_frames=rot, settings=exudyn_settings(elements), info=info)


def exudyn_settings(elements: int, richardson: bool = False) -> dict:
    """The settings that define an Exudyn solve (part of the cache key)."""
    extrapolate = richardson and elements % 2 == 0 and elements // 2 >= _COARSEST
    return {"elements": int(elements), "richardson": bool(extrapolate),
            "newton_tolerance": _NEWTON_TOLERANCE,
            "minimum_step": _MIN_STEP, "node": "NodeRigidBodyEP", "linear_solver": "EigenSparse",
            "element": "ObjectBeamGeometricallyExact", "coarsest": _COARSEST,
            "load_steps": "adaptive on the coarsest mesh, then warm starts"}


