"""The Devices tab: what the rig's drives and encoders make of the commands and the speeds.

The ``[devices]`` of a scenario (``docs/devices.md``) sit on the MDM rig's two wheelsets (front
bogie: wheelsets 1 and 2; the rear bogie's virtual rig has none). For the drive chosen in the
tab's dropdown (:data:`DRIVES`: the roller drive or the bogie motor of the front or rear
wheelset; the front roller drive by default) :class:`DevicesView` shows:

* the commanded and the delivered torque of that drive: ``roller_torque_scaled`` and
  ``roller_torque_delivered_scaled`` [N m, rig scale], or ``torque_real_full`` (the bogie motor
  command ``C_s + C_brake``) and ``motor_torque_delivered_full`` [kN m, full scale];
* the roller speed the blocks get (``roller_speed_measured``: encoder, latency and noise) and
  the true one (``roller_speed_rig``) of that wheelset [rad/s], and their difference, taken at
  every tick before the min/max decimation;
* a line with the devices' kind and key parameters (:func:`describe`).

The plots follow the Traces tab's window and decimation (:func:`rollerrig.dashboard.traces.window_data`).
With ideal devices the delivered torque is the command (the bogie motor's to the rounding of
``/ phi_T * phi_T``) and the measured speed the true one plus the measurement noise, if on: the
curves coincide.
"""

from __future__ import annotations

import math
from typing import Literal

import numpy as np
import viser

from rollerrig.dashboard.history import MAX_POINTS, Channel, SignalHistory
from rollerrig.dashboard.traces import PlotSpec, SeriesSpec, add_trace_plot, placeholder, window_data
from rollerrig.rig_model.config import DevicesConfig, DriveConfig

DriveKind = Literal["roller", "bogie"]
DRIVES: dict[str, tuple[DriveKind, int]] = {
    "front roller drive": ("roller", 0),
    "rear roller drive": ("roller", 1),
    "front bogie motor": ("bogie", 0),
    "rear bogie motor": ("bogie", 1),
}
"""Dropdown label -> (drive kind, wheelset index: 0 front, 1 rear of the MDM rig)."""
DEFAULT_DRIVE = "front roller drive"


def torque_plot(drive: str) -> PlotSpec:
    """Commanded and delivered torque of ``drive`` (a :data:`DRIVES` label)."""
    kind, ws = DRIVES[drive]
    if kind == "roller":
        return PlotSpec(
            f"Drive torque, {drive} (wheelset {ws + 1}) [N m, rig scale]",
            (
                SeriesSpec("roller_torque_scaled", ws, "commanded"),
                SeriesSpec("roller_torque_delivered_scaled", ws, "delivered"),
            ),
        )
    return PlotSpec(
        f"Drive torque, {drive} (wheelset {ws + 1}) [kN m, full scale]",
        (
            SeriesSpec("torque_real_full", ws, "commanded", 1e-3),
            SeriesSpec("motor_torque_delivered_full", ws, "delivered", 1e-3),
        ),
    )


def speed_plot(drive: str) -> PlotSpec:
    """Measured and true roller speed of the wheelset of ``drive``."""
    ws = DRIVES[drive][1]
    return PlotSpec(
        f"Roller speed, wheelset {ws + 1} [rad/s]",
        (
            SeriesSpec("roller_speed_measured", ws, "encoder (measured)"),
            SeriesSpec("roller_speed_rig", ws, "true"),
        ),
    )


def speed_error_plot(drive: str) -> PlotSpec:
    """Title and label of the measured - true roller speed of the wheelset of ``drive`` (its data:
    :func:`speed_error_data`)."""
    ws = DRIVES[drive][1]
    return PlotSpec(
        f"Encoder error, wheelset {ws + 1}: measured - true [rad/s]",
        (SeriesSpec("roller_speed_measured", ws, "measured - true"),),
    )


CHANNELS: tuple[Channel, ...] = tuple(
    dict.fromkeys(c for d in DRIVES for p in (torque_plot(d), speed_plot(d)) for c in p.channels())
)
"""What :class:`DevicesView` reads from the history."""


