"""The HIL diagram of the paper's Fig. 2: every block of one vehicle, wired in one place.

Per wheelset ``i = 1..4`` (1 leads; 1-2 front bogie on the MDM rig, 3-4 rear bogie on the
virtual second rig; :data:`rollerrig.rig_model.base.vehicle.N_WHEELSETS`), one :meth:`HilDiagram.tick`
at the sample time ``t_k = k dt``, in the order of the data flow (Simulink discrete-block
discipline: each block gives its outputs from its state, then updates it)::

    rig.measure()                       w_rm,i [rad/s], roller angle_i [rad], T_mis,i [N, scaled]
      |                                 (the rig state at t_k, driven over [t_k-1, t_k] by the
      v                                  torques of tick k-1: ONE-TICK DELAY actuator -> sensor)
    estimator_i      (paper 3.4)        w_hat,i = -kappa_i w_rm,i;  C~_i = T_hat,i r + J_w dw_hat,i
                                        [N m full] (J_w nominal, or identified from C_s of the
                                        previous tick: a UNIT DELAY)
    filter_i         (paper 3.4)        C_hat,i = C~_i - C_Df,i          (bank: band of w_hat,i;
                                        canceller: harmonics of the roller angle, reference
                                        C_s,i of the previous tick: a UNIT DELAY)
    virtual rail     (rail_adhesion)    mu_static,i, mu_dynamic,i at each wheelset's position
                                        s_i = x_c + e_i, grade at x_c; takes the contact powers
                                        P_i of the previous tick (UNIT DELAY)
    adhesion limit                      T_i = clip(T_hat,i, +-mu_env,i N_i): the virtual rail
                                        carries at most the adhesion available at the sliding
                                        of the previous tick (mu_env: AdhesionLaw.envelope, N_i
                                        of the previous tick)
    virtual train    (paper 3.2)        x', x'' [m/s, m/s^2], N_1..4 [N full] from T_1..4, the
                                        running resistance and the grade
                                        (x' reacts to T ONE TICK LATER)
    torque demand    (paper 4)          C(t_k) [N m full]
    brake demand     (brake)            p_demand(t_k) [bar]
    wheelset_i       (paper 3.2)        w_ws,i [rad/s], T_sim,i [N full] from C_hat,i, x', N_i
                                        (w_ws reacts to C_hat ONE TICK LATER)
    anti-skid_i      (paper 3.1.4)      C_s,i = min(C, L_i)              (L reacts ONE TICK LATER)
    WSP_i            (wsp)              valve state from the measured w_hat,1..4 (feedthrough)
    brake cylinder_i (brake)            C_brake,i [N m full] from its pressure (the valve state
                                        acts after the dead time); on a locked virtual wheel
                                        (w_ws < OMEGA_STICK) the friction brake holds with
                                        max(C_brake, T_sim r): a brake does not turn a wheel back
    controller_i     (paper 3.3)        u_i = u_cont + u_disc  [N m scaled]  (feedthrough)
      |
      v
    rig.apply(u, (C_s + C_brake) / phi_T)   held by the rig until the next tick (zero-order hold)

The bogie motors of the rig apply the traction and the braking torque together,
``torque_real_full = C_s + C_brake``.

``kappa_i`` is the rig's roller-to-wheel rolling-radius ratio of pair ``i``
(:attr:`RigPorts.radius_ratios`), used wherever a roller speed or angle stands for the wheel's:
the estimator, the canceller's wheelset angle, the controller's ``R/r``.

The rig side is the :class:`RigPorts` protocol (``measure``, ``apply``): the Exudyn model of the
MDM rig and the 2D virtual rigs both provide it, the diagram never advances it (the simulation
does, :mod:`rollerrig.simulation`), so a tick can run inside Exudyn's preStep hook. The
measurement noise and the 2D rig's stand-in imbalance belong to the rig side.

The torque demand, the anti-skid, the controller and the WSP can be given as blocks
(``demand``, ``antiskids``, ``controllers``, ``wsps``: an FMU
block of the experiment layer, :mod:`rollerrig.fmu_block`, or the held input of an exported FMU,
:mod:`rollerrig.fmu_slave`); a section with ``kind = "fmu"`` (:mod:`rollerrig.hil_blocks.fmu_config`)
must be.

Live changes go to the blocks that own them: :meth:`HilDiagram.set_mu` (the virtual rail),
:meth:`HilDiagram.set_filter_enabled`, :meth:`HilDiagram.set_torque_demand`,
:meth:`HilDiagram.set_brake_demand`. :attr:`HilDiagram.at_standstill` tells the simulation that
a braking run has ended.

Recorded signals: :meth:`HilDiagram.tick` returns one row, ``[t, C(t)]`` then
:data:`PER_WHEELSET` for wheelsets 1..4 then :data:`TRAIN` (:data:`SIGNAL_UNITS`);
``torque_real_full`` is the bogie motor torque ``C_s + C_brake`` applied from ``t`` on.
With the brake off (``[hil.brake] enabled = false``, the traction scenarios) the WSPs and the
cylinders do not run: the row holds what they give then (valve in apply, pressure and brake
torque 0) and ``wsp_reference_speed`` NaN (no WSP tracks the speeds).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Annotated, Any, Literal, Protocol

import numpy as np
from pydantic import Discriminator, Field, Tag, model_validator

from rollerrig.hil_blocks.adhesion import AdhesionConfig
from rollerrig.hil_blocks.antiskid import AntiSkid, AntiSkidConfig
from rollerrig.hil_blocks.brake import APPLY, BrakeConfig, BrakeCylinder, BrakeDemand
from rollerrig.hil_blocks.controller import Controller, ControllerConfig
from rollerrig.hil_blocks.estimator import EstimatorConfig, TorqueEstimator
from rollerrig.hil_blocks.fmu_config import FmuBlockConfig, builtin_or_fmu
from rollerrig.hil_blocks.multistate_filter import DisturbanceFilter, MultiStateFilter, MultiStateFilterConfig
from rollerrig.hil_blocks.rail_adhesion import LineConfig, RailAdhesion
from rollerrig.hil_blocks.synchronous_canceller import SynchronousCanceller, SynchronousCancellerConfig
from rollerrig.hil_blocks.torque_demand import TorqueRamp, TorqueRampConfig
from rollerrig.hil_blocks.virtual_train import VirtualTrain, VirtualTrainConfig
from rollerrig.hil_blocks.wheelset import WheelsetBlock, WheelsetBlockConfig
from rollerrig.hil_blocks.wsp import Wsp, WspConfig
from rollerrig.rig_model.base.config import StrictModel
from rollerrig.rig_model.base.rig import RigConfig
from rollerrig.rig_model.base.vehicle import N_WHEELSETS, VehicleConfig


class Measurement(Protocol):
    """What the rig's sensors give (one entry per wheelset):
    :class:`rollerrig.rig_model.sensors.RigMeasurements`."""

    roller_speed: Sequence[float]  # w_rm [rad/s about +y]
    roller_angle: Sequence[float]  # encoder angle [rad]
    support_force: Sequence[float]  # T_mis [N, scaled]


class TorqueDemandBlock(Protocol):
    """The torque-demand block: :class:`rollerrig.hil_blocks.torque_demand.TorqueRamp` or a stand-in."""

    def reset(self) -> None: ...

    def step_values(self, t: float) -> float:
        """Demanded torque [N m, full scale] at ``t`` [s]."""


class AntiSkidBlock(Protocol):
    """The anti-skid block of one wheelset: :class:`rollerrig.hil_blocks.antiskid.AntiSkid` or a stand-in."""

    def reset(self) -> None: ...

    def step_values(
        self, demand_full: float, omega: float, omega_dot: float, velocity: float, acceleration: float, /
    ) -> tuple[float, int, float, float, float]:
        """``(torque_full, sliding, speed_error, acceleration_error, torque_limit_full)``; the
        diagram passes the inputs by position."""


class ControllerBlock(Protocol):
    """The controller of one wheelset: :class:`rollerrig.hil_blocks.controller.Controller` or a stand-in."""

    def reset(self) -> None: ...

    def step_values(
        self,
        motor_torque_full: float,
        tangential_force_full: float,
        omega_ws: float,
        omega_hat: float,
        omega_roller: float,
        /,
    ) -> tuple[float, float, float, float, bool]:
        """``(roller_torque_scaled, linear_term_scaled, switching_term_scaled, speed_error,
        saturated)``; the diagram passes the inputs by position."""


class WspBlock(Protocol):
    """The WSP of one wheelset: :class:`rollerrig.hil_blocks.wsp.Wsp` or a stand-in."""

    def reset(self) -> None: ...

    def step_values(self, braking: bool, wheel_speeds: Sequence[float]) -> tuple[int, float, float, float]:
        """``(valve state, v_ref [m/s], slip speed [m/s], a_w [m/s^2])``."""


class RigPorts(Protocol):
    """The hardware side of the diagram, serving the vehicle's four wheelsets."""

    @property
    def radius_ratios(self) -> Sequence[float]:
        """Roller-to-wheel rolling-radius ratio ``R_c / r_c`` of each pair (the rig's calibration:
        ``w_wheel = -R_c / r_c w_roller`` in pure rolling)."""

    def measure(self) -> Measurement:
        """The sensors now."""

    def apply(self, roller_torques_scaled: Sequence[float], motor_torques_scaled: Sequence[float]) -> None:
        """Hold these roller torques (about the rollers' +y) and bogie motor torques [N m, scaled]."""


