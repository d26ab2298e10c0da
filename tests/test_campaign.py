"""Campaigns on real Dask (rollerrig/campaign.py, campaign_store.py, campaign_report.py, the CLI).

No mocks: a ``LocalCluster`` of two worker processes, and a cluster of ``dask scheduler`` and two
``dask worker`` subprocesses on 127.0.0.1 (ports chosen by the scheduler, read from its scheduler
file). Checks: every run of the three shipped smoke campaigns is in the table once, with the
metrics of a direct ``rollerrig run`` of the same config; the cluster path; a worker killed in
the middle of a run (its run is retried elsewhere, every run finishes exactly once); Ctrl-C
(SIGINT to the CLI process) after some runs, then the same command runs only the missing ones;
failing runs (a model that cannot be built, a solver stopped by its divergence guard) are
recorded with their error and the campaign goes on; the table is rebuilt from the run folders.
Every Dask process a test starts is ended by its id when the test ends.
"""

from __future__ import annotations

import dataclasses
import json
import os
import signal
import subprocess
import sys
import threading
import time
from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pyarrow.csv as pa_csv
import pytest
from distributed import Client, LocalCluster
from terminal_signals import ctrl_c_as_in_a_terminal

from rollerrig.campaign import RunTask, execute_run, run_campaign
from rollerrig.campaign_report import metric_columns
from rollerrig.campaign_store import (
    RUN_FILE,
    RUNS_DIR,
    TABLE_CSV,
    CampaignStore,
    read_table,
    table_row,
)
from rollerrig.cli import main
from rollerrig.results import flatten
from rollerrig.rig_model.base.config import ConfigError
from rollerrig.rig_model.config import UncertaintyConfig
from rollerrig.rig_model.exudyn_rig.parameters import BODY_NAMES, ELEMENT_NAMES, rig_parameters
from rollerrig.scenario import load_scenario
from rollerrig.sweep import load_sweep

ROOT = Path(__file__).resolve().parent.parent
DASK = Path(sys.executable).with_name("dask")
SMOKE = ("adhesion_speed_smoke", "imbalance_levels_smoke", "uncertainty_montecarlo_smoke")
#: Wall-clock figures differ between two runs of the same config.
#: what differs between two runs of one config: the clock and the machine's speed
MACHINE_KEYS = ("realtime_factor", "provenance.start_time", "provenance.wall_time_s")


def _sweep_file(tmp_path: Path, name: str, duration: float, values: list[float], extra: str = "") -> Path:
    """A 2D campaign over the torque-demand slope of Scenario 2 (smoke), ``duration`` s each."""
    window = [round(0.75 * duration, 3), duration]
    text = (
        f'name = "{name}"\nscenario = "scenario2_imbalance_filter_smoke"\n'
        f'set = [\'backend="2d"\', "duration={duration}", "metrics.window={window}"]\n'
        f'[grid]\n"hil.torque_demand.slope" = {values}\n{extra}'
    )
    path = tmp_path / f"{name}.toml"
    path.write_text(text)
    return path


def _sweep_file_3d(tmp_path: Path, name: str, scenario: str, table: str) -> Path:
    """A campaign of ``scenario`` on its own (3D) backend, 0.05 s a run with the metrics over the
    whole run; ``table`` its ``[grid]`` or ``[montecarlo]`` table (TOML text)."""
    path = tmp_path / f"{name}.toml"
    path.write_text(
        f'name = "{name}"\nscenario = "{scenario}"\n'
        f'set = ["duration=0.05", "metrics.window=[0.0, 0.05]"]\n{table}'
    )
    return path


def _finished(out: Path) -> list[dict]:
    """run.json of every finished run folder (not the hidden ones being written)."""
    runs = out / RUNS_DIR
    folders = sorted(p for p in runs.iterdir() if not p.name.startswith(".")) if runs.is_dir() else []
    return [json.loads((p / RUN_FILE).read_text()) for p in folders]


