"""Exudyn 3D multibody model of the scaled MDM roller rig (paper section 3.1.1, Fig. 4).

Six rigid bodies, scaled SI values (vehicle config / :class:`rig_model.scaling.Scaling`):

* half carbody, bogie frame, front and rear wheelset: ``mbs.CreateRigidBody`` with rotation-vector
  (Lie group) nodes, so implicit and explicit solvers both work; front wheelset at ``x = +a/2``
  (``a`` the scaled wheelbase), rear at ``-a/2``; axes x forward, y left, z up, rail (roller) top
  at ``z = 0``.
* front and rear roller under the wheelsets: one rotational coordinate each (``Node1D`` +
  ``ObjectRotationalMass1D`` + ``LoadCoordinate`` with a user function). Explicit solvers reject
  joints; a roller's axis is fixed, so its support reaction follows from its contact forces and
  its imbalance (:mod:`rig_model.sensors`).

Force elements (all spring-dampers, explicit solvers reject joints):

* primary suspension, one ``CreateCartesianSpringDamper`` per axlebox at ``(+-a/2, +-b_p)`` and
  the primary attachment height; secondary, one per bogie side at ``+-b_s`` and the secondary
  height, plus one ``CreateRigidBodySpringDamper`` for the secondary yaw and anti-roll
  stiffness; optional nonlinear lateral bump stop (vehicle's force table) through a
  ``springForceUserFunction`` (``ModelConfig.nonlinear_suspension``).
* rig restraint of the half carbody (it stands on one bogie only): a ``CreateRigidBodySpringDamper``
  to ground, stiff in x, y, pitch and yaw (:class:`rig_model.config.RestraintConfig`); it reacts
  the traction force without drift. A longitudinal traction rod links bogie and carbody.
* mass-weight mismatch (Iwnicki, paper 3.1.1): weight scales with phi_L^3, inertial forces with
  phi_L^4, so every vehicle body gets a constant vertical offset force ``f m g``
  (``ModelConfig.weight_offset_factor``; default ``f = 1/phi_L - 1``, the contact load then is
  weight / phi_L, similar to full scale).

Loads set from Python: bogie motor torques about each axle (reacted on the bogie frame) and roller
motor torques (``set_motor_torques``, ``set_roller_torques``); the HIL loop sets them in the
pre-step hook (``set_pre_step_hook``).

Wheel-roller contact (:mod:`rig_model.rig_contact`): the four pairs are evaluated once per solver
evaluation of the state. Every contact load reads the ODE2 coordinates and velocities of the
current configuration (the current Newton iterate in the implicit solver, the current stage in
RK44/DOPRI5); the result is cached with that state as key, so the first load of an evaluation
computes all four pairs and the others reuse them, in any load order. The loads' Jacobian: by
default none (``computeLoadsJacobian = 0``): Newton sees the contact forces as known loads of the
iterate (a fixed-point iteration on them), which converges only if the creep damping f11/V per
reduced mass times the step stays small; ``SolverConfig.loads_jacobian`` lets Exudyn difference
the loads numerically (each perturbed state misses the cache and re-evaluates the contact).

Stable steps (measured with the default data, offset factor -0.8, i.e. ~87 N per wheel):
the longitudinal creep damping f11/V ~ 1.7e3 N s/m per wheel on a reduced rim mass of ~1.5 kg
gives a creep time constant of ~0.9 ms (three times shorter with the plain weight, f = 0); the
stiffest modes are the wheelset's vertical/roll motion on the Hertz contacts (~230-240 Hz), and
the static approach is only ~2-8 um, so a wheel can unload for an instant when the contact jumps
across the tread. Explicit RK44: 0.5 ms resolves everything (0.1 ms gives the same hunting to
~1 um); 1 ms is fine while the rig runs centred but lets the wheels bounce off the rollers once
the lateral modes are excited (Gy(t0) = 0.6 mm diverges). Implicit generalized-alpha without a
contact Jacobian: 2e-4 s with Exudyn's step reduction on Newton failure (``adaptive_step``);
the fixed-point contraction is ~0.25 per iteration at 3e-4 s. DOPRI5: maximum step 1 ms, it
picks smaller steps itself. ``benchmarks/rig.py`` prints the cost of each.

Initial state: wheelsets spinning at ``initial_wheel_speed`` and rollers at the matching
``w_roller = -w_wheel r_c / R_c`` (contact rolling radii), all bodies in static equilibrium:
the contact approach of each wheelset is solved first (root-find of the vertical contact force
against the wheelset load), the suspension springs get offsets so that they carry their static
load in that configuration; there is no drop transient at ``t = 0``. The disturbances' offsets
(bogie longitudinal offset, ``Gy(t0)``) are then applied as initial displacements of the bogie
and both wheelsets; each displaced wheelset gets the height and roll angle at which both its
wheels still carry half its load (otherwise the conicity would lift one wheel and sink the other
by far more than the ~2-8 um static approach). Imbalance and parameter uncertainty:
:mod:`rig_model.disturbances`; sensors and ground truth: :mod:`rig_model.sensors`.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import exudyn as exu
import numpy as np
from exudyn.itemInterface import LoadCoordinate, MarkerNodeCoordinate, Node1D, ObjectRotationalMass1D
from exudyn.utilities import RigidBodyInertia
from scipy.optimize import brentq

from rig_model.config import ImbalanceConfig, RigModelConfig, SolverConfig
from rig_model.contact_forces import DEFAULT_CONTACT_DAMPING
from rig_model.disturbances import (
    ParameterFactors,
    RollerImbalance,
    SensorNoise,
    wheelset_imbalance_inertia,
)
from rig_model.profiles import Mirrored, build_profile
from rig_model.rig_contact import PAIRS, RigContact, RigContactResult
from rig_model.sensors import Recorder, RigMeasurements, RigTruth, support_reaction

BODY_NAMES = ("half_carbody", "bogie", "wheelset_front", "wheelset_rear")
ROLLER_NAMES = ("roller_front", "roller_rear")
ELEMENT_NAMES = (
    "primary_front_left",
    "primary_front_right",
    "primary_rear_left",
    "primary_rear_right",
    "secondary_left",
    "secondary_right",
)

_SOLVERS = {
    "implicit": exu.DynamicSolverType.GeneralizedAlpha,
    "explicit": exu.DynamicSolverType.RK44,
    "variable": exu.DynamicSolverType.DOPRI5,
}


class RigSimulationError(RuntimeError):
    """The simulation stopped: ``time`` [s] reached and ``cause``; recorded data is kept."""

    def __init__(self, time: float, cause: str) -> None:
        super().__init__(f"rig simulation stopped at t = {time:.6f} s: {cause}")
        self.time = time
        self.cause = cause


def rotation_matrix(rotation_vector: np.ndarray) -> np.ndarray:
    """Rotation matrix of a rotation vector (Rodrigues), the convention of Exudyn's RotVecLG node."""
    x, y, z = rotation_vector
    angle = math.sqrt(x * x + y * y + z * z)
    k = np.array([[0.0, -z, y], [z, 0.0, -x], [-y, x, 0.0]])
    if angle < 1e-8:
        return np.eye(3) + k + 0.5 * k @ k
    return np.eye(3) + (math.sin(angle) / angle) * k + ((1.0 - math.cos(angle)) / angle**2) * (k @ k)


