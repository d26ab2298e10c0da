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

import math
from collections.abc import Sequence
from typing import Annotated

from pydantic import Field, model_validator

from rollerrig.hil_blocks.block import Floats, MutableFloats, require_positive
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


# indices of the parameters and of the state of :func:`wsp_step` (``Wsp.params``, ``Wsp.state``)
(_R, _DT, _K_A, _K_TRAIN, _PROBES, _PROBE_MIN, _PROBE_MAX, _WHEELSET, _ENABLED, _A_REF) = range(10)
(_SLIP_RELEASE, _SLIP_SPEED_MIN, _SLIP_HOLD, _SLIP_DUMP, _DECEL_DUMP, _SPEED_MIN) = range(10, 16)
(_REFILL_TIME, _RELEASE_MAX, _PROBE_INTERVAL) = range(16, 19)
(_STATE, _V_REF, _V_PREV, _A, _A_TRAIN, _TIMER, _TRIPPED, _PROBE, _SINCE_PROBE, _SLID) = range(10)
(_ELAPSED, _SYNC_T, _SYNC_V) = range(10, 13)
NO_PROBE = -1
"""What :func:`wsp_probe_step` returns when the device is not probing."""


def wsp_reset_probe(state: MutableFloats) -> None:
    """No probe running, none since the start of the application (NaN: no value yet)."""
    state[_PROBE] = math.nan  # time into the running probe
    state[_SINCE_PROBE] = 0.0  # braking time since the last probe ended
    state[_SLID] = 0.0  # the wheel left apply since then
    state[_ELAPSED] = 0.0  # braking time of this application
    state[_SYNC_T] = math.nan  # (time, speed) at the last probe's end
    state[_SYNC_V] = math.nan


def wsp_probe_step(params: Floats, state: MutableFloats, v_own: float, a_w: float) -> int:
    """The reference axle's probe (module docstring): the valve state while probing (dump, then
    refill at its end), :data:`NO_PROBE` when not probing."""
    dt = params[_DT]
    state[_ELAPSED] += dt
    state[_SINCE_PROBE] += dt
    if state[_SLID] == 0.0 and (state[_STATE] == HOLD or state[_STATE] == DUMP):
        state[_SLID] = 1.0
    if math.isnan(state[_PROBE]):
        if not (state[_SLID] != 0.0 and state[_SINCE_PROBE] >= params[_PROBE_INTERVAL]):
            return NO_PROBE
        state[_PROBE] = 0.0
    state[_PROBE] += dt
    probe = state[_PROBE]
    if not ((probe >= params[_PROBE_MIN] and a_w < 0.0) or probe >= params[_PROBE_MAX]):
        state[_STATE] = DUMP
        return DUMP
    if not math.isnan(state[_SYNC_T]):  # the mean train deceleration between two probe ends
        t_last, v_last = state[_SYNC_T], state[_SYNC_V]
        state[_A_TRAIN] = min(max((v_last - v_own) / (state[_ELAPSED] - t_last), 0.0), params[_A_REF])
    state[_SYNC_T], state[_SYNC_V] = state[_ELAPSED], v_own
    state[_PROBE], state[_SINCE_PROBE], state[_SLID] = math.nan, 0.0, 0.0
    state[_STATE], state[_TIMER] = REFILL, 0.0
    return REFILL


