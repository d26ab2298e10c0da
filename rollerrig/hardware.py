"""The rig side of a scenario: which wheelsets run on which rig (paper Figs 1-2, section 3.1.5).

``backend = "3d"``: the front bogie (wheelsets 1-2) on the Exudyn MDM rig
(:class:`rollerrig.rig_model.exudyn_rig.model.RigModel`), the rear bogie (3-4) on the 2D virtual second rig
(:class:`rollerrig.rig_model.virtual_rig.VirtualRigSet`), joined by :class:`CombinedRig`. ``"2d"``: all
four on 2D virtual rigs, which then also carry the stand-in of the MDM rig's imbalance.
Both rigs take the scenario's one measurement-noise config (``[disturbances.noise]``).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from typing import Protocol

from rollerrig.rig_model.base.vehicle import N_WHEELSETS
from rollerrig.rig_model.out_of_round import pack_rotors
from rollerrig.rig_model.sensors import RigMeasurements
from rollerrig.rig_model.virtual_rig import VirtualRigSet, synthetic_imbalance
from rollerrig.scenario import Scenario, has_rig_imbalance


class Hardware(Protocol):
    """A rig serving some wheelsets: the diagram's ports plus what the simulation drives."""

    @property
    def time(self) -> float:
        """State time [s]."""

    @property
    def radius_ratios(self) -> list[float]:
        """Roller-to-wheel rolling-radius ratio of each wheelset's pair (the rig's calibration)."""

    def measure(self) -> RigMeasurements: ...

    def prepared(self) -> bool:
        """Nothing to do ahead of need (:meth:`prepare`)."""

    def prepare(self) -> bool:
        """Work done ahead of need (a noise block), when the caller has time; True if any."""

    def apply(
        self, roller_torques_scaled: Sequence[float], motor_torques_scaled: Sequence[float]
    ) -> None: ...

    def advance(self, t_end: float, pre_step: Callable[[float], None] | None = None) -> None:
        """Integrate to ``t_end`` [s], calling ``pre_step(t)`` with the state time before each
        integration step."""

    def stop(self) -> None:
        """End a running :meth:`advance` early."""

    def wheelset_truth(self) -> tuple[list[float], list[float], list[float]]:
        """Wheel speeds [rad/s], lateral displacements [m, scaled], imbalance forces [N, scaled]."""

    def device_truth(self) -> tuple[list[float], list[float], list[float], list[float]]:
        """After a tick: delivered roller and bogie motor torques [N m, scaled], true and
        measured roller speeds [rad/s] (``docs/devices.md``)."""


class CombinedRig:
    """The MDM rig (``primary``, integrated by its own solver) and the virtual second rig
    (``secondary``, sampled at the HIL sample time) seen as one rig of the vehicle's wheelsets,
    in that order. The secondary follows the primary: before each of the primary's steps it is
    brought to the last sample time at or before the primary's state time, so both are measured
    at the same time and hold the same tick's torques."""

    def __init__(self, primary: Hardware, secondary: VirtualRigSet, n_primary: int) -> None:
        self.primary, self.secondary, self._n = primary, secondary, n_primary

    @property
    def time(self) -> float:
        return self.primary.time

    @property
    def radius_ratios(self) -> list[float]:
        return self.primary.radius_ratios + self.secondary.radius_ratios

    def measure(self) -> RigMeasurements:
        a, b = self.primary.measure(), self.secondary.measure()
        return RigMeasurements(
            a.time,
            a.roller_speed + b.roller_speed,
            a.roller_angle + b.roller_angle,
            a.support_force + b.support_force,
        )

    def prepared(self) -> bool:
        return self.primary.prepared() and self.secondary.prepared()

    def prepare(self) -> bool:
        return self.primary.prepare() or self.secondary.prepare()

    def apply(self, roller_torques_scaled: Sequence[float], motor_torques_scaled: Sequence[float]) -> None:
        n = self._n
        self.primary.apply(roller_torques_scaled[:n], motor_torques_scaled[:n])
        self.secondary.apply(roller_torques_scaled[n:], motor_torques_scaled[n:])

    def advance(self, t_end: float, pre_step: Callable[[float], None] | None = None) -> None:
        def step(t: float) -> None:
            self.secondary.advance(t)
            if pre_step is not None:
                pre_step(t)

        self.primary.advance(t_end, step)
        self.secondary.advance(self.primary.time)

    def stop(self) -> None:
        self.primary.stop()
        self.secondary.stop()

    def wheelset_truth(self) -> tuple[list[float], list[float], list[float]]:
        a, b = self.primary.wheelset_truth(), self.secondary.wheelset_truth()
        return a[0] + b[0], a[1] + b[1], a[2] + b[2]

    def device_truth(self) -> tuple[list[float], list[float], list[float], list[float]]:
        a, b = self.primary.device_truth(), self.secondary.device_truth()
        return a[0] + b[0], a[1] + b[1], a[2] + b[2], a[3] + b[3]


