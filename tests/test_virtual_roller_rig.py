"""Virtual roller rig: momentum balance with the roller free, T_mis, saturation, stiff stability."""

from __future__ import annotations

import numpy as np
import pytest

from hil_blocks.virtual_roller_rig import VirtualRollerRig, VirtualRollerRigConfig, VirtualRollerRigSet
from rig_model.config import load_rig, load_vehicle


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
    w0 = sim.measurements().omega_wheel
    p0 = J_w * w0 - (r / R) * J_R * sim.measurements().omega_roller
    for k in range(1, 1001):
        out = sim.step(C, 0.0)
        if k % 100 == 0:
            m = sim.measurements()
            # generalized momentum J_w w - (r/R) J_R w_R grows exactly by C t
            assert J_w * m.omega_wheel - (r / R) * J_R * m.omega_roller == pytest.approx(
                p0 + C * k * dt, rel=1e-12
            )
        if k == 500:
            half = sim.measurements()
    m = sim.measurements()
    # steady creep: wheel and roller accelerate together at C / J_total
    assert (m.omega_wheel - half.omega_wheel) / 0.5 == pytest.approx(C / J_total, rel=1e-5)
    assert -(m.omega_roller - half.omega_roller) * R / r / 0.5 == pytest.approx(C / J_total, rel=1e-5)
    assert m.omega_wheel == pytest.approx(w0 + C * 1.0 / J_total, rel=1e-5)
    assert m.tangential_force_scaled == pytest.approx(J_R * r * (C / J_total) / R**2, rel=1e-5)
    assert out.omega_roller < 0.0


def test_saturation_gives_macro_sliding(setup) -> None:
    vehicle, rig = setup
    cfg = VirtualRollerRigConfig(friction=0.1)
    sim = VirtualRollerRig(cfg, vehicle, rig, 1e-3)
    mu_n = 0.1 * sim.normal_load
    r = sim.wheel_radius
    C = 3.0 * mu_n * r
    for _ in range(500):
        sim.step(C, 0.0)
    m = sim.measurements()
    assert m.tangential_force_scaled == pytest.approx(mu_n, rel=1e-12)  # fully saturated
    w1 = m.omega_wheel
    sim.step(C, 0.0)
    assert (sim.measurements().omega_wheel - w1) / 1e-3 == pytest.approx((C - mu_n * r) / sim.wheel_inertia)


def test_stiff_creep_no_oscillation(setup) -> None:
    """Creep time constant below dt: backward Euler settles monotonically, no sign flips."""
    vehicle, rig = setup
    sim = VirtualRollerRig(VirtualRollerRigConfig(creep_coefficient_scaled=1e6), vehicle, rig, 1e-3)
    forces = [sim.step(1.0, 0.5).tangential_force_scaled for _ in range(200)]
    forces.append(sim.measurements().tangential_force_scaled)
    diffs = np.diff(forces[1:])
    assert np.all(diffs >= -1e-9) or np.all(diffs <= 1e-9)
    # quasi-static: J_B w' = C - (r/R) u and T = (J_R (r/R) w' + u) / R
    J_B = sim.combined_inertia
    r, R, J_R = sim.wheel_radius, sim.roller_radius, sim.roller_inertia
    w_dot = (1.0 - (r / R) * 0.5) / J_B
    assert forces[-1] == pytest.approx((J_R * (r / R) * w_dot + 0.5) / R, rel=1e-5)


def test_rig_set_interface(setup) -> None:
    vehicle, rig = setup
    rigs = [VirtualRollerRig(VirtualRollerRigConfig(), vehicle, rig, 1e-3) for _ in range(4)]
    single = VirtualRollerRig(VirtualRollerRigConfig(), vehicle, rig, 1e-3)
    bank = VirtualRollerRigSet(rigs)
    torques_u = np.array([0.1, 0.2, -0.3, 0.0])
    torques_c = np.array([1.0, 0.0, 2.0, -1.0])
    for _ in range(50):
        bank.apply(torques_u, torques_c)
        bank.advance(1e-3)
        single.advance(2.0, -0.3)
    w_rm, t_mis = map(np.asarray, bank.measurements())
    assert w_rm.shape == t_mis.shape == (4,)
    assert w_rm[2] == single.measurements().omega_roller
    assert t_mis[2] == single.measurements().tangential_force_scaled
    with pytest.raises(ValueError, match="differs"):
        bank.advance(2e-3)
