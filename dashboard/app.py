"""The rollerrig web dashboard: a viser server with the live 3D rig, traces and controls.

``rollerrig dashboard [SCENARIO.toml] [--host 127.0.0.1] [--port 8080]`` (or :func:`main`)
starts a viser server (the page works offline, viser ships its client) and a :class:`Dashboard`
on the scenario (default Scenario 2 with the filter). The dashboard wires the parts together:

* :mod:`rollerrig.dashboard.scenario_state` (file, overrides, rebuild parameters) and
  :mod:`rollerrig.dashboard.session` (the simulation, in a process of its own; it feeds the signal
  history);
* :mod:`rollerrig.dashboard.layout` (control panel left, at-a-glance panel right, the 3D rig between),
  :mod:`rollerrig.dashboard.controls` (Run, Parameters, View tabs), :mod:`rollerrig.dashboard.status`;
* the views: :mod:`rollerrig.dashboard.scene`, :mod:`rollerrig.dashboard.traces`,
  :mod:`rollerrig.dashboard.filter_band`, :mod:`rollerrig.dashboard.spectrum`,
  :mod:`rollerrig.dashboard.compare`, :mod:`rollerrig.dashboard.devices_view`;
* :mod:`rollerrig.dashboard.ui_loop`: the UI thread updating them at fixed rates.

GUI callbacks only send commands to the session. All browser tabs see the same server-wide GUI
and scene; closing one stops nothing, a page opened later gets the current state. Ctrl-C stops
the UI thread, the simulation's process and the server.
"""

from __future__ import annotations

import argparse
import time
from collections.abc import Sequence
from functools import partial
from pathlib import Path

import viser

from rollerrig.cpu_affinity import check_realtime_cpu, check_realtime_priority
from rollerrig.dashboard.braking_view import CHANNELS as BRAKING_CHANNELS
from rollerrig.dashboard.canceller_view import CHANNELS as CANCELLER_CHANNELS
from rollerrig.dashboard.compare import CHANNELS as COMPARE_CHANNELS
from rollerrig.dashboard.compare import CompareView
from rollerrig.dashboard.controls import PACING_LABELS, Controls
from rollerrig.dashboard.devices_view import CHANNELS as DEVICES_CHANNELS
from rollerrig.dashboard.devices_view import DevicesView
from rollerrig.dashboard.filter_band import CHANNELS as FILTER_CHANNELS
from rollerrig.dashboard.history import Channel
from rollerrig.dashboard.layout import GlancePanel, configure_page
from rollerrig.dashboard.scenario_state import ScenarioState, chunk_quantum
from rollerrig.dashboard.scene import ContactForce, RigGeometry, RigScene, split_contact_forces
from rollerrig.dashboard.session import Isolation, Simulation, SimulationSession
from rollerrig.dashboard.spectrum import CHANNELS as SPECTRUM_CHANNELS
from rollerrig.dashboard.spectrum import SpectrumView, history_spectrum
from rollerrig.dashboard.status import StatusView
from rollerrig.dashboard.traces import DETAIL_PLOTS, TRACE_PLOTS, TracePlots
from rollerrig.dashboard.ui_loop import Task, UiLoop
from rollerrig.rig_model.base.config import ConfigError
from rollerrig.scenario import Scenario

SCENE_RATE_HZ = 25.0
"""Scene and status updates per second (at most)."""
STATUS_PERIOD_S = 0.2
"""Wall seconds between two updates of the status line (its time changes every frame)."""
LIVE_PERIOD_S = 0.5
"""Wall seconds between two updates of the at-a-glance panel (a headless Chromium with software
WebGL at 1400 x 900 fell behind the messages at 0.33 s on the 2-core machine)."""
DETAIL_PERIOD_S = 1.0
"""Wall seconds between two updates of the Traces, Spectrum, Compare and Devices tabs."""
TRACE_WINDOW_S = 5.0
HISTORY_S = 60.0
"""Seconds of signals kept (the longest trace window; also what the CSV export holds)."""
CHANNELS: tuple[Channel, ...] = tuple(
    dict.fromkeys(
        [c for p in TRACE_PLOTS for c in p.channels()]
        + [*SPECTRUM_CHANNELS, *COMPARE_CHANNELS, *FILTER_CHANNELS, *CANCELLER_CHANNELS, *DEVICES_CHANNELS]
        + [*BRAKING_CHANNELS]
    )
)
"""Every channel a view reads from the history."""


def scene_contacts(sim: Simulation, geometry: RigGeometry) -> list[ContactForce]:
    """The session's contact adapter: the simulation's contacts split for the scene's arrows
    (a module function, so that it pickles for the simulation process)."""
    return split_contact_forces(sim.contacts(), geometry)