def _assert_every_run_once(out: Path, sweep_path: Path | str) -> list[dict]:
    sweep = load_sweep(sweep_path)
    rows = read_table(out)
    ids = [r["run_id"] for r in rows]
    assert ids == [r.run_id for r in sweep.runs]  # every run, once, in run order
    assert sorted(p.name for p in (out / RUNS_DIR).iterdir() if not p.name.startswith(".")) == sorted(ids)
    csv_rows = pa_csv.read_csv(out / TABLE_CSV).to_pylist()
    assert [r["run_id"] for r in csv_rows] == ids
    return rows


def test_every_metric_becomes_a_column_whatever_it_holds(tmp_path: Path) -> None:
    """Nested metrics (issue 14's provenance too) flatten into dotted columns; a column whose
    values share no type is kept as JSON text; Parquet and CSV hold the same rows."""
    sweep = load_sweep("imbalance_levels_smoke")
    metrics = [
        {
            "torque_error_band_full": 12.5,
            "speed_error_steady": {"front": 1e-3, "rear": 2e-3},
            "window": [1.5, 2.0],
        },
        {
            "torque_error_band_full": None,
            "provenance": {"git": {"commit": "abc"}, "versions": {"numpy": "2.4"}},
        },
        {"torque_error_band_full": 3, "note": 7},
    ]
    rows = [table_row(run, {"status": "complete"}, m) for run, m in zip(sweep.runs, metrics, strict=False)]
    rows.append(table_row(sweep.runs[3], {"status": "failed", "error": "x"}, {"note": "text"}))
    assert rows[0]["metrics.speed_error_steady.front"] == 1e-3 and rows[0]["metrics.window.1"] == 2.0
    assert rows[1]["metrics.provenance.git.commit"] == "abc"
    with CampaignStore.open(tmp_path, sweep) as store:
        for run, row in zip(sweep.runs, rows, strict=False):
            store._rows[run.run_id] = row  # noqa: SLF001 - rows as if recorded
    table = read_table(tmp_path)
    assert [r["metrics.torque_error_band_full"] for r in table] == [12.5, None, 3.0, None]
    assert [r["metrics.note"] for r in table] == [None, None, "7", '"text"']
    assert table[1]["metrics.provenance.versions.numpy"] == "2.4"
    csv_rows = pa_csv.read_csv(tmp_path / TABLE_CSV).to_pylist()
    assert [r["run_id"] for r in csv_rows] == [r["run_id"] for r in table]
    assert csv_rows[0]["metrics.speed_error_steady.rear"] == 2e-3


def test_plotted_metrics_are_the_rigs_not_how_the_run_was_made() -> None:
    """Provenance (seeds, wall time, versions) and the pacing report vary between runs but are
    not figures of the rig: no plot or quantile of them."""
    rows = [
        {
            "metrics.torque_error_band_full": band,
            "metrics.realtime_factor": rtf,
            "metrics.provenance.wall_time_s": wall,
            "metrics.provenance.seeds.uncertainty": seed,
            "metrics.pacing.overruns": overruns,
        }
        for band, rtf, wall, seed, overruns in ((40.0, 0.4, 4.1, 7, 0), (55.0, 0.5, 4.6, 9, 3))
    ]
    assert metric_columns(rows) == ["metrics.torque_error_band_full"]


def test_a_result_arriving_twice_is_recorded_once(tmp_path: Path) -> None:
    """The worker function on its own, then the store: a second result of the same run (a worker
    that died after finishing) is dropped; a second campaign cannot open the same folder."""
    path = _sweep_file(tmp_path, "twice", 0.5, [4000.0])
    sweep = load_sweep(path)
    run = sweep.runs[0]
    info, files = execute_run(RunTask(run.run_id, run.scenario))
    assert info["worker"] == "local" and info["status"] == "complete" and info["error"] is None
    assert {"metrics.json", "config.toml", "vehicle.toml", "rig.toml"} <= set(files)
    assert "timeseries.csv" not in files  # the sweep's [output] default
    out = tmp_path / "out"
    with CampaignStore.open(out, sweep) as store:
        with (
            pytest.raises(ConfigError, match="another 'rollerrig sweep' is writing"),
            CampaignStore.open(out, sweep),
        ):
            pass
        assert store.record(run, info, files) is not None
        assert store.record(run, info, files) is None
        assert store.record(run, info, files, replace=True) is None
    assert [p.name for p in (out / RUNS_DIR).iterdir()] == [run.run_id]
    assert len(read_table(out)) == 1


