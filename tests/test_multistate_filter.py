"""Multi-state elliptic band-pass filter (paper 3.4): design, bank kernel, selector, step."""

from __future__ import annotations

import math

import numpy as np
import pytest
from pydantic import ValidationError
from scipy import signal

from rollerrig.hil_blocks.multistate_filter import (
    NO_BAND,
    FilterInput,
    MultiStateFilter,
    MultiStateFilterConfig,
)

DT = 1e-3
SETTLE_S = 1.3  # impulse response of the slowest (lowest) band decays below 1e-4 in ~1.2 s


@pytest.fixture(scope="module")
def flt() -> MultiStateFilter:
    return MultiStateFilter(MultiStateFilterConfig(), dt=DT)


def fit_phasor(t: np.ndarray, y: np.ndarray, omega: float) -> complex:
    """Least-squares ``y ~ p sin(omega t) + q cos(omega t)``; returns ``p + j q``."""
    basis = np.column_stack([np.sin(omega * t), np.cos(omega * t)])
    (p, q), *_ = np.linalg.lstsq(basis, y, rcond=None)
    return complex(p, q)


def test_bands_tile_the_range_without_gaps(flt):
    bands = flt.bands
    assert bands[0][0] == 62.8 and bands[-1][1] == 200.0
    for (_, hi), (lo, _) in zip(bands[:-1], bands[1:], strict=True):
        assert hi == lo
    assert all(lo < hi for lo, hi in bands)
    # tens of bands: the window of a 6th-order elliptic band-pass is a few percent wide
    assert 10 <= flt.n_bands <= 40
    assert flt.sos.shape == (flt.n_bands, 3, 6)


def test_in_band_gain_and_phase_through_step(flt):
    """Every band, 5 frequencies across it: disturbance has gain 1 +- 0.05, phase +- 5 deg."""
    n = int((SETTLE_S + 0.5) / DT)
    t = np.arange(n) * DT
    tail = t >= SETTLE_S
    amplitude, phase0 = 800.0, 0.4
    for i, (lo, hi) in enumerate(flt.bands):
        for omega in lo + (hi - lo) * np.array([0.0, 0.25, 0.5, 0.75, 0.999999]):
            x = amplitude * np.sin(omega * t + phase0)
            flt.reset()
            out = [flt.step(FilterInput(float(xn), float(omega))) for xn in x]
            assert all(o.band == i for o in out)
            d = np.array([o.disturbance for o in out])
            h = fit_phasor(t[tail], d[tail], omega) / (amplitude * np.exp(1j * phase0))
            assert abs(abs(h) - 1.0) <= 0.05, (i, omega, abs(h))
            assert abs(math.degrees(np.angle(h))) <= 5.0, (i, omega, np.angle(h, deg=True))


def test_slow_torque_passes_whichever_band_is_active(flt):
    """C_hat = C~ - C_Df keeps 0.5-3 Hz content with gain 1 +- 0.05 for every band."""
    for f in (0.5, 1.0, 2.0, 3.0):
        n = int((SETTLE_S + 2.0 / f) / DT)
        t = np.arange(n) * DT
        x = np.sin(2 * np.pi * f * t)
        y_bank = flt.run_bank(x)
        tail = t >= SETTLE_S
        for i in range(flt.n_bands):
            g = abs(fit_phasor(t[tail], x[tail] - y_bank[tail, i], 2 * np.pi * f))
            assert abs(g - 1.0) <= 0.05, (f, i, g)


