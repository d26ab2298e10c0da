"""The Exudyn system of the scaled MDM rig, built top to bottom (paper 3.1.1, Fig. 4).

Container, ground, bodies, rollers, suspensions, rig restraint, loads, step hooks, assemble; then
the solver settings. Six bodies, scaled SI values (:mod:`rollerrig.rig_model.exudyn_rig.parameters`) in their
static equilibrium (:mod:`rollerrig.rig_model.exudyn_rig.equilibrium`):

* half carbody, bogie frame, front and rear wheelset: ``mbs.CreateRigidBody`` with
  rotation-vector (Lie group) nodes, so implicit and explicit solvers both work; the wheelsets
  carry their dynamic imbalance as a centre-of-mass offset and products of inertia
  (:func:`rollerrig.rig_model.exudyn_rig.disturbances.wheelset_imbalance_inertia`);
* front and rear roller: one rotational coordinate each (``Node1D`` + ``ObjectRotationalMass1D``
  + ``LoadCoordinate``). Explicit solvers reject joints; a roller's axis is fixed, so its
  support reaction follows from its contact forces and its imbalance (:mod:`rollerrig.rig_model.sensors`).

Force elements (spring-dampers, explicit solvers reject joints): the primary suspension, one
``CreateCartesianSpringDamper`` per axlebox; the secondary, one per bogie side, plus one
``CreateRigidBodySpringDamper`` for its yaw and anti-roll stiffness; the traction rod between
bogie and carbody; an optional nonlinear lateral bump stop (``springForceUserFunction``); the rig
restraint of the half carbody to ground (stiff in x, y, pitch and yaw). Every spring has the
offset that makes it carry its static load. The linear ones (:func:`cartesian_springs`,
:func:`rigid_springs`; all but the bump stop) are computed by the force object instead when it
carries them (``solver.springs = "object"``).

Loads: the weight offset force of every vehicle body (mass-weight mismatch), and Python user
functions for the wheel-roller contact and the motor torques (the ``loads`` object's
callbacks, :class:`RigLoads`): with the explicit solvers one ``ObjectGenericODE2`` on the two
wheelsets, the bogie and the two rollers (and the half carbody, when it carries the springs)
whose force user function gives them all (``solver.rig_loads = "object"``), else seven load user
functions. Step hook:
``loads.pre_step``.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import NamedTuple, Protocol

import exudyn as exu
import numpy as np
from exudyn.itemInterface import (
    LoadCoordinate,
    MarkerNodeCoordinate,
    Node1D,
    ObjectGenericODE2,
    ObjectRotationalMass1D,
)
from exudyn.utilities import RigidBodyInertia

from rollerrig.rig_model.config import RigModelConfig, SolverConfig
from rollerrig.rig_model.exudyn_rig import kernel as rig_kernel
from rollerrig.rig_model.exudyn_rig.disturbances import wheelset_imbalance_inertia
from rollerrig.rig_model.exudyn_rig.equilibrium import Equilibrium
from rollerrig.rig_model.exudyn_rig.parameters import ROLLER_NAMES, WHEELSET_NAMES, RigParameters

SOLVERS = {
    "implicit": exu.DynamicSolverType.GeneralizedAlpha,
    "explicit": exu.DynamicSolverType.RK44,
    "variable": exu.DynamicSolverType.DOPRI5,
}


class RigLoadFunctions(NamedTuple):
    """The Exudyn load user functions of the rig, in the order the loads are created (and
    evaluated): ``f(mbs, t, load_vector) -> array`` for the forces and torques (global frame),
    ``f(mbs, t, load) -> float`` for the roller coordinates."""

    wheelset_force: tuple[Callable, Callable]
    wheelset_torque: tuple[Callable, Callable]
    bogie_torque: Callable
    roller_load: tuple[Callable, Callable]


def view_load_functions(evaluate: Callable[[], None], loads: np.ndarray, fused: bool) -> RigLoadFunctions:
    """The seven load functions over one buffer ``loads`` (layout of
    :mod:`rollerrig.rig_model.exudyn_rig.kernel`: ``LOAD_FORCE``, ``LOAD_TORQUE``, ``LOAD_BOGIE``,
    ``LOAD_ROLLER``) that ``evaluate()`` fills for the configuration Exudyn evaluates. ``fused``: the first
    load Exudyn evaluates, the front wheelset's force, calls ``evaluate`` and the six others return their
    views without any work (Exudyn evaluates the loads in creation order in every solver, ENGINE_NOTES). Not
    fused (numerical load Jacobians: Exudyn perturbs the state between loads): every load calls
    ``evaluate``, which must then skip a state it has already evaluated."""
    k = rig_kernel
    starts = (k.LOAD_FORCE[0], k.LOAD_FORCE[1], k.LOAD_TORQUE[0], k.LOAD_TORQUE[1], k.LOAD_BOGIE)
    views = [loads[a : a + 3] for a in starts]

    def vector(view: np.ndarray, evaluates: bool) -> Callable:
        if evaluates:

            def load(mbs, t, load_vector):
                evaluate()
                return view

            return load
        return lambda mbs, t, load_vector: view

    def scalar(j: int) -> Callable:
        index = k.LOAD_ROLLER[j]
        if fused:
            return lambda mbs, t, load: loads[index]

        def load(mbs, t, value):
            evaluate()
            return loads[index]

        return load

    f0, f1, t0, t1, bogie = (vector(view, not fused or n == 0) for n, view in enumerate(views))
    return RigLoadFunctions((f0, f1), (t0, t1), bogie, (scalar(0), scalar(1)))


class RigLoads(Protocol):
    """The Python side of the system's loads and step hooks
    (:class:`rollerrig.rig_model.exudyn_rig.model.RigModel`)."""

    def load_functions(self) -> RigLoadFunctions: ...

    def force_function(self) -> Callable | None:
        """The force user function ``f(mbs, t, item, q, q_t) -> generalized forces`` of one
        ``ObjectGenericODE2`` on (front wheelset, rear wheelset, bogie, front roller, rear roller),
        or None for the seven load functions."""

    def pre_step(self, mbs: exu.MainSystem, t: float) -> bool: ...


@dataclass
class ExudynRig:
    """The assembled system and the item numbers the model needs."""

    container: exu.SystemContainer
    mbs: exu.MainSystem
    body_index: dict[str, int]
    node_index: dict[str, int]
    roller_node: list[int]
    wheelset_ode2: list[int]  # first ODE2 coordinate of each wheelset node
    roller_ode2: list[int]
    bogie_ode2: int
    carbody_ode2: int
    springs_in_object: bool  # the force object computes the linear springs (and holds the carbody)
    object_springs: list[CartesianSpring]  # those springs (else Exudyn's connectors)
    object_rigid_springs: list[RigidSpring]


def bump_stop_force(displacement: float, gap: np.ndarray, force: np.ndarray) -> float:
    """Lateral bump-stop force [N] (Exudyn spring convention: tension-positive ``f``, the force on
    the carbody is ``-f``) for the bogie-carbody lateral displacement [m]: the vehicle's
    piecewise-linear table, odd in the displacement, constant beyond its last point."""
    return math.copysign(float(np.interp(abs(displacement), gap, force)), displacement)


class CartesianSpring(NamedTuple):
    """One linear Cartesian spring-damper between two bodies, as Exudyn's
    ``CreateCartesianSpringDamper`` takes it (:mod:`rollerrig.rig_model.exudyn_rig.spring_kernel`:
    ``f = k (p_1 - p_0 - offset) + d (v_1 - v_0)``, the force on ``bodies[1]`` is ``-f``)."""

    name: str
    bodies: tuple[str, str]
    local_positions: tuple[np.ndarray, np.ndarray]  # in each body's frame [m]
    stiffness: np.ndarray  # [N/m], global x, y, z
    damping: np.ndarray  # [N s/m]
    offset: np.ndarray  # [m]


def cartesian_springs(p: RigParameters, eq: Equilibrium) -> list[CartesianSpring]:
    """The rig's linear Cartesian spring-dampers: the primary suspension per axlebox, the secondary
    per bogie side (each with the offset that makes it carry its static load) and the traction rod
    (if stiff), in this order."""
    springs = []
    for s in p.springs:
        state = eq.springs[s.name]
        p0, p1 = eq.positions[s.body0], eq.positions[s.body1]
        # Exudyn: f = k (p1 - p0 - offset), force on body1 = -f; static: -f = static_force
        springs.append(
            CartesianSpring(
                s.name, (s.body0, s.body1), (state.attachment - p0, state.attachment - p1),
                np.asarray(s.stiffness, dtype=float), np.asarray(s.damping, dtype=float),
                state.static_force / s.stiffness,
            )
        )  # fmt: skip
    k_rod, c_rod = p.traction_rod
    if k_rod > 0.0:
        h_s = _secondary_height(eq)
        bogie_pos, cb_pos = eq.positions["bogie"], eq.positions["half_carbody"]
        springs.append(
            CartesianSpring(
                "traction_rod", ("bogie", "half_carbody"),
                (np.array([0.0, 0.0, h_s - bogie_pos[2]]), np.array([0.0, 0.0, h_s - cb_pos[2]])),
                np.array([k_rod, 0.0, 0.0]), np.array([c_rod, 0.0, 0.0]), np.zeros(3),
            )
        )  # fmt: skip
    return springs


def _secondary_height(eq: Equilibrium) -> float:
    """Height [m] of the secondary suspension's attachments (the traction rod's and the secondary
    rotational spring's)."""
    return float(eq.springs["secondary_left"].attachment[2])


