"""A motor with its servo drive, as the rig's ``apply`` port sees it (``docs/devices.md``).

The HIL blocks command a torque ``c_k`` at tick ``k`` (HIL sample time ``dt``); the drive
delivers, over the tick that follows, the torque held by the rig's loads::

    c'_k   = clip(c_k, -T_max, T_max)                    torque limit
    d_k    = c'_{k - n}                                  dead time: n ticks (a delay line, 0 before)
    r_k    = r_{k-1} + clip(d_k - r_{k-1}, -R dt, R dt)  setpoint rate limit R [N m/s]
    y' = (r_k - y) / tau,  tau = 1 / (2 pi f_bw)         current loop: first-order lag, r_k held
    T_k    = ybar_k (1 + A sin(m theta_k))               ripple locked to the motor angle theta_k

The current loop is first order: a PI current controller tuned by pole-zero cancellation of the
winding's ``L/R`` pole closes to ``1 / (1 + s tau)`` (the textbook "technical optimum" tuning of
servo drives), whose -3 dB bandwidth is ``f_bw``; the drive's second-order effects (PWM delay,
the current filter) lie far above the 1 kHz HIL rate. Over a tick the lag is solved exactly for the
held setpoint: ``y_{k+1} = r_k + (y_k - r_k) a``, ``a = exp(-dt / tau)``, and the torque held
over the tick is its exact mean ``ybar_k = r_k + (y_k - r_k) (tau / dt) (1 - a)`` (the impulse of
the continuous response over the tick). ``ybar`` is a convex combination of the setpoints (the
lag's impulse response is positive with unit sum), so ``|ybar| <= T_max`` and
``|ybar_k - ybar_{k-1}| <= R dt`` hold exactly (without ripple).

The ripple ``A sin(m theta)`` (``m`` harmonics per motor revolution, relative amplitude ``A``)
is evaluated at the motor angle of the tick start and held over the tick: valid for ripple
frequencies ``m |omega| / (2 pi)`` below the Nyquist frequency ``1 / (2 dt)``.
"""

from __future__ import annotations

import math
from collections import deque
from collections.abc import Sequence

from rollerrig.rig_model.base.rig import RigConfig
from rollerrig.rig_model.config import DevicesConfig, DriveConfig


class Drive:
    """One drive at HIL sample time ``dt`` [s]; ``torque_limit`` [N m] applies when the config
    gives none (None: unlimited). :meth:`step` takes a command and gives the delivered torque."""

    def __init__(self, config: DriveConfig, dt: float, torque_limit: float | None = None) -> None:
        if not (math.isfinite(dt) and dt > 0.0):
            raise ValueError(f"Drive: dt must be a positive number of seconds, got {dt!r}")
        self.config = config
        self.dt = dt
        limit = config.torque_limit_scaled if config.torque_limit_scaled is not None else torque_limit
        self.torque_limit = math.inf if limit is None else float(limit)
        rate = config.torque_rate_limit_scaled
        self.rate_step = math.inf if rate is None else rate * dt  # largest setpoint change per tick
        if config.bandwidth_hz is None:
            self.tau = 0.0
            self._decay = self._mean_weight = 0.0
        else:
            self.tau = 1.0 / (2.0 * math.pi * config.bandwidth_hz)
            self._decay = math.exp(-dt / self.tau)
            self._mean_weight = self.tau / dt * (1.0 - self._decay)
        self._order = config.ripple_order
        self._ripple = config.ripple_relative
        self.reset()

    def reset(self) -> None:
        self._delay: deque[float] = deque([0.0] * self.config.dead_time_ticks)
        self._setpoint = 0.0
        self._current = 0.0  # the loop output at the tick start
        self.delivered = 0.0

    def step(self, command: float, motor_angle: float) -> float:
        """The torque [N m] held over the coming tick for this tick's ``command`` [N m], the motor
        at ``motor_angle`` [rad]."""
        limit = self.torque_limit
        c = min(max(command, -limit), limit)
        if self._delay:
            self._delay.append(c)
            c = self._delay.popleft()
        r = self._setpoint
        step = self.rate_step
        r = c if step == math.inf else r + min(max(c - r, -step), step)
        self._setpoint = r
        if self.tau > 0.0:
            y = self._current
            mean = r + (y - r) * self._mean_weight
            self._current = r + (y - r) * self._decay
        else:
            mean = self._current = r
        if self._ripple:
            mean *= 1.0 + self._ripple * math.sin(self._order * motor_angle)
        self.delivered = mean
        return mean


class RigDrives:
    """The roller drives and bogie-motor drives of ``count`` wheelset-roller pairs of ``rig``
    (the roller drives limited to the rig's ``limits.roller_torque_full / phi_T`` unless their
    config sets a limit), at HIL sample time ``dt``. The bogie motors' angle is the wheel angle,
    integrated here by forward Euler of the wheel speed over each period (the roller's comes from
    the rig's encoder state)."""

    def __init__(self, devices: DevicesConfig, rig: RigConfig, dt: float, count: int) -> None:
        roller_limit = rig.limits.roller_torque_full / rig.scaling.torque
        self.roller = [Drive(devices.roller, dt, roller_limit) for _ in range(count)]
        self.bogie = [Drive(devices.bogie, dt) for _ in range(count)]
        self.dt = dt
        self.reset()

    @classmethod
    def of(cls, devices: DevicesConfig | None, rig: RigConfig, dt: float, count: int) -> RigDrives | None:
        """The drives of realistic ``devices``, None for ideal ones (the torques act as commanded)."""
        return None if devices is None or devices.ideal else cls(devices, rig, dt, count)

    def reset(self) -> None:
        for drive in (*self.roller, *self.bogie):
            drive.reset()
        self._wheel_angle = [0.0] * len(self.roller)

    def step(
        self,
        roller_torques: Sequence[float],
        motor_torques: Sequence[float],
        roller_angles: Sequence[float],
        wheel_speeds: Sequence[float],
    ) -> tuple[list[float], list[float]]:
        """(roller, bogie motor) torques [N m] delivered over the coming period for this period's
        commands [N m], the rollers at ``roller_angles`` [rad] and the wheels at ``wheel_speeds``
        [rad/s] (call once per period)."""
        roller, motor, angle = [], [], self._wheel_angle
        for i, (u, c, a, w) in enumerate(
            zip(roller_torques, motor_torques, roller_angles, wheel_speeds, strict=True)
        ):
            roller.append(self.roller[i].step(float(u), float(a)))
            motor.append(self.bogie[i].step(float(c), angle[i]))
            angle[i] += self.dt * float(w)
        return roller, motor
