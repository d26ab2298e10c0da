"""Multi-state band-pass filter removing the imbalance disturbance from the torque estimate.

Paper section 3.4 (Figs 9-10) with the disturbance model of section 3.1.3: the estimated torque
is ``C~(t) = C_s(t) + C_D(t) + N(t)`` with the imbalance term ``C_D(t) = A(t) sin(omega t + phi)``
at the wheel rotation frequency ``f = omega / (2 pi)``, ``omega`` in [62.8, 200] rad/s
(10-31.8 Hz). A band-pass with unit gain and zero phase at ``f`` extracts ``C_Df ~ C_D``, which is
subtracted: ``C_hat = C~ - C_Df``. A 6th-order elliptic band-pass meets "gain 1, phase 0" only
in a narrow window around its centre, so the range is split into sub-bands, one filter each;
all filters run on every tick (no state jump when the selector switches) and the selector picks
the band that holds the current ``omega``.

Design (exact, on the bilinear-warped axis ``W = tan(pi f / fs)``): an elliptic band-pass with
edges ``W0 / k`` and ``W0 k`` has a response that depends on ``W / W0`` only, with gain 1 and
phase 0 at ``W0`` (odd prototype order 3), ``|H|`` symmetric and the phase antisymmetric in
``log(W / W0)``. Hence the window where ``| |H| - 1 | <= margin * gain_tolerance`` and
``|arg H| <= margin * phase_tolerance`` is ``[W0 / r, W0 r]`` with ``r`` from one normalised
prototype. A wider passband (larger ``k``) widens the window but moves the lower transition band
towards the slow true torque; ``k`` is the largest value for which the lowest filter still has
``|H| <= slow_leakage`` over ``slow_band_hz`` (then ``C_hat`` passes the slow torque with gain
``1 +- slow_leakage`` whichever band is active, since ``|1 - H|`` lies in ``1 +- |H|``). The same
relative width is used for every band: widening the upper bands as well would pull their lower
edges down to the lowest band's and strip the 5-10 Hz true-torque content whichever band is
active. The range is tiled by ``n = ceil(log(W_max / W_min) / log(r**2))`` equal (warped,
logarithmic) sub-bands; band ``i`` starts at its filter's lower window edge and ends below the
upper one.

The price of the wide passbands: content at 5-10 Hz next to the disturbance range is altered
(``|1 - H|`` well above 1 at 8 Hz in the lower bands): the elliptic transition band lies right
below 10 Hz whatever the passband width. ``benchmarks/filter_bank.py`` prints the bands, their
achieved gain and phase errors, the slow-band leakage and ``|1 - H|`` at 8 Hz, and the cost per
tick (``docs/filters.md``).

Not done: no loop-delay compensation (the disturbance is extracted from the very signal it is
subtracted from, in the same tick, so no known delay lies between them).

All bands run on every tick, also while the filter is switched off
(:meth:`MultiStateFilter.set_enabled`): switched on in the middle of a run it starts from the
current filter states, not stale ones.

Example::

    >>> flt = MultiStateFilter(MultiStateFilterConfig(), dt=1e-3)
    >>> out = flt.step(FilterInput(torque_estimate_full=12000.0, omega=150.0))  # N m, rad/s
    >>> out.band, flt.bands[out.band][0] <= 150.0 < flt.bands[out.band][1]
    (13, True)
    >>> out.torque_filtered == 12000.0 - out.disturbance
    True
"""

from __future__ import annotations

import bisect
import math
from abc import ABC, abstractmethod
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Literal

import numpy as np
from numpy.typing import ArrayLike, NDArray
from pydantic import Field, model_validator
from scipy import optimize, signal

from rollerrig.rig_model.base.config import StrictModel

NO_BAND = -1
"""``FilterOutput.band`` when ``omega`` lies outside [omega_min, omega_max]: nothing is subtracted."""

PROTOTYPE_ORDER = 3
"""Elliptic low-pass prototype order; the band-pass is of order 2 * 3 = 6 (paper 3.4)."""


