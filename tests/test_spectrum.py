"""The one Welch PSD of recorded torques (rollerrig.spectrum) against Parseval's theorem."""

from __future__ import annotations

import math

import numpy as np
import pytest

from rollerrig.spectrum import MIN_SAMPLES, welch_psd


def test_psd_of_a_sinusoid_on_a_ramp() -> None:
    """A sinusoid of amplitude A on a torque ramp: the peak at its frequency, the PSD integrating
    to A^2 / 2 (the ramp is detrended), for each row; other segment lengths agree."""
    amplitude, f_hz = 300.0, 24.3
    t = np.arange(0.0, 3.0, 1e-3)
    ramp = 2000.0 + 500.0 * t
    wave = amplitude * np.sin(2.0 * math.pi * f_hz * t)
    for segment_s in (0.5, 1.0, 2.0):
        f, psd = welch_psd(t, np.stack([ramp + wave, ramp + 0.1 * wave]), segment_s)
        df = f[1] - f[0]
        assert df == pytest.approx(1.0 / segment_s, rel=1e-3)
        assert abs(f[np.argmax(psd[0])] - f_hz) <= df
        assert np.sum(psd[0]) * df == pytest.approx(amplitude**2 / 2.0, rel=0.03)
        assert np.sum(psd[1]) * df == pytest.approx((0.1 * amplitude) ** 2 / 2.0, rel=0.03)


def test_too_short_a_signal_is_refused() -> None:
    t = np.arange(MIN_SAMPLES - 1) * 1e-3
    with pytest.raises(ValueError, match="needs >= 16 samples"):
        welch_psd(t, np.zeros((1, len(t))), 1.0)
    with pytest.raises(ValueError, match="positive time span"):
        welch_psd(np.zeros(20), np.zeros((1, 20)), 1.0)
