"""Braking in the HIL loop (issue 19) against independent results, on the 2D backend.

* braking below the adhesion limit (no slide) stops where a rolling train of mass
  ``m + 4 J / r^2`` under the cylinder's torque stops (1-DOF integration of the same torque);
* locked wheels decelerate the train at ``mu_dynamic g`` and no faster (WSP off);
* at constant adhesion the ideal stopping distance is ``v0^2 / (2 mu g)`` and the WSP's lies
  between it and 1.25 times it (the documented tolerance of this WSP, docs/braking.md);
* every run: the 100 ms deceleration of the mass centre is at most ``1.02 g max mu`` plus the
  running resistance, ``stopping_distance >= stopping_distance_ideal``;
* the smoke scenarios meet their ``[acceptance]`` tables; recovery lifts the trailing
  wheelset's adhesion.

The 3D smoke runs meet their tables, and the 3D solver of the braking scenarios agrees with
the implicit reference. ``@pytest.mark.long``: WSP on against WSP off over mu 0.03-0.08 and
100-190 rad/s (full ``braking_low_adhesion``, about 10 min).
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from rollerrig.hil_blocks.brake import APPLY, BrakeCylinder
from rollerrig.hil_blocks.diagram import OMEGA_STICK
from rollerrig.hil_blocks.virtual_train import total_mass
from rollerrig.metrics import check_acceptance, compute_metrics
from rollerrig.scenario import load_scenario
from rollerrig.simulation import HilSimulation

NO_RESISTANCE = "hil.train.resistance.enabled=false"
BRAKING = ("braking_low_adhesion", "braking_extremely_low_adhesion", "braking_adhesion_change")
_RUNS: dict[tuple[str, tuple[str, ...]], tuple[dict, dict, HilSimulation]] = {}


def _run(name: str, *overrides: str, backend: str = "2d") -> tuple[dict, dict, HilSimulation]:
    key = (name, (f"backend={backend}", *overrides))
    if key not in _RUNS:
        scenario = load_scenario(name, list(key[1]))
        sim = HilSimulation(scenario)
        rec = sim.run(progress=False)
        assert sim.failure is None, sim.failure
        assert sim.stopped_at_standstill, f"{name} {overrides}: no standstill by t = {sim.t}"
        _RUNS[key] = (compute_metrics(rec, scenario, sim.realtime_factor), rec, sim)
    return _RUNS[key]


def _physical(metrics: dict) -> None:
    b = metrics["braking"]
    assert b["deceleration_bound_ratio"] <= 1.02, b
    assert b["stopping_distance"] >= b["stopping_distance_ideal"], b


def test_braking_below_adhesion_stops_like_a_rolling_train() -> None:
    """Brake level for 90 % of the static adhesion torque at mu 0.05: no wheel slides, the WSP
    stays in apply, and the stop matches ``(m + 4 J / r^2) v' = 4 C(t) / r`` with ``C(t)`` of a
    fresh cylinder fed the same demand (Euler at 1 ms) within 1 %."""
    scenario = load_scenario("braking_low_adhesion_smoke", ["backend=2d", NO_RESISTANCE])
    vehicle, hil = scenario.vehicle, scenario.config.hil
    r, j, mass = vehicle.wheelset.nominal_wheel_radius, vehicle.wheelset.Iyy, total_mass(vehicle)
    cyl_cfg = hil.brake.cylinder
    torque = 0.9 * hil.adhesion.mu_static * 0.25 * mass * hil.train.gravity * r
    level = (
        cyl_cfg.pressure_offset
        + torque / cyl_cfg.torque_max * (cyl_cfg.pressure_max - cyl_cfg.pressure_offset)
    ) / (cyl_cfg.pressure_max)
    m, rec, _ = _run("braking_low_adhesion_smoke", NO_RESISTANCE, f"hil.brake.level={level!r}")
    b = m["braking"]
    assert np.all(rec["wsp_state"] == APPLY) and b["wheel_lock_time"] == 0.0
    assert b["max_relative_sliding"] < hil.adhesion.delta_peak  # micro-slip only
    # the 1-DOF reference from the brake command on
    cyl, dt = BrakeCylinder(cyl_cfg, hil.dt), hil.dt
    v, x, m_eff = b["initial_speed"], 0.0, mass + 4.0 * j / r**2
    p_demand = level * cyl_cfg.pressure_max
    while v > hil.standstill_speed:
        _, c = cyl.step_values(p_demand, APPLY)
        v += dt * 4.0 * c / r / m_eff
        x += dt * v
    assert b["stopping_distance"] == pytest.approx(x, rel=0.01)
    _physical(m)


def test_locked_wheels_decelerate_at_mu_dynamic_g_and_no_faster() -> None:
    """WSP off, no running resistance: while every wheel is locked (and the train faster than
    0.5 m/s) the speed falls linearly at ``mu_d g`` (least squares over the phase, 1 %), the mass
    centre's deceleration never exceeds ``mu(delta = -1) g`` and the carbody's 100 ms mean stays
    within 2 % of it."""
    m, rec, sim = _run("braking_low_adhesion_smoke", NO_RESISTANCE, "hil.wsp.enabled=false")
    hil = sim.scenario.config.hil
    g, mu_d = hil.train.gravity, hil.adhesion.mu_dynamic
    mu_locked = mu_d + (hil.adhesion.mu_static - mu_d) * math.exp(
        -(1.0 - hil.adhesion.delta_peak) / hil.adhesion.delta_decay
    )
    locked = np.all(rec["omega_ws"] < OMEGA_STICK, axis=1) & (rec["train_velocity"] > 0.5)
    assert locked.sum() * hil.dt > 3.0
    t, v = rec["time"][locked], rec["train_velocity"][locked]
    slope = np.polyfit(t, v, 1)[0]
    assert -slope == pytest.approx(mu_d * g, rel=0.01)
    # (1e-4: a locked wheel turns at up to OMEGA_STICK, its sliding a hair below 1)
    assert np.max(-rec["mass_centre_acceleration"][locked]) <= mu_locked * g * (1.0 + 1e-4)
    settled = locked & (rec["time"] > rec["time"][np.argmax(locked)] + 1.0)  # the lock's transient over
    carbody = np.convolve(-rec["train_acceleration"], np.ones(100) / 100, mode="same")[settled]
    assert np.max(carbody) <= 1.02 * mu_locked * g
    assert m["braking"]["wheel_lock_time"] > 3.0
    _physical(m)


def test_constant_adhesion_ideal_is_the_closed_form_and_the_wsp_comes_within_25_percent() -> None:
    m, _, sim = _run("braking_low_adhesion_smoke", NO_RESISTANCE)
    hil = sim.scenario.config.hil
    b = m["braking"]
    closed = b["initial_speed"] ** 2 / (2.0 * hil.adhesion.mu_static * hil.train.gravity)
    assert b["stopping_distance_ideal"] == pytest.approx(closed, rel=1e-3)
    assert closed <= b["stopping_distance"] <= 1.25 * closed
    assert b["wheel_lock_time"] == 0.0 and b["wsp_activations"] >= 1
    _physical(m)


@pytest.mark.parametrize("name", [f"{n}_smoke" for n in BRAKING])
def test_braking_smoke_acceptance_2d(name: str) -> None:
    m, rec, sim = _run(name)
    rows = check_acceptance(m, sim.scenario.config.acceptance.model_dump())
    assert rows and all(r["ok"] for r in rows), rows
    assert rec["train_velocity"][-1] < sim.scenario.config.hil.standstill_speed
    _physical(m)


def test_recovery_lifts_the_trailing_wheelsets_adhesion() -> None:
    on, rec, _ = _run("braking_extremely_low_adhesion_smoke")
    off, _, _ = _run("braking_extremely_low_adhesion_smoke", "hil.line.recovery.enabled=false")
    assert on["braking"]["adhesion_recovery"] > 1.0
    assert off["braking"]["adhesion_recovery"] == pytest.approx(1.0)
    mu = rec["mu_available"]
    assert np.all(mu[:, 0] == mu[0, 0])  # the leading wheelset finds the pattern everywhere
    assert np.all(mu[:, 1:] >= mu[0, 0] - 1e-12)  # the others the pattern or better


def test_wsp_off_switch_and_its_effect_on_the_smoke() -> None:
    on, _, _ = _run("braking_low_adhesion_smoke")
    off, _, _ = _run("braking_low_adhesion_smoke", "hil.wsp.enabled=false")
    assert on["braking"]["wheel_lock_time"] == 0.0 < off["braking"]["wheel_lock_time"]
    assert off["braking"]["wsp_activations"] == 0
    _physical(off)


@pytest.mark.long
@pytest.mark.parametrize("mu", [0.03, 0.08])
@pytest.mark.parametrize("omega", [100.0, 190.0])
def test_wsp_against_no_wsp_over_adhesion_and_speed(mu: float, omega: float) -> None:
    """Issue 19: WSP on, no lock and distance_extension <= 0.25, below the same run with the WSP
    off, where the wheels lock (190 rad/s: the rig refuses 200, its roller speed limit)."""
    common = (
        f"hil.adhesion.mu_static={mu}",
        f"hil.adhesion.mu_dynamic={0.8 * mu}",
        f"hil.initial_omega={omega}",
    )
    on, _, _ = _run("braking_low_adhesion", *common)
    off, _, _ = _run("braking_low_adhesion", *common, "hil.wsp.enabled=false")
    b_on, b_off = on["braking"], off["braking"]
    assert b_on["wheel_lock_time"] == 0.0 and b_on["distance_extension"] <= 0.25, b_on
    assert b_off["wheel_lock_time"] > 0.0, b_off
    assert b_on["distance_extension"] < b_off["distance_extension"], (b_on, b_off)
    _physical(on)
    _physical(off)


def _reference_error(*overrides: str) -> float:
    """Largest relative error ``|v_ref - v| / v`` of the four WSPs' reference speeds over the
    first 40 s of braking at mu 0.03 from 190 rad/s (2D), where the four wheels slide together."""
    scenario = load_scenario(
        "braking_low_adhesion",
        [
            "backend=2d", "duration=40.0", "metrics.window=[0.0, 40.0]", "hil.adhesion.mu_static=0.03",
            "hil.adhesion.mu_dynamic=0.024", "hil.initial_omega=190.0", *overrides,
        ],
    )  # fmt: skip
    sim = HilSimulation(scenario)
    rec = sim.run(progress=False)
    assert sim.failure is None, sim.failure
    v = rec["train_velocity"]
    return float(np.max(np.abs(rec["wsp_reference_speed"] - v[:, None]) / v[:, None]))


def test_the_reference_axle_keeps_the_reference_on_the_train_in_a_synchronous_slide() -> None:
    """Without the reference axle's probe the four references follow the sliding wheels down
    (22 % below the train after 40 s); with it they stay within 8 % (measured 4.6 %, and 6.8 %
    over the whole stop above 5 m/s, docs/braking.md): between two probes, 8 s apart, a
    reference falls below the train only by 8 s times its excess deceleration."""
    with_probe = _reference_error()
    without = _reference_error("hil.wsp.reference_axle=none")
    assert with_probe <= 0.08 < 0.15 <= without, (with_probe, without)


def test_braking_3d_fast_path_matches_the_implicit_reference() -> None:
    """The braking scenarios' solver (RK44 at 0.5 ms, stable near rest with the contact's
    low-speed creep regularisation) against generalized-alpha at 0.2 ms on the same 3D run, the
    first 3 s of braking from 15 rad/s, every creepage on the regularised branch: the train
    speed agrees to 1e-4 relative (measured 4e-6) and the virtual wheel speeds to 1 % of their
    initial value (measured 0.3 %, the WSP switching a tick apart)."""
    common = ["backend=3d", "duration=3.0", "metrics.window=[0.0, 3.0]"]
    runs = []
    for solver in ([], ['solver.kind="implicit"', "solver.step=2e-4"]):
        sim = HilSimulation(load_scenario("braking_low_adhesion_smoke", [*common, *solver]))
        runs.append(sim.run(progress=False))
        assert sim.failure is None, sim.failure
    fast, reference = runs
    assert fast["train_velocity"][-1] == pytest.approx(reference["train_velocity"][-1], rel=1e-4)
    omega0 = float(reference["omega_ws"][0, 0])
    assert np.max(np.abs(fast["omega_ws"] - reference["omega_ws"])) <= 0.01 * omega0


@pytest.mark.parametrize("name", [f"{n}_smoke" for n in BRAKING])
def test_braking_smoke_acceptance_3d(name: str) -> None:
    m, _, sim = _run(name, backend="3d")
    rows = check_acceptance(m, sim.scenario.config.acceptance.model_dump())
    assert rows and all(r["ok"] for r in rows), rows
    _physical(m)


def test_wsp_campaign_is_adhesion_by_speed_by_wsp() -> None:
    from rollerrig.sweep import load_sweep

    full, smoke = load_sweep("wsp_adhesion_speed"), load_sweep("wsp_adhesion_speed_smoke")
    for sweep, n in ((full, 30), (smoke, 8)):
        assert [a.name for a in sweep.axes] == [
            "hil.adhesion.mu_static",
            "hil.initial_omega",
            "hil.wsp.enabled",
        ]
        assert len(sweep.runs) == n and all(r.scenario.config.backend == "2d" for r in sweep.runs)
        for r in sweep.runs:
            adhesion = r.scenario.config.hil.adhesion
            assert adhesion.mu_dynamic == pytest.approx(0.8 * adhesion.mu_static)


def test_a_traction_run_skips_the_braking_system_and_keeps_its_bits() -> None:
    """Brake off (the traction scenarios): the WSPs and cylinders do not run (issue 21: their
    cost per tick), and every recorded channel is bit for bit that of the same run with the
    braking system running on a zero demand (brake on, level 0), but ``wsp_reference_speed``,
    NaN when no WSP runs; the uniform line's fast path gives the same adhesion levels."""
    overrides = ["backend=2d", "duration=0.4", "metrics.window=[0.2, 0.4]"]
    records = []
    for brake in (["hil.brake.enabled=false"], ["hil.brake.enabled=true", "hil.brake.level=0.0"]):
        sim = HilSimulation(load_scenario("scenario2_imbalance_filter_smoke", overrides + brake))
        records.append(sim.run(progress=False))
        assert sim.failure is None, sim.failure
    skipped, idle = records
    assert np.isnan(skipped["wsp_reference_speed"]).all() and np.isfinite(idle["wsp_reference_speed"]).all()
    assert sorted(skipped) == sorted(idle)
    differ = [k for k in skipped if skipped[k].tobytes() != idle[k].tobytes()]
    assert differ == ["wsp_reference_speed"]
    assert np.all(skipped["wsp_state"] == APPLY) and np.all(skipped["brake_pressure"] == 0.0)


