"""Wheel slide protection (WSP) device of one wheelset: reference speed, slide detection and the
hold / dump / refill modulation of the brake cylinder (the principle of EN 15595 and of the
paper's ref. [18]).

What it sees is what a real WSP sees: the measured wheel speeds of the vehicle's four axles
(``w_hat_j``, the rig's encoders with their noise), never the train speed. Full scale, SI.

**Reference speed** (its own estimate of the train speed ``x'``): the fastest wheel's
peripheral speed, falling no faster than the train's deceleration as last seen (a wheel that
slides is slower than the train)::

    v_ref(k) = max( max_j r w_hat_j(k),  v_ref(k-1) - a_fall dt )
    a_fall   = min(a_ref, a_train + 0.15 m/s^2)

``a_train`` is the device's estimate of the train deceleration. It starts at ``a_ref``, the
full-service deceleration, and follows ``-a_w`` of its own wheel, low-passed (0.5 s), while that
wheel rolls with the train (apply or refill, slip below the release threshold,
``-a_ref < a_w < 0``).

**The reference axle** (``reference_axle``, the trailing wheelset by default). When all four
wheels slide together, the fastest of them is no measure of the train speed: the reference
follows them down, their slip against it stays small and the criteria never fire (a 46-82 %
synchronous slide at mu 0.03 without this, docs/braking.md). Real WSPs re-measure the train
speed by releasing one axle for a moment. So does this one: once the reference axle's own
device has left apply (the wheel slid, so no wheel may be trusted) and ``probe_interval`` has
passed since the last probe, it dumps its brake (valve state dump) until the released wheel has
spun up and rolls free again (``a_w < 0`` after at least ``probe_time_min``; at most
``probe_time_max``), then refills. While it rolls free it is the fastest wheel and lifts every
device's ``v_ref`` to the train speed. Its speeds at two successive probe ends give the mean
train deceleration in between, which replaces this device's ``a_train`` (its own wheel is not
trusted between probes).

**Criteria** (slip and deceleration, per wheelset): the slip speed ``s = v_ref - r w_hat`` [m/s]
against relative thresholds with a floor at low speed, and the wheel's peripheral
acceleration ``a_w = r dw_hat/dt`` (first-order filtered derivative, time constant
``tau_a``)::

    hold   when  s > max(slip_hold v_ref, slip_speed_min)
    dump   when  s > max(slip_dump v_ref, 2 slip_speed_min)   or  a_w < -decel_dump
    refill when  s < max(slip_release v_ref, slip_speed_min / 2)  and  a_w > -a_ref

The refill waits until the released wheel turns at about the reference speed again and no
longer runs away.

**States** (:mod:`rollerrig.hil_blocks.brake`: apply 0, hold 1, dump 2, refill 3)::

    apply  -> dump if the dump criterion, -> hold if the hold criterion
    hold   -> dump if the dump criterion and the wheel still decelerates (a_w < 0), or if it
              decelerates faster than a train can (a_w < -a_ref: the held pressure is still
              above the adhesion, the wheel runs away however small the slip looks against a
              reference that falls at a_ref too);
              -> refill if the refill criterion
    dump   -> hold as soon as the wheel re-accelerates (a_w > 0) or the slip is below the
              hold threshold
    refill -> dump / hold as from apply; -> apply after ``refill_time`` without a slide

A watchdog (EN 15595 requires one: the WSP must not release the brake indefinitely) switches
the device off (apply) for the rest of the brake application once the brake has been held or
dumped for ``release_time_max`` without a refill; a new application re-arms it. Below
``speed_min`` the device is inactive (apply): near standstill the slip criteria lose their
meaning, the wheels may lock over the last metre.

Discrete-block order: the state of a tick comes from this tick's speeds (direct feedthrough);
the brake cylinder acts on it after its dead time.

Example::

    >>> wsp = Wsp(WspConfig(), wheel_radius=0.46, dt=1e-3)
    >>> wsp.step_values(True, (150.0, 150.0, 150.0, 150.0))[0]    # all wheels rolling: apply
    0
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Annotated

from pydantic import Field, model_validator

from rollerrig.hil_blocks.block import require_positive
from rollerrig.hil_blocks.brake import APPLY, DUMP, HOLD, REFILL
from rollerrig.rig_model.base.config import StrictModel
from rollerrig.rig_model.base.vehicle import N_WHEELSETS


class WspConfig(StrictModel):
    """Thresholds of the WSP (scenario section ``[hil.wsp]``; design values argued in
    docs/braking.md).

    Relative slip thresholds ``slip_release`` 2 % < ``slip_hold`` 4 % < ``slip_dump`` 10 %
    (the creep curve's peak is at 1 %, its falling branch keeps 88-93 % of the peak between 5
    and 10 %, so a slide up to 10 % costs little adhesion), floor ``slip_speed_min`` 0.15 m/s
    (0.5 km/h), deceleration criterion ``decel_dump`` 4 m/s^2 of peripheral wheel deceleration
    (about 3.5 times the full-service deceleration: only a wheel that runs away),
    ``reference_deceleration`` a_ref 1.2 m/s^2 (the full-service deceleration,
    :mod:`rollerrig.hil_blocks.brake`), ``tau_a`` 20 ms, ``refill_time`` 2 s, ``release_time_max`` 10 s,
    inactive below ``speed_min`` 0.8 m/s. The reference axle's probe (module docstring):
    ``reference_axle`` 3 (the trailing wheelset, 0 leads; ``None``: no probe),
    ``probe_interval`` 8 s, ``probe_time_min`` 0.3 s (the cylinder's dead time and dump),
    ``probe_time_max`` 3 s.
    """

    enabled: bool = True
    slip_release: Annotated[float, Field(gt=0.0, lt=1.0)] = 0.02
    slip_hold: Annotated[float, Field(gt=0.0, lt=1.0)] = 0.04
    slip_dump: Annotated[float, Field(gt=0.0, lt=1.0)] = 0.10
    slip_speed_min: Annotated[float, Field(gt=0.0)] = 0.15
    decel_dump: Annotated[float, Field(gt=0.0)] = 4.0
    reference_deceleration: Annotated[float, Field(gt=0.0, le=10.0)] = 1.2
    tau_a: Annotated[float, Field(gt=0.0, le=1.0)] = 0.02
    refill_time: Annotated[float, Field(gt=0.0)] = 2.0
    release_time_max: Annotated[float, Field(gt=0.0)] = 10.0
    speed_min: Annotated[float, Field(ge=0.0)] = 0.8
    reference_axle: Annotated[int, Field(ge=0, lt=N_WHEELSETS)] | None = 3
    probe_interval: Annotated[float, Field(gt=0.0)] = 8.0
    probe_time_min: Annotated[float, Field(ge=0.0)] = 0.3
    probe_time_max: Annotated[float, Field(gt=0.0)] = 3.0

    @model_validator(mode="after")
    def _ordered(self) -> WspConfig:
        if not self.slip_release < self.slip_hold < self.slip_dump:
            raise ValueError(
                f"need slip_release < slip_hold < slip_dump, got {self.slip_release}, "
                f"{self.slip_hold}, {self.slip_dump}"
            )
        if not self.probe_time_min < self.probe_time_max:
            raise ValueError(
                f"need probe_time_min < probe_time_max, got {self.probe_time_min}, {self.probe_time_max}"
            )
        return self


class Wsp:
    """The WSP device of one wheelset (module docstring)."""

    def __init__(self, config: WspConfig, wheel_radius: float, dt: float, wheelset: int = 0) -> None:
        require_positive("Wsp", dt=dt, wheel_radius=wheel_radius)
        self.config = config
        self.radius = wheel_radius
        self.dt = dt
        self.wheelset = wheelset
        self._k_a = dt / (config.tau_a + dt)  # backward-Euler first-order filter gain
        self._k_train = dt / (0.5 + dt)  # the train-deceleration estimate, 0.5 s
        self._probes = config.reference_axle == wheelset  # this device is the reference axle's
        self._probe_times = (config.probe_time_min, config.probe_time_max)
        self.reset()

    def reset(self) -> None:
        self._state = APPLY
        self._v_ref: float | None = None
        self._v_prev: float | None = None
        self._a = 0.0
        self._a_train = self.config.reference_deceleration
        self._timer = 0.0  # time in refill (refill) or held/dumped since the last refill
        self._tripped = False  # the watchdog switched the device off for this application
        self._reset_probe()

    def _reset_probe(self) -> None:
        self._probe: float | None = None  # time into the running probe
        self._since_probe = 0.0  # braking time since the last probe ended
        self._slid = False  # the wheel left apply since then
        self._elapsed = 0.0  # braking time of this application
        self._last_sync: tuple[float, float] | None = None  # (time, speed) at the last probe's end

    @property
    def reference_speed(self) -> float:
        """The reference speed ``v_ref`` [m/s] (0 before the first step)."""
        return self._v_ref or 0.0

    def step_values(self, braking: bool, wheel_speeds: Sequence[float]) -> tuple[int, float, float, float]:
        """``(valve state, v_ref [m/s], slip speed [m/s], a_w [m/s^2])`` of this tick from the
        measured wheel speeds ``w_hat_1..4`` [rad/s]; ``braking``: the brake is demanded (else
        the device stays in apply and only tracks the speeds)."""
        c, r, dt = self.config, self.radius, self.dt
        fastest = r * max(wheel_speeds)
        v_own = r * wheel_speeds[self.wheelset]
        if self._v_ref is None:
            self._v_ref, self._v_prev = fastest, v_own
        a_fall = min(c.reference_deceleration, self._a_train + 0.15)
        v_ref = max(fastest, self._v_ref - a_fall * dt)
        self._v_ref = v_ref
        self._a += self._k_a * ((v_own - self._v_prev) / dt - self._a)
        self._v_prev = v_own
        a_w, slip = self._a, v_ref - v_own
        rolling = (
            slip < max(c.slip_release * v_ref, 0.5 * c.slip_speed_min)
            and -c.reference_deceleration < a_w < 0.0
        )
        if braking and rolling and self._state in (APPLY, REFILL) and self._last_sync is None:
            self._a_train += self._k_train * (-a_w - self._a_train)
        if not braking:
            self._tripped = False
        if not c.enabled or self._tripped or not braking or v_ref < c.speed_min:
            self._state, self._timer = APPLY, 0.0
            self._reset_probe()
            return APPLY, v_ref, slip, a_w
        if self._probes:
            probe = self._probe_step(v_own, a_w)
            if probe is not None:
                return probe, v_ref, slip, a_w
        hold = slip > max(c.slip_hold * v_ref, c.slip_speed_min)
        dump = slip > max(c.slip_dump * v_ref, 2.0 * c.slip_speed_min) or a_w < -c.decel_dump
        release = (
            slip < max(c.slip_release * v_ref, 0.5 * c.slip_speed_min) and a_w > -c.reference_deceleration
        )
        state = self._state
        if state in (APPLY, REFILL):
            new = DUMP if dump else HOLD if hold else state
        elif state == HOLD:
            running_away = (dump and a_w < 0.0) or a_w < -c.reference_deceleration
            new = DUMP if running_away else REFILL if release else HOLD
        else:  # DUMP
            new = HOLD if (a_w > 0.0 or not hold) else DUMP
        if new != state and (new == REFILL or state in (APPLY, REFILL)):
            self._timer = 0.0
        self._timer += dt
        if new == REFILL and self._timer >= c.refill_time:
            new, self._timer = APPLY, 0.0
        elif new in (HOLD, DUMP) and self._timer >= c.release_time_max:
            new, self._timer, self._tripped = APPLY, 0.0, True
        self._state = new
        return new, v_ref, slip, a_w

    def _probe_step(self, v_own: float, a_w: float) -> int | None:
        """The reference axle's probe (module docstring): the valve state while probing (dump,
        then refill at its end), None when not probing."""
        c, dt = self.config, self.dt
        self._elapsed += dt
        self._since_probe += dt
        self._slid = self._slid or self._state in (HOLD, DUMP)
        if self._probe is None:
            if not (self._slid and self._since_probe >= c.probe_interval):
                return None
            self._probe = 0.0
        self._probe += dt
        shortest, longest = self._probe_times
        if not ((self._probe >= shortest and a_w < 0.0) or self._probe >= longest):
            self._state = DUMP
            return DUMP
        if self._last_sync is not None:  # the mean train deceleration between two probe ends
            t_last, v_last = self._last_sync
            self._a_train = min(
                max((v_last - v_own) / (self._elapsed - t_last), 0.0), c.reference_deceleration
            )
        self._last_sync = (self._elapsed, v_own)
        self._probe, self._since_probe, self._slid = None, 0.0, False
        self._state, self._timer = REFILL, 0.0
        return REFILL
