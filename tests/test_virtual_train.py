"""Virtual train: steady acceleration, momentum, axle-load sum and pitch balance (hand computation)."""

from __future__ import annotations

import numpy as np
import pytest

from rollerrig.hil_blocks.virtual_train import DavisConfig, TrainInput, VirtualTrain, VirtualTrainConfig
from rollerrig.rig_model.base.vehicle import load_vehicle

G = 9.81
NO_RESISTANCE = DavisConfig(enabled=False)


@pytest.fixture(scope="module")
def vehicle():
    return load_vehicle("vehicles/manchester_wagon.toml")


def _run(train: VirtualTrain, forces: np.ndarray, seconds: float):
    out = None
    for _ in range(round(seconds / train.dt)):
        out = train.step(TrainInput(forces))
    return out


def test_equal_forces_steady_acceleration_and_axle_loads(vehicle) -> None:
    dt = 1e-3
    train = VirtualTrain(VirtualTrainConfig(resistance=NO_RESISTANCE), vehicle, dt)
    F = 4000.0
    out = _run(train, np.full(4, F), 5.0)
    m_c, m_b, m_w = vehicle.carbody.mass, vehicle.bogie.mass, vehicle.wheelset.mass
    M = m_c + 2 * m_b + 4 * m_w
    a = 4 * F / M
    assert out.acceleration == pytest.approx(a, rel=1e-6)
    assert np.allclose(np.array(out.wheelset_accelerations), a, rtol=1e-5)
    N = np.array(out.axle_loads)
    assert N.sum() == pytest.approx(M * G, rel=1e-9)
    # hand computation (steady acceleration, all bodies at a): carbody pitch on the bogie pivots,
    # then each bogie with its wheelsets; secondary force per bogie = m_c a / 2
    geo = vehicle.geometry
    h_c, h_b, h_w = vehicle.carbody.cg_height, vehicle.bogie.cg_height, vehicle.wheelset.cg_height
    h_s, L, half = geo.secondary_attachment_height, geo.bogie_centre_distance, geo.bogie_wheelbase / 2
    dZ = (h_c - h_s) * m_c * a / L  # Z_2 - Z_1 = 2 dZ
    dN = (h_s * m_c * a / 2 + h_b * m_b * a + 2 * h_w * m_w * a) / half  # N_r - N_f per bogie
    base = M * G / 4
    expected = np.array(
        [base - dZ / 2 - dN / 2, base - dZ / 2 + dN / 2, base + dZ / 2 - dN / 2, base + dZ / 2 + dN / 2]
    )
    assert np.allclose(N, expected, rtol=1e-6, atol=0.0)
    # global pitch: the load shift balances the inertia forces at the CG heights
    x_axles = np.array([L / 2 + half, L / 2 - half, -L / 2 + half, -L / 2 - half])
    pitch_inertia = a * (m_c * h_c + 2 * m_b * h_b + 4 * m_w * h_w)
    assert x_axles @ N == pytest.approx(-pitch_inertia, rel=1e-6)
    assert N[0] < N[1] and N[2] < N[3] and N[0] + N[1] < N[2] + N[3]  # traction unloads the front


