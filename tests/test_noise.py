"""Seeded band-limited measurement noise on w_rm and T_mis."""

from __future__ import annotations

import numpy as np
import pytest
from pydantic import ValidationError
from scipy import signal

from rollerrig.rig_model.config import SensorNoiseConfig
from rollerrig.rig_model.sensors import MeasurementNoise

DT = 1e-3
CONFIG = SensorNoiseConfig(enabled=True, w_rm_rms=0.01, t_mis_rms=2.0, cutoff_hz=40.0, order=2)


def draw(noise: MeasurementNoise, n: int) -> np.ndarray:
    """(n, 2) samples: columns w_rm, t_mis."""
    return np.array([(s.w_rm, s.t_mis) for s in (noise.step() for _ in range(n))])


@pytest.fixture(scope="module")
def long_sample() -> np.ndarray:
    return draw(MeasurementNoise(CONFIG, DT, seed=7), 120_000)


def test_same_seed_same_signal_and_reset_repeats():
    a = draw(MeasurementNoise(CONFIG, DT, seed=11), 3000)
    noise = MeasurementNoise(CONFIG, DT, seed=11)
    b = draw(noise, 3000)
    np.testing.assert_array_equal(a, b)
    noise.reset()
    np.testing.assert_array_equal(draw(noise, 3000), a)


def test_other_seed_other_signal():
    a = draw(MeasurementNoise(CONFIG, DT, seed=1), 2000)
    b = draw(MeasurementNoise(CONFIG, DT, seed=2), 2000)
    assert np.corrcoef(a[:, 0], b[:, 0])[0, 1] < 0.1
    assert not np.allclose(a, b)


def test_rms_as_configured_from_the_first_sample(long_sample):
    rms = np.sqrt(np.mean(long_sample**2, axis=0))
    np.testing.assert_allclose(rms, [CONFIG.w_rm_rms, CONFIG.t_mis_rms], rtol=0.03)
    assert np.all(np.abs(long_sample.mean(axis=0)) <= 0.05 * rms)  # zero mean, ~6 sigma
    # stationary start: the first samples already have the stationary spread (over 400 restarts)
    starts = np.array([draw(MeasurementNoise(CONFIG, DT, seed=s), 1)[0] for s in range(400)])
    np.testing.assert_allclose(np.std(starts, axis=0), [0.01, 2.0], rtol=0.15)
    # the channels are independent
    assert abs(np.corrcoef(long_sample.T)[0, 1]) < 0.03


def test_spectrum_is_the_butterworth_low_pass(long_sample):
    """Welch PSD = rms^2 |H|^2 / (integral of |H|^2): flat below the cutoff, rolled off above."""
    fs = 1.0 / DT
    b, a = signal.butter(CONFIG.order, CONFIG.cutoff_hz, fs=fs)
    f, psd = signal.welch(long_sample[:, 1], fs=fs, nperseg=1024)
    _, h = signal.freqz(b, a, worN=f, fs=fs)
    theory = np.abs(h) ** 2 * CONFIG.t_mis_rms**2 / np.trapezoid(np.abs(h) ** 2, f)
    for f_probe in (5.0, 20.0, 40.0, 80.0, 160.0):
        band = np.abs(f - f_probe) <= 5.0
        measured = psd[band].mean() / theory[band].mean()
        assert 0.8 <= measured <= 1.25, (f_probe, measured)
    # above twice the cutoff the power is small (2nd order: < 6 % of the variance)
    high = f >= 2 * CONFIG.cutoff_hz
    assert np.trapezoid(psd[high], f[high]) < 0.06 * CONFIG.t_mis_rms**2


def test_zero_when_disabled():
    noise = MeasurementNoise(CONFIG.model_copy(update={"enabled": False}), DT, seed=3)
    assert not np.any(draw(noise, 500))


def test_bad_config():
    with pytest.raises(ValueError, match="Nyquist"):
        MeasurementNoise(SensorNoiseConfig(cutoff_hz=600.0), DT, seed=0)
    with pytest.raises(ValidationError):
        SensorNoiseConfig(w_rm_rms=-1.0)


def test_refill_lead_staggers_the_work_not_the_sequence(monkeypatch):
    """Generators with other leads give the same samples (over several blocks) and make their
    blocks in other ticks; none in the first tick (the first block is made by reset)."""
    cfg = SensorNoiseConfig(enabled=True)
    n_ticks = 3 * MeasurementNoise.BLOCK + 5
    made: dict[int, list[int]] = {}

    def sequence(lead: int) -> np.ndarray:
        noise = MeasurementNoise(cfg, dt=1e-3, seed=4, lead=lead)
        original = noise._block
        ticks = made.setdefault(lead, [])
        now = [0]  # the tick being drawn

        def counted():
            ticks.append(now[0])
            return original()

        monkeypatch.setattr(noise, "_block", counted)
        out = []
        for tick in range(n_ticks):
            now[0] = tick
            out.append(noise.step_values())
        return np.array(out)

    # reference: the default lead (refill when a block runs out, as before leads existed)
    reference = MeasurementNoise(cfg, dt=1e-3, seed=4)
    expected = np.array([reference.step_values() for _ in range(n_ticks)])
    for lead in (0, 1, 256, MeasurementNoise.BLOCK - 1):
        assert np.array_equal(sequence(lead), expected)
    block = MeasurementNoise.BLOCK
    assert made[0] == [block, 2 * block, 3 * block]
    assert made[256] == [block - 256, 2 * block - 256, 3 * block - 256]
    with pytest.raises(ValueError, match="lead"):
        MeasurementNoise(cfg, dt=1e-3, seed=4, lead=block)


def test_prepare_makes_the_next_block_early_and_changes_nothing_drawn():
    """``prepare`` at any tick (as a paced run does in a wait's slack) makes the next block once
    and leaves the sequence as it is; the block is then not made again at the lead's tick."""
    cfg = SensorNoiseConfig(enabled=True)
    n_ticks = 3 * MeasurementNoise.BLOCK + 5
    reference = MeasurementNoise(cfg, dt=1e-3, seed=9, lead=100)
    expected = np.array([reference.step_values() for _ in range(n_ticks)])
    noise = MeasurementNoise(cfg, dt=1e-3, seed=9, lead=100)
    made = []
    drawn = []
    for tick in range(n_ticks):
        if tick % 97 == 3:  # now and then, at ticks unrelated to the blocks
            made.append(noise.prepare())
            assert noise.prepared and not noise.prepare()  # once per block
        drawn.append(noise.step_values())
    assert np.array_equal(np.array(drawn), expected)
    assert sum(made) == 3  # one per block after the first (made by reset)
    assert MeasurementNoise(cfg.model_copy(update={"enabled": False}), 1e-3, seed=1).prepared
