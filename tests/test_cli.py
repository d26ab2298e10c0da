"""The ``rollerrig`` command line (rollerrig/cli.py, rollerrig/results.py).

Checks: ``validate`` accepts scenario, vehicle and rig files and rejects bad input with one
message and exit code 2 (nothing is written); ``run`` (2D backend, short) writes every output
file, the CSV has a unit on every header cell and the metrics in metrics.json are recomputed
independently from the CSV columns; ``check`` passes and fails with a readable table; the MATLAB
export holds the same data; Ctrl-C in the middle of a run saves what was computed.
"""

from __future__ import annotations

import json
import re
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
import scipy.io
from terminal_signals import ctrl_c_as_in_a_terminal

from rollerrig.cli import main
from rollerrig.metrics import SUMMARY_KEYS
from rollerrig.results import read_csv
from rollerrig.rig_model.base.config import DATA_DIR

ROOT = Path(__file__).resolve().parent.parent
SHORT = ["backend=2d", "duration=1.6", "metrics.window=[1.2, 1.6]"]


def _sets(items: list[str]) -> list[str]:
    return [a for s in items for a in ("--set", s)]


@pytest.fixture(scope="module")
def run_dir(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("run") / "s2"
    code = main(
        ["run", "scenario2_imbalance_nofilter_smoke", "--out", str(out), "--quiet", "--mat", *_sets(SHORT)]
    )
    assert code == 0
    return out


def test_validate_accepts_all_kinds(capsys) -> None:
    assert main(["validate", "scenario1_hunting"]) == 0
    assert "valid scenario 'scenario1_hunting'" in capsys.readouterr().out
    assert main(["validate", str(DATA_DIR / "vehicles/manchester_wagon.toml")]) == 0
    assert "valid vehicle file" in capsys.readouterr().out
    assert main(["validate", str(DATA_DIR / "rigs/mdm_1to5.toml")]) == 0
    assert "valid rig file" in capsys.readouterr().out


def test_bad_input_one_message_exit_2_nothing_written(tmp_path: Path, capsys) -> None:
    out = tmp_path / "never"
    code = main(["run", "scenario1_hunting", "--out", str(out), "--set", "hil.adhesion.mu=0.1"])
    err = capsys.readouterr().err
    assert code == 2
    assert err.count("error:") == 1 and "[hil.adhesion.mu] unknown key" in err
    assert not out.exists()
    assert main(["validate", "scenario1_hunting", "--set", "duration=0"]) == 2
    assert "[duration]" in capsys.readouterr().err
    assert main(["validate", str(tmp_path / "missing.toml")]) == 2
    assert "not found" in capsys.readouterr().err
    assert main(["check", str(tmp_path)]) == 2
    assert "metrics.json: file not found" in capsys.readouterr().err


def test_run_writes_every_output(run_dir: Path) -> None:
    for name in (
        "timeseries.csv",
        "metrics.json",
        "config.toml",
        "vehicle.toml",
        "rig.toml",
        "torque.png",
        "speed_error.png",
        "spectrum.png",
        "timeseries.mat",
    ):
        assert (run_dir / name).stat().st_size > 0, name
    header, data = read_csv(run_dir / "timeseries.csv")
    assert all(re.fullmatch(r"[a-z_0-9]+ \[[^\]]+\]", h) for h in header), header
    assert data.shape == (1600, len(header))
    for signal_name in (
        "torque_real_full_1 [N m]",
        "torque_estimated_full_1 [N m]",
        "torque_filtered_full_1 [N m]",
        "omega_ws_1 [rad/s]",
        "omega_hat_1 [rad/s]",
        "speed_error_2 [rad/s]",
        "gy_scaled_1 [m]",
        "roller_torque_scaled_1 [N m]",
        "sliding_1 [-]",
        "band_1 [-]",
        "axle_load_full_4 [N]",
    ):
        assert signal_name in header


def test_metrics_recomputed_from_the_csv(run_dir: Path) -> None:
    header, data = read_csv(run_dir / "timeseries.csv")
    col = {h: data[:, k] for k, h in enumerate(header)}
    m = json.loads((run_dir / "metrics.json").read_text())
    for key in SUMMARY_KEYS:
        assert key in m
    t = col["time [s]"]
    w = (t >= 1.2) & (t <= 1.6)
    err = col["torque_filtered_full_1 [N m]"][w] - col["torque_real_full_1 [N m]"][w]
    # half-width holding 95 % of the samples, by sorting
    k = int(np.ceil(0.95 * err.size)) - 1
    assert m["torque_error_band_full"] == pytest.approx(np.sort(np.abs(err))[k], rel=2e-3)
    assert m["torque_mean_full"] == pytest.approx(col["torque_real_full_1 [N m]"][w].mean(), rel=1e-6)
    # aligned: the estimate at t_k against the torque applied from t_(k-1) on
    prev = np.roll(col["torque_real_full_1 [N m]"], 1)[w]
    aligned = np.sort(np.abs(col["torque_filtered_full_1 [N m]"][w] - prev))[k]
    assert m["torque_error_band_aligned_full"] == pytest.approx(aligned, rel=2e-3)
    for name, k in (("front", 1), ("rear", 2)):
        assert m["speed_error_steady"][name] == pytest.approx(
            np.abs(col[f"speed_error_{k} [rad/s]"][w]).mean(), rel=1e-6
        )
    assert m["window"] == [1.2, 1.6]
    assert m["gy_final_over_initial"] is None  # 2D rigs have no lateral motion
    assert m["realtime_factor"] > 0 and m["status"] == "complete"


def test_mat_export_matches_the_csv(run_dir: Path) -> None:
    header, data = read_csv(run_dir / "timeseries.csv")
    mat = scipy.io.loadmat(run_dir / "timeseries.mat")
    k = header.index("torque_estimated_full_3 [N m]")
    np.testing.assert_allclose(mat["torque_estimated_full"][:, 2], data[:, k], rtol=1e-8, atol=1e-6)
    assert mat["time"].size == data.shape[0]


def test_check_pass_and_fail(run_dir: Path, tmp_path: Path, capsys) -> None:
    assert main(["check", str(run_dir)]) == 0
    out = capsys.readouterr().out
    assert "criterion" in out and "FAIL" not in out
    strict = tmp_path / "strict.toml"
    text = (run_dir / "config.toml").read_text()
    text = text.replace("torque_error_band_rel_max = 0.2", "torque_error_band_rel_max = 0.001")
    text = text.replace('vehicle = "vehicle.toml"', f'vehicle = "{run_dir / "vehicle.toml"}"')
    text = text.replace('rig = "rig.toml"', f'rig = "{run_dir / "rig.toml"}"')
    strict.write_text(text)
    assert main(["check", str(run_dir), "--scenario", str(strict)]) == 1
    out = capsys.readouterr().out
    assert re.search(r"torque_error_band_full / torque_mean_full\s+\S+\s+<= 0.001\s+FAIL", out), out


def test_ctrl_c_saves_what_was_computed(tmp_path: Path) -> None:
    out = tmp_path / "interrupted"
    cmd = [
        sys.executable,
        "-u",
        "-m",
        "rollerrig.cli",
        "run",
        "scenario1_hunting",
        "--out",
        str(out),
        "--quiet",
        "--no-plots",
        # a line long enough for the whole 600 s at 69 m/s: the run must still be running at the
        # Ctrl-C, not stopped by the train leaving the default 10 km line (145 s, which the 2D
        # run with the compiled tick can simulate within the 3 s)
        *_sets(["backend=2d", "duration=600", "metrics.window=[0.0, 600.0]", "hil.line.length=100000"]),
    ]
    proc = subprocess.Popen(
        cmd,
        cwd=ROOT,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        preexec_fn=ctrl_c_as_in_a_terminal,
    )
    assert proc.stdout.readline().startswith("rollerrig: scenario1_hunting")  # loaded, now building
    time.sleep(3.0)
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 1
    assert "interrupted" in err and "saved" in err
    m = json.loads((out / "metrics.json").read_text())
    assert m["status"].startswith("failed: interrupted")
    _, data = read_csv(out / "timeseries.csv")
    assert 100 < data.shape[0] < 600_000
    assert m["torque_mean_full"] is not None  # the window [0, 600] holds the samples so far


def test_dashboard_subcommand_reaches_the_dashboard(capsys) -> None:
    with pytest.raises(SystemExit) as exc:
        main(["dashboard", "--help"])
    assert exc.value.code == 0
    out = capsys.readouterr().out
    assert "rollerrig dashboard" in out and "--port" in out
    # a bad scenario for the dashboard: one message, exit 2, no server left running
    with pytest.raises(SystemExit) as exc:
        main(["dashboard", "no_such_scenario", "--port", "0"])
    assert exc.value.code == 2
    assert "no_such_scenario" in capsys.readouterr().err