def speed_error_data(
    history: SignalHistory, drive: str, window: float, max_points: int = MAX_POINTS
) -> tuple[np.ndarray, ...]:
    """uPlot data ``(t, measured - true)`` [s, rad/s] of the last ``window`` seconds, the
    difference taken at every tick, then min/max-decimated."""
    t, values = history.decimated(
        window, speed_plot(drive).channels(), max_points, combine=lambda v: v[:, :1] - v[:, 1:]
    )
    if len(t) == 0:
        return placeholder(speed_error_plot(drive), window)
    return t, values[:, 0]


def _drive_text(config: DriveConfig, dt: float) -> str:
    """Bandwidth, dead time [ticks and ms at sample time ``dt`` s] and ripple of one drive kind."""
    bandwidth = "instantaneous" if config.bandwidth_hz is None else f"bandwidth {config.bandwidth_hz:g} Hz"
    n = config.dead_time_ticks
    ripple = (
        f", ripple {100.0 * config.ripple_relative:g} % x {config.ripple_order}/rev"
        if config.ripple_relative
        else ""
    )
    return f"{bandwidth}, dead time {n} tick(s) = {n * dt * 1e3:g} ms{ripple}"


def describe(devices: DevicesConfig, dt: float, noise: bool) -> str:
    """Markdown lines of the devices' kind and key parameters at HIL sample time ``dt`` [s];
    ``noise``: the measurement noise of ``[disturbances.noise]`` is on."""
    noise_text = " plus the measurement noise of `[disturbances.noise]`" if noise else ""
    if devices.ideal:
        return (
            '**Ideal devices** (`[devices] kind = "ideal"`): every torque acts as commanded '
            f"(delivered = commanded) and the encoders are exact (measured = true speed{noise_text}): "
            "the curves coincide."
        )
    counts = devices.encoder.counts_per_rev
    if counts is None:
        encoder = "exact encoder"
    else:
        q = 2.0 * math.pi / counts
        encoder = f"encoder {counts} counts/rev (one count per tick: q/dt = {q / dt:.2g} rad/s)"
    n = devices.latency_ticks
    return (
        "**Realistic devices** on wheelsets 1-2 (the MDM rig). "
        f"Roller drives: {_drive_text(devices.roller, dt)}. "
        f"Bogie motors: {_drive_text(devices.bogie, dt)}. "
        f"{encoder[0].upper() + encoder[1:]}, latency {n} tick(s) = {n * dt * 1e3:g} ms{noise_text}."
    )


class DevicesView:
    """The tab's dropdown, text and three plots (module docstring), in the current GUI container.

    ``devices`` and ``noise`` (measurement noise on) describe the scenario's devices at HIL sample
    time ``dt`` [s]; ``window`` [s] is the initial trace window."""

    def __init__(
        self, gui: viser.GuiApi, devices: DevicesConfig, dt: float, noise: bool, window: float
    ) -> None:
        self.drive = gui.add_dropdown("Drive", tuple(DRIVES), initial_value=DEFAULT_DRIVE)
        self.text = gui.add_markdown(describe(devices, dt, noise))
        self.torque = add_trace_plot(gui, torque_plot(DEFAULT_DRIVE), window)
        self.speed = add_trace_plot(gui, speed_plot(DEFAULT_DRIVE), window)
        self.speed_error = add_trace_plot(gui, speed_error_plot(DEFAULT_DRIVE), window)

    def set_config(self, devices: DevicesConfig, dt: float, noise: bool) -> None:
        """Describe another scenario's devices."""
        self.text.content = describe(devices, dt, noise)

    def update(self, history: SignalHistory, window: float) -> None:
        """The plots of the selected drive over the last ``window`` seconds of ``history``."""
        drive = str(self.drive.value)
        torque, speed, error = torque_plot(drive), speed_plot(drive), speed_error_plot(drive)
        for handle, spec in ((self.torque, torque), (self.speed, speed), (self.speed_error, error)):
            if handle.title != spec.title:
                handle.title = spec.title
        self.torque.data = window_data(history, torque, window)
        self.speed.data = window_data(history, speed, window)
        self.speed_error.data = speed_error_data(history, drive, window)
