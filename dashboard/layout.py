"""Where things are on the page: the main panel on the left, the at-a-glance panel on the right.

At 1400 x 900 (and wider) the default view shows without a click: the control panel docked
left (status line, then the tabs Run, Parameters, Traces, Spectrum, Compare, Devices, View, in
two rows), the 3D rig in the middle, and docked right the at-a-glance panel
(:class:`GlancePanel`): the live torque of the front wheelset (real ``C_s``, estimated ``C~``,
filtered ``C_hat``), the speed error and the state of the disturbance filter, and in a braking
scenario the braking view (:class:`rollerrig.dashboard.braking_view.BrakingView`). viser 1.1 docks
standalone panels (``gui.add_panel``, ``dock_left`` / ``dock_right`` / ``dock_below``) beside its
main panel; the user can still move, float or minimise each.
"""

from __future__ import annotations

import viser

from rollerrig.dashboard.braking_view import BrakingView
from rollerrig.dashboard.canceller_view import CancellerStateView
from rollerrig.dashboard.filter_band import BankStateView
from rollerrig.dashboard.history import SignalHistory
from rollerrig.dashboard.traces import LIVE_PLOTS, TracePlots
from rollerrig.hil_blocks.multistate_filter import MultiStateFilter, MultiStateFilterConfig
from rollerrig.hil_blocks.synchronous_canceller import SynchronousCancellerConfig
from rollerrig.scenario import Scenario

MAIN_PANEL_WIDTH = 330
"""Width [CSS px] of the control panel, docked left."""
GLANCE_PANEL_WIDTH = 450
"""Width [CSS px] of the at-a-glance panel, docked right."""
GLANCE_ASPECT = 2.4
"""Width / height of the at-a-glance plots (three fit in 900 px of height)."""


def configure_page(server: viser.ViserServer) -> None:
    """Theme and the control panel docked left."""
    server.gui.configure_theme(control_width="large", show_share_button=False)
    server.gui.main_panel.dock_left()
    server.gui.main_panel.set_width(MAIN_PANEL_WIDTH)


class GlancePanel:
    """The right panel: live traces of :data:`rollerrig.dashboard.traces.LIVE_PLOTS` and, in its
    "Disturbance filter" folder, the state of the scenario's filter: the bank view
    (:class:`rollerrig.dashboard.filter_band.BankStateView`) or the canceller view
    (:class:`rollerrig.dashboard.canceller_view.CancellerStateView`), the other one hidden; its "Braking"
    folder (:class:`rollerrig.dashboard.braking_view.BrakingView`), shown in a braking scenario only."""

    def __init__(
        self,
        server: viser.ViserServer,
        filter_config: MultiStateFilterConfig | SynchronousCancellerConfig,
        dt: float,
        omega: float,
        enabled: bool,
        window: float,
        scenario: Scenario,
    ):
        gui = server.gui
        self.panel = gui.add_panel()
        bank_config = (
            filter_config if isinstance(filter_config, MultiStateFilterConfig) else MultiStateFilterConfig()
        )
        sync_config = (
            filter_config
            if isinstance(filter_config, SynchronousCancellerConfig)
            else SynchronousCancellerConfig()
        )
        with self.panel.add_tab("At a glance"):
            self.traces = TracePlots(gui, LIVE_PLOTS, window, aspect=GLANCE_ASPECT)
            with gui.add_folder("Disturbance filter"):
                self.bank = BankStateView(
                    gui, MultiStateFilter(bank_config, dt), omega, enabled, aspect=GLANCE_ASPECT
                )
                self.canceller = CancellerStateView(gui, sync_config, enabled, aspect=GLANCE_ASPECT)
            self.braking = BrakingView(gui, scenario, window, GLANCE_ASPECT)
        self.panel.dock_right()
        self.panel.set_width(GLANCE_PANEL_WIDTH)
        self.set_filter(filter_config, dt)

    @property
    def filter_state(self) -> BankStateView | CancellerStateView:
        """The view of the scenario's filter."""
        return self.canceller if self._synchronous else self.bank

    def set_filter(
        self, filter_config: MultiStateFilterConfig | SynchronousCancellerConfig, dt: float
    ) -> None:
        """Show the filter of another scenario (its kind chooses the view)."""
        self._synchronous = isinstance(filter_config, SynchronousCancellerConfig)
        if self._synchronous:
            self.canceller.set_config(filter_config)
        else:
            self.bank.set_bank(MultiStateFilter(filter_config, dt))
        self.bank.set_visible(not self._synchronous)
        self.canceller.set_visible(self._synchronous)

    def update(self, history: SignalHistory, window: float, enabled: bool, mu_static: float) -> None:
        """Traces over the last ``window`` seconds; the filter state (filter ``enabled`` or not);
        the braking view with the line's base adhesion ``mu_static`` (the live one)."""
        self.traces.update(history, window)
        self.filter_state.update(history, enabled)
        self.braking.update(history, window, mu_static)
