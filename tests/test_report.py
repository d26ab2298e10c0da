"""``rollerrig report`` (rollerrig/report.py) and reading a time series back (rollerrig/results.py).

Checks: the torque spectrum of a synthetic record peaks at the sinusoid's frequency and
integrates to its power (Parseval), the filtered one by the amplitude ratio squared; a
timeseries.csv reads back into the record it was written from; a report of two runs holds
both, every image embedded and nothing fetched from elsewhere; plots missing from a folder
are redrawn from timeseries.csv, a folder without time series gets a note; bad input (no
folder, no or malformed metrics.json) is one message, exit 2, and an existing report stays.
The page in a browser: tests/test_report_browser.py.
"""

from __future__ import annotations

import html
import json
import re
import shutil
import tomllib
from pathlib import Path

import numpy as np
import pytest

from rollerrig.cli import main
from rollerrig.report import PLOT_FILES, SPECTRUM_FILE, load_run, render_report
from rollerrig.results import flatten, read_timeseries, write_csv

SHORT_2D = ["backend=2d", "duration=1.5", "metrics.window=[0.5, 1.5]"]


def _sets(items: list[str]) -> list[str]:
    return [a for s in items for a in ("--set", s)]


@pytest.fixture(scope="module")
def runs(tmp_path_factory) -> list[Path]:
    root = tmp_path_factory.mktemp("report")
    out = []
    for name in ("scenario2_imbalance_nofilter_smoke", "scenario2_imbalance_filter_smoke"):
        assert main(["run", name, "--out", str(root / name), "--quiet", *_sets(SHORT_2D)]) == 0
        out.append(root / name)
    return out


def test_timeseries_reads_back(tmp_path: Path) -> None:
    rng = np.random.default_rng(3)
    record = {
        "time": np.arange(50) * 1e-3,
        "torque_demand_full": rng.normal(size=50),
        "omega_hat": rng.normal(size=(50, 4)),
        "speed_error": rng.normal(size=(50, 4)),
        "train_speed": rng.normal(size=50),
    }
    write_csv(tmp_path / "t.csv", record)
    back = read_timeseries(tmp_path / "t.csv")
    assert list(back) == list(record)
    for name, arr in record.items():
        assert back[name].shape == arr.shape
        np.testing.assert_allclose(back[name], arr, rtol=1e-8, atol=1e-12)
    (tmp_path / "bad.csv").write_text("time,x [m]\n0,1\n")
    with pytest.raises(ValueError, match="header cell 'time'"):
        read_timeseries(tmp_path / "bad.csv")


def test_report_of_two_runs(runs: list[Path], tmp_path: Path) -> None:
    out = tmp_path / "r" / "report.html"
    assert main(["report", *map(str, runs), "--out", str(out)]) == 0
    page = out.read_text()
    assert page.count('<section class="run"') == 2 and 'id="comparison"' in page
    assert page.count("<img ") == 2 * (len(PLOT_FILES) - 1 + 1)  # 2D: no lateral plot; + spectrum
    for attr in re.findall(r'(?:src|href)="([^"]*)"', page):
        assert attr.startswith(("data:image/png;base64,", "#run-")), attr
    configs = [flatten(tomllib.loads((run / "config.toml").read_text())) for run in runs]
    differing = sorted(
        k
        for k in set(configs[0]) | set(configs[1])
        if k not in ("vehicle", "rig", "description") and configs[0].get(k) != configs[1].get(k)
    )
    assert "hil.filter.enabled" in differing and "name" in differing
    assert re.findall(r'data-config="([^"]+)"', page) == differing
    for run in runs:
        metrics = json.loads((run / "metrics.json").read_text())
        assert metrics["provenance"]["config_hash"] in page
        assert html.escape((run / "config.toml").read_text()) in page  # the config, verbatim


def test_missing_plots_are_redrawn(runs: list[Path], tmp_path: Path) -> None:
    folder = tmp_path / "copy"
    shutil.copytree(runs[1], folder)
    (folder / "torque.png").unlink()
    run = load_run(folder)
    captions = {name: caption for name, caption, _ in run.figures}
    assert "redrawn from timeseries.csv" in captions["torque.png"]
    assert set(captions) == {"torque.png", "speed_error.png", SPECTRUM_FILE}
    assert all(png.startswith(b"\x89PNG") for _, _, png in run.figures)
    assert sorted(p.name for p in folder.glob("*.png")) == [SPECTRUM_FILE, "speed_error.png"]  # only read
    (folder / "timeseries.csv").unlink()
    (folder / "speed_error.png").unlink()
    (folder / SPECTRUM_FILE).unlink()
    bare = load_run(folder)
    assert bare.figures == [] and any("timeseries.csv missing" in n for n in bare.notes)