class RigidSpring(NamedTuple):
    """One rigid-body spring-damper, as Exudyn's ``CreateRigidBodySpringDamper`` takes it (its
    intrinsic formulation, :mod:`rollerrig.rig_model.exudyn_rig.spring_kernel`); ``bodies[0]`` may
    be ``"ground"`` (its point then global)."""

    name: str
    bodies: tuple[str, str]
    local_positions: tuple[np.ndarray, np.ndarray]  # in each body's frame [m]
    stiffness: np.ndarray  # (6, 6) [N/m, N m/rad], mid frame
    damping: np.ndarray  # (6, 6)
    offset: np.ndarray  # (6,)


def rigid_springs(p: RigParameters, eq: Equilibrium) -> list[RigidSpring]:
    """The rig's rigid-body spring-dampers: the secondary suspension's yaw and anti-roll
    stiffness (if any) and the rig's restraint of the half carbody to ground, in this order."""
    bogie_pos, cb_pos = eq.positions["bogie"], eq.positions["half_carbody"]
    h_s = _secondary_height(eq)
    springs = []
    if np.any(p.secondary_rotational_stiffness):
        springs.append(
            RigidSpring(
                "secondary_rotational", ("bogie", "half_carbody"),
                (np.array([0.0, 0.0, h_s - bogie_pos[2]]), np.array([0.0, 0.0, h_s - cb_pos[2]])),
                np.asarray(p.secondary_rotational_stiffness, dtype=float), np.zeros((6, 6)), np.zeros(6),
            )
        )  # fmt: skip
    kr, cr = p.restraint
    springs.append(
        RigidSpring(
            "rig_restraint", ("ground", "half_carbody"), (np.asarray(cb_pos, dtype=float), np.zeros(3)),
            np.asarray(kr, dtype=float), np.asarray(cr, dtype=float), np.zeros(6),
        )
    )  # fmt: skip
    return springs