class MultiStateFilterConfig(StrictModel):
    """Multi-state filter settings (paper 3.4; ``[hil.filter] kind = "elliptic_bank"``, the
    default). Frequencies: ``omega`` in rad/s, others in Hz."""

    kind: Literal["elliptic_bank"] = "elliptic_bank"
    enabled: bool = Field(True, description="False: C_hat = C~ (the bank still runs)")
    omega_min: float = Field(62.8, gt=0.0, description="lower end of the imbalance range [rad/s]")
    omega_max: float = Field(200.0, gt=0.0, description="upper end of the imbalance range [rad/s]")
    ripple_db: float = Field(0.1, gt=0.0, le=3.0, description="elliptic passband ripple rp [dB]")
    stopband_db: float = Field(32.0, gt=0.0, le=120.0, description="elliptic stopband rs [dB]")
    gain_tolerance: float = Field(0.05, gt=0.0, lt=1.0, description="required | |H| - 1 | in band")
    phase_tolerance_deg: float = Field(5.0, gt=0.0, lt=90.0, description="required |arg H| [deg]")
    design_margin: float = Field(
        0.9, gt=0.0, le=1.0, description="fraction of the tolerances the windows are designed to"
    )
    slow_band_hz: tuple[float, float] = Field(
        (0.5, 3.0), description="true-torque band [Hz] every band-pass must reject"
    )
    slow_leakage: float = Field(
        0.03, gt=0.0, lt=1.0, description="max |H| of every band-pass over slow_band_hz"
    )
    passband_ratio: float | None = Field(
        None,
        gt=1.0,
        description="passband edge ratio f2/f1 on the warped axis; None = widest meeting slow_leakage",
    )

    @model_validator(mode="after")
    def _check_ranges(self) -> MultiStateFilterConfig:
        if not self.omega_min < self.omega_max:
            raise ValueError(f"omega_min ({self.omega_min}) must be < omega_max ({self.omega_max})")
        low, high = self.slow_band_hz
        if not 0.0 < low < high < self.omega_min / (2.0 * math.pi):
            raise ValueError(
                f"slow_band_hz {self.slow_band_hz} must satisfy 0 < low < high < "
                f"omega_min / (2 pi) = {self.omega_min / (2.0 * math.pi):.3f} Hz"
            )
        if 10.0 ** (-self.stopband_db / 20.0) >= self.slow_leakage:
            raise ValueError(
                f"stopband_db = {self.stopband_db} gives a stopband gain "
                f"{10.0 ** (-self.stopband_db / 20.0):.4f} >= slow_leakage = {self.slow_leakage}"
            )
        return self


@dataclass(slots=True)
class FilterInput:
    """One tick's input of a disturbance filter (the bank or the synchronous canceller)."""

    torque_estimate_full: float  # C~ [N m], full scale
    omega: float  # estimated wheel speed w_hat [rad/s] (its sign is ignored by the bank)
    roller_angle: float = 0.0  # measured roller angle [rad] (the canceller's reference)
    reference_torque_full: float = 0.0  # motor torque commanded over the interval C~ reflects [N m]


@dataclass(slots=True)
class FilterOutput:
    """One tick of a disturbance filter (full-scale torques [N m])."""

    torque_filtered: float  # C_hat = C~ - C_Df
    disturbance: float  # C_Df, the subtracted estimate (0 when nothing is subtracted)
    band: int  # the bank's selected band, or NO_BAND (-1): off, out of range, or the canceller
    amplitude: float = math.nan  # the canceller's first-harmonic amplitude [N m] (NaN: the bank)
    phase: float = math.nan  # the canceller's first-harmonic phase [rad] (NaN: the bank)


