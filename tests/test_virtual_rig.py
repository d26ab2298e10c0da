"""Virtual roller rig (2D, paper 3.1.5): momentum balance with the roller free, T_mis, saturation,
stiff stability, the rig ports of the set, the encoder angle and the stand-in imbalance."""

from __future__ import annotations

import cmath

import numpy as np
import pytest

from rollerrig.rig_model.base.rig import load_rig
from rollerrig.rig_model.base.vehicle import load_vehicle
from rollerrig.rig_model.config import SensorNoiseConfig
from rollerrig.rig_model.virtual_rig import VirtualRigSet, VirtualRollerRig, VirtualRollerRigConfig


@pytest.fixture(scope="module")
def setup():
    return load_vehicle("vehicles/manchester_wagon.toml"), load_rig("rigs/mdm_1to5.toml")


def test_free_roller_total_inertia(setup) -> None:
    """No losses, roller torque 0: J_total dw/dt = C (closed form), T_mis = J_R r w' / R^2."""
    vehicle, rig = setup
    dt = 1e-3
    # stiff creep (1e7 N): slip ~2e-5 m/s, its drift with the rolling speed negligible (~1e-6)
    sim = VirtualRollerRig(VirtualRollerRigConfig(creep_coefficient_scaled=1e7), vehicle, rig, dt)
    r, R = 0.46 / 5, rig.roller.radius
    J_w, J_R = 112 / 5**5, rig.roller.spin_inertia
    J_total = J_w + J_R * (r / R) ** 2
    C = 2.0  # N m scaled (6.25 kN m full scale)
    w0 = sim.wheel_speed
    p0 = J_w * w0 - (r / R) * J_R * sim.roller_speed
    for k in range(1, 1001):
        sim.advance(C, 0.0)
        if k % 100 == 0:
            # generalized momentum J_w w - (r/R) J_R w_R grows exactly by C t
            assert J_w * sim.wheel_speed - (r / R) * J_R * sim.roller_speed == pytest.approx(
                p0 + C * k * dt, rel=1e-12
            )
        if k == 500:
            half = (sim.wheel_speed, sim.roller_speed)
    # steady creep: wheel and roller accelerate together at C / J_total
    assert (sim.wheel_speed - half[0]) / 0.5 == pytest.approx(C / J_total, rel=1e-5)
    assert -(sim.roller_speed - half[1]) * R / r / 0.5 == pytest.approx(C / J_total, rel=1e-5)
    assert sim.wheel_speed == pytest.approx(w0 + C * 1.0 / J_total, rel=1e-5)
    assert sim.support_force == pytest.approx(J_R * r * (C / J_total) / R**2, rel=1e-5)
    assert sim.roller_speed < 0.0


def test_saturation_gives_macro_sliding(setup) -> None:
    vehicle, rig = setup
    cfg = VirtualRollerRigConfig(friction=0.1)
    sim = VirtualRollerRig(cfg, vehicle, rig, 1e-3)
    mu_n = 0.1 * sim.normal_load
    r = sim.wheel_radius
    C = 3.0 * mu_n * r
    for _ in range(500):
        sim.advance(C, 0.0)
    assert sim.support_force == pytest.approx(mu_n, rel=1e-12)  # fully saturated
    w1 = sim.wheel_speed
    sim.advance(C, 0.0)
    assert (sim.wheel_speed - w1) / 1e-3 == pytest.approx((C - mu_n * r) / sim.wheel_inertia)


def test_stiff_creep_no_oscillation(setup) -> None:
    """Creep time constant below dt: backward Euler settles monotonically, no sign flips."""
    vehicle, rig = setup
    sim = VirtualRollerRig(VirtualRollerRigConfig(creep_coefficient_scaled=1e6), vehicle, rig, 1e-3)
    forces = []
    for _ in range(200):
        forces.append(sim.support_force)
        sim.advance(1.0, 0.5)
    forces.append(sim.support_force)
    diffs = np.diff(forces[1:])
    assert np.all(diffs >= -1e-9) or np.all(diffs <= 1e-9)
    # quasi-static: J_B w' = C - (r/R) u and T = (J_R (r/R) w' + u) / R
    J_B = sim.combined_inertia
    r, R, J_R = sim.wheel_radius, sim.roller_radius, sim.roller_inertia
    w_dot = (1.0 - (r / R) * 0.5) / J_B
    assert forces[-1] == pytest.approx((J_R * (r / R) * w_dot + 0.5) / R, rel=1e-5)


