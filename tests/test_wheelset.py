"""Wheelset block: adhesion below the limit (small delta, T r = C), macro-sliding above it."""

from __future__ import annotations

import math

import pytest
from scipy.optimize import brentq

from rollerrig.hil_blocks.adhesion import AdhesionConfig
from rollerrig.hil_blocks.wheelset import WheelsetBlock, WheelsetBlockConfig, WheelsetInput
from rollerrig.rig_model.base.vehicle import load_vehicle

V = 69.0  # train speed [m/s], held constant here
N = 110e3  # axle load [N]
#: The default creep curve (rollerrig.hil_blocks.adhesion docstring), typed in: the checks below evaluate
#: it here instead of calling AdhesionLaw
MU_STATIC, MU_DYNAMIC, DELTA_PEAK, DELTA_DECAY = 0.05, 0.04, 0.01, 0.1


def mu_typed(delta: float) -> float:
    """``mu_s (1 - (1 - u)^3)``, ``u = delta / delta_peak <= 1``; then
    ``mu_d + (mu_s - mu_d) exp(-(delta - delta_peak) / delta_decay)`` (traction, delta >= 0)."""
    if delta <= DELTA_PEAK:
        return MU_STATIC * (1.0 - (1.0 - delta / DELTA_PEAK) ** 3)
    return MU_DYNAMIC + (MU_STATIC - MU_DYNAMIC) * math.exp(-(delta - DELTA_PEAK) / DELTA_DECAY)


@pytest.fixture(scope="module")
def vehicle():
    return load_vehicle("vehicles/manchester_wagon.toml")


def _run(block: WheelsetBlock, torque: float, seconds: float):
    out = None
    for _ in range(round(seconds / block.dt)):
        out = block.step(WheelsetInput(torque, V, N))
    return out


def test_below_adhesion_limit_follows_the_train(vehicle) -> None:
    adh = AdhesionConfig()
    block = WheelsetBlock(WheelsetBlockConfig(), adh, vehicle, 1e-3)
    r = vehicle.wheelset.nominal_wheel_radius
    torque = 0.6 * MU_STATIC * N * r  # 60 % of the adhesion limit
    out = _run(block, torque, 1.0)
    # equilibrium T r = C: delta from inverting mu(delta) N r = C on the micro-slip branch
    delta_eq = brentq(lambda d: mu_typed(d) * N * r - torque, 0.0, DELTA_PEAK)
    assert out.relative_sliding == pytest.approx(delta_eq, rel=1e-6)
    assert 0.0 < out.relative_sliding < DELTA_PEAK
    assert out.tangential_force_full * r == pytest.approx(torque, rel=1e-6)
    assert out.omega == pytest.approx(V / r / (1 - delta_eq), rel=1e-9)
    assert abs(out.omega_dot) < 1e-6


def test_above_adhesion_limit_macro_sliding(vehicle) -> None:
    adh = AdhesionConfig()
    block = WheelsetBlock(WheelsetBlockConfig(), adh, vehicle, 1e-3)
    r = vehicle.wheelset.nominal_wheel_radius
    torque = 1.5 * MU_STATIC * N * r
    out1 = _run(block, torque, 0.5)
    out2 = _run(block, torque, 0.5)
    assert out2.relative_sliding > out1.relative_sliding > DELTA_PEAK  # growing
    # deep sliding: mu near its dynamic value, the wheel accelerates at (C - mu N r) / J
    assert MU_DYNAMIC < out2.mu < MU_STATIC
    J = vehicle.wheelset.Iyy
    # recomputed from the output speed alone, not from the block's own mu: eq. (16), then the
    # creep curve typed in (mu_typed)
    delta = (r * out2.omega - V) / max(abs(r * out2.omega), abs(V))
    mu = mu_typed(delta)
    assert out2.omega_dot == pytest.approx((torque - mu * N * r) / J, rel=1e-9)
    assert out2.omega_dot > (torque - MU_STATIC * N * r) / J


def test_speed_bounded(vehicle) -> None:
    block = WheelsetBlock(WheelsetBlockConfig(initial_omega=199.0), AdhesionConfig(), vehicle, 1e-3)
    out = _run(block, 20000.0, 0.5)
    assert out.omega == 200.0
    block = WheelsetBlock(WheelsetBlockConfig(initial_omega=1.0), AdhesionConfig(), vehicle, 1e-3)
    out = _run(block, -20000.0, 0.5)
    assert out.omega == 0.0


def test_stiff_low_speed_is_stable(vehicle) -> None:
    """At 2 m/s the micro-slip time constant (~0.7 ms) is below dt = 1 ms: explicit Euler would
    diverge; the block settles on the equilibrium T r = C without oscillating."""
    adh = AdhesionConfig()
    v_low = 2.0
    r = vehicle.wheelset.nominal_wheel_radius
    block = WheelsetBlock(WheelsetBlockConfig(initial_omega=v_low / r), adh, vehicle, 1e-3)
    torque = 0.5 * MU_STATIC * N * r
    deltas = [block.step(WheelsetInput(torque, v_low, N)).relative_sliding for _ in range(300)]
    delta_eq = brentq(lambda d: mu_typed(d) * N * r - torque, 0.0, DELTA_PEAK)
    assert deltas[-1] == pytest.approx(delta_eq, rel=1e-6)
    assert all(0.0 <= d <= delta_eq * (1 + 1e-9) for d in deltas)  # monotone approach, no overshoot
