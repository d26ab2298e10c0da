"""The rig's sensors as devices, behind the rig's ``measure`` port (``docs/devices.md``).

Per wheelset-roller pair, at each HIL tick ``k`` (sample time ``dt``), from the true roller angle
``theta``, speed and support force ``F``:

* :class:`Encoder` of ``N`` counts per revolution (None: exact), ``q = 2 pi / N``: the count
  ``n_k = floor(theta_k / q)``, the angle ``n_k q`` and the speed by differencing the counts
  over one HIL period, ``w_k = (n_k - n_{k-1}) q / (t_k - t_{k-1})`` (no period measurement).
  With the angle error uniform on ``[0, q)`` and uncorrelated from tick to tick, the angle error
  has std ``q / sqrt(12)`` and the speed error ``sqrt(2) q / (sqrt(12) dt)``; always
  ``|w_k - (theta_k - theta_{k-1}) / dt| < q / dt``. Before the first tick the count is that of
  ``theta_0 - w_0 dt`` (the encoder running at the initial speed before the start).
* :class:`ForceSensor`: a first-order low-pass of bandwidth ``f`` sampled at the tick,
  ``y_k = y_{k-1} + (1 - a) (F_k - y_{k-1})``, ``a = exp(-2 pi f dt)`` (the exact discretisation
  for a held input, started at ``y_0 = F_0``), then quantised to the step ``d``:
  ``d round(y_k / d)``.
* :class:`DelayLine`: the acquisition latency, the reading ``n`` ticks old (the first reading
  before that).

The measurement noise (:mod:`rollerrig.rig_model.sensors.noise`, the one noise owner) is added after these
(:class:`rollerrig.rig_model.sensors.Sensors`).
"""

from __future__ import annotations

import math
from collections import deque

from rollerrig.rig_model.config import EncoderConfig, ForceSensorConfig


class Encoder:
    """An incremental encoder of ``config.counts_per_rev`` counts, its speed differenced."""

    def __init__(self, config: EncoderConfig, dt: float) -> None:
        counts = config.counts_per_rev
        self.step_angle = None if counts is None else 2.0 * math.pi / counts  # q [rad]
        self.dt = dt
        self.reset()

    def reset(self) -> None:
        self._count: int | None = None
        self._time = 0.0

    def read(self, time: float, angle: float, speed: float) -> tuple[float, float]:
        """(quantised angle [rad], differenced speed [rad/s]) at ``time`` [s] for the true
        ``angle`` [rad] (``speed`` [rad/s] only sets the count before the first read); an exact
        encoder (no counts) returns ``angle`` and ``speed``."""
        q = self.step_angle
        if q is None:
            return angle, speed
        count = math.floor(angle / q)
        if self._count is None:
            previous, span = math.floor((angle - speed * self.dt) / q), self.dt
        else:
            previous, span = self._count, time - self._time
        self._count, self._time = count, time
        return count * q, (count - previous) * q / span


class ForceSensor:
    """A load cell with a first-order bandwidth and a quantisation step."""

    def __init__(self, config: ForceSensorConfig, dt: float) -> None:
        f = config.bandwidth_hz
        self._gain = None if f is None else 1.0 - math.exp(-2.0 * math.pi * f * dt)  # None: exact
        self.resolution = config.resolution_scaled
        self.reset()

    def reset(self) -> None:
        self._value: float | None = None

    def read(self, force: float) -> float:
        """The sensor's reading [N] of the true ``force`` [N] this tick."""
        y = (
            force
            if self._value is None or self._gain is None
            else self._value + self._gain * (force - self._value)
        )
        self._value = y
        d = self.resolution
        return y if d is None else d * round(y / d)


class DelayLine:
    """The value ``ticks`` pushes ago (the first value until then)."""

    def __init__(self, ticks: int) -> None:
        self.ticks = ticks
        self.reset()

    def reset(self) -> None:
        self._values: deque[object] = deque()

    def push(self, value: object) -> object:
        """Add this tick's value, return the delayed one."""
        values = self._values
        if not values:
            values.extend([value] * self.ticks)
        values.append(value)
        return values.popleft()
