"""Real-time pacing of the 3D smoke scenarios: the share of HIL ticks that miss their deadline,
headless and with the dashboard and one headless Chromium page on the same machine.

    .venv/bin/python benchmarks/paced.py [--scenarios NAME ...] [--sim-time S] [--no-browser]
        [--headless-only] [--realtime-cpu N] [--realtime-priority P]

Each scenario (default: every 3D smoke scenario but the braking ones) runs with ``pacing =
"realtime"`` (:mod:`rollerrig.pacing`: every 1 ms tick held to its wall-clock deadline, overruns
counted):

* headless: :class:`rollerrig.simulation.HilSimulation` over the scenario's duration (or
  ``--sim-time``; with ``--realtime-cpu N`` pinned to CPU ``N``);
* in the dashboard (``rollerrig.dashboard.app.serve``, the simulation in its own process) with
  one Chromium page rendering the 3D scene in software WebGL (Playwright, the flags of
  ``benchmarks/dashboard_cost.py``, started ``SETTLE_S`` after the page has loaded), the same
  simulated time; with ``--realtime-cpu N`` the simulation process runs on CPU ``N`` alone and
  the dashboard and the page on the others (:mod:`rollerrig.cpu_affinity`).

With ``--realtime-priority P`` the simulation's thread runs under SCHED_FIFO at priority ``P``
(headless with or without ``--realtime-cpu``; the dashboard's needs it;
:mod:`rollerrig.cpu_affinity`).

Prints per scenario the ticks, the late ticks (overruns) and their share, the model's own ones
(those that the simulation thread's time off the CPU does not explain, ``rollerrig.pacing``) and
their share, the worst lateness and the idle share (the head-room: the fraction of the paced wall
time spent sleeping). Goals (issue 21): at most 0.1 % late headless, at most 1 % with the
dashboard and the page.
"""

from __future__ import annotations

import argparse
import time

from dashboard_cost import Clients, load_average
from quick import add_quick_flag, apply_quick

from rollerrig.cpu_affinity import allowed_cpus, pin_process, realtime
from rollerrig.dashboard.app import serve
from rollerrig.scenario import SCENARIO_DIR, load_scenario
from rollerrig.simulation import HilSimulation

PACED = ['pacing="realtime"']
SETTLE_S = 3.0
"""Wall seconds between the page's load and the run's start: loading and first drawing the page
takes Chromium 1.3 cores (measured), its steady state with the dashboard running 0.9-1.2."""


def smoke_3d_scenarios() -> list[str]:
    """The shipped 3D smoke scenarios without the brake (the braking ones stop at standstill)."""
    names = []
    for path in sorted(SCENARIO_DIR.glob("*_smoke.toml")):
        config = load_scenario(path).config
        if config.backend == "3d" and not config.hil.brake.enabled:
            names.append(path.stem)
    return names


def headless(name: str, sim_time: float | None, realtime_cpu: int | None, priority: int | None) -> dict:
    """The pacing report of a headless paced run (``realtime_cpu``: on that CPU alone;
    ``priority``: its thread under SCHED_FIFO, :func:`rollerrig.cpu_affinity.realtime`)."""
    scenario = load_scenario(name, PACED)
    sim = HilSimulation(scenario)
    with realtime(realtime_cpu, priority, paced=True):
        sim.advance(scenario.config.duration if sim_time is None else sim_time)
    return sim.pacing_report()


def with_dashboard(
    name: str, sim_time: float | None, browser: bool, realtime_cpu: int | None, priority: int | None
) -> dict:
    """The pacing report of a paced run in the dashboard, with one Chromium page (``browser``) or
    none; ``realtime_cpu``: the simulation on that CPU alone (this process and so the browser it
    starts on the others); ``priority``: the simulation's thread under SCHED_FIFO."""
    duration = load_scenario(name).config.duration if sim_time is None else sim_time
    affinity = allowed_cpus()
    server, dash = serve(
        name, port=0, block=False, overrides=PACED, realtime_cpu=realtime_cpu, realtime_priority=priority
    )
    clients = None
    try:
        clients = Clients(server.get_port(), 1 if browser else 0, "chromium")
        if browser:
            time.sleep(SETTLE_S)
        session = dash.session
        session.set_pacing("realtime")
        session.start()
        deadline = time.monotonic() + 60.0
        while session.snapshot().state == "paused" and time.monotonic() < deadline:  # starting
            time.sleep(0.01)
        while session.snapshot().time < duration - 1e-9 and session.snapshot().state == "running":
            time.sleep(0.05)
        session.pause()
        time.sleep(0.2)
        snap = session.snapshot()
        if snap.error:
            raise SystemExit(f"simulation error: {snap.error}")
        return dict(snap.pacing_report or {})
    finally:
        dash.close()
        server.stop()
        if clients is not None:
            clients.close(0.0)
        pin_process(0, affinity)


def line(label: str, report: dict) -> str:
    return (
        f"  {label:42s} {report['ticks']:6d} ticks, {report['overruns']:5d} late "
        f"({100 * report['overrun_share']:5.2f} %; the model's own: "
        f"{report['own_overruns']:4d}, {100 * report['own_overrun_share']:5.2f} %), "
        f"worst {report['worst_lateness_ms']:6.1f} ms, "
        f"idle {100 * report['idle_share']:4.1f} %"
    )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scenarios", nargs="+", default=None, help="default: every 3D smoke scenario")
    parser.add_argument(
        "--sim-time", type=float, default=None, help="simulated seconds (default: the scenario's)"
    )
    parser.add_argument("--no-browser", action="store_true", help="the dashboard without a Chromium page")
    parser.add_argument("--headless-only", action="store_true", help="no dashboard runs")
    parser.add_argument(
        "--realtime-cpu", type=int, default=None, metavar="N",
        help="the dashboard's simulation on CPU N alone, the dashboard and the page on the others",
    )  # fmt: skip
    parser.add_argument(
        "--realtime-priority", type=int, default=None, metavar="P",
        help="the simulation's thread under SCHED_FIFO at priority P (the dashboard's: with --realtime-cpu)",
    )  # fmt: skip
    add_quick_flag(parser)
    args = apply_quick(
        parser.parse_args(),
        scenarios=["scenario2_imbalance_synchronous_smoke"],
        sim_time=0.3,
        no_browser=True,
    )
    page = "no page" if args.no_browser else "one Chromium page"
    print(f"load average at start: {load_average()}")
    for name in args.scenarios or smoke_3d_scenarios():
        print(name, flush=True)
        cpu = "" if args.realtime_cpu is None else f", CPU {args.realtime_cpu} alone"
        cpu += "" if args.realtime_priority is None else f", FIFO {args.realtime_priority}"
        report = headless(name, args.sim_time, args.realtime_cpu, args.realtime_priority)
        print(line(f"headless{cpu}", report), flush=True)
        if not args.headless_only:
            report = with_dashboard(
                name, args.sim_time, not args.no_browser, args.realtime_cpu, args.realtime_priority
            )
            print(line(f"dashboard, {page}{cpu}", report), flush=True)


if __name__ == "__main__":
    main()
