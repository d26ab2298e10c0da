"""Torque estimator: wheel speed, wheel acceleration and bogie-motor torque from rig sensors.

Paper section 3.4: the rig measures only the roller speed ``w_rm`` and the tangential reaction
``T_mis`` in the roller support. With high adhesion (pure rolling: ``w r_c = -w_rm R_c``),

    w_hat = -kappa w_rm,          dw_hat/dt = -kappa dw_rm/dt    (roller turns the other way)
    T_hat = T_mis,                C~ = T_hat r + J_w dw_hat/dt

with ``kappa = R_c / r_c`` the rig's roller-to-wheel rolling-radius ratio (the paper's rig has
equal radii, ``kappa = 1``, ``w_hat = -w_rm``; ``radius_ratio``), ``r`` the wheel radius and
``J_w`` the wheelset's spin inertia (the paper writes ``J_B``;
see "Which inertia" below). Everything is returned at **full scale**: the measured force comes
from the scaled rig and is converted with ``Scaling.force`` (``phi_L**4``); speeds and
accelerations are not scaled (Iwnicki, ``phi_t = 1``).

``dw_hat/dt`` comes from a filtered differentiator, Tustin-discretised at ``dt`` (without
prewarping, so the low-frequency gain stays that of an exact derivative):

- order 1: ``D(s) = s / (1 + s / w_c)``;
- order 2 (default): ``D(s) = s w_c**2 / (s**2 + 2 zeta w_c s + w_c**2)``,

``w_c = 2 pi derivative_bandwidth_hz``. Default ``w_c = 2 pi 250 Hz``, ``zeta = 1/sqrt(2)``: the
gain is within 1 +- 0.01 up to 32 Hz; the lag behind the exact derivative is
``atan2(2 zeta x, 1 - x**2)``, ``x = f / 250 Hz``, i.e. 3.2 deg at 10 Hz, 6.5 deg at 20 Hz and
10.4 deg at 32 Hz (the imbalance range, paper 3.1.3), and the noise gain falls with
-20 dB/decade (relative to the exact derivative -40 dB/decade) above 250 Hz. The derivative's
phase at the imbalance frequencies only changes the disturbance that the multi-state filter
then removes; the true torque (< 10 Hz) sees less than 3.3 deg.

Robust variant (issue 23): ``inertia = "identified"`` replaces ``J_w`` by its online estimate
(:mod:`rollerrig.hil_blocks.inertia_identifier`: a scalar Kalman filter on ``C_ref - T_hat r = J_w
dw_hat/dt``, band-passed to the anti-skid's cycles), because the wheelset inertia, not the
suspensions, carries the estimation error on rigs that differ from the nominal one.

Sign conventions: ``T_mis`` is positive when the wheel drives the roller (traction), so that a
positive motor torque ``C`` accelerates the wheel forward (``w_hat > 0``, ``w_rm < 0``).

Which inertia: the paper says ``J_B``, "the total inertia of the axle/roller system". But
``T_mis`` is the contact force carried by the roller support (:mod:`rollerrig.rig_model.sensors`), so the
wheel alone obeys ``J_w dw/dt = C - T r`` and the inertia that belongs here is the wheelset's
(plus what turns with it), ``J_w``; with ``J_B = J_w + J_R (r/R)^2`` the estimate would carry
``J_R (r/R)^2 dw/dt`` too much, which the controller's linear term feeds back with the gain
``1 - J_B phi_T / J`` (-2.2 on the default rig) and the loop loses tracking. ``J_B`` stays the
controller's symbol (:mod:`rollerrig.hil_blocks.controller`).

Example::

    >>> est = TorqueEstimator(EstimatorConfig(), dt=1e-3, wheel_radius_full=0.46,
    ...                       wheelset_inertia_full=112.0, scaling=Scaling(5.0))
    >>> out = est.step(EstimatorInput(roller_speed=-150.0, support_force_scaled=40.0))
    >>> out.w_hat, out.tangential_force_full        # 150 rad/s, 40 N * 5**4
    (150.0, 25000.0)
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Literal

import numpy as np
from pydantic import Field
from scipy import signal

from rollerrig.hil_blocks.block import Floats, MutableFloats
from rollerrig.hil_blocks.inertia_identifier import InertiaIdentifier, InertiaIdentifierConfig
from rollerrig.rig_model.base.config import StrictModel
from rollerrig.rig_model.base.scaling import Scaling


class EstimatorConfig(StrictModel):
    """Torque estimator settings (paper 3.4). ``inertia``: ``"nominal"`` (the paper's estimator,
    ``J_w`` of the vehicle data) or ``"identified"`` (``J_w`` identified online on the rig,
    :mod:`rollerrig.hil_blocks.inertia_identifier`, with ``inertia_identifier``'s settings)."""

    inertia: Literal["nominal", "identified"] = Field(
        "nominal", description="J_w of the vehicle data (paper) or identified on the rig"
    )
    inertia_identifier: InertiaIdentifierConfig = InertiaIdentifierConfig()

    derivative_order: Literal[1, 2] = Field(
        2, description="order of the filtered differentiator for dw_hat/dt"
    )
    derivative_bandwidth_hz: float = Field(
        250.0, gt=0.0, description="differentiator bandwidth w_c / (2 pi) [Hz]"
    )
    derivative_damping: float = Field(
        1.0 / math.sqrt(2.0), gt=0.0, le=2.0, description="damping ratio (order 2 only) [-]"
    )


@dataclass(slots=True)
class EstimatorInput:
    roller_speed: float  # w_rm measured [rad/s about +y] (< 0 rolling forward)
    support_force_scaled: float  # T_mis measured at the scaled rig [N]
    reference_torque_full: float = 0.0  # motor torque held over the last interval [N m, full]


@dataclass(slots=True)
class EstimatorOutput:
    """One tick of the estimator, full scale."""

    w_hat: float  # estimated wheel angular speed [rad/s] (= -kappa w_rm)
    dw_hat: float  # estimated wheel angular acceleration [rad/s^2] (filtered derivative)
    torque_estimate_full: float  # C~ = T_hat r + J_w dw_hat [N m], full scale
    tangential_force_full: float  # T_hat = T_mis * Scaling.force [N], full scale


def differentiator_coefficients(config: EstimatorConfig, dt: float) -> tuple[np.ndarray, np.ndarray]:
    """Digital (Tustin) filtered differentiator ``(b, a)``, padded to length 3, ``a[0] = 1``."""
    wc = 2.0 * math.pi * config.derivative_bandwidth_hz
    if config.derivative_order == 1:
        num, den = [1.0, 0.0], [1.0 / wc, 1.0]
    else:
        zeta = config.derivative_damping
        num, den = [wc * wc, 0.0], [1.0, 2.0 * zeta * wc, wc * wc]
    b, a = signal.bilinear(num, den, fs=1.0 / dt)
    b = np.pad(b / a[0], (0, 3 - len(b)))
    a = np.pad(a / a[0], (0, 3 - len(a)))
    return b, a


def estimator_measure(
    params: Floats, state: MutableFloats, roller_speed: float, support_force_scaled: float
) -> tuple[float, float, float, float]:
    """The estimator's sensor side on plain floats and sequences of floats: ``(w_hat, dw_hat, T_hat r,
    T_hat)`` [rad/s, rad/s^2, N m, N; full scale] from the measured roller speed and scaled
    support force (module docstring); one DF2T step of the differentiator, which starts in
    steady state at the first ``w_hat``. ``params = [kappa, phi_F, r, b0, b1, b2, a1, a2, zi0,
    zi1]`` (:attr:`TorqueEstimator.params`), ``state = [z0, z1, started]`` (updated in place).
    The one copy of the maths: the class and the compiled tick (:mod:`rollerrig.compiled_tick`)
    call it and :func:`estimator_torque`."""
    w_hat = -params[0] * roller_speed
    if state[2] == 0.0:
        state[0] = params[8] * w_hat
        state[1] = params[9] * w_hat
        state[2] = 1.0
    y = params[3] * w_hat + state[0]
    state[0] = params[4] * w_hat - params[6] * y + state[1]
    state[1] = params[5] * w_hat - params[7] * y
    t_hat_full = support_force_scaled * params[1]
    return w_hat, y, t_hat_full, t_hat_full * params[2]


def estimator_torque(tangential_torque_full: float, inertia_full: float, dw_hat: float) -> float:
    """``C~ = T_hat r + J_w dw_hat`` [N m, full scale]."""
    return tangential_torque_full + inertia_full * dw_hat


class TorqueEstimator:
    """``w_hat = -kappa w_rm``, ``dw_hat`` filtered, ``C~ = T_hat r + J_w dw_hat`` (paper 3.4).

    Inputs of :meth:`step`: the roller speed ``w_rm`` [rad/s] (not scaled) and the measured
    tangential support force of the **scaled** rig [N]; outputs full scale. Discrete-block
    order: all outputs have direct feedthrough (the differentiator's state updates after).
    """

    def __init__(
        self,
        config: EstimatorConfig,
        dt: float,
        wheel_radius_full: float,
        wheelset_inertia_full: float,
        scaling: Scaling,
        radius_ratio: float = 1.0,
    ) -> None:
        for name, value in (
            ("dt", dt),
            ("wheel_radius_full", wheel_radius_full),
            ("wheelset_inertia_full", wheelset_inertia_full),
            ("radius_ratio", radius_ratio),
        ):
            if not (math.isfinite(value) and value > 0.0):
                raise ValueError(f"TorqueEstimator: {name} must be a positive number, got {value!r}")
        nyquist = 0.5 / dt
        if config.derivative_bandwidth_hz >= nyquist:
            raise ValueError(
                f"TorqueEstimator: derivative_bandwidth_hz = {config.derivative_bandwidth_hz} must "
                f"be below the Nyquist frequency 1 / (2 dt) = {nyquist:g} Hz"
            )
        self.config = config
        self.dt = dt
        self.wheel_radius_full = wheel_radius_full
        self.wheelset_inertia_full = wheelset_inertia_full
        self.radius_ratio = radius_ratio
        b, a = differentiator_coefficients(config, dt)
        zi = signal.lfilter_zi(b, a)
        self.params = (
            radius_ratio,
            scaling.force,
            wheel_radius_full,
            *b.tolist(),
            *a[1:].tolist(),
            *zi.tolist(),
        )
        """``[kappa, phi_F, r, b0, b1, b2, a1, a2, zi0, zi1]`` (:func:`estimator_measure`)."""
        self.state = [0.0, 0.0, 0.0]
        """``[z0, z1, started]``: the differentiator's DF2T state, 1 once it has started."""
        self.identifier = (
            InertiaIdentifier(config.inertia_identifier, dt, wheelset_inertia_full)
            if config.inertia == "identified"
            else None
        )

    def reset(self) -> None:
        """Forget the derivative state; the next step starts at rest (dw_hat = 0)."""
        self.state[:] = (0.0, 0.0, 0.0)
        if self.identifier is not None:
            self.identifier.reset()

    @property
    def inertia_full(self) -> float:
        """The ``J_w`` [kg m^2, full scale] of the next estimate (nominal or identified)."""
        return self.wheelset_inertia_full if self.identifier is None else self.identifier.inertia_full

    def step(self, u: EstimatorInput) -> EstimatorOutput:
        """One tick from the measured roller speed [rad/s] and scaled support force [N]."""
        return EstimatorOutput(
            *self.step_values(u.roller_speed, u.support_force_scaled, u.reference_torque_full)
        )

    def step_values(
        self, roller_speed: float, support_force_scaled: float, reference_torque_full: float = 0.0
    ) -> tuple[float, float, float, float]:
        """:meth:`step` on plain floats: the fields of :class:`EstimatorOutput` in order,
        ``(w_hat, dw_hat, torque_estimate_full, tangential_force_full)``.
        ``reference_torque_full``: the motor torque the HIL held over the last interval [N m,
        full scale], which only the inertia identification uses."""
        w_rm, force = roller_speed, support_force_scaled
        if not (math.isfinite(w_rm) and math.isfinite(force)):
            raise ValueError(f"TorqueEstimator.step: non-finite input w_rm={w_rm!r}, T_mis={force!r}")
        w_hat, dw_hat, t_hat_full, tangential_torque_full = estimator_measure(
            self.params, self.state, w_rm, force
        )
        if self.identifier is None:
            inertia = self.wheelset_inertia_full
        else:
            inertia = self.identifier.step_values(reference_torque_full, tangential_torque_full, dw_hat)
        return w_hat, dw_hat, estimator_torque(tangential_torque_full, inertia, dw_hat), t_hat_full
