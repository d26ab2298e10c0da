"""Demanded traction torque per wheelset: the paper's ramp (section 4).

"The torque in the traction phase is modeled by means of a ramp with a delay of 0.5 s, with a
slope of 5000 Nm/s and limited to 20000 Nm" (full scale, per wheelset)::

    C(t) = 0                                       t < delay
    C(t) = min(slope (t - delay), limit)           t >= delay

A negative ``slope`` gives a braking ramp (limited to ``-limit``). Live changes (the dashboard's
torque demand): :meth:`TorqueRamp.set_scale` scales the ramp, :meth:`TorqueRamp.set_cap` caps
its magnitude.

Example::

    >>> ramp = TorqueRamp(TorqueRampConfig(), dt=1e-3)
    >>> ramp.step(DemandInput(t=1.5)).torque_full
    5000.0
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Annotated

from pydantic import Field

from rollerrig.hil_blocks.block import require_positive
from rollerrig.rig_model.base.config import StrictModel


class TorqueRampConfig(StrictModel):
    """Ramp parameters (full scale): delay [s], slope [N m/s], limit [N m] (magnitude)."""

    delay: Annotated[float, Field(ge=0.0)] = 0.5
    slope: float = 5000.0
    limit: Annotated[float, Field(gt=0.0)] = 20000.0


@dataclass(slots=True)
class DemandInput:
    t: float  # sample time [s]


@dataclass(slots=True)
class TorqueDemandOutput:
    torque_full: float  # demanded motor torque per wheelset [N m], full scale


class TorqueRamp:
    """The delayed, rate-limited, capped torque ramp of the paper; a function of ``t`` only,
    times the live scale factor and within the live cap."""

    def __init__(self, config: TorqueRampConfig, dt: float) -> None:
        require_positive("TorqueRamp", dt=dt)
        self.config = config
        self.dt = dt
        self.scale = 1.0
        self.cap = math.inf

    def reset(self) -> None:
        """Nothing to reset: the demand is a function of time only (scale and cap stay)."""

    def set_scale(self, scale: float) -> None:
        """Scale the whole ramp by ``scale`` [-] from now on (1 = the scenario's ramp)."""
        if not math.isfinite(scale):
            raise ValueError(f"TorqueRamp.set_scale: scale must be finite, got {scale!r}")
        self.scale = float(scale)

    def set_cap(self, cap: float) -> None:
        """Cap the demand's magnitude at ``cap`` [N m, full scale] (inf: no cap)."""
        if not cap >= 0.0:
            raise ValueError(f"TorqueRamp.set_cap: cap must be >= 0 N m, got {cap!r}")
        self.cap = float(cap)

    def step(self, u: DemandInput) -> TorqueDemandOutput:
        """Demanded torque at time ``u.t`` [s]."""
        return TorqueDemandOutput(self.step_values(u.t))

    def step_values(self, t: float) -> float:
        """:meth:`step` on a plain float: the demanded torque [N m, full scale] at ``t`` [s]."""
        c = self.config
        ramp = 0.0 if t < c.delay else max(-c.limit, min(c.limit, c.slope * (t - c.delay)))
        value = self.scale * ramp
        return max(-self.cap, min(self.cap, value))