def _filter_kind(value: Any) -> str:
    """The ``kind`` of a ``[hil.filter]`` section (a dict or a config); the bank by default."""
    if isinstance(value, dict):
        return value.get("kind", "elliptic_bank")
    return getattr(value, "kind", "elliptic_bank")


#: ``[hil.filter]``: the paper's multi-state elliptic bank (``kind = "elliptic_bank"``, the
#: default) or the rotation-synchronous canceller (``kind = "synchronous"``).
FilterConfig = Annotated[
    Annotated[MultiStateFilterConfig, Tag("elliptic_bank")]
    | Annotated[SynchronousCancellerConfig, Tag("synchronous")],
    Discriminator(_filter_kind),
]


def disturbance_filter(
    config: FilterConfig, dt: float, channels: int, radius_ratios: Sequence[float] | None = None
) -> DisturbanceFilter:
    """The filter block of ``config``'s kind, one block for ``channels`` wheelsets (the canceller
    takes the rigs' ``radius_ratios``; the bank's bands follow ``w_hat`` only)."""
    if isinstance(config, SynchronousCancellerConfig):
        return SynchronousCanceller(config, dt, channels, radius_ratios)
    return MultiStateFilter(config, dt, channels)


class HilConfig(StrictModel):
    """The HIL blocks of one vehicle (scenario section ``[hil]``).

    ``dt`` [s] is the HIL sample time; ``initial_omega`` [rad/s] the initial wheel speed of the
    wheelset blocks and the train (``x' = w r``; also of the rigs); ``controller_motor_torque``:
    the motor torque of the controller's linear term, the estimate ``C_hat`` (paper Fig. 2) or
    the commanded ``C_s``; ``brake``, ``wsp`` and ``line`` the braking system, the wheel slide
    protection and the virtual rail (``[hil.adhesion]`` is the line's base level).
    ``standstill_speed`` [m/s]: a braking run ends when the train is slower.
    """

    dt: Annotated[float, Field(gt=0.0, le=0.01)] = 1e-3
    initial_omega: Annotated[float, Field(ge=0.0)] = 150.0
    torque_demand: builtin_or_fmu(TorqueRampConfig) = TorqueRampConfig()
    adhesion: AdhesionConfig = AdhesionConfig()
    wheelset: WheelsetBlockConfig = WheelsetBlockConfig()
    train: VirtualTrainConfig = VirtualTrainConfig()
    antiskid: builtin_or_fmu(AntiSkidConfig) = AntiSkidConfig()
    controller: builtin_or_fmu(ControllerConfig) = ControllerConfig()
    controller_motor_torque: Literal["estimated", "commanded"] = "estimated"
    estimator: EstimatorConfig = EstimatorConfig()
    filter: FilterConfig = MultiStateFilterConfig()
    brake: BrakeConfig = BrakeConfig()
    wsp: builtin_or_fmu(WspConfig) = WspConfig()
    line: LineConfig = LineConfig()
    standstill_speed: Annotated[float, Field(gt=0.0, le=1.0)] = 0.05

    @model_validator(mode="after")
    def _below_nyquist(self) -> HilConfig:
        nyquist_hz = 0.5 / self.dt
        if self.estimator.derivative_bandwidth_hz >= nyquist_hz:
            raise ValueError(
                f"estimator.derivative_bandwidth_hz = {self.estimator.derivative_bandwidth_hz} must be "
                f"below the Nyquist frequency 1 / (2 dt) = {nyquist_hz:g} Hz"
            )
        if isinstance(self.filter, MultiStateFilterConfig) and self.filter.omega_max >= math.pi / self.dt:
            raise ValueError(
                f"filter.omega_max = {self.filter.omega_max} rad/s must be below the Nyquist "
                f"frequency pi / dt = {math.pi / self.dt:.1f} rad/s"
            )
        return self


