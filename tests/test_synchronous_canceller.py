"""The rotation-synchronous canceller (hil_blocks/synchronous_canceller.py) on synthetic signals
whose disturbance is known exactly: every check compares with the true disturbance or with the
closed-form error transfer of the tracking loop, ``E(s) = s^2 / (s^2 + sqrt(2) w_n s + w_n^2)``
(type 2) or ``s / (s + w_n)`` (type 1), ``w_n = 1 / tracking_time``."""

from __future__ import annotations

import math

import numpy as np
import pytest
from pydantic import ValidationError

from rollerrig.hil_blocks.multistate_filter import NO_BAND, DisturbanceFilter, FilterInput, MultiStateFilter
from rollerrig.hil_blocks.synchronous_canceller import SynchronousCanceller, SynchronousCancellerConfig

DT = 1e-3
COMMANDED = 2000.0  # N m, full scale


def error_gain(delta: float, tracking_time: float, order: int = 2) -> float:
    """|E(i delta)| of the averaged tracking loop (closed form, module docstring)."""
    wn, s = 1.0 / tracking_time, 1j * delta
    e = s * s / (s * s + math.sqrt(2.0) * wn * s + wn * wn) if order == 2 else s / (s + wn)
    return abs(e)


def run(
    canceller: SynchronousCanceller,
    omega: np.ndarray,
    disturbance,
    commanded: np.ndarray | None = None,
    uncommanded: np.ndarray | None = None,
    switch: dict[int, bool] | None = None,
) -> dict[str, np.ndarray]:
    """Drive one channel: roller angle ``theta = -int omega dt`` (the roller turns the other
    way), ``C~ = commanded + disturbance(k, theta, omega) + uncommanded``, the reference the
    commanded torque. Returns the true disturbance, the estimate and ``C_hat - C_true``."""
    n = len(omega)
    commanded = np.full(n, COMMANDED) if commanded is None else commanded
    uncommanded = np.zeros(n) if uncommanded is None else uncommanded
    theta = -np.cumsum(omega) * DT
    true, est, err, amp = (np.empty(n) for _ in range(4))
    for k in range(n):
        if switch and k in switch:
            canceller.set_enabled(switch[k])
        true[k] = disturbance(k, theta[k], omega[k])
        c_true = commanded[k] + uncommanded[k]
        out = canceller.step(FilterInput(c_true + true[k], omega[k], theta[k], commanded[k]))
        est[k], err[k], amp[k] = out.disturbance, out.torque_filtered - c_true, out.amplitude
        assert out.band == NO_BAND
    return {"true": true, "estimate": est, "error": err, "amplitude": amp, "theta": theta}


def unbalance(amplitude_ref: float, phase: float, omega_ref: float = 150.0):
    """An unbalance locked to the roller angle: ``A (w / w_ref)^2 sin(theta + phase)``."""
    return lambda k, theta, w: amplitude_ref * (w / omega_ref) ** 2 * math.sin(theta + phase)


def test_steady_disturbance_is_removed_and_identified() -> None:
    c = SynchronousCanceller(SynchronousCancellerConfig(), DT)
    r = run(c, np.full(2000, 150.0), unbalance(300.0, 0.7))
    late = slice(1000, None)
    assert np.abs(r["error"][late]).max() < 0.01 * 300.0
    assert r["amplitude"][-1] == pytest.approx(300.0, rel=1e-3)


def test_speed_sweep_over_the_whole_range() -> None:
    """62.8 -> 200 -> 62.8 rad/s within 4 s (+-68 rad/s^2, steeper than the anti-skid's speed
    changes): the amplitude follows w^2 through the regressor, the phasor stays constant."""
    half = np.linspace(62.8, 200.0, 2000)
    omega = np.concatenate([np.full(500, 62.8), half, half[::-1]])
    c = SynchronousCanceller(SynchronousCancellerConfig(), DT)
    r = run(c, omega, unbalance(300.0, -1.2))
    late = slice(500, None)
    peak = np.abs(r["true"][late]).max()  # 533 N m at 200 rad/s
    assert np.abs(r["error"][late]).max() < 0.01 * peak


