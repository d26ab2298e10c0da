"""Rigs whose roller is not the wheel's size (issue 23, item 2): everywhere a roller speed or angle
stands for the wheel's, the HIL uses the rig's roller-to-wheel rolling-radius ratio ``kappa``.

References: pure rolling ``w_wheel = -kappa w_roller`` (the 2D rig's ``kappa = R / r`` from its
radii; the 3D rig's from its contact points, checked here against the geometry of the contact
points themselves), the two imbalance lines of a synthetic signal whose phasors are known, and
Scenario 2's own acceptance table (3D, nominal parameters, canceller) at ratios 1, 2 and 3.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from rollerrig.hil_blocks.diagram import HilConfig, HilDiagram
from rollerrig.hil_blocks.multistate_filter import FilterInput
from rollerrig.hil_blocks.synchronous_canceller import SynchronousCanceller, SynchronousCancellerConfig
from rollerrig.metrics import check_acceptance, compute_metrics
from rollerrig.rig_model.base.config import ConfigError
from rollerrig.rig_model.base.rig import load_rig
from rollerrig.rig_model.base.vehicle import load_vehicle
from rollerrig.rig_model.virtual_rig import VirtualRigSet, VirtualRollerRigConfig
from rollerrig.scenario import Scenario, load_scenario
from rollerrig.simulation import HilSimulation

WHEEL_RADIUS_SCALED = 0.46 / 5.0  # m: the Manchester wagon's 0.46 m at 1:5
NOMINAL = [f"disturbances.uncertainty.{k}_std=0" for k in ("mass", "stiffness", "damping")]


def with_roller_radius(scenario: Scenario, radius: float) -> Scenario:
    roller = scenario.rig.roller.model_copy(update={"radius": radius})
    return dataclasses.replace(scenario, rig=scenario.rig.model_copy(update={"roller": roller}))


@pytest.mark.parametrize("kappa", [1.0, 2.0, 3.0])
def test_2d_rig_wheel_speed_estimate_is_the_wheels(kappa) -> None:
    """On 2D rigs (no creep model error at rest) ``w_hat`` is the true wheel speed from the first
    tick on, and stays within the creep (< 0.1 %) of it under traction."""
    vehicle, rig = load_vehicle("vehicles/manchester_wagon.toml"), load_rig("rigs/mdm_1to5.toml")
    rig = rig.model_copy(
        update={"roller": rig.roller.model_copy(update={"radius": kappa * WHEEL_RADIUS_SCALED})}
    )
    cfg = HilConfig(filter={"kind": "synchronous"})
    rigs = VirtualRigSet(VirtualRollerRigConfig(), vehicle, rig, cfg.dt, count=4)
    assert rigs.radius_ratios == pytest.approx([kappa] * 4, rel=1e-12)
    diagram = HilDiagram(cfg, vehicle, rig, rigs)
    for k in range(1500):
        row = diagram.tick(k * cfg.dt)
        if k == 0:
            first = row
        rigs.advance((k + 1) * cfg.dt)
    w_hat_index = 2 + 7  # omega_hat of wheelset 1 (PER_WHEELSET order)
    assert first[w_hat_index] == pytest.approx(150.0, rel=1e-12)
    assert row[w_hat_index] == pytest.approx(rigs.rigs[0].wheel_speed, rel=1e-3)
    assert rigs.rigs[0].roller_speed == pytest.approx(-rigs.rigs[0].wheel_speed / kappa, rel=1e-3)


def test_3d_rig_radius_ratio_is_its_contact_geometry_and_starts_without_speed_error() -> None:
    """The Exudyn rig's ratio is ``R_c / r_c`` of its centred contacts (the contact points' own
    heights above the roller axis and below the wheel axis), and a run starts with the estimate at
    the initial wheel speed (was -0.31 rad/s off with ``w_hat = -w_rm``)."""
    from rollerrig.rig_model.exudyn_rig.equilibrium import wheelset_contact
    from rollerrig.rig_model.exudyn_rig.model import RigModel

    s = load_scenario("scenario2_imbalance_synchronous_smoke", ["disturbances.noise.enabled=false"])
    model = RigModel(s.rig_model_config())
    eq, p = model.equilibrium, model.parameters
    res = wheelset_contact(model.contact, p, 150.0, 0, eq.approach[0], eq.roller_speed[0])
    axle_height = p.wheel_radius - eq.approach[0] - p.roller_axes[0][2]
    points = [c.point for pair in res.pairs[:2] for c in pair.contacts]
    roller_radii = np.array([pt[2] for pt in points])  # above the roller axis
    wheel_radii = axle_height - roller_radii
    assert model.radius_ratios[0] == pytest.approx(1.0 / np.mean(wheel_radii / roller_radii), rel=1e-12)
    assert abs(model.radius_ratios[0] - 1.0) < 0.01  # the rig file's radius is the wheel's
    sim = HilSimulation(s)
    sim.advance(0.002)
    rec = sim.record()
    assert np.max(np.abs(rec["speed_error"][0, :2])) < 1e-6
    assert rec["omega_hat"][0, 0] == pytest.approx(rec["wheel_speed_rig"][0, 0], abs=1e-6)


@pytest.mark.parametrize("kappa", [1.0, 2.0, 3.0])
def test_scenario2_canceller_meets_its_acceptance_table_on_larger_rollers(kappa) -> None:
    """Scenario 2 with the canceller (smoke variant, 2 s, window [1.5, 2] s: the full 8 s run is
    too slow for the suite), nominal parameters, roller radius ``kappa`` times the scaled wheel
    radius 0.092 m: every row of the scenario's acceptance table holds."""
    s = load_scenario("scenario2_imbalance_synchronous_smoke", NOMINAL)
    s = with_roller_radius(s, kappa * WHEEL_RADIUS_SCALED)
    sim = HilSimulation(s)
    rec = sim.run(progress=False)
    assert sim.failure is None, sim.failure
    assert sim.diagram.radius_ratios[2:] == pytest.approx([kappa] * 2, rel=1e-12)
    assert sim.diagram.radius_ratios[0] == pytest.approx(kappa, rel=0.01)
    metrics = compute_metrics(rec, s, sim.realtime_factor)
    rows = check_acceptance(metrics, s.config.acceptance.model_dump())
    assert rows and all(r["ok"] for r in rows), rows
    truth = rec["wheel_speed_rig"][:, 0]
    assert np.max(np.abs(rec["omega_hat"][:, 0] - truth)) < 0.05 * max(kappa, 1.0)


