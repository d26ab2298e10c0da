"""Braking blocks on their own: the virtual rail (patches by position, recovery), the brake
cylinder (first order with dead time), the WSP (reference speed, criteria) and the adhesion
envelope, each against a closed form or a hand computation."""

from __future__ import annotations

import math

import numpy as np
import pytest

from rollerrig.hil_blocks.adhesion import AdhesionConfig, AdhesionLaw
from rollerrig.hil_blocks.brake import (
    APPLY,
    DUMP,
    HOLD,
    REFILL,
    BrakeConfig,
    BrakeCylinder,
    BrakeCylinderConfig,
    BrakeDemand,
)
from rollerrig.hil_blocks.rail_adhesion import (
    AdhesionPatch,
    LineConfig,
    RailAdhesion,
    RecoveryConfig,
    recovered_mu,
    wheelset_offsets,
)
from rollerrig.hil_blocks.wsp import Wsp, WspConfig
from rollerrig.rig_model.base.config import ConfigError, validate_dict
from rollerrig.rig_model.base.vehicle import load_vehicle

DT = 1e-3


@pytest.fixture(scope="module")
def vehicle():
    return load_vehicle("vehicles/manchester_wagon.toml")


def test_wheelset_offsets_follow_the_geometry(vehicle) -> None:
    """Manchester wagon: bogie centres 19 m apart, wheelbase 2.56 m."""
    assert wheelset_offsets(vehicle) == pytest.approx((10.78, 8.22, -8.22, -10.78))


def test_a_patch_reaches_each_wheelset_at_the_distance_its_position_gives(vehicle) -> None:
    """Carbody advanced in 1 mm steps: wheelset i enters the patch [s_p, s_e) when the carbody is at
    s_p - e_i and leaves it at s_e - e_i (to the step)."""
    s_p, s_e = 50.0, 80.0
    patch = AdhesionPatch(start=s_p, end=s_e, mu_static=0.02, mu_dynamic=0.016)
    rail = RailAdhesion(LineConfig(patches=[patch]), AdhesionConfig(), vehicle, DT)
    offsets = wheelset_offsets(vehicle)
    positions = np.arange(0.0, 100.0, 1e-3)
    on = np.array([[m == 0.02 for m in rail.step_values(x, (0.0,) * 4)[0]] for x in positions])
    for i, e in enumerate(offsets):
        enter = positions[np.argmax(on[:, i])]
        leave = positions[len(on) - np.argmax(on[::-1, i])]
        assert enter == pytest.approx(s_p - e, abs=1.1e-3), i
        assert leave == pytest.approx(s_e - e, abs=1.1e-3), i


def test_recovery_is_monotone_in_the_dissipated_energy_and_the_closed_form() -> None:
    energies = np.linspace(0.0, 5000.0, 501)
    mu = np.array([recovered_mu(0.02, 0.15, e, 500.0) for e in energies])
    assert mu[0] == pytest.approx(0.02, rel=1e-12) and np.all(np.diff(mu) > 0.0) and mu[-1] < 0.15
    assert mu[-1] == pytest.approx(0.15 - math.exp(-10.0) * 0.13)
    assert recovered_mu(0.2, 0.15, 1e4, 500.0) == 0.2  # better than clean: unchanged


def test_trailing_wheelsets_find_the_rail_their_predecessors_cleaned(vehicle) -> None:
    """The leading wheelset dissipates 1 kW for 0.1 s standing on a 0.5 m cell (200 J/m); with the
    carbody moved so that wheelset 2 stands on that cell, wheelset 2 reads the recovered level
    of 200 J/m, the leading one the pattern, the rear ones (on cells nobody heated) the pattern."""
    rec = RecoveryConfig(enabled=True, energy_scale=500.0, cell_length=0.5)
    rail = RailAdhesion(
        LineConfig(recovery=rec), AdhesionConfig(mu_static=0.02, mu_dynamic=0.016), vehicle, DT
    )
    offsets = wheelset_offsets(vehicle)
    power = 1000.0  # W, leading wheelset only
    for _ in range(100):  # 0.1 s at carbody 0: 100 J on the leading wheelset's cell
        rail.step_values(0.0, (power, 0.0, 0.0, 0.0))
    # carbody moved so that wheelset 2 stands where wheelset 1 stood
    shift = offsets[0] - offsets[1]
    mu_s, _, _ = rail.step_values(shift, (0.0,) * 4)
    expected = recovered_mu(0.02, 0.15, 100.0 / 0.5, 500.0)
    assert mu_s[0] == 0.02  # the leading wheelset always finds the pattern
    assert mu_s[1] == pytest.approx(expected, rel=1e-12)
    assert mu_s[2:] == pytest.approx([0.02, 0.02], rel=1e-12)  # their cells saw nothing


