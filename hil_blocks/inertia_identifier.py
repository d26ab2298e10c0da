"""Online identification of the rig wheelset's spin inertia for the torque estimate (issue 23).

Why: the paper's estimate ``C~ = T_hat r + J_w dw_hat/dt`` (:mod:`rollerrig.hil_blocks.estimator`, paper
3.4) takes ``J_w`` from the vehicle's data (``Iyy / phi_T``). On a rig whose wheelset is not
the nominal one (masses and inertias within 5 %, the Monte Carlo of ``docs/campaigns.md``), the
anti-skid's torque cycles accelerate the wheel hard and the term ``(J_nominal - J_true) dw/dt``
becomes the largest part of the estimation error: over 16 drawn rigs the band follows the
wheelset's drawn mass-and-inertia factor (correlation 0.95), and on one of them (wheelset 4.8 %
heavier) it is 2.65 % of the mean torque with the nominal ``J_w`` and 1.18 % with the rig's true
one (``docs/campaigns.md``, "What drives the band"). The suspensions' stiffnesses do not enter
the wheel's spin equation; the inertia does.

What a rig team can do: identify ``J_w`` on the rig, from what the HIL knows. The wheel obeys
``J_w dw/dt = C - T r`` (``T`` the contact force, measured as ``T_mis``); the HIL commands the
bogie motors, so ``C`` is known to it as the reference ``C_ref`` (the torque it held over the
last interval, the anti-skid's ``C_s``), as in the inertia identification of servo drives from
their torque reference. With ``y = C_ref - T_hat r`` and ``x = dw_hat/dt``::

    y = J_w x + v              v: imbalance, noise, drive error, what the model leaves out

Both sides pass the same band-pass ``H(s)`` (Butterworth, order 2, ``band_hz``, default
0.5-8 Hz, ``scipy.signal.butter`` at ``dt``, run as biquads): ``y_f = J_w x_f + v_f`` holds exactly
for a linear filter, while the band removes the steady torque (where ``x ~ 0`` carries no
information but ``v`` has its offsets), the imbalance lines (10-32 Hz) and the noise (high
frequencies) from the regression, and keeps the anti-skid's cycles (the excitation).

Estimator: a scalar Kalman filter of the constant ``J_w`` (random walk with zero process noise,
i.e. recursive least squares with a prior)::

    K   = P x_f / (x_f^2 P + sigma_v^2)
    J  <- J + K (y_f - J x_f),       P <- (1 - K x_f) P

from ``J = J_nominal``, ``P = (prior_std J_nominal)^2``. After ``n`` samples ``1 / P = 1 / P_0 +
sum x_f^2 / sigma_v^2``: the estimate is the least-squares fit of the band-passed data,
weighted against the prior; with no excitation (no anti-skid cycle, constant speed) ``x_f ~ 0``
and ``J`` stays at the prior, so the identifier never makes the paper's estimate worse than its
prior. ``J`` is held within ``[1 - 3 prior_std, 1 + 3 prior_std] J_nominal``.

What it assumes: the drive's torque follows its reference within the band (a gain error ``g``
of the drive becomes ``J (g - 1) dw/dt`` in ``y``, i.e. it is absorbed into ``J``), and pure
rolling between wheel and roller (``x`` from the roller encoder, :mod:`rollerrig.hil_blocks.estimator`).
Discrete-block order: :meth:`InertiaIdentifier.step_values` returns the estimate held since the
previous tick (used in this tick's ``C~``), then updates it (a one-tick delay on ``J``).

Example::

    >>> ident = InertiaIdentifier(InertiaIdentifierConfig(), dt=1e-3, nominal_inertia_full=112.0)
    >>> import math
    >>> for k in range(20000):       # J = 120 kg m^2, a 2 Hz acceleration, T = 0
    ...     dw = 10.0 * math.sin(2 * math.pi * 2.0 * k * 1e-3)
    ...     j = ident.step_values(120.0 * dw, 0.0, dw)
    >>> round(ident.inertia_full, 1)
    120.0
"""

from __future__ import annotations

import math
from typing import Annotated

from pydantic import Field, model_validator
from scipy import signal

from rollerrig.hil_blocks.block import Floats, MutableFloats
from rollerrig.rig_model.base.config import StrictModel


