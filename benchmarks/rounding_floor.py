"""How much a scenario's metrics move from rounding alone: the scenario run twice with the same
physics, the second time with Exudyn's sums of its spring connectors in the reverse order.

Run: ``.venv/bin/python benchmarks/rounding_floor.py [--scenario NAME] [--set KEY=VALUE ...]``
(prints figures; no assertions). Both runs take ``solver.springs = "connectors"`` (Exudyn's own
spring-dampers); the second builds the Cartesian ones in the reverse order
(:func:`rollerrig.rig_model.exudyn_rig.builder.cartesian_springs` reversed), which changes
nothing but the order in which Exudyn adds their forces, i.e. the last bits. The largest relative
differences of the numeric metrics are then the floor under which a change of the code cannot
be told from rounding (an A/B of ``benchmarks/compare_versions.py`` that stays under it changed
no physics it can show); a chaotic scenario has a high floor.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys

from compare_versions import numeric_leaves, relative_differences
from quick import add_quick_flag, apply_quick

RUNNER = """
import json, sys
from unittest import mock
from rollerrig.metrics import compute_metrics
from rollerrig.rig_model.exudyn_rig import builder
from rollerrig.scenario import load_scenario
from rollerrig.simulation import HilSimulation
reverse, name, overrides = sys.argv[1] == "reversed", sys.argv[2], sys.argv[3:]
springs = builder.cartesian_springs
order = (lambda p, eq: springs(p, eq)[::-1]) if reverse else springs
with mock.patch.object(builder, "cartesian_springs", order):
    scenario = load_scenario(name, ['solver.springs="connectors"', *overrides])
    sim = HilSimulation(scenario)
    record = sim.run(progress=False)
print(json.dumps(compute_metrics(record, scenario, sim.realtime_factor)))
"""


def metrics(order: str, scenario: str, overrides: list[str]) -> dict:
    """The metrics of one run (``order``: "reversed" or not), in a process of its own."""
    command = [sys.executable, "-c", RUNNER, order, scenario, *overrides]
    out = subprocess.run(command, capture_output=True, text=True, check=True)
    return json.loads(out.stdout.strip().splitlines()[-1])


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scenario", default="scenario1_hunting")
    parser.add_argument("--set", action="append", default=[], metavar="KEY=VALUE", help="config override")
    parser.add_argument("--show", type=int, default=5, help="metrics shown, largest difference first")
    add_quick_flag(parser)
    args = apply_quick(parser.parse_args(), scenario="scenario2_imbalance_filter_smoke")
    built, reversed_order = (metrics(order, args.scenario, args.set) for order in ("as built", "reversed"))
    rows = relative_differences(built, reversed_order)
    a, b = numeric_leaves(built), numeric_leaves(reversed_order)
    print(f"{args.scenario}: relative differences from the connectors' order alone, {len(rows)} metrics")
    for rel, key in rows[: args.show]:
        print(f"  {key:40s} {rel:9.2e}   {a[key]:.10g} / {b[key]:.10g}")


if __name__ == "__main__":
    main()
