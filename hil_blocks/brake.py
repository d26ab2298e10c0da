"""Braking system of one wheelset: the driver's (or ATP's) brake demand and a pneumatic brake
cylinder modulated by the WSP valves; its torque goes to the rig's bogie motor (full scale).

Demand (``[hil.brake]``): a brake step at ``delay`` [s] to ``level`` [-] of the full service
pressure, or a ``profile`` of ``(t, level)`` points (linear in between, held after the last)::

    p_demand(t) = pressure_max * level(t)                                               [bar]

Cylinder (one per wheelset, pressure ``p`` [bar]): the demand and the WSP valve command reach
the cylinder after the dead time ``T_d`` (valves and pipe), then, per valve state (the states
of :mod:`rollerrig.hil_blocks.wsp`)::

    apply  (0):  dp/dt = (p_demand - p) / tau_fill       distributor fills (or releases)
    hold   (1):  dp/dt = 0                               hold valve closed
    dump   (2):  dp/dt = -p / tau_dump                   dump valve vents the cylinder
    refill (3):  dp/dt = (p_demand - p) / tau_refill     hold valve pulsed: slower refill

integrated exactly over a sample (``p += (p_target - p)(1 - exp(-dt / tau))``) and bounded to
``[0, pressure_max]``. Pressure to torque (the brake rigging: piston area, lever ratio, pad
friction and radius in one gain), with the return spring's pressure ``p_0``::

    C_brake = -torque_max (p - p_0)^+ / (pressure_max - p_0)                          [N m]

negative: it opposes the forward rolling wheel (``w > 0``). A friction brake cannot turn a
wheel backwards: on a locked wheel (``w = 0``) it holds with just the torque that keeps the
wheel at rest (the diagram applies ``max(C_brake, T r)``, :mod:`rollerrig.hil_blocks.diagram`).

Parameters (full scale; docs/braking.md gives the reasoning): ``pressure_max`` 3.8 bar, the
maximum brake-cylinder pressure of a UIC passenger brake (UIC 540 / EN 15355: 3.8 +- 0.1 bar);
``tau_fill`` 1.2 s, so that the application reaches 95 % in 3 tau = 3.6 s, inside the 3-5 s
filling time of the passenger "P" brake (UIC 540, EN 15355); ``tau_dump`` 0.2 s and
``tau_refill`` 1.0 s, WSP dump and pulsed refill through the WSP valve (design values: the
valve vents the cylinder an order of magnitude faster than the distributor fills it, which a
WSP needs to follow a slide at its ~1-2 Hz cycle); dead time 50 ms (valve response); ``p_0``
0.3 bar (return spring); ``torque_max`` 6 kN m per wheelset at full pressure: the 44.5 t
vehicle with 0.46 m wheels then brakes at 4 x 6 kN m / 0.46 m / 44.5 t = 1.17 m/s^2 on dry rail,
a full-service passenger deceleration, and locks the wheels below mu = 0.12.

Discrete-block order: the torque of a tick comes from the pressure of the current state, then
the pressure advances with the inputs (a valve command acts after the dead time, at least one
tick later).

Example::

    >>> cyl = BrakeCylinder(BrakeCylinderConfig(), dt=1e-3)
    >>> for _ in range(20_000):
    ...     p, torque = cyl.step_values(3.8, 0)
    >>> round(p, 3), round(torque)
    (3.8, -6000)
"""

from __future__ import annotations

import math
from typing import Annotated

import numpy as np
from pydantic import Field, model_validator

from rollerrig.hil_blocks.block import Floats, MutableFloats, require_positive
from rollerrig.rig_model.base.config import StrictModel

APPLY, HOLD, DUMP, REFILL = 0, 1, 2, 3
"""Valve states (the WSP's commands, :mod:`rollerrig.hil_blocks.wsp`)."""


class BrakeCylinderConfig(StrictModel):
    """Pneumatic brake cylinder and rigging (module docstring for the values and sources)."""

    pressure_max: Annotated[float, Field(gt=0.0, le=10.0)] = 3.8
    pressure_offset: Annotated[float, Field(ge=0.0)] = 0.3
    tau_fill: Annotated[float, Field(gt=0.0, le=30.0)] = 1.2
    tau_dump: Annotated[float, Field(gt=0.0, le=30.0)] = 0.2
    tau_refill: Annotated[float, Field(gt=0.0, le=30.0)] = 1.0
    dead_time: Annotated[float, Field(ge=0.0, le=1.0)] = 0.05
    torque_max: Annotated[float, Field(gt=0.0, le=20000.0)] = 6000.0

    @model_validator(mode="after")
    def _offset_below_max(self) -> BrakeCylinderConfig:
        if not self.pressure_offset < self.pressure_max:
            raise ValueError(
                f"pressure_offset ({self.pressure_offset}) must be below pressure_max ({self.pressure_max})"
            )
        return self


class BrakeConfig(StrictModel):
    """Scenario section ``[hil.brake]``: off by default (the paper's traction scenarios).

    ``delay`` [s] and ``level`` [-] of the brake step, or ``profile`` ``[[t, level], ...]``
    (times increasing; replaces the step); ``cylinder`` the actuator.
    """

    enabled: bool = False
    delay: Annotated[float, Field(ge=0.0)] = 0.5
    level: Annotated[float, Field(ge=0.0, le=1.0)] = 1.0
    profile: list[tuple[Annotated[float, Field(ge=0.0)], Annotated[float, Field(ge=0.0, le=1.0)]]] | None = (
        None
    )
    cylinder: BrakeCylinderConfig = BrakeCylinderConfig()

    @model_validator(mode="after")
    def _profile_ordered(self) -> BrakeConfig:
        if self.profile is not None:
            times = [t for t, _ in self.profile]
            if not times or any(b <= a for a, b in zip(times, times[1:], strict=False)):
                raise ValueError(f"profile times must be increasing and not empty, got {times}")
        return self


