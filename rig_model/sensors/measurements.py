"""Rig sensors (paper section 3.1.1) and the ground truth kept for evaluation.

What the real MDM rig measures, and therefore all the HIL side may see
(:class:`RigMeasurements`, the ``measure()`` port of both rigs): the roller angular speeds
``w_rm`` and angles (encoders) and the tangential reaction ``T_mis`` in each roller support
(tri-axial load cells), with the measurement noise of :class:`Sensors` when enabled.

``T_mis`` of roller j is the longitudinal (x) component of the force the support exerts on the
roller. The roller axis does not move, so Newton's law for the roller gives::

    F_support = m_e a_e - F_contact_on_roller - m g

with ``m_e a_e`` the inertial force of the roller's eccentric masses (its imbalance,
:class:`rollerrig.rig_model.exudyn_rig.disturbances.RollerImbalance`). The x component is::

    T_mis = (m_e a_e)_x - F_contact_on_roller,x = F_contact_on_wheel,x + (m_e a_e)_x

so ``T_mis > 0`` in traction (the roller pushes the wheel forward, the wheel drives the roller),
the sign of ``T`` in the wheel equation ``J dw/dt = C - T r`` of the estimator (paper eq. (17)).

Everything else (wheel speeds, motor torques, contact forces, lateral displacement ``Gy`` of each
wheelset) is ground truth (:class:`RigTruth`), for evaluation only.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from rollerrig.rig_model.config import DevicesConfig, SensorNoiseConfig
from rollerrig.rig_model.sensors.devices import DelayLine, Encoder, ForceSensor
from rollerrig.rig_model.sensors.noise import MeasurementNoise

REFILL_STAGGER = MeasurementNoise.BLOCK // 4
"""Ticks between the noise refills of two consecutive wheelsets (of the four of a run)."""


@dataclass(slots=True)
class RigMeasurements:
    """Sensor outputs at ``time`` [s], one entry per wheelset of the rig (scaled values, noise
    included if enabled): ``roller_speed`` w_rm [rad/s about +y], ``roller_angle`` [rad about
    +y, 0 at the start] and ``support_force`` T_mis [N].

    A value: never change one (a second read at the same time returns the same record). Not
    ``frozen``: a frozen dataclass costs 0.7 us to build instead of 0.2 us, and the 3D backend
    builds three per HIL tick (:class:`rollerrig.hardware.CombinedRig`)."""

    time: float
    roller_speed: list[float]
    roller_angle: list[float]
    support_force: list[float]


class Sensors:
    """The encoders and load cells of ``count`` wheelset-roller pairs: measurement noise
    (:class:`rollerrig.rig_model.sensors.noise.MeasurementNoise`, seeds ``noise.seed + first + i``, one sample
    per ``sample_time``; refills :data:`REFILL_STAGGER` ticks apart from one wheelset to the next)
    added to the true values. Reading twice at the same state time gives the
    same sample (the noise belongs to the sample, not to the read).

    ``devices`` (realistic): the true values go first through the encoders, the load cells and
    the acquisition latency of :mod:`rollerrig.rig_model.sensors.devices`, then the noise is added; ideal
    or None: the true values as they are."""

    def __init__(
        self,
        noise: SensorNoiseConfig,
        sample_time: float,
        count: int,
        first: int = 0,
        devices: DevicesConfig | None = None,
    ) -> None:
        self.enabled = noise.enabled
        self._devices: list[tuple[Encoder, ForceSensor]] | None = None
        if devices is not None and not devices.ideal:
            self._devices = [
                (Encoder(devices.encoder, sample_time), ForceSensor(devices.force_sensor, sample_time))
                for _ in range(count)
            ]
        self._latency = DelayLine(devices.latency_ticks if devices is not None else 0)
        self._noise = [
            MeasurementNoise(
                noise, sample_time, seed=noise.seed + first + i, lead=(first + i) * REFILL_STAGGER
            )
            for i in range(count)
        ]
        self._last: RigMeasurements | None = None

    def reset(self) -> None:
        for n in self._noise:
            n.reset()
        for encoder, load_cell in self._devices or ():
            encoder.reset()
            load_cell.reset()
        self._latency.reset()
        self._last = None

    @property
    def prepared(self) -> bool:
        """Every noise generator has its next block."""
        return all(n.prepared for n in self._noise)

    def prepare(self) -> bool:
        """Make the next block of one noise generator that has none yet
        (:meth:`rollerrig.rig_model.sensors.noise.MeasurementNoise.prepare`); True if one was made."""
        return any(n.prepare() for n in self._noise)

    def read(
        self,
        time: float,
        roller_speed: Sequence[float],
        roller_angle: Sequence[float],
        force: Sequence[float],
    ) -> RigMeasurements:
        """The measurements of the true ``roller_speed`` [rad/s], ``roller_angle`` [rad] and
        support ``force`` [N] at state ``time`` [s]."""
        last = self._last
        if last is not None and last.time == time:
            return last
        speed, angle, force = _floats(roller_speed), _floats(roller_angle), _floats(force)
        if self._devices is not None:
            for i, (encoder, load_cell) in enumerate(self._devices):
                angle[i], speed[i] = encoder.read(time, angle[i], speed[i])
                force[i] = load_cell.read(force[i])
            speed, angle, force = (list(v) for v in self._latency.push((speed, angle, force)))
        if self.enabled:
            for i, n in enumerate(self._noise):
                w_rm_noise, t_mis_noise = n.step_values()
                speed[i] += w_rm_noise
                force[i] += t_mis_noise
        self._last = RigMeasurements(time, speed, angle, force)
        return self._last


def _floats(values: Sequence[float] | np.ndarray) -> list[float]:
    """A new list of Python floats (``ndarray.tolist`` for arrays: one call, no per-item boxing)."""
    return values.tolist() if isinstance(values, np.ndarray) else [float(v) for v in values]


@dataclass(frozen=True)
class RigTruth:
    """Ground truth at ``time`` [s], scaled rig values, (front, rear) unless stated.

    ``wheel_speed`` spin of each wheelset about its axle [rad/s]; ``roller_speed`` [rad/s];
    ``motor_torque`` bogie motor torques [N m]; ``roller_torque`` roller motor torques [N m];
    ``lateral_displacement`` Gy of each axle centre [m]; ``yaw`` of each wheelset [rad];
    ``support_force`` (2, 3) roller support reactions [N]; per wheel (front-left, front-right,
    rear-left, rear-right): ``normal_force`` [N], ``longitudinal_force`` / ``lateral_force`` [N]
    (tangential Tx, Ty on the wheel), ``contact_force`` (4, 3) total force on each wheel [N],
    ``creepage_long`` [-] (of the first contact of each pair; 0 if lifted), ``contact_count``.
    """

    time: float
    wheel_speed: np.ndarray
    roller_speed: np.ndarray
    motor_torque: np.ndarray
    roller_torque: np.ndarray
    lateral_displacement: np.ndarray
    yaw: np.ndarray
    support_force: np.ndarray
    normal_force: np.ndarray
    longitudinal_force: np.ndarray
    lateral_force: np.ndarray
    contact_force: np.ndarray
    creepage_long: np.ndarray
    contact_count: np.ndarray


def support_reaction(
    contact_force_on_roller: np.ndarray, imbalance_inertial_force: np.ndarray, weight: np.ndarray
) -> np.ndarray:
    """Force of the support on a fixed-axis roller [N]: ``m_e a_e - F_contact - m g``.

    ``weight`` is the roller's weight vector ``m g`` (global, pointing down)."""
    return imbalance_inertial_force - contact_force_on_roller - weight