@dataclass(frozen=True)
class BandReport:
    """Achieved response of one band-pass, from its digital frequency response."""

    index: int
    omega_low: float
    """Sub-band lower edge [rad/s]."""
    omega_high: float
    """Sub-band upper edge [rad/s]."""
    centre_hz: float
    """Zero-phase centre (prewarped geometric centre) [Hz]."""
    passband_hz: tuple[float, float]
    """Elliptic passband edges f1, f2 [Hz]."""
    max_gain_error: float
    """max over the sub-band of | |H| - 1 |."""
    max_phase_error_deg: float
    """max over the sub-band of |arg H| [deg]."""
    gain_at_probe: float
    """|H| at the probe frequency (default 8 Hz): how much of that content is subtracted."""
    passthrough_at_probe: float
    """|1 - H| at the probe frequency: gain of C~ -> C_hat there."""
    slow_leakage: float
    """max |H| over the slow band."""
    slow_passthrough_error: float
    """max over the slow band of | |1 - H| - 1 |."""


class DisturbanceFilter(ABC):
    """A disturbance filter serving all wheelsets, as the diagram uses it: the bank
    (:class:`MultiStateFilter`) or the synchronous canceller. A filter implements ``reset``,
    ``set_enabled`` and ``step_values`` (one sequence per :class:`FilterInput` field, one
    :class:`FilterOutput` tuple per channel; :mod:`rollerrig.hil_blocks.block`); ``step`` and ``step_all``
    on records follow from it. The on/off switch (``set_enabled``) and the channel count check of
    ``step_values`` are the same for every filter and live here."""

    channels: int
    """Wheelsets served, one input of each ``step_values`` sequence per channel."""
    enabled: bool
    """Whether the estimate is subtracted (True) or ``C~`` passes through (False)."""

    @abstractmethod
    def reset(self) -> None:
        """Back to the initial state."""

    def set_enabled(self, enabled: bool) -> None:
        """Subtract the disturbance estimate (True) or pass ``C~`` through (False); the filter
        keeps running either way (its state follows ``C~``), so that switching it on later starts
        from a settled estimate."""
        self.enabled = bool(enabled)

    def _check_channels(self, torques_full: Sequence[float]) -> None:
        """ValueError unless ``step_values`` was given one torque per channel."""
        if len(torques_full) != self.channels:
            raise ValueError(
                f"{type(self).__name__}.step_all: {self.channels} channels, got {len(torques_full)} inputs"
            )

    @abstractmethod
    def step_values(
        self,
        torques_full: Sequence[float],
        omegas: Sequence[float],
        roller_angles: Sequence[float],
        reference_torques_full: Sequence[float],
    ) -> list[tuple[float, float, int, float, float]]:
        """One tick of every channel on plain floats."""

    def step(self, u: FilterInput) -> FilterOutput:
        """One tick of a one-channel filter."""
        return self.step_all([u])[0]

    def step_all(self, inputs: list[FilterInput]) -> list[FilterOutput]:
        """One tick of every channel (``inputs`` in channel order)."""
        values = self.step_values(
            [u.torque_estimate_full for u in inputs],
            [u.omega for u in inputs],
            [u.roller_angle for u in inputs],
            [u.reference_torque_full for u in inputs],
        )
        return [FilterOutput(*v) for v in values]


def sos_bank_tick(
    b0: np.ndarray,
    b1: np.ndarray,
    b2: np.ndarray,
    a1: np.ndarray,
    a2: np.ndarray,
    z1: np.ndarray,
    z2: np.ndarray,
    v: np.ndarray,
    tmp: np.ndarray,
) -> None:
    """One tick of a bank of biquad cascades in direct form II transposed, every column at once:
    ``v[0]`` holds the inputs, ``v[s + 1]`` receives the output of section ``s`` (so ``v[-1]`` the
    bank's outputs); coefficients and states ``(n_sections, n_columns)``, ``tmp`` scratch of
    that shape. Per section: ``y = b0 x + z1``, ``z1 <- b1 x - a1 y + z2``, ``z2 <- b2 x - a2 y``
    (``scipy.signal.sosfilt``'s recursion). The one copy of the maths: :class:`_SosBank` and the
    compiled tick (:mod:`rollerrig.compiled_tick`) call it."""
    n_sections = b0.shape[0]
    for s in range(n_sections):
        y = v[s + 1]
        np.multiply(b0[s], v[s], y)
        y += z1[s]
    x_in, y_out = v[:n_sections], v[1:]
    np.multiply(b1, x_in, z1)
    np.multiply(a1, y_out, tmp)
    z1 -= tmp
    z1 += z2
    np.multiply(b2, x_in, z2)
    np.multiply(a2, y_out, tmp)
    z2 -= tmp


