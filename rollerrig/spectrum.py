"""Power spectral density of recorded torques (paper 3.4, Figs 6 and 10): the one Welch estimate
behind a run folder's ``spectrum.png`` (:func:`rollerrig.plots.plot_spectrum`), its redrawing in
the report and the dashboard's live Spectrum view (``dashboard.spectrum``).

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