def bump_stop_force(displacement: float, gap: np.ndarray, force: np.ndarray) -> float:
    """Lateral bump-stop force [N] (Exudyn spring convention: tension-positive ``f``, the force on
    the carbody is ``-f``) for the bogie-carbody lateral displacement [m]: the vehicle's
    piecewise-linear table, odd in the displacement, constant beyond its last point."""
    return math.copysign(float(np.interp(abs(displacement), gap, force)), displacement)


def rotation_y(angle: float) -> np.ndarray:
    c, s = math.cos(angle), math.sin(angle)
    return np.array([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]])


@dataclass(frozen=True)
class _Body:
    mass: float
    inertia: np.ndarray  # principal (Ixx, Iyy, Izz) about the CG [kg m^2]
    position: np.ndarray  # CG in static equilibrium [m]


@dataclass(frozen=True)
class _Spring:
    name: str
    body0: str
    body1: str
    attachment: np.ndarray  # global attachment point in static equilibrium [m]
    stiffness: np.ndarray  # (kx, ky, kz) [N/m]
    damping: np.ndarray  # (cx, cy, cz) [N s/m]
    static_force: np.ndarray  # force on body1 in static equilibrium [N]


@dataclass
class _Evaluation:
    """One evaluation of the state-dependent loads, keyed by the state (q, q_t)."""

    q: np.ndarray
    v: np.ndarray
    contact: RigContactResult
    rotation: np.ndarray  # (2, 3, 3) wheelset rotations
    roller_angle: np.ndarray
    roller_speed: np.ndarray
    roller_gravity_torque: np.ndarray