def select_band(edges: Sequence[float], omega: float) -> int:
    """Band index holding ``|omega|`` [rad/s] of the sub-bands between consecutive ``edges``
    (``edges[i] <= |omega| < edges[i + 1]``, the last band also ``|omega| == edges[-1]``), or
    ``NO_BAND`` outside."""
    w = abs(omega)
    n_edges = len(edges)
    i = bisect.bisect_right(edges, w) - 1
    if w == edges[n_edges - 1]:
        return i - 1
    return i if 0 <= i < n_edges - 1 else NO_BAND


def bank_channel(
    edges: Sequence[float], outputs: np.ndarray, first: int, enabled: bool, torque: float, omega: float
) -> tuple[float, float, int]:
    """``(C_hat, C_Df, band)`` of one channel of the bank: the output of the band holding
    ``omega`` (``outputs[first + band]``, ``first`` the channel's first column) is subtracted
    from ``torque`` while ``enabled``; nothing outside the bands or when off."""
    if not enabled:
        return torque, 0.0, NO_BAND
    band = select_band(edges, omega)
    disturbance = float(outputs[first + band]) if band != NO_BAND else 0.0
    return torque - disturbance, disturbance, band


class _SosBank:
    """All biquads of all bands of ``channels`` independent channels in direct form II
    transposed, one vectorised update per tick.

    Coefficients are stored section-major, ``(n_sections, channels x n_bands)`` (channel-major
    columns), so that ``b0[s]`` is a contiguous row. Same recursion and state convention as
    ``scipy.signal.sosfilt``.
    """

    def __init__(self, sos_bank: NDArray[np.float64], channels: int = 1) -> None:
        sos = np.tile(np.asarray(sos_bank, dtype=float), (channels, 1, 1))  # (C x B, n_sections, 6)
        if not np.allclose(sos[:, :, 3], 1.0):
            raise ValueError("_SosBank: SOS sections must be normalised (a0 = 1)")
        coeffs = np.ascontiguousarray(np.transpose(sos, (1, 0, 2)))  # (S, B, 6)
        self.b0, self.b1, self.b2 = (coeffs[:, :, i].copy() for i in range(3))
        self.a1, self.a2 = coeffs[:, :, 4].copy(), coeffs[:, :, 5].copy()
        self.n_sections, self.n_columns = self.b0.shape
        self.channels = channels
        self.z1 = np.zeros_like(self.b0)
        self.z2 = np.zeros_like(self.b0)
        # signal through the cascade: row 0 the input, row s + 1 the output of section s, so that
        # the section inputs are rows [0, S) and the section outputs rows [1, S] (views, no copy)
        self._v = np.zeros((self.n_sections + 1, self.n_columns))
        self._output = self._v[-1]
        # row 0 as (n_bands, channels), a view: assigning one value per channel fills every band
        self._input_by_band = self._v[0].reshape(channels, -1).T
        self._tmp = np.zeros_like(self.b0)

    def reset(self) -> None:
        self.z1[:] = 0.0
        self.z2[:] = 0.0

    def tick(self, u: float | Sequence[float]) -> NDArray[np.float64]:
        """Feed ``u`` (one value, or a list or tuple of one per channel) to every band; return the
        outputs of all bands, channel-major (a view, copy to keep).

        Per section: ``y = b0 x + z1``, ``z1 <- b1 x - a1 y + z2``, ``z2 <- b2 x - a2 y``.
        """
        if isinstance(u, (list, tuple)):
            self._input_by_band[:] = u
        else:
            self._v[0] = u
        sos_bank_tick(self.b0, self.b1, self.b2, self.a1, self.a2, self.z1, self.z2, self._v, self._tmp)
        return self._output