def test_momentum_and_load_balance_during_transients(vehicle) -> None:
    """Unequal forces excite the stiff primary modes: momentum is still exact (ZOH discretisation),
    loads always sum to the weight and their moment equals the inertia moment of the carbody,
    bogies and wheelsets (checked on the whole vehicle)."""
    dt = 1e-3
    train = VirtualTrain(VirtualTrainConfig(initial_velocity=20.0, resistance=NO_RESISTANCE), vehicle, dt)
    forces = np.array([9000.0, -2000.0, 0.0, 3000.0])
    m = train.masses
    p0 = m @ train.state[7:]
    geo = vehicle.geometry
    L, half = geo.bogie_centre_distance, geo.bogie_wheelbase / 2
    x_axles = np.array([L / 2 + half, L / 2 - half, -L / 2 + half, -L / 2 - half])
    heights = np.array(
        [vehicle.carbody.cg_height] + [vehicle.bogie.cg_height] * 2 + [vehicle.wheelset.cg_height] * 4
    )
    for k in range(1, 301):
        out = train.step(TrainInput(forces))
        assert sum(out.axle_loads) == pytest.approx(train.total_mass * G, rel=1e-9)
        assert m @ train.state[7:] == pytest.approx(p0 + forces.sum() * k * dt, rel=1e-10)
    # pitch balance at one instant from independently computed accelerations (springs by hand)
    z = train.state
    q, v = z[:7], z[7:]
    kp, cp = 2 * vehicle.primary_suspension.kx, 2 * vehicle.primary_suspension.cx
    ks, cs = 2 * vehicle.secondary_suspension.kx, 2 * vehicle.secondary_suspension.cx
    S = [ks * (q[b] - q[0]) + cs * (v[b] - v[0]) for b in (1, 2)]
    P = [kp * (q[3 + i] - q[1 + i // 2]) + cp * (v[3 + i] - v[1 + i // 2]) for i in range(4)]
    acc = np.empty(7)
    acc[0] = (S[0] + S[1]) / m[0]
    acc[1] = (-S[0] + P[0] + P[1]) / m[1]
    acc[2] = (-S[1] + P[2] + P[3]) / m[2]
    acc[3:] = (forces - np.array(P)) / m[3:]
    out = train.step(TrainInput(forces))
    assert out.acceleration == pytest.approx(acc[0], rel=1e-9)
    assert out.wheelset_accelerations == pytest.approx(acc[3:], rel=1e-9)
    assert x_axles @ np.array(out.axle_loads) == pytest.approx(-(m * heights) @ acc, rel=1e-9)


def test_stiff_primary_mode_stays_bounded(vehicle) -> None:
    """Exact discretisation: an impulse on one wheelset rings down (no growth at dt = 1 ms)."""
    train = VirtualTrain(VirtualTrainConfig(initial_velocity=0.0, resistance=NO_RESISTANCE), vehicle, 1e-3)
    train.step(TrainInput(np.array([1e6, 0.0, 0.0, 0.0])))
    amp = []
    for _ in range(2000):
        out = train.step(TrainInput(np.zeros(4)))
        amp.append(abs(out.wheelset_accelerations[0] - out.acceleration))
    assert max(amp[-200:]) < 0.2 * max(amp[:200])


def test_bad_input_shape(vehicle) -> None:
    train = VirtualTrain(VirtualTrainConfig(resistance=NO_RESISTANCE), vehicle, 1e-3)
    with pytest.raises(ValueError, match="4 tangential forces"):
        train.step(TrainInput(np.zeros(3)))


def test_davis_coast_down_matches_the_closed_form(vehicle) -> None:
    """Coasting against ``A + C v^2`` only: ``v(t) = sqrt(A/C) tan(atan(v0 sqrt(C/A)) - t sqrt(A C)/M)``
    (separable ODE ``M v' = -(A + C v^2)``), after 20 s from 60 m/s."""
    a, c, v0, t_end = 800.0, 0.8, 60.0, 20.0
    cfg = VirtualTrainConfig(initial_velocity=v0, resistance=DavisConfig(a=a, b=0.0, c=c))
    train = VirtualTrain(cfg, vehicle, 1e-3)
    out = _run(train, np.zeros(4), t_end)
    m = train.total_mass
    expected = np.sqrt(a / c) * np.tan(np.arctan(v0 * np.sqrt(c / a)) - t_end * np.sqrt(a * c) / m)
    velocity = train.state[train._n]  # carbody speed after the last step
    assert velocity == pytest.approx(expected, rel=2e-4)
    assert out.external_force == pytest.approx(-(a + c * out.velocity**2), rel=1e-9)


def test_gradient_decelerates_at_g_sin_theta(vehicle) -> None:
    """Uphill 2 % without resistance: every body decelerates at ``g sin(atan 0.02)``, the
    suspensions stay unloaded (the carbody acceleration is exactly that from the first tick)."""
    train = VirtualTrain(VirtualTrainConfig(initial_velocity=30.0, resistance=NO_RESISTANCE), vehicle, 1e-3)
    expected = -G * 0.02 / np.sqrt(1.0 + 0.02**2)
    for _ in range(2000):
        out = train.step(TrainInput(np.zeros(4), grade=0.02))
        assert out.acceleration == pytest.approx(expected, rel=1e-9)
    assert sum(out.axle_loads) == pytest.approx(train.total_mass * G, rel=1e-9)


def test_resistance_vanishes_at_standstill(vehicle) -> None:
    """At rest the Davis force is 0: the train does not roll backwards."""
    train = VirtualTrain(VirtualTrainConfig(initial_velocity=0.0), vehicle, 1e-3)
    out = _run(train, np.zeros(4), 1.0)
    assert out.velocity == 0.0 and out.external_force == 0.0