class BrakeDemand:
    """The demanded brake-cylinder pressure [bar] as a function of time (module docstring)."""

    def __init__(self, config: BrakeConfig) -> None:
        self.config = config
        p_max = config.cylinder.pressure_max
        if config.profile is not None:
            self._times = np.array([t for t, _ in config.profile])
            self._levels = np.array([lv for _, lv in config.profile])
        else:
            self._times = np.array([config.delay])
            self._levels = np.array([config.level])
        self._p_max = p_max
        self.scale = 1.0

    def reset(self) -> None:
        """Stateless (the live scale stays)."""

    def set_scale(self, scale: float) -> None:
        """The dashboard's brake control: the demand times ``scale`` in [0, 1]."""
        if not 0.0 <= scale <= 1.0:
            raise ValueError(f"BrakeDemand.set_scale: scale must be in [0, 1], got {scale!r}")
        self.scale = float(scale)

    def step_values(self, t: float) -> float:
        """Demanded pressure [bar] at ``t`` [s]."""
        if not self.config.enabled:
            return 0.0
        if self.config.profile is None:
            level = self.config.level if t >= self.config.delay else 0.0
        elif t < self._times[0]:
            level = 0.0
        else:
            level = float(np.interp(t, self._times, self._levels))
        return self.scale * level * self._p_max


def cylinder_torque(params: Floats, pressure: float) -> float:
    """Brake torque [N m, full scale, <= 0] at ``pressure`` [bar]: ``-gain (p - p_0)^+``;
    ``params`` as :attr:`BrakeCylinder.params`."""
    return -params[0] * max(0.0, pressure - params[1])


def cylinder_step(
    params: Floats, state: MutableFloats, pressure_demand: float, valve: int
) -> tuple[float, float]:
    """One step of the cylinder (module docstring) on plain floats: ``params = [gain, p_0,
    p_max, delay, alpha_apply, alpha_hold, alpha_dump, alpha_refill]``
    (:attr:`BrakeCylinder.params`; ``delay`` the dead time in ticks), ``state = [p, head,
    demands of the dead-time line..., valve states of the line...]`` (updated in place: a ring
    buffer, ``head`` its oldest entry). Returns ``(pressure [bar], torque [N m])`` now, then the
    pressure advances with the demand and valve state that leave the dead time. The one copy of
    the maths: the class and the compiled tick (:mod:`rollerrig.compiled_tick`) call it."""
    p = state[0]
    torque = cylinder_torque(params, p)
    delay = int(params[3])
    if delay == 0:
        demand, valve_state = pressure_demand, valve
    else:
        head = int(state[1])
        demand, valve_state = state[2 + head], int(state[2 + delay + head])
        state[2 + head], state[2 + delay + head] = pressure_demand, valve
        state[1] = (head + 1) % delay
    p_max = params[2]
    target = 0.0 if valve_state == DUMP else min(demand, p_max)
    state[0] = min(p_max, max(0.0, p + (target - p) * params[4 + valve_state]))
    return p, torque


class BrakeCylinder:
    """Pressure dynamics with dead time and valve states, and the pressure-to-torque gain."""

    def __init__(self, config: BrakeCylinderConfig, dt: float) -> None:
        require_positive("BrakeCylinder", dt=dt)
        self.config = config
        self.dt = dt
        delay = round(config.dead_time / dt)
        alpha = {  # per valve state
            APPLY: 1.0 - math.exp(-dt / config.tau_fill),
            HOLD: 0.0,
            DUMP: 1.0 - math.exp(-dt / config.tau_dump),
            REFILL: 1.0 - math.exp(-dt / config.tau_refill),
        }
        gain = config.torque_max / (config.pressure_max - config.pressure_offset)
        self.params = (gain, config.pressure_offset, config.pressure_max, float(delay))
        self.params += tuple(alpha[state] for state in (APPLY, HOLD, DUMP, REFILL))
        """The parameters of :func:`cylinder_step`."""
        self.state = [0.0] * (2 + 2 * delay)
        """The state of :func:`cylinder_step`: the pressure and the dead-time line."""
        self.reset()

    def reset(self) -> None:
        """Empty cylinder, the dead-time line filled with (no demand, apply)."""
        self.state[:] = [0.0, 0.0] + [0.0] * (len(self.state) - 2)  # APPLY is 0

    @property
    def pressure(self) -> float:
        """Cylinder pressure now [bar]."""
        return self.state[0]

    def torque(self, pressure: float) -> float:
        """Brake torque [N m, full scale, <= 0] at ``pressure`` [bar]."""
        return cylinder_torque(self.params, pressure)

    def step_values(self, pressure_demand: float, valve: int) -> tuple[float, float]:
        """``(pressure [bar], torque [N m])`` now, then the pressure advances with the demand
        [bar] and valve state that left the dead time."""
        return cylinder_step(self.params, self.state, pressure_demand, valve)
