"""Anti-skid: each criterion alone triggers, no action in braking, torque restored after re-adhesion."""

from __future__ import annotations

import pytest

from rollerrig.hil_blocks.antiskid import AntiSkid, AntiSkidConfig, AntiSkidInput

R = 0.46
V = 69.0
W0 = V / R  # pure rolling
DT = 1e-3


def _asd(**kw) -> AntiSkid:
    return AntiSkid(AntiSkidConfig(**kw), wheel_radius=R, dt=DT)


def test_speed_criterion_alone() -> None:
    asd = _asd()
    cfg = asd.config
    w_slide = (V + 1.1 * cfg.speed_threshold) / R
    out = asd.step(AntiSkidInput(3000.0, w_slide, 0.0, V, 0.0))  # e_a = 0
    assert out.sliding == 1 and out.speed_error == pytest.approx(1.1 * cfg.speed_threshold)
    assert out.torque_full == 3000.0  # reduction from the next tick (one-tick delay)
    out = asd.step(AntiSkidInput(3000.0, w_slide, 0.0, V, 0.0))
    assert out.torque_full == pytest.approx(3000.0 - cfg.rate_down * DT)
    # just below the threshold (and no acceleration error): adhesion
    asd2 = _asd()
    out = asd2.step(AntiSkidInput(3000.0, (V + 0.9 * cfg.speed_threshold) / R, 0.0, V, 0.0))
    assert out.sliding == 0


def test_acceleration_criterion_alone() -> None:
    asd = _asd()
    cfg = asd.config
    a_train = 0.3
    w_dot = (a_train + 1.1 * cfg.acceleration_threshold) / R
    out = asd.step(AntiSkidInput(3000.0, W0, w_dot, V, a_train))  # e_v = 0
    assert out.sliding == 1
    assert out.acceleration_error == pytest.approx(1.1 * cfg.acceleration_threshold)
    out = _asd().step(AntiSkidInput(3000.0, W0, (a_train + 0.9 * cfg.acceleration_threshold) / R, V, a_train))
    assert out.sliding == 0


def test_no_action_in_braking() -> None:
    asd = _asd()
    w_slide = (V + 5.0) / R
    for _ in range(500):
        out = asd.step(AntiSkidInput(-4000.0, w_slide, 10.0, V, 0.0))
        assert out.torque_full == -4000.0
    assert out.sliding == 1  # the logic still reports the state


def test_torque_restored_after_readhesion_with_hysteresis() -> None:
    cfg = AntiSkidConfig(rate_down=10000.0, rate_up=2000.0)
    asd = AntiSkid(cfg, wheel_radius=R, dt=DT)
    demand = 3000.0
    w_slide = (V + 2 * cfg.speed_threshold) / R
    for _ in range(101):  # 1 detection tick + 100 ticks of reduction
        out = asd.step(AntiSkidInput(demand, w_slide, 0.0, V, 0.0))
    assert out.torque_full == pytest.approx(demand - 100 * cfg.rate_down * DT)  # 2000 N m
    # between release and threshold: hysteresis keeps sliding (and reducing)
    w_mid = (V + 0.5 * (cfg.speed_release + cfg.speed_threshold)) / R
    out = asd.step(AntiSkidInput(demand, w_mid, 0.0, V, 0.0))
    assert out.sliding == 1
    assert out.torque_full == pytest.approx(demand - 101 * cfg.rate_down * DT)
    reduced = demand - 102 * cfg.rate_down * DT  # first torque in adhesion
    # re-adhesion: the torque climbs back at rate_up until it meets the demand
    ticks_to_restore = round((demand - reduced) / (cfg.rate_up * DT))
    torques = [
        asd.step(AntiSkidInput(demand, W0, 0.0, V, 0.0)).torque_full for _ in range(ticks_to_restore + 50)
    ]
    assert torques[0] == pytest.approx(reduced)
    assert torques[10] == pytest.approx(reduced + 10 * cfg.rate_up * DT)
    assert torques[ticks_to_restore - 5] < demand
    assert torques[ticks_to_restore] == pytest.approx(demand)
    assert torques[-1] == demand


def test_bad_config() -> None:
    with pytest.raises(ValueError, match="speed_release"):
        AntiSkidConfig(speed_threshold=0.5, speed_release=0.6)
