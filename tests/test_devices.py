"""The rig's drives and sensors as devices (issue 20, ``docs/devices.md``), against closed forms.

* a drive's step and frequency response: the first-order current loop's time constant
  ``1 / (2 pi f_bw)``, its -3 dB gain and 45 degree lag at ``f_bw``, and the dead time;
* the torque and torque-rate limits hold (and bind);
* the ripple is ``A sin(m theta)`` of the motor angle;
* an encoder of N counts gives ``floor(theta / q) q`` exactly, its differenced speed the
  quantisation noise ``sqrt(2) q / (sqrt(12) dt)`` of uncorrelated uniform errors and never more
  than ``q / dt`` off;
* the load cell's first-order step ``1 - exp(-2 pi f t)`` and its quantisation step;
* the acquisition latency shifts every channel by exactly n ticks;
* ideal devices (a bypass, no device objects): the whole record and the metrics of a 2D and a 3D
  smoke run bit for bit those of a run through realistic devices at their neutral point
  (:data:`NEUTRAL_DEVICES`); a default realistic run differs (the comparison can fail);
* the record (``device_truth``): with ideal devices the delivered torques are the commands and
  the measured roller speeds the true ones (2D); through drives of one tick of dead time only and
  an exact encoder read one tick late, on wheelsets 1-2 the delivered torque is the previous
  tick's command and the measured speed the previous tick's true one, on wheelsets 3-4 (no
  devices) they are the command and the true speed (2D and 3D).
"""

from __future__ import annotations

import json
import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from rollerrig.rig_model.config import (
    DevicesConfig,
    DriveConfig,
    EncoderConfig,
    ForceSensorConfig,
    SensorNoiseConfig,
)
from rollerrig.rig_model.devices import Drive
from rollerrig.rig_model.sensors import Sensors
from rollerrig.rig_model.sensors.devices import Encoder, ForceSensor
from rollerrig.scenario import load_scenario
from rollerrig.simulation import HilSimulation

HERE = Path(__file__).resolve().parent
REPO = HERE.parent


def _plain(**kw: object) -> DriveConfig:
    """A drive with nothing but what ``kw`` sets (no lag, dead time, limits or ripple)."""
    base = {"bandwidth_hz": None, "dead_time_ticks": 0, "ripple_relative": 0.0}
    return DriveConfig(**(base | kw))


# ------------------------------------------------------------------------------------ drives
def test_drive_step_response_has_the_bandwidth_and_dead_time() -> None:
    dt, f_bw, n_dead = 1e-5, 1000.0, 10
    drive = Drive(_plain(bandwidth_hz=f_bw, dead_time_ticks=n_dead), dt)
    out = np.array([drive.step(1.0, 0.0) for _ in range(3000)])
    first = int(np.argmax(out > 0.0))
    assert first == n_dead and np.all(out[:first] == 0.0)  # dead time: exactly n ticks
    # each value is the mean over its tick [k dt, (k + 1) dt]: 63.2 % is crossed at the mean's
    # tick centre, interpolated linearly
    centres = (np.arange(out.size) + 0.5) * dt
    t63 = float(np.interp(1.0 - math.exp(-1.0), out[first:], centres[first:]))
    tau = 1.0 / (2.0 * math.pi * f_bw)
    assert t63 - n_dead * dt == pytest.approx(tau, rel=0.05)
    assert out[-1] == pytest.approx(1.0, abs=1e-12)


def test_drive_gain_and_phase_at_its_bandwidth() -> None:
    """A sine command at f_bw: gain 1/sqrt(2) and lag 45 degrees + the dead time (first order)."""
    dt, f_bw, n_dead = 1e-6, 1000.0, 50
    drive = Drive(_plain(bandwidth_hz=f_bw, dead_time_ticks=n_dead), dt)
    t = np.arange(20000) * dt  # 20 periods
    out = np.array([drive.step(math.sin(2.0 * math.pi * f_bw * tk), 0.0) for tk in t])
    last = slice(10000, None)  # the last 10 periods, steady state
    centres = t[last] + 0.5 * dt
    phasor = 2.0 * np.mean(out[last] * np.exp(-2j * math.pi * f_bw * centres))  # of the sine
    gain, lag = abs(phasor), -np.angle(phasor / -1j)  # sin = Im e^{iwt}: phasor -i at no lag
    assert gain == pytest.approx(1.0 / math.sqrt(2.0), rel=0.05)
    assert lag == pytest.approx(math.pi / 4.0 + 2.0 * math.pi * f_bw * n_dead * dt, rel=0.05)


