"""The multi-state filter's bank and its selector, for display (paper section 3.4, Figs 9-10).

The gain curves ``|H_i(j omega)|`` of every band-pass of :class:`hil_blocks.multistate_filter.
MultiStateFilter` over the imbalance range (62.8-200 rad/s, a little beyond on both sides), the
band that the selector picks for the current speed ``w_hat`` drawn thick, and a marker on it at
``w_hat``: as the speed changes, the marker and the highlighted curve move across the bank.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import viser
import viser.uplot as uplot

from hil_blocks.multistate_filter import NO_BAND, MultiStateFilter

N_OMEGA = 400
"""Points of the gain curves along omega."""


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

    def add_plot(self, gui: viser.GuiApi, state: BandState) -> viser.GuiUplotHandle:
        return gui.add_uplot(
            data=self.plot_data(state),
            series=self.series(),
            title="Multi-state filter bank |H| vs omega [rad/s]",
            scales={"x": uplot.Scale(time=False), "y": uplot.Scale(range=(0.0, 1.1))},
            legend=uplot.Legend(show=False),
            aspect=1.6,
        )
