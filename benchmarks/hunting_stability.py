"""Lateral stability of the rig wheelsets on the rollers: where hunting stops decaying.

Free rolling (no traction, no HIL loop) of the Exudyn rig with the bogie offset ``Gy(t0)`` of
Scenario 1 (0.6 mm, scaled) at several initial speeds; prints the largest ``|Gy|`` of both
wheelsets in the first 0.5 s and in the last 0.5 s of the run. A last-window value well below
``Gy(t0)`` means the hunting decays; one near or above it means the speed is at or above the
critical speed (paper section 4.1: the paper's Scenario 1 at 150 rad/s decays, Fig. 13)::

    .venv/bin/python benchmarks/hunting_stability.py [--speeds 150 160 170 180] [--duration 1.5]
"""

from __future__ import annotations

import argparse

import numpy as np
from quick import add_quick_flag, apply_quick

from rollerrig.rig_model.config import load_rig_model
from rollerrig.rig_model.exudyn_rig.model import RigModel, RigSimulationError

SAMPLE = 0.005  # s


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--speeds", type=float, nargs="+", default=[150.0, 160.0, 170.0, 180.0])
    parser.add_argument("--duration", type=float, default=1.5, help="simulated time per speed [s]")
    parser.add_argument("--offset", type=float, default=6e-4, help="Gy(t0) [m, scaled]")
    add_quick_flag(parser)
    args = apply_quick(parser.parse_args(), speeds=[150.0], duration=0.1)
    print(f"Gy(t0) = {1e3 * args.offset:.2f} mm, RK44 h = 0.5 ms, {args.duration} s per speed")
    n = round(args.duration / SAMPLE)
    for speed in args.speeds:
        cfg = load_rig_model()
        cfg.solver.kind, cfg.solver.step = "explicit", 5e-4
        cfg.initial_wheel_speed = speed
        cfg.disturbances.bogie_offset_y = args.offset
        model = RigModel(cfg)
        gy = []
        try:
            for k in range(1, n + 1):
                model.advance(k * SAMPLE)
                gy.append(float(np.abs(model.wheelset_truth()[1]).max()))
        except RigSimulationError as exc:
            print(f"{speed:6.1f} rad/s: diverged ({exc}); max |Gy| {1e3 * max(gy):.2f} mm")
            continue
        first, last = max(gy[: round(0.5 / SAMPLE)]), max(gy[-round(0.5 / SAMPLE) :])
        verdict = "decays" if last < 0.5 * args.offset else "does not decay"
        print(
            f"{speed:6.1f} rad/s: max |Gy| first 0.5 s {1e3 * first:.3f} mm, "
            f"last 0.5 s {1e3 * last:.4f} mm: {verdict}"
        )


if __name__ == "__main__":
    main()