def test_drive_torque_and_rate_limits_hold_and_bind() -> None:
    dt, limit, rate = 1e-3, 5.0, 1000.0
    drive = Drive(_plain(bandwidth_hz=1000.0, torque_rate_limit_scaled=rate, dead_time_ticks=1), dt, limit)
    commands = np.random.default_rng(3).uniform(-2.0 * limit, 2.0 * limit, 5000)
    out = np.array([drive.step(c, 0.0) for c in commands])
    steps = np.abs(np.diff(out))
    assert np.max(np.abs(out)) <= limit * (1.0 + 1e-12)
    assert np.max(steps) <= rate * dt * (1.0 + 1e-12)
    assert np.max(steps) > 0.9 * rate * dt and np.max(np.abs(out)) > 0.9 * limit  # both bind
    # a config limit overrides the rig's
    assert Drive(_plain(torque_limit_scaled=2.0), dt, limit).step(10.0, 0.0) == 2.0


def test_drive_ripple_is_locked_to_the_motor_angle() -> None:
    drive = Drive(_plain(ripple_relative=0.02, ripple_order=6), 1e-3)
    angles = np.linspace(-20.0, 0.0, 101)
    out = np.array([drive.step(3.0, a) for a in angles])
    np.testing.assert_allclose(out, 3.0 * (1.0 + 0.02 * np.sin(6.0 * angles)), rtol=1e-15)


# ----------------------------------------------------------------------------------- sensors
def test_encoder_angle_is_exactly_quantised_and_its_speed_has_the_quantisation_noise() -> None:
    counts, dt, n = 1000, 1e-3, 200_000
    q = 2.0 * math.pi / counts
    rng = np.random.default_rng(7)
    # -150 rad/s plus a jitter of many counts per tick: the quantisation errors are uncorrelated
    angle = -150.0 * dt * np.arange(n) + rng.normal(0.0, 20.0 * q, n)
    encoder = Encoder(EncoderConfig(counts_per_rev=counts), dt)
    read = np.array([encoder.read(k * dt, a, -150.0) for k, a in enumerate(angle)])
    np.testing.assert_array_equal(read[:, 0], np.floor(angle / q) * q)
    speed_error = read[1:, 1] - np.diff(angle) / dt  # against the exact difference of the angle
    assert np.max(np.abs(speed_error)) < q / dt
    assert np.std(speed_error) == pytest.approx(math.sqrt(2.0) * q / (math.sqrt(12.0) * dt), rel=0.01)
    assert np.std(angle - read[:, 0]) == pytest.approx(q / math.sqrt(12.0), rel=0.01)


def test_load_cell_bandwidth_and_resolution() -> None:
    dt, f = 1e-3, 100.0
    cell = ForceSensor(ForceSensorConfig(bandwidth_hz=f, resolution_scaled=None), dt)
    out = np.array([cell.read(0.0)] + [cell.read(1.0) for _ in range(50)])
    k = np.arange(51)
    np.testing.assert_allclose(out, 1.0 - np.exp(-2.0 * math.pi * f * dt * k), rtol=1e-12, atol=1e-15)
    fine = ForceSensor(ForceSensorConfig(bandwidth_hz=None, resolution_scaled=0.01), dt)
    values = np.random.default_rng(1).uniform(-5.0, 5.0, 1000)
    read = np.array([fine.read(v) for v in values])
    np.testing.assert_allclose(read, 0.01 * np.round(values / 0.01), rtol=0, atol=1e-15)
    assert np.max(np.abs(read - values)) <= 0.005 + 1e-12


@pytest.mark.parametrize("latency", [1, 3])
def test_latency_shifts_every_channel_by_exactly_n_ticks(latency: int) -> None:
    dt = 1e-3
    devices = DevicesConfig(kind="realistic")
    now = Sensors(SensorNoiseConfig(), dt, 2, devices=devices)
    late = Sensors(SensorNoiseConfig(), dt, 2, devices=devices.model_copy(update={"latency_ticks": latency}))
    rng = np.random.default_rng(2)
    a, b = [], []
    for k in range(40):
        speed, force = rng.normal(-150.0, 1.0, 2), rng.normal(5.0, 1.0, 2)
        angle = -0.15 * k + rng.normal(0.0, 1e-3, 2)
        m0, m1 = now.read(k * dt, speed, angle, force), late.read(k * dt, speed, angle, force)
        a.append((m0.roller_speed, m0.roller_angle, m0.support_force))
        b.append((m1.roller_speed, m1.roller_angle, m1.support_force))
    a, b = np.array(a), np.array(b)
    np.testing.assert_array_equal(b[latency:], a[:-latency])
    np.testing.assert_array_equal(b[:latency], np.broadcast_to(a[0], b[:latency].shape))


