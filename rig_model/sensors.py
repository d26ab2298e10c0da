"""Rig sensors (paper section 3.1.1) and ground-truth recording.

What the real MDM rig measures, and therefore all the HIL side may see
(:class:`RigMeasurements`): the roller angular speeds ``w_rm`` (encoders) and the tangential
reaction ``T_mis`` in each roller support (tri-axial load cells).

``T_mis`` of roller j is the longitudinal (x) component of the force the support exerts on the
roller. The roller axis does not move, so Newton's law for the roller gives::

    F_support = m_e a_e - F_contact_on_roller - m g

with ``m_e a_e`` the inertial force of the roller's eccentric masses (its imbalance,
:class:`rig_model.disturbances.RollerImbalance`). The x component is::

    T_mis = (m_e a_e)_x - F_contact_on_roller,x = F_contact_on_wheel,x + (m_e a_e)_x

so ``T_mis > 0`` in traction (the roller pushes the wheel forward, the wheel drives the roller),
the sign of ``T`` in the wheel equation ``J dw/dt = C - T r`` of the estimator (paper eq. (17)).

Everything else (wheel speeds, motor torques, contact forces, lateral displacement ``Gy`` of each
wheelset) is ground truth (:class:`RigTruth`), for evaluation only.
"""

from __future__ import annotations

from dataclasses import dataclass, fields

import numpy as np


@dataclass(frozen=True)
class RigMeasurements:
    """Sensor outputs at ``time`` [s]: ``roller_speed`` w_rm (front, rear) [rad/s about +y],
    ``tangential_force`` T_mis (front, rear) [N], scaled rig values (noise included if enabled)."""

    time: float
    roller_speed: np.ndarray
    tangential_force: np.ndarray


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


class Recorder:
    """Collects :class:`RigMeasurements` and :class:`RigTruth` samples into arrays.

    ``arrays()`` returns ``{"time": (n,), "measured.<field>": (n, ...), "truth.<field>": ...}``;
    the data recorded so far stays available after a failed run.
    """

    def __init__(self) -> None:
        self._measured: list[RigMeasurements] = []
        self._truth: list[RigTruth] = []

    def __len__(self) -> int:
        return len(self._measured)

    def append(self, measured: RigMeasurements, truth: RigTruth) -> None:
        self._measured.append(measured)
        self._truth.append(truth)

    def arrays(self) -> dict[str, np.ndarray]:
        out: dict[str, np.ndarray] = {"time": np.array([m.time for m in self._measured])}
        for prefix, rows, cls in (
            ("measured", self._measured, RigMeasurements),
            ("truth", self._truth, RigTruth),
        ):
            for f in fields(cls):
                if f.name == "time":
                    continue
                out[f"{prefix}.{f.name}"] = np.array([getattr(r, f.name) for r in rows])
        return out
