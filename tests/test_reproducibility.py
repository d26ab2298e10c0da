"""Bit-for-bit runs whatever the environment's native thread settings (issue 18).

The same scenario runs in fresh subprocesses with ``OPENBLAS_NUM_THREADS`` / ``OMP_NUM_THREADS``
set to 1, to 2 and unset, and once more in an odd environment (another folder, an empty HOME,
another TMPDIR, the C locale): every recorded array and every metric must be identical, bit for bit,
because :class:`rollerrig.simulation.HilSimulation` pins the native pools to one thread
(:mod:`rollerrig.native_threads`). Without the pin, 1 and 2 BLAS threads differ in the last
digits (measured: 21.894215573440782 vs 21.894215574380084, 2D Scenario 2 smoke), so this test
fails when the pin is removed (checked once: it did, on both backends).
"""

from __future__ import annotations

import functools
import json
import math
import os
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from rollerrig.cli import main
from rollerrig.dashboard.session import SimulationSession
from rollerrig.metrics import compute_metrics
from rollerrig.results import flatten
from rollerrig.scenario import load_scenario
from rollerrig.simulation import HilSimulation

MACHINE_KEYS = ("realtime_factor", "provenance.start_time", "provenance.wall_time_s")

HERE = Path(__file__).resolve().parent
THREAD_VARIABLES = ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS")
ENVIRONMENTS = {"one": "1", "two": "2", "unset": None, "odd": "2"}


def _run(tmp_path: Path, label: str, threads: str | None, scenario: str, overrides: list[str]) -> Path:
    """Run in a subprocess; ``odd``: also another folder, an empty HOME (no caches of matplotlib
    or anything else), another TMPDIR and the C locale, as on a fresh machine."""
    env = {k: v for k, v in os.environ.items() if k not in THREAD_VARIABLES}
    if threads is not None:
        env.update(dict.fromkeys(THREAD_VARIABLES, threads))
    cwd = tmp_path
    if label == "odd":
        cwd, home, tmp = tmp_path / "elsewhere", tmp_path / "home", tmp_path / "tmpdir"
        for folder in (cwd, home, tmp):
            folder.mkdir()
        env.update(HOME=str(home), TMPDIR=str(tmp), LC_ALL="C", LANG="C")
        env.pop("MPLCONFIGDIR", None)
    out = tmp_path / f"{label}.npz"
    cmd = [sys.executable, str(HERE / "repro_run.py"), scenario, str(out), *overrides]
    done = subprocess.run(cmd, env=env, cwd=cwd, capture_output=True, text=True, timeout=600)
    assert done.returncode == 0, done.stderr[-2000:]
    return out


@pytest.mark.parametrize(
    ("scenario", "overrides"),
    [
        ("scenario2_imbalance_filter_smoke", ["backend=2d"]),
        ("scenario2_imbalance_filter_smoke", ["duration=0.6", "metrics.window=[0.3, 0.6]"]),
    ],
    ids=["2d", "3d"],
)
def test_runs_are_identical_whatever_the_thread_settings(
    tmp_path: Path, scenario: str, overrides: list[str]
) -> None:
    outputs = {label: _run(tmp_path, label, n, scenario, overrides) for label, n in ENVIRONMENTS.items()}
    reference = np.load(outputs["one"])
    ref_meta = json.loads(Path(f"{outputs['one']}.json").read_text())
    assert set(ref_meta["threads"]) == {1}  # every pool pinned during the run
    assert ref_meta["metrics"]["torque_error_band_full"] > 0.0  # a run that computed something
    for label in ("two", "unset", "odd"):
        other = np.load(outputs[label])
        assert sorted(other.files) == sorted(reference.files)
        for name in reference.files:
            # bit for bit: the same bytes, NaN where NaN (array_equal with equal_nan is not bitwise)
            assert reference[name].tobytes() == other[name].tobytes(), f"{label}: {name}"
        meta = json.loads(Path(f"{outputs[label]}.json").read_text())
        assert meta == ref_meta, label


def _factory_from(config_path: str) -> HilSimulation:
    """A dashboard session factory (module level, so it pickles by reference for the process)."""
    return HilSimulation(load_scenario(config_path))


def _metrics_of(sim: HilSimulation) -> dict:
    return compute_metrics(sim.record(), sim.scenario, math.nan)


def _decisive(metrics: dict) -> dict:
    """The metrics less what depends on the machine's speed or the clock."""
    return {k: v for k, v in flatten(metrics, lists=True).items() if k not in MACHINE_KEYS}


def test_a_result_folder_reruns_identically_in_the_cli_and_the_dashboard_process(tmp_path: Path) -> None:
    """``rollerrig run DIR/config.toml`` and the dashboard's simulation process (its own process,
    as the dashboard runs it) reproduce a result folder's metrics exactly; a Dask worker does in
    tests/test_campaign.py::test_cli_local_cluster_matches_direct_runs."""
    first, again = tmp_path / "first", tmp_path / "again"
    base = ["--quiet", "--no-plots", "--set", 'backend="2d"', "--set", "hil.adhesion.mu_static=0.045"]
    assert main(["run", "scenario2_imbalance_filter_smoke", "--out", str(first), *base]) == 0
    recorded = json.loads((first / "metrics.json").read_text())
    assert main(["run", str(first / "config.toml"), "--out", str(again), "--quiet", "--no-plots"]) == 0
    assert _decisive(json.loads((again / "metrics.json").read_text())) == _decisive(recorded)
    duration = load_scenario(first / "config.toml").config.duration
    session = SimulationSession(
        functools.partial(_factory_from, str(first / "config.toml")), lambda sim: [],
        isolation="process", pacing="fast", duration=duration,
    )  # fmt: skip
    try:
        session.start()
        deadline = time.monotonic() + 300.0
        while session.snapshot().state != "finished":
            assert session.snapshot().state != "error", session.snapshot().error
            assert time.monotonic() < deadline, "the dashboard's simulation did not finish"
            time.sleep(0.05)
        in_dashboard = session.call(_metrics_of).result(60.0)
    finally:
        session.close()
    expected = {k: v for k, v in _decisive(recorded).items() if not k.startswith(("provenance.", "status"))}
    got = {k: v for k, v in _decisive(in_dashboard).items() if not k.startswith(("provenance.", "status"))}
    assert got == expected