def two_lines(kappa: float, n: int, a_wheel: float, a_roller: float):
    """Roller angle at constant wheel speed 150 rad/s and a disturbance of two lines: the
    wheelset's at ``kappa theta`` (its angle, encoder sign) and the roller's at ``theta``."""
    omega = 150.0
    theta = -np.arange(n) * 1e-3 * omega / kappa
    wheel = a_wheel * np.sin(kappa * theta + 0.3)
    roller = a_roller / kappa**2 * np.sin(theta - 1.1)
    return omega, theta, wheel + roller


@pytest.mark.parametrize("kappa", [1.5, 2.0, 3.0])
def test_canceller_removes_both_lines_of_a_rig_with_a_larger_roller(kappa) -> None:
    omega, theta, disturbance = two_lines(kappa, 6000, 300.0, 200.0)
    c = SynchronousCanceller(SynchronousCancellerConfig(), 1e-3, radius_ratios=[kappa])
    err = [
        c.step(FilterInput(2000.0 + d, omega, th, 2000.0)).torque_filtered - 2000.0
        for th, d in zip(theta, disturbance, strict=True)
    ]
    steady = np.abs(err[-1000:])
    assert np.max(steady) < 0.01 * 300.0
    one_rotor = SynchronousCanceller(SynchronousCancellerConfig(), 1e-3)  # the w_hat = -w_rm filter
    err1 = [
        one_rotor.step(FilterInput(2000.0 + d, omega, th, 2000.0)).torque_filtered - 2000.0
        for th, d in zip(theta, disturbance, strict=True)
    ]
    assert np.max(np.abs(err1[-1000:])) > 0.3 * 200.0 / kappa**2  # misses the wheelset's line


def test_two_rotors_that_coincide_are_the_one_rotor_canceller() -> None:
    """Normalised by the sum of the rotors' powers, two coinciding rotors track with the one
    rotor's loop gain: ``kappa = 1 + 1e-7`` gives the equal-radii output."""
    omega, theta, disturbance = two_lines(1.0, 3000, 300.0, 200.0)
    one = SynchronousCanceller(SynchronousCancellerConfig(), 1e-3)
    two = SynchronousCanceller(SynchronousCancellerConfig(), 1e-3, radius_ratios=[1.0 + 1e-7])
    assert len(two._rotors[0]) == 2
    a = [
        one.step(FilterInput(d, omega, th, 0.0)).disturbance for th, d in zip(theta, disturbance, strict=True)
    ]
    b = [
        two.step(FilterInput(d, omega, th, 0.0)).disturbance for th, d in zip(theta, disturbance, strict=True)
    ]
    # the wheelset rotor's angle drifts by 1e-7 theta (<= 4.5e-5 rad here): <= 300 N m * 4.5e-5
    np.testing.assert_allclose(b, a, atol=0.015)


def test_two_rotor_transfer_is_the_simulated_one() -> None:
    """``uncommanded_transfer`` with two rotors against a simulated uncommanded sinusoid between
    the lines (steady-state gain of the last second)."""
    kappa, omega, f = 2.0, 150.0, 18.0
    c = SynchronousCanceller(SynchronousCancellerConfig(), 1e-3, radius_ratios=[kappa])
    k = np.arange(6000)
    theta = -k * 1e-3 * omega / kappa
    x = np.sin(2 * math.pi * f * k * 1e-3)
    y = np.array(
        [c.step(FilterInput(v, omega, th, 0.0)).torque_filtered for v, th in zip(x, theta, strict=True)]
    )
    tail = slice(5000, 6000)
    ref = np.exp(2j * math.pi * f * k[tail] * 1e-3)
    simulated = 2j * np.mean(y[tail] * np.conj(ref))  # y = Im(H e^{i phi}): H = 2i mean(y e^{-i phi})
    exact = complex(c.uncommanded_transfer(f, omega))
    assert abs(simulated - exact) < 0.02 * abs(exact)
    assert abs(complex(c.uncommanded_transfer(omega / (2 * math.pi), omega))) < 1e-9  # wheelset line
    assert abs(complex(c.uncommanded_transfer(omega / kappa / (2 * math.pi), omega))) < 1e-9  # roller line


def test_rigs_the_blocks_cannot_serve_are_rejected_with_a_message() -> None:
    base = load_scenario("scenario2_imbalance_filter_smoke", ["backend=2d"])
    with pytest.raises(ConfigError, match=r"elliptic_bank.*radius ratio is 2"):
        HilSimulation(with_roller_radius(base, 2.0 * WHEEL_RADIUS_SCALED))
    small = with_roller_radius(load_scenario("scenario2_imbalance_synchronous_smoke", ["backend=2d"]), 0.06)
    with pytest.raises(ConfigError, match=r"roller_speed = 200.*\[roller\] radius"):
        HilSimulation(small)
