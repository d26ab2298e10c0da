"""The HIL diagram of the paper's Fig. 2: every block of one vehicle, wired in one place.

Per wheelset ``i = 1..4`` (1 leads; 1-2 front bogie on the MDM rig, 3-4 rear bogie on the
virtual second rig; :data:`rig_model.base.vehicle.N_WHEELSETS`), one :meth:`HilDiagram.tick`
at the sample time ``t_k = k dt``, in the order of the data flow (Simulink discrete-block
discipline: each block gives its outputs from its state, then updates it)::

    rig.measure()                       w_rm,i [rad/s], roller angle_i [rad], T_mis,i [N, scaled]
      |                                 (the rig state at t_k, driven over [t_k-1, t_k] by the
      v                                  torques of tick k-1: ONE-TICK DELAY actuator -> sensor)
    estimator_i      (paper 3.4)        w_hat,i = -w_rm,i;  C~_i = T_hat,i r + J_w dw_hat,i  [N m full]
    filter_i         (paper 3.4)        C_hat,i = C~_i - C_Df,i          (bank: band of w_hat,i;
                                        canceller: harmonics of the roller angle, reference
                                        C_s,i of the previous tick: a UNIT DELAY)
    virtual train    (paper 3.2)        x', x'' [m/s, m/s^2], N_1..4 [N full] from T_hat,1..4
                                        (x' reacts to T_hat ONE TICK LATER)
    torque demand    (paper 4)          C(t_k) [N m full]
    wheelset_i       (paper 3.2)        w_ws,i [rad/s], T_sim,i [N full] from C_hat,i, x', N_i
                                        (w_ws reacts to C_hat ONE TICK LATER)
    anti-skid_i      (paper 3.1.4)      C_s,i = min(C, L_i)              (L reacts ONE TICK LATER)
    controller_i     (paper 3.3)        u_i = u_cont + u_disc  [N m scaled]  (feedthrough)
      |
      v
    rig.apply(u, C_s / phi_T)           held by the rig until the next tick (zero-order hold)

The rig side is the :class:`RigPorts` protocol (``measure``, ``apply``): the Exudyn model of the
MDM rig and the 2D virtual rigs both provide it, the diagram never advances it (the simulation
does, :mod:`rollerrig.simulation`), so a tick can run inside Exudyn's preStep hook. The
measurement noise and the 2D rig's stand-in imbalance belong to the rig side.

Live changes go to the blocks that own them: :meth:`HilDiagram.set_mu`,
:meth:`HilDiagram.set_filter_enabled`, :meth:`HilDiagram.set_torque_demand`.

Recorded signals: :meth:`HilDiagram.tick` returns one row, ``[t, C(t)]`` then
:data:`PER_WHEELSET` for wheelsets 1..4 then :data:`TRAIN` (:data:`SIGNAL_UNITS`);
``torque_real_full`` is the motor torque ``C_s`` applied from ``t`` on.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Annotated, Any, Literal, Protocol

from pydantic import Discriminator, Field, Tag, model_validator

from hil_blocks.adhesion import AdhesionConfig
from hil_blocks.antiskid import AntiSkid, AntiSkidConfig
from hil_blocks.controller import Controller, ControllerConfig
from hil_blocks.estimator import EstimatorConfig, TorqueEstimator
from hil_blocks.multistate_filter import DisturbanceFilter, MultiStateFilter, MultiStateFilterConfig
from hil_blocks.synchronous_canceller import SynchronousCanceller, SynchronousCancellerConfig
from hil_blocks.torque_demand import TorqueRamp, TorqueRampConfig
from hil_blocks.virtual_train import VirtualTrain, VirtualTrainConfig
from hil_blocks.wheelset import WheelsetBlock, WheelsetBlockConfig
from rig_model.base.config import StrictModel
from rig_model.base.rig import RigConfig
from rig_model.base.vehicle import N_WHEELSETS, VehicleConfig


class Measurement(Protocol):
    """What the rig's sensors give (one entry per wheelset): :class:`rig_model.sensors.RigMeasurements`."""

    roller_speed: Sequence[float]  # w_rm [rad/s about +y]
    roller_angle: Sequence[float]  # encoder angle [rad]
    support_force: Sequence[float]  # T_mis [N, scaled]


class RigPorts(Protocol):
    """The hardware side of the diagram, serving the vehicle's four wheelsets."""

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


def disturbance_filter(config: FilterConfig, dt: float, channels: int) -> DisturbanceFilter:
    """The filter block of ``config``'s kind, one block for ``channels`` wheelsets."""
    if isinstance(config, SynchronousCancellerConfig):
        return SynchronousCanceller(config, dt, channels)
    return MultiStateFilter(config, dt, channels)


