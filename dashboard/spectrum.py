"""Live spectrum of the torque estimate before and after the disturbance filter (paper Figs 6, 10).

:func:`torque_spectrum` takes the last ``seconds`` of the front wheelset's estimated torque
``C~`` and filtered torque ``C_hat`` [N m, full scale] at the HIL sample rate and returns their
power spectral densities (:func:`rollerrig.spectrum.welch_psd`, segments of ``SEGMENT_S``
seconds)
[(N m)^2 / Hz] with the wheel rotation frequency ``f_rot = mean(w_hat) / 2 pi`` [Hz] of the same
seconds: the imbalance disturbance shows as a peak at ``f_rot`` in ``C~`` that the filter removes
from ``C_hat``. :class:`SpectrumView` draws both on a log scale up to ``F_MAX_HZ``, with a marker
at ``f_rot`` and the filter's active band (its range in Hz) drawn thick on the ``C~`` curve.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import viser
import viser.uplot as uplot

from rollerrig.dashboard.history import Channel, SignalHistory
from rollerrig.spectrum import psd_floor, welch_psd

SPECTRUM_S = 4.0
"""Seconds of signal in one spectrum."""
SEGMENT_S = 1.0
"""Welch segment length [s] (frequency resolution 1 / SEGMENT_S = 1 Hz)."""
F_MAX_HZ = 60.0
"""Highest frequency shown [Hz] (the imbalance range is 10-31.8 Hz)."""
MARKER = {"show": True, "size": 11, "fill": "#ffcc00"}
"""uPlot points of the rotation-frequency marker."""
CHANNELS: tuple[Channel, ...] = (
    ("torque_estimated_full", 0),
    ("torque_filtered_full", 0),
    ("omega_hat", 0),
)


@dataclass(frozen=True)
class TorqueSpectrum:
    """PSDs [(N m)^2 / Hz] of ``C~`` and ``C_hat`` on ``frequency`` [Hz]; the rotation frequency
    [Hz] of the same window; ``seconds`` of signal used (0: not enough data, empty arrays)."""

    frequency: np.ndarray
    psd_estimated: np.ndarray
    psd_filtered: np.ndarray
    rotation_hz: float
    seconds: float


def torque_spectrum(
    time: np.ndarray, estimated: np.ndarray, filtered: np.ndarray, omega_hat: np.ndarray
) -> TorqueSpectrum:
    """Welch PSDs of ``estimated`` and ``filtered`` sampled at ``time`` (uniform, [s]) and the mean
    rotation frequency ``omega_hat / 2 pi`` (see the module docstring). Too few samples for a
    spectrum (:func:`rollerrig.spectrum.welch_psd`) give an empty one."""
    try:
        f, p = welch_psd(time, np.stack([estimated, filtered]), SEGMENT_S)
    except ValueError:
        empty = np.zeros(0)
        return TorqueSpectrum(empty, empty, empty, math.nan, 0.0)
    keep = f <= F_MAX_HZ
    rotation = float(np.nanmean(np.abs(omega_hat))) / (2.0 * math.pi)
    return TorqueSpectrum(f[keep], p[0, keep], p[1, keep], rotation, float(time[-1] - time[0]))


def history_spectrum(history: SignalHistory, seconds: float = SPECTRUM_S) -> TorqueSpectrum:
    """:func:`torque_spectrum` of the last ``seconds`` in ``history``."""
    time, values = history.window(seconds, CHANNELS)
    return torque_spectrum(time, values[:, 0], values[:, 1], values[:, 2])


def decade_range(*values: np.ndarray) -> tuple[float, float]:
    """Whole decades ``(10^a, 10^b)`` holding the positive finite ``values`` ((1e-2, 1e6) when
    there are none), at most :data:`rollerrig.spectrum.DYNAMIC_RANGE` below their largest
    (numerical zeros below it do not stretch the axis: the floor of ``spectrum.png`` too)."""
    v = np.concatenate([np.ravel(x) for x in values]) if values else np.zeros(0)
    v = v[np.isfinite(v) & (v > 0.0)]
    if len(v):
        v = v[v >= psd_floor(v)]
    if len(v) == 0:
        return 1e-2, 1e6
    lo, hi = math.floor(math.log10(float(v.min()))), math.ceil(math.log10(float(v.max())))
    return 10.0**lo, 10.0 ** max(hi, lo + 1)


def nearest(frequency: np.ndarray, f: float) -> int | None:
    """Index of the grid point nearest to ``f`` (None if ``f`` is NaN or off the grid)."""
    if len(frequency) == 0 or not math.isfinite(f) or not frequency[0] <= f <= frequency[-1]:
        return None
    return int(np.argmin(np.abs(frequency - f)))


class SpectrumView:
    """The spectrum plot (uPlot, log y) and a line naming the rotation frequency and the band."""

    def __init__(self, gui: viser.GuiApi) -> None:
        self.text = gui.add_markdown("Spectrum: waiting for data")
        self._y_range = decade_range()
        line = {"width": 1.5, "points": {"show": False}}
        self.plot = gui.add_uplot(
            data=self.plot_data(torque_spectrum(*(np.zeros(0),) * 4), None),
            series=(
                uplot.Series(label="f [Hz]"),
                uplot.Series(label="estimated C~", stroke="#d62728", **line),
                uplot.Series(label="filtered C_hat", stroke="#2ca02c", **line),
                uplot.Series(
                    label="active band", stroke="rgba(255,160,0,0.6)", width=6, points={"show": False}
                ),
                uplot.Series(label="f_rot", stroke="#111", width=0, points=MARKER),
            ),
            title="Torque PSD, front wheelset [(N m)^2/Hz] vs f [Hz]",
            scales=self._scales(decade_range()),
            axes=(uplot.Axis(), uplot.Axis(size=64)),  # room for labels up to 1e+08
            legend=uplot.Legend(show=True, live=False),
            aspect=1.6,
        )

    @staticmethod
    def _scales(y_range: tuple[float, float]) -> dict[str, uplot.Scale]:
        return {"x": uplot.Scale(time=False), "y": uplot.Scale(distr=3, range=y_range)}

    @staticmethod
    def plot_data(spectrum: TorqueSpectrum, band_hz: tuple[float, float] | None) -> tuple[np.ndarray, ...]:
        """``(f, psd C~, psd C_hat, C~ within the band, marker at f_rot)``; an empty spectrum
        gives a two-point placeholder over [0, F_MAX_HZ] (never a degenerate x range)."""
        f = spectrum.frequency
        if len(f) < 2:
            f = np.array([0.0, F_MAX_HZ])
            return (f, *np.full((4, 2), np.nan))
        band = np.full_like(f, np.nan)
        if band_hz is not None:
            inside = (f >= band_hz[0]) & (f <= band_hz[1])
            band[inside] = spectrum.psd_estimated[inside]
        marker = np.full_like(f, np.nan)
        k = nearest(f, spectrum.rotation_hz)
        if k is not None:
            marker[k] = spectrum.psd_estimated[k]
        return (f, spectrum.psd_estimated, spectrum.psd_filtered, band, marker)

    def update(self, spectrum: TorqueSpectrum, band_hz: tuple[float, float] | None) -> None:
        y_range = decade_range(spectrum.psd_estimated, spectrum.psd_filtered)
        if y_range != self._y_range:
            self._y_range = y_range
            self.plot.scales = self._scales(y_range)
        self.plot.data = self.plot_data(spectrum, band_hz)
        if spectrum.seconds == 0.0:
            text = "Spectrum: waiting for data"
        else:
            band = f", active band {band_hz[0]:.2f}-{band_hz[1]:.2f} Hz" if band_hz else ", no active band"
            text = (
                f"Last {spectrum.seconds:.1f} s: rotation frequency **{spectrum.rotation_hz:.2f} Hz**"
                f" (marker){band}"
            )
        if text != self.text.content:
            self.text.content = text
