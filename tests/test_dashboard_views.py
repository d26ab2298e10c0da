"""Spectrum and compare data of the dashboard, against independent computations.

Spectrum: a synthetic torque with a sinusoid at the imposed rotation frequency on a ramp: the
PSD is scipy's Welch estimate of the same samples, its peak sits at the rotation frequency and
holds the sinusoid's power A^2 / 2 (Parseval), and the filtered torque (sinusoid removed) has no
peak there. Compare: a results folder written by ``rollerrig run`` (2D backend, no filter) as
the reference of a run with the filter: the reference error is the CSV's C_hat - C_s at the very
same times, the bands are the 0.95 quantiles of |error| over the common samples.
"""

from __future__ import annotations

import csv
import math
from pathlib import Path

import numpy as np
import pytest
from scipy import signal

from rollerrig.cli import main as rollerrig_main
from rollerrig.dashboard.compare import (
    CHANNELS,
    PREVIOUS_RUN,
    load_results,
    overlay,
    reference_from_history,
    results_folders,
    symmetric_range,
)
from rollerrig.dashboard.history import SignalHistory
from rollerrig.dashboard.spectrum import CHANNELS as SPECTRUM_CHANNELS
from rollerrig.dashboard.spectrum import (
    F_MAX_HZ,
    SpectrumView,
    decade_range,
    history_spectrum,
    torque_spectrum,
)
from rollerrig.rig_model.base.config import ConfigError
from rollerrig.scenario import SCENARIO_DIR, load_scenario
from rollerrig.simulation import HilSimulation

F_ROT = 23.7  # Hz, not on the 1 Hz grid
AMPLITUDE = 150.0  # N m


def synthetic(seconds: float = 4.0, dt: float = 1e-3):
    rng = np.random.default_rng(7)
    t = np.arange(int(round(seconds / dt))) * dt
    slow = 2000.0 + 300.0 * t + 20.0 * rng.normal(size=t.size)
    ripple = AMPLITUDE * np.sin(2 * math.pi * F_ROT * t + 0.4)
    omega = np.full(t.size, 2 * math.pi * F_ROT)
    return t, slow + ripple, slow, omega


def test_spectrum_peak_at_the_rotation_frequency_against_welch() -> None:
    t, estimated, filtered, omega = synthetic()
    s = torque_spectrum(t, estimated, filtered, omega)
    f, p = signal.welch(estimated, fs=1000.0, nperseg=1000, detrend="linear")
    keep = f <= F_MAX_HZ
    assert s.frequency == pytest.approx(f[keep])
    assert s.psd_estimated == pytest.approx(p[keep], rel=1e-9)
    assert s.rotation_hz == pytest.approx(F_ROT)
    k = int(np.argmax(s.psd_estimated))
    assert abs(s.frequency[k] - F_ROT) <= 0.5  # the grid point nearest to 23.7 Hz
    # Parseval: the peak (+-3 bins, Hann leakage) holds the sinusoid's power A^2 / 2
    df = s.frequency[1] - s.frequency[0]
    power = float(np.sum(s.psd_estimated[k - 3 : k + 4]) * df)
    assert power == pytest.approx(AMPLITUDE**2 / 2, rel=0.05)
    assert s.psd_filtered[k] < 1e-3 * s.psd_estimated[k]


def test_spectrum_from_the_history_and_its_plot_data() -> None:
    t, estimated, filtered, omega = synthetic(6.0)
    history = SignalHistory(SPECTRUM_CHANNELS, seconds=10.0, dt=1e-3)
    signals = {
        "time": t,
        "torque_estimated_full": estimated[:, None],
        "torque_filtered_full": filtered[:, None],
        "omega_hat": omega[:, None],
    }
    history.extend(0, signals)
    s = history_spectrum(history, seconds=4.0)
    direct = torque_spectrum(t[-4001:], estimated[-4001:], filtered[-4001:], omega[-4001:])
    assert s.seconds == pytest.approx(4.0) and s.psd_estimated == pytest.approx(direct.psd_estimated)
    f, est, filt, band, marker = SpectrumView.plot_data(s, (22.0, 25.0))
    inside = (f >= 22.0) & (f <= 25.0)
    assert band[inside] == pytest.approx(est[inside]) and np.all(np.isnan(band[~inside]))
    k = int(np.nanargmax(marker))
    assert abs(f[k] - F_ROT) <= 0.5 and np.sum(np.isfinite(marker)) == 1
    lo, hi = decade_range(est, filt)
    assert lo <= np.min(filt) and hi >= np.max(est) and math.log10(lo).is_integer()
    # too little data: an empty spectrum and a two-point placeholder, never a degenerate x range
    empty = torque_spectrum(t[:8], estimated[:8], filtered[:8], omega[:8])
    assert empty.seconds == 0.0 and len(SpectrumView.plot_data(empty, None)[0]) == 2


