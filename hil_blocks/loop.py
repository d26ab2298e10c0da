"""The HIL loop of one vehicle on (virtual) roller rigs, 2D (paper Fig. 2, sections 3-4).

Per wheelset ``i = 1..4`` (1 leads; 1-2 front bogie = the MDM rig later, 3-4 rear bogie):

    torque demand C -> anti-skid -> C_s,i (motor torque, full scale) -> rig motors (C_s,i / phi_T)
    rig sensors w_rm,i, T_mis,i (+ imbalance, + noise) -> estimator (w_hat, T_hat, C~)
      -> multi-state filter (optional) -> C_hat,i
    virtual train (T_hat,1..4) -> x', x'', N_i;  wheelset block (C_hat,i, x', N_i) -> w_ws, T_sim
    controller (C_hat,i or C_s,i; T_sim; w_ws; w_hat) -> roller torque u_i (scaled) -> rig

Order inside one :meth:`HilLoop2D.tick` (Simulink discrete-block discipline: every block
produces its outputs from its current state, then updates its state):

1. ``rig.measurements()`` -- the rig state at ``t`` (driven over ``[t - dt, t]`` by the torques
   of the previous tick: **one-tick delay** actuator -> sensor).
2. synthetic imbalance and noise added to the measurements; estimator (its derivative filter
   state updates); multi-state filter.
3. virtual train: outputs at its state ``t`` with ``T_hat(t)`` (feedthrough into the axle loads),
   then it advances to ``t + dt`` -- ``x'`` reacts to ``T_hat`` **one tick later**.
4. wheelset blocks: ``w_ws(t)``, ``T_sim(t)`` from their state; ``w_ws`` reacts to ``C_hat``
   **one tick later**.
5. demand ``C(t)``; anti-skid (state from the current ``w_ws``, ``x'``; its torque limit
   reacts **one tick later**).
6. controllers (pure feedthrough); ``rig.apply(u, C_s / phi_T)`` -- zero-order hold until the
   next tick.

The rig side is pluggable (:class:`Rig` protocol): the loop calls ``apply``, ``measurements``
and, in :meth:`HilLoop2D.run`, ``advance(dt)``. :meth:`HilLoop2D.tick` never advances the rig,
so it can be called from an Exudyn preStep hook whose solver advances the hardware model.
:class:`CombinedRig` joins two rigs (e.g. Exudyn front bogie + 2D rear bogie).

Synthetic imbalance (paper 3.1.3): ``C_D = A sin(theta + phase)`` with ``theta = int w_hat dt``
(the estimated wheel angle, 0 at :meth:`HilLoop2D.reset`)
and ``A = m e r w_hat^2`` (torque), added to the measured force as ``m e w_hat^2 sin(...)``
(``m e`` in kg m at the scale of the rig: the full-scale torque amplitude is
``phi_T m e r_s w^2``).

Example::

    >>> from rig_model.config import load_rig, load_vehicle
    >>> loop = HilLoop2D(HilLoopConfig(), load_vehicle("vehicles/manchester_wagon.toml"),
    ...                  load_rig("rigs/mdm_1to5.toml"))
    >>> rec = loop.run(0.1)
    >>> rec["omega_ws"].shape
    (100, 4)
"""

from __future__ import annotations

import math
from array import array
from collections.abc import Sequence
from typing import Annotated, Literal, Protocol

import numpy as np
from pydantic import Field

from hil_blocks.adhesion import AdhesionConfig
from hil_blocks.antiskid import AntiSkid, AntiSkidConfig
from hil_blocks.controller import Controller, ControllerConfig
from hil_blocks.estimator import EstimatorConfig, TorqueEstimator
from hil_blocks.multistate_filter import MultiStateFilter, MultiStateFilterConfig
from hil_blocks.noise import MeasurementNoise, NoiseConfig
from hil_blocks.torque_demand import TorqueRamp, TorqueRampConfig
from hil_blocks.virtual_roller_rig import (
    VirtualRollerRig,
    VirtualRollerRigConfig,
    VirtualRollerRigSet,
)
from hil_blocks.virtual_train import N_WHEELSETS, VirtualTrain, VirtualTrainConfig
from hil_blocks.wheelset import WheelsetBlock, WheelsetConfig
from rig_model.config import RigConfig, StrictModel, VehicleConfig