def test_a_paced_run_keeps_its_pacing_report(tmp_path: Path) -> None:
    """A campaign run writes the same metrics.json as ``rollerrig run``, the real-time pacing
    report of a paced scenario included."""
    run = load_sweep(_sweep_file(tmp_path, "paced", 0.2, [4000.0])).runs[0]
    scenario = dataclasses.replace(
        run.scenario, config=run.scenario.config.model_copy(update={"pacing": "realtime"})
    )
    info, files = execute_run(RunTask(run.run_id, scenario))
    assert info["status"] == "complete"
    pacing = json.loads(files["metrics.json"])["pacing"]
    assert pacing["pacing"] == "realtime" and pacing["ticks"] == 200


# ------------------------------------------------------------------------------ local cluster
@pytest.fixture(scope="module")
def local_client() -> Iterator[Client]:
    with (
        LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=":0") as cluster,
        Client(cluster) as client,
    ):
        yield client


def test_cli_local_cluster_matches_direct_runs(tmp_path: Path, capsys) -> None:
    out = tmp_path / "campaign"
    assert main(["sweep", "adhesion_speed_smoke", "--out", str(out), "--workers", "2", "--quiet"]) == 0
    text = capsys.readouterr().out
    assert "campaign adhesion_speed_smoke: 12 runs, 12 complete, 0 failed" in text
    rows = _assert_every_run_once(out, "adhesion_speed_smoke")
    assert all(r["status"] == "complete" and r["error"] is None for r in rows)
    assert len({r["worker"] for r in rows}) == 2  # both worker processes ran runs
    assert {"vs_hil_adhesion_mu_static.png", "heatmap_torque_error_band_full.png"} <= {
        p.name for p in (out / "plots").iterdir()
    }
    sweep = load_sweep("adhesion_speed_smoke")
    for run in (sweep.runs[0], sweep.runs[5]):
        direct = tmp_path / f"direct{run.index}"
        args = ["run", str(sweep.base), "--out", str(direct), "--quiet", "--no-plots"]
        assert main([*args, *(a for o in run.overrides for a in ("--set", o))]) == 0
        expected = flatten(json.loads((direct / "metrics.json").read_text()), lists=True)
        row = next(r for r in rows if r["run_id"] == run.run_id)
        for key, value in expected.items():
            if key not in MACHINE_KEYS:
                assert row[f"metrics.{key}"] == value, key
        folder = json.loads((out / RUNS_DIR / run.run_id / "metrics.json").read_text())
        assert {k: v for k, v in flatten(folder, lists=True).items() if k not in MACHINE_KEYS} == {
            k: v for k, v in expected.items() if k not in MACHINE_KEYS
        }
    # the same command again: nothing left to run (no cluster started), the table unchanged
    assert main(["sweep", "adhesion_speed_smoke", "--out", str(out), "--quiet", "--no-plots"]) == 0
    assert "now: ran 0, skipped 12 already finished" in capsys.readouterr().out
    assert read_table(out) == rows


@pytest.mark.parametrize("name", SMOKE[1:])
def test_shipped_smoke_campaigns(name: str, local_client: Client, tmp_path: Path) -> None:
    result = run_campaign(load_sweep(name), tmp_path, client=local_client, progress=False)
    assert result.all_complete and result.ran == result.total and not result.interrupted
    rows = _assert_every_run_once(tmp_path, name)
    assert {r["session"] for r in rows} == {result.session}


