"""Real-time figures of the full 3D scenarios: RTF, the wall time of every 1 ms HIL period, the split.

    .venv/bin/python benchmarks/realtime.py [--scenarios NAME ...] [--sim-time S]
        [--solver implicit|explicit|variable] [--2d] [--set KEY=VALUE ...]

For each scenario (default: every full scenario in data/scenarios/ that runs the 3D backend, but
the braking ones, which run the implicit solver to standstill) it
runs the scenario as shipped (``--sim-time``: only its first S seconds) and prints:

* RTF = wall time / simulated time (and the process CPU time per simulated time, which other
  processes on the machine disturb less);
* the wall time of each HIL period (from one tick's start to the next; 1 ms simulated): mean, p99,
  max, the share of periods over 1 ms, and the tick at which the max happened; and the thread's
  CPU time in each period (``time.thread_time``): a period whose wall time is over 1 or 2 ms
  but whose CPU time is not lost the rest off the CPU, to the operating system (another task
  had the CPU: ``benchmarks/machine_stalls.py``);
* the split of the wall time: contact model (the compiled evaluations of the four wheel-roller
  pairs, ``RigModel.contact_share``), HIL blocks (``HilDiagram.tick`` without the contact
  evaluation its sensor read triggers), Exudyn and glue (the rest: the solver, the load and hook
  callbacks, the rear 2D rigs, recording);
* with ``--2d``, the RTF of the same scenario on the 2D backend; ``--solver`` overrides the
  scenario's ``solver.kind`` (e.g. the implicit reference); ``--set`` overrides any scenario
  value (e.g. ``devices.kind="realistic"``, ``docs/devices.md``); ``--interpreted-tick`` ticks
  the interpreted diagram instead of the compiled tick (that lever's A/B).

A real HIL cares about the worst period: the max is reported as measured, with the cause when it
is known (the first period is marked; the compiled rig kernel's first call, ~20 ms while numba
loads it from its cache, is paid by the model's build; Python's garbage collector runs are
counted with ``gc.callbacks``).
"""

from __future__ import annotations

import argparse
import gc
import time

import numpy as np
from quick import add_quick_flag, apply_quick

from rollerrig.scenario import SCENARIO_DIR, load_scenario
from rollerrig.simulation import HilSimulation


def full_3d_scenarios() -> list[str]:
    """The full (not smoke) shipped scenarios on the 3D backend, but the braking ones: those run
    the implicit solver to standstill (hundreds of simulated seconds, docs/braking.md); time one
    of them with ``--scenarios NAME --sim-time S``."""
    names = []
    for path in sorted(SCENARIO_DIR.glob("*.toml")):
        if path.stem.endswith("_smoke"):
            continue
        config = load_scenario(path).config
        if config.backend == "3d" and not config.hil.brake.enabled:
            names.append(path.stem)
    return names