class Dashboard:
    """The page of one server, driven by one :class:`SimulationSession` (module docstring).

    ``Dashboard(server, scenario_path, overrides)`` loads the scenario (``overrides``: ``--set``
    strings of :func:`rollerrig.scenario.load_scenario`, kept for every reset and scenario
    change), starts the session (paused; ``isolation``: the simulation in a process of its own,
    the default, or in a thread, see :mod:`rollerrig.dashboard.session`; ``realtime_cpu``: the
    CPU that process keeps to itself, ``realtime_priority``: its thread's ``SCHED_FIFO`` priority
    while paced in real time, :mod:`rollerrig.cpu_affinity`) and the UI thread. ``close()``
    stops both (not the server).
    """

    def __init__(
        self,
        server: viser.ViserServer,
        scenario_path: str | Path | None = None,
        overrides: Sequence[str] = (),
        scene_rate: float = SCENE_RATE_HZ,
        pacing: str = "realtime",
        isolation: Isolation = "process",
        realtime_cpu: int | None = None,
        realtime_priority: int | None = None,
    ) -> None:
        self.server = server
        self.state = ScenarioState(scenario_path, overrides, HISTORY_S)
        scenario = self.state.scenario
        self.geometry = RigGeometry.from_configs(scenario.vehicle, scenario.rig)
        self.session = SimulationSession(
            self.state.make_simulation,
            partial(scene_contacts, geometry=self.geometry),
            quantum=chunk_quantum,
            duration=scenario.config.duration,
            pacing=pacing,
            channels=CHANNELS,
            history_seconds=HISTORY_S,
            isolation=isolation,
            realtime_cpu=realtime_cpu,
            realtime_priority=realtime_priority,
        )
        self.frames = 0
        self._scene_version = -1
        self._shown_glance: tuple = ()
        self._shown_details: tuple = ()
        server.initial_camera.position = (0.85, -1.15, 0.42)
        server.initial_camera.look_at = (0.16, 0.11, 0.0)
        server.initial_camera.up = (0.0, 0.0, 1.0)
        configure_page(server)
        self.rig_scene = RigScene(
            server, self.geometry, self.session.snapshot().poses or self.geometry.nominal_poses()
        )
        self._build_gui(scenario)
        self.loop = UiLoop(
            [
                Task("scene", 0.0, self._update_scene),
                Task("status", STATUS_PERIOD_S, lambda: self.status.update(self.session.snapshot())),
                Task("at a glance", LIVE_PERIOD_S, self._update_glance),
                Task("traces", DETAIL_PERIOD_S, self._update_details),
            ],
            scene_rate,
            self.status.show_error,
            server.atomic,
        )

    def _build_gui(self, scenario: Scenario) -> None:
        gui = self.server.gui
        self.status = StatusView(gui, PACING_LABELS)
        tabs = gui.add_tab_group()
        self.controls = Controls(self.server, tabs, self.state, self.session, self._scenario_changed)
        with tabs.add_tab("Traces"):
            self.window = gui.add_slider(
                "Window [s]", min=0.5, max=HISTORY_S, step=0.5, initial_value=TRACE_WINDOW_S
            )
            self.details = TracePlots(gui, DETAIL_PLOTS, TRACE_WINDOW_S)
        with tabs.add_tab("Spectrum"):
            self.spectrum = SpectrumView(gui)
        with tabs.add_tab("Compare"):
            self.compare = CompareView(
                gui,
                lambda: self.session.previous_history,
                lambda t, b: self.controls.notify_all(t, b, color="red"),
            )
        c = scenario.config
        with tabs.add_tab("Devices"):
            self.devices = DevicesView(gui, c.devices, c.hil.dt, c.disturbances.noise.enabled, TRACE_WINDOW_S)
        self.controls.add_view_tab()
        self.glance = GlancePanel(
            self.server,
            c.hil.filter,
            c.hil.dt,
            c.hil.initial_omega,
            c.hil.filter.enabled,
            TRACE_WINDOW_S,
            scenario,
        )

    def _scenario_changed(self, scenario: Scenario) -> None:
        """A new scenario file: its disturbance filter and its braking view in the at-a-glance
        panel, its devices in the Devices tab."""
        c = scenario.config
        self.glance.set_filter(c.hil.filter, c.hil.dt)
        self.glance.braking.set_scenario(scenario)
        self.devices.set_config(c.devices, c.hil.dt, c.disturbances.noise.enabled)
        self._shown_glance = ()

    # ---------------------------------------------------------------- UI tasks
    def _update_scene(self) -> None:
        snap = self.session.snapshot()
        scene, view = self.rig_scene, self.controls
        shown = (float(view.exaggeration.value), float(view.force_arrows.value))
        moved = snap.version != self._scene_version and (bool(snap.poses) or self.frames == 0)
        if not moved and shown == (scene.exaggeration, scene.arrow_factor):
            return
        scene.exaggeration, scene.arrow_factor = shown
        # a simulation without 3D bodies (2D backend) shows the rig at rest
        scene.update(snap.poses or scene.reference, snap.contacts)
        self._scene_version = snap.version
        self.frames += 1

    def _update_glance(self) -> None:
        """The at-a-glance panel, when rows, window, filter switch or live adhesion changed."""
        history, window = self.session.history, float(self.window.value)
        live, hil = self.session.snapshot().live, self.state.scenario.config.hil
        enabled = bool(live.get("filter", hil.filter.enabled))
        mu = float(live.get("mu", hil.adhesion.mu_static))
        shown = (id(history), history.total, window, enabled, mu)
        if shown != self._shown_glance:
            self._shown_glance = shown
            self.glance.update(history, window, enabled, mu)

    def _update_details(self) -> None:
        """The Traces, Spectrum, Compare and Devices tabs, when rows, window, band, reference or
        the shown drive changed."""
        history, window = self.session.history, float(self.window.value)
        band = self.glance.filter_state.band_hz()
        drive = self.devices.drive.value
        shown = (id(history), history.total, window, band, id(self.compare.reference), drive)
        if shown == self._shown_details:
            return
        self._shown_details = shown
        self.details.update(history, window)
        self.spectrum.update(history_spectrum(history), band)
        self.compare.update(history, window)
        self.devices.update(history, window)

    def close(self) -> None:
        self.loop.close()
        self.session.close()


