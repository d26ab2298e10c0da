"""The braking view of the at-a-glance panel: what a braking test is watched by (issue 19).

In a scenario whose brake is on (``[hil.brake] enabled = true``, ``docs/braking.md``) the
at-a-glance panel's "Braking" folder shows, over the trace window:

* the train speed ``x'`` and the four wheels' peripheral speeds ``r w_ws,i`` in km/h (a sliding
  wheel falls below the train);
* a line of the latest tick: each wheelset's WSP valve state (apply, hold, dump, refill) and the
  adhesion ``mu_available,i`` it finds now;
* the adhesion ahead: the line's pattern (``[hil.line]``, its patches on the base level
  ``hil.adhesion.mu_static`` or the live one of the adhesion slider) over the :data:`AHEAD_M`
  metres in front of the leading wheelset, before any recovery
  (:meth:`rollerrig.hil_blocks.rail_adhesion.RailAdhesion.pattern`).

In any other scenario the folder is hidden.
"""

from __future__ import annotations

import numpy as np
import viser
import viser.uplot as uplot

from rollerrig.dashboard.history import Channel, SignalHistory
from rollerrig.dashboard.traces import PlotSpec, SeriesSpec, add_trace_plot, window_data
from rollerrig.hil_blocks.brake import APPLY, DUMP, HOLD, REFILL
from rollerrig.hil_blocks.rail_adhesion import RailAdhesion, wheelset_offsets
from rollerrig.metrics import KMH_PER_MS
from rollerrig.rig_model.base.vehicle import N_WHEELSETS, VehicleConfig
from rollerrig.scenario import Scenario

AHEAD_M = 500.0
"""Length [m] of line ahead of the leading wheelset the adhesion plot shows."""
AHEAD_POINTS = 201
"""Points of the adhesion-ahead plot (2.5 m apart over 500 m)."""
VALVE_NAMES = {APPLY: "apply", HOLD: "hold", DUMP: "dump", REFILL: "refill"}


def speeds_plot(vehicle: VehicleConfig) -> PlotSpec:
    """Train speed and the wheels' peripheral speeds [km/h]."""
    r = vehicle.wheelset.nominal_wheel_radius
    return PlotSpec(
        "Train and wheel speeds [km/h]",
        (
            SeriesSpec("train_velocity", None, "train x'", KMH_PER_MS),
            *(SeriesSpec("omega_ws", i, f"wheel {i + 1}", r * KMH_PER_MS) for i in range(N_WHEELSETS)),
        ),
    )


STATE_CHANNELS: tuple[Channel, ...] = (
    ("train_position", None),
    *(("wsp_state", i) for i in range(N_WHEELSETS)),
    *(("mu_available", i) for i in range(N_WHEELSETS)),
)
"""The latest-tick channels of the state line and the adhesion ahead."""
CHANNELS: tuple[Channel, ...] = (
    ("train_velocity", None),
    *(("omega_ws", i) for i in range(N_WHEELSETS)),
    *STATE_CHANNELS,
)
"""What :class:`BrakingView` reads from the history."""


def state_text(wsp_states: np.ndarray, mu_available: np.ndarray) -> str:
    """The state line: each wheelset's valve state and available adhesion."""
    cells = [
        f"{i + 1}: **{VALVE_NAMES.get(int(round(state)), '?')}**, mu {mu:.3f}"
        for i, (state, mu) in enumerate(zip(wsp_states, mu_available, strict=True))
    ]
    return "WSP per wheelset: " + " · ".join(cells)


class BrakingView:
    """The "Braking" folder's plots and state line (module docstring), in the current GUI
    container; ``window`` [s] the initial trace window, ``aspect`` the plots' width / height."""

    def __init__(self, gui: viser.GuiApi, scenario: Scenario, window: float, aspect: float) -> None:
        self.folder = gui.add_folder("Braking")
        with self.folder:
            self.speeds = add_trace_plot(gui, speeds_plot(scenario.vehicle), window, aspect)
            self.state = gui.add_markdown("WSP per wheelset: no tick yet")
            self.ahead = gui.add_uplot(
                data=(np.linspace(0.0, AHEAD_M, 2), np.zeros(2)),
                series=(
                    uplot.Series(label="distance ahead [m]"),
                    uplot.Series(label="mu static", stroke="#2ca02c", width=1.5, points={"show": False}),
                ),
                title=f"Adhesion ahead of the leading wheelset ({AHEAD_M:g} m)",
                aspect=aspect,
                legend={"show": False},
                scales={"x": {"time": False}, "y": {"range": [0.0, None]}},
            )
        self.set_scenario(scenario)

    def set_scenario(self, scenario: Scenario) -> None:
        """Show another scenario's line and vehicle; hidden unless its brake is on."""
        c = scenario.config
        self.plot = speeds_plot(scenario.vehicle)
        self.rail = RailAdhesion(c.hil.line, c.hil.adhesion, scenario.vehicle, c.hil.dt)
        self.lead = max(wheelset_offsets(scenario.vehicle))
        self.folder.visible = c.hil.brake.enabled

    def adhesion_ahead(self, train_position: float, mu_static: float) -> tuple[np.ndarray, np.ndarray]:
        """``(distance ahead [m], mu_static of the pattern)`` from the leading wheelset, on the
        base level ``mu_static``; the line ends at ``hil.line.length``."""
        self.rail.set_mu(mu_static)  # the line's own rule (the patches keep their levels)
        start = train_position + self.lead
        ahead = np.linspace(0.0, max(0.0, min(AHEAD_M, self.rail.config.length - start)), AHEAD_POINTS)
        return ahead, np.array([self.rail.pattern(start + d)[0] for d in ahead])

    def update(self, history: SignalHistory, window: float, mu_static: float) -> None:
        """The plots and the state line over the last ``window`` seconds of ``history``, the line
        ahead on the base level ``mu_static`` (hidden: nothing)."""
        if not self.folder.visible:
            return
        self.speeds.data = window_data(history, self.plot, window)
        _, rows = history.window(2.0 * self.rail.dt, STATE_CHANNELS)
        if len(rows) == 0:
            return
        last = rows[-1]
        self.state.content = state_text(last[1 : 1 + N_WHEELSETS], last[1 + N_WHEELSETS :])
        self.ahead.data = self.adhesion_ahead(float(last[0]), mu_static)