def run(
    name: str,
    sim_time: float | None,
    solver: str | None = None,
    overrides: list[str] | None = None,
    compiled_tick: bool = True,
) -> dict[str, object]:
    scenario = load_scenario(name, [*(overrides or []), *([f'solver.kind="{solver}"'] if solver else [])])
    sim = HilSimulation(scenario, compiled_tick=compiled_tick)
    model = sim.model
    diagram_tick = sim.diagram_tick
    stamps: list[float] = []
    cpu_stamps: list[float] = []  # the thread's CPU time at each tick's start
    hil = {"wall": 0.0, "contact": 0.0}
    gc_runs: list[float] = []

    def timed_tick(t: float) -> list[float]:
        start = time.perf_counter()
        stamps.append(start)
        cpu_stamps.append(time.thread_time())
        contact_before = model.contact.seconds
        row = diagram_tick(t)
        hil["wall"] += time.perf_counter() - start
        hil["contact"] += model.contact.seconds - contact_before
        return row

    def on_gc(phase: str, info: dict) -> None:
        if phase == "start":
            gc_runs.append(time.perf_counter())

    sim.diagram_tick = timed_tick
    gc.callbacks.append(on_gc)
    t_end = scenario.config.duration if sim_time is None else sim_time
    cpu0, wall0 = time.process_time(), time.perf_counter()
    try:
        sim.advance(t_end)
    finally:
        gc.callbacks.remove(on_gc)
    wall = time.perf_counter() - wall0
    cpu = time.process_time() - cpu0
    periods = np.diff(np.array(stamps)) * 1e3  # ms per 1 ms HIL period
    on_cpu = np.minimum(np.diff(np.array(cpu_stamps)) * 1e3, periods)  # of it, the thread on its CPU
    worst = int(np.argmax(periods))
    gc_in_worst = sum(stamps[worst] <= g < stamps[worst + 1] for g in gc_runs)
    contact = model.contact.seconds
    blocks = hil["wall"] - hil["contact"]
    return {
        "sim": sim.t,
        "rtf": wall / sim.t,
        "cpu_rtf": cpu / sim.t,
        "mean": float(periods.mean()),
        "p99": float(np.percentile(periods, 99)),
        "max": float(periods.max()),
        "worst_tick": worst,
        "gc_in_worst": gc_in_worst,
        "gc_runs": len(gc_runs),
        "over": float(np.mean(periods > 1.0)),
        "over_on_cpu": float(np.mean(on_cpu > 1.0)),
        "over_2ms": int(np.sum(periods > 2.0)),
        "over_2ms_on_cpu": int(np.sum(on_cpu > 2.0)),
        "max_on_cpu": float(on_cpu.max()),
        "worst_off_cpu": float(periods[worst] - on_cpu[worst]),
        "contact": contact / wall,
        "blocks": blocks / wall,
        "rest": (wall - contact - blocks) / wall,
        "evaluations": model.contact.calls,
        "us_per_evaluation": 1e6 * contact / max(model.contact.calls, 1),
        "us_per_tick": 1e6 * blocks / max(len(stamps), 1),
        "table_detections": model.contact.table_detections,
        "tick_path": sim.tick_path if sim.tick_fallback is None else f"{sim.tick_path} ({sim.tick_fallback})",
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scenarios", nargs="+", default=None, help="scenario names (default: all full 3D)")
    parser.add_argument("--sim-time", type=float, default=None, help="simulated seconds (default: full)")
    parser.add_argument("--solver", choices=("implicit", "explicit", "variable"), help="override solver.kind")
    parser.add_argument("--2d", dest="also_2d", action="store_true", help="also the RTF on the 2D backend")
    parser.add_argument(
        "--interpreted-tick",
        action="store_true",
        help="tick the interpreted diagram (the compiled tick's reference)",
    )
    parser.add_argument(
        "--set",
        dest="overrides",
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help="override a scenario value",
    )
    add_quick_flag(parser)
    args = apply_quick(parser.parse_args(), scenarios=["scenario2_imbalance_filter_smoke"], sim_time=0.2)
    names = args.scenarios or full_3d_scenarios()
    print(
        f"{'scenario':36s} {'sim s':>5s} {'RTF':>6s} {'CPU/sim':>7s} | period [ms]: {'mean':>5s} {'p99':>5s} "
        f"{'max':>6s} {'>1ms':>6s} | split: {'contact':>7s} {'blocks':>6s} {'rest':>6s} | "
        f"{'us/eval':>7s} {'us/tick':>7s}"
    )
    for name in names:
        r = run(name, args.sim_time, args.solver, args.overrides, not args.interpreted_tick)
        cause = " (the first tick)" if r["worst_tick"] == 0 else ""
        cause += f" ({r['gc_in_worst']} gc run(s) in it)" if r["gc_in_worst"] else ""
        print(
            f"{name:36s} {r['sim']:5.1f} {r['rtf']:6.3f} {r['cpu_rtf']:7.3f} |              {r['mean']:5.3f} "
            f"{r['p99']:5.3f} {r['max']:6.2f} {100 * r['over']:5.2f}% |        {100 * r['contact']:6.1f}% "
            f"{100 * r['blocks']:5.1f}% {100 * r['rest']:5.1f}% | "
            f"{r['us_per_evaluation']:7.1f} {r['us_per_tick']:7.1f}",
            flush=True,
        )
        print(
            f"{'':36s} worst period at tick {r['worst_tick']}{cause}, {r['worst_off_cpu']:.2f} ms of it off "
            f"the CPU; {r['gc_runs']} gc runs in the run; tick {r['tick_path']}"
        )
        print(
            f"{'':36s} the thread's CPU time per period: max {r['max_on_cpu']:.2f} ms, "
            f"{100 * r['over_on_cpu']:.2f} % over 1 ms; periods over 2 ms: {r['over_2ms']}, "
            f"{r['over_2ms_on_cpu']} of them with over 2 ms on the CPU"
        )
        served, scanned = r["table_detections"]
        if served + scanned:
            print(
                f"{'':36s} geometry tables: {100 * served / (served + scanned):.1f} % of the pair detections"
            )
        if args.also_2d:
            print(f"{'':36s} 2D backend: RTF {rtf_2d(name, args.sim_time, args.overrides):.3f}", flush=True)


def rtf_2d(name: str, sim_time: float | None, overrides: list[str] | None = None) -> float:
    """Real-time factor of the scenario on the 2D backend (all wheelsets on virtual rigs)."""
    scenario = load_scenario(name, [*(overrides or []), "backend=2d"])
    sim = HilSimulation(scenario)
    start = time.perf_counter()
    sim.advance(scenario.config.duration if sim_time is None else sim_time)
    return (time.perf_counter() - start) / sim.t


if __name__ == "__main__":
    main()
