"""Multi-state filter bank: per-band design table and per-tick cost of the sensor-side blocks.

Usage: ``.venv/bin/python benchmarks/filter_bank.py [--dt 1e-3] [--ticks 20000]``

Prints, for every band of the default :class:`MultiStateFilterConfig`: the sub-band [rad/s]
and [Hz], the zero-phase centre, the elliptic passband edges, the worst gain and phase error in
the sub-band, |H| and |1 - H| at 8 Hz (how true-torque content at 8 Hz is affected) and the
worst |H| over the slow band 0.5-3 Hz. Then the wall-clock cost per tick of
``MultiStateFilter.step``, of one ``scipy.signal.sosfilt`` call per band with state (the
approach the vectorised bank replaces), of ``TorqueEstimator.step`` and ``MeasurementNoise.step``.
"""

from __future__ import annotations

import argparse
import itertools
import math
import time

import numpy as np
from quick import add_quick_flag, apply_quick
from scipy import signal

from rollerrig.hil_blocks.estimator import EstimatorConfig, EstimatorInput, TorqueEstimator
from rollerrig.hil_blocks.multistate_filter import FilterInput, MultiStateFilter, MultiStateFilterConfig
from rollerrig.rig_model.base.scaling import Scaling
from rollerrig.rig_model.config import SensorNoiseConfig
from rollerrig.rig_model.sensors import MeasurementNoise


def per_tick_us(fn, ticks: int) -> float:
    """Best of 3 runs of ``ticks`` calls, microseconds per call."""
    best = math.inf
    for _ in range(3):
        t0 = time.perf_counter()
        for _ in range(ticks):
            fn()
        best = min(best, time.perf_counter() - t0)
    return best / ticks * 1e6


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--dt", type=float, default=1e-3, help="HIL sample time [s]")
    parser.add_argument("--ticks", type=int, default=20000, help="ticks per timing run")
    add_quick_flag(parser)
    args = apply_quick(parser.parse_args(), ticks=300)

    t0 = time.perf_counter()
    flt = MultiStateFilter(MultiStateFilterConfig(), dt=args.dt)
    build_ms = (time.perf_counter() - t0) * 1e3
    cfg = flt.config
    print(
        f"MultiStateFilter: dt = {args.dt:g} s, {flt.n_bands} bands over "
        f"[{cfg.omega_min}, {cfg.omega_max}] rad/s, elliptic N=6, rp = {cfg.ripple_db} dB, "
        f"rs = {cfg.stopband_db} dB"
    )
    print(
        f"passband ratio f2/f1 (warped) = {flt.passband_ratio:.4f}, tolerance window ratio = "
        f"{flt.window_half_ratio**2:.5f} (designed to {cfg.design_margin:g} x "
        f"+-{cfg.gain_tolerance:g} / +-{cfg.phase_tolerance_deg:g} deg), design time "
        f"{build_ms:.0f} ms"
    )
    header = (
        f"{'band':>4} {'omega_lo':>8} {'omega_hi':>8} {'f_lo':>6} {'f_hi':>6} {'f0':>6} "
        f"{'f1':>6} {'f2':>6} {'|g-1|max':>9} {'|ph|max':>8} {'|H|8Hz':>7} {'|1-H|8Hz':>8} "
        f"{'|H|slow':>8}"
    )
    print(header)
    print("-" * len(header))
    reports = flt.band_reports(probe_hz=8.0)
    for r in reports:
        print(
            f"{r.index:4d} {r.omega_low:8.2f} {r.omega_high:8.2f} "
            f"{r.omega_low / (2 * math.pi):6.2f} {r.omega_high / (2 * math.pi):6.2f} "
            f"{r.centre_hz:6.2f} {r.passband_hz[0]:6.2f} {r.passband_hz[1]:6.2f} "
            f"{r.max_gain_error:9.5f} {r.max_phase_error_deg:8.3f} {r.gain_at_probe:7.3f} "
            f"{r.passthrough_at_probe:8.3f} {r.slow_leakage:8.4f}"
        )
    print(
        f"worst over all bands: |gain - 1| = {max(r.max_gain_error for r in reports):.5f}, "
        f"|phase| = {max(r.max_phase_error_deg for r in reports):.3f} deg, "
        f"slow-band |H| = {max(r.slow_leakage for r in reports):.4f}, "
        f"slow-band ||1-H| - 1| = {max(r.slow_passthrough_error for r in reports):.4f}"
    )

    n = args.ticks
    rng = np.random.default_rng(0)
    # streams that never run out, however many calls the timings make (best of 3, any --ticks)
    u = itertools.cycle(rng.standard_normal(4 * n + 10).tolist())
    omega = itertools.cycle(rng.uniform(50.0, 210.0, 4 * n + 10).tolist())
    flt.reset()
    t_step = per_tick_us(lambda: flt.step(FilterInput(next(u), next(omega))), n)

    zi = [signal.sosfilt_zi(s) * 0.0 for s in flt.sos]

    def sosfilt_each() -> None:
        x = np.array([next(u)])
        for i, s in enumerate(flt.sos):
            _, zi[i] = signal.sosfilt(s, x, zi=zi[i])

    t_sosfilt = per_tick_us(sosfilt_each, max(n // 20, 200))

    est = TorqueEstimator(EstimatorConfig(), args.dt, 0.46, 112.0, Scaling(5.0))
    t_est = per_tick_us(lambda: est.step(EstimatorInput(-150.0, 40.0)), n)
    noise = MeasurementNoise(SensorNoiseConfig(enabled=True), args.dt, seed=0)
    t_noise = per_tick_us(noise.step, n)

    print(f"per tick: MultiStateFilter.step ({flt.n_bands} bands, one vectorised update) {t_step:.1f} us")
    print(f"          one sosfilt call per band (reference)            {t_sosfilt:.1f} us")
    print(f"          TorqueEstimator.step                             {t_est:.1f} us")
    print(f"          MeasurementNoise.step                            {t_noise:.1f} us")
    budget = args.dt * 1e6
    print(
        f"sensor-side total {t_step + t_est + t_noise:.1f} us = "
        f"{(t_step + t_est + t_noise) / budget * 100:.1f} % of the {budget:.0f} us tick"
    )


if __name__ == "__main__":
    main()