def serve(
    scenario_path: str | Path | None = None,
    host: str = "127.0.0.1",
    port: int = 8080,
    block: bool = True,
    overrides: Sequence[str] = (),
    isolation: Isolation = "process",
    realtime_cpu: int | None = None,
    realtime_priority: int | None = None,
) -> tuple[viser.ViserServer, Dashboard]:
    """Start the server and the dashboard; with ``block`` wait until Ctrl-C, then shut down.
    ``port=0`` picks a free port (``server.get_port()`` tells which); ``isolation``: where the
    simulation runs (:class:`Dashboard`); ``realtime_cpu``: the CPU the simulation keeps to
    itself (:mod:`rollerrig.cpu_affinity`; this process then runs on the others);
    ``realtime_priority``: the simulation thread's ``SCHED_FIFO`` priority while paced in real
    time."""
    server = viser.ViserServer(host=host, port=port, label="rollerrig", verbose=False)
    try:
        dashboard = Dashboard(
            server, scenario_path, overrides, isolation=isolation, realtime_cpu=realtime_cpu,
            realtime_priority=realtime_priority,
        )  # fmt: skip
    except BaseException:
        server.stop()
        raise
    address = f"rollerrig dashboard: http://{host}:{server.get_port()}  (Ctrl-C to stop)"
    if not block:
        print(address, flush=True)
        return server, dashboard
    try:
        print(address, flush=True)
        while True:
            time.sleep(0.5)
    except KeyboardInterrupt:
        print("rollerrig dashboard: stopping", flush=True)
    finally:
        dashboard.close()
        server.stop()
    return server, dashboard


def main(argv: Sequence[str] | None = None) -> int:
    """``rollerrig dashboard [SCENARIO.toml] [--host H] [--port P] [--set KEY=VALUE ...]
    [--realtime-cpu N [--realtime-priority P]]``."""
    parser = argparse.ArgumentParser(prog="rollerrig dashboard", description=__doc__.splitlines()[0])
    parser.add_argument("scenario", nargs="?", default=None, help="scenario TOML (default: Scenario 2)")
    parser.add_argument("--host", default="127.0.0.1")
    parser.add_argument("--port", type=int, default=8080)
    parser.add_argument(
        "--set", dest="overrides", action="append", default=[], metavar="KEY=VALUE",
        help='scenario override, e.g. --set backend="2d" (repeatable)',
    )  # fmt: skip
    parser.add_argument(
        "--realtime-cpu", type=int, default=None, metavar="N",
        help="run the simulation on CPU N alone, the dashboard on the others (a browser on this "
        "machine: start it on the others too, e.g. taskset -c 0 chromium; docs/dashboard.md)",
    )  # fmt: skip
    parser.add_argument(
        "--realtime-priority", type=int, default=None, metavar="P",
        help="with --realtime-cpu: the simulation's thread under SCHED_FIFO at priority P (1-99) while "
        "paced in real time (needs root, CAP_SYS_NICE or an rtprio limit; docs/dashboard.md)",
    )  # fmt: skip
    args = parser.parse_args(argv)
    if args.realtime_cpu is not None:
        try:
            check_realtime_cpu(args.realtime_cpu)
        except (ValueError, OSError) as exc:
            parser.exit(2, f"error: --realtime-cpu: {exc}\n")
    if args.realtime_priority is not None:
        if args.realtime_cpu is None:
            parser.exit(2, "error: --realtime-priority needs --realtime-cpu (a CPU of its own)\n")
        try:
            check_realtime_priority(args.realtime_priority)
        except (ValueError, OSError) as exc:
            parser.exit(2, f"error: --realtime-priority: {exc}\n")
    try:
        serve(
            args.scenario, args.host, args.port, overrides=args.overrides, realtime_cpu=args.realtime_cpu,
            realtime_priority=args.realtime_priority,
        )  # fmt: skip
    except ConfigError as exc:
        parser.exit(2, f"error: {exc}\n")
    except KeyboardInterrupt:  # during start-up: the server is already stopped
        print("rollerrig dashboard: stopped during start-up", flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