def _prototype_zpk(passband_ratio: float, ripple_db: float, stopband_db: float):
    """Analog elliptic band-pass normalised to centre 1 rad/s, edges 1/k and k (k**2 = ratio)."""
    k = math.sqrt(passband_ratio)
    return signal.ellip(
        PROTOTYPE_ORDER,
        ripple_db,
        stopband_db,
        [1.0 / k, k],
        btype="bandpass",
        analog=True,
        output="zpk",
    )


def _window_half_ratio(zpk, gain_tol: float, phase_tol_deg: float) -> float:
    """``r > 1`` such that the band-pass meets both tolerances on [W0 / r, W0 r] (first crossing)."""

    def excess(x: NDArray[np.float64] | float) -> NDArray[np.float64]:
        _, h = signal.freqs_zpk(*zpk, worN=np.atleast_1d(x))
        gain_err = np.abs(np.abs(h) - 1.0) / gain_tol
        phase_err = np.abs(np.angle(h, deg=True)) / phase_tol_deg
        return np.maximum(gain_err, phase_err) - 1.0

    grid = np.geomspace(1.0, 10.0, 4001)
    bad = np.flatnonzero(excess(grid) > 0.0)
    if bad.size == 0 or bad[0] == 0:
        raise ValueError("MultiStateFilter: no tolerance window found around the band centre")
    i = bad[0]
    return optimize.brentq(lambda x: float(excess(x)[0]), grid[i - 1], grid[i], xtol=1e-13)