def test_failing_runs_are_recorded_and_the_campaign_goes_on(
    local_client: Client, tmp_path: Path, capsys
) -> None:
    # passband_ratio 10: the filter bank's lowest band-pass would let the slow torque through
    # (a bad combination found when the model is built); max_lateral_displacement 1e-7 m: the 3D
    # solver's divergence guard stops the run at once (Gy(t0) = 0.6 mm)
    table = (
        '[grid]\n"hil.filter.passband_ratio" = [2.0, 10.0]\n"solver.max_lateral_displacement" = [1e-7, 0.02]'
    )
    path = _sweep_file_3d(tmp_path, "failing", "scenario1_hunting_smoke", table)
    out = tmp_path / "out"
    result = run_campaign(load_sweep(path), out, client=local_client, progress=False)
    assert result.ran == 4 and result.failed == 3 and not result.all_complete
    rows = {
        (r["hil.filter.passband_ratio"], r["solver.max_lateral_displacement"]): r
        for r in _assert_every_run_once(out, path)
    }
    assert rows[(2.0, 0.02)]["status"] == "complete"
    assert rows[(2.0, 0.02)]["metrics.simulated_time"] == pytest.approx(0.05)
    for key in ((10.0, 1e-7), (10.0, 0.02)):
        assert rows[key]["status"] == "failed" and "could not build the model" in rows[key]["error"]
        assert "passband_ratio = 10.0" in rows[key]["error"]
    diverged = rows[(2.0, 1e-7)]
    assert diverged["status"] == "failed" and "RigSimulationError" in diverged["error"]
    assert diverged["metrics.status"].startswith("failed")
    assert (out / RUNS_DIR / diverged["run_id"] / "config.toml").is_file()
    # failed runs are finished runs: skipped again unless retried
    again = run_campaign(load_sweep(path), out, client=local_client, progress=False)
    assert (again.ran, again.skipped) == (0, 4)
    retried = run_campaign(load_sweep(path), out, client=local_client, progress=False, retry_failed=True)
    assert (retried.ran, retried.skipped, retried.failed) == (3, 1, 3)
    _assert_every_run_once(out, path)
    assert len(list((out / RUNS_DIR / ".superseded").iterdir())) == 3


def test_table_is_rebuilt_from_the_run_folders(local_client: Client, tmp_path: Path) -> None:
    path = _sweep_file(tmp_path, "rebuild", 1.0, [4000.0, 5000.0, 6000.0])
    result = run_campaign(load_sweep(path), tmp_path / "out", client=local_client, progress=False)
    before = read_table(tmp_path / "out")
    for name in ("campaign.parquet", "campaign.csv"):
        (tmp_path / "out" / name).unlink()
    (tmp_path / "out" / RUNS_DIR / ".tmp-leftover").mkdir()  # what a killed client leaves
    with CampaignStore.open(tmp_path / "out", load_sweep(path)) as store:
        assert store.pending() == []
    assert read_table(tmp_path / "out") == before and result.ran == 3
    assert not (tmp_path / "out" / RUNS_DIR / ".tmp-leftover").exists()


# ------------------------------------------------------------------------------ dask cluster
class DaskCluster:
    """``dask scheduler`` and ``dask worker`` subprocesses on 127.0.0.1, each in its own process
    group (a worker command is a nanny and its worker process); :meth:`close` ends exactly
    these groups."""

    def __init__(self, tmp_path: Path, n_workers: int) -> None:
        self.scheduler_file = tmp_path / "scheduler.json"
        self.procs: list[subprocess.Popen] = []
        self.logs = tmp_path
        self._start(
            "scheduler",
            [str(DASK), "scheduler", "--host", "127.0.0.1", "--port", "0", "--no-dashboard"],
        )
        deadline = time.monotonic() + 60
        while not self.scheduler_file.is_file():
            assert time.monotonic() < deadline, "dask scheduler did not start"
            time.sleep(0.1)
        time.sleep(0.2)
        self.address = json.loads(self.scheduler_file.read_text())["address"]
        for k in range(n_workers):
            self._start(
                f"worker{k}",
                [
                    str(DASK),
                    "worker",
                    "--nworkers",
                    "1",
                    "--nthreads",
                    "1",
                    "--host",
                    "127.0.0.1",
                    "--no-dashboard",
                ],
            )
        self.client = Client(self.address, timeout=60)
        self.client.wait_for_workers(n_workers, timeout=120)

    def _start(self, name: str, cmd: list[str]) -> None:
        log = (self.logs / f"{name}.log").open("w")
        self.procs.append(
            subprocess.Popen(
                [*cmd, "--scheduler-file", str(self.scheduler_file)],
                stdout=log,
                stderr=subprocess.STDOUT,
                start_new_session=True,
                cwd=self.logs,
            )
        )

    def worker_pids(self) -> dict[str, int]:
        """The process id of each worker (the nanny's child), by address."""
        return self.client.run(os.getpid)

    def close(self) -> None:
        self.client.close()
        for p in reversed(self.procs):
            if p.poll() is None:
                os.killpg(p.pid, signal.SIGTERM)
        for p in self.procs:
            try:
                p.wait(timeout=20)
            except subprocess.TimeoutExpired:
                os.killpg(p.pid, signal.SIGKILL)
                p.wait(timeout=10)