class Rig(Protocol):
    """The hardware side of the loop (scaled): 2D virtual rigs, the Exudyn model, or both."""

    def apply(self, roller_torques_scaled: Sequence[float], motor_torques_scaled: Sequence[float]) -> None:
        """Hold these roller torques (about the rollers' +y axes) and bogie motor torques [N m]
        (one per wheelset; the loop passes lists of floats)."""

    def advance(self, dt: float) -> None:
        """Integrate the hardware over one sample ``dt`` [s] with the held torques."""

    def measurements(self) -> tuple[Sequence[float], Sequence[float]]:
        """``(w_rm [rad/s], t_mis [N, scaled])`` per wheelset at the current time (lists or
        arrays)."""


class CombinedRig:
    """Several rigs seen as one, each serving a contiguous block of wheelsets in order."""

    def __init__(self, rigs: list[Rig], counts: list[int]) -> None:
        if len(rigs) != len(counts) or not rigs:
            raise ValueError("CombinedRig: give one wheelset count per rig")
        self.rigs = rigs
        self._slices = []
        start = 0
        for n in counts:
            self._slices.append(slice(start, start + n))
            start += n

    def apply(self, roller_torques_scaled: Sequence[float], motor_torques_scaled: Sequence[float]) -> None:
        for rig, sl in zip(self.rigs, self._slices, strict=True):
            rig.apply(roller_torques_scaled[sl], motor_torques_scaled[sl])

    def advance(self, dt: float) -> None:
        for rig in self.rigs:
            rig.advance(dt)

    def measurements(self) -> tuple[list[float], list[float]]:
        w_rm: list[float] = []
        t_mis: list[float] = []
        for rig in self.rigs:
            w, f = rig.measurements()
            w_rm += _floats(w)
            t_mis += _floats(f)
        return w_rm, t_mis


class ImbalanceConfig(StrictModel):
    """Synthetic imbalance disturbance on ``T_mis``: ``m e`` [kg m, rig scale], phase [rad].

    0 = off. Example: 3e-4 kg m gives ``phi_T m e r_s w^2 = 1.9 kN m`` full scale at 150 rad/s
    (the paper's unfiltered error is 1-2.5 kN m).
    """

    mass_eccentricity_scaled: Annotated[float, Field(ge=0.0)] = 0.0
    phase: float = 0.0


class HilLoopConfig(StrictModel):
    """Everything of the 2D HIL loop. ``initial_omega`` [rad/s] overrides the initial speeds of
    the wheelset blocks, the virtual rigs and the train (``x' = w r``); ``dt`` [s] is the HIL
    sample time. ``controller_motor_torque``: the motor torque of the controller's linear term,
    the estimate ``C_hat`` (paper Fig. 2) or the commanded ``C_s``. ``estimator_inertia``: the
    ``J_B`` of the estimator -- ``"wheelset"`` (the rig wheelset's spin inertia, exact when
    ``T_mis`` is the contact force, as in the virtual rig and :mod:`rig_model.sensors`) or
    ``"wheelset_and_roller"`` (the paper's wording, ``J_w + J_R (r/R)^2``). With the latter the
    estimate carries ``J_R (r/R)^2 dw/dt`` too much, which the controller's linear term feeds
    back with the gain ``1 - J_B phi_T / J = -2.2`` (default rig): measured here, the loop then
    loses tracking (|w_ws - w_hat| ~ 1.3 rad/s); kept only to show it."""

    dt: Annotated[float, Field(gt=0.0, le=0.01)] = 1e-3
    initial_omega: Annotated[float, Field(ge=0.0)] = 150.0
    torque_demand: TorqueRampConfig = TorqueRampConfig()
    adhesion: AdhesionConfig = AdhesionConfig()
    wheelset: WheelsetConfig = WheelsetConfig()
    train: VirtualTrainConfig = VirtualTrainConfig()
    antiskid: AntiSkidConfig = AntiSkidConfig()
    controller: ControllerConfig = ControllerConfig()
    controller_motor_torque: Literal["estimated", "commanded"] = "estimated"
    virtual_rig: VirtualRollerRigConfig = VirtualRollerRigConfig()
    estimator: EstimatorConfig = EstimatorConfig()
    estimator_inertia: Literal["wheelset", "wheelset_and_roller"] = "wheelset"
    filter: MultiStateFilterConfig = MultiStateFilterConfig()
    noise: NoiseConfig = NoiseConfig()
    noise_seed: int = 0
    imbalance: ImbalanceConfig = ImbalanceConfig()