def test_rig_set_ports(setup) -> None:
    """measure / apply / advance of a set of rigs: each rig as a single one driven alone; the
    step hook sees every sample time once; whole samples only, up to t_end."""
    vehicle, rig = setup
    bank = VirtualRigSet(VirtualRollerRigConfig(), vehicle, rig, 1e-3, count=4)
    single = VirtualRollerRig(VirtualRollerRigConfig(), vehicle, rig, 1e-3)
    seen = []
    bank.apply([0.1, 0.2, -0.3, 0.0], [1.0, 0.0, 2.0, -1.0])
    bank.advance(0.05, seen.append)
    for _ in range(50):
        single.advance(2.0, -0.3)
    m = bank.measure()
    assert len(m.roller_speed) == len(m.support_force) == len(m.roller_angle) == 4
    assert m.roller_speed[2] == single.roller_speed and m.support_force[2] == single.support_force
    assert seen == pytest.approx([k * 1e-3 for k in range(50)], abs=1e-15)
    assert bank.time == pytest.approx(0.05)
    bank.advance(0.0505)  # half a sample: nothing
    assert bank.time == pytest.approx(0.05)
    with pytest.raises(ValueError, match="expected 4 roller and motor torques"):
        bank.apply([0.0], [0.0])


def test_encoder_angle_integrates_the_roller_speed(setup) -> None:
    vehicle, rig = setup
    sim = VirtualRollerRig(VirtualRollerRigConfig(), vehicle, rig, 1e-3)
    speeds = []
    for _ in range(300):
        speeds.append(sim.roller_speed)
        sim.advance(1.0, 0.0)
    assert sim.roller_angle == pytest.approx(1e-3 * sum(speeds), rel=1e-12)
    assert sim.roller_angle < -0.3 * 150.0 * 0.99


@pytest.mark.parametrize("roller_radius", [0.092, 0.184])
def test_stand_in_imbalance_is_the_rotating_force(setup, roller_radius) -> None:
    """T_mis carries ``w^2 Im(P_w e^{i theta_w}) + w_R^2 Im(P_R e^{-i theta_R})``, each share
    at its own rotor's angle (module docstring); the angles summed here from the speeds."""
    vehicle, rig = setup
    rig = rig.model_copy(update={"roller": rig.roller.model_copy(update={"radius": roller_radius})})
    p_wheel, p_roller = 2e-5 * cmath.exp(0.7j), 1.5e-5 * cmath.exp(-2.1j)
    sim = VirtualRollerRig(VirtualRollerRigConfig(), vehicle, rig, 1e-3, imbalance=(p_wheel, p_roller))
    clean = VirtualRollerRig(VirtualRollerRigConfig(), vehicle, rig, 1e-3)
    wheel_angle = roller_angle = 0.0
    for _ in range(137):
        wheel_angle += 1e-3 * sim.wheel_speed
        roller_angle += 1e-3 * sim.roller_speed
        sim.advance(0.5, 0.0)
        clean.advance(0.5, 0.0)
    assert sim.roller_speed == pytest.approx(-sim.wheel_speed * 0.092 / roller_radius, rel=1e-3)
    w, w_r = sim.wheel_speed, sim.roller_speed
    expected = (
        w**2 * (p_wheel * cmath.exp(1j * wheel_angle)).imag
        + w_r**2 * (p_roller * cmath.exp(-1j * roller_angle)).imag
    )
    assert sim.imbalance_force == pytest.approx(expected, rel=1e-9)
    assert sim.support_force - clean.support_force == pytest.approx(expected, rel=1e-9)


def test_noise_is_the_rigs(setup) -> None:
    """The measurement noise is drawn once per sample time (two reads at one time agree)."""
    vehicle, rig = setup
    noise = SensorNoiseConfig(enabled=True, w_rm_rms=0.01, t_mis_rms=1.0)
    bank = VirtualRigSet(VirtualRollerRigConfig(), vehicle, rig, 1e-3, count=2, noise=noise)
    quiet = VirtualRigSet(VirtualRollerRigConfig(), vehicle, rig, 1e-3, count=2)
    a, b = bank.measure(), bank.measure()
    assert a == b and a.roller_speed != quiet.measure().roller_speed
    bank.advance(1e-3)
    assert bank.measure().roller_speed != a.roller_speed