def test_noise_adds_to_the_devices() -> None:
    """The noise owner is unchanged: devices + noise = devices + the noise's own samples."""
    dt, devices = 1e-3, DevicesConfig(kind="realistic")
    quiet = Sensors(SensorNoiseConfig(), dt, 1, devices=devices)
    noisy = Sensors(SensorNoiseConfig(enabled=True), dt, 1, devices=devices)
    from rollerrig.rig_model.sensors import MeasurementNoise

    reference = MeasurementNoise(SensorNoiseConfig(enabled=True), dt, seed=0)
    for k in range(30):
        args = (k * dt, [-150.0 + 0.01 * k], [-0.15 * k], [5.0 + 0.1 * k])
        m0, m1 = quiet.read(*args), noisy.read(*args)
        w_noise, f_noise = reference.step_values()
        assert m1.roller_speed[0] == m0.roller_speed[0] + w_noise
        assert m1.support_force[0] == m0.support_force[0] + f_noise
        assert m1.roller_angle == m0.roller_angle


# ----------------------------------------------------- ideal devices: the rig without devices
NEUTRAL_DEVICES = [
    'devices.kind="realistic"',
    *(
        f"devices.{drive}.{key}"
        for drive in ("roller", "bogie")
        for key in (
            "bandwidth_hz=none",
            "dead_time_ticks=0",
            "ripple_relative=0.0",
            "torque_rate_limit_scaled=none",
        )
    ),
    "devices.roller.motor_inertia=0.0",
    "devices.encoder.counts_per_rev=none",
    "devices.force_sensor.bandwidth_hz=none",
    "devices.force_sensor.resolution_scaled=none",
    "devices.latency_ticks=0",
]
"""Realistic devices, each at its neutral point: no lag, dead time, ripple, rate limit or rotor
inertia, exact encoders and load cells, no latency (``none``: None in a config). Every
reading and command then passes through the device code (the drives' limits, delay lines, lag
updates, the encoders and the load cells), which must give the rig's exact values."""


def _run(out: Path, scenario: str, overrides: list[str]) -> tuple[dict, dict]:
    done = subprocess.run(
        [sys.executable, str(HERE / "repro_run.py"), scenario, str(out), *overrides],
        cwd=out.parent, capture_output=True, text=True, timeout=1800,
    )  # fmt: skip
    assert done.returncode == 0, done.stderr[-3000:]
    record = dict(np.load(out))
    return record, json.loads(Path(f"{out}.json").read_text())["metrics"]


def _same_bits(a: dict, b: dict) -> bool:
    return sorted(a) == sorted(b) and all(a[k].tobytes() == b[k].tobytes() for k in a)


def _check_ideal(tmp_path: Path, scenario: str, overrides: list[str]) -> None:
    """Ideal devices (the bypass: no device objects) give bit for bit the run through neutral
    realistic devices, and the default realistic devices do not (the comparison can fail)."""
    ideal, ideal_metrics = _run(tmp_path / "ideal.npz", scenario, [*overrides, 'devices.kind="ideal"'])
    neutral, neutral_metrics = _run(tmp_path / "neutral.npz", scenario, [*overrides, *NEUTRAL_DEVICES])
    assert ideal_metrics["torque_error_band_full"] > 0.0
    assert _same_bits(ideal, neutral), [
        k for k in ideal if k not in neutral or ideal[k].tobytes() != neutral[k].tobytes()
    ]
    assert neutral_metrics == ideal_metrics
    real, real_metrics = _run(tmp_path / "real.npz", scenario, [*overrides, 'devices.kind="realistic"'])
    assert not _same_bits(ideal, real) and real_metrics != ideal_metrics


def test_neutral_devices_are_exact_and_the_encoder_of_no_counts_passes_through() -> None:
    dt = 1e-3
    drive = Drive(_plain(dead_time_ticks=0, torque_rate_limit_scaled=None), dt, 6.4)
    encoder = Encoder(EncoderConfig(counts_per_rev=None), dt)
    cell = ForceSensor(ForceSensorConfig(bandwidth_hz=None, resolution_scaled=None), dt)
    values = np.random.default_rng(11).uniform(-6.4, 6.4, 200)  # within the limit
    for k, v in enumerate(values):
        assert drive.step(float(v), 0.3 * k) == float(v)
        assert encoder.read(k * dt, 0.1 * v, v) == (0.1 * v, v)
        assert cell.read(float(v)) == float(v)


def test_ideal_devices_are_the_neutral_devices_2d(tmp_path: Path) -> None:
    _check_ideal(tmp_path, "scenario2_imbalance_filter_smoke", ["backend=2d"])