# recorded signals, SIGNAL_UNITS gives the units. Per-tick row layout: time, demand, then
# PER_WHEELSET for wheelset 1, 2, 3, 4, then TRAIN.
PER_WHEELSET: tuple[str, ...] = (
    "torque_real_full",
    "torque_estimated_full",
    "torque_filtered_full",
    "disturbance_filtered_full",
    "imbalance_torque_full",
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
TRAIN: tuple[str, ...] = ("train_velocity", "train_acceleration")
SIGNAL_UNITS: dict[str, str] = {
    "time": "s",
    "torque_demand_full": "N m",
    "torque_real_full": "N m",
    "torque_estimated_full": "N m",
    "torque_filtered_full": "N m",
    "disturbance_filtered_full": "N m",
    "imbalance_torque_full": "N m",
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
_N_COLS = 2 + len(PER_WHEELSET) * N_WHEELSETS + len(TRAIN)


class HilLoop2D:
    """One vehicle (4 wheelsets) in the HIL loop; ``tick(t)`` = one controller sample.

    ``rig`` defaults to four 2D virtual roller rigs (:class:`VirtualRollerRigSet`); any
    :class:`Rig` serving 4 wheelsets works. Its wheelset and roller inertias should match the
    controller's (``ControllerConfig.rig_wheelset_inertia_scaled``, ``RigConfig.roller``),
    otherwise the mismatch acts as a parameter uncertainty. Recorded
    signals (:data:`SIGNAL_UNITS`, one row per tick) are returned by :meth:`record` /
    :meth:`run` as a dict of numpy arrays, ``(n_ticks,)`` or ``(n_ticks, 4)``.
    ``torque_real_full`` is the motor torque commanded at that tick (applied from ``t`` on);
    ``speed_error = w_ws - w_hat``.
    """

    def __init__(
        self,
        config: HilLoopConfig,
        vehicle: VehicleConfig,
        rig_config: RigConfig,
        rig: Rig | None = None,
    ) -> None:
        self.config = config
        dt = config.dt
        self.dt = dt
        scaling = rig_config.scaling
        self.phi_T = scaling.torque
        w0 = config.initial_omega
        r_full = vehicle.wheelset.nominal_wheel_radius
        if rig is None:
            rig_cfg = config.virtual_rig.model_copy(update={"initial_omega": w0})
            rig = VirtualRollerRigSet(
                [VirtualRollerRig(rig_cfg, vehicle, rig_config, dt) for _ in range(N_WHEELSETS)]
            )
        n_measured = len(rig.measurements()[0])
        if n_measured != N_WHEELSETS:
            raise ValueError(
                f"HilLoop2D: the rig must serve {N_WHEELSETS} wheelsets, it measures {n_measured}"
            )
        self.rig = rig
        train_cfg = config.train.model_copy(update={"initial_velocity": w0 * r_full})
        self.train = VirtualTrain(train_cfg, vehicle, dt)
        ws_cfg = config.wheelset.model_copy(update={"initial_omega": w0})
        self.wheelsets = [WheelsetBlock(ws_cfg, config.adhesion, vehicle, dt) for _ in range(N_WHEELSETS)]
        self.antiskids = [AntiSkid(config.antiskid, r_full, dt) for _ in range(N_WHEELSETS)]
        self.controllers = [
            Controller(config.controller, vehicle, rig_config, dt) for _ in range(N_WHEELSETS)
        ]
        ctl = self.controllers[0]
        j_est_scaled = ctl.J_w_scaled if config.estimator_inertia == "wheelset" else ctl.J_B_scaled
        self.estimators = [
            TorqueEstimator(config.estimator, dt, r_full, j_est_scaled * scaling.inertia, scaling)
            for _ in range(N_WHEELSETS)
        ]
        self.filters = [MultiStateFilter(config.filter, dt) for _ in range(N_WHEELSETS)]
        self.noises = [
            MeasurementNoise(config.noise, dt, seed=config.noise_seed + i) for i in range(N_WHEELSETS)
        ]
        self.demand = TorqueRamp(config.torque_demand, dt)
        self._me = config.imbalance.mass_eccentricity_scaled
        self._phase = config.imbalance.phase
        self._r_scaled = r_full / scaling.length
        self._use_estimate = config.controller_motor_torque == "estimated"
        self._noise_on = config.noise.enabled
        self.reset()

    def reset(self) -> None:
        """Every block back to its initial state, recording cleared (the rig is not reset)."""
        self.train.reset()
        for blocks in (self.wheelsets, self.antiskids, self.estimators, self.filters, self.noises):
            for b in blocks:
                b.reset()
        self._theta = [0.0] * N_WHEELSETS
        self._rows = array("d")  # flat row-major record, _N_COLS values per tick

    def tick(self, t: float) -> None:
        """One HIL sample at time ``t`` [s]: sensors -> blocks -> actuator torques (held)."""
        dt = self.dt
        w_rm_seq, t_mis_seq = self.rig.measurements()
        w_rm, t_mis = _floats(w_rm_seq), _floats(t_mis_seq)
        est, flt, imb = [], [], []
        for i in range(N_WHEELSETS):
            w_meas = w_rm[i]
            force = t_mis[i]
            if self._me:
                w_h = -w_meas
                dist = self._me * w_h * w_h * math.sin(self._theta[i] + self._phase)
                force += dist
                self._theta[i] += w_h * dt
                imb.append(dist * self._r_scaled * self.phi_T)
            else:
                imb.append(0.0)
            if self._noise_on:
                n = self.noises[i].step()
                w_meas += n.w_rm
                force += n.t_mis
            e = self.estimators[i].step(w_meas, force)
            est.append(e)
            flt.append(self.filters[i].step(e.torque_estimate_full, e.w_hat))
        tr = self.train.step([e.tangential_force_full for e in est])
        velocity, acceleration = tr.velocity, tr.acceleration
        demand = self.demand.step(t).torque_full
        motor_scaled, roller_scaled = [], []
        row = [t, demand]
        for i in range(N_WHEELSETS):
            e, f = est[i], flt[i]
            c_hat = f.torque_filtered
            load = tr.axle_loads[i]
            ws = self.wheelsets[i].step(c_hat, velocity, load)
            asd = self.antiskids[i].step(demand, ws.omega, ws.omega_dot, velocity, acceleration)
            c_s = asd.torque_full
            ctl = self.controllers[i].step(
                c_hat if self._use_estimate else c_s,
                ws.tangential_force_full,
                ws.omega,
                e.w_hat,
                -e.w_hat,  # measured roller speed (noise included)
            )
            u = ctl.roller_torque_scaled
            motor_scaled.append(c_s / self.phi_T)
            roller_scaled.append(u)
            row += (
                c_s,
                e.torque_estimate_full,
                c_hat,
                f.disturbance,
                imb[i],
                ws.omega,
                e.w_hat,
                ctl.speed_error,
                asd.sliding,
                f.band,
                load,
                u,
                ws.tangential_force_full,
                e.tangential_force_full,
                ws.relative_sliding,
            )
        self.rig.apply(roller_scaled, motor_scaled)
        row += (velocity, acceleration)
        self._rows.extend(row)

    def run(self, duration: float, t0: float = 0.0) -> dict[str, np.ndarray]:
        """``round(duration / dt)`` ticks at ``t0 + k dt``, each followed by ``rig.advance(dt)``."""
        n = round(duration / self.dt)
        for k in range(n):
            self.tick(t0 + k * self.dt)
            self.rig.advance(self.dt)
        return self.record()

    def record(self) -> dict[str, np.ndarray]:
        """The recorded signals so far (copies): ``(n_ticks,)`` or ``(n_ticks, 4)`` arrays."""
        data = np.frombuffer(self._rows, dtype=float).reshape(-1, _N_COLS)
        n_ws = len(PER_WHEELSET)
        out: dict[str, np.ndarray] = {"time": data[:, 0].copy(), "torque_demand_full": data[:, 1].copy()}
        for j, name in enumerate(PER_WHEELSET):
            out[name] = data[:, 2 + j : 2 + n_ws * N_WHEELSETS : n_ws].copy()
        for j, name in enumerate(TRAIN):
            out[name] = data[:, 2 + n_ws * N_WHEELSETS + j].copy()
        return out


def _floats(values: Sequence[float] | np.ndarray) -> list[float]:
    """Plain Python floats (fast scalar arithmetic in the tick)."""
    return values.tolist() if isinstance(values, np.ndarray) else [float(v) for v in values]
