"""Torque estimator (paper 3.4): C~ = T_hat r + J_B dw_hat/dt, w_hat = -w_rm, full scale."""

from __future__ import annotations

import math

import numpy as np
import pytest
from pydantic import ValidationError

from rollerrig.hil_blocks.estimator import EstimatorConfig, EstimatorInput, TorqueEstimator
from rollerrig.rig_model.base.scaling import Scaling

DT = 1e-3
R_WHEEL_FULL = 0.46  # m, Manchester wheelset
J_W_FULL = 112.0  # kg m^2, the wheelset's spin inertia (Manchester wagon)
SCALING = Scaling(5.0)


def make(config: EstimatorConfig | None = None) -> TorqueEstimator:
    return TorqueEstimator(
        config or EstimatorConfig(),
        dt=DT,
        wheel_radius_full=R_WHEEL_FULL,
        wheelset_inertia_full=J_W_FULL,
        scaling=SCALING,
    )


def analog_derivative_ratio(config: EstimatorConfig, f_hz: float) -> complex:
    """D(j w) / (j w) of the analog prototype: 1 for an exact derivative."""
    s = 2j * math.pi * f_hz
    wc = 2.0 * math.pi * config.derivative_bandwidth_hz
    if config.derivative_order == 1:
        return 1.0 / (1.0 + s / wc)
    zeta = config.derivative_damping
    return wc**2 / (s**2 + 2.0 * zeta * wc * s + wc**2)


def fit_phasor(t: np.ndarray, y: np.ndarray, omega: float) -> complex:
    basis = np.column_stack([np.sin(omega * t), np.cos(omega * t)])
    (p, q), *_ = np.linalg.lstsq(basis, y, rcond=None)
    return complex(p, q)


def test_recovers_known_torque_of_accelerating_wheel():
    """Wheel speed and contact force in closed form; the torque follows from C = T r + J_B w'."""
    t = np.arange(0.0, 3.0, DT)
    w0, alpha, beta, f_w = 120.0, 2.0, 0.5, 2.0  # rad/s, rad/s^2, rad/s, Hz
    w_wheel = w0 + alpha * t + beta * np.sin(2 * np.pi * f_w * t)
    dw_wheel = alpha + beta * 2 * np.pi * f_w * np.cos(2 * np.pi * f_w * t)
    t_full = 26000.0 + 3000.0 * np.sin(2 * np.pi * 0.5 * t)  # N, traction force on the roller
    torque_full = t_full * R_WHEEL_FULL + J_W_FULL * dw_wheel

    est = make()
    out = [
        est.step(EstimatorInput(roller_speed=-w, support_force_scaled=tf / 5.0**4))
        for w, tf in zip(w_wheel, t_full, strict=True)
    ]
    c_est = np.array([o.torque_estimate_full for o in out])
    np.testing.assert_allclose([o.w_hat for o in out], w_wheel, rtol=0, atol=1e-12)
    np.testing.assert_allclose([o.tangential_force_full for o in out], t_full, rtol=1e-12)

    # after the start transient, the only error is the differentiator's response at f_w
    lag = abs(1.0 - analog_derivative_ratio(EstimatorConfig(), f_w))
    bound = 1.5 * J_W_FULL * beta * 2 * np.pi * f_w * lag
    settled = t >= 0.1
    err = np.max(np.abs(c_est[settled] - torque_full[settled]))
    assert err <= bound, (err, bound)
    assert bound < 0.005 * np.min(torque_full)  # a meaningful tolerance: < 0.5 % of C


def test_sign_conventions():
    est = make()
    out = est.step(EstimatorInput(roller_speed=-150.0, support_force_scaled=40.0))
    assert out.w_hat == 150.0
    assert out.tangential_force_full == pytest.approx(40.0 * 625.0)
    # roller speeding up in the negative direction = wheel accelerating forward
    w_rm = -150.0 - 3.0 * np.arange(1, 400) * DT
    for w in w_rm:
        out = est.step(EstimatorInput(roller_speed=float(w), support_force_scaled=40.0))
    assert out.dw_hat == pytest.approx(3.0, rel=1e-6)
    assert out.torque_estimate_full == pytest.approx(25000.0 * R_WHEEL_FULL + J_W_FULL * 3.0)


def test_starts_at_speed_without_derivative_kick():
    est = make()
    for _ in range(50):
        out = est.step(EstimatorInput(roller_speed=-150.0, support_force_scaled=10.0))
        assert abs(out.dw_hat) < 1e-9
    est.reset()
    out = est.step(
        EstimatorInput(roller_speed=-80.0, support_force_scaled=10.0)
    )  # a new start after reset: no kick either
    assert abs(out.dw_hat) < 1e-9


@pytest.mark.parametrize("order", [1, 2])
def test_derivative_gain_and_phase_at_20_hz(order):
    """At 20 Hz: gain 1 +- 0.01 and the analog prototype's lag +- 0.1 deg (Tustin warping)."""
    config = EstimatorConfig(derivative_order=order)
    est = make(config)
    f = 20.0
    omega = 2 * np.pi * f
    t = np.arange(0.0, 1.0, DT)
    w_hat = 0.3 * np.sin(omega * t)
    dw = np.array([est.step(EstimatorInput(roller_speed=-w, support_force_scaled=0.0)).dw_hat for w in w_hat])
    tail = t >= 0.2
    ratio = fit_phasor(t[tail], dw[tail], omega) / (0.3 * omega * 1j)  # exact: 0.3 w cos
    expected = analog_derivative_ratio(config, f)
    assert abs(abs(ratio) - 1.0) <= 0.01
    assert math.degrees(np.angle(ratio)) == pytest.approx(math.degrees(np.angle(expected)), abs=0.1)
    lag_deg = -math.degrees(np.angle(ratio))
    assert 0.0 < lag_deg <= (7.0 if order == 2 else 5.0)  # stated in the module docstring


def test_derivative_attenuates_noise_above_bandwidth():
    est = make()
    f = 400.0
    omega = 2 * np.pi * f
    t = np.arange(0.0, 0.5, DT)
    w_hat = 1e-3 * np.sin(omega * t)
    dw = np.array([est.step(EstimatorInput(roller_speed=-w, support_force_scaled=0.0)).dw_hat for w in w_hat])
    tail = t >= 0.1
    gain_vs_exact = abs(fit_phasor(t[tail], dw[tail], omega)) / (1e-3 * omega)
    analog = abs(analog_derivative_ratio(EstimatorConfig(), f))  # 1/sqrt(1 + 1.6**4) = 0.36
    assert gain_vs_exact <= analog


def test_bad_inputs():
    with pytest.raises(ValueError, match="wheelset_inertia_full"):
        TorqueEstimator(EstimatorConfig(), DT, R_WHEEL_FULL, -1.0, SCALING)
    with pytest.raises(ValueError, match="Nyquist"):
        TorqueEstimator(EstimatorConfig(derivative_bandwidth_hz=600.0), DT, 0.46, 1.0, SCALING)
    with pytest.raises(ValueError, match="non-finite"):
        make().step(EstimatorInput(roller_speed=float("nan"), support_force_scaled=0.0))
    with pytest.raises(ValidationError):
        EstimatorConfig(derivative_order=3)
