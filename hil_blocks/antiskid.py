"""Anti-skid device (ASD): adhesion-state logic and torque modulation (paper section 3.1.4, Fig. 7).

Full scale, one wheelset, traction only.

Logic term (paper: speed criterion OR accelerometer criterion)::

    e_v = w r - x'          (wheel peripheral speed minus train speed)     [m/s]
    e_a = w' r - x''        (wheel peripheral acceleration minus train's)  [m/s^2]
    state 0 -> 1  if  e_v > speed_threshold  or  e_a > acceleration_threshold
    state 1 -> 0  if  e_v < speed_release    and e_a < acceleration_release   (hysteresis)

Modulation term: a torque limit ``L`` that the applied torque never exceeds,
``C_s = min(C, L)``. While sliding (state 1), ``L`` starts from the applied torque and falls
at ``rate_down``; in adhesion (state 0) it rises at ``rate_up`` (slower), up to
``torque_max``, so the demand is restored gradually after re-adhesion. In braking (demand
``C <= 0``) the device does nothing: ``C_s = C`` (the logic state is still reported).

Discrete-block order: the adhesion state uses the current inputs (direct feedthrough), the
applied torque uses the limit of the current state, then the limit is updated -- a detected
slide reduces the torque from the next tick on (one-tick delay).

Example::

    >>> asd = AntiSkid(AntiSkidConfig(), wheel_radius=0.46, dt=1e-3)
    >>> u = AntiSkidInput(demand_full=3000.0, omega=151.0, omega_dot=0.0, velocity=69.0, acceleration=0.0)
    >>> asd.step(u).torque_full   # r w - x' = 0.46 m/s: adhesion
    3000.0
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Annotated

from pydantic import Field, model_validator

from rollerrig.hil_blocks.block import Floats, MutableFloats, require_positive
from rollerrig.rig_model.base.config import StrictModel


class AntiSkidConfig(StrictModel):
    """ASD thresholds [m/s], [m/s^2] and modulation rates [N m/s], full scale.

    Defaults (design values): slide above 0.7 m/s slip speed (about 1 % of 69 m/s) or
    2 m/s^2 excess peripheral acceleration (about 490 N m excess torque on the 112 kg m^2
    wheelset); release below half of each; torque falls at
    10 kN m/s and recovers at 2 kN m/s; ``torque_max`` 20 kN m (paper 3.2).
    """

    speed_threshold: Annotated[float, Field(gt=0.0)] = 0.7
    speed_release: Annotated[float, Field(ge=0.0)] = 0.35
    acceleration_threshold: Annotated[float, Field(gt=0.0)] = 2.0
    acceleration_release: Annotated[float, Field(ge=0.0)] = 1.0
    rate_down: Annotated[float, Field(gt=0.0)] = 10000.0
    rate_up: Annotated[float, Field(gt=0.0)] = 2000.0
    torque_max: Annotated[float, Field(gt=0.0)] = 20000.0

    @model_validator(mode="after")
    def _release_below_threshold(self) -> AntiSkidConfig:
        if self.speed_release > self.speed_threshold:
            raise ValueError("speed_release must not exceed speed_threshold")
        if self.acceleration_release > self.acceleration_threshold:
            raise ValueError("acceleration_release must not exceed acceleration_threshold")
        return self


@dataclass(slots=True)
class AntiSkidInput:
    demand_full: float  # demanded torque C [N m], full scale
    omega: float  # reference wheel speed w_ws [rad/s] (wheelset block)
    omega_dot: float  # its acceleration [rad/s^2]
    velocity: float  # train speed x' [m/s]
    acceleration: float  # train acceleration x'' [m/s^2]


@dataclass(slots=True)
class AntiSkidOutput:
    torque_full: float  # C_s, modulated motor torque [N m], full scale
    sliding: int  # adhesion state: 1 = sliding, 0 = adhesion
    speed_error: float  # e_v [m/s]
    acceleration_error: float  # e_a [m/s^2]
    torque_limit_full: float  # current limit L [N m] (inf = no limitation)


def antiskid_step(
    params: Floats,
    state: MutableFloats,
    demand_full: float,
    omega: float,
    omega_dot: float,
    velocity: float,
    acceleration: float,
) -> tuple[float, int, float, float, float]:
    """One step of the anti-skid (module docstring) on plain floats and sequences of floats: ``params = [r,
    dt, speed_threshold, speed_release, acceleration_threshold, acceleration_release,
    rate_down, rate_up, torque_max]`` (:attr:`AntiSkid.params`), ``state = [sliding, L]``
    (updated in place). Returns the fields of :class:`AntiSkidOutput`. The one copy of the
    maths: the class and the compiled tick (:mod:`rollerrig.compiled_tick`) call it."""
    r = params[0]
    e_v = omega * r - velocity
    e_a = omega_dot * r - acceleration
    if state[0] != 0.0:
        sliding = 0 if (e_v < params[3] and e_a < params[5]) else 1
    else:
        sliding = 1 if (e_v > params[2] or e_a > params[4]) else 0
    state[0] = sliding
    limit = state[1]
    if demand_full <= 0.0:
        return demand_full, sliding, e_v, e_a, limit
    applied = min(demand_full, limit)
    torque_max = params[8]
    if sliding:
        state[1] = max(0.0, applied - params[6] * params[1])
    elif limit < torque_max:
        state[1] = min(torque_max, limit + params[7] * params[1])
    return applied, sliding, e_v, e_a, limit


class AntiSkid:
    """Speed/acceleration OR logic with hysteresis and a rate-limited torque limit."""

    def __init__(self, config: AntiSkidConfig, wheel_radius: float, dt: float) -> None:
        require_positive("AntiSkid", dt=dt, wheel_radius=wheel_radius)
        self.config = config
        self.radius = wheel_radius
        self.dt = dt
        c = config
        self.params = (
            wheel_radius,
            dt,
            c.speed_threshold,
            c.speed_release,
            c.acceleration_threshold,
            c.acceleration_release,
            c.rate_down,
            c.rate_up,
            c.torque_max,
        )
        """The parameters of :func:`antiskid_step`."""
        self.state = [0.0, math.inf]
        """``[sliding, L]``: the adhesion state (0 or 1) and the torque limit [N m]."""
        self.reset()

    def reset(self) -> None:
        self.state[:] = (0.0, math.inf)

    def step(self, u: AntiSkidInput) -> AntiSkidOutput:
        """Modulated torque from the demand ``C`` [N m] and the virtual wheelset/train motion."""
        values = self.step_values(u.demand_full, u.omega, u.omega_dot, u.velocity, u.acceleration)
        return AntiSkidOutput(*values)

    def step_values(
        self, demand_full: float, omega: float, omega_dot: float, velocity: float, acceleration: float
    ) -> tuple[float, int, float, float, float]:
        """:meth:`step` on plain floats: the fields of :class:`AntiSkidOutput` in order,
        ``(torque_full, sliding, speed_error, acceleration_error, torque_limit_full)``."""
        return antiskid_step(self.params, self.state, demand_full, omega, omega_dot, velocity, acceleration)
