"""The HIL simulation (rollerrig/simulation.py): the coupling of the diagram with the rigs.

Checks, on short 3D runs (the 3D model is slow: tens of ms simulated): the blocks tick once per
HIL sample at ``t_k = k dt`` with the rig state of that time (Exudyn's preStep gets the END time
of the step), for the implicit, explicit and variable-step solvers; the torques the loop computes
are the ones the model holds until the next tick; the sensors the loop sees are the model's;
the rear bogie runs on 2D virtual rigs; contacts carry the static wheel loads. The live setters
are checked on the fast 2D backend against closed forms.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from rollerrig.scenario import load_scenario
from rollerrig.simulation import HilSimulation

DT = 1e-3
IMPLICIT = ['solver.kind="implicit"', "solver.step=1e-4"]  # the scenarios ship RK44 at 5e-4


class Probe:
    """on_tick callback: what the model holds right after each tick."""

    def __init__(self) -> None:
        self.rows = []

    def __call__(self, sim: HilSimulation) -> None:
        m = sim.model
        solver = m.mbs.sys["dynamicSolver"]
        self.rows.append(
            {
                "t_end": m.mbs.systemData.GetTime(),
                "h": solver.it.currentStepSize,
                "roller_speed": m.truth().roller_speed.copy(),
                "roller_torque": m.truth().roller_torque.copy(),
                "motor_torque": m.truth().motor_torque.copy(),
            }
        )


def _run(name: str, duration: float, overrides: list[str]) -> tuple[HilSimulation, Probe, dict]:
    probe = Probe()
    sim = HilSimulation(load_scenario(name, overrides), on_tick=probe)
    sim.advance(duration)
    return sim, probe, sim.record()


@pytest.fixture(scope="module")
def implicit():
    """The wiring, checked exactly: the scenario's measurement noise off."""
    return _run("scenario2_imbalance_nofilter", 0.03, [*IMPLICIT, "disturbances.noise.enabled=false"])


def test_ticks_once_per_sample_with_the_state_of_that_time(implicit) -> None:
    sim, probe, rec = implicit
    n = 30
    np.testing.assert_allclose(rec["time"], DT * np.arange(n), atol=1e-12)
    assert len(probe.rows) == n
    # preStep: GetTime() is the end of the step, the state is at its start (ENGINE_NOTES)
    state_time = np.array([r["t_end"] - r["h"] for r in probe.rows])
    np.testing.assert_allclose(state_time, rec["time"], atol=1e-9)
    assert sim.t == pytest.approx(0.03)


def test_loop_sees_the_rig_sensors_and_drives_its_motors(implicit) -> None:
    sim, probe, rec = implicit
    w_rm = np.array([r["roller_speed"] for r in probe.rows])
    kappa = np.array(sim.diagram.radius_ratios[:2])  # the rig's R_c / r_c (about 0.998)
    np.testing.assert_allclose(rec["omega_hat"][:, :2], -kappa * w_rm, rtol=1e-12)
    np.testing.assert_allclose(
        np.array([r["roller_torque"] for r in probe.rows]), rec["roller_torque_scaled"][:, :2]
    )
    phi_t = sim.scenario.rig.scaling.torque
    np.testing.assert_allclose(
        np.array([r["motor_torque"] for r in probe.rows]), rec["torque_real_full"][:, :2] / phi_t
    )


class RollerProbe:
    """on_tick callback: the true roller speeds of all four rigs right after each tick."""

    def __init__(self) -> None:
        self.rows = []

    def __call__(self, sim: HilSimulation) -> None:
        if sim.model is not None:
            front = list(sim.model.truth().roller_speed)
            rear = [r.roller_speed for r in sim.rig.secondary.rigs]
        else:
            front, rear = [], [r.roller_speed for r in sim.rig.rigs]
        self.rows.append(front + rear)


@pytest.mark.parametrize("backend", ["3d", "2d"])
def test_measurement_noise_reaches_the_estimator_once(backend: str) -> None:
    """One noise owner (the rig's sensors): the HIL's speed estimate differs from the true
    roller speed by exactly the configured rms, on the MDM rig and on the virtual rigs (two
    injectors would give sqrt(2) times more)."""
    probe = RollerProbe()
    scenario = load_scenario(
        "scenario2_imbalance_nofilter", [f"backend={backend}", "disturbances.noise.w_rm_rms=0.01"]
    )
    sim = HilSimulation(scenario, on_tick=probe)
    sim.advance(0.6)
    kappa = np.array(sim.diagram.radius_ratios)
    noise = sim.record()["omega_hat"] / kappa + np.array(probe.rows)  # w_hat = -kappa w_rm (+ noise)
    rms = np.sqrt(np.mean(noise**2, axis=0))
    np.testing.assert_allclose(rms, 0.01, rtol=0.2)


def test_zero_order_hold_between_ticks(monkeypatch) -> None:
    calls = []
    sim = HilSimulation(load_scenario("scenario2_imbalance_nofilter", IMPLICIT))
    original = sim.model.apply
    monkeypatch.setattr(sim.model, "apply", lambda u, c: (calls.append(sim.t), original(u, c)))
    sim.advance(0.01)
    # 100 solver steps of 1e-4 s, one torque update per 1 ms tick, at t = 0, 1, ..., 9 ms
    np.testing.assert_allclose(calls, DT * np.arange(10), atol=1.5e-4)