#: Wheel speed [rad/s] below which a braked wheel counts as stopped (stiction of the friction
#: brake: 0.01 rad/s, 5 mm/s at the tread; the wheelset block's speed is bounded at 0 but its
#: implicit step can leave it a hair above).
OMEGA_STICK = 0.01

BANK_RADIUS_TOLERANCE = 0.02
"""Largest ``|kappa - 1|`` the elliptic bank accepts: its bands follow ``w_hat`` only, so the
roller's imbalance line at ``w_hat / kappa`` must stay well inside the selected band (1.02:
3 rad/s at 150 rad/s, against sub-bands about 20 rad/s wide)."""


def check_radius_ratios(ratios: Sequence[float], config: HilConfig, rig: RigConfig) -> None:
    """Reject a rig the blocks cannot serve, naming the parameter: one ratio ``kappa = R / r``
    per wheelset, positive; the rollers' initial speed ``initial_omega / kappa`` within the rig's
    roller speed limit (else the controller holds the roller from the first tick); the elliptic
    bank only with rollers of the wheel's rolling radius (:data:`BANK_RADIUS_TOLERANCE`)."""
    if len(ratios) != N_WHEELSETS or not all(math.isfinite(k) and k > 0.0 for k in ratios):
        raise ValueError(
            f"the rig's radius ratios must be {N_WHEELSETS} positive numbers, got {list(ratios)}"
        )
    kappa_min = min(ratios)
    if config.initial_omega / kappa_min >= rig.limits.roller_speed:
        raise ValueError(
            f"initial_omega = {config.initial_omega} rad/s puts the rollers (roller-to-wheel radius "
            f"ratio {kappa_min:.4g}) at {config.initial_omega / kappa_min:.1f} rad/s, at or above "
            f"the rig's limits.roller_speed = {rig.limits.roller_speed} rad/s: use a larger "
            f"[roller] radius or a lower initial_omega"
        )
    worst = max(ratios, key=lambda k: abs(k - 1.0))
    if isinstance(config.filter, MultiStateFilterConfig) and abs(worst - 1.0) > BANK_RADIUS_TOLERANCE:
        raise ValueError(
            f"filter.kind = 'elliptic_bank' needs rollers of the wheel's rolling radius (paper 3.4), "
            f"but the rig's roller-to-wheel radius ratio is {worst:.4g} (allowed 1 +- "
            f"{BANK_RADIUS_TOLERANCE}): the roller's imbalance line at w_hat / {worst:.4g} is "
            f"outside the bank's band; use [hil.filter] kind = 'synchronous' or the [roller] radius "
            f"of the wheel"
        )