def _create_rigid_spring(
    mbs: exu.MainSystem, body_index: dict[str, int], ground: int, spring: RigidSpring
) -> None:
    """``spring`` as an Exudyn connector."""
    mbs.CreateRigidBodySpringDamper(
        name=spring.name,
        itemNumbers=[ground if b == "ground" else body_index[b] for b in spring.bodies],
        localPosition0=spring.local_positions[0].tolist(),
        localPosition1=spring.local_positions[1].tolist(),
        stiffness=spring.stiffness,
        damping=spring.damping,
        show=False,
    )


def _create_spring(mbs: exu.MainSystem, body_index: dict[str, int], spring: CartesianSpring) -> None:
    """``spring`` as an Exudyn connector."""
    mbs.CreateCartesianSpringDamper(
        name=spring.name,
        itemNumbers=[body_index[b] for b in spring.bodies],
        localPosition0=spring.local_positions[0].tolist(),
        localPosition1=spring.local_positions[1].tolist(),
        stiffness=spring.stiffness.tolist(),
        damping=spring.damping.tolist(),
        offset=spring.offset.tolist(),
        show=False,
    )


def build_system(config: RigModelConfig, p: RigParameters, eq: Equilibrium, loads: RigLoads) -> ExudynRig:
    """The rig as an assembled Exudyn system (module docstring)."""
    container = exu.SystemContainer()
    mbs = container.AddSystem()
    ground = mbs.CreateGround()
    dist = config.disturbances
    offset = np.array([dist.bogie_offset_x, dist.bogie_offset_y, 0.0])
    w0 = config.initial_wheel_speed

    # bodies ----------------------------------------------------------------------------------
    body_index: dict[str, int] = {}
    node_index: dict[str, int] = {}
    for name, b in p.bodies.items():
        if name in WHEELSET_NAMES:
            imbalance = dist.wheelset_imbalance[WHEELSET_NAMES.index(name)]
            com, tensor = wheelset_imbalance_inertia(b.mass, b.inertia, imbalance, p.wheel_half_spacing)
            inertia = RigidBodyInertia(mass=b.mass, inertiaTensor=tensor, com=com)
            omega0 = [0.0, w0, 0.0]
        else:
            com = np.zeros(3)
            inertia = RigidBodyInertia(mass=b.mass, inertiaTensor=np.diag(b.inertia))
            omega0 = [0.0, 0.0, 0.0]
        moved = name != "half_carbody"
        idx = mbs.CreateRigidBody(
            name=name,
            inertia=inertia,
            referencePosition=eq.positions[name].tolist(),
            initialDisplacement=(offset if moved else np.zeros(3)).tolist(),
            initialAngularVelocity=omega0,
            gravity=[0.0, 0.0, -p.gravity],
            nodeType=exu.NodeType.RotationRotationVector,
            show=False,
        )
        body_index[name] = idx
        node_index[name] = mbs.GetObject(idx)["nodeNumber"]
        if name in WHEELSET_NAMES:
            # LG node: coordinates (displacement, rotation vector), velocities (v, omega local);
            # the spin is about the (rolled) axle: omega_local = (0, w0, 0)
            i = WHEELSET_NAMES.index(name)
            approach, roll = eq.initial_pose[i]
            dz = eq.approach[i] - approach
            mbs.SetNodeParameter(
                node_index[name], "initialCoordinates", [offset[0], offset[1], dz, roll, 0.0, 0.0]
            )
            mbs.SetNodeParameter(node_index[name], "initialVelocities", [0.0, 0.0, 0.0, 0.0, w0, 0.0])
        if p.weight_offset_factor != 0.0:
            mbs.CreateForce(
                itemNumber=idx,
                localPosition=com.tolist(),
                loadVector=[0.0, 0.0, -p.weight_offset_factor * b.mass * p.gravity],
            )

    # rollers ---------------------------------------------------------------------------------
    roller_node, roller_marker = [], []
    for j in range(2):
        node = mbs.AddNode(
            Node1D(
                referenceCoordinates=[0.0],
                initialCoordinates=[0.0],
                initialVelocities=[float(eq.roller_speed[j])],
            )
        )
        mbs.AddObject(ObjectRotationalMass1D(name=ROLLER_NAMES[j], nodeNumber=node, inertia=p.roller_inertia))
        roller_node.append(node)
        roller_marker.append(mbs.AddMarker(MarkerNodeCoordinate(nodeNumber=node, coordinate=0)))

    # suspensions -----------------------------------------------------------------------------
    force_object = loads.force_function()
    springs, rigid_all = cartesian_springs(p, eq), rigid_springs(p, eq)
    in_object = force_object is not None and config.solver.springs == "object"
    connectors = [] if in_object else springs  # Exudyn sums its connectors in creation order: the
    for spring in connectors:  # suspension, the secondary rotational spring, traction rod, restraint
        if spring.name != "traction_rod":
            _create_spring(mbs, body_index, spring)
    rigid = [] if in_object else rigid_all
    for spring in rigid:
        if spring.name == "secondary_rotational":
            _create_rigid_spring(mbs, body_index, ground, spring)
    for spring in connectors:
        if spring.name == "traction_rod":
            _create_spring(mbs, body_index, spring)
    if p.bump_stop is not None:
        gap, force, height = p.bump_stop
        h_stop = height - eq.sink
        bogie_pos, cb_pos = eq.positions["bogie"], eq.positions["half_carbody"]

        def bump_stop(mbs, t, item, u, v, k, d, off) -> list[float]:
            return [0.0, bump_stop_force(u[1], gap, force), 0.0]

        mbs.CreateCartesianSpringDamper(
            name="bump_stop",
            itemNumbers=[body_index["bogie"], body_index["half_carbody"]],
            localPosition0=[0.0, 0.0, h_stop - bogie_pos[2]],
            localPosition1=[0.0, 0.0, h_stop - cb_pos[2]],
            springForceUserFunction=bump_stop,
            show=False,
        )

    # rig restraint of the half carbody ------------------------------------------------------
    for spring in rigid:
        if spring.name == "rig_restraint":
            _create_rigid_spring(mbs, body_index, ground, spring)

    # loads: contact, motor torques (as one force object, or seven loads created, and so
    # evaluated, in this order) -----------------------------------------------------------------
    if force_object is not None:
        nodes = [*(node_index[n] for n in WHEELSET_NAMES), node_index["bogie"], *roller_node]
        nodes += [node_index["half_carbody"]] if in_object else []
        mbs.AddObject(ObjectGenericODE2(nodeNumbers=nodes, forceUserFunction=force_object))
    else:
        f = loads.load_functions()
        for i, name in enumerate(WHEELSET_NAMES):
            mbs.CreateForce(itemNumber=body_index[name], loadVectorUserFunction=f.wheelset_force[i])
            mbs.CreateTorque(itemNumber=body_index[name], loadVectorUserFunction=f.wheelset_torque[i])
        mbs.CreateTorque(itemNumber=body_index["bogie"], loadVectorUserFunction=f.bogie_torque)
        for j in range(2):
            mbs.AddLoad(LoadCoordinate(markerNumber=roller_marker[j], loadUserFunction=f.roller_load[j]))
    mbs.SetPreStepUserFunction(loads.pre_step)
    mbs.Assemble()
    return ExudynRig(
        container=container,
        mbs=mbs,
        body_index=body_index,
        node_index=node_index,
        roller_node=roller_node,
        wheelset_ode2=[mbs.GetNodeODE2Index(node_index[n]) for n in WHEELSET_NAMES],
        roller_ode2=[mbs.GetNodeODE2Index(n) for n in roller_node],
        bogie_ode2=mbs.GetNodeODE2Index(node_index["bogie"]),
        carbody_ode2=mbs.GetNodeODE2Index(node_index["half_carbody"]),
        springs_in_object=in_object,
        object_springs=springs if in_object else [],
        object_rigid_springs=rigid_all if in_object else [],
    )