@pytest.fixture
def dask_cluster(tmp_path: Path) -> Iterator[DaskCluster]:
    cluster = DaskCluster(tmp_path, n_workers=2)
    try:
        yield cluster
    finally:
        cluster.close()


def test_cli_against_an_existing_scheduler(dask_cluster: DaskCluster, tmp_path: Path, capsys) -> None:
    path = _sweep_file(tmp_path, "remote", 1.0, [3000.0, 4000.0, 5000.0, 6000.0])
    out = tmp_path / "out"
    assert main(["sweep", str(path), "--scheduler", dask_cluster.address, "--out", str(out), "--quiet"]) == 0
    assert f"on {dask_cluster.address}" in capsys.readouterr().out
    rows = _assert_every_run_once(out, path)
    assert all(r["status"] == "complete" for r in rows)
    assert {r["worker"] for r in rows} <= set(dask_cluster.worker_pids())


def test_killed_worker_run_is_retried_and_every_run_finishes_once(
    dask_cluster: DaskCluster, tmp_path: Path
) -> None:
    # runs of ~2-4 s wall each (20 s on the 2D rigs), so that the kill lands in the middle of one
    path = _sweep_file(tmp_path, "fault", 20.0, [3000.0, 4000.0, 5000.0, 6000.0])
    client = dask_cluster.client
    killed: dict[str, str] = {}

    def executing(dask_worker) -> list[str]:
        return [str(ts.key) for ts in dask_worker.state.executing]

    def kill_one_mid_run() -> None:
        deadline = time.monotonic() + 120
        while time.monotonic() < deadline:
            running = client.run(executing)
            busy = [(addr, keys[0]) for addr, keys in running.items() if keys]
            if busy:
                addr, key = busy[0]
                time.sleep(1.0)  # well into the run
                if key in client.run(executing, workers=[addr]).get(addr, []):
                    killed.update(address=addr, key=key)
                    os.kill(dask_cluster.worker_pids()[addr], signal.SIGKILL)
                    return
            time.sleep(0.05)

    killer = threading.Thread(target=kill_one_mid_run)
    killer.start()
    result = run_campaign(load_sweep(path), tmp_path / "out", client=client, progress=False)
    killer.join()
    assert killed, "no run was caught executing"
    assert result.ran == 4 and result.all_complete and not result.interrupted
    rows = _assert_every_run_once(tmp_path / "out", path)
    retried = next(r for r in rows if f"rollerrig-run-{r['run_id']}" == killed["key"])
    assert retried["status"] == "complete"
    assert retried["worker"] != killed["address"]  # run again on a live (or restarted) worker


