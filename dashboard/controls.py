"""The controls of the page: run, live and rebuild parameters, view options, files.

:class:`Controls` adds the widgets of the Run, Parameters and View tabs of the main panel (each
callback next to its widget) and turns them into session commands (:mod:`rollerrig.dashboard.session`) or
changes of the :class:`rollerrig.dashboard.scenario_state.ScenarioState`. Nothing here touches the
simulation: the session's thread does, between two chunks.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import viser

from rollerrig.dashboard.scenario_state import (
    BACKEND_LABELS,
    RebuildParameters,
    ScenarioState,
    scenario_files,
)
from rollerrig.dashboard.session import SimulationSession
from rollerrig.dashboard.traces import to_csv
from rollerrig.rig_model.base.config import ConfigError
from rollerrig.simulation import RECORD_UNITS

PACING_LABELS = {"real time": "realtime", "as fast as possible": "fast"}


def label_of(labels: dict[str, str], value: str) -> str:
    """The label of ``value`` in a label -> value table."""
    return next(k for k, v in labels.items() if v == value)


class Controls:
    """Widgets of the Run, Parameters and View tabs, built inside ``tabs`` of ``server.gui``."""

    def __init__(
        self,
        server: viser.ViserServer,
        tabs: viser.GuiTabGroupHandle,
        state: ScenarioState,
        session: SimulationSession,
        on_scenario: Any,
    ) -> None:
        self.server, self.state, self.session = server, state, session
        self._on_scenario = on_scenario
        self._syncing = False
        gui = server.gui
        with tabs.add_tab("Run"):
            self._run_tab(gui)
        with tabs.add_tab("Parameters"):
            self._parameters_tab(gui)
        self._tabs = tabs

    def add_view_tab(self) -> None:
        """The View tab (last in the tab strip): scene exaggeration and force arrows."""
        gui = self.server.gui
        with self._tabs.add_tab("View"):
            self.exaggeration = gui.add_slider(
                "Displacement exaggeration", min=1.0, max=200.0, step=1.0, initial_value=30.0
            )
            self.force_arrows = gui.add_slider(
                "Force arrow scale", min=0.1, max=5.0, step=0.1, initial_value=1.0
            )
            gui.add_markdown(
                "Red: normal, green: tangential contact force on the wheel (arrow scale 1: static "
                "wheel load = 150 mm; tangential arrows x5). Yellow marks show wheel and roller "
                "rotation; the exaggeration multiplies body displacements from the static pose."
            )

    # ---------------------------------------------------------------- Run
    def _run_tab(self, gui: viser.GuiApi) -> None:
        session = self.session
        names = [p.name for p in scenario_files(self.state.folder)] or [self.state.path.name]
        initial = self.state.path.name if self.state.path.name in names else names[0]
        self.scenario_pick = gui.add_dropdown("Scenario", tuple(names), initial_value=initial)
        gui.add_button("Load scenario").on_click(lambda _: self.load_scenario(self.scenario_pick.value))
        self.start_button = gui.add_button("Start")
        self.start_button.on_click(lambda _: session.start())
        gui.add_button("Pause").on_click(lambda _: session.pause())
        gui.add_button("Step").on_click(lambda _: session.step())
        gui.add_button("Reset").on_click(lambda _: session.reset())
        self.pacing = gui.add_dropdown(
            "Pacing", tuple(PACING_LABELS), initial_value=label_of(PACING_LABELS, session.snapshot().pacing)
        )
        self.pacing.on_update(lambda _: session.set_pacing(PACING_LABELS[self.pacing.value]))
        gui.add_button("Export traces (CSV)").on_click(self._export_csv)
        self.save_name = gui.add_text(
            "Save as", initial_value=f"{self.state.scenario.config.name}_dashboard.toml"
        )
        gui.add_button("Save parameters (TOML)").on_click(self._save_scenario)

    def _export_csv(self, event: viser.GuiEvent) -> None:
        signals = self.session.call(lambda sim: sim.record()).result(timeout=30.0)
        target = event.client if event.client is not None else self.server
        target.send_file_download(
            f"{self.state.scenario.config.name}_traces.csv", to_csv(signals, RECORD_UNITS)
        )

    def _save_scenario(self, event: viser.GuiEvent) -> None:
        name = Path(str(self.save_name.value)).name
        if not name.endswith(".toml"):
            name += ".toml"
        target = event.client if event.client is not None else self.server
        target.send_file_download(name, self.state.scenario_toml(self.session.snapshot().live))

    def load_scenario(self, name: str) -> None:
        """Switch to the scenario file ``name`` of the scenario folder and reset to it."""
        try:
            scenario = self.state.load(self.state.folder / name)
        except ConfigError as exc:
            self.notify_all("Scenario not loaded", str(exc), color="red")
            return
        self._syncing = True  # widget assignments call their callbacks: show, do not re-apply
        try:
            self.imbalance.value = self.state.rebuild.imbalance_scaled
            self.backend.value = label_of(BACKEND_LABELS, self.state.rebuild.backend)
        finally:
            self._syncing = False
        self.session.set_factory(self.state.make_simulation, scenario.config.duration)
        c = scenario.config
        self.mu.value = c.hil.adhesion.mu_static
        self.filter_on.value = c.hil.filter.enabled
        self.torque.value = 1.0
        self.brake.value = 1.0
        self.brake.disabled = not c.hil.brake.enabled
        self._on_scenario(scenario)

    # ---------------------------------------------------------------- Parameters
    def _parameters_tab(self, gui: viser.GuiApi) -> None:
        c = self.state.scenario.config
        session = self.session
        gui.add_markdown("Live: act on the running simulation.")
        self.mu = gui.add_slider(
            "Adhesion mu", min=0.01, max=0.5, step=0.005, initial_value=c.hil.adhesion.mu_static
        )
        self.mu.on_update(lambda _: session.set_live("mu", self.mu.value))
        self.filter_on = gui.add_checkbox("Filter on", initial_value=c.hil.filter.enabled)
        self.filter_on.on_update(lambda _: session.set_live("filter", self.filter_on.value))
        self.torque = gui.add_slider(
            "Torque demand (x scenario ramp)", min=0.0, max=2.0, step=0.05, initial_value=1.0
        )
        self.torque.on_update(lambda _: session.set_live("torque_demand", self.torque.value))
        self.brake = gui.add_slider(
            "Brake demand (x scenario brake)",
            min=0.0,
            max=1.0,
            step=0.05,
            initial_value=1.0,
            disabled=not c.hil.brake.enabled,
            hint="Scales the scenario's brake demand ([hil.brake]); only a braking scenario has one.",
        )
        self.brake.on_update(lambda _: session.set_live("brake", self.brake.value))
        gui.add_markdown("Rebuild parameters: **they apply on Reset**.")
        self.imbalance = gui.add_number(
            "Imbalance [kg m]", initial_value=self.state.rebuild.imbalance_scaled, min=0.0, step=1e-6
        )
        self.imbalance.on_update(self._set_rebuild)
        self.backend = gui.add_dropdown(
            "Rig backend",
            tuple(BACKEND_LABELS),
            initial_value=label_of(BACKEND_LABELS, self.state.rebuild.backend),
        )
        self.backend.on_update(self._set_rebuild)

    def _set_rebuild(self, _event: Any) -> None:
        if self._syncing:
            return
        rebuild = RebuildParameters(float(self.imbalance.value), BACKEND_LABELS[self.backend.value])
        if rebuild != self.state.rebuild:
            self.state.rebuild = rebuild
            self.notify_all("Rebuild parameter", "It applies on Reset.", auto_close_seconds=4.0)

    def notify_all(self, title: str, body: str, **kwargs: Any) -> None:
        """A notification in every connected page."""
        for client in self.server.get_clients().values():
            client.add_notification(title, body, **kwargs)
