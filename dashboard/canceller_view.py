"""The rotation-synchronous canceller's state, for display
(:mod:`rollerrig.hil_blocks.synchronous_canceller`).

Where the bank view shows which band-pass is active, the canceller has no band: it tracks the
disturbance as a phasor locked to the roller angle. :class:`CancellerStateView` shows, for the
front wheelset, a line with the rotation frequency, the estimated first-harmonic amplitude
[N m, full scale] and phase [deg], and a plot of the amplitude over the last
``AMPLITUDE_WINDOW_S`` seconds next to the disturbance the canceller subtracts: a steady
amplitude means a locked estimate, a slow swing the beating of wheelset and roller imbalance.
It has the members of :class:`rollerrig.dashboard.filter_band.BankStateView`: ``update(history,
enabled)`` and ``band_hz()``, here the canceller's notch (rotation frequency
+- ``1 / (2 pi tracking_time)``), which the spectrum marks.
"""

from __future__ import annotations

import math

import numpy as np
import viser
import viser.uplot as uplot

from rollerrig.dashboard.history import Channel, SignalHistory
from rollerrig.hil_blocks.synchronous_canceller import SynchronousCancellerConfig

AMPLITUDE_WINDOW_S = 5.0
"""Seconds of the amplitude plot."""
MAX_POINTS = 400
"""Points sent to the amplitude plot."""
CHANNELS: tuple[Channel, ...] = (
    ("omega_hat", 0),
    ("disturbance_amplitude_full", 0),
    ("disturbance_phase", 0),
    ("disturbance_filtered_full", 0),
)
"""What :class:`CancellerStateView` reads: ``w_hat``, amplitude, phase and the subtracted
disturbance of the front wheelset."""
PLOTTED: tuple[Channel, ...] = (CHANNELS[1], CHANNELS[3])
"""The amplitude plot's series: the estimated amplitude and the subtracted disturbance."""


def describe(
    config: SynchronousCancellerConfig, enabled: bool, omega: float, amplitude: float, phase: float
) -> str:
    """Markdown line of the canceller's state at speed ``omega`` [rad/s]."""
    f_rot = abs(omega) / (2.0 * math.pi)
    head = "**Canceller ON**" if enabled else "**Canceller OFF** (still tracking)"
    if not math.isfinite(amplitude):
        return f"{head}, rotation {f_rot:.2f} Hz, no estimate yet"
    return (
        f"{head}, rotation {f_rot:.2f} Hz ({config.harmonics} harmonic(s), tracking "
        f"{config.tracking_time:g} s): amplitude **{amplitude:.0f} N m**, phase {math.degrees(phase):.0f} deg"
    )


class CancellerStateView:
    """A line and the amplitude plot; the plot is re-sent only when new rows arrived."""

    def __init__(
        self, gui: viser.GuiApi, config: SynchronousCancellerConfig, enabled: bool, aspect: float = 1.6
    ):
        self.config = config
        self.enabled = enabled
        self.omega = math.nan
        self.text = gui.add_markdown(describe(config, enabled, 0.0, math.nan, math.nan))
        self.plot = gui.add_uplot(
            data=(np.zeros(2), np.zeros(2), np.zeros(2)),  # a placeholder: never empty (docs/dashboard.md)
            series=(
                uplot.Series(label="time [s]"),
                uplot.Series(label="amplitude [N m]", stroke="#d62728", width=2),
                uplot.Series(label="subtracted C_Df [N m]", stroke="rgba(90,110,140,0.6)", width=1),
            ),
            title="Synchronous canceller: estimated amplitude and subtracted disturbance",
            scales={"x": uplot.Scale(time=False)},
            legend=uplot.Legend(show=True),
            aspect=aspect,
        )
        self._shown_rows = -1

    def set_config(self, config: SynchronousCancellerConfig) -> None:
        """Show another canceller (another scenario); the next :meth:`update` redraws."""
        self.config = config
        self._shown_rows = -1

    def set_visible(self, visible: bool) -> None:
        self.text.visible = visible
        self.plot.visible = visible

    def update(self, history: SignalHistory, enabled: bool) -> None:
        """The latest amplitude and phase of ``history`` and the plot of its last seconds."""
        self.enabled = enabled
        _, latest = history.window(0.0, CHANNELS)
        if len(latest):
            self.omega = float(latest[-1, 0])
            text = describe(self.config, enabled, self.omega, float(latest[-1, 1]), float(latest[-1, 2]))
        else:
            text = describe(self.config, enabled, 0.0, math.nan, math.nan)
        if text != self.text.content:
            self.text.content = text
        if history.total != self._shown_rows:
            # min/max decimation (a stride would alias the 10-32 Hz disturbance)
            t, values = history.decimated(AMPLITUDE_WINDOW_S, PLOTTED, MAX_POINTS)
            if len(t) >= 2:
                self._shown_rows = history.total
                self.plot.data = (t, np.nan_to_num(values[:, 0]), values[:, 1])

    def band_hz(self) -> tuple[float, float] | None:
        """The canceller's notch [Hz] around the first harmonic (None: off or no speed yet)."""
        if not self.enabled or not math.isfinite(self.omega):
            return None
        f_rot = abs(self.omega) / (2.0 * math.pi)
        half = 1.0 / (2.0 * math.pi * self.config.tracking_time)
        return max(f_rot - half, 0.0), f_rot + half