def out_of_round_rotors(scenario: Scenario) -> list[tuple[tuple[float, ...], tuple[float, ...]]] | None:
    """The packed (wheel, roller) of each 2D rig, standing in for the MDM wheelset and roller at
    its place in the bogie (as the imbalance), or None when all are round
    (:func:`rollerrig.rig_model.out_of_round.pack_rotors`)."""
    rows = pack_rotors(
        scenario.config.disturbances.out_of_round,
        scenario.vehicle.wheelset.nominal_wheel_radius / scenario.rig.scaling.length,
        scenario.rig.roller.radius,
    )
    if not rows:
        return None
    return [(rows[i % 2], rows[2 + i % 2]) for i in range(N_WHEELSETS)]


def build_hardware(scenario: Scenario) -> tuple[Hardware, object | None]:
    """The rig of ``scenario`` for all four wheelsets and the Exudyn model (None with ``2d``)."""
    c = scenario.config
    dt = c.hil.dt
    virtual = c.virtual_rig.model_copy(update={"initial_omega": c.hil.initial_omega})
    noise = c.disturbances.noise
    if c.backend == "2d":
        imbalances = None
        if has_rig_imbalance(c.disturbances):
            # each 2D rig stands in for the MDM wheelset at its place in the bogie
            imbalances = [synthetic_imbalance(c.disturbances, i % 2) for i in range(N_WHEELSETS)]
        shapes = out_of_round_rotors(scenario)
        if c.devices.ideal:
            rigs = VirtualRigSet(
                virtual,
                scenario.vehicle,
                scenario.rig,
                dt,
                N_WHEELSETS,
                noise,
                imbalances,
                out_of_round=shapes,
            )
            return rigs, None
        # realistic devices on the MDM rig's two wheelsets only, as with the 3D backend (the rear
        # bogie's virtual rig is software); the noise seeds follow the wheelset index as in one set
        imbalances = imbalances or [(0j, 0j)] * N_WHEELSETS
        shapes = shapes or [None] * N_WHEELSETS
        mdm = VirtualRigSet(
            virtual, scenario.vehicle, scenario.rig, dt, 2, noise, imbalances[:2], devices=c.devices,
            out_of_round=shapes[:2],
        )  # fmt: skip
        rear = VirtualRigSet(
            virtual, scenario.vehicle, scenario.rig, dt, N_WHEELSETS - 2, noise, imbalances[2:], first=2,
            out_of_round=shapes[2:],
        )  # fmt: skip
        return CombinedRig(mdm, rear, 2), None
    from rollerrig.rig_model.exudyn_rig.model import RigModel  # Exudyn only when the 3D backend is used

    model = RigModel(scenario.rig_model_config(), sample_time=dt)
    rear = VirtualRigSet(virtual, scenario.vehicle, scenario.rig, dt, N_WHEELSETS - 2, noise, first=2)
    return CombinedRig(model, rear, 2), model