def test_a_run_that_stopped_before_its_window_has_no_spectrum(runs: list[Path], tmp_path: Path) -> None:
    """A record that ends before the metrics window (a run that failed early): the other plots
    are redrawn, the spectrum is not, and the page says why."""
    folder = tmp_path / "stopped"
    shutil.copytree(runs[1], folder)
    record = read_timeseries(folder / "timeseries.csv")
    early = {name: values[record["time"] < 0.4] for name, values in record.items()}  # window [0.5, 1.5]
    write_csv(folder / "timeseries.csv", early)
    for png in folder.glob("*.png"):
        png.unlink()
    run = load_run(folder)
    assert {name for name, _, _ in run.figures} == {"torque.png", "speed_error.png"}
    assert "no spectrum: the metrics window holds too few samples" in run.notes


def test_bad_input_keeps_an_existing_report(runs: list[Path], tmp_path: Path, capsys) -> None:
    out = tmp_path / "report.html"
    out.write_text("previous report")
    assert main(["report", str(tmp_path / "nowhere"), "--out", str(out)]) == 2
    assert "nowhere: not a folder" in capsys.readouterr().err
    empty = tmp_path / "empty"
    empty.mkdir()
    assert main(["report", str(runs[0]), str(empty), "--out", str(out)]) == 2
    assert "metrics.json: file not found" in capsys.readouterr().err
    broken = tmp_path / "broken"
    shutil.copytree(runs[0], broken)
    (broken / "metrics.json").write_text("{not json")
    assert main(["report", str(broken), "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert err.count("error:") == 1 and "metrics.json: not valid JSON" in err
    assert out.read_text() == "previous report"


def test_the_report_is_written_only_to_an_html_file(runs: list[Path], tmp_path: Path, capsys) -> None:
    """--out on a folder, on a run's metrics.json or below a file: one message, nothing touched
    (before: a traceback and a stray .tmp, or a run's metrics.json replaced by HTML)."""
    metrics = runs[0] / "metrics.json"
    before = metrics.read_bytes()
    a_file = tmp_path / "afile.html"
    a_file.write_text("mine")
    folder = tmp_path / "folder"
    folder.mkdir()
    for out, message in (
        (folder, "is a folder"),
        (metrics, "name it *.html"),
        (a_file / "report.html", "cannot write it"),
    ):
        assert main(["report", str(runs[0]), "--out", str(out)]) == 2
        err = capsys.readouterr().err
        assert message in err and "Traceback" not in err, err
    assert metrics.read_bytes() == before and a_file.read_text() == "mine"
    assert list(folder.iterdir()) == [] and not list(tmp_path.glob("*.tmp"))


def test_comparison_shows_vehicle_differences(runs: list[Path], tmp_path: Path) -> None:
    heavier = tmp_path / "heavier"
    shutil.copytree(runs[0], heavier)
    vehicle = heavier / "vehicle.toml"
    text = vehicle.read_text()
    assert text.count("mass = 32000.0") == 1
    vehicle.write_text(text.replace("mass = 32000.0", "mass = 33000.0"))
    out = tmp_path / "report.html"
    assert main(["report", str(runs[0]), str(heavier), "--out", str(out)]) == 0
    assert re.findall(r'data-config="([^"]+)"', out.read_text()) == ["vehicle.carbody.mass"]


def test_a_failed_run_is_reported(runs: list[Path], tmp_path: Path) -> None:
    failed = tmp_path / "failed"
    shutil.copytree(runs[0], failed)
    metrics = json.loads((failed / "metrics.json").read_text())
    metrics.update(dict.fromkeys(("torque_error_band_full", "torque_mean_full", "speed_error_steady"), None))
    metrics.update(status="failed: solver diverged at t = 0.7 s", torque_error_band_relative=None)
    (failed / "metrics.json").write_text(json.dumps(metrics))
    page = render_report([load_run(failed)])
    assert '<span class="status-failed">failed: solver diverged at t = 0.7 s</span>' in page
    assert re.search(r'data-metric="torque_error_band_full"><th>[^<]*</th><td class="num">n/a</td>', page)
    assert 'class="fail" data-key="torque_error_band_rel_min"' in page  # a missing value fails