def test_off_the_line_is_one_clear_error(vehicle) -> None:
    rail = RailAdhesion(LineConfig(length=100.0), AdhesionConfig(), vehicle, DT)
    with pytest.raises(ValueError, match=r"off the line.*hil\.line\.length"):
        rail.step_values(95.0, (0.0,) * 4)


def test_a_uniform_line_gives_what_the_general_path_gives(vehicle) -> None:
    """The uniform line's fast path (no patches, gradient or recovery) against the general path
    of a line whose one patch lies beyond the run: the same levels, also after a live
    ``set_mu``, and the off-line error for the rear wheelset too."""
    far = AdhesionPatch(start=9000.0, mu_static=0.02, mu_dynamic=0.01)
    uniform = RailAdhesion(LineConfig(), AdhesionConfig(), vehicle, DT)
    general = RailAdhesion(LineConfig(patches=[far]), AdhesionConfig(), vehicle, DT)
    for k, position in enumerate(np.linspace(0.0, 500.0, 41)):
        if k == 20:
            uniform.set_mu(0.07)
            general.set_mu(0.07)
        powers = (1.0,) * 4
        assert uniform.step_values(float(position), powers) == general.step_values(float(position), powers)
    with pytest.raises(ValueError, match="off the line"):
        uniform.step_values(-5.0, (0.0,) * 4)


def test_line_config_rejects_bad_patches() -> None:
    with pytest.raises(ConfigError, match="mu_dynamic"):
        validate_dict({"patches": [{"start": 1.0, "mu_static": 0.02, "mu_dynamic": 0.03}]}, LineConfig, "x")
    with pytest.raises(ConfigError, match="end"):
        validate_dict(
            {"patches": [{"start": 5.0, "end": 2.0, "mu_static": 0.02, "mu_dynamic": 0.01}]}, LineConfig, "x"
        )
    with pytest.raises(ConfigError, match="unknown key"):
        validate_dict({"recovery": {"energy": 1.0}}, LineConfig, "x")


def test_cylinder_fills_as_first_order_after_the_dead_time() -> None:
    """p(t) = p_d (1 - exp(-(t - T_d) / tau_fill)) for t >= T_d (exact discretisation: equal at
    the samples); torque = -torque_max (p - p_0) / (p_max - p_0)."""
    cfg = BrakeCylinderConfig()
    cyl = BrakeCylinder(cfg, DT)
    n_d = round(cfg.dead_time / DT)
    p = np.array([cyl.step_values(3.0, APPLY)[0] for _ in range(4000)])
    k = np.arange(4000)
    expected = np.where(k > n_d, 3.0 * (1.0 - np.exp(-np.maximum(k - n_d, 0) * DT / cfg.tau_fill)), 0.0)
    assert p == pytest.approx(expected, abs=1e-12)
    assert cyl.torque(3.0) == pytest.approx(
        -cfg.torque_max * (3.0 - cfg.pressure_offset) / (cfg.pressure_max - cfg.pressure_offset)
    )
    assert cyl.torque(0.1) == 0.0


def test_cylinder_holds_and_dumps() -> None:
    cfg = BrakeCylinderConfig(dead_time=0.0)
    cyl = BrakeCylinder(cfg, DT)
    for _ in range(5000):
        cyl.step_values(3.0, APPLY)
    p0 = cyl.pressure
    for _ in range(500):
        cyl.step_values(3.0, HOLD)
    assert cyl.pressure == p0
    for _ in range(200):  # one tau_dump
        cyl.step_values(3.0, DUMP)
    assert cyl.pressure == pytest.approx(p0 * math.exp(-0.2 / cfg.tau_dump), rel=1e-9)
    for _ in range(1000):  # refill towards the demand with tau_refill
        cyl.step_values(3.0, REFILL)
    p1 = p0 * math.exp(-1.0)
    assert cyl.pressure == pytest.approx(3.0 - (3.0 - p1) * math.exp(-1.0 / cfg.tau_refill), rel=1e-9)


