"""The dashboard's Devices tab (:mod:`rollerrig.dashboard.devices_view`), against independent computations.

* :func:`describe` gives the expected text (written out here) for ideal devices, with and without
  measurement noise, for the default realistic devices and for changed ones (instantaneous drive,
  no ripple, exact encoder, latency);
* the plotted encoder error is the measured - true roller speed computed here from the very
  history rows: every row when the window is short, and min/max of the per-tick difference (not
  the difference of the two channels' extremes, which differ) when decimated;
* switching the drive dropdown plots that drive's channels and titles (each channel of the
  synthetic history holds its own values, so a wrong column shows);
* a new scenario (the Run tab's scenario picker) updates the description of the running
  dashboard.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
import viser

from rollerrig.dashboard.app import serve
from rollerrig.dashboard.devices_view import (
    CHANNELS,
    DEFAULT_DRIVE,
    DRIVES,
    DevicesView,
    describe,
    speed_error_data,
)
from rollerrig.dashboard.history import SignalHistory, minmax_decimate
from rollerrig.rig_model.config import DevicesConfig, DriveConfig, EncoderConfig, RollerDriveConfig
from rollerrig.scenario import SCENARIO_DIR

DT = 1e-3
SECONDS = 3.0
WINDOW_S = 2.0
N_ROWS = int(round(SECONDS / DT))
SMOKE = SCENARIO_DIR / "scenario2_imbalance_filter_smoke.toml"


def synthetic_signals() -> dict[str, np.ndarray]:
    """``SECONDS`` of the Devices channels at every tick, four wheelsets, each column its own:
    torques ``k + offset`` distinct per signal and wheelset, a true roller speed with a slow ramp
    and the measured one with a spike of +0.5 rad/s at tick 1300 only (where the true speed is not
    at its window maximum)."""
    k = np.arange(N_ROWS, dtype=float)
    t = k * DT
    ws = np.arange(4, dtype=float)
    true = 150.0 + 2.0 * t[:, None] + 0.1 * ws + 0.01 * np.sin(40.0 * t)[:, None]
    rng = np.random.default_rng(5)
    measured = true + 1e-3 * rng.standard_normal(true.shape)
    measured[1300] += 0.5
    return {
        "time": t,
        "roller_torque_scaled": 0.001 * k[:, None] + ws,
        "roller_torque_delivered_scaled": 0.001 * k[:, None] + ws + 10.0,
        "torque_real_full": 1000.0 * (k[:, None] + ws + 20.0),
        "motor_torque_delivered_full": 1000.0 * (k[:, None] + ws + 30.0),
        "roller_speed_rig": true,
        "roller_speed_measured": measured,
    }


@pytest.fixture
def history() -> tuple[SignalHistory, dict[str, np.ndarray]]:
    signals = synthetic_signals()
    h = SignalHistory(CHANNELS, seconds=10.0, dt=DT)
    h.extend(0, signals)
    return h, signals


@pytest.fixture(scope="module")
def server():
    s = viser.ViserServer(host="127.0.0.1", port=0, verbose=False)
    yield s
    s.stop()


def in_window(signals: dict[str, np.ndarray], window: float) -> np.ndarray:
    """Rows of the last ``window`` seconds: time >= t_last - window (to rounding)."""
    t = signals["time"]
    return t >= t[-1] - window - 1e-9


# ------------------------------------------------------------------------------------ describe
def test_describe_ideal_devices() -> None:
    ideal = DevicesConfig()
    assert describe(ideal, DT, noise=False) == (
        '**Ideal devices** (`[devices] kind = "ideal"`): every torque acts as commanded '
        "(delivered = commanded) and the encoders are exact (measured = true speed): the curves coincide."
    )
    noisy = describe(ideal, DT, noise=True)
    assert "(measured = true speed plus the measurement noise of `[disturbances.noise]`)" in noisy


def test_describe_default_realistic_devices() -> None:
    q_over_dt = 2.0 * math.pi / 2**24 / DT  # one count per tick [rad/s]
    assert f"{q_over_dt:.2g}" == "0.00037"
    assert describe(DevicesConfig(kind="realistic"), DT, noise=False) == (
        "**Realistic devices** on wheelsets 1-2 (the MDM rig). "
        "Roller drives: bandwidth 1000 Hz, dead time 1 tick(s) = 1 ms, ripple 1 % x 6/rev. "
        "Bogie motors: bandwidth 1000 Hz, dead time 1 tick(s) = 1 ms, ripple 1 % x 6/rev. "
        "Encoder 16777216 counts/rev (one count per tick: q/dt = 0.00037 rad/s), "
        "latency 0 tick(s) = 0 ms."
    )


def test_describe_changed_realistic_devices() -> None:
    devices = DevicesConfig(
        kind="realistic",
        roller=RollerDriveConfig(bandwidth_hz=None, dead_time_ticks=0, ripple_relative=0.0),
        bogie=DriveConfig(bandwidth_hz=250.0, dead_time_ticks=3, ripple_relative=0.02, ripple_order=12),
        encoder=EncoderConfig(counts_per_rev=None),
        latency_ticks=2,
    )
    assert describe(devices, 5e-4, noise=True) == (
        "**Realistic devices** on wheelsets 1-2 (the MDM rig). "
        "Roller drives: instantaneous, dead time 0 tick(s) = 0 ms. "
        "Bogie motors: bandwidth 250 Hz, dead time 3 tick(s) = 1.5 ms, ripple 2 % x 12/rev. "
        "Exact encoder, latency 2 tick(s) = 1 ms plus the measurement noise of `[disturbances.noise]`."
    )


# ---------------------------------------------------------------------------- encoder error
@pytest.mark.parametrize("drive", ["front roller drive", "rear bogie motor"])
def test_encoder_error_is_measured_minus_true_at_every_tick(history, drive: str) -> None:
    h, signals = history
    ws = DRIVES[drive][1]
    keep = in_window(signals, WINDOW_S)
    expected = signals["roller_speed_measured"][keep, ws] - signals["roller_speed_rig"][keep, ws]
    t, error = speed_error_data(h, drive, WINDOW_S, max_points=10 * N_ROWS)  # no decimation
    assert t == pytest.approx(signals["time"][keep], abs=1e-12)
    assert error == pytest.approx(expected, abs=1e-12)


def test_decimated_encoder_error_is_the_decimated_difference(history) -> None:
    """Decimated, the plot is the min/max of the per-tick difference: its spike is kept, and it is
    not the difference of the two channels' extremes."""
    h, signals = history
    keep = in_window(signals, WINDOW_S)
    diff = signals["roller_speed_measured"][keep, 0] - signals["roller_speed_rig"][keep, 0]
    first = int(np.argmax(keep))  # absolute index of the window's first row (the history's 0 is row 0)
    t_expected, e_expected = minmax_decimate(signals["time"][keep], diff[:, None], 100, first)
    t, error = speed_error_data(h, DEFAULT_DRIVE, WINDOW_S, max_points=100)
    assert len(t) <= 102 and t == pytest.approx(t_expected, abs=1e-12)
    assert error == pytest.approx(e_expected[:, 0], abs=1e-12)
    assert error.max() == pytest.approx(diff.max(), abs=1e-12) and diff.max() > 0.4  # the spike
    extremes = signals["roller_speed_measured"][keep, 0].max() - signals["roller_speed_rig"][keep, 0].max()
    assert abs(extremes - diff.max()) > 0.1


