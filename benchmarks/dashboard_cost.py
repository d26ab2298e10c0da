"""Cost of the dashboard: real-time factor with the dashboard and 0, 1, 3 clients vs headless,
and the server's resident memory on a long session.

Speed: runs the same scenario for the same simulated time, in the same chunks, headless
(``HilSimulation.advance`` in a loop) and with the dashboard (``rollerrig.dashboard.app.serve``, pacing
"as fast as possible", the UI thread updating scene, status, panels and tabs; ``--isolation``: the
simulation in its own process, the dashboard's default, or in a thread of the server's process,
sharing its interpreter lock) with ``N`` clients:
``--mode ws`` (default) websocket clients, each in its own process, that receive every message a
page would get (the server's cost of a client, as with browsers on other machines);
``--mode chromium`` headless Chromium pages (Playwright, software WebGL, on this machine: their
rendering competes with the simulation for the two cores). Rounds alternate headless and each
client count so that other load on the machine hits all alike; the best of ``--repeat`` rounds
is kept. Prints RTF = wall / simulated time, the ratio to headless (goals: <= 1.15 with one
client, <= 1.3 with three), the CPU seconds per simulated second of the dashboard's processes
(server and simulation; this hardly moves with other load, the ratio of wall times does) and of
the simulation's thread, the scene update rate and what the clients received.

Memory (``--memory``): one websocket client connected, 2D backend, 600 s simulated as fast as
possible; prints the resident memory (VmRSS) of the server and of the simulation process at
start and at 60 s and 600 s of simulated time (the record and the trace history are bounded: the
last 60 s).

    .venv/bin/python benchmarks/dashboard_cost.py [--backend 2d|3d] [--sim-time S] [--clients 0 1 3]
                                             [--mode ws|chromium] [--repeat R]
                                             [--isolation process|thread]
    .venv/bin/python benchmarks/dashboard_cost.py --memory [--memory-times 60 600]
"""

from __future__ import annotations

import argparse
import os
import shutil
import subprocess
import sys
import time
from dataclasses import dataclass
from pathlib import Path

from quick import add_quick_flag, apply_quick

from rollerrig.dashboard.app import Dashboard, serve
from rollerrig.dashboard.session import Isolation
from rollerrig.scenario import SCENARIO_DIR, load_scenario
from rollerrig.simulation import HilSimulation

CHROMIUM_ARGS = [
    "--no-sandbox",
    "--disable-background-networking",
    "--disable-component-update",
    "--no-first-run",
    "--enable-unsafe-swiftshader",
    "--use-angle=swiftshader",
]
CHUNK = 0.02
"""The session's largest chunk [s] (reached when a chunk costs < 1/25 s); headless uses it too."""

WS_CLIENT = """
import asyncio, sys, websockets, viser
async def main(url):
    n = size = 0
    async with websockets.connect(url, subprotocols=["viser-v" + viser.__version__], max_size=None) as ws:
        print("connected", flush=True)
        try:
            async for message in ws:
                n += 1
                size += len(message)
        except websockets.ConnectionClosed:
            pass
    print(f"{n}:{size / 1e6:.1f}", flush=True)
asyncio.run(main(sys.argv[1]))
"""


def load_average() -> str:
    """The machine's 1-minute load average (other processes skew wall-clock ratios)."""
    return Path("/proc/loadavg").read_text().split()[0]


def rss_mb(pid: int | str = "self") -> float:
    """Resident memory of process ``pid`` [MB] (VmRSS of /proc/PID/status)."""
    for line in Path(f"/proc/{pid}/status").read_text().splitlines():
        if line.startswith("VmRSS:"):
            return int(line.split()[1]) / 1024.0
    raise RuntimeError(f"no VmRSS in /proc/{pid}/status")


def cpu_seconds(pid: int) -> float:
    """User + system CPU seconds of the running process ``pid`` so far (/proc/PID/stat)."""
    fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


def headless_rtf(path: str, overrides: list[str], sim_time: float) -> tuple[float, float]:
    """(RTF, CPU seconds per simulated second) of the simulation alone."""
    sim = HilSimulation(load_scenario(path, overrides))
    start, cpu = time.perf_counter(), time.process_time()
    while sim.t < sim_time - 1e-9:
        sim.advance(min(sim_time, sim.t + CHUNK))
    return (time.perf_counter() - start) / sim.t, (time.process_time() - cpu) / sim.t


