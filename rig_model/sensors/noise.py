"""Seeded band-limited measurement noise on the rig sensors ``w_rm`` and ``T_mis`` (paper 3.1.3).

The paper's estimated torque contains a high-frequency noise term ``N(t)`` (section 3.4,
``C~ = C_s + C_D + N``); the rig produces it at the source, on the two measured signals: this
is the one noise generator, used by both rigs (:class:`rollerrig.rig_model.exudyn_rig.model.RigModel` and
:class:`rollerrig.rig_model.virtual_rig.VirtualRigSet`), one per wheelset. Each channel is
zero-mean white Gaussian noise through a digital Butterworth low-pass (``scipy.signal.butter``,
order ``order``, cutoff ``cutoff_hz``, at the sample time ``dt``), scaled so that its
stationary rms equals the configured value (exact, from the discrete Lyapunov equation of the
filter). The filter is run in before the first sample, so the rms holds from the start. The
same seed gives the same sequence (also after :meth:`MeasurementNoise.reset`); the two
channels are independent.

The levels are set in :class:`rollerrig.rig_model.config.SensorNoiseConfig` (off unless enabled).

Example::

    noise = MeasurementNoise(SensorNoiseConfig(enabled=True), dt=1e-3, seed=1)
    sample = noise.step()
    w_rm_measured = w_rm + sample.w_rm           # rad/s
    t_mis_measured = t_mis + sample.t_mis        # N, scaled rig
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray
from scipy import linalg, signal

from rollerrig.rig_model.config import SensorNoiseConfig


@dataclass(frozen=True)
class NoiseSample:
    """Noise to add to one tick's measurements."""

    w_rm: float
    """Roller speed noise [rad/s]."""
    t_mis: float
    """Tangential support force noise, scaled rig [N]."""


class MeasurementNoise:
    """Two independent channels of seeded, low-pass filtered Gaussian noise.

    Samples are generated in blocks of ``BLOCK`` ticks with ``scipy.signal.sosfilt`` (the filter
    state carried from block to block), so a tick costs a buffer read. The first block is made at
    :meth:`reset`; each next one ``lead`` ticks before the current one runs out (0 <= lead <
    ``BLOCK``), so that the generators of several wheelsets, given different leads, refill in
    different ticks instead of all in one (a refill costs about 0.1-0.3 ms, the budget of a whole
    HIL period is 1 ms; 0.32-0.53 ms measured inside a 3D run). :meth:`prepare` makes the next
    block earlier, when the caller has time for it (a paced run: in the slack of a tick's wait).
    The lead and ``prepare`` change when the work is done, not the sequence.
    """

    BLOCK = 1024
    """Samples generated per refill."""

    def __init__(self, config: SensorNoiseConfig, dt: float, seed: int, lead: int = 0) -> None:
        if not (math.isfinite(dt) and dt > 0.0):
            raise ValueError(f"MeasurementNoise: dt must be a positive number of seconds, got {dt!r}")
        if config.cutoff_hz >= 0.5 / dt:
            raise ValueError(
                f"MeasurementNoise: cutoff_hz = {config.cutoff_hz} must be below the Nyquist "
                f"frequency 1 / (2 dt) = {0.5 / dt:g} Hz"
            )
        if not 0 <= lead < self.BLOCK:
            raise ValueError(f"MeasurementNoise: lead must be in [0, {self.BLOCK}) ticks, got {lead!r}")
        self.config = config
        self.dt = dt
        self.seed = seed
        self._refill_at = self.BLOCK - lead  # index in the current block at which the next is made
        z, p, k = signal.butter(config.order, config.cutoff_hz, fs=1.0 / dt, output="zpk")
        self._sos = signal.zpk2sos(z, p, k)
        # variance of the filter output for unit white input: C P C^T + D^2, P = A P A^T + B B^T
        a, b, c, d = signal.zpk2ss(z, p, k)
        p_state = linalg.solve_discrete_lyapunov(a, b @ b.T)
        unit_var = float((c @ p_state @ c.T)[0, 0] + d[0, 0] ** 2)
        self._gain = np.array([[config.w_rm_rms], [config.t_mis_rms]]) / math.sqrt(unit_var)
        # burn-in long enough for the zero initial state to decay to 1e-12 (stationary start)
        self._n_burn = math.ceil(math.log(1e-12) / math.log(float(np.max(np.abs(p)))))
        self.reset()

    def reset(self) -> None:
        """Restart the sequence from ``seed``; the filter state starts stationary (burn-in)."""
        self._rng = np.random.default_rng(self.seed)
        self._zi = np.zeros((self._sos.shape[0], 2, 2))  # (section, channel, state)
        self._filtered(self._n_burn)
        self._buffer: list[list[float]] = self._block() if self.config.enabled else [[], []]
        self._pending: list[list[float]] | None = None
        self._next = 0

    def _filtered(self, n: int) -> NDArray[np.float64]:
        """``n`` new samples per channel of unit-white noise through the low-pass, shape (2, n)."""
        e = self._rng.standard_normal((2, n))
        out, self._zi = signal.sosfilt(self._sos, e, axis=-1, zi=self._zi)
        return out

    def _block(self) -> list[list[float]]:
        """The next ``BLOCK`` samples, scaled: two lists of floats."""
        return (self._gain * self._filtered(self.BLOCK)).tolist()

    @property
    def prepared(self) -> bool:
        """The next block is made (or there is none to make: noise off)."""
        return not self.config.enabled or self._pending is not None

    def prepare(self) -> bool:
        """Make the next block now if it is not made yet; True if this call made it."""
        if self.prepared:
            return False
        self._pending = self._block()
        return True

    def step(self) -> NoiseSample:
        """Noise to add to this tick's ``w_rm`` [rad/s] and ``T_mis`` [N, scaled]."""
        return NoiseSample(*self.step_values())

    def step_values(self) -> tuple[float, float]:
        """:meth:`step` as plain floats ``(w_rm, t_mis)`` (the per-tick path of the sensors)."""
        if not self.config.enabled:
            return 0.0, 0.0
        i = self._next
        if i == self._refill_at:
            self.prepare()
        if i == self.BLOCK:
            self._buffer, self._pending = self._pending, None
            i = 0
        self._next = i + 1
        return self._buffer[0][i], self._buffer[1][i]
