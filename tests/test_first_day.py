"""What a new user's first day showed (issue 24): no result lost or misreported, criteria that
fit the run, documented commands that work from any folder.

Each test fails without its fix: an existing results folder or campaign folder is not written
over without ``--overwrite``; keys that would be ignored (the initial speeds of the blocks' own
sections) are refused and config.toml names only what took effect; the description says which
overrides made the run; ``mu_dynamic`` follows ``mu_static`` by the dashboard's rule; references
and shipped paths resolve outside the checkout; ``check`` fits the table to the run (2D backend,
real-time pacing, filter off); the dry run tells failed runs from complete ones; a failed run's
numbers are not printed as results.
"""

from __future__ import annotations

import json
import os
import shutil
import tomllib
from pathlib import Path

import numpy as np
import pytest

from rollerrig.campaign_report import format_plan, format_summary
from rollerrig.campaign_store import RUN_FILE, RUNS_DIR, check_campaign_folder, run_states
from rollerrig.cli import main
from rollerrig.hil_blocks.adhesion import AdhesionConfig
from rollerrig.hil_blocks.rail_adhesion import RailAdhesion
from rollerrig.metrics import (
    METRIC_UNITS,
    PACED_OVERRUN_SHARE_MAX,
    acceptance_verdict,
    check_acceptance,
    run_criteria,
)
from rollerrig.results import flatten
from rollerrig.rig_model.base.config import DATA_DIR, ConfigError
from rollerrig.scenario import DERIVED_KEYS, load_scenario
from rollerrig.sweep import load_sweep

SHORT = ["backend=2d", "duration=0.6", "metrics.window=[0.3, 0.6]"]


def _sets(items: list[str]) -> list[str]:
    return [a for s in items for a in ("--set", s)]


def _run(out: Path, *extra: str, scenario: str = "scenario1_hunting_smoke") -> int:
    return main(["run", scenario, "--out", str(out), "--quiet", "--no-plots", *_sets(SHORT), *extra])