class Clients:
    """``n`` clients of the server on ``port`` (websocket processes or Chromium pages)."""

    def __init__(self, port: int, n: int, mode: str) -> None:
        self.procs: list[subprocess.Popen] = []
        self.pw = self.browser = None
        url = f"ws://127.0.0.1:{port}"
        if mode == "ws":
            for _ in range(n):
                proc = subprocess.Popen(
                    [sys.executable, "-c", WS_CLIENT, url], stdout=subprocess.PIPE, text=True
                )
                if proc.stdout.readline().strip() != "connected":
                    raise SystemExit("a websocket client did not connect")
                self.procs.append(proc)
        elif n:
            from playwright.sync_api import sync_playwright

            exe = shutil.which("chromium")
            if exe is None:
                raise SystemExit("chromium not found: install it (apt-get install chromium) or use --mode ws")
            self.pw = sync_playwright().start()
            self.browser = self.pw.chromium.launch(executable_path=exe, args=CHROMIUM_ARGS)
            for _ in range(n):
                page = self.browser.new_page(viewport={"width": 1400, "height": 900})
                page.goto(f"http://127.0.0.1:{port}")
                page.get_by_role("button", name="Start").wait_for(timeout=60_000)

    def cpu(self) -> float:
        """CPU seconds the websocket client processes have used so far (0 for Chromium pages)."""
        return sum(cpu_seconds(proc.pid) for proc in self.procs)

    def close(self, cpu_share: float) -> str:
        """Stop the pages (the websocket clients end with the server); what they received and
        ``cpu_share``, the CPU seconds per wall second they took while measured."""
        if self.browser is not None:
            self.browser.close()
            self.pw.stop()
            return "Chromium pages"
        received = []
        for proc in self.procs:
            out, _ = proc.communicate(timeout=30)
            received.append(out.split()[-1].replace(":", " messages, ") + " MB")
        if not self.procs:
            return "no client"
        return "; ".join(received) + f" (the client processes took {cpu_share:.2f} CPU s per wall s)"


@dataclass
class DashboardRun:
    rtf: float
    cpu: float  # CPU s per simulated s of the dashboard's processes (server and simulation)
    sim_cpu: float  # simulation-thread CPU s per simulated s
    scene_hz: float
    received: str


def dashboard_cpu(dash: Dashboard) -> float:
    """CPU seconds so far of the dashboard: this process and, when it has one, the simulation's."""
    pid = dash.session.pid
    return time.process_time() + (cpu_seconds(pid) if pid is not None else 0.0)


def dashboard_rtf(
    path: str, overrides: list[str], sim_time: float, n_clients: int, mode: str, isolation: Isolation
) -> DashboardRun:
    server, dash = serve(path, port=0, block=False, overrides=overrides, isolation=isolation)
    clients = None
    share = 0.0
    try:
        clients = Clients(server.get_port(), n_clients, mode)
        session = dash.session
        session.set_pacing("fast")
        session.start()
        while session.snapshot().time < 0.1 * sim_time:  # warm-up
            time.sleep(0.01)
        t0, w0 = session.snapshot().time, time.perf_counter()
        cpu0, sim_cpu0, frames0 = dashboard_cpu(dash), session.thread_cpu, dash.frames
        clients0 = clients.cpu()
        while session.snapshot().time < sim_time and session.snapshot().state == "running":
            time.sleep(0.01)
        snap = session.snapshot()
        wall = time.perf_counter() - w0
        if snap.error:
            raise SystemExit(f"simulation error: {snap.error}")
        simulated = snap.time - t0
        cpu, sim_cpu = (dashboard_cpu(dash) - cpu0) / simulated, (session.thread_cpu - sim_cpu0) / simulated
        share = (clients.cpu() - clients0) / wall
        scene_hz = (dash.frames - frames0) / wall
    finally:  # the websocket clients end with the server
        dash.close()
        server.stop()
        received = clients.close(share) if clients is not None else ""
    return DashboardRun(wall / simulated, cpu, sim_cpu, scene_hz, received)