def test_the_braking_figure_reads_the_speeds_in_m_per_s_and_km_per_h(tmp_path: Path) -> None:
    """``braking.png``'s speed panel: its right-hand axis is the left one times 3.6 (km/h)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from rollerrig.braking_plots import braking_figure, plot_braking

    _, rec, sim = _run("braking_low_adhesion_smoke")
    fig = braking_figure(sim.scenario, rec)
    speeds = fig.axes[0]
    (kmh,) = speeds.child_axes
    fig.canvas.draw()
    assert kmh.get_ylabel() == "speed [km/h]"
    assert kmh.get_ylim() == pytest.approx(tuple(3.6 * v for v in speeds.get_ylim()), rel=1e-12)
    plt.close(fig)
    assert plot_braking(tmp_path / "braking.png", sim.scenario, rec).stat().st_size > 10_000
    # a run's plots include it when the brake is on, and not in a traction run
    assert (tmp_path / "run" / "braking.png") in _plot_run_files(tmp_path / "run", sim.scenario, rec)
    traction = load_scenario("scenario2_imbalance_filter_smoke", ["backend=2d"])
    assert not traction.config.hil.brake.enabled
    names = [p.name for p in _plot_run_files(tmp_path / "traction", traction, rec)]
    assert "braking.png" not in names and "torque.png" in names


def _plot_run_files(out: Path, scenario, record: dict) -> list[Path]:
    from rollerrig.plots import plot_run

    out.mkdir()
    return plot_run(out, scenario, record)