class InertiaIdentifierConfig(StrictModel):
    """Settings of the wheelset-inertia identification (``[hil.estimator.inertia_identifier]``)."""

    band_hz: tuple[Annotated[float, Field(gt=0.0)], Annotated[float, Field(gt=0.0)]] = Field(
        (0.5, 8.0), description="band-pass [low, high] of the regression [Hz]"
    )
    prior_std: Annotated[float, Field(gt=0.0, le=0.3)] = Field(
        0.1, description="relative std of the prior on J_w (J_nominal) [-]"
    )
    residual_std_full: Annotated[float, Field(gt=0.0)] = Field(
        100.0, description="std of the band-passed residual v_f [N m, full scale]"
    )

    @model_validator(mode="after")
    def _ordered(self) -> InertiaIdentifierConfig:
        lo, hi = self.band_hz
        if not lo < hi:
            raise ValueError(f"band_hz = {list(self.band_hz)}: the low edge must be below the high edge")
        return self


def identifier_bandpass(params: Floats, state: MutableFloats, first: int, value: float) -> float:
    """One sample through the regression's cascade of biquads (direct form II transposed), the
    states ``state[first:first + 2 n]``; ``params`` as :attr:`InertiaIdentifier.params`."""
    for k in range(int(params[3])):
        c, z = 4 + 5 * k, first + 2 * k
        out = params[c] * value + state[z]
        state[z] = params[c + 1] * value - params[c + 3] * out + state[z + 1]
        state[z + 1] = params[c + 2] * value - params[c + 4] * out
        value = out
    return value


def identifier_step(
    params: Floats,
    state: MutableFloats,
    reference_torque_full: float,
    tangential_torque_full: float,
    dw_hat: float,
) -> float:
    """One step of the identification (module docstring) on plain floats: ``params = [R, J_min,
    J_max, n, b0, b1, b2, a1, a2 per section...]`` (:attr:`InertiaIdentifier.params`), ``state =
    [J, P, states of the two band-passes...]`` (updated in place). Returns the inertia held for
    this tick's estimate. The one copy of the maths: the class and the compiled tick
    (:mod:`rollerrig.compiled_tick`) call it."""
    held, p = state[0], state[1]
    n = int(params[3])
    yf = identifier_bandpass(params, state, 2, reference_torque_full - tangential_torque_full)
    xf = identifier_bandpass(params, state, 2 + 2 * n, dw_hat)
    gain = p * xf / (xf * xf * p + params[0])
    state[0] = min(params[2], max(params[1], held + gain * (yf - held * xf)))
    state[1] = (1.0 - gain * xf) * p
    return held


class InertiaIdentifier:
    """Scalar Kalman filter of the wheelset spin inertia (module docstring), full scale."""

    def __init__(self, config: InertiaIdentifierConfig, dt: float, nominal_inertia_full: float) -> None:
        if not (math.isfinite(dt) and dt > 0.0):
            raise ValueError(f"InertiaIdentifier: dt must be a positive number, got {dt!r}")
        if not (math.isfinite(nominal_inertia_full) and nominal_inertia_full > 0.0):
            raise ValueError(
                f"InertiaIdentifier: nominal_inertia_full must be positive, got {nominal_inertia_full!r}"
            )
        lo, hi = config.band_hz
        if hi >= 0.5 / dt:
            raise ValueError(
                f"InertiaIdentifier: band_hz high edge {hi} Hz must be below the Nyquist frequency "
                f"{0.5 / dt:g} Hz"
            )
        self.config = config
        self.dt = dt
        self.nominal_inertia_full = nominal_inertia_full
        sos = signal.butter(2, [lo, hi], btype="bandpass", fs=1.0 / dt, output="sos")
        spread = 3.0 * config.prior_std
        bounds = ((1.0 - spread) * nominal_inertia_full, (1.0 + spread) * nominal_inertia_full)
        sections = [float(v) for row in sos for v in (*row[:3], *row[4:])]  # b0 b1 b2 a1 a2 each
        self.params = (config.residual_std_full**2, *bounds, float(len(sos)), *sections)
        """The parameters of :func:`identifier_step`."""
        self.state = [0.0] * (2 + 4 * len(sos))
        """The state of :func:`identifier_step`: ``J``, ``P``, the regression's filter states."""
        self.reset()

    @property
    def inertia_full(self) -> float:
        """The identified ``J_w`` [kg m^2, full scale] of the next estimate."""
        return self.state[0]

    def reset(self) -> None:
        """Back to the prior: ``J = J_nominal``, filters at rest."""
        p0 = (self.config.prior_std * self.nominal_inertia_full) ** 2
        self.state[:] = [self.nominal_inertia_full, p0] + [0.0] * (len(self.state) - 2)

    def step_values(
        self, reference_torque_full: float, tangential_torque_full: float, dw_hat: float
    ) -> float:
        """The inertia [kg m^2, full scale] for this tick's estimate (held since the last tick),
        then one update from ``C_ref`` [N m], ``T_hat r`` [N m] and ``dw_hat`` [rad/s^2]."""
        return identifier_step(self.params, self.state, reference_torque_full, tangential_torque_full, dw_hat)