class RigModel:
    """The scaled rig as an Exudyn system with a plain Python API.

    ``RigModel(config)`` builds and assembles the system in static equilibrium (see module
    docstring). Torques [N m, scaled]: ``set_motor_torques(front, rear)`` about each wheelset axle
    (positive accelerates forward rolling, ``w_wheel > 0``), ``set_roller_torques(front, rear)``
    about +y (the rollers turn with ``w < 0``, so a positive torque brakes them). Time:
    ``step_to(t)``, ``simulate(t_end)``; outputs: ``measurements()`` (what the rig's sensors
    give), ``truth()``, ``body_poses()``, ``history()``.
    """

    def __init__(self, config: RigModelConfig, record_period: float | None = 1.0e-3) -> None:
        self.config = config
        self.scaling = config.rig.scaling
        self.record_period = record_period
        self._motor_torque = np.zeros(2)
        self._roller_torque = np.zeros(2)
        self._hook: Callable[[RigModel, float], object] | None = None
        self._failure: tuple[float, str] | None = None
        self._cache: _Evaluation | None = None
        self._next_record = 0.0
        self.recorder = Recorder()
        self.noise = SensorNoise(config.disturbances.noise)
        self.steps = 0
        self._define_parameters()
        self._build_contact()
        self._solve_static_equilibrium()
        self._build_system()
        self._settings = self._solver_settings(config.solver)
        self.time = 0.0

    # ----------------------------------------------------------------------------------------
    # parameters (scaled, with uncertainty)
    # ----------------------------------------------------------------------------------------

    def _define_parameters(self) -> None:
        cfg, sc = self.config, self.scaling
        veh, geo = cfg.vehicle, cfg.vehicle.geometry
        self.factors = ParameterFactors.draw(
            cfg.disturbances.uncertainty, list(BODY_NAMES), list(ELEMENT_NAMES)
        )
        fm = self.factors.mass
        L = sc.length
        self.gravity = cfg.model.gravity
        f = cfg.model.weight_offset_factor
        self.weight_offset_factor = 1.0 / sc.phi_L - 1.0 if f is None else f
        self.wheel_radius = veh.wheelset.nominal_wheel_radius / L
        self.roller_radius = cfg.rig.roller.radius
        self.half_wheelbase = 0.5 * geo.bogie_wheelbase / L
        self.wheel_half_spacing = geo.half_tape_circle_spacing / L
        self.band_half_spacing = cfg.rig.roller.band_half_spacing

        def body(b, mass_share: float, name: str) -> tuple[float, np.ndarray]:
            return (
                mass_share * b.mass / sc.mass * fm[name],
                mass_share * np.array([b.Ixx, b.Iyy, b.Izz]) / sc.inertia * fm[name],
            )

        m_cb, i_cb = body(veh.carbody, 0.5, "half_carbody")
        m_b, i_b = body(veh.bogie, 1.0, "bogie")
        m_wf, i_wf = body(veh.wheelset, 1.0, "wheelset_front")
        m_wr, i_wr = body(veh.wheelset, 1.0, "wheelset_rear")
        self._body_mass_inertia = {
            "half_carbody": (m_cb, i_cb, veh.carbody.cg_height / L),
            "bogie": (m_b, i_b, veh.bogie.cg_height / L),
            "wheelset_front": (m_wf, i_wf, self.wheel_radius),
            "wheelset_rear": (m_wr, i_wr, self.wheel_radius),
        }
        self.roller_axes = np.array(
            [
                [self.half_wheelbase, 0.0, -self.roller_radius],
                [-self.half_wheelbase, 0.0, -self.roller_radius],
            ]
        )
        self.roller_inertia = cfg.rig.roller.spin_inertia
        self.roller_weight = np.array([0.0, 0.0, -cfg.rig.roller.mass * self.gravity])
        self.roller_imbalance = tuple(
            RollerImbalance.from_config(imb, self.band_half_spacing)
            for imb in cfg.disturbances.roller_imbalance
        )

    def _build_contact(self) -> None:
        cfg = self.config
        # as read, the wheel profile's y axis points away from the wheelset centre (flange at
        # -y): that is the left wheel in our frames (wheel y = global +y); the right wheel is
        # its mirror image (rig_model.profiles docstring)
        wheel_left = build_profile(
            cfg.vehicle.wheel_profile, self.wheel_radius, self.scaling.phi_L, body="wheel"
        )
        roller = build_profile(cfg.rig.roller.profile, self.roller_radius, self.scaling.phi_L, body="roller")
        damping = cfg.model.contact_damping
        self.contact = RigContact(
            wheel_left=wheel_left,
            wheel_right=Mirrored(wheel_left),
            roller_left=roller,
            roller_right=Mirrored(roller),
            material=cfg.rig.material,
            mu=cfg.model.mu,
            damping=DEFAULT_CONTACT_DAMPING if damping is None else damping,
            wheel_half_spacing=self.wheel_half_spacing,
            band_half_spacing=self.band_half_spacing,
            roller_axes=self.roller_axes,
        )

    # ----------------------------------------------------------------------------------------
    # static equilibrium
    # ----------------------------------------------------------------------------------------

    def vertical_load(self, name: str) -> float:
        """Weight plus offset force of a vehicle body [N] (positive down)."""
        return self._body_mass_inertia[name][0] * self.gravity * (1.0 + self.weight_offset_factor)

    def _wheelset_contact(
        self,
        i: int,
        approach: float,
        roller_speed: float,
        lateral: float = 0.0,
        roll: float = 0.0,
        longitudinal: float = 0.0,
    ) -> RigContactResult:
        """Contact of wheelset ``i`` sunk by ``approach`` [m] below its nominal height, moved by
        ``longitudinal``/``lateral`` [m] and rolled by ``roll`` [rad]; the other wheelset lifted."""
        pos = np.array([[self.half_wheelbase, 0.0, 0.0], [-self.half_wheelbase, 0.0, 0.0]])
        pos[:, 2] = self.wheel_radius + 10.0 * self.wheel_radius
        pos[i] += [longitudinal, lateral, 0.0]
        pos[i, 2] = self.wheel_radius - approach
        rot = np.stack([np.eye(3), np.eye(3)])
        rot[i] = rotation_matrix(np.array([roll, 0.0, 0.0]))
        w = self.config.initial_wheel_speed
        omega = np.array([rot[0][:, 1] * w, rot[1][:, 1] * w])
        speeds = np.array([roller_speed, roller_speed])
        return self.contact.evaluate(pos, rot, np.zeros((2, 3)), omega, speeds)

    def _offset_pose(self, i: int) -> tuple[float, float]:
        """Approach [m] and roll [rad] of wheelset ``i`` displaced by the bogie offsets such that
        it carries its static load with equal left and right vertical wheel forces (no drop or
        launch at t = 0; the lateral and yaw forces of the offset are the disturbance). Nested
        root-finds (``scipy.optimize.brentq``): approach for a given roll, then the roll."""
        dist = self.config.disturbances
        load = self.wheelset_static_load[i]

        def forces(approach: float, roll: float) -> tuple[float, float]:
            res = self._wheelset_contact(
                i,
                approach,
                self.initial_roller_speed[i],
                dist.bogie_offset_y,
                roll,
                dist.bogie_offset_x,
            )
            return res.pairs[2 * i].force_on_wheel[2], res.pairs[2 * i + 1].force_on_wheel[2]

        def approach_for(roll: float) -> float:
            return brentq(lambda d: sum(forces(d, roll)) - load, -1e-3, 1e-3, xtol=1e-13)

        def imbalance(roll: float) -> float:
            left, right = forces(approach_for(roll), roll)
            return (left - right) / load

        try:
            roll = brentq(imbalance, -2e-3, 2e-3, xtol=1e-12)
        except ValueError as exc:
            raise ValueError(
                f"RigModel: no static pose of wheelset {i} for the bogie offsets "
                f"({dist.bogie_offset_x}, {dist.bogie_offset_y}) m: {exc}"
            ) from None
        return approach_for(roll), roll

    def _solve_static_equilibrium(self) -> None:
        """Contact approach of each wheelset under its static load, matched roller speeds, body
        positions and the static force in every suspension spring."""
        w = self.config.initial_wheel_speed
        q_cb, q_b = self.vertical_load("half_carbody"), self.vertical_load("bogie")
        self.approach = np.zeros(2)
        self.initial_roller_speed = np.zeros(2)
        self.wheelset_static_load = np.zeros(2)
        for i, name in enumerate(("wheelset_front", "wheelset_rear")):
            load = 0.5 * (q_cb + q_b) + self.vertical_load(name)
            self.wheelset_static_load[i] = load
            roller_speed = -w * self.wheel_radius / self.roller_radius
            for _ in range(3):

                def residual(d: float, i=i, rs=roller_speed, load=load) -> float:
                    return self._wheelset_contact(i, d, rs).wheelset_force[i][2] - load

                d = brentq(residual, 1e-9, 2e-3, xtol=1e-13, rtol=1e-12)
                res = self._wheelset_contact(i, d, roller_speed)
                # matched rolling at the contact point P of each pair (roller band frame, origin
                # on the roller axis): w (O_z - P_z) = -w_r P_z
                axle_z = self.wheel_radius - d - self.roller_axes[i][2]
                ratios = [
                    (axle_z - c.point[2]) / c.point[2]
                    for k, (ws, _side) in enumerate(PAIRS)
                    if ws == i
                    for c in res.pairs[k].contacts
                ]
                roller_speed = -w * float(np.mean(ratios))
            self.approach[i] = d
            self.initial_roller_speed[i] = roller_speed

        self.initial_pose = [(float(d), 0.0) for d in self.approach]
        if self.config.disturbances.bogie_offset_x or self.config.disturbances.bogie_offset_y:
            self.initial_pose = [self._offset_pose(i) for i in range(2)]
        sink = float(np.mean(self.approach))
        self.bodies = {}
        for name, (mass, inertia, height) in self._body_mass_inertia.items():
            x = {"wheelset_front": self.half_wheelbase, "wheelset_rear": -self.half_wheelbase}
            dz = {"wheelset_front": self.approach[0], "wheelset_rear": self.approach[1]}
            self.bodies[name] = _Body(
                mass, inertia, np.array([x.get(name, 0.0), 0.0, height - dz.get(name, sink)])
            )

        veh, sc = self.config.vehicle, self.scaling
        geo = veh.geometry
        ps, ss = veh.primary_suspension, veh.secondary_suspension
        fk, fc = self.factors.stiffness, self.factors.damping
        b_p = geo.primary_half_lateral_spacing / sc.length
        b_s = geo.secondary_half_lateral_spacing / sc.length
        h_p = geo.primary_attachment_height / sc.length - sink
        h_s = geo.secondary_attachment_height / sc.length - sink
        k_p = np.array([ps.kx, ps.ky, ps.kz]) / sc.stiffness
        c_p = np.array([ps.cx, ps.cy, ps.cz]) / sc.damping
        k_s = np.array([ss.kx, ss.ky, ss.kz]) / sc.stiffness
        c_s = np.array([ss.cx, ss.cy, ss.cz]) / sc.damping
        primary_load = np.array([0.0, 0.0, -0.25 * (q_cb + q_b)])  # on each wheelset box
        secondary_load = np.array([0.0, 0.0, 0.5 * q_cb])  # on the carbody, per side
        self.springs = []
        for n, (ws, x, y) in enumerate(
            (
                ("wheelset_front", self.half_wheelbase, b_p),
                ("wheelset_front", self.half_wheelbase, -b_p),
                ("wheelset_rear", -self.half_wheelbase, b_p),
                ("wheelset_rear", -self.half_wheelbase, -b_p),
            )
        ):
            name = ELEMENT_NAMES[n]
            self.springs.append(
                _Spring(
                    name,
                    "bogie",
                    ws,
                    np.array([x, y, h_p]),
                    k_p * fk[name],
                    c_p * fc[name],
                    primary_load,
                )
            )
        for name, y in (("secondary_left", b_s), ("secondary_right", -b_s)):
            self.springs.append(
                _Spring(
                    name,
                    "bogie",
                    "half_carbody",
                    np.array([0.0, y, h_s]),
                    k_s * fk[name],
                    c_s * fc[name],
                    secondary_load,
                )
            )

    # ----------------------------------------------------------------------------------------
    # Exudyn system
    # ----------------------------------------------------------------------------------------

    def _build_system(self) -> None:
        cfg = self.config
        sc = self.scaling
        self.SC = exu.SystemContainer()
        mbs = self.mbs = self.SC.AddSystem()
        ground = mbs.CreateGround()
        dist = cfg.disturbances
        offset = np.array([dist.bogie_offset_x, dist.bogie_offset_y, 0.0])
        w0 = cfg.initial_wheel_speed

        # bodies ------------------------------------------------------------------------------
        self.body_index: dict[str, int] = {}
        self.node_index: dict[str, int] = {}
        for name, b in self.bodies.items():
            if name.startswith("wheelset"):
                imbalance: ImbalanceConfig = dist.wheelset_imbalance[int(name != "wheelset_front")]
                com, tensor = wheelset_imbalance_inertia(
                    b.mass, b.inertia, imbalance, self.wheel_half_spacing
                )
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
                referencePosition=b.position.tolist(),
                initialDisplacement=(offset if moved else np.zeros(3)).tolist(),
                initialAngularVelocity=omega0,
                gravity=[0.0, 0.0, -self.gravity],
                nodeType=exu.NodeType.RotationRotationVector,
                show=False,
            )
            self.body_index[name] = idx
            self.node_index[name] = mbs.GetObject(idx)["nodeNumber"]
            if name.startswith("wheelset"):
                # LG node: coordinates (displacement, rotation vector), velocities (v, omega
                # local); the spin is about the (rolled) axle: omega_local = (0, w0, 0)
                i = int(name != "wheelset_front")
                approach, roll = self.initial_pose[i]
                dz = self.approach[i] - approach
                mbs.SetNodeParameter(
                    self.node_index[name],
                    "initialCoordinates",
                    [offset[0], offset[1], dz, roll, 0.0, 0.0],
                )
                mbs.SetNodeParameter(
                    self.node_index[name], "initialVelocities", [0.0, 0.0, 0.0, 0.0, w0, 0.0]
                )
            if self.weight_offset_factor != 0.0:
                mbs.CreateForce(
                    itemNumber=idx,
                    localPosition=com.tolist(),
                    loadVector=[0.0, 0.0, -self.weight_offset_factor * b.mass * self.gravity],
                )
        self.roller_node = []
        self.roller_marker = []
        for j in range(2):
            node = mbs.AddNode(
                Node1D(
                    referenceCoordinates=[0.0],
                    initialCoordinates=[0.0],
                    initialVelocities=[float(self.initial_roller_speed[j])],
                )
            )
            mbs.AddObject(
                ObjectRotationalMass1D(name=ROLLER_NAMES[j], nodeNumber=node, inertia=self.roller_inertia)
            )
            self.roller_node.append(node)
            self.roller_marker.append(mbs.AddMarker(MarkerNodeCoordinate(nodeNumber=node, coordinate=0)))

        # suspensions -------------------------------------------------------------------------
        self.spring_index = {}
        for s in self.springs:
            p0, p1 = self.bodies[s.body0].position, self.bodies[s.body1].position
            # Exudyn: f = k (p1 - p0 - offset), force on body1 = -f; static: -f = static_force
            self.spring_index[s.name] = mbs.CreateCartesianSpringDamper(
                name=s.name,
                itemNumbers=[self.body_index[s.body0], self.body_index[s.body1]],
                localPosition0=(s.attachment - p0).tolist(),
                localPosition1=(s.attachment - p1).tolist(),
                stiffness=s.stiffness.tolist(),
                damping=s.damping.tolist(),
                offset=(s.static_force / s.stiffness).tolist(),
                show=False,
            )
        veh = cfg.vehicle
        bogie_pos = self.bodies["bogie"].position
        cb_pos = self.bodies["half_carbody"].position
        h_s = self.springs[-1].attachment[2]
        k_rot = (
            np.diag(
                [
                    0.0,
                    0.0,
                    0.0,
                    veh.secondary_suspension.anti_roll_stiffness,
                    0.0,
                    veh.secondary_suspension.yaw_stiffness,
                ]
            )
            / sc.rotational_stiffness
        )
        k_rot[3:, 3:] *= 0.5 * (
            self.factors.stiffness["secondary_left"] + self.factors.stiffness["secondary_right"]
        )
        if np.any(k_rot):
            mbs.CreateRigidBodySpringDamper(
                name="secondary_rotational",
                itemNumbers=[self.body_index["bogie"], self.body_index["half_carbody"]],
                localPosition0=[0.0, 0.0, h_s - bogie_pos[2]],
                localPosition1=[0.0, 0.0, h_s - cb_pos[2]],
                stiffness=k_rot,
                show=False,
            )
        k_rod = cfg.model.restraint.traction_rod_stiffness_full / sc.stiffness
        if k_rod > 0.0:
            mbs.CreateCartesianSpringDamper(
                name="traction_rod",
                itemNumbers=[self.body_index["bogie"], self.body_index["half_carbody"]],
                localPosition0=[0.0, 0.0, h_s - bogie_pos[2]],
                localPosition1=[0.0, 0.0, h_s - cb_pos[2]],
                stiffness=[k_rod, 0.0, 0.0],
                damping=[cfg.model.restraint.traction_rod_damping_full / sc.damping, 0.0, 0.0],
                show=False,
            )
        stops = veh.bump_stops
        if cfg.model.nonlinear_suspension or stops.enabled:
            gap = np.array(stops.displacement) / sc.length
            force = np.array(stops.force) / sc.force
            h_stop = stops.height / sc.length - float(np.mean(self.approach))

            def bump_stop(mbs, t, item, u, v, k, d, off) -> list[float]:
                return [0.0, bump_stop_force(u[1], gap, force), 0.0]

            self.bump_stop_index = mbs.CreateCartesianSpringDamper(
                name="bump_stop",
                itemNumbers=[self.body_index["bogie"], self.body_index["half_carbody"]],
                localPosition0=[0.0, 0.0, h_stop - bogie_pos[2]],
                localPosition1=[0.0, 0.0, h_stop - cb_pos[2]],
                springForceUserFunction=bump_stop,
                show=False,
            )

        # rig restraint of the half carbody --------------------------------------------------
        r = cfg.model.restraint
        m_cb = self.bodies["half_carbody"].mass
        i_cb = self.bodies["half_carbody"].inertia
        kr = np.zeros((6, 6))
        cr = np.zeros((6, 6))
        for dof, f_hz, m in (
            (0, r.frequency_x, m_cb),
            (1, r.frequency_y, m_cb),
            (4, r.frequency_pitch, i_cb[1]),
            (5, r.frequency_yaw, i_cb[2]),
        ):
            kr[dof, dof] = m * (2.0 * math.pi * f_hz) ** 2
            cr[dof, dof] = 2.0 * r.damping_ratio * math.sqrt(kr[dof, dof] * m)
        mbs.CreateRigidBodySpringDamper(
            name="rig_restraint",
            itemNumbers=[ground, self.body_index["half_carbody"]],
            localPosition0=cb_pos.tolist(),
            localPosition1=[0.0, 0.0, 0.0],
            stiffness=kr,
            damping=cr,
            show=False,
        )

        # loads: contact, motor torques ------------------------------------------------------
        for i, name in enumerate(("wheelset_front", "wheelset_rear")):
            mbs.CreateForce(
                itemNumber=self.body_index[name],
                loadVectorUserFunction=lambda mbs, t, lv, i=i: self._evaluation().contact.wheelset_force[i],
            )
            mbs.CreateTorque(
                itemNumber=self.body_index[name],
                loadVectorUserFunction=lambda mbs, t, lv, i=i: self._wheelset_torque(i),
            )
        mbs.CreateTorque(
            itemNumber=self.body_index["bogie"],
            loadVectorUserFunction=lambda mbs, t, lv: self._bogie_torque(),
        )
        for j in range(2):
            mbs.AddLoad(
                LoadCoordinate(
                    markerNumber=self.roller_marker[j],
                    loadUserFunction=lambda mbs, t, load, j=j: self._roller_load(j),
                )
            )
        mbs.SetPreStepUserFunction(self._pre_step)
        mbs.SetPostStepUserFunction(self._post_step)
        mbs.Assemble()
        self._ws_ode2 = [
            mbs.GetNodeODE2Index(self.node_index[n]) for n in ("wheelset_front", "wheelset_rear")
        ]
        self._ws_ref = np.array([self.bodies[n].position for n in ("wheelset_front", "wheelset_rear")])
        self._roller_ode2 = [mbs.GetNodeODE2Index(n) for n in self.roller_node]

    # ----------------------------------------------------------------------------------------
    # state-keyed evaluation of the contact loads
    # ----------------------------------------------------------------------------------------

    def _evaluation(self) -> _Evaluation:
        """Contact loads of the current configuration (cached per state; see module docstring)."""
        sd = self.mbs.systemData
        q = sd.GetODE2Coordinates(exu.ConfigurationType.Current)
        v = sd.GetODE2Coordinates_t(exu.ConfigurationType.Current)
        c = self._cache
        if c is not None and np.array_equal(q, c.q) and np.array_equal(v, c.v):
            return c
        pos = np.empty((2, 3))
        rot = np.empty((2, 3, 3))
        vel = np.empty((2, 3))
        omega = np.empty((2, 3))
        for i, k in enumerate(self._ws_ode2):
            pos[i] = self._ws_ref[i] + q[k : k + 3]
            rot[i] = rotation_matrix(q[k + 3 : k + 6])
            vel[i] = v[k : k + 3]
            omega[i] = rot[i] @ v[k + 3 : k + 6]  # local -> global angular velocity
        angle = np.array([q[k] for k in self._roller_ode2])
        speed = np.array([v[k] for k in self._roller_ode2])
        try:
            result = self.contact.evaluate(pos, rot, vel, omega, speed)
        except Exception as exc:  # noqa: BLE001 - reported as RigSimulationError after the step
            self._fail(f"contact model raised {type(exc).__name__}: {exc}")
            zero = np.zeros((2, 3))
            result = RigContactResult(zero, zero, np.zeros(2), zero, ())
        gravity_torque = np.array(
            [imb.gravity_torque(a, self.gravity) for imb, a in zip(self.roller_imbalance, angle, strict=True)]
        )
        self._cache = _Evaluation(q.copy(), v.copy(), result, rot, angle, speed, gravity_torque)
        return self._cache

    def _wheelset_torque(self, i: int) -> np.ndarray:
        e = self._evaluation()
        return e.contact.wheelset_torque[i] + self._motor_torque[i] * e.rotation[i][:, 1]

    def _bogie_torque(self) -> np.ndarray:
        e = self._evaluation()
        return -(self._motor_torque[0] * e.rotation[0][:, 1] + self._motor_torque[1] * e.rotation[1][:, 1])

    def _roller_load(self, j: int) -> float:
        e = self._evaluation()
        return float(e.contact.roller_torque[j] + self._roller_torque[j] + e.roller_gravity_torque[j])

    # ----------------------------------------------------------------------------------------
    # time integration
    # ----------------------------------------------------------------------------------------

    @staticmethod
    def _solver_settings(cfg: SolverConfig) -> exu.SimulationSettings:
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

    def set_pre_step_hook(self, fn: Callable[[RigModel, float], object] | None) -> None:
        """Call ``fn(model, t)`` once per solver step, in Exudyn's preStep: ``t`` is the END time
        of the step about to be taken; the state is the one at its start. ``fn`` may set torques
        (they act during that step, zero-order hold) and read ``measurements()``."""
        self._hook = fn

    def set_motor_torques(self, front: float, rear: float) -> None:
        """Bogie traction motor torques [N m, scaled] about each wheelset axle."""
        self._motor_torque = np.array([front, rear], dtype=float)

    def set_roller_torques(self, front: float, rear: float) -> None:
        """Roller motor torques [N m, scaled] about +y."""
        self._roller_torque = np.array([front, rear], dtype=float)

    def _fail(self, cause: str) -> None:
        if self._failure is None:
            self._failure = (self.mbs.systemData.GetTime(), cause)

    def _pre_step(self, mbs, t: float) -> bool:
        if self._hook is not None:
            try:
                self._hook(self, t)
            except Exception as exc:  # noqa: BLE001 - reported as RigSimulationError
                self._fail(f"pre-step hook raised {type(exc).__name__}: {exc}")
        return self._failure is None

    def _post_step(self, mbs, t: float) -> bool:
        self.steps += 1
        sd = mbs.systemData
        q = sd.GetODE2Coordinates(exu.ConfigurationType.Current)
        v = sd.GetODE2Coordinates_t(exu.ConfigurationType.Current)
        limits = self.config.solver
        if not (np.all(np.isfinite(q)) and np.all(np.isfinite(v))):
            self._fail("state is not finite (diverged); reduce the step size")
        else:
            gy = max(abs(q[k + 1] + self._ws_ref[i][1]) for i, k in enumerate(self._ws_ode2))
            speed = float(np.max(np.abs(v)))
            if gy > limits.max_lateral_displacement:
                self._fail(
                    f"wheelset lateral displacement {gy:.4g} m exceeds "
                    f"{limits.max_lateral_displacement} m (diverging run?)"
                )
            elif speed > limits.max_speed:
                self._fail(
                    f"a velocity coordinate reached {speed:.4g} (limit {limits.max_speed}); "
                    "diverging, reduce the step size"
                )
        if self._failure is None and self.record_period is not None and t >= self._next_record - 1e-12:
            self._record(t)
        return self._failure is None

    def _record(self, t: float) -> None:
        """One sample at the first step end at or after each multiple of ``record_period``
        (exactly on the grid for fixed steps that divide it)."""
        self.recorder.append(self.measurements(t, noise=False), self.truth(t))
        while self._next_record <= t + 1e-12:
            self._next_record += self.record_period

    def step_to(self, t_end: float) -> None:
        """Integrate from the current time to ``t_end`` [s]; raises :class:`RigSimulationError`."""
        if self._failure is not None:
            raise RigSimulationError(*self._failure)
        span = t_end - self.time
        if span <= 1e-12:
            return
        if self.time == 0.0 and self.record_period is not None and len(self.recorder) == 0:
            self._record(0.0)
        ti = self._settings.timeIntegration
        ti.startTime = self.time
        ti.endTime = t_end
        ti.numberOfSteps = max(1, round(span / self.config.solver.step))
        solver = _SOLVERS[self.config.solver.kind]
        try:
            ok = self.mbs.SolveDynamic(self._settings, solverType=solver, updateInitialValues=True)
        except Exception as exc:  # noqa: BLE001 - Exudyn raises on Newton/step failure
            t_fail = self.mbs.systemData.GetTime()
            self._fail(f"Exudyn solver failed ({exc}); step {self.config.solver.step} s too large?")
            self.time = t_fail
            raise RigSimulationError(*self._failure) from exc
        self.time = self.mbs.systemData.GetTime()
        if self._failure is not None:
            raise RigSimulationError(*self._failure)
        if not ok:
            self._fail(f"Exudyn solver did not reach t = {t_end} (step {self.config.solver.step} s)")
            raise RigSimulationError(*self._failure)

    def simulate(self, t_end: float) -> dict[str, np.ndarray]:
        """Integrate to ``t_end`` and return :meth:`history`."""
        self.step_to(t_end)
        return self.history()

    def history(self) -> dict[str, np.ndarray]:
        """Recorded samples (every ``record_period``), see :class:`rig_model.sensors.Recorder`."""
        return self.recorder.arrays()

    # ----------------------------------------------------------------------------------------
    # outputs
    # ----------------------------------------------------------------------------------------

    def _roller_accelerations(self, e: _Evaluation) -> np.ndarray:
        return (e.contact.roller_torque + self._roller_torque + e.roller_gravity_torque) / self.roller_inertia

    def support_forces(self) -> np.ndarray:
        """Reaction (2, 3) [N] of each roller support on its roller, current state."""
        e = self._evaluation()
        alpha = self._roller_accelerations(e)
        return np.array(
            [
                support_reaction(
                    e.contact.roller_force[j],
                    self.roller_imbalance[j].inertial_force(e.roller_angle[j], e.roller_speed[j], alpha[j]),
                    self.roller_weight,
                )
                for j in range(2)
            ]
        )

    def measurements(self, t: float | None = None, noise: bool = True) -> RigMeasurements:
        """What the rig's sensors give: roller speeds w_rm and T_mis of the current state, plus
        one sample of measurement noise if enabled (``DisturbanceConfig.noise``) and ``noise``.
        The recorder stores the noise-free values."""
        e = self._evaluation()
        time = self.mbs.systemData.GetTime() if t is None else t
        speed, force = e.roller_speed.copy(), self.support_forces()[:, 0]
        if noise:
            speed, force = self.noise.apply(speed, force)
        return RigMeasurements(time, speed, force)

    def wheelset_states(self) -> tuple[np.ndarray, np.ndarray]:
        """(wheel spin speeds [rad/s], lateral displacements ``Gy`` [m, scaled]) of both wheelsets
        in the current state: the part of :meth:`truth` the HIL loop records every tick, without
        gathering the contact details."""
        e = self._evaluation()
        wheel_speed = np.array([e.v[k + 4] for k in self._ws_ode2])
        gy = np.array([e.q[k + 1] + self._ws_ref[i][1] for i, k in enumerate(self._ws_ode2)])
        return wheel_speed, gy

    def truth(self, t: float | None = None) -> RigTruth:
        """Ground truth of the current state (see :class:`rig_model.sensors.RigTruth`)."""
        e = self._evaluation()
        time = self.mbs.systemData.GetTime() if t is None else t
        wheel_speed, gy = self.wheelset_states()
        yaw = np.array([math.atan2(-r[0, 1], r[1, 1]) for r in e.rotation])  # of the axle
        normal = np.zeros(4)
        t_long = np.zeros(4)
        t_lat = np.zeros(4)
        creep = np.zeros(4)
        count = np.zeros(4, dtype=int)
        force = np.zeros((4, 3))
        for k, pair in enumerate(e.contact.pairs):
            force[k] = pair.force_on_wheel
            count[k] = len(pair.contacts)
            for c in pair.contacts:
                normal[k] += c.normal_force
                t_long[k] += c.tangential_long
                t_lat[k] += c.tangential_lat
            if pair.contacts:
                creep[k] = pair.contacts[0].creepage_long
        return RigTruth(
            time=time,
            wheel_speed=wheel_speed,
            roller_speed=e.roller_speed.copy(),
            motor_torque=self._motor_torque.copy(),
            roller_torque=self._roller_torque.copy(),
            lateral_displacement=gy,
            yaw=yaw,
            support_force=self.support_forces(),
            normal_force=normal,
            longitudinal_force=t_long,
            lateral_force=t_lat,
            contact_force=force,
            creepage_long=creep,
            contact_count=count,
        )

    def body_poses(self) -> dict[str, tuple[np.ndarray, np.ndarray]]:
        """Position [m] and rotation matrix of every body (rollers: axis centre, spin)."""
        poses = {}
        for name, n in self.node_index.items():
            pos = np.asarray(self.mbs.GetNodeOutput(n, exu.OutputVariableType.Position))
            rot = np.asarray(self.mbs.GetNodeOutput(n, exu.OutputVariableType.RotationMatrix))
            poses[name] = (pos, rot.reshape(3, 3))
        e = self._evaluation()
        for j, name in enumerate(ROLLER_NAMES):
            poses[name] = (self.roller_axes[j].copy(), rotation_y(float(e.roller_angle[j])))
        return poses

    def contact_result(self) -> RigContactResult:
        """The contact evaluation of the current state (cached; the one the loads saw): loads per
        body and, in ``pairs``, every contact point with its forces (band frame of its roller)."""
        return self._evaluation().contact

    @property
    def contact_share(self) -> tuple[int, float]:
        """(number of contact evaluations, seconds spent in the contact model) so far."""
        return self.contact.calls, self.contact.seconds

    @property
    def total_inertia_per_wheelset(self) -> float:
        """Spin inertia of one wheelset plus its roller referred to the wheel [kg m^2]."""
        j_ws = self.bodies["wheelset_front"].inertia[1]
        ratio = self.wheel_radius / self.roller_radius
        return j_ws + self.roller_inertia * ratio**2