#: Signals per wheelset of a tick row (wheelset 1, 2, 3, 4 in turn), :data:`SIGNAL_UNITS`.
PER_WHEELSET: tuple[str, ...] = (
    "torque_real_full",
    "torque_estimated_full",
    "torque_filtered_full",
    "disturbance_filtered_full",
    "disturbance_amplitude_full",
    "disturbance_phase",
    "omega_ws",
    "omega_hat",
    "speed_error",
    "sliding",
    "band",
    "axle_load_full",
    "roller_torque_scaled",
    "tangential_force_sim_full",
    "tangential_force_est_full",
    "relative_sliding",
    "mu_available",
    "brake_pressure",
    "brake_torque_full",
    "wsp_state",
    "wsp_reference_speed",
)
#: Signals of the train at the end of a tick row.
TRAIN: tuple[str, ...] = (
    "train_velocity",
    "train_acceleration",
    "train_position",
    "external_force_full",
    "mass_centre_acceleration",
    "brake_demand",
)
SIGNAL_UNITS: dict[str, str] = {
    "time": "s",
    "torque_demand_full": "N m",
    "torque_real_full": "N m",
    "torque_estimated_full": "N m",
    "torque_filtered_full": "N m",
    "disturbance_filtered_full": "N m",
    "disturbance_amplitude_full": "N m",
    "disturbance_phase": "rad",
    "omega_ws": "rad/s",
    "omega_hat": "rad/s",
    "speed_error": "rad/s",
    "sliding": "-",
    "band": "-",
    "axle_load_full": "N",
    "roller_torque_scaled": "N m",
    "tangential_force_sim_full": "N",
    "tangential_force_est_full": "N",
    "relative_sliding": "-",
    "mu_available": "-",
    "brake_pressure": "bar",
    "brake_torque_full": "N m",
    "wsp_state": "-",
    "wsp_reference_speed": "m/s",
    "train_velocity": "m/s",
    "train_acceleration": "m/s^2",
    "train_position": "m",
    "external_force_full": "N",
    "mass_centre_acceleration": "m/s^2",
    "brake_demand": "bar",
}
#: The unit delays of :meth:`HilDiagram.tick` (rows of :attr:`HilDiagram.delays`): the bogie
#: motor torque ``C_s + C_brake`` applied since the last tick [N m] (the estimator's and the
#: canceller's reference), the contact powers ``P_i`` [W] (to the virtual rail), the relative
#: sliding ``delta_i`` (the adhesion limit) and the axle loads ``N_i`` [N].
DELAYS: tuple[str, ...] = ("applied_torque_full", "contact_power", "relative_sliding", "axle_load_full")
#: Values in one tick row.
ROW_LENGTH = 2 + len(PER_WHEELSET) * N_WHEELSETS + len(TRAIN)