def test_step_removes_disturbance_and_keeps_slow_torque(flt):
    """Mixed signal on two bands through step: C_hat ~ slow torque after the transient."""
    n = int((SETTLE_S + 1.0) / DT)
    t = np.arange(n) * DT
    slow = 1000.0 * np.sin(2 * np.pi * 1.0 * t)
    for band in (0, flt.n_bands // 2):
        omega = float(np.mean(flt.bands[band]))
        c_tilde = slow + 500.0 * np.sin(omega * t + 0.3)
        flt.reset()
        c_hat = np.array([flt.step(FilterInput(float(c), omega)).torque_filtered for c in c_tilde])
        tail = t >= SETTLE_S
        residual = np.max(np.abs(c_hat[tail] - slow[tail]))
        # bound: 0.05 of the slow part plus |1 - H| <= 0.05 + 5 deg of the disturbance
        assert residual <= 0.05 * 1000.0 + (0.05 + math.radians(5.0)) * 500.0, residual
        # and far below the disturbance itself
        assert residual < 0.3 * 500.0


def test_band_selection_at_edges(flt):
    edges = [lo for lo, _ in flt.bands] + [flt.bands[-1][1]]
    assert flt.select_band(62.8) == 0
    assert flt.select_band(200.0) == flt.n_bands - 1
    assert flt.select_band(-100.0) == flt.select_band(100.0)
    for i in range(1, flt.n_bands):
        e = edges[i]
        assert flt.select_band(e) == i
        assert flt.select_band(math.nextafter(e, 0.0)) == i - 1
    for omega in (0.0, math.nextafter(62.8, 0.0), math.nextafter(200.0, 1e3), 250.0):
        assert flt.select_band(omega) == NO_BAND


def test_out_of_range_subtracts_nothing(flt):
    flt.reset()
    for k, omega in enumerate((10.0, 62.0, 201.0, 500.0)):
        c = 1234.5 + 100.0 * k
        out = flt.step(FilterInput(c, omega))
        assert out.band == NO_BAND
        assert out.disturbance == 0.0
        assert out.torque_filtered == c


def test_disabled_filter_is_identity():
    off = MultiStateFilter(MultiStateFilterConfig(enabled=False), dt=DT)
    out = off.step(FilterInput(500.0, 100.0))
    assert (out.torque_filtered, out.disturbance, out.band) == (500.0, 0.0, NO_BAND)


def test_switched_on_mid_run_starts_from_current_states():
    """The bank runs while the filter is off: switched on after 1 s, its output is that of a
    filter on all along (no start-up transient from stale, zero states)."""
    t = np.arange(2000) * DT
    x = 2000.0 + 300.0 * np.sin(150.0 * t)
    on = MultiStateFilter(MultiStateFilterConfig(), dt=DT)
    late = MultiStateFilter(MultiStateFilterConfig(enabled=False), dt=DT)
    for k, xk in enumerate(x):
        if k == 1000:
            late.set_enabled(True)
        a, b = on.step(FilterInput(float(xk), 150.0)), late.step(FilterInput(float(xk), 150.0))
        if k >= 1000:
            assert b.torque_filtered == a.torque_filtered
        else:
            assert b.torque_filtered == float(xk)


def test_vectorised_bank_equals_scipy_sosfilt(flt):
    rng = np.random.default_rng(3)
    x = 1e3 * rng.standard_normal(4000) + 5e3
    y_bank = flt.run_bank(x)
    for i in range(flt.n_bands):
        ref = signal.sosfilt(flt.sos[i], x)
        assert np.max(np.abs(y_bank[:, i] - ref)) <= 1e-9 * np.max(np.abs(ref))


def test_step_equals_offline_bank_and_no_state_jump_on_switching(flt):
    """Alternating the selected band every tick: each output is that band's continuous output."""
    i = flt.n_bands // 3
    boundary = flt.bands[i][1]
    n = int((SETTLE_S + 0.5) / DT)
    t = np.arange(n) * DT
    x = 700.0 * np.sin(boundary * t)
    omegas = np.where(np.arange(n) % 2 == 0, boundary - 0.01, boundary + 0.01)
    flt.reset()
    out = [flt.step(FilterInput(float(xn), float(w))) for xn, w in zip(x, omegas, strict=True)]
    bands = np.array([o.band for o in out])
    assert set(bands) == {i, i + 1}
    d = np.array([o.disturbance for o in out])
    y_bank = flt.run_bank(x)
    np.testing.assert_allclose(d, y_bank[np.arange(n), bands], rtol=0.0, atol=1e-9)
    # both filters cover the boundary, so switching every tick still tracks the disturbance
    tail = t >= SETTLE_S
    assert np.max(np.abs(d[tail] - x[tail])) <= (0.05 + math.radians(5.0)) * 700.0


def test_frequency_response_matches_impulse_response(flt):
    """``frequency_response`` equals the DTFT of the bank's own impulse response."""
    impulse = np.zeros(6000)
    impulse[0] = 1.0
    h_t = flt.run_bank(impulse)  # decays below 1e-12 of its peak well within 6 s
    f = np.array([2.0, 8.0, 15.0, 30.0])
    dtft = np.exp(-2j * np.pi * np.outer(f, np.arange(impulse.size)) * DT) @ h_t  # (f, band)
    np.testing.assert_allclose(flt.frequency_response(f), dtft.T, atol=1e-8)


def test_band_reports_within_tolerances(flt):
    reports = flt.band_reports(probe_hz=8.0)
    assert len(reports) == flt.n_bands
    for r in reports:
        assert r.max_gain_error <= 0.05
        assert r.max_phase_error_deg <= 5.0
        assert r.slow_leakage <= 0.03 + 1e-12
        assert r.slow_passthrough_error <= 0.05
        assert r.gain_at_probe >= 0.0
    # upper bands reject 8 Hz (their lower passband edge is far above it)
    assert reports[-1].gain_at_probe < 0.05


def test_passband_ratio_is_the_widest_allowed(flt):
    """A 1 % wider passband makes the lowest filter leak slow torque above slow_leakage."""
    with pytest.raises(ValueError, match="slow_leakage"):
        MultiStateFilter(MultiStateFilterConfig(passband_ratio=flt.passband_ratio * 1.01), DT)
    narrow = MultiStateFilter(MultiStateFilterConfig(passband_ratio=2.0), DT)
    assert narrow.n_bands > flt.n_bands  # narrower passband -> narrower windows -> more bands


@pytest.mark.parametrize(
    "kwargs",
    [
        {"omega_min": 200.0, "omega_max": 100.0},
        {"stopband_db": 20.0},  # stopband gain 0.1 >= slow_leakage 0.03
        {"slow_band_hz": (0.5, 12.0)},  # above omega_min / (2 pi)
        {"unknown": 1.0},
    ],
)
def test_bad_config_is_rejected(kwargs):
    with pytest.raises(ValidationError):
        MultiStateFilterConfig(**kwargs)


def test_bad_inputs_raise(flt):
    with pytest.raises(ValueError, match="dt"):
        MultiStateFilter(MultiStateFilterConfig(), dt=0.0)
    with pytest.raises(ValueError, match="Nyquist"):
        MultiStateFilter(MultiStateFilterConfig(), dt=0.02)
    with pytest.raises(ValueError, match="non-finite"):
        flt.step(FilterInput(float("nan"), 100.0))


def test_channels_share_one_bank_and_stay_independent():
    """Four channels in one vectorised bank give, channel by channel, exactly what four
    one-channel filters give (different signals and speeds, switching bands)."""
    rng = np.random.default_rng(5)
    bank = MultiStateFilter(MultiStateFilterConfig(), dt=DT, channels=4)
    singles = [MultiStateFilter(MultiStateFilterConfig(), dt=DT) for _ in range(4)]
    for k in range(600):
        inputs = [FilterInput(float(rng.normal(2000.0, 300.0)), 70.0 + 30.0 * i + 0.05 * k) for i in range(4)]
        together = bank.step_all(inputs)
        for i, f in enumerate(singles):
            assert together[i] == f.step(inputs[i])
    with pytest.raises(ValueError, match="4 channels"):
        bank.step_all(inputs[:2])