class MultiStateFilter(DisturbanceFilter):
    """Bank of 6th-order elliptic band-passes with a speed-driven selector (paper 3.4, Fig 10).

    ``MultiStateFilter(config, dt, channels)``; ``bands`` lists the sub-bands ``(low, high)``
    [rad/s] that tile [omega_min, omega_max] without gaps (band ``i`` holds
    ``low <= |omega| < high``, the last one also ``|omega| == omega_max``). ``step(u)`` runs
    every filter once and returns :class:`FilterOutput`; with ``channels = n`` (the wheelsets of
    the diagram) one bank serves ``n`` independent signals in one vectorised update, through
    ``step_all(inputs)``.
    """

    def __init__(
        self, config: MultiStateFilterConfig | None = None, dt: float = 1e-3, channels: int = 1
    ) -> None:
        self.config = config if config is not None else MultiStateFilterConfig()
        if not (math.isfinite(dt) and dt > 0.0):
            raise ValueError(f"MultiStateFilter: dt must be a positive number of seconds, got {dt!r}")
        self.dt = dt
        self.fs = 1.0 / dt
        cfg = self.config
        if cfg.omega_max >= math.pi * self.fs:
            raise ValueError(
                f"MultiStateFilter: omega_max = {cfg.omega_max} rad/s must be below the Nyquist "
                f"frequency pi / dt = {math.pi * self.fs:.1f} rad/s"
            )
        self._gain_tol = cfg.design_margin * cfg.gain_tolerance
        self._phase_tol = cfg.design_margin * cfg.phase_tolerance_deg
        self._w_min = self._warp(cfg.omega_min / (2.0 * math.pi))
        self._w_max = self._warp(cfg.omega_max / (2.0 * math.pi))

        if cfg.passband_ratio is None:
            ratio = self._widest_ratio()
        else:
            ratio = cfg.passband_ratio
            leak = self._lowest_band_leakage(ratio)
            if leak > cfg.slow_leakage:
                raise ValueError(
                    f"MultiStateFilter: passband_ratio = {ratio} lets |H| = {leak:.4f} of the "
                    f"slow band {cfg.slow_band_hz} Hz through the lowest band "
                    f"(slow_leakage = {cfg.slow_leakage}); use a smaller ratio"
                )
        self.passband_ratio = ratio
        self.window_half_ratio = _window_half_ratio(
            _prototype_zpk(ratio, cfg.ripple_db, cfg.stopband_db), self._gain_tol, self._phase_tol
        )
        self._build_bank()
        if channels < 1:
            raise ValueError(f"MultiStateFilter: channels must be >= 1, got {channels!r}")
        self.channels = channels
        self._bank = _SosBank(self.sos, channels)
        self._first_columns = [i * self.n_bands for i in range(channels)]  # of each channel's bands
        self.enabled = cfg.enabled

    # ---------------------------------------------------------------- design
    def _warp(self, f_hz: float | NDArray[np.float64]) -> NDArray[np.float64] | float:
        return np.tan(np.pi * np.asarray(f_hz) / self.fs)

    def _unwarp(self, w: float | NDArray[np.float64]) -> NDArray[np.float64] | float:
        return self.fs / np.pi * np.arctan(w)

    def _lowest_band_leakage(self, ratio: float) -> float:
        """max |H| over the slow band of the lowest filter for passband ratio ``ratio``."""
        cfg = self.config
        zpk = _prototype_zpk(ratio, cfg.ripple_db, cfg.stopband_db)
        centre = self._w_min * _window_half_ratio(zpk, self._gain_tol, self._phase_tol)
        slow = self._warp(np.linspace(*cfg.slow_band_hz, 401)) / centre
        _, h = signal.freqs_zpk(*zpk, worN=slow)
        return float(np.max(np.abs(h)))

    def _widest_ratio(self) -> float:
        """Largest passband ratio whose lowest filter keeps |H| <= slow_leakage (bisection)."""
        limit = self.config.slow_leakage
        lo, hi = 1.0 + 1e-3, 100.0
        if self._lowest_band_leakage(lo) > limit:
            raise ValueError(
                f"MultiStateFilter: even the narrowest band-pass leaks more than slow_leakage = "
                f"{limit} in slow_band_hz = {self.config.slow_band_hz}; raise omega_min or "
                "stopband_db"
            )
        if self._lowest_band_leakage(hi) <= limit:
            return hi
        for _ in range(60):
            mid = math.sqrt(lo * hi)
            if self._lowest_band_leakage(mid) <= limit:
                lo = mid
            else:
                hi = mid
            if hi / lo < 1.0 + 1e-9:
                break
        return lo

    def _build_bank(self) -> None:
        cfg = self.config
        r = self.window_half_ratio
        n_bands = math.ceil(math.log(self._w_max / self._w_min) / math.log(r * r) - 1e-12)
        step = (self._w_max / self._w_min) ** (1.0 / n_bands)
        w_edges = self._w_min * step ** np.arange(n_bands + 1)
        self._w_centres = w_edges[:-1] * r  # lower sub-band edge = lower window edge W0 / r
        k = math.sqrt(self.passband_ratio)
        sos = []
        for w0 in self._w_centres:
            f1, f2 = self._unwarp(w0 / k), self._unwarp(w0 * k)
            sos.append(
                signal.ellip(
                    PROTOTYPE_ORDER,
                    cfg.ripple_db,
                    cfg.stopband_db,
                    [f1, f2],
                    btype="bandpass",
                    output="sos",
                    fs=self.fs,
                )
            )
        self.sos: NDArray[np.float64] = np.array(sos)
        """SOS of every band, shape (n_bands, 3, 6), scipy layout."""
        edges = 2.0 * math.pi * self._unwarp(w_edges)  # omega = 2 pi f, f = fs / pi * atan(W)
        edges[0], edges[-1] = cfg.omega_min, cfg.omega_max
        self._edges: list[float] = [float(e) for e in edges]
        self.bands: list[tuple[float, float]] = list(zip(self._edges[:-1], self._edges[1:], strict=True))
        """Sub-bands (low, high) [rad/s], consecutive, covering [omega_min, omega_max]."""
        self.centres_hz = self._unwarp(self._w_centres)
        """Zero-phase centre of each band-pass [Hz]."""
        self.passbands_hz = [
            (float(self._unwarp(w0 / k)), float(self._unwarp(w0 * k))) for w0 in self._w_centres
        ]
        """Elliptic passband edges (f1, f2) of each band-pass [Hz]."""

    # ---------------------------------------------------------------- analysis
    @property
    def n_bands(self) -> int:
        return len(self.bands)

    def frequency_response(self, freq_hz: ArrayLike) -> NDArray[np.complex128]:
        """Complex response of every band-pass at ``freq_hz``: shape (n_bands, len(freq_hz))."""
        f = np.atleast_1d(np.asarray(freq_hz, dtype=float))
        return np.array([signal.sosfreqz(s, worN=f, fs=self.fs)[1] for s in self.sos])

    def band_reports(self, probe_hz: float = 8.0, n_points: int = 400) -> list[BandReport]:
        """Achieved worst gain/phase error per band (dense grid in the sub-band) and leakages."""
        slow = np.linspace(*self.config.slow_band_hz, n_points)
        h_slow = self.frequency_response(slow)
        h_probe = self.frequency_response([probe_hz])[:, 0]
        reports = []
        for i, (lo, hi) in enumerate(self.bands):
            f = np.linspace(lo, hi, n_points) / (2.0 * math.pi)
            h = signal.sosfreqz(self.sos[i], worN=f, fs=self.fs)[1]
            reports.append(
                BandReport(
                    index=i,
                    omega_low=lo,
                    omega_high=hi,
                    centre_hz=float(self.centres_hz[i]),
                    passband_hz=self.passbands_hz[i],
                    max_gain_error=float(np.max(np.abs(np.abs(h) - 1.0))),
                    max_phase_error_deg=float(np.max(np.abs(np.angle(h, deg=True)))),
                    gain_at_probe=float(abs(h_probe[i])),
                    passthrough_at_probe=float(abs(1.0 - h_probe[i])),
                    slow_leakage=float(np.max(np.abs(h_slow[i]))),
                    slow_passthrough_error=float(np.max(np.abs(np.abs(1.0 - h_slow[i]) - 1.0))),
                )
            )
        return reports

    def run_bank(self, torque_estimate: ArrayLike) -> NDArray[np.float64]:
        """Outputs of every band-pass for a whole signal, shape (n_samples, n_bands).

        Starts from zero state and uses the same per-tick kernel as :meth:`step`; the state of
        this filter is not touched. For offline analysis and tests.
        """
        u = np.asarray(torque_estimate, dtype=float)
        if u.ndim != 1 or not np.all(np.isfinite(u)):
            raise ValueError("MultiStateFilter.run_bank: torque_estimate must be a finite 1-D array")
        bank = _SosBank(self.sos)
        out = np.empty((u.size, self.n_bands))
        for n, un in enumerate(u):
            out[n] = bank.tick(float(un))
        return out

    # ---------------------------------------------------------------- runtime
    def select_band(self, omega: float) -> int:
        """Band index holding ``|omega|`` [rad/s], or ``NO_BAND`` outside [omega_min, omega_max]."""
        return select_band(self._edges, omega)

    def reset(self) -> None:
        """Zero the state of every band-pass."""
        self._bank.reset()

    def step_values(
        self, torques_full: Sequence[float], omegas: Sequence[float], *_unused: Sequence[float]
    ) -> list[tuple[float, float, int, float, float]]:
        """:meth:`step_all` on plain floats, one value per channel in each argument (the fields of
        :class:`FilterInput` in order; the bank uses neither the roller angles nor the reference
        torques, the last two); per channel the fields of :class:`FilterOutput` in order,
        ``(torque_filtered, disturbance, band, amplitude, phase)``; the selected band's output is
        subtracted while :attr:`enabled`."""
        self._check_channels(torques_full)
        for torque, omega in zip(torques_full, omegas, strict=True):
            if not (math.isfinite(torque) and math.isfinite(omega)):
                raise ValueError(
                    f"MultiStateFilter.step: non-finite input torque_estimate={torque!r}, omega={omega!r}"
                )
        outputs = self._bank.tick(torques_full if self.channels > 1 else torques_full[0])
        edges, enabled, nan = self._edges, self.enabled, math.nan
        return [
            (*bank_channel(edges, outputs, first, enabled, torque, omega), nan, nan)
            for first, torque, omega in zip(self._first_columns, torques_full, omegas, strict=True)
        ]