@pytest.mark.parametrize("order", [1, 2])
def test_beating_disturbance_is_followed_as_the_loop_predicts(order: int) -> None:
    """Roller share locked to theta, wheelset share to the wheelset angle, which turns 0.2 %
    faster: in theta's frame a phasor turning at Delta = 0.002 w, followed with the loop's
    error |E(i Delta)| (closed form); the type-2 loop leaves (Delta tau)^2 of it.

    Tolerance of the closed form: the averaged loop leaves out the tracker's image at
    ``-f_rot`` (a real signal has both), a pole term of relative size
    ``0.5 A / (2 sin(w dt))``, ``A = 2 alpha`` the raw gain (``alpha = w_n dt``, ``sqrt(2) w_n dt``
    for order 2): 3.3 % (order 1), 4.7 % (order 2) at 150 rad/s; 1.25 times that bounds it
    (as in :func:`test_uncommanded_content_sees_the_exact_transfer`). The residual is a
    sinusoid at ``1.002 w`` (24 Hz) measured over 9 s, so its amplitude from the std is exact
    to well below that. A tracking time off by 10 % moves the residual by 10 % (order 1) or
    21 % (order 2), outside the window."""
    w, ratio, tau = 150.0, 1.002, 0.1
    a_roller, a_wheelset = 180.0, 200.0

    def beating(k, theta, omega):
        return a_roller * math.sin(theta + 0.3) + a_wheelset * math.sin(ratio * theta + 1.1)

    cfg = SynchronousCancellerConfig(tracking_time=tau, tracking_order=order)
    c = SynchronousCanceller(cfg, DT)
    r = run(c, np.full(12000, w), beating)
    late = slice(3000, None)
    residual = np.sqrt(2.0) * np.std(r["error"][late])  # amplitude of the left-over sinusoid
    exact = abs(complex(c.uncommanded_transfer(ratio * w / (2 * math.pi), w))) * a_wheelset
    assert residual == pytest.approx(exact, rel=0.02, abs=0.02)
    averaged = error_gain((ratio - 1.0) * w, tau, order) * a_wheelset  # closed form (Delta tau)^n
    alpha = (math.sqrt(2.0) if order == 2 else 1.0) * DT / tau
    image = 0.5 * 2.0 * alpha / (2.0 * math.sin(w * DT))
    assert residual == pytest.approx(averaged, rel=1.25 * image)
    if order == 2:
        assert residual < 0.002 * (a_roller + a_wheelset)


def test_start_from_rest_appear_and_vanish_without_a_larger_transient() -> None:
    """Zero phasors at the start, the disturbance already there; then it vanishes at 1.5 s and
    comes back with another phase at 3 s: the error never exceeds the disturbance amplitude and
    settles within 0.5 s each time."""
    amp = 400.0

    def stepping(k, theta, w):
        if 1500 <= k < 3000:
            return 0.0
        return amp * math.sin(theta + (0.4 if k < 1500 else 2.5))

    r = run(SynchronousCanceller(SynchronousCancellerConfig(), DT), np.full(4500, 150.0), stepping)
    assert np.abs(r["error"]).max() <= 1.02 * amp
    for start in (0, 1500, 3000):
        settled = slice(start + 500, start + 1500)
        assert np.abs(r["error"][settled]).max() < 0.02 * amp, start


def test_sliding_wheelset_speed_excursion() -> None:
    """The anti-skid's macro-slide: the rig wheelset speeds up by 8 rad/s in 0.15 s and is
    brought back; the canceller follows through the measured angle and speed."""
    t = np.arange(3000) * DT
    omega = 150.0 + 8.0 * np.clip(np.minimum((t - 1.0) / 0.15, (1.6 - t) / 0.3), 0.0, 1.0)
    r = run(SynchronousCanceller(SynchronousCancellerConfig(), DT), omega, unbalance(300.0, 0.2))
    assert np.abs(r["error"][700:]).max() < 0.01 * 300.0


def test_commanded_torque_passes_untouched_even_at_the_rotation_frequency() -> None:
    """Commanded content locked to the rotation (the worst case for a band-pass) is not a
    disturbance: the canceller leaves it; regressing C~ itself (reference = "none") removes it."""
    omega = np.full(3000, 150.0)
    theta = -np.cumsum(omega) * DT
    slow = 300.0 * np.sin(2 * math.pi * 3.0 * np.arange(3000) * DT)
    commanded = COMMANDED + 150.0 * np.sin(theta + 1.0) + slow
    none = lambda k, th, w: 0.0  # noqa: E731
    r = run(SynchronousCanceller(SynchronousCancellerConfig(), DT), omega, none, commanded=commanded)
    assert np.abs(r["error"]).max() < 1e-9
    blind = SynchronousCanceller(SynchronousCancellerConfig(reference="none"), DT)
    r_blind = run(blind, omega, none, commanded=commanded)
    assert np.abs(r_blind["error"][1500:]).max() > 100.0