def test_rear_bogie_runs_on_virtual_rigs(implicit) -> None:
    sim, _, rec = implicit
    assert np.all(np.isfinite(rec["gy_scaled"][:, :2]))
    assert np.all(np.isnan(rec["gy_scaled"][:, 2:]))
    # the last tick's rear wheel speeds are the virtual rigs' before their last advance
    assert len(sim.rig.secondary.rigs) == 2
    w_rear = rec["wheel_speed_rig"][-1, 2:]
    assert np.all(np.abs(w_rear - 150.0) < 1.0)


@pytest.mark.parametrize(("kind", "extra"), [("explicit", []), ("variable", ["solver.step=2e-4"])])
def test_other_solvers_tick_at_the_hil_rate(kind: str, extra: list[str]) -> None:
    sim, probe, rec = _run("scenario1_hunting", 0.012, [f'solver.kind="{kind}"', *extra])
    assert sim.failure is None
    n = len(rec["time"])
    assert n == 12
    np.testing.assert_allclose(rec["time"], DT * np.arange(n), atol=1e-12)
    state_time = np.array([r["t_end"] - r["h"] for r in probe.rows])
    h_max = sim.scenario.config.solver.step
    # fixed steps: exactly at t_k; variable steps: at the first step start at or after t_k
    assert np.all(state_time >= rec["time"] - 1e-9)
    assert np.all(state_time <= rec["time"] + h_max + 1e-9)
    # scenario 1 starts with the bogie offset Gy(t0) = 0.6 mm on both rig wheelsets
    np.testing.assert_allclose(rec["gy_scaled"][0, :2], 0.0006, rtol=1e-6)


def test_contacts_carry_the_static_wheel_loads(implicit) -> None:
    sim, _, _ = implicit
    contacts = sim.contacts()
    assert {c["pair"] for c in contacts} == {"front_left", "front_right", "rear_left", "rear_right"}
    vertical = sum(float(c["force"][2]) for c in contacts)
    # the weight (plus the rig's weight offset, default factor 1 / phi_L) of half carbody, bogie
    # and both wheelsets from the config masses and the scenario's drawn mass factors
    # (rollerrig.rig_model.exudyn_rig.disturbances: 1 + std clip(n, -3, 3), n from default_rng(seed), bodies
    # first)
    cfg, veh = sim.scenario.config, sim.scenario.vehicle
    phi = sim.scenario.rig.scale.phi_L
    unc = cfg.disturbances.uncertainty
    factor = 1.0 + unc.mass_std * np.clip(np.random.default_rng(unc.seed).standard_normal(4), -3.0, 3.0)
    masses_full = np.array([0.5 * veh.carbody.mass, veh.bogie.mass, veh.wheelset.mass, veh.wheelset.mass])
    weight = float(masses_full @ factor) / phi**3 * cfg.model.gravity / phi
    # after 30 ms the wheelsets' imbalance forces (in phase, (1.2 + 0.8)e-5 kg m x 150^2 rad^2/s^2
    # = 0.45 N each) move the total by up to 0.9 N = 0.26 % of the 349 N: 1 % holds that
    assert vertical == pytest.approx(weight, rel=0.01)
    for c in contacts:  # points lie on the roller tops, under the wheels
        assert abs(c["point"][2]) < 2e-3
    poses = sim.body_poses()
    assert {"bogie", "wheelset_front", "roller_front"} <= set(poses)
    assert poses["wheelset_front"][1].shape == (3, 3)


# ---------------------------------------------------------------------- live setters (2D)


def _sim_2d(*overrides: str) -> HilSimulation:
    return HilSimulation(load_scenario("scenario1_hunting", ["backend=2d", *overrides]))


def test_set_torque_demand_scales_and_caps_the_ramp() -> None:
    sim = _sim_2d()
    sim.set_torque_demand(scale=0.5, cap=1500.0)
    sim.advance(1.2)
    rec = sim.record()
    t = rec["time"]
    ramp = np.clip(5000.0 * (t - 0.5), 0.0, 20000.0)  # the paper's ramp
    np.testing.assert_allclose(rec["torque_demand_full"], np.minimum(0.5 * ramp, 1500.0), atol=1e-9)
    assert sim.latest()["torque_demand_full"] == pytest.approx(rec["torque_demand_full"][-1])
    assert sim.latest()["omega_ws"] == pytest.approx(rec["omega_ws"][-1].tolist())


def test_set_filter_enabled_switches_the_estimate() -> None:
    sim = _sim_2d()
    sim.advance(0.3)
    sim.set_filter_enabled(False)
    sim.advance(0.6)
    rec = sim.record()
    late = rec["time"] >= 0.3
    np.testing.assert_array_equal(rec["torque_filtered_full"][late], rec["torque_estimated_full"][late])


def test_set_mu_moves_the_adhesion_limit() -> None:
    """The anti-skid settles the torque at the adhesion limit, about mu N r: lowering mu from
    0.05 to 0.03 lowers the mean torque by about that ratio."""
    means = []
    for mu in (None, 0.03):
        sim = _sim_2d()
        if mu is not None:
            sim.set_mu(mu)
        sim.advance(4.0)
        rec = sim.record()
        w = rec["time"] >= 2.0
        means.append(rec["torque_real_full"][w, 0].mean())
    assert means[1] / means[0] == pytest.approx(0.03 / 0.05, rel=0.15)
    with pytest.raises(ValueError):
        _sim_2d().set_mu(1.5)


def test_2d_backend_has_no_bodies() -> None:
    sim = _sim_2d()
    sim.advance(0.01)
    assert sim.body_poses() == {} and sim.contacts() == []
    assert math.isfinite(sim.realtime_factor)