def test_encoder_error_before_the_first_tick_is_the_placeholder() -> None:
    empty = SignalHistory(CHANNELS, seconds=10.0, dt=DT)
    t, error = speed_error_data(empty, DEFAULT_DRIVE, WINDOW_S)
    assert list(t) == [0.0, WINDOW_S] and list(error) == [0.0, 0.0]


# ------------------------------------------------------------------------------- the view
def test_the_drive_dropdown_switches_the_plotted_channels(server, history) -> None:
    h, signals = history
    keep = in_window(signals, WINDOW_S)
    view = DevicesView(server.gui, DevicesConfig(kind="realistic"), DT, False, WINDOW_S)
    assert view.drive.value == DEFAULT_DRIVE == "front roller drive"
    view.update(h, WINDOW_S)  # 2001 rows, min/max-decimated: the maxima (at the end) are kept
    torque = view.torque.data
    assert "front roller drive" in view.torque.title and "rig scale" in view.torque.title
    assert max(torque[1]) == pytest.approx(signals["roller_torque_scaled"][keep, 0].max())
    assert max(torque[2]) == pytest.approx(signals["roller_torque_delivered_scaled"][keep, 0].max())
    assert "wheelset 1" in view.speed.title
    assert max(view.speed.data[1]) == pytest.approx(signals["roller_speed_measured"][keep, 0].max())

    view.drive.value = "rear bogie motor"
    view.update(h, WINDOW_S)
    torque = view.torque.data
    assert "rear bogie motor" in view.torque.title and "kN m, full scale" in view.torque.title
    assert max(torque[1]) == pytest.approx(1e-3 * signals["torque_real_full"][keep, 1].max())
    assert max(torque[2]) == pytest.approx(1e-3 * signals["motor_torque_delivered_full"][keep, 1].max())
    assert "wheelset 2" in view.speed.title and "wheelset 2" in view.speed_error.title
    assert max(view.speed.data[1]) == pytest.approx(signals["roller_speed_measured"][keep, 1].max())
    assert max(view.speed.data[2]) == pytest.approx(signals["roller_speed_rig"][keep, 1].max())
    diff = signals["roller_speed_measured"][keep, 1] - signals["roller_speed_rig"][keep, 1]
    assert max(view.speed_error.data[1]) == pytest.approx(diff.max(), abs=1e-12)


def test_set_config_describes_the_new_devices(server) -> None:
    view = DevicesView(server.gui, DevicesConfig(), DT, False, WINDOW_S)
    assert view.text.content.startswith("**Ideal devices**")
    realistic = DevicesConfig(kind="realistic", latency_ticks=3)
    view.set_config(realistic, DT, True)
    assert view.text.content == describe(realistic, DT, True)
    assert "latency 3 tick(s) = 3 ms" in view.text.content


def test_a_new_scenario_updates_the_devices_tab(tmp_path: Path) -> None:
    text = SMOKE.read_text()
    assert "[devices]" not in text  # ideal by default
    (tmp_path / "ideal.toml").write_text(text)
    (tmp_path / "realistic.toml").write_text(f'{text}\n[devices]\nkind = "realistic"\nlatency_ticks = 2\n')
    server, dash = serve(tmp_path / "ideal.toml", port=0, block=False, overrides=['backend="2d"'])
    try:
        assert dash.devices.text.content.startswith("**Ideal devices**")
        dash.controls.load_scenario("realistic.toml")
        c = dash.state.scenario.config
        assert c.devices.kind == "realistic"
        assert dash.devices.text.content == describe(c.devices, c.hil.dt, c.disturbances.noise.enabled)
        assert "latency 2 tick(s) = 2 ms" in dash.devices.text.content
    finally:
        dash.close()
        server.stop()
