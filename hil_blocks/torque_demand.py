"""Demanded traction torque per wheelset: the paper's ramp (section 4).

"The torque in the traction phase is modeled by means of a ramp with a delay of 0.5 s, with a
slope of 5000 Nm/s and limited to 20000 Nm" (full scale, per wheelset)::

    C(t) = 0                                       t < delay
    C(t) = min(slope (t - delay), limit)           t >= delay

A negative ``slope`` gives a braking ramp (limited to ``-limit``).

Example::

    >>> ramp = TorqueRamp(TorqueRampConfig(), dt=1e-3)
    >>> ramp.step(1.5).torque_full
    5000.0
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Annotated

from pydantic import Field

from rig_model.config import StrictModel


class TorqueRampConfig(StrictModel):
    """Ramp parameters (full scale): delay [s], slope [N m/s], limit [N m] (magnitude)."""

    delay: Annotated[float, Field(ge=0.0)] = 0.5
    slope: float = 5000.0
    limit: Annotated[float, Field(gt=0.0)] = 20000.0


@dataclass(frozen=True, slots=True)
class TorqueDemandOutput:
    torque_full: float  # demanded motor torque per wheelset [N m], full scale


class TorqueRamp:
    """The delayed, rate-limited, capped torque ramp of the paper; stateless in ``t``."""

    def __init__(self, config: TorqueRampConfig, dt: float) -> None:
        if not dt > 0.0:
            raise ValueError(f"TorqueRamp: dt must be > 0, got {dt!r}")
        self.config = config
        self.dt = dt

    def reset(self) -> None:
        """Nothing to reset: the demand is a function of time only."""

    def step(self, t: float) -> TorqueDemandOutput:
        """Demanded torque at time ``t`` [s]."""
        c = self.config
        if t < c.delay:
            return TorqueDemandOutput(0.0)
        value = c.slope * (t - c.delay)
        return TorqueDemandOutput(max(-c.limit, min(c.limit, value)))