@pytest.mark.long
def test_ideal_devices_are_the_neutral_devices_3d(tmp_path: Path) -> None:
    _check_ideal(tmp_path, "scenario2_imbalance_filter_smoke", ["duration=0.6", "metrics.window=[0.3, 0.6]"])


def test_the_2d_rig_holds_what_its_drives_deliver() -> None:
    """Behind ``apply``: the held torques are the drives' outputs, the rotor adds to the roller."""
    from rollerrig.rig_model.base.rig import load_rig
    from rollerrig.rig_model.base.vehicle import load_vehicle
    from rollerrig.rig_model.virtual_rig import VirtualRigSet, VirtualRollerRigConfig

    rig, dt = load_rig("rigs/mdm_1to5.toml"), 1e-3
    devices = DevicesConfig(kind="realistic")
    vehicle = load_vehicle("vehicles/manchester_wagon.toml")
    rigs = VirtualRigSet(VirtualRollerRigConfig(), vehicle, rig, dt, 2, devices=devices)
    assert rigs.rigs[0].roller_inertia == rig.roller.spin_inertia + devices.roller.motor_inertia
    drives = [Drive(devices.roller, dt, rig.limits.roller_torque_full / rig.scaling.torque) for _ in range(2)]
    for k in range(20):
        angles = [r.roller_angle for r in rigs.rigs]
        rigs.apply([1.0, 100.0], [0.0, 0.0])  # 100 N m: beyond the rig's 6.4 N m limit
        assert rigs._roller == [d.step(u, a) for d, u, a in zip(drives, [1.0, 100.0], angles, strict=True)]
        rigs.advance((k + 1) * dt)
    assert max(abs(u) for u in rigs._roller) <= 6.4 * 1.02  # the limit times the 1 % ripple


# ------------------------------------------------------------------- the record of the devices
RECORD_RUN = ["disturbances.noise.enabled=false", "duration=2", "metrics.window=[1.0, 2.0]"]
"""A smoke run without measurement noise (the measured speed is then the encoder's alone)."""
SHIFT_DEVICES = [
    'devices.kind="realistic"',
    *(
        f"devices.{drive}.{key}"
        for drive in ("roller", "bogie")
        for key in ("bandwidth_hz=none", "ripple_relative=0.0", "torque_rate_limit_scaled=none")
    ),
    "devices.encoder.counts_per_rev=none",
    "devices.latency_ticks=1",
]
"""Drives of one tick of dead time only (the default) and an exact encoder one tick late."""


def _record(overrides: list[str], backend: str = "2d") -> dict[str, np.ndarray]:
    """The record of the first 0.8 s (the torque demand starts at 0.5 s) of :data:`RECORD_RUN`."""
    overrides = [f"backend={backend}", *RECORD_RUN, *overrides]
    sim = HilSimulation(load_scenario("scenario2_imbalance_filter_smoke", overrides))
    sim.advance(0.8)
    return sim.record()


def test_the_record_holds_the_ideal_devices_commands_and_true_speeds() -> None:
    rec = _record(['devices.kind="ideal"'])
    assert np.abs(rec["roller_torque_scaled"]).max() > 0.1 and np.abs(rec["torque_real_full"]).max() > 1e3
    assert np.array_equal(rec["roller_torque_delivered_scaled"], rec["roller_torque_scaled"])
    # recorded at full scale: C / phi_T * phi_T
    assert rec["motor_torque_delivered_full"] == pytest.approx(rec["torque_real_full"], rel=1e-12, abs=1e-9)
    assert np.array_equal(rec["roller_speed_measured"], rec["roller_speed_rig"])


@pytest.mark.parametrize("backend", ["2d", "3d"])
def test_the_record_holds_what_the_devices_deliver_and_measure(backend: str) -> None:
    rec = _record(SHIFT_DEVICES, backend)
    pairs = (
        ("roller_torque_scaled", "roller_torque_delivered_scaled", 1e-12),
        ("torque_real_full", "motor_torque_delivered_full", 1e-9),
        ("roller_speed_rig", "roller_speed_measured", 0.0),
    )
    for given, got, tol in pairs:
        a, b = rec[given], rec[got]
        assert np.abs(np.diff(a[:, :2], axis=0)).max() > 100 * tol  # the shift shows
        assert b[1:, :2] == pytest.approx(a[:-1, :2], rel=1e-12, abs=tol), got  # devices: a tick late
        assert b[:, 2:] == pytest.approx(a[:, 2:], rel=1e-12, abs=tol), got  # the rear rig has none
