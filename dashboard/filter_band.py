"""The multi-state filter's bank and its selector, for display (paper section 3.4, Figs 9-10).

The gain curves ``|H_i(j omega)|`` of every band-pass of :class:`rollerrig.hil_blocks.multistate_filter.
MultiStateFilter` over the imbalance range (62.8-200 rad/s, a little beyond on both sides), the
band that the selector picks for the current speed ``w_hat`` drawn thick, and a marker on it at
``w_hat``: as the speed changes, the marker and the highlighted curve move across the bank.

:class:`BankStateView` is the filter-state element of the at-a-glance panel for the bank: the
line of :meth:`BandState.describe` and the bank plot, updated from ``w_hat`` of the front
wheelset (its :data:`CHANNELS` in the signal history). A view of another disturbance filter (the
rotation-synchronous canceller, :mod:`rollerrig.dashboard.canceller_view`) goes beside it with the same
members: ``CHANNELS`` it reads, ``update(history, enabled)`` and ``band_hz()`` (what the
spectrum marks).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import viser
import viser.uplot as uplot

from rollerrig.dashboard.history import Channel, SignalHistory
from rollerrig.hil_blocks.multistate_filter import NO_BAND, MultiStateFilter

N_OMEGA = 120
"""Points of the gain curves along omega."""
CHANNELS: tuple[Channel, ...] = (("omega_hat", 0),)
"""What :class:`BankStateView` reads: ``w_hat`` of the front wheelset [rad/s]."""


@dataclass(frozen=True)
class BandState:
    """What the selector does at one speed: band index (or ``NO_BAND``), its range, the speed."""

    band: int
    omega: float
    omega_low: float
    omega_high: float
    enabled: bool

    def describe(self, n_bands: int) -> str:
        """Markdown: band index, range in rad/s and Hz, the speed (the filter state shown)."""
        if not self.enabled:
            return f"**Filter OFF** (bank of {n_bands} bands idle), w_hat = {self.omega:.1f} rad/s"
        if self.band == NO_BAND:
            return f"**Filter ON**, no band: w_hat = {self.omega:.1f} rad/s is outside the bank"
        lo, hi = self.omega_low, self.omega_high
        return (
            f"**Filter ON**, band **{self.band + 1}/{n_bands}**: {lo:.1f}-{hi:.1f} rad/s "
            f"({lo / (2 * math.pi):.2f}-{hi / (2 * math.pi):.2f} Hz), w_hat = {self.omega:.1f} rad/s"
        )


class FilterBankView:
    """Gain curves of the bank (computed once) and the uPlot data for a selector state."""

    def __init__(self, bank: MultiStateFilter) -> None:
        self.bank = bank
        cfg = bank.config
        self.omega = np.linspace(0.85 * cfg.omega_min, 1.1 * cfg.omega_max, N_OMEGA)
        self.gains = np.abs(bank.frequency_response(self.omega / (2.0 * math.pi)))  # (n_bands, N)

    def state(self, omega: float, enabled: bool) -> BandState:
        band = self.bank.select_band(omega) if enabled else NO_BAND
        lo, hi = self.bank.bands[band] if band != NO_BAND else (math.nan, math.nan)
        return BandState(band, float(abs(omega)), lo, hi, enabled)

    def marker_index(self, state: BandState) -> int | None:
        """Grid point of the speed marker (None: no band selected, no marker)."""
        if state.band == NO_BAND:
            return None
        return int(np.argmin(np.abs(self.omega - state.omega)))

    def plot_data(self, state: BandState) -> tuple[np.ndarray, ...]:
        """(omega, gain of band 1..n, active band's gain, marker): the marker series is the
        active gain at the grid point nearest to the speed and NaN (not drawn) elsewhere."""
        active = np.full_like(self.omega, np.nan)
        marker = np.full_like(self.omega, np.nan)
        k = self.marker_index(state)
        if k is not None:
            active = self.gains[state.band].copy()
            marker[k] = active[k]
        return (self.omega, *self.gains, active, marker)

    def series(self) -> tuple[uplot.Series, ...]:
        bands = tuple(
            uplot.Series(
                label=f"band {i + 1}", stroke="rgba(90,110,140,0.45)", width=1, points={"show": False}
            )
            for i in range(self.bank.n_bands)
        )
        return (
            uplot.Series(label="omega [rad/s]"),
            *bands,
            uplot.Series(label="active band", stroke="#d62728", width=3, points={"show": False}),
            uplot.Series(
                label="w_hat", stroke="#111", width=0, points={"show": True, "size": 12, "fill": "#ffcc00"}
            ),
        )

    def add_plot(self, gui: viser.GuiApi, state: BandState, aspect: float = 1.6) -> viser.GuiUplotHandle:
        return gui.add_uplot(
            data=self.plot_data(state),
            series=self.series(),
            title="Multi-state filter bank |H| vs omega [rad/s]",
            scales={"x": uplot.Scale(time=False), "y": uplot.Scale(range=(0.0, 1.1))},
            legend=uplot.Legend(show=False),
            aspect=aspect,
        )


class BankStateView:
    """The bank's state in the page: a line (band, range, speed) and the bank plot with the
    active band and the speed marker; the plot is re-sent only when band or marker move."""

    def __init__(
        self, gui: viser.GuiApi, bank: MultiStateFilter, omega: float, enabled: bool, aspect: float = 1.6
    ) -> None:
        self.view = FilterBankView(bank)
        self.state = self.view.state(omega, enabled)
        self.text = gui.add_markdown(self.state.describe(bank.n_bands))
        self.plot = self.view.add_plot(gui, self.state, aspect)
        self._shown: tuple[int | None, int | None] = (self.state.band, self.view.marker_index(self.state))

    def set_bank(self, bank: MultiStateFilter) -> None:
        """Show another bank (another scenario); the next :meth:`update` redraws it."""
        self.view = FilterBankView(bank)
        self._shown = (None, None)

    def set_visible(self, visible: bool) -> None:
        self.text.visible = visible
        self.plot.visible = visible

    def update(self, history: SignalHistory, enabled: bool) -> None:
        """Show the selector's state at the latest ``w_hat`` of ``history`` (none yet: the speed
        shown so far), filter ``enabled`` or not."""
        _, latest = history.window(0.0, CHANNELS)
        omega = float(latest[-1, 0]) if len(latest) else self.state.omega
        self.state = self.view.state(omega, enabled)
        text = self.state.describe(self.view.bank.n_bands)
        if text != self.text.content:
            self.text.content = text
        shown = (self.state.band, self.view.marker_index(self.state))
        if shown != self._shown:  # the bank plot (20 curves) only when band or marker move
            self._shown = shown
            self.plot.data = self.view.plot_data(self.state)

    def band_hz(self) -> tuple[float, float] | None:
        """The active band [Hz] (None: filter off or no band)."""
        s = self.state
        if not s.enabled or s.band == NO_BAND:
            return None
        return s.omega_low / (2.0 * math.pi), s.omega_high / (2.0 * math.pi)