@pytest.fixture(scope="module")
def baseline(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("first_day") / "baseline"
    assert _run(out) == 0
    return out


# ------------------------------------------------------------------------- no data lost
def test_a_second_run_does_not_overwrite_a_results_folder(baseline: Path, capsys) -> None:
    before = (baseline / "metrics.json").read_bytes()
    assert _run(baseline, "--set", "hil.adhesion.mu_static=0.04") == 2
    err = capsys.readouterr().err
    assert str(baseline) in err and "--overwrite" in err and "--out" in err
    assert (baseline / "metrics.json").read_bytes() == before


def test_overwrite_replaces_the_run_and_leaves_nothing_of_the_old_one(tmp_path: Path) -> None:
    out = tmp_path / "r"
    assert main(["run", "scenario1_hunting_smoke", "--out", str(out), "--quiet", *_sets(SHORT)]) == 0
    assert (out / "torque.png").is_file()
    assert _run(out, "--overwrite", "--set", "hil.adhesion.mu_static=0.04") == 0  # --no-plots now
    assert not list(out.glob("*.png"))  # no plot of the other run left beside the new metrics
    assert tomllib.loads((out / "config.toml").read_text())["hil"]["adhesion"]["mu_static"] == 0.04


def test_rerunning_a_config_toml_in_place_is_refused(baseline: Path, capsys) -> None:
    assert main(["run", str(baseline / "config.toml"), "--out", str(baseline), "--quiet"]) == 2
    assert "already holds a run" in capsys.readouterr().err


def test_a_campaign_folder_of_another_sweep_is_refused_the_same_sweep_resumes(tmp_path: Path) -> None:
    sweep = load_sweep("imbalance_levels_smoke")
    out = tmp_path / "c"
    check_campaign_folder(out, sweep)  # missing: fine
    out.mkdir()
    (out / "sweep.toml").write_text('name = "adhesion_speed_smoke"\n')
    with pytest.raises(ConfigError, match="adhesion_speed_smoke.*--overwrite"):
        check_campaign_folder(out, sweep)
    check_campaign_folder(out, sweep, overwrite=True)
    (out / "sweep.toml").write_text('name = "imbalance_levels_smoke"\n')
    check_campaign_folder(out, sweep)  # the same campaign: resumed
    single = tmp_path / "single"
    single.mkdir()
    (single / "metrics.json").write_text("{}")
    with pytest.raises(ConfigError, match="other than a campaign"):
        check_campaign_folder(single, sweep)


# ------------------------------------------------------------------ what ran is what is written
@pytest.mark.parametrize("key", DERIVED_KEYS)
def test_keys_that_would_be_ignored_are_refused(key: str) -> None:
    with pytest.raises(ConfigError, match=rf"\[{key}\].*set hil.initial_omega instead"):
        load_scenario("scenario1_hunting_smoke", [f"{key}=30.0"])


def test_config_toml_names_only_what_took_effect(tmp_path: Path) -> None:
    out = tmp_path / "w80"
    assert _run(out, "--set", "hil.initial_omega=80") == 0
    cfg = tomllib.loads((out / "config.toml").read_text())
    assert cfg["hil"]["initial_omega"] == 80.0
    assert "initial_velocity" not in cfg["hil"]["train"]
    assert "initial_omega" not in cfg["hil"]["wheelset"] and "initial_omega" not in cfg["virtual_rig"]
    # and the train did start at w r (the wheel radius read from the vehicle file itself)
    radius = tomllib.loads((DATA_DIR / "vehicles/manchester_wagon.toml").read_text())["wheelset"]
    header, first = (out / "timeseries.csv").read_text().splitlines()[:2]
    columns = dict(zip((h.split(" [")[0] for h in header.split(",")), first.split(","), strict=True))
    assert float(columns["train_velocity"]) == pytest.approx(80.0 * radius["nominal_wheel_radius"], rel=1e-3)


def test_a_written_config_with_the_values_that_took_effect_still_loads() -> None:
    """config.toml files written before the derived keys were left out hold them at the value
    they took: accepted (a value that differs is refused, above)."""
    s = load_scenario("scenario1_hunting_smoke", ["hil.initial_omega=80", "hil.wheelset.initial_omega=80.0"])
    assert s.config.hil.initial_omega == 80.0


def test_the_description_says_which_overrides_made_the_run(tmp_path: Path) -> None:
    s = load_scenario("scenario1_hunting_smoke", ["hil.adhesion.mu_static=0.03", "output.mat=true"])
    assert s.config.description.endswith("[--set hil.adhesion.mu_static=0.03]")
    assert load_scenario("scenario1_hunting_smoke").config.description.endswith("no imbalance")


def test_mu_dynamic_follows_mu_static_by_the_dashboards_rule() -> None:
    base = load_scenario("scenario1_hunting_smoke").config.hil.adhesion
    s = load_scenario("scenario1_hunting_smoke", ["hil.adhesion.mu_static=0.03"])
    ratio = base.mu_dynamic / base.mu_static
    assert s.config.hil.adhesion.mu_dynamic == pytest.approx(0.03 * ratio, rel=1e-12)
    # the live mu of the virtual rail (dashboard) gives the same levels
    scenario = load_scenario("scenario1_hunting_smoke")
    rail = RailAdhesion(scenario.config.hil.line, base, scenario.vehicle, 1e-3)
    rail.set_mu(0.03)
    adhesion = s.config.hil.adhesion
    assert rail.pattern(0.0) == (adhesion.mu_static, adhesion.mu_dynamic)
    # both set: both taken, and a contradiction is still refused
    both = load_scenario(
        "scenario1_hunting_smoke", ["hil.adhesion.mu_static=0.03", "hil.adhesion.mu_dynamic=0.01"]
    )
    assert both.config.hil.adhesion.mu_dynamic == 0.01
    with pytest.raises(ConfigError, match="must not exceed"):
        load_scenario(
            "scenario1_hunting_smoke", ["hil.adhesion.mu_static=0.03", "hil.adhesion.mu_dynamic=0.04"]
        )
    assert AdhesionConfig().with_mu_static(0.1).mu_dynamic == pytest.approx(0.08)


# ------------------------------------------------------------------ documented commands, anywhere
def test_a_scenario_copied_alone_falls_back_to_the_shipped_files(tmp_path: Path, capsys) -> None:
    assert main(["init", str(tmp_path / "work")]) == 0
    lone = tmp_path / "lone"
    lone.mkdir()
    shutil.copy(tmp_path / "work/scenarios/scenario1_hunting_smoke.toml", lone)
    assert main(["validate", str(lone / "scenario1_hunting_smoke.toml")]) == 0
    assert "valid scenario" in capsys.readouterr().out


def test_shipped_paths_and_names_resolve_outside_the_checkout(tmp_path: Path, capsys) -> None:
    cwd = os.getcwd()
    os.chdir(tmp_path)
    try:
        assert main(["validate", "data/scenarios/scenario1_hunting.toml"]) == 0
        assert "valid scenario 'scenario1_hunting'" in capsys.readouterr().out
        assert main(["validate", "scenario1_hunting_smok"]) == 2
        assert "did you mean scenario1_hunting_smoke" in capsys.readouterr().err
        assert main(["sweep", "data/sweeps/imbalance_levels_smoke.toml", "--dry-run"]) == 0
        capsys.readouterr()
        assert main(["validate", "data/sweeps/imbalance_levels_smoke.toml"]) == 0
        out = capsys.readouterr().out
        assert "a sweep file, valid" in out and "--dry-run" in out
    finally:
        os.chdir(cwd)


# ------------------------------------------------------------------ criteria that fit the run
def test_check_of_a_2d_scenario1_run_leaves_out_what_2d_cannot_compute(tmp_path: Path, capsys) -> None:
    out = tmp_path / "s1_2d"
    assert _run(out) == 0  # scenario1 has gy_final_over_initial_max in its table
    capsys.readouterr()
    main(["check", str(out)])
    text = capsys.readouterr().out
    assert "gy_final_over_initial_max left out: the 2d backend" in text
    assert "gy_final_over_initial " not in text.split("left out")[-1]


def test_a_paced_run_is_held_to_real_time() -> None:
    metrics = {"backend": "2d", "pacing": {"ticks": 2000, "overruns": 560, "overrun_share": 0.28}}
    table, notes = run_criteria({"pacing_overrun_share_max": None}, metrics)
    assert table["pacing_overrun_share_max"] == PACED_OVERRUN_SHARE_MAX and notes
    rows = check_acceptance(metrics, table)
    assert [r["ok"] for r in rows] == [False]
    unpaced, _ = run_criteria({"pacing_overrun_share_max": 0.01}, {"backend": "2d"})
    assert unpaced["pacing_overrun_share_max"] is None


def test_a_run_with_the_filter_off_is_not_judged_on_the_filters_gain() -> None:
    on = load_scenario("scenario2_imbalance_filter_smoke", ["backend=2d"]).config
    off = load_scenario("scenario2_imbalance_filter_smoke", ["backend=2d", "hil.filter.enabled=false"]).config
    metrics = {
        "backend": "2d",
        "torque_error_band_full": 100.0,
        "torque_error_band_unfiltered_full": 100.0,
        "torque_mean_full": 1e4,
        "torque_error_band_relative": 0.01,
        "speed_error_steady": {"front": 0.01, "rear": 0.01},
        "antiskid_activations": 2,
    }
    assert acceptance_verdict(metrics, on) == ("fail", ["band_reduction_min"])
    assert acceptance_verdict(metrics, off) == ("pass", [])
    assert acceptance_verdict({**metrics, "status": "failed: diverged"}, off)[0] == "fail"
    # a no-filter run of a campaign over the filter scenario: its band is not the filtered one
    loose = {**metrics, "torque_error_band_full": 1000.0, "torque_error_band_relative": 0.1}
    assert acceptance_verdict(loose, off) == ("fail", ["torque_error_band_rel_max"])
    assert acceptance_verdict(loose, off, written_for=on) == ("pass", [])
    # no imbalance: nothing for the filter to remove, its gain is no criterion
    clean = load_scenario(
        "scenario1_hunting_smoke",
        ["backend=2d", "hil.filter.enabled=true", "acceptance.band_reduction_min=3.0"],
    ).config
    assert acceptance_verdict(metrics, clean) == ("pass", [])


def test_dry_run_tells_failed_runs_from_complete_ones_and_failed_numbers_are_not_shown(
    tmp_path: Path,
) -> None:
    sweep = load_sweep("imbalance_levels_smoke")
    runs = tmp_path / RUNS_DIR
    for run, status in zip(sweep.runs[:2], ("complete", "failed"), strict=False):
        (runs / run.run_id).mkdir(parents=True)
        (runs / run.run_id / RUN_FILE).write_text(json.dumps({"status": status}))
    states = run_states(tmp_path, (r.run_id for r in sweep.runs))
    plan = format_plan(sweep, states)
    assert "1 complete, 1 failed" in plan
    assert f"{sweep.runs[1].run_id}  failed" in plan
    rows = [
        {"index": 0, "run_id": "a", "status": "failed", "error": "diverged",
         "metrics.torque_error_band_full": 9387.0, "metrics.torque_mean_full": 0.0},
    ]  # fmt: skip
    text = format_summary(sweep, rows, 1, 0, False)
    assert "9387" not in text and "diverged" in text


# ------------------------------------------------------------------ a consistent rolling start
def test_the_3d_rig_starts_rolling_at_the_speed_the_hil_loop_starts_from() -> None:
    """The wheelsets start at w0 and the rollers at the speed that rolls under them without slip,
    ``-w0 / kappa`` with the rig's rolling-radius ratio ``kappa = R_c / r_c`` (the estimator's
    ``w_hat = -kappa w_rm`` then equals the wheelset blocks' w0): no speed error at t = 0 (it
    was w0 (1 - r_c / R_c) = -0.31 rad/s for S1002 on UIC60), and without the lateral offset no
    torque transient and no anti-skid entry with nothing demanded."""
    from scenario_runs import run_scenario

    scenario, sim, rec = run_scenario(
        "scenario1_hunting_smoke",
        ["duration=0.2", "metrics.window=[0.0, 0.2]", "disturbances.bogie_offset_y=0.0"],
    )
    eq = sim.model.equilibrium
    w0 = scenario.config.hil.initial_omega
    np.testing.assert_allclose(eq.roller_speed * eq.radius_ratio, -w0, rtol=1e-12)
    np.testing.assert_allclose(rec["wheel_speed_rig"][0, :2], w0, rtol=1e-6)
    # rolling without slip shows as no torque: C~ = T_hat r + J dw/dt stays near 0 throughout
    assert np.abs(rec["speed_error"][0, :2]).max() < 1e-3
    assert np.abs(rec["torque_estimated_full"][:, :2]).max() < 100.0  # N m (was -12.9 .. +4.9 kN m)
    assert not np.any(rec["sliding"][:, :2] > 0.5)


def test_antiskid_entries_before_the_torque_demand_are_not_counted() -> None:
    from rollerrig.metrics import compute_metrics

    scenario = load_scenario(
        "scenario1_hunting_smoke", ["backend=2d", "duration=1.0", "metrics.window=[0.0, 1.0]"]
    )
    n = 1000
    time = np.arange(n) * 1e-3
    sliding = np.zeros((n, 4))
    sliding[50:60, 0] = 1.0  # start-up (before the demand's delay of 0.5 s)
    sliding[700:720, 0] = 1.0  # a traction event
    record = {
        "time": time,
        "sliding": sliding,
        "torque_real_full": np.ones((n, 4)),
        "torque_filtered_full": np.ones((n, 4)),
        "torque_estimated_full": np.ones((n, 4)),
        "speed_error": np.zeros((n, 4)),
        "gy_scaled": np.zeros((n, 4)),
        "omega_hat": np.full((n, 4), 150.0),
        "train_velocity": np.full(n, 69.0),
    }
    assert scenario.config.hil.torque_demand.delay == 0.5
    metrics = compute_metrics(record, scenario, 1.0)
    assert metrics["antiskid_activations"] == 1
    assert metrics["train_speed_kmh"] == pytest.approx(69.0 * 3.6)  # 248.4 km/h
    # every metric has its unit, in one place (report, campaign plots)
    flat = flatten({k: v for k, v in metrics.items() if k != "backend"})
    assert set(flat) <= set(METRIC_UNITS), set(flat) - set(METRIC_UNITS)


def test_every_scenario_with_a_filter_checks_the_filter() -> None:
    """A scenario whose disturbance filter is on and which has an imbalance to remove accepts
    only if the filter cuts it: ``band_reduction_min`` in its table
    (scenario2_regulation_filter_smoke once checked speed and anti-skid only)."""
    from rollerrig.scenario import SCENARIO_DIR, has_rig_imbalance

    checked = []
    for file in sorted(SCENARIO_DIR.glob("*.toml")):
        c = load_scenario(file).config
        if c.hil.filter.enabled and has_rig_imbalance(c.disturbances):
            assert c.acceptance.band_reduction_min is not None, file.name
            checked.append(file.stem)
    assert "scenario2_regulation_filter_smoke" in checked


def test_list_tells_smoke_variants_from_full_runs(capsys) -> None:
    assert main(["list"]) == 0
    lines = {line.split()[0]: line for line in capsys.readouterr().out.splitlines() if line.startswith("  ")}
    assert "[3d, 8 s]" in lines["scenario1_hunting"] and "[3d, 2 s]" in lines["scenario1_hunting_smoke"]


def test_campaign_plots_and_the_report_carry_units() -> None:
    from rollerrig.campaign_report import _label
    from rollerrig.report import COMPARED

    assert _label("metrics.torque_error_band_full") == "torque_error_band_full [N m]"
    assert _label("hil.initial_omega") == "hil.initial_omega [rad/s]"
    assert "torque_error_band_aligned_full" in COMPARED
    assert all(key in METRIC_UNITS for key in COMPARED)


def test_the_spectrum_plot_has_a_floor_and_says_its_segment(tmp_path: Path, monkeypatch) -> None:
    """A 0.5 s window cannot hold the documented 2 s segments: the title says 0.5 s; a PSD of
    numerical zeros (a constant torque) does not stretch the log axis below 12 decades."""
    import matplotlib.figure

    from rollerrig.plots import plot_spectrum

    scenario = load_scenario("scenario1_hunting_smoke", ["backend=2d"])  # window [1.5, 2.0] s
    n = 2000
    t = np.arange(n) * 1e-3
    rng = np.random.default_rng(1)
    record = {
        "time": t,
        "torque_real_full": np.full((n, 4), 2000.0) + 1e-9 * rng.standard_normal((n, 4)),
        "torque_estimated_full": 2000.0 + 10.0 * np.sin(2 * np.pi * 25.0 * t)[:, None] + np.zeros((n, 4)),
        "torque_filtered_full": np.full((n, 4), 2000.0),
        "omega_hat": np.full((n, 4), 150.0),
    }
    seen = {}
    real_savefig = matplotlib.figure.Figure.savefig

    def keep(fig, *args, **kwargs):
        seen["axes"] = fig.axes[0]
        return real_savefig(fig, *args, **kwargs)

    monkeypatch.setattr(matplotlib.figure.Figure, "savefig", keep)
    assert plot_spectrum(tmp_path / "spectrum.png", scenario, record) is not None
    ax = seen["axes"]
    low, high = ax.get_ylim()
    assert high / low <= 1e13  # 12 decades + the head-room above the peak
    assert "segments of 0.5 s (the window: 2 s asked)" in ax.get_title()


def test_channels_csv_gives_every_column_its_unit_and_scale(baseline: Path) -> None:
    import csv

    from rollerrig.recorder import RECORD_SCALES, RECORD_UNITS

    assert set(RECORD_SCALES) == set(RECORD_UNITS)
    for name, scale in RECORD_SCALES.items():  # the names' suffixes agree with the table
        if name.endswith("_full"):
            assert scale == "full", name
        if name.endswith(("_scaled",)):
            assert scale == "rig", name
    header = (baseline / "timeseries.csv").read_text().splitlines()[0].split(",")
    with (baseline / "channels.csv").open() as fh:
        rows = list(csv.DictReader(fh))
    assert [r["column"] for r in rows] == header
    by_column = {r["column"]: r for r in rows}
    assert by_column["roller_torque_scaled_1 [N m]"]["scale"] == "rig"
    assert by_column["train_velocity [m/s]"]["scale"] == "full"


def test_a_finished_campaign_starts_no_cluster(tmp_path: Path) -> None:
    """Run again, a finished campaign prints its summary from its folders without importing
    Dask (no scheduler, no cluster: it took 15 s to do nothing)."""
    import subprocess
    import sys

    sweep = load_sweep("imbalance_levels_smoke")
    out = tmp_path / "done"
    for run in sweep.runs:
        (out / RUNS_DIR / run.run_id).mkdir(parents=True)
        (out / RUNS_DIR / run.run_id / RUN_FILE).write_text(json.dumps({"status": "complete"}))
        (out / RUNS_DIR / run.run_id / "metrics.json").write_text("{}")
    (out / "sweep.toml").write_text('name = "imbalance_levels_smoke"\n')
    code = (
        "import sys; from rollerrig.cli import main; "
        f"rc = main(['sweep', 'imbalance_levels_smoke', '--out', {str(out)!r}, '--quiet', '--no-plots']); "
        "print('DASK' if 'distributed' in sys.modules else 'NO DASK'); sys.exit(rc)"
    )
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stderr
    assert "all 6 runs finished" in done.stdout and done.stdout.strip().endswith("NO DASK")


def test_the_dashboard_spectrum_axis_has_the_same_floor() -> None:
    from rollerrig.dashboard.spectrum import decade_range

    lo, hi = decade_range(np.array([1e4, 1e2, 1e-30]))  # 1e-30: numerical zero
    assert hi == 1e4 and lo >= 1e4 * 1e-13
