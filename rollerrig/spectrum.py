"""Power spectral density of recorded torques (paper 3.4, Figs 6 and 10): the one Welch estimate
behind a run folder's ``spectrum.png`` (:func:`rollerrig.plots.plot_spectrum`), its redrawing in
the report and the dashboard's live Spectrum view (``rollerrig.dashboard.spectrum``).

:func:`welch_psd`: Hann segments of ``segment_s`` seconds (at most the signal), half overlap,
linear trend removed per segment (the anti-skid's slow torque ramps and the demand ramp do not
leak into the band; a PSD then integrates to the variance of the detrended signal),
``scipy.signal.welch``.
"""

from __future__ import annotations

import numpy as np
from scipy import signal

MIN_SAMPLES = 16
"""Fewest samples of a spectrum."""
DYNAMIC_RANGE = 1e-12
"""Span of a plotted PSD below its peak: 12 decades, an amplitude 1e-6 of the largest; what lies
below is numerical zero (the commanded torque's PSD of a smooth ramp reaches 1e-28..1e-32
(N m)^2/Hz at high frequency) and would stretch a log axis over 30 decades."""


def segment_seconds(time: np.ndarray, segment_s: float) -> float:
    """The Welch segment :func:`welch_psd` uses on ``time`` [s]: ``segment_s``, or the whole span
    when that is shorter (then the resolution is ``1 / span``, coarser than asked)."""
    n = len(time)
    dt = (time[-1] - time[0]) / (n - 1)
    return min(n, max(MIN_SAMPLES, round(segment_s / dt))) * dt


def psd_floor(psd: np.ndarray) -> float:
    """The lower limit of a log PSD axis: :data:`DYNAMIC_RANGE` below the largest value."""
    return float(np.max(psd)) * DYNAMIC_RANGE


def welch_psd(time: np.ndarray, signals: np.ndarray, segment_s: float) -> tuple[np.ndarray, np.ndarray]:
    """``(f [Hz], psd (k, m) [unit^2 / Hz])`` of ``signals`` (``(k, n)``, one row per signal)
    sampled at ``time`` (``(n,)`` [s], uniform). ValueError with fewer than
    :data:`MIN_SAMPLES` samples or a time span that is not positive."""
    n = len(time)
    if n < MIN_SAMPLES or not time[-1] > time[0]:
        raise ValueError(f"a spectrum needs >= {MIN_SAMPLES} samples over a positive time span, got {n}")
    dt = (time[-1] - time[0]) / (n - 1)
    nperseg = min(n, max(MIN_SAMPLES, round(segment_s / dt)))
    return signal.welch(np.asarray(signals), fs=1.0 / dt, nperseg=nperseg, detrend="linear", axis=-1)
