"""Adhesion law: eq. (16) edge cases, mu(0) = 0, odd symmetry, configured peak and dynamic values."""

from __future__ import annotations

import numpy as np
import pytest
from pydantic import ValidationError

from rollerrig.hil_blocks.adhesion import AdhesionConfig, AdhesionLaw, relative_sliding


def test_relative_sliding_eq16_edge_cases() -> None:
    assert relative_sliding(0.0, 0.46, 0.0) == 0.0  # both zero
    assert relative_sliding(0.0, 0.46, 10.0) == 1.0  # train at rest, wheel spinning: pure slip
    assert relative_sliding(5.0, 0.46, 0.0) == -1.0  # locked wheel, train moving
    assert relative_sliding(69.0, 0.46, 150.0) == pytest.approx(0.0, abs=1e-15)
    # hand value: r w = 70.38, x' = 69 -> (70.38 - 69) / 70.38
    assert relative_sliding(69.0, 0.46, 153.0) == pytest.approx((70.38 - 69.0) / 70.38)
    # braking: the wheel slower than the train gives delta < 0, normalised by the train speed
    assert relative_sliding(69.0, 0.46, 140.0) == pytest.approx((64.4 - 69.0) / 69.0)


def test_mu_zero_and_odd_symmetry() -> None:
    law = AdhesionLaw(AdhesionConfig())
    assert law.mu(0.0) == 0.0
    deltas = np.linspace(1e-5, 1.0, 997)
    for d in deltas:
        assert law.mu(-d) == -law.mu(d)
        assert law.mu(d) > 0.0


def test_peak_and_dynamic_values_as_configured() -> None:
    cfg = AdhesionConfig(mu_static=0.12, mu_dynamic=0.07, delta_peak=0.02, delta_decay=0.05)
    law = AdhesionLaw(cfg)
    grid = np.linspace(0.0, 1.0, 200001)
    mus = np.array([law.mu(d) for d in grid])
    # brute-force maximum: the static (peak) value at delta_peak
    assert mus.max() == pytest.approx(0.12, rel=1e-9)
    assert grid[mus.argmax()] == pytest.approx(0.02, abs=1e-5)
    # deep macro-sliding tends to the dynamic value (exp(-(1 - 0.02)/0.05) ~ 3e-9)
    assert law.mu(1.0) == pytest.approx(0.07, abs=1e-9)
    # micro-slip stiffness: finite-difference slope at 0 vs 3 mu_s / delta_peak
    h = 1e-7
    assert (law.mu(h) - law.mu(-h)) / (2 * h) == pytest.approx(3 * 0.12 / 0.02, rel=1e-5)
    assert law.slope_at_zero() == pytest.approx(18.0)
    # continuity at the peak
    assert law.mu(0.02 + 1e-12) == pytest.approx(law.mu(0.02 - 1e-12), abs=1e-9)


def test_default_is_the_papers_degraded_adhesion() -> None:
    law = AdhesionLaw(AdhesionConfig())
    assert max(law.mu(d) for d in np.linspace(0, 1, 10001)) == pytest.approx(0.05)
    assert 0.0 < AdhesionConfig().mu_dynamic < 0.05


def test_dynamic_above_static_is_rejected() -> None:
    with pytest.raises(ValidationError, match="mu_dynamic"):
        AdhesionConfig(mu_static=0.05, mu_dynamic=0.06)
    with pytest.raises(ValidationError):
        AdhesionConfig(unknown=1.0)


def test_slope_matches_finite_differences() -> None:
    law = AdhesionLaw(AdhesionConfig())
    h = 1e-8
    for d in (-0.5, -0.02, -0.004, 0.001, 0.0099, 0.0101, 0.05, 0.8):
        fd = (law.mu(d + h) - law.mu(d - h)) / (2 * h)
        assert law.mu_and_slope(d)[1] == pytest.approx(fd, rel=1e-5, abs=1e-7)
