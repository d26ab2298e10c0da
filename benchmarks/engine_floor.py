"""Where the rig model's own wall time goes: the compiled kernel against Exudyn and its callbacks.

Run: ``.venv/bin/python benchmarks/engine_floor.py [--scenario NAME] [--sim-time S]``. Builds the
scenario's :class:`rollerrig.rig_model.exudyn_rig.model.RigModel` (no HIL blocks, no rear rigs, torques held
at zero) and advances it ``S`` simulated seconds three ways, alternating over ``--repeat`` rounds (best
kept):

* ``full``: as in a run (the fused kernel at every solver evaluation);
* ``no kernel``: the evaluation replaced by a no-op (the loads keep their last values): Exudyn's
  solver, the seven load callbacks, the state reads and the step hook;
* ``no kernel, no state reads``: also without reading the state (the model reads it through
  views of Exudyn's vectors, taken once per solve, so this differs from the previous case by the
  Python call alone): Exudyn and the callbacks alone;
* ``... no suspensions``: also without the suspensions' linear spring-dampers (the builder's
  ``cartesian_springs`` and ``rigid_springs`` made empty): what they cost, computed where
  ``solver.springs`` puts them (the force object's kernel by default, else Exudyn's connectors;
  ``--set 'solver.springs="connectors"'`` measures the latter).

It prints the wall time per 1 ms of simulated time of each and the differences (the kernel, the
state reads, the suspensions). The physics of all but the first run is meaningless (no contact
forces, no suspensions); only their cost counts.
"""

from __future__ import annotations

import argparse
import contextlib
import time
from unittest import mock

from quick import add_quick_flag, apply_quick

from rollerrig.rig_model.exudyn_rig import builder
from rollerrig.rig_model.exudyn_rig.model import RigModel
from rollerrig.scenario import load_scenario

CASES = ("full", "no kernel", "no kernel, no state reads", "... no suspensions")


def advance_wall(scenario_name: str, case: str, sim_time: float, overrides: list[str]) -> float:
    """Wall seconds of ``sim_time`` simulated seconds of the bare rig model in ``case``."""
    scenario = load_scenario(scenario_name, overrides)
    with contextlib.ExitStack() as build:
        if case == CASES[3]:
            for name in ("cartesian_springs", "rigid_springs"):
                build.enter_context(mock.patch.object(builder, name, lambda p, eq: []))
        model = RigModel(scenario.rig_model_config(), sample_time=scenario.config.hil.dt)
    if case != "full":
        model._evaluate = lambda q, v, compute_contact=True: None  # noqa: SLF001 - the probe
    if case in CASES[2:]:
        state = model._current()  # noqa: SLF001
        model._current = lambda: state  # noqa: SLF001
    start = time.perf_counter()
    model.advance(sim_time, lambda t: None)
    return time.perf_counter() - start


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scenario", default="scenario2_imbalance_filter")
    parser.add_argument("--sim-time", type=float, default=1.0, help="simulated seconds per run")
    parser.add_argument("--repeat", type=int, default=2, help="alternating rounds (best kept)")
    parser.add_argument("--set", action="append", default=[], metavar="KEY=VALUE", help="config override")
    add_quick_flag(parser)
    args = apply_quick(
        parser.parse_args(), scenario="scenario2_imbalance_filter_smoke", sim_time=0.05, repeat=1
    )
    best = {case: float("inf") for case in CASES}
    for _ in range(args.repeat):
        for case in CASES:
            best[case] = min(best[case], advance_wall(args.scenario, case, args.sim_time, args.set))
    per_ms = {case: 1e3 * best[case] / args.sim_time for case in CASES}  # us per 1 ms simulated
    print(f"{args.scenario}, rig model alone, {args.sim_time} s simulated, best of {args.repeat}:")
    for case in CASES:
        print(f"  {case:28s} {per_ms[case]:7.1f} us per 1 ms simulated")
    print(f"  -> compiled kernel           {per_ms['full'] - per_ms['no kernel']:7.1f} us")
    print(f"  -> state reads               {per_ms['no kernel'] - per_ms[CASES[2]]:7.1f} us")
    print(f"  -> suspensions               {per_ms[CASES[2]] - per_ms[CASES[3]]:7.1f} us")
    print(f"  -> Exudyn and the callbacks  {per_ms[CASES[3]]:7.1f} us (without the suspensions)")


if __name__ == "__main__":
    main()