# ------------------------------------------------------------------------------ Ctrl-C and resume
def test_interrupt_then_resume_runs_only_the_missing(local_client: Client, tmp_path: Path) -> None:
    path = _sweep_file(tmp_path, "resume", 6.0, [2000.0 + 500.0 * k for k in range(10)])
    out = tmp_path / "out"
    cmd = [
        sys.executable,
        "-m",
        "rollerrig.cli",
        "sweep",
        str(path),
        "--out",
        str(out),
        "--workers",
        "2",
        "--quiet",
    ]
    proc = subprocess.Popen(
        cmd,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        cwd=ROOT,
        preexec_fn=ctrl_c_as_in_a_terminal,
    )
    try:
        deadline = time.monotonic() + 180
        while len(_finished(out)) < 2:
            assert proc.poll() is None, proc.communicate()
            assert time.monotonic() < deadline, "no run finished"
            time.sleep(0.05)
        proc.send_signal(signal.SIGINT)
        stdout, stderr = proc.communicate(timeout=120)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    assert proc.returncode == 1, stderr
    assert "interrupted; run the same command again" in stderr
    first = _finished(out)
    k = len(first)
    assert 2 <= k < 10, f"{k} runs finished before Ctrl-C: the runs are too short for this test"
    assert len(read_table(out)) == k  # every finished run is in the table
    result = run_campaign(load_sweep(path), out, client=local_client, progress=False)
    assert (result.skipped, result.ran) == (k, 10 - k)
    rows = _assert_every_run_once(out, path)
    assert sum(r["session"] == result.session for r in rows) == 10 - k
    assert {r["run_id"] for r in rows if r["session"] != result.session} == {f["run_id"] for f in first}
    assert result.all_complete


def test_montecarlo_table_records_every_drawn_factor(local_client: Client, tmp_path: Path) -> None:
    """A 2-run Monte Carlo on the 3D backend (0.05 s each): every row holds the factor drawn for
    every body (mass, inertias) and every suspension element (stiffness, damping, per direction),
    and each is the ratio of the run's rig parameter to the nominal one (the scaled parameters
    built from the run's own config.toml with and without the uncertainty), not only the seed."""
    table = "[montecarlo]\ncount = 2\nseed = 23\nmass_std = 0.05\nstiffness_std = 0.1\ndamping_std = 0.1\n"
    path = _sweep_file_3d(tmp_path, "mc_factors", "scenario2_imbalance_filter_smoke", table)
    out = tmp_path / "out"
    result = run_campaign(load_sweep(path), out, client=local_client, progress=False)
    assert result.all_complete
    rows = _assert_every_run_once(out, path)
    prefix = "metrics.provenance.uncertainty_factors"
    seen = []
    for row in rows:
        config = load_scenario(out / RUNS_DIR / row["run_id"] / "config.toml").rig_model_config()
        drawn = rig_parameters(config)
        config.disturbances.uncertainty = UncertaintyConfig(mass_std=0.0, stiffness_std=0.0, damping_std=0.0)
        nominal = rig_parameters(config)
        for name in BODY_NAMES:
            want = drawn.bodies[name].mass / nominal.bodies[name].mass
            assert row[f"{prefix}.mass.{name}"] == pytest.approx(want, rel=1e-12)
            inertia = drawn.bodies[name].inertia / nominal.bodies[name].inertia
            for want in inertia:  # Ixx, Iyy, Izz: one factor
                assert row[f"{prefix}.inertia.{name}"] == pytest.approx(want, rel=1e-12)
        springs = {s.name: s for s in drawn.springs}
        springs0 = {s.name: s for s in nominal.springs}
        for name in ELEMENT_NAMES:
            k, k0 = np.asarray(springs[name].stiffness), np.asarray(springs0[name].stiffness)
            c, c0 = np.asarray(springs[name].damping), np.asarray(springs0[name].damping)
            for i, d in enumerate("xyz"):
                assert row[f"{prefix}.stiffness.{name}.{d}"] == pytest.approx(k[i] / k0[i], rel=1e-12)
                assert row[f"{prefix}.damping.{name}.{d}"] == pytest.approx(c[i] / c0[i], rel=1e-12)
        assert row[f"{prefix}.contact.youngs_modulus"] == row[f"{prefix}.contact.damping"] == 1.0
        seen.append([v for k, v in row.items() if k.startswith(prefix)])
    # mass and inertia per body, stiffness and damping per element and direction, the contact's two
    assert len(seen[0]) == 2 * len(BODY_NAMES) + 2 * 3 * len(ELEMENT_NAMES) + 2
    assert seen[0] != seen[1]  # two seeds, two rigs