def test_brake_demand_step_and_profile() -> None:
    step = BrakeDemand(BrakeConfig(enabled=True, delay=1.0, level=0.5))
    assert step.step_values(0.999) == 0.0 and step.step_values(1.0) == pytest.approx(0.5 * 3.8)
    prof = BrakeDemand(BrakeConfig(enabled=True, profile=[(1.0, 0.0), (3.0, 1.0)]))
    assert prof.step_values(0.5) == 0.0 and prof.step_values(2.0) == pytest.approx(0.5 * 3.8)
    assert prof.step_values(10.0) == pytest.approx(3.8)
    assert BrakeDemand(BrakeConfig()).step_values(5.0) == 0.0  # disabled
    with pytest.raises(ConfigError, match="increasing"):
        validate_dict({"profile": [[2.0, 0.5], [1.0, 1.0]]}, BrakeConfig, "x")


def test_wsp_reference_speed_falls_at_its_deceleration_when_all_wheels_slide() -> None:
    cfg = WspConfig()
    wsp = Wsp(cfg, wheel_radius=0.5, dt=DT)
    wsp.step_values(True, (100.0,) * 4)  # 50 m/s
    for _ in range(1000):  # every wheel far below: v_ref falls at a_ref
        _, v_ref, _, _ = wsp.step_values(True, (10.0,) * 4)
    assert v_ref == pytest.approx(50.0 - cfg.reference_deceleration * 1.0, rel=1e-9)
    wsp.step_values(True, (200.0, 10.0, 10.0, 10.0))  # the fastest wheel lifts it at once
    assert wsp.reference_speed == pytest.approx(100.0)


def test_wsp_criteria_hold_dump_refill_apply() -> None:
    """One wheel of four: slip above the hold threshold -> hold, above the dump threshold -> dump,
    re-accelerating -> hold, slip below release -> refill, refill_time later -> apply."""
    cfg = WspConfig()
    r = 0.5
    wsp = Wsp(cfg, wheel_radius=r, dt=DT, wheelset=1)
    v = 40.0
    w0 = v / r
    assert wsp.step_values(True, (w0,) * 4)[0] == APPLY
    state = wsp.step_values(True, (w0, w0 * (1 - 0.06), w0, w0))[0]  # 6 % slip, sudden: decel huge
    assert state == DUMP  # the deceleration criterion fires on the jump
    wsp = Wsp(cfg, wheel_radius=r, dt=DT, wheelset=1)
    states = []
    for k in range(3000):  # slide growing at 1 m/s^2 (a train could brake so) to 3 m/s = 7.5 %
        slip = 1.0 * k * DT / v
        states.append(wsp.step_values(True, (w0, w0 * (1 - slip), w0, w0))[0])
    assert states[0] == APPLY and HOLD in states and DUMP not in states
    for _ in range(50):  # slip beyond 10 %: dump
        state = wsp.step_values(True, (w0, w0 * 0.85, w0, w0))[0]
    assert state == DUMP
    state = wsp.step_values(True, (w0, w0 * 0.86, w0, w0))[0]  # re-accelerating
    assert state == HOLD
    for _ in range(100):  # recovered
        state = wsp.step_values(True, (w0, w0, w0, w0))[0]
    assert state == REFILL
    for _ in range(round(cfg.refill_time / DT) + 1):
        state = wsp.step_values(True, (w0,) * 4)[0]
    assert state == APPLY
    assert wsp.step_values(False, (w0, 0.0, w0, w0))[0] == APPLY  # no brake demand: no action
    # held, but the wheel still runs away faster than a train can decelerate: dump
    wsp = Wsp(cfg, wheel_radius=r, dt=DT, wheelset=1)
    states = [wsp.step_values(True, (w0, w0 * (1 - 3.0 * k * DT / v), w0, w0))[0] for k in range(1000)]
    first_hold = states.index(HOLD)
    assert DUMP in states[first_hold:] and states.index(DUMP) > first_hold


