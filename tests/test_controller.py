"""Controller: the linear term reproduces the virtual wheelset acceleration on the rig; limits."""

from __future__ import annotations

import numpy as np
import pytest

from rollerrig.hil_blocks.controller import Controller, ControllerConfig, ControllerInput
from rollerrig.rig_model.base.rig import load_rig
from rollerrig.rig_model.base.vehicle import load_vehicle


@pytest.fixture(scope="module")
def setup():
    return load_vehicle("vehicles/manchester_wagon.toml"), load_rig("rigs/mdm_1to5.toml")


def test_linear_term_hand_computation(setup) -> None:
    vehicle, rig = setup
    ctl = Controller(ControllerConfig(), vehicle, rig, 1e-3)
    # hand numbers: phi_T = 3125, J = 112, J_w = 112/3125, J_R = 0.08, R = r -> J_B = 0.11584;
    # 0.64 * (1 - 3.2321) + 0.0010343 * 1840 = -1.42857 + 1.90309 = 0.47451
    J_B = 112 / 3125 + 0.08
    C, T = 2000.0, 4000.0
    expected = 1.0 * (C / 3125 * (1 - J_B / 112 * 3125) + J_B / 112 * T * 0.46)
    assert ctl.linear_term(C, T) == pytest.approx(expected, rel=1e-12)
    assert ctl.linear_term(C, T) == pytest.approx(0.4745, abs=1e-4)


def test_linear_term_matches_rig_and_virtual_accelerations(setup) -> None:
    """The defining property: with u_cont on the scaled rig (J_B dw/dt = C_s - (r/R) u), the rig
    wheel accelerates like the full-scale virtual wheelset (J dw/dt = C - T_sim r)."""
    vehicle, rig = setup
    phi_T, phi_L = rig.scaling.torque, rig.scaling.length
    ctl = Controller(ControllerConfig(), vehicle, rig, 1e-3)
    r_full = vehicle.wheelset.nominal_wheel_radius
    r_s, R_s = r_full / phi_L, rig.roller.radius
    J_B = vehicle.wheelset.Iyy / phi_T + rig.roller.spin_inertia * (r_s / R_s) ** 2
    rng = np.random.default_rng(1)
    for C, T in rng.uniform(-20000, 20000, size=(20, 2)):
        u = ctl.linear_term(C, T)
        rig_acc = (C / phi_T - (r_s / R_s) * u) / J_B
        virtual_acc = (C - T * r_full) / vehicle.wheelset.Iyy
        assert rig_acc == pytest.approx(virtual_acc, rel=1e-9, abs=1e-9)


def test_switching_term_and_boundary_layer(setup) -> None:
    vehicle, rig = setup
    ctl = Controller(ControllerConfig(sliding_gain_scaled=0.5, boundary_layer=0.1), vehicle, rig, 1e-3)
    u0 = ctl.step(ControllerInput(1000.0, 2000.0, 150.0, 150.0, -150.0)).roller_torque_scaled
    # virtual wheel faster than the rig wheel: the roller brakes less (u about +y decreases)
    assert ctl.step(
        ControllerInput(1000.0, 2000.0, 150.5, 150.0, -150.0)
    ).roller_torque_scaled == pytest.approx(u0 - 0.5)
    assert ctl.step(
        ControllerInput(1000.0, 2000.0, 150.05, 150.0, -150.0)
    ).roller_torque_scaled == pytest.approx(u0 - 0.25)
    assert ctl.step(
        ControllerInput(1000.0, 2000.0, 149.0, 150.0, -150.0)
    ).roller_torque_scaled == pytest.approx(u0 + 0.5)
    pure = Controller(ControllerConfig(sliding_gain_scaled=0.5, boundary_layer=0.0), vehicle, rig, 1e-3)
    assert pure.step(ControllerInput(1000.0, 2000.0, 150.001, 150.0, -150.0)).switching_term_scaled == -0.5


def test_torque_and_speed_limits(setup) -> None:
    vehicle, rig = setup
    ctl = Controller(ControllerConfig(), vehicle, rig, 1e-3)
    lim = 20000.0 / 5**5
    # J_B phi_T / J = 3.23 -> a big motor torque asks the roller to accelerate hard (u << 0)
    out = ctl.step(ControllerInput(20000.0, 0.0, 150.0, 150.0, -150.0))
    assert out.linear_term_scaled < -lim and out.roller_torque_scaled == pytest.approx(-lim)
    assert out.saturated
    out = ctl.step(ControllerInput(-20000.0, 0.0, 150.0, 150.0, -150.0))
    assert out.roller_torque_scaled == pytest.approx(lim)
    # at 200 rad/s: no accelerating torque (u < 0 would speed a forward roller up), braking allowed
    out = ctl.step(ControllerInput(5000.0, 0.0, 200.0, 200.0, -200.0))
    assert out.linear_term_scaled < 0 and out.roller_torque_scaled == 0.0
    out = ctl.step(ControllerInput(-5000.0, 0.0, 200.0, 200.0, -200.0))
    assert out.roller_torque_scaled == pytest.approx(out.linear_term_scaled) and out.roller_torque_scaled > 0
    out = ctl.step(ControllerInput(5000.0, 0.0, 199.0, 199.0, -199.0))
    assert out.roller_torque_scaled == pytest.approx(out.linear_term_scaled)