@pytest.fixture(scope="module")
def nofilter_results(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("results") / "nofilter"
    code = rollerrig_main(
        [
            "run",
            "scenario2_imbalance_nofilter_smoke",
            "--out",
            str(out),
            "--set",
            'backend="2d"',
            "--quiet",
            "--no-plots",
        ]
    )
    assert code == 0
    return out


def read_error(folder: Path) -> tuple[np.ndarray, np.ndarray]:
    """C_hat - C_s of the front wheelset, read with the csv module (not the code under test)."""
    with (folder / "timeseries.csv").open() as fh:
        reader = csv.DictReader(fh)
        rows = [
            (
                float(r["time [s]"]),
                float(r["torque_filtered_full_1 [N m]"]) - float(r["torque_real_full_1 [N m]"]),
            )
            for r in reader
        ]
    t, e = np.array(rows).T
    return t, e


def test_compare_overlays_a_saved_run_aligned_in_time(nofilter_results: Path) -> None:
    ref = load_results(nofilter_results)
    t_csv, e_csv = read_error(nofilter_results)
    assert ref.time == pytest.approx(t_csv) and ref.error_full == pytest.approx(e_csv, abs=1e-3)
    assert results_folders(nofilter_results.parent) == [nofilter_results]
    # the current run: the same scenario with the filter, 2D, its last 1.5 s
    sim = HilSimulation(
        load_scenario(SCENARIO_DIR / "scenario2_imbalance_filter_smoke.toml", ['backend="2d"'])
    )
    sim.advance(2.0)
    history = SignalHistory(CHANNELS, seconds=1.5, dt=sim.dt)
    history.extend(*sim.record_since(0))
    time, values = history.window(1.5, CHANNELS)
    current = values[:, 0] - values[:, 1]
    result = overlay(time, current, ref, max_points=10_000)  # no decimation: compare sample by sample
    same = np.rint(time / sim.dt).astype(int)  # row k of timeseries.csv is tick k
    assert t_csv[same] == pytest.approx(time)  # both runs tick at the same times
    assert result.reference == pytest.approx(e_csv[same], abs=1e-3)
    assert result.current == pytest.approx(current)
    assert result.band_current == pytest.approx(np.quantile(np.abs(current), 0.95))
    assert result.band_reference == pytest.approx(np.quantile(np.abs(e_csv[same]), 0.95), rel=1e-6)
    assert result.band_reference > result.band_current  # the filter removes the imbalance ripple
    decimated = overlay(time, current, ref)
    assert len(decimated.time) <= 500 and decimated.band_reference == pytest.approx(result.band_reference)
    lo, hi = symmetric_range(decimated.current, decimated.reference)
    assert lo == -hi and hi >= np.nanmax(np.abs(decimated.reference))
    # the previous dashboard run as reference: the history's own error
    prev = reference_from_history(history)
    assert prev is not None and prev.label == PREVIOUS_RUN and prev.error_full == pytest.approx(current)


def test_bad_reference_folders_give_one_message(tmp_path: Path) -> None:
    with pytest.raises(ConfigError, match="no timeseries.csv"):
        load_results(tmp_path / "missing")
    (tmp_path / "timeseries.csv").write_text("time [s],omega_hat_1 [rad/s]\n0.0,1.0\n0.001,1.0\n")
    with pytest.raises(ConfigError, match=r"lacks the column\(s\) torque_filtered_full_1"):
        load_results(tmp_path)
    (tmp_path / "timeseries.csv").write_text("time [s],torque_filtered_full_1 [N m]\n0.0,x\n")
    with pytest.raises(ConfigError, match="not a readable timeseries.csv"):
        load_results(tmp_path)