@pytest.mark.parametrize("order", [1, 2])
@pytest.mark.parametrize("offset_hz", [0.3, 1.0, 5.0, -8.0, -20.0])
def test_uncommanded_content_sees_the_exact_transfer(offset_hz: float, order: int) -> None:
    """True torque the command does not explain, at ``f_rot + offset``: simulated gain and phase
    against the exact discrete transfer (``uncommanded_transfer``), and the closed form of the
    averaged loop (continuous, without the image term) as a coarse check."""
    w, n = 150.0, 8000
    f = w / (2 * math.pi) + offset_hz
    k = np.arange(n)
    uncommanded = 100.0 * np.sin(2 * math.pi * f * k * DT)
    none = lambda k, th, w: 0.0  # noqa: E731
    c = SynchronousCanceller(SynchronousCancellerConfig(tracking_order=order, tracking_time=0.1), DT)
    r = run(c, np.full(n, w), none, uncommanded=uncommanded)
    late = slice(4000, None)
    passed = uncommanded[late] + r["error"][late]  # what C_hat keeps of the content
    arg = 2 * math.pi * f * k[late] * DT
    (a_sin, a_cos), *_ = np.linalg.lstsq(np.column_stack([np.sin(arg), np.cos(arg)]), passed, rcond=None)
    measured = complex(a_sin, a_cos) / 100.0  # gain and phase of the passed sinusoid
    exact = complex(c.uncommanded_transfer(f, w))
    assert abs(measured - exact) < 1e-4
    # the averaged loop leaves out the image of the tracker at -f_rot (a real signal has both),
    # a pole term of size 0.5 A / |z - q*| ~ 0.5 A / (2 sin(w dt)) with A = 2 alpha the raw gain
    # (alpha = w_n dt, sqrt(2) w_n dt for order 2); it scales the notch's gain: tolerance
    # 1.25 x that times the closed form, plus 1e-3
    alpha = (math.sqrt(2.0) if order == 2 else 1.0) * DT / 0.1
    image = 0.5 * 2.0 * alpha / (2.0 * math.sin(w * DT))
    closed = error_gain(2 * math.pi * offset_hz, 0.1, order)
    assert abs(exact) == pytest.approx(closed, abs=1.25 * image * closed + 1e-3)
    assert abs(exact) < 1.02


def test_harmonics() -> None:
    """A disturbance with a second harmonic: one harmonic leaves it, two remove it."""

    def two(k, theta, w):
        return 300.0 * math.sin(theta + 0.2) + 60.0 * math.sin(2 * theta - 0.9)

    left = {}
    for n in (1, 2):
        r = run(SynchronousCanceller(SynchronousCancellerConfig(harmonics=n), DT), np.full(3000, 150.0), two)
        left[n] = np.sqrt(2.0) * np.std(r["error"][1500:])
    assert left[1] == pytest.approx(60.0, rel=0.05)
    assert left[2] < 0.01 * 60.0


def test_switching_on_mid_run_starts_from_current_estimates() -> None:
    c = SynchronousCanceller(SynchronousCancellerConfig(enabled=False), DT)
    r = run(c, np.full(2000, 150.0), unbalance(300.0, 0.7), switch={1000: True})
    np.testing.assert_allclose(r["error"][:1000], r["true"][:1000])  # off: C_hat = C~
    assert np.abs(r["error"][1000:]).max() < 0.01 * 300.0  # on: cancelled from the first tick


def test_channels_are_independent() -> None:
    c = SynchronousCanceller(SynchronousCancellerConfig(), DT, channels=2)
    for k in range(1500):
        theta = -150.0 * k * DT
        outs = c.step_all(
            [
                FilterInput(COMMANDED + 300.0 * math.sin(theta), 150.0, theta, COMMANDED),
                FilterInput(COMMANDED, 150.0, theta, COMMANDED),
            ]
        )
    assert outs[0].amplitude == pytest.approx(300.0, rel=1e-3)
    assert outs[1].amplitude == 0.0 and outs[1].torque_filtered == COMMANDED
    c.reset()
    idle = FilterInput(COMMANDED, 150.0, 0.0, COMMANDED)
    assert c.step_all([idle, idle])[0].amplitude == 0.0


def test_bad_config_and_inputs_are_rejected() -> None:
    with pytest.raises(ValidationError, match="tracking_time"):
        SynchronousCancellerConfig(tracking_time=0.0)
    with pytest.raises(ValueError, match="at least 10"):
        SynchronousCanceller(SynchronousCancellerConfig(tracking_time=0.01), dt=0.005)
    with pytest.raises(ValueError, match="dt"):
        SynchronousCanceller(dt=float("nan"))
    c = SynchronousCanceller(channels=2)
    with pytest.raises(ValueError, match="2 channels"):
        c.step_all([FilterInput(0.0, 150.0)])
    with pytest.raises(ValueError, match="non-finite"):
        c.step_all([FilterInput(float("inf"), 150.0), FilterInput(0.0, 150.0)])


@pytest.mark.parametrize("kind", [MultiStateFilter, SynchronousCanceller])
def test_each_filter_refuses_a_torque_count_other_than_its_channels(kind: type[DisturbanceFilter]) -> None:
    """The check both filters share (``DisturbanceFilter``): three torques for two channels are
    refused with the filter's own name; two are taken."""
    f = kind(dt=DT, channels=2)
    values = ([1.0, 2.0, 3.0], [150.0] * 3, [0.0] * 3, [0.0] * 3)
    with pytest.raises(ValueError, match=rf"^{kind.__name__}\.step_all: 2 channels, got 3 inputs$"):
        f.step_values(*values)
    assert len(f.step_values(*(v[:2] for v in values))) == 2