def speed(args: argparse.Namespace) -> None:
    sim_time = args.sim_time or (20.0 if args.backend == "2d" else 2.0)
    duration = max(load_scenario(args.scenario).config.duration, 1.2 * sim_time)
    overrides = [f'backend="{args.backend}"', f"duration={duration}"]
    headless: list[tuple[float, float]] = []
    runs: dict[int, list[DashboardRun]] = {n: [] for n in args.clients}
    for _ in range(args.repeat):  # alternate, so that other load on the machine hits all alike
        headless.append(headless_rtf(args.scenario, overrides, sim_time))
        for n in args.clients:
            runs[n].append(dashboard_rtf(args.scenario, overrides, sim_time, n, args.mode, args.isolation))
    rtf_h, cpu_h = min(headless)
    print(f"scenario {Path(args.scenario).name}, backend {args.backend}, {sim_time} s simulated, "
          f"{args.mode} clients, simulation in a {args.isolation}, "
          f"best of {args.repeat} alternating rounds")  # fmt: skip
    print(
        "all rounds: RTF headless", [round(h[0], 3) for h in headless], f"(load average now {load_average()})"
    )
    print(f"RTF headless {rtf_h:.3f} (wall s per simulated s), CPU {cpu_h:.3f} s per simulated s")
    print("clients  RTF     ratio  (goal)   CPU/sim-s  CPU ratio  sim-thread CPU  scene Hz  all rounds")
    for n in args.clients:
        best = min(runs[n], key=lambda r: r.rtf)
        goal = {0: "", 1: "<= 1.15", 3: "<= 1.3"}.get(n, "")
        rounds = [round(r.rtf, 3) for r in runs[n]]
        ratios = f"{best.rtf:.3f}  {best.rtf / rtf_h:.3f}  {goal:8s} {best.cpu:9.3f}  {best.cpu / cpu_h:9.3f}"
        print(f"{n:7d}  {ratios}  {best.sim_cpu:14.3f}  {best.scene_hz:8.1f}  {rounds}")
        print(f"         received: {best.received}")
    if args.backend == "2d":
        print("(2D backend: the rig is shown at rest, the scene is not updated)")


def memory(args: argparse.Namespace) -> None:
    times = sorted(args.memory_times)
    overrides = ['backend="2d"', f"duration={times[-1]}"]
    server, dash = serve(args.scenario, port=0, block=False, overrides=overrides, isolation=args.isolation)
    clients = Clients(server.get_port(), 1, "ws")

    def rss() -> str:
        pid = dash.session.pid
        server_mb, sim_mb = rss_mb(), rss_mb(pid) if pid is not None else 0.0
        return f"{server_mb + sim_mb:8.1f} MB (server {server_mb:.1f}, simulation process {sim_mb:.1f})"

    try:
        session = dash.session
        time.sleep(1.0)  # the client has its initial state
        print(f"scenario {Path(args.scenario).name}, 2D backend, one websocket client, pacing fast")
        print(f"RSS at start           {rss()}")
        session.set_pacing("fast")
        session.start()
        start = time.perf_counter()
        while session.snapshot().state == "paused":  # the command reaches the simulation
            time.sleep(0.01)
        for t in times:
            while session.snapshot().time < t - 1e-9 and session.snapshot().state == "running":
                time.sleep(0.05)
            snap = session.snapshot()
            if snap.error:
                raise SystemExit(f"simulation error: {snap.error}")
            wall = time.perf_counter() - start
            print(f"RSS at t = {snap.time:6.1f} s   {rss()}  (wall {wall:6.1f} s)")
    finally:
        dash.close()
        server.stop()
        print("client received:", clients.close(0.0), f"(load average now {load_average()})")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scenario", default=str(SCENARIO_DIR / "scenario2_imbalance_filter.toml"))
    parser.add_argument("--backend", choices=("2d", "3d"), default="3d")
    parser.add_argument("--sim-time", type=float, default=None, help="simulated seconds (2d: 20, 3d: 2)")
    parser.add_argument("--clients", type=int, nargs="+", default=[0, 1, 3])
    parser.add_argument("--mode", choices=("ws", "chromium"), default="ws")
    parser.add_argument("--repeat", type=int, default=2, help="alternating rounds; the best of each is kept")
    parser.add_argument(
        "--isolation", choices=("process", "thread"), default="process",
        help="where the dashboard runs the simulation (rollerrig.dashboard.session)",
    )  # fmt: skip
    parser.add_argument("--memory", action="store_true", help="resident memory on a long 2D session instead")
    parser.add_argument("--memory-times", type=float, nargs="+", default=[60.0, 600.0])
    add_quick_flag(parser)
    args = apply_quick(
        parser.parse_args(), backend="2d", sim_time=3.0, clients=[0, 1], repeat=1, memory_times=[1.0]
    )
    memory(args) if args.memory else speed(args)


if __name__ == "__main__":
    main()
