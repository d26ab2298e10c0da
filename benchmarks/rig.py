"""Speed of the Exudyn rig model: real-time factor per solver, contact evaluations, contact share.

For each solver (implicit generalized-alpha, explicit RK44, variable-step DOPRI5, at the step
sizes the tests use) it runs ``--duration`` seconds of free rolling at 150 rad/s and the same
with wheelset and roller imbalance, and prints the real-time factor RTF = wall / simulated time,
the contact evaluations per step (one evaluation = the four wheel-roller pairs, one compiled
call) and the share of the wall time spent in the contact model. Micro-benchmarks then time one
evaluation (four pairs) at the static state, and the public per-pair functions: detection
(``rollerrig.rig_model.contact.detect_contacts``) and forces (``pair_wrench``) per pair.

    .venv/bin/python benchmarks/rig.py [--duration 1.0] [--solvers implicit explicit variable]
"""

from __future__ import annotations

import argparse
import time

import numpy as np
from quick import add_quick_flag, apply_quick

from rollerrig.rig_model.config import ImbalanceConfig, load_rig_model
from rollerrig.rig_model.contact import PAIRS, BodyMotion, detect_contacts, pair_wrench, wheel_frame_rotation
from rollerrig.rig_model.exudyn_rig.model import RigModel

STEPS = {"implicit": 2e-4, "explicit": 5e-4, "variable": 1e-3}
UNBALANCE = 3e-4  # kg m


def run_case(kind: str, duration: float, imbalance: bool) -> dict[str, float]:
    cfg = load_rig_model()
    cfg.solver.kind = kind
    cfg.solver.step = STEPS[kind]
    if imbalance:
        imb = ImbalanceConfig(unbalance_left=UNBALANCE, phase_left=0.4)
        cfg.disturbances.wheelset_imbalance = (imb, imb)
        cfg.disturbances.roller_imbalance = (imb, imb)
    model = RigModel(cfg)
    start = time.perf_counter()
    model.advance(duration)
    wall = time.perf_counter() - start
    calls, seconds = model.contact_share
    return {
        "rtf": wall / duration,
        "steps": model.steps,
        "evaluations_per_step": calls / max(model.steps, 1),
        "contact_share": seconds / wall,
        "ms_per_evaluation": 1e3 * seconds / max(calls, 1),
    }


def _static_state(model: RigModel) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Axle positions, rotations, velocities, angular velocities and roller speeds of the built
    model's initial (static equilibrium, rolling) state, through its public ports."""
    position, rotation, velocity, omega = model.wheelset_kinematics()
    return position, rotation, velocity, omega, model.truth().roller_speed


def evaluation_micro_benchmark(repeats: int = 1000) -> float:
    """Mean time [us] of one ``RigContact.evaluate`` (four pairs) at the static state."""
    model = RigModel(load_rig_model())
    args = _static_state(model)
    model.contact.evaluate(*args)
    start = time.perf_counter()
    for _ in range(repeats):
        model.contact.evaluate(*args)
    return 1e6 * (time.perf_counter() - start) / repeats


def contact_micro_benchmark(repeats: int = 300) -> tuple[float, float]:
    """Mean time [us] per pair of detection and of force evaluation, at the static pose."""
    model = RigModel(load_rig_model())
    rc = model.contact
    position, rotation, _, omega_global, roller_speed = _static_state(model)
    inputs = []
    for i, side in PAIRS:
        lever = rotation[i] @ np.array([0.0, side * model.parameters.wheel_half_spacing, 0.0])
        origin = position[i] + lever - rc.band_origin[(i, side)]
        omega = omega_global[i]
        inputs.append(
            (
                rc.wheel[side],
                rc.roller[side],
                wheel_frame_rotation(rotation[i]),
                origin,
                BodyMotion(origin, np.cross(omega, lever), omega),
                BodyMotion(np.zeros(3), np.zeros(3), np.array([0.0, roller_speed[i], 0.0])),
            )
        )
    t0 = time.perf_counter()
    contacts = []
    for _ in range(repeats):
        contacts = [detect_contacts(w, r, rot, origin) for w, r, rot, origin, _, _ in inputs]
    t1 = time.perf_counter()
    for _ in range(repeats):
        for c, (*_, wm, rm) in zip(contacts, inputs, strict=True):
            pair_wrench(c, wm, rm, rc.material, rc.mu, rc.damping)
    t2 = time.perf_counter()
    n = repeats * len(inputs)
    return 1e6 * (t1 - t0) / n, 1e6 * (t2 - t1) / n


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--duration", type=float, default=1.0, help="simulated time per case [s]")
    parser.add_argument("--solvers", nargs="+", default=list(STEPS), choices=list(STEPS))
    add_quick_flag(parser)
    args = apply_quick(parser.parse_args(), duration=0.05)
    print(f"simulated time per case: {args.duration} s; goal RTF <= 5 (default solver), moonshot <= 1")
    print(
        f"{'solver':9} {'step':>7} {'case':10} {'RTF':>7} {'steps':>6} {'eval/step':>9} "
        f"{'ms/eval':>8} {'contact share':>13}"
    )
    for kind in args.solvers:
        for imbalance in (False, True):
            r = run_case(kind, args.duration, imbalance)
            case = "imbalance" if imbalance else "free"
            print(
                f"{kind:9} {STEPS[kind]:7.0e} {case:10} {r['rtf']:7.1f} {r['steps']:6d} "
                f"{r['evaluations_per_step']:9.2f} {r['ms_per_evaluation']:8.3f} "
                f"{100 * r['contact_share']:12.1f}%",
                flush=True,
            )
    print(f"one evaluation (4 pairs, one compiled call), static state: {evaluation_micro_benchmark():.1f} us")
    detect_us, wrench_us = contact_micro_benchmark()
    print(
        f"contact model per wheel-roller pair: detect_contacts {detect_us:.0f} us, "
        f"pair_wrench {wrench_us:.0f} us; one evaluation = 4 pairs = "
        f"{4e-3 * (detect_us + wrench_us):.2f} ms"
    )


if __name__ == "__main__":
    main()