class HilConfig(StrictModel):
    """The HIL blocks of one vehicle (scenario section ``[hil]``).

    ``dt`` [s] is the HIL sample time; ``initial_omega`` [rad/s] the initial wheel speed of the
    wheelset blocks and the train (``x' = w r``; also of the rigs); ``controller_motor_torque``:
    the motor torque of the controller's linear term, the estimate ``C_hat`` (paper Fig. 2) or
    the commanded ``C_s``.
    """

    dt: Annotated[float, Field(gt=0.0, le=0.01)] = 1e-3
    initial_omega: Annotated[float, Field(ge=0.0)] = 150.0
    torque_demand: TorqueRampConfig = TorqueRampConfig()
    adhesion: AdhesionConfig = AdhesionConfig()
    wheelset: WheelsetBlockConfig = WheelsetBlockConfig()
    train: VirtualTrainConfig = VirtualTrainConfig()
    antiskid: AntiSkidConfig = AntiSkidConfig()
    controller: ControllerConfig = ControllerConfig()
    controller_motor_torque: Literal["estimated", "commanded"] = "estimated"
    estimator: EstimatorConfig = EstimatorConfig()
    filter: FilterConfig = MultiStateFilterConfig()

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
)
#: Signals of the train at the end of a tick row.
TRAIN: tuple[str, ...] = ("train_velocity", "train_acceleration")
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
    "train_velocity": "m/s",
    "train_acceleration": "m/s^2",
}
#: Values in one tick row.
ROW_LENGTH = 2 + len(PER_WHEELSET) * N_WHEELSETS + len(TRAIN)


class HilDiagram:
    """The blocks of one vehicle (four wheelsets) wired as in Fig. 2 (module docstring).

    ``rig`` serves the four wheelsets (:class:`RigPorts`); the wheelset and roller inertias of
    the rig should match the controller's (``ControllerConfig.rig_wheelset_inertia_scaled``,
    ``RigConfig.roller``), otherwise the mismatch acts as a parameter uncertainty.
    """

    def __init__(
        self, config: HilConfig, vehicle: VehicleConfig, rig_config: RigConfig, rig: RigPorts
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
        self.antiskids = [AntiSkid(config.antiskid, r_full, dt) for _ in range(n)]
        self.controllers = [Controller(config.controller, vehicle, rig_config, dt) for _ in range(n)]
        j_w_full = self.controllers[0].J_w_scaled * scaling.inertia  # the rig wheelset, full scale
        self.estimators = [TorqueEstimator(config.estimator, dt, r_full, j_w_full, scaling) for _ in range(n)]
        self.filter = disturbance_filter(config.filter, dt, n)  # one block, four channels
        self.demand = TorqueRamp(config.torque_demand, dt)
        self._use_estimate = config.controller_motor_torque == "estimated"
        self._applied_full = [0.0] * n  # unit delay: C_s of the previous tick (the filter's reference)

    def reset(self) -> None:
        """Every block back to its initial state (the rig is not reset)."""
        self._applied_full = [0.0] * N_WHEELSETS
        self.train.reset()
        self.demand.reset()
        self.filter.reset()
        for blocks in (self.wheelsets, self.antiskids, self.estimators, self.controllers):
            for b in blocks:
                b.reset()

    # ------------------------------------------------------------------- live changes
    def set_mu(self, mu: float) -> None:
        """Adhesion of the virtual rail under every wheelset (``mu_static``)."""
        for ws in self.wheelsets:
            ws.set_mu(mu)

    def set_filter_enabled(self, enabled: bool) -> None:
        """The disturbance filter of every wheelset on or off."""
        self.filter.set_enabled(enabled)

    def set_torque_demand(self, scale: float | None = None, cap: float | None = None) -> None:
        """Scale the demanded torque ramp (1 = the scenario's) and/or cap it [N m, full scale]."""
        if scale is not None:
            self.demand.set_scale(scale)
        if cap is not None:
            self.demand.set_cap(cap)

    # ------------------------------------------------------------------- one sample
    def tick(self, t: float) -> list[float]:
        """One HIL sample at ``t`` [s]: sensors -> blocks -> actuator torques (held); returns the
        tick's row of signals (module docstring).

        The blocks run through their ``step_values`` (``step`` on plain floats, no input or output
        records built per tick)."""
        m = self.rig.measure()
        est = [
            e.step_values(w_rm, force)
            for e, w_rm, force in zip(self.estimators, m.roller_speed, m.support_force, strict=True)
        ]
        w_hat, _, torque_estimate, tangential_force_est = zip(*est, strict=True)
        applied = self._applied_full  # the torque the estimate reflects: held since the last tick
        flt = self.filter.step_values(torque_estimate, w_hat, m.roller_angle, applied)
        _, velocity, acceleration, axle_loads, _, _ = self.train.step_values(tangential_force_est)
        demand = self.demand.step_values(t)
        row = [t, demand]
        motor_scaled, roller_scaled = [0.0] * N_WHEELSETS, [0.0] * N_WHEELSETS
        phi_T, use_estimate = self.phi_T, self._use_estimate
        for i in range(N_WHEELSETS):
            c_hat, disturbance, band, amplitude, phase = flt[i]
            load, w_hat_i = axle_loads[i], w_hat[i]
            omega_ws, t_sim, omega_dot, relative_sliding, _ = self.wheelsets[i].step_values(
                c_hat, velocity, load
            )
            c_s, sliding, _, _, _ = self.antiskids[i].step_values(
                demand, omega_ws, omega_dot, velocity, acceleration
            )
            u_roller, _, _, speed_error, _ = self.controllers[i].step_values(
                c_hat if use_estimate else c_s,  # the motor torque of the linear term
                t_sim,
                omega_ws,
                w_hat_i,
                -w_hat_i,  # the measured roller speed (noise included)
            )
            motor_scaled[i] = c_s / phi_T
            roller_scaled[i] = u_roller
            applied[i] = c_s
            row += (
                c_s,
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
            )
        self.rig.apply(roller_scaled, motor_scaled)
        row += (velocity, acceleration)
        return row