def at_standstill(config: HilConfig, pressure_demand: float, velocity: float) -> bool:
    """A braking run has ended: the brake demanded (``pressure_demand`` [bar] > 0) and the train
    slower than ``standstill_speed`` (``velocity`` [m/s])."""
    return pressure_demand > 0.0 and velocity < config.standstill_speed


class HilDiagram:
    """The blocks of one vehicle (four wheelsets) wired as in Fig. 2 (module docstring).

    ``rig`` serves the four wheelsets (:class:`RigPorts`); the wheelset and roller inertias of
    the rig should match the controller's (``ControllerConfig.rig_wheelset_inertia_scaled``,
    ``RigConfig.roller``), otherwise the mismatch acts as a parameter uncertainty.
    """

    def __init__(
        self,
        config: HilConfig,
        vehicle: VehicleConfig,
        rig_config: RigConfig,
        rig: RigPorts,
        demand: TorqueDemandBlock | None = None,
        antiskids: Sequence[AntiSkidBlock] | None = None,
        controllers: Sequence[ControllerBlock] | None = None,
        wsps: Sequence[WspBlock] | None = None,
    ) -> None:
        self.config = config
        self.rig = rig
        dt, w0 = config.dt, config.initial_omega
        scaling = rig_config.scaling
        self.phi_T = scaling.torque
        r_full = vehicle.wheelset.nominal_wheel_radius
        n = N_WHEELSETS
        self.train = VirtualTrain(
            config.train.model_copy(update={"initial_velocity": w0 * r_full}), vehicle, dt
        )
        ws_cfg = config.wheelset.model_copy(update={"initial_omega": w0})
        self.wheelsets = [WheelsetBlock(ws_cfg, config.adhesion, vehicle, dt) for _ in range(n)]
        if antiskids is not None:
            self.antiskids = list(antiskids)
        elif isinstance(config.antiskid, FmuBlockConfig):
            raise ValueError("antiskid: an FMU block is built by the experiment layer (rollerrig.fmu_block)")
        else:
            self.antiskids = [AntiSkid(config.antiskid, r_full, dt) for _ in range(n)]
        self.rail = RailAdhesion(config.line, config.adhesion, vehicle, dt)
        self.brake_demand = BrakeDemand(config.brake)
        self.cylinders = [BrakeCylinder(config.brake.cylinder, dt) for _ in range(n)]
        if wsps is not None:
            self.wsps = list(wsps)
        elif isinstance(config.wsp, FmuBlockConfig):
            raise ValueError("wsp: an FMU block is built by the experiment layer (rollerrig.fmu_block)")
        else:
            self.wsps = [Wsp(config.wsp, r_full, dt, wheelset=i) for i in range(n)]
        self._braking_system = config.brake.enabled  # off: no WSP or cylinder runs (module docstring)
        self._idle_brake_torque = self.cylinders[0].torque(0.0)  # of an empty cylinder (-0.0)
        self._radius = r_full
        self.radius_ratios = ratios = [float(k) for k in rig.radius_ratios]
        check_radius_ratios(ratios, config, rig_config)
        builtin = config.controller if isinstance(config.controller, ControllerConfig) else None
        if controllers is not None:
            self.controllers = list(controllers)
        elif builtin is None:
            raise ValueError(
                "controller: an FMU block is built by the experiment layer (rollerrig.fmu_block)"
            )
        else:
            self.controllers = [Controller(builtin, vehicle, rig_config, dt, k) for k in ratios]
        # the rig wheelset's inertia, full scale (an FMU controller: the default config's)
        j_w_scaled = Controller(builtin or ControllerConfig(), vehicle, rig_config, dt).J_w_scaled
        j_w_full = j_w_scaled * scaling.inertia
        self.estimators = [
            TorqueEstimator(config.estimator, dt, r_full, j_w_full, scaling, k) for k in ratios
        ]
        self.filter = disturbance_filter(config.filter, dt, n, ratios)  # one block, four channels
        if demand is not None:
            self.demand = demand
        elif isinstance(config.torque_demand, FmuBlockConfig):
            raise ValueError(
                "torque_demand: an FMU block is built by the experiment layer (rollerrig.fmu_block)"
            )
        else:
            self.demand = TorqueRamp(config.torque_demand, dt)
        self._use_estimate = config.controller_motor_torque == "estimated"
        self.delays = np.zeros((len(DELAYS), n))
        """The unit delays of the diagram, one row per :data:`DELAYS` entry, one column per
        wheelset (an array, so that a compiled tick can share it, :mod:`rollerrig.compiled_tick`)."""
        self._init_delays()
        self.at_standstill = False

    def _init_delays(self) -> None:
        """The unit delays (:data:`DELAYS`) at their initial values."""
        self.delays[:3] = 0.0
        self.delays[3] = 0.25 * self.train.total_mass * self.train.config.gravity

    def reset(self) -> None:
        """Every block back to its initial state (the rig is not reset)."""
        self._init_delays()
        self.at_standstill = False
        self.train.reset()
        self.demand.reset()
        self.filter.reset()
        self.rail.reset()
        self.brake_demand.reset()
        for blocks in (
            self.wheelsets,
            self.antiskids,
            self.estimators,
            self.controllers,
            self.cylinders,
            self.wsps,
        ):
            for b in blocks:
                b.reset()

    # ------------------------------------------------------------------- live changes
    def set_mu(self, mu: float) -> None:
        """Base adhesion level of the virtual rail (``mu_static``; the patches keep theirs)."""
        self.rail.set_mu(mu)

    def set_filter_enabled(self, enabled: bool) -> None:
        """The disturbance filter of every wheelset on or off."""
        self.filter.set_enabled(enabled)

    def set_torque_demand(self, scale: float | None = None, cap: float | None = None) -> None:
        """Scale the demanded torque ramp (1 = the scenario's) and/or cap it [N m, full scale]."""
        if not isinstance(self.demand, TorqueRamp) and (scale is not None or cap is not None):
            raise ValueError(
                f"the torque demand is a {type(self.demand).__name__}: it has no live scale or cap"
            )
        if scale is not None:
            self.demand.set_scale(scale)
        if cap is not None:
            self.demand.set_cap(cap)

    def set_brake_demand(self, scale: float) -> None:
        """Scale the brake demand (``[hil.brake]``) by ``scale`` in [0, 1] (1 = the scenario's)."""
        self.brake_demand.set_scale(scale)

    # ------------------------------------------------------------------- one sample
    def tick(self, t: float) -> list[float]:
        """One HIL sample at ``t`` [s]: sensors -> blocks -> actuator torques (held); returns the
        tick's row of signals (module docstring).

        The blocks run through their ``step_values`` (``step`` on plain floats, no input or output
        records built per tick), which call the blocks' plain step functions; the experiment
        layer runs the same data flow on the same functions compiled
        (:mod:`rollerrig.compiled_tick`, ``docs/architecture.md``)."""
        m = self.rig.measure()
        # the unit delays as floats: the torque the estimate reflects (held since the last tick),
        # the contact powers, the relative sliding and the axle loads of the previous tick
        applied, powers, deltas, loads = self.delays.tolist()
        est = [
            e.step_values(w_rm, force, c_ref)
            for e, w_rm, force, c_ref in zip(
                self.estimators, m.roller_speed, m.support_force, applied, strict=True
            )
        ]
        w_hat, _, torque_estimate, tangential_force_est = zip(*est, strict=True)
        flt = self.filter.step_values(torque_estimate, w_hat, m.roller_angle, applied)
        position = self.train.position
        mu_static, mu_dynamic, grade = self.rail.step_values(position, powers)
        forces = [0.0] * N_WHEELSETS
        for i, ws in enumerate(self.wheelsets):
            ws.set_adhesion(mu_static[i], mu_dynamic[i])
            limit = ws.law.envelope(deltas[i]) * loads[i]
            forces[i] = max(-limit, min(limit, tangential_force_est[i]))
        _, velocity, acceleration, axle_loads, _, _, external = self.train.step_values(forces, grade)
        demand = self.demand.step_values(t)
        pressure_demand = self.brake_demand.step_values(t)
        braking = pressure_demand > 0.0
        row = [t, demand]
        motor_scaled, roller_scaled = [0.0] * N_WHEELSETS, [0.0] * N_WHEELSETS
        phi_T, use_estimate, r = self.phi_T, self._use_estimate, self._radius
        braking_system, idle_brake_torque = self._braking_system, self._idle_brake_torque
        roller_speeds = m.roller_speed
        for i in range(N_WHEELSETS):
            c_hat, disturbance, band, amplitude, phase = flt[i]
            load, w_hat_i = axle_loads[i], w_hat[i]
            omega_ws, t_sim, omega_dot, relative_sliding, _ = self.wheelsets[i].step_values(
                c_hat, velocity, load
            )
            deltas[i] = relative_sliding
            powers[i] = abs(t_sim * (r * omega_ws - velocity))
            c_s, sliding, _, _, _ = self.antiskids[i].step_values(
                demand, omega_ws, omega_dot, velocity, acceleration
            )
            if braking_system:
                valve, v_ref, _, _ = self.wsps[i].step_values(braking, w_hat)
                pressure, c_brake = self.cylinders[i].step_values(pressure_demand, valve)
            else:  # what an empty cylinder in apply gives, without the blocks' cost
                valve, v_ref, pressure, c_brake = APPLY, math.nan, 0.0, idle_brake_torque
            if omega_ws < OMEGA_STICK:  # a locked wheel: the friction brake only holds it
                c_brake = max(c_brake, t_sim * r)
            c_motor = c_s + c_brake
            u_roller, _, _, speed_error, _ = self.controllers[i].step_values(
                c_hat if use_estimate else c_motor,  # the motor torque of the linear term
                t_sim,
                omega_ws,
                w_hat_i,
                roller_speeds[i],  # the measured roller speed (noise included)
            )
            motor_scaled[i] = c_motor / phi_T
            roller_scaled[i] = u_roller
            applied[i] = c_motor
            row += (
                c_motor,
                torque_estimate[i],
                c_hat,
                disturbance,
                amplitude,
                phase,
                omega_ws,
                w_hat_i,
                speed_error,
                sliding,
                band,
                load,
                u_roller,
                t_sim,
                tangential_force_est[i],
                relative_sliding,
                mu_static[i],
                pressure,
                c_brake,
                valve,
                v_ref,
            )
        self.delays[:] = (applied, powers, deltas, axle_loads)
        self.rig.apply(roller_scaled, motor_scaled)
        mass_centre_acceleration = (sum(forces) + external) / self.train.total_mass
        row += (velocity, acceleration, position, external, mass_centre_acceleration, pressure_demand)
        self.at_standstill = at_standstill(self.config, pressure_demand, velocity)
        return row