def test_reference_axle_probe_releases_its_wheel_and_measures_the_train_deceleration() -> None:
    """A synthetic synchronous slide: the train decelerates at 0.3 m/s^2 from 50 m/s, three
    wheels slide 4 % below it and the reference axle's 9 % (its slip against the fastest wheel
    is above the hold threshold: it slid); while its valve dumps, the probed wheel returns to
    the train speed in 0.1 s. The reference axle's device dumps once ``probe_interval`` has
    passed, ends the probe in refill when its wheel rolls free, and its train deceleration is
    then the closed form ``(v(t1) - v(t2)) / (t2 - t1)`` of two probe ends. While the wheel
    rolls free every device's reference is the train speed; the other devices never probe."""
    cfg, r, a_true = WspConfig(), 0.5, 0.3
    axle = cfg.reference_axle
    wsps = [Wsp(cfg, wheel_radius=r, dt=DT, wheelset=i) for i in range(4)]
    probe_ends, dumps_elsewhere, state_ref, own = [], 0, APPLY, 0.91 * 50.0
    for k in range(round(30.0 / DT)):
        v = 50.0 - a_true * k * DT
        own = min(v, own + DT * 0.09 * v / 0.1) if state_ref == DUMP else max(0.91 * v, own - DT * 3.0)
        speeds = [0.96 * v] * 4
        speeds[axle] = own
        states = [d.step_values(True, tuple(x / r for x in speeds))[0] for d in wsps]
        if state_ref == DUMP and states[axle] == REFILL:
            probe_ends.append((k * DT, own))
            assert all(d.reference_speed == pytest.approx(v, rel=1e-3) for d in wsps)
        dumps_elsewhere += sum(st == DUMP for i, st in enumerate(states) if i != axle)
        state_ref = states[axle]
    assert len(probe_ends) >= 2, probe_ends
    (t1, v1), (t2, v2) = probe_ends[-2], probe_ends[-1]
    assert t2 - t1 >= cfg.probe_interval
    assert wsps[axle]._a_train == pytest.approx((v1 - v2) / (t2 - t1), rel=1e-12)
    assert wsps[axle]._a_train == pytest.approx(a_true, rel=0.01)
    assert dumps_elsewhere == 0


def test_wsp_probe_settings_are_checked() -> None:
    with pytest.raises(ValueError, match="probe_time_min < probe_time_max"):
        WspConfig(probe_time_min=3.0, probe_time_max=1.0)
    with pytest.raises(ValueError, match="reference_axle"):  # wheelsets 0-3, 0 leads
        WspConfig(reference_axle=4)
    assert Wsp(WspConfig(reference_axle=None), wheel_radius=0.5, dt=DT, wheelset=3)._probes is False


def test_wsp_watchdog_switches_it_off_for_the_application() -> None:
    cfg = WspConfig(release_time_max=0.5)
    wsp = Wsp(cfg, wheel_radius=0.5, dt=DT, wheelset=0)
    states = [wsp.step_values(True, (60.0, 80.0, 80.0, 80.0))[0] for _ in range(1000)]
    assert DUMP in states[:10] and states[-1] == APPLY
    assert wsp.step_values(False, (80.0,) * 4)[0] == APPLY
    assert wsp.step_values(True, (60.0, 80.0, 80.0, 80.0))[0] == DUMP  # re-armed


def test_adhesion_envelope_is_the_peak_then_the_falling_branch() -> None:
    law = AdhesionLaw(AdhesionConfig(mu_static=0.05, mu_dynamic=0.04, delta_peak=0.01, delta_decay=0.1))
    d = np.linspace(-1.0, 1.0, 20001)
    env = np.array([law.envelope(x) for x in d])
    mu = np.array([abs(law.mu(x)) for x in d])
    assert np.all(env >= mu - 1e-15)
    assert np.all(env[np.abs(d) <= 0.01] == 0.05)
    assert law.envelope(-1.0) == pytest.approx(0.04 + 0.01 * math.exp(-0.99 / 0.1))
    law.set_levels(0.02, 0.016)
    assert law.levels == (0.02, 0.016) and law.envelope(0.0) == 0.02
    with pytest.raises(ValueError, match="mu_dynamic <= mu_static"):
        law.set_levels(0.02, 0.03)
