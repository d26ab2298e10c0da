"""The paper's scenarios (section 4, Table 1, Figs 11-17) and their acceptance relations.

Default suite: the 2 s smoke variants on the 2D backend (all wheelsets on virtual roller rigs,
the rig imbalance as its synthetic stand-in), asserting the relations of issue 5 that a 0.5 s
window allows: Scenario 1's error band <= 2 % of the mean torque and speed error <= 0.05 rad/s
with the anti-skid active; Scenario 2 without filter: band 8-20 % of the mean torque, a
near-sinusoid at the wheel rotation frequency whose amplitude is the closed form
``phi_T U r w^2``; with the filter: band <= 3 % and >= 3 times smaller than without. Plus a
very short 3D run through the whole runner (Gy plot, metrics), and the smoke variants on the 3D
backend against every criterion of their ``[acceptance]`` tables (the shortened form of the long
runs, about a minute), and the fast solver path against the implicit reference.

``@pytest.mark.long``: the full 8 s scenarios on the 3D backend, every ``[acceptance]`` criterion,
and the canceller's relations to runs without imbalance and without canceller (issue 10;
``.venv/bin/python -m pytest -m long -n 2``, about 40 s; ``benchmarks/filters.py scenarios``
repeats them at other speeds).
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest
from scenario_runs import run_scenario

from rollerrig.metrics import check_acceptance, compute_metrics, run_criteria
from rollerrig.results import write_results
from rollerrig.rig_model.virtual_rig import synthetic_imbalance
from rollerrig.simulation import HilSimulation

FULL = (
    "scenario1_hunting",
    "scenario2_imbalance_nofilter",
    "scenario2_imbalance_filter",
    "scenario2_imbalance_synchronous",
    "scenario2_imbalance_robust",
    "scenario2_regulation_filter",
    "scenario2_regulation_synchronous",
)
SMOKE = tuple(f"{name}_smoke" for name in FULL)
#: Scenario 2 with out-of-round wheels (docs/disturbances.md): measured on the 2D backend only
OUT_OF_ROUND = ("scenario2_polygon_synchronous", "scenario2_wheel_flat_synchronous")


def _run(name: str, overrides: list[str]) -> tuple[dict, dict, HilSimulation]:
    scenario, sim, rec = run_scenario(name, overrides)
    return compute_metrics(rec, scenario, sim.realtime_factor), rec, sim


@pytest.fixture(scope="module")
def smoke_2d():
    return {name: _run(name, ["backend=2d"]) for name in SMOKE}


def test_smoke_acceptance_tables_2d(smoke_2d) -> None:
    for name, (metrics, _, sim) in smoke_2d.items():
        acceptance, _ = run_criteria(sim.scenario.config.acceptance.model_dump(), metrics)
        rows = check_acceptance(metrics, acceptance)
        assert rows and all(r["ok"] for r in rows), (name, rows)


def test_scenario1_relations(smoke_2d) -> None:
    m, rec, _ = smoke_2d["scenario1_hunting_smoke"]
    assert m["torque_error_band_full"] <= 0.02 * m["torque_mean_full"]
    assert max(m["speed_error_steady"].values()) <= 0.05
    # the anti-skid modulates: the applied torque falls below the demand while sliding
    assert m["antiskid_activations"] >= 1
    assert np.any(rec["torque_real_full"][:, 0] < rec["torque_demand_full"] - 500.0)


def test_scenario2_imbalance_error_has_the_paper_size(smoke_2d) -> None:
    m, rec, sim = smoke_2d["scenario2_imbalance_nofilter_smoke"]
    rel = m["torque_error_band_full"] / m["torque_mean_full"]
    assert 0.08 <= rel <= 0.20
    assert m["error_harmonic_share"] >= 0.95  # a near-sinusoid at the wheel rotation angle
    # closed form of the amplitude: phi_T U r w^2 with the stand-in U of the rig imbalance
    s = sim.scenario
    u = abs(sum(synthetic_imbalance(s.config.disturbances, 0)))  # equal radii: one rotation
    r_scaled = s.vehicle.wheelset.nominal_wheel_radius / s.rig.scaling.length
    t = rec["time"]
    w = (t >= m["window"][0]) & (t <= m["window"][1])
    omega = rec["omega_hat"][w, 0]
    amplitude = s.rig.scaling.torque * u * r_scaled * np.mean(omega**2)
    err = rec["torque_estimated_full"][w, 0] - rec["torque_real_full"][w, 0]
    assert np.sqrt(2.0) * np.std(err) == pytest.approx(amplitude, rel=0.1)
    assert m["wheel_rotation_frequency_hz"] == pytest.approx(np.mean(omega) / (2 * math.pi))
    s1 = smoke_2d["scenario1_hunting_smoke"][0]
    assert max(m["speed_error_steady"].values()) <= 0.05
    assert max(m["speed_error_steady"].values()) < 20 * max(s1["speed_error_steady"].values())


def test_scenario2_filter_removes_the_imbalance(smoke_2d) -> None:
    off = smoke_2d["scenario2_imbalance_nofilter_smoke"][0]
    on = smoke_2d["scenario2_imbalance_filter_smoke"][0]
    assert on["torque_error_band_full"] <= 0.03 * on["torque_mean_full"]
    assert off["torque_error_band_full"] >= 3.0 * on["torque_error_band_full"]
    assert max(on["speed_error_steady"].values()) <= 0.05


def test_short_3d_run_through_the_runner(tmp_path: Path) -> None:
    scenario, sim, rec = run_scenario(
        "scenario1_hunting_smoke",
        ["duration=0.03", "metrics.window=[0.0, 0.03]", "metrics.gy_final_span=0.01"],
    )
    metrics = write_results(tmp_path, scenario, rec, sim.realtime_factor)
    assert (tmp_path / "lateral_displacement.png").stat().st_size > 0
    saved = json.loads((tmp_path / "metrics.json").read_text())
    assert saved["gy_final_over_initial"] == pytest.approx(metrics["gy_final_over_initial"])
    gy = rec["gy_scaled"][:, :2]
    last = rec["time"] >= rec["time"][-1] - 0.01
    assert saved["gy_final_over_initial"] == pytest.approx(np.abs(gy[last]).max() / 0.0006)
    assert saved["realtime_factor"] > 0.0 and saved["backend"] == "3d"


def _run_3d(name: str, out: Path) -> tuple[dict, list[dict]]:
    """A scenario as shipped on the 3D backend: its metrics (files in ``out``) and the rows of
    its ``[acceptance]`` table."""
    scenario, sim, rec = run_scenario(name)
    metrics = write_results(out, scenario, rec, sim.realtime_factor)
    return metrics, check_acceptance(metrics, scenario.config.acceptance.model_dump())


@pytest.fixture(scope="module")
def smoke_3d(tmp_path_factory) -> dict[str, tuple[dict, list[dict]]]:
    """The three smoke variants on the 3D backend as shipped (2 s each, window [1.5, 2.0] s)."""
    return {name: _run_3d(name, tmp_path_factory.mktemp(name)) for name in SMOKE}


@pytest.mark.parametrize("name", SMOKE)
def test_smoke_3d_meets_the_acceptance_tables(smoke_3d, name: str) -> None:
    """The shortened form of the long full runs: every [acceptance] criterion on the 3D rig."""
    metrics, rows = smoke_3d[name]
    assert rows and all(r["ok"] for r in rows), rows
    if name == "scenario1_hunting_smoke":
        assert metrics["gy_final_over_initial"] is not None and metrics["gy_final_over_initial"] <= 0.2


def test_smoke_3d_filter_against_no_filter(smoke_3d) -> None:
    off = smoke_3d["scenario2_imbalance_nofilter_smoke"][0]
    on = smoke_3d["scenario2_imbalance_filter_smoke"][0]
    assert off["torque_error_band_full"] >= 3.0 * on["torque_error_band_full"]
    # the same imbalance in both runs: the filter run's own unfiltered band is the no-filter band
    assert on["torque_error_band_unfiltered_full"] == pytest.approx(off["torque_error_band_full"], rel=0.3)


@pytest.mark.long
@pytest.mark.parametrize("name", FULL)
def test_full_scenario_3d_meets_its_acceptance(name: str, tmp_path: Path) -> None:
    _, rows = _run_3d(name, tmp_path)
    assert rows and all(r["ok"] for r in rows), rows


@pytest.mark.parametrize("name", ["scenario1_hunting_smoke", "scenario2_imbalance_nofilter_smoke"])
def test_fast_path_matches_the_implicit_reference(name: str) -> None:
    """The shipped fast path (RK44 at 0.5 ms, one fused evaluation per stage, the tick's
    evaluation reused by the first stage) against generalized-alpha at 0.1 ms with the same
    scenario: the figures of merit agree within the 3 % of docs/scenarios.md (measured 1.5 % on
    the bands and 2 % on the speed errors), the mean torque and the hunting decay closely."""
    fast, _, _ = _run(name, [])
    reference, _, _ = _run(name, ['solver.kind="implicit"', "solver.step=1e-4"])
    assert fast["torque_error_band_full"] == pytest.approx(reference["torque_error_band_full"], rel=0.03)
    assert fast["torque_error_band_aligned_full"] == pytest.approx(
        reference["torque_error_band_aligned_full"], rel=0.03
    )
    assert fast["torque_mean_full"] == pytest.approx(reference["torque_mean_full"], rel=1e-3)
    for side in ("front", "rear"):
        assert fast["speed_error_steady"][side] == pytest.approx(
            reference["speed_error_steady"][side], rel=0.03
        )
    if reference["gy_final_over_initial"] is not None:
        assert fast["gy_final_over_initial"] == pytest.approx(reference["gy_final_over_initial"], rel=0.01)


@pytest.mark.long
def test_full_canceller_relations(tmp_path: Path) -> None:
    """Scenario 2 with the canceller: band at most 1.25 times that of the same run without any
    imbalance; Scenario 1 (no imbalance) with the canceller on: at most 1.1 times off."""
    no_imbalance = ["disturbances.wheelset_imbalance=[{},{}]", "disturbances.roller_imbalance=[{},{}]"]
    sync = ['hil.filter.kind="synchronous"', "hil.filter.enabled=true"]
    band = {
        label: _run(name, overrides)[0]["torque_error_band_full"]
        for label, name, overrides in (
            ("canceller", "scenario2_imbalance_synchronous", []),
            ("no imbalance", "scenario2_imbalance_nofilter", no_imbalance),
            ("s1 off", "scenario1_hunting", []),
            ("s1 canceller", "scenario1_hunting", sync),
        )
    }
    assert band["canceller"] <= 1.25 * band["no imbalance"], band
    assert band["s1 canceller"] <= 1.1 * band["s1 off"], band


@pytest.mark.parametrize("name", OUT_OF_ROUND)
def test_out_of_round_smoke_acceptance_2d(name: str) -> None:
    metrics, _, sim = _run(f"{name}_smoke", ["backend=2d"])
    acceptance, _ = run_criteria(sim.scenario.config.acceptance.model_dump(), metrics)
    rows = check_acceptance(metrics, acceptance)
    assert rows and all(r["ok"] for r in rows), rows


def test_the_polygon_needs_the_cancellers_third_harmonic_2d() -> None:
    """The 3rd-order polygon's error is at 3 x the rotation: the canceller at one harmonic (as
    the bank, whose band is the rotation's) leaves it and the anti-skid answers it."""
    four = _run("scenario2_polygon_synchronous_smoke", ["backend=2d"])[0]
    one = _run("scenario2_polygon_synchronous_smoke", ["backend=2d", "hil.filter.harmonics=1"])[0]
    assert one["torque_error_band_full"] >= 3.0 * four["torque_error_band_full"]
    assert one["antiskid_activations"] > 10 * four["antiskid_activations"]
