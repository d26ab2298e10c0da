"""Rotation-synchronous canceller: removes the imbalance disturbance locked to the roller angle.

The alternative to the paper's multi-state band-pass bank (:mod:`rollerrig.hil_blocks.multistate_filter`)
for the same job (paper 3.4: extract ``C_D`` from ``C~ = C_s + C_D + N`` "without modifying the
real torque"). The imbalance of the wheelset and of its roller (paper 3.1.3,
``C_D = A sin(omega t + phi)``, ``A ~ m r omega^2``) is locked to their rotation angles, and the
rig measures the roller angle ``theta`` (encoder). The HIL's own wheelset angle is ``-theta``
(its speed estimate is ``w_hat = -w_rm``, paper 3.4), but the real wheelset turns at ``-theta``
times the ratio of the contact radii and the creep (about 1.002 on the MDM rig), which the HIL
cannot know: in the frame of ``theta`` the wheelset's share is a phasor that turns slowly
(``Delta ~ 0.002 omega``, the beating of the disturbance, period ~20 s at 150 rad/s).

Model, per channel (wheelset), harmonic ``h`` and tick ``k``::

    r_k = C~_k - C_ref,k = sum_h s_k (a_h cos(h theta_k) + b_h sin(h theta_k)) + v_k
    s_k = (w_hat_k / w_ref)^2                   centrifugal scaling (A ~ omega^2)

``C_ref,k`` is the motor torque the HIL itself commanded over the interval the estimate
reflects (the anti-skid's ``C_s`` of the previous tick; ``reference = "commanded"``): what the
command explains is not a disturbance, so the large anti-skid saw-tooth does not enter the
regression (``reference = "none"`` regresses ``C~`` itself and lets the saw-tooth's content
near the rotation harmonics leak into the estimate). The phasor ``x_h = (a_h, b_h)`` is the
unbalance scaled to ``w_ref``: constant for a given rotor whatever the speed, so speed sweeps
and the anti-skid's speed changes are followed through ``s_k`` at once; what remains to track
is the slow rotation of the phasor (the beating) and slow changes of the rig's transfer.

Two rotors (a rig whose roller is not the wheel's size): the wheelset turns at ``w_hat`` and
its roller at ``w_hat / kappa``, ``kappa = R / r`` the rig's roller-to-wheel rolling-radius ratio
(:attr:`rollerrig.hardware.Hardware.radius_ratios`), so the two imbalances are two lines. The
regression then has one phasor set per rotor, on the angles ``kappa theta`` (the wheelset: its
angle with the encoder's sign) and ``theta`` (the roller), scaled by ``s_w = (w_hat / w_ref)^2``
and ``s_R = s_w / kappa^2``. With ``kappa = 1`` both are one line and one set is used (the
formulas below with ``S = s^2``).

Estimator: a steady-state Kalman filter of each phasor. Averaged over a revolution the
regressors ``s (cos, sin)`` are orthogonal with mean square ``s^2 / 2``, so every coordinate of
``x`` is an independent scalar observed in white noise and the steady-state gains are those of
the scalar filters; on the rotating regressor (normalised LMS, the innovation divided by
``s^2 / 2``)::

    e   = r_k - C_Df,k,       C_Df,k = sum_j s_j phi_j . x_j     (prediction, before the update)
    x_j <- x_j + u_j + 2 alpha g s_j phi_j,   u_j <- u_j + 2 beta g s_j phi_j,
    g = e / (S + eps),   S = sum_j s_j^2

with ``phi_j = (cos h a_j, sin h a_j)`` on rotor ``j``'s angle ``a_j`` (the factor 2 undoes the
mean square 1/2 of the regressor, ``eps = LOW_SPEED_SCALE``) and ``w_n = 1 / tracking_time``.
Normalising by the sum ``S`` keeps the loop gain of the whole prediction at ``alpha`` whatever
the rotors: where the two lines coincide (``kappa -> 1``) it is the one-rotor filter exactly,
and for separate lines rotor ``j`` tracks with ``alpha s_j^2 / S`` (the roller, whose phasor is
locked to the measured angle and does not turn, more slowly). Per line:

* ``tracking_order = 1`` (default): random-walk phasor ``x_{k+1} = x_k + w_k``, the "alpha"
  filter, ``alpha = w_n dt``, ``beta = 0``: a first-order loop, error transfer
  ``E(s) = s / (s + w_n)``; a phasor turning at ``Delta`` is left with ``Delta tau``.
* ``tracking_order = 2``: local linear trend ``x_{k+1} = x_k + u_k``, ``u_{k+1} = u_k + w_k``,
  the alpha-beta tracker with Kalata's relation ``beta = alpha^2 / (2 - alpha)``,
  ``alpha = sqrt(2) w_n dt`` (damping ``1/sqrt(2)``), ``E(s) = s^2 / (s^2 + sqrt(2) w_n s +
  w_n^2)``: a turning phasor is left with only ``(Delta tau)^2``.

Why order 1 is the default: the HIL closes a loop around the canceller. ``C_hat`` feeds the
controller's linear term (gain ``1 - J_B phi_T / J``, :mod:`rollerrig.hil_blocks.controller`), which
drives the roller, and the 3D rig returns part of that in ``C~``: at the rotation frequency
``C~ = P + L C_hat`` (``P`` the imbalance). The averaged adaptation then reads
``dX/dt = K(s) (P - X) / (1 - L)``: it converges to ``X = P`` (the loop sees no disturbance
left), but it stays stable only while the phase of ``1 / (1 - L)`` is inside the loop's margin,
90 deg for order 1 and 65 deg for order 2. Near 165 rad/s the MDM rig's weakly damped lateral
modes (critical speed 170-175 rad/s) make ``|1 / (1 - L)|`` large (Scenario 2 without any filter
loses its torque there) and order 2 diverges while order 1 holds (``docs/filters.md``). On the
3D rig ``Delta`` is also not constant: the creep between wheel and roller follows the
anti-skid's torque cycles, and the phasor's rate swings between about -0.3 and +0.5 rad/s
within a cycle; order 1 with the default ``tau = 0.03`` s leaves 1.5 % of the wheelset's share.
A start from rest (zero phasors), a disturbance that appears or vanishes, or a jump of the
phase decays as ``exp(-t / tau)`` (order 1) with an error that never exceeds the jump itself
(order 2 overshoots by about 20 %).

Output: the trapezoidal (Tustin) estimate, the prediction from the phasors before this tick's
update plus half of the update's own contribution, ``C_Df,k = sum_j s_j phi_j . x_j + alpha e
S / (S + eps)`` per harmonic, and ``C_hat = C~ - C_Df`` when enabled. With the prediction alone
the discrete loop would amplify content far from the harmonics by ``1 / (1 - alpha)`` (3.4 %
for the defaults); the half step makes that gain 1 to second order. At constant speed the canceller is exactly
linear and time-invariant for content that the command does not explain (the sin/cos pair of
the regressor makes it so, as for Widrow's and Glover's adaptive noise canceller): a notch at
each harmonic of the rotation frequency, approximately the loop's error transfer shifted there,
``E(s - i h w)`` (-3 dB at ``+-w_n / (2 pi)`` Hz from the harmonic, 5.3 Hz for the default
``tau``), plus the image of the loop at ``-h w`` (a real signal has both), which lifts the gain
slightly above 1 on one side of the harmonic and lowers it on the other;
:meth:`SynchronousCanceller.uncommanded_transfer` gives the exact discrete form. Commanded
torque passes untouched at any frequency (``docs/filters.md``). The phasors keep tracking while
the canceller is switched off (:meth:`SynchronousCanceller.set_enabled`), so switching it on
mid-run starts from current estimates.

Example::

    >>> import math
    >>> from rollerrig.hil_blocks.multistate_filter import FilterInput
    >>> c = SynchronousCanceller(SynchronousCancellerConfig(), dt=1e-3)
    >>> for k in range(2000):        # 300 N m at 150 rad/s on top of 2 kN m of commanded torque
    ...     theta = -150.0 * k * 1e-3
    ...     u = FilterInput(2000.0 + 300.0 * math.sin(theta + 0.4), 150.0, theta, 2000.0)
    ...     out = c.step(u)
    >>> round(out.amplitude), abs(out.torque_filtered - 2000.0) < 0.5
    (300, True)
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Annotated, Literal

import numpy as np
from numpy.typing import ArrayLike, NDArray
from pydantic import Field

from rollerrig.hil_blocks.block import MutableFloats
from rollerrig.hil_blocks.multistate_filter import NO_BAND, DisturbanceFilter
from rollerrig.rig_model.base.config import StrictModel

EQUAL_RADII = 1e-9
"""``|kappa - 1|`` up to which wheelset and roller are one rotor (one line, one phasor set)."""

LOW_SPEED_SCALE = 1e-4
"""``eps`` of the normalisation (module docstring): below ``s ~ 0.01`` (1.5 rad/s at
``w_ref = 150``) the phasors adapt more slowly instead of amplifying noise by ``1 / s``."""


class SynchronousCancellerConfig(StrictModel):
    """Rotation-synchronous canceller settings (``[hil.filter] kind = "synchronous"``)."""

    kind: Literal["synchronous"] = "synchronous"
    enabled: bool = Field(True, description="False: C_hat = C~ (the estimate still tracks)")
    harmonics: Annotated[int, Field(ge=1, le=4)] = Field(1, description="harmonics of the roller angle")
    reference: Literal["commanded", "none"] = Field(
        "commanded", description="subtract the commanded torque before the regression, or not"
    )
    tracking_time: Annotated[float, Field(ge=0.01, le=60.0)] = Field(
        0.03, description="1 / natural frequency of the phasors' tracking loop [s]"
    )
    tracking_order: Literal[1, 2] = Field(
        1, description="1: first-order tracking (90 deg loop margin); 2: follows a turning phasor without lag"
    )
    omega_ref: Annotated[float, Field(gt=0.0)] = Field(
        150.0, description="speed at which the phasors are the disturbance amplitude [rad/s]"
    )


def canceller_channel(
    params: MutableFloats,
    rotors: Sequence[Sequence[float]] | np.ndarray,
    x: MutableFloats,
    rate: MutableFloats,
    torque: float,
    omega: float,
    theta: float,
    reference: float,
) -> tuple[float, float, float, float]:
    """One tick of one channel of the canceller (module docstring) on plain floats and arrays:
    ``params = [harmonics, alpha, beta, 1 / w_ref^2, use_reference, enabled]``
    (:attr:`SynchronousCanceller.params`, ``alpha``, ``beta`` the gains on the raw regressor),
    ``rotors`` the channel's ``(angle multiplier of theta, speed / w_hat)`` per rotor (one or
    two rows), ``x`` the phasors ``(a_h, b_h)`` per harmonic, rotor after rotor, and ``rate``
    their change per tick (both updated in place). Returns ``(C_hat, C_Df, amplitude,
    phase)``. The one copy of the maths: the class and the compiled tick
    (:mod:`rollerrig.compiled_tick`) call it."""
    harmonics, alpha, beta, inv_w2 = int(params[0]), params[1], params[2], params[3]
    half_gain = 0.5 * harmonics * alpha
    n_rotors = len(rotors)
    s = omega * omega * inv_w2
    residual = torque - reference if params[4] != 0.0 else torque
    if harmonics == 1 and n_rotors == 1:  # the default, written out: half the cost
        c, d = math.cos(theta), math.sin(theta)
        x0, x1, u0, u1 = x[0], x[1], rate[0], rate[1]
        prediction = s * (c * x0 + d * x1)
        g = (residual - prediction) * s / (s * s + LOW_SPEED_SCALE)
        x0 += u0 + alpha * g * c
        x1 += u1 + alpha * g * d
        x[0], x[1] = x0, x1
        rate[0], rate[1] = u0 + beta * g * c, u1 + beta * g * d
        estimate = prediction + half_gain * g * s  # half of this tick's update (Tustin)
        first_a, first_b = s * x0, s * x1
    else:
        total = 0.0
        prediction = 0.0
        for j in range(n_rotors):  # the prediction from the phasors before this tick's update
            s_j = s * rotors[j][1] * rotors[j][1]
            total += s_j * s_j
            a = rotors[j][0] * theta
            for h in range(1, harmonics + 1):
                i = 2 * harmonics * j + 2 * (h - 1)
                prediction += s_j * (math.cos(h * a) * x[i] + math.sin(h * a) * x[i + 1])
        g = (residual - prediction) / (total + LOW_SPEED_SCALE)
        for j in range(n_rotors):
            s_j = s * rotors[j][1] * rotors[j][1]
            a = rotors[j][0] * theta
            for h in range(1, harmonics + 1):
                i = 2 * harmonics * j + 2 * (h - 1)
                c, d = math.cos(h * a), math.sin(h * a)
                x[i] += rate[i] + alpha * g * s_j * c
                x[i + 1] += rate[i + 1] + alpha * g * s_j * d
                rate[i] += beta * g * s_j * c
                rate[i + 1] += beta * g * s_j * d
        estimate = prediction + half_gain * g * total
        first_a, first_b = 0.0, 0.0
        for j in range(n_rotors):
            s_j, base = s * rotors[j][1] * rotors[j][1], 2 * harmonics * j
            first_a, first_b = first_a + s_j * x[base], first_b + s_j * x[base + 1]
    # sqrt(a^2 + b^2), not math.hypot: CPython's hypot is its own algorithm, numba's the C
    # library's, and they may differ in the last bit; sqrt is correctly rounded in both
    amplitude = math.sqrt(first_a * first_a + first_b * first_b)
    phase = math.atan2(first_a, first_b)  # a cos + b sin = amplitude sin(theta + phase)
    if params[5] != 0.0:
        return torque - estimate, estimate, amplitude, phase
    return torque, 0.0, amplitude, phase


class SynchronousCanceller(DisturbanceFilter):
    """Alpha-beta harmonic tracker of the imbalance disturbance for ``channels`` wheelsets (see
    the module docstring). Same contract as :class:`rollerrig.hil_blocks.multistate_filter.MultiStateFilter`:
    ``step(u)`` for one channel, ``step_all(inputs)`` for all, outputs :class:`FilterOutput` with
    ``band = NO_BAND`` and the estimated first-harmonic ``amplitude`` [N m, full scale, at the
    current speed] and ``phase`` [rad] (``C_D = amplitude sin(h theta + phase)``; with two rotors
    of the sum of their first-harmonic phasors). ``radius_ratios``: ``kappa`` per channel (None:
    1, equal radii)."""

    def __init__(
        self,
        config: SynchronousCancellerConfig | None = None,
        dt: float = 1e-3,
        channels: int = 1,
        radius_ratios: Sequence[float] | None = None,
    ):
        self.config = config if config is not None else SynchronousCancellerConfig()
        if not (math.isfinite(dt) and dt > 0.0):
            raise ValueError(f"SynchronousCanceller: dt must be a positive number of seconds, got {dt!r}")
        if channels < 1:
            raise ValueError(f"SynchronousCanceller: channels must be >= 1, got {channels!r}")
        cfg = self.config
        if cfg.tracking_time < 10.0 * dt:
            raise ValueError(
                f"SynchronousCanceller: tracking_time = {cfg.tracking_time} s must be at least 10 "
                f"HIL samples ({10.0 * dt:g} s) for the averaged loop to hold"
            )
        ratios = [1.0] * channels if radius_ratios is None else [float(k) for k in radius_ratios]
        if len(ratios) != channels or not all(math.isfinite(k) and k > 0.0 for k in ratios):
            raise ValueError(
                f"SynchronousCanceller: radius_ratios must be {channels} positive numbers, "
                f"got {radius_ratios!r}"
            )
        # per channel, per rotor: (angle multiplier of theta, speed of the rotor / w_hat)
        self._rotors = [
            ((1.0, 1.0),) if abs(k - 1.0) <= EQUAL_RADII else ((k, 1.0), (1.0, 1.0 / k)) for k in ratios
        ]
        self.radius_ratios = ratios
        self.dt = dt
        self.channels = channels
        wn_dt = dt / cfg.tracking_time
        if cfg.tracking_order == 2:
            alpha = math.sqrt(2.0) * wn_dt
            beta = alpha * alpha / (2.0 - alpha)  # Kalata: the steady-state Kalman gains
        else:
            alpha, beta = wn_dt, 0.0
        # gains on the raw regressor: the averaged update is 2 (alpha, beta) / s^2 * (s^2 / 2)
        self._alpha, self._beta = 2.0 * alpha, 2.0 * beta
        self._inv_w2 = 1.0 / cfg.omega_ref**2
        use_reference = cfg.reference == "commanded"
        self.params = [cfg.harmonics, self._alpha, self._beta, self._inv_w2, float(use_reference), 1.0]
        """The parameters of :func:`canceller_channel` (the last, ``enabled``, follows
        :meth:`set_enabled`)."""
        self.enabled = cfg.enabled
        n = 2 * cfg.harmonics  # (a_h, b_h) per harmonic, rotor after rotor; their change per tick
        self._x = [[0.0] * (n * len(rotors)) for rotors in self._rotors]
        self._u = [[0.0] * (n * len(rotors)) for rotors in self._rotors]
        self.reset()

    @property
    def enabled(self) -> bool:
        """Whether the estimate is subtracted (True) or ``C~`` passes through (False)."""
        return bool(self.params[5])

    @enabled.setter
    def enabled(self, enabled: bool) -> None:
        self.params[5] = float(enabled)

    def reset(self) -> None:
        """Phasors and their rates back to zero."""
        for values in (*self._x, *self._u):  # in place: a compiled tick may share them
            values[:] = [0.0] * len(values)

    def step_values(
        self,
        torques_full: Sequence[float],
        omegas: Sequence[float],
        roller_angles: Sequence[float],
        reference_torques_full: Sequence[float],
    ) -> list[tuple[float, float, int, float, float]]:
        """:meth:`step_all` on plain floats, one value per channel in each argument (the fields of
        :class:`FilterInput`); per channel the fields of :class:`FilterOutput` in order,
        ``(torque_filtered, disturbance, band, amplitude, phase)``; the estimate is subtracted
        while :attr:`enabled` and keeps tracking either way."""
        self._check_channels(torques_full)
        params = self.params
        out = []
        signals = zip(torques_full, omegas, roller_angles, reference_torques_full, strict=True)
        for (torque, omega, theta, reference), x, rate, rotors in zip(
            signals, self._x, self._u, self._rotors, strict=True
        ):
            if not math.isfinite(torque * 0.0 + omega * 0.0 + theta * 0.0):  # NaN if any is inf/NaN
                raise ValueError(
                    f"SynchronousCanceller.step: non-finite input torque_estimate={torque!r}, "
                    f"omega={omega!r}, roller_angle={theta!r}"
                )
            filtered, estimate, amplitude, phase = canceller_channel(
                params, rotors, x, rate, torque, omega, theta, reference
            )
            out.append((filtered, estimate, NO_BAND, amplitude, phase))
        return out

    def uncommanded_transfer(
        self, frequency_hz: ArrayLike, omega: float, channel: int = 0
    ) -> NDArray[np.complex128]:
        """Exact transfer of the discrete canceller of ``channel``, at constant speed ``omega``
        [rad/s], from torque content the command does not explain at ``frequency_hz`` [Hz] to
        ``C_hat`` (commanded torque passes with 1). In the signal frame, per rotor ``j`` turning at
        ``w_j`` and harmonic ``h`` with ``q = exp(-i h w_j dt)``, the tracker is the complex filter
        ``G(z) = q / (z - q) (A_j + B_j q / (z - q))`` of the innovation (``A_j, B_j`` the gains at
        this speed, ``alpha s_j^2 / (S + eps)``), the prediction its real part ``(G +
        conj-coefficient G) / 2`` summed over rotors and harmonics, so ``e = r / (1 + H(z))`` and
        ``C_hat - C_ref = (1 - n_h sum_j A_j / 2) e``."""
        z = np.exp(2j * np.pi * np.asarray(frequency_hz, dtype=float) * self.dt)
        s = omega * omega * self._inv_w2
        rotors = self._rotors[channel]
        squares = [(s * f * f) ** 2 for _, f in rotors]
        total = sum(squares) + LOW_SPEED_SCALE
        n = self.config.harmonics
        prediction = np.zeros_like(z)
        gain_sum = 0.0
        with np.errstate(divide="ignore", invalid="ignore"):  # z = q: on a harmonic, T = 0
            for (_, speed_factor), square in zip(rotors, squares, strict=True):
                a, b = self._alpha * square / total, self._beta * square / total
                gain_sum += a
                w_rotor = omega * speed_factor
                for h in range(1, n + 1):
                    for q in (np.exp(-1j * h * w_rotor * self.dt), np.exp(1j * h * w_rotor * self.dt)):
                        pole = q / (z - q)
                        prediction = prediction + 0.5 * pole * (a + b * pole)
            transfer = (1.0 - 0.5 * n * gain_sum) / (1.0 + prediction)
        return np.where(np.isfinite(transfer), transfer, 0.0)