def wsp_step(
    params: Floats, state: MutableFloats, braking: bool, wheel_speeds: Floats
) -> tuple[int, float, float, float]:
    """One step of the WSP (module docstring) on plain floats: ``params`` and ``state`` as
    :attr:`Wsp.params`, :attr:`Wsp.state` (updated in place; NaN for "no value yet"). Returns
    ``(valve state, v_ref [m/s], slip speed [m/s], a_w [m/s^2])``. The one copy of the maths:
    the class and the compiled tick (:mod:`rollerrig.compiled_tick`) call it."""
    r, dt, a_ref = params[_R], params[_DT], params[_A_REF]
    fastest = wheel_speeds[0]
    for k in range(1, len(wheel_speeds)):  # max(wheel_speeds): the first of equal maxima
        if wheel_speeds[k] > fastest:
            fastest = wheel_speeds[k]
    fastest = r * fastest
    v_own = r * wheel_speeds[int(params[_WHEELSET])]
    if math.isnan(state[_V_REF]):
        state[_V_REF], state[_V_PREV] = fastest, v_own
    a_fall = min(a_ref, state[_A_TRAIN] + 0.15)
    v_ref = max(fastest, state[_V_REF] - a_fall * dt)
    state[_V_REF] = v_ref
    a_w = state[_A] + params[_K_A] * ((v_own - state[_V_PREV]) / dt - state[_A])
    state[_A] = a_w
    state[_V_PREV] = v_own
    slip = v_ref - v_own
    valve = int(state[_STATE])
    release_level = max(params[_SLIP_RELEASE] * v_ref, 0.5 * params[_SLIP_SPEED_MIN])
    rolling = slip < release_level and -a_ref < a_w < 0.0
    if braking and rolling and (valve in (APPLY, REFILL)) and math.isnan(state[_SYNC_T]):
        state[_A_TRAIN] += params[_K_TRAIN] * (-a_w - state[_A_TRAIN])
    if not braking:
        state[_TRIPPED] = 0.0
    if params[_ENABLED] == 0.0 or state[_TRIPPED] != 0.0 or not braking or v_ref < params[_SPEED_MIN]:
        state[_STATE], state[_TIMER] = APPLY, 0.0
        wsp_reset_probe(state)
        return APPLY, v_ref, slip, a_w
    if params[_PROBES] != 0.0:
        probe = wsp_probe_step(params, state, v_own, a_w)
        if probe != NO_PROBE:
            return probe, v_ref, slip, a_w
    speed_min = params[_SLIP_SPEED_MIN]
    hold = slip > max(params[_SLIP_HOLD] * v_ref, speed_min)
    dump = slip > max(params[_SLIP_DUMP] * v_ref, 2.0 * speed_min) or a_w < -params[_DECEL_DUMP]
    release = slip < max(params[_SLIP_RELEASE] * v_ref, 0.5 * speed_min) and a_w > -a_ref
    valve = int(state[_STATE])
    if valve in (APPLY, REFILL):
        new = DUMP if dump else HOLD if hold else valve
    elif valve == HOLD:
        running_away = (dump and a_w < 0.0) or a_w < -a_ref
        new = DUMP if running_away else REFILL if release else HOLD
    else:  # DUMP
        new = HOLD if (a_w > 0.0 or not hold) else DUMP
    if new != valve and (new == REFILL or valve in (APPLY, REFILL)):
        state[_TIMER] = 0.0
    state[_TIMER] += dt
    if new == REFILL and state[_TIMER] >= params[_REFILL_TIME]:
        new, state[_TIMER] = APPLY, 0.0
    elif (new in (HOLD, DUMP)) and state[_TIMER] >= params[_RELEASE_MAX]:
        new, state[_TIMER], state[_TRIPPED] = APPLY, 0.0, 1.0
    state[_STATE] = new
    return new, v_ref, slip, a_w


class Wsp:
    """The WSP device of one wheelset (module docstring)."""

    def __init__(self, config: WspConfig, wheel_radius: float, dt: float, wheelset: int = 0) -> None:
        require_positive("Wsp", dt=dt, wheel_radius=wheel_radius)
        self.config = config
        self.radius = wheel_radius
        self.dt = dt
        self.wheelset = wheelset
        k_a = dt / (config.tau_a + dt)  # backward-Euler first-order filter gain
        k_train = dt / (0.5 + dt)  # the train-deceleration estimate, 0.5 s
        self._probes = config.reference_axle == wheelset  # this device is the reference axle's
        self.params = (
            wheel_radius,
            dt,
            k_a,
            k_train,
            float(self._probes),
            config.probe_time_min,
            config.probe_time_max,
            float(wheelset),
            float(config.enabled),
            config.reference_deceleration,
            config.slip_release,
            config.slip_speed_min,
            config.slip_hold,
            config.slip_dump,
            config.decel_dump,
            config.speed_min,
            config.refill_time,
            config.release_time_max,
            config.probe_interval,
        )
        """The parameters of :func:`wsp_step`."""
        self.state = [0.0] * 13
        """The state of :func:`wsp_step`: valve state, ``v_ref``, the previous own speed, ``a_w``,
        ``a_train``, the timer, the watchdog, the probe's time, the time since the last probe,
        whether the wheel slid since, the application's time, the last probe end's (time,
        speed); NaN: no value yet."""
        self.reset()

    def reset(self) -> None:
        state = self.state
        state[_STATE], state[_V_REF], state[_V_PREV], state[_A] = APPLY, math.nan, math.nan, 0.0
        state[_A_TRAIN] = self.config.reference_deceleration
        state[_TIMER] = 0.0  # time in refill (refill) or held/dumped since the last refill
        state[_TRIPPED] = 0.0  # the watchdog switched the device off for this application
        wsp_reset_probe(state)

    @property
    def _a_train(self) -> float:
        """The device's estimate of the train deceleration [m/s^2]."""
        return self.state[_A_TRAIN]

    @property
    def reference_speed(self) -> float:
        """The reference speed ``v_ref`` [m/s] (0 before the first step)."""
        v_ref = self.state[_V_REF]
        return 0.0 if math.isnan(v_ref) else v_ref

    def step_values(self, braking: bool, wheel_speeds: Sequence[float]) -> tuple[int, float, float, float]:
        """``(valve state, v_ref [m/s], slip speed [m/s], a_w [m/s^2])`` of this tick from the
        measured wheel speeds ``w_hat_1..4`` [rad/s]; ``braking``: the brake is demanded (else
        the device stays in apply and only tracks the speeds)."""
        return wsp_step(self.params, self.state, braking, wheel_speeds)