def solver_settings(cfg: SolverConfig) -> exu.SimulationSettings:
    """Exudyn's settings for ``cfg``: no file output, the step and tolerances, Newton for the
    implicit solver, step control for DOPRI5 (:class:`rollerrig.rig_model.config.SolverConfig`)."""
    s = exu.SimulationSettings()
    s.solution.file.write = False
    s.solution.sensors.active = False
    s.timeIntegration.verboseMode = 0
    ti = s.timeIntegration
    ti.computeLoadsJacobian = 1 if cfg.loads_jacobian else 0
    ti.newton.relativeTolerance = cfg.newton_relative_tolerance
    ti.newton.absoluteTolerance = cfg.newton_absolute_tolerance
    ti.adaptiveStep = cfg.adaptive_step and cfg.kind == "implicit"
    ti.minimumStepSize = cfg.minimum_step
    ti.newton.maxIterations = cfg.newton_max_iterations
    ti.generalizedAlpha.spectralRadius = cfg.spectral_radius
    # the end-of-step accelerations would cost one more contact evaluation per step
    ti.explicit.computeEndOfStepAccelerations = False
    if cfg.kind == "variable":
        ti.automaticStepSize = True
        ti.initialStepSize = cfg.step
        ti.relativeTolerance = cfg.relative_tolerance
        ti.absoluteTolerance = cfg.absolute_tolerance
    else:
        ti.automaticStepSize = False
    return s
