"""Live traces: which recorded signals are plotted, their rolling window, and the CSV export.

The plots (full-scale torques, paper Figs 11-17): real, estimated and filtered torque of each
wheelset of the front bogie (the rig), ``w_ws`` and ``w_hat``, the speed error ``w_ws - w_hat``
front and rear, the lateral displacement ``Gy`` front and rear, the roller motor torques and the
anti-skid state. :data:`LIVE_PLOTS` (front torque, speed error) are on the at-a-glance panel,
:data:`DETAIL_PLOTS` in the Traces tab. Data come from a :class:`rollerrig.dashboard.history.SignalHistory`:
the last ``window`` seconds, min/max-decimated to at most ``MAX_POINTS`` points per series.

Two rules keep every plot current whichever tab or panel is shown (viser's uPlot keeps the x
range relative to the data's span from one update to the next, also while the plot is hidden):
no update is empty (before the first tick a plot gets a placeholder of zeros over
``[0, window]``; an empty first update left the x range NaN for good), and no plot with an
automatic y range gets NaN values (the binary arrays carry no ``null`` and one NaN makes uPlot's
y range NaN: the plot then shows nothing).
"""

from __future__ import annotations

import csv
import io
from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np
import viser
import viser.uplot as uplot

from rollerrig.dashboard.history import MAX_POINTS, Channel, SignalHistory

COLORS = ("#1f77b4", "#d62728", "#2ca02c", "#ff7f0e", "#9467bd", "#8c564b")


@dataclass(frozen=True)
class SeriesSpec:
    """One curve: column ``column`` of signal ``signal`` (None for 1-D signals) times ``factor``."""

    signal: str
    column: int | None
    label: str
    factor: float = 1.0


@dataclass(frozen=True)
class PlotSpec:
    title: str
    series: tuple[SeriesSpec, ...]

    def channels(self) -> list[Channel]:
        """The history channels of the series, in order."""
        return [(s.signal, s.column) for s in self.series]


def _torque(ws: int, name: str) -> PlotSpec:
    return PlotSpec(
        f"Torque wheelset {ws + 1} ({name}) [kN m, full scale]",
        (
            SeriesSpec("torque_real_full", ws, "real C_s", 1e-3),
            SeriesSpec("torque_estimated_full", ws, "estimated C~", 1e-3),
            SeriesSpec("torque_filtered_full", ws, "filtered C_hat", 1e-3),
        ),
    )


FRONT_TORQUE = _torque(0, "front")
SPEED_ERROR = PlotSpec(
    "Speed error w_ws - w_hat [rad/s]",
    (SeriesSpec("speed_error", 0, "front"), SeriesSpec("speed_error", 1, "rear")),
)
LIVE_PLOTS: tuple[PlotSpec, ...] = (FRONT_TORQUE, SPEED_ERROR)
"""Shown at a glance (the default view)."""
DETAIL_PLOTS: tuple[PlotSpec, ...] = (
    _torque(1, "rear"),
    PlotSpec(
        "Wheel speeds [rad/s]",
        (
            SeriesSpec("omega_ws", 0, "w_ws front"),
            SeriesSpec("omega_hat", 0, "w_hat front"),
            SeriesSpec("omega_ws", 1, "w_ws rear"),
            SeriesSpec("omega_hat", 1, "w_hat rear"),
        ),
    ),
    PlotSpec(
        "Lateral displacement Gy [mm, rig scale]",
        (SeriesSpec("gy_scaled", 0, "front", 1e3), SeriesSpec("gy_scaled", 1, "rear", 1e3)),
    ),
    PlotSpec(
        "Roller motor torques [N m, rig scale]",
        (SeriesSpec("roller_torque_scaled", 0, "front"), SeriesSpec("roller_torque_scaled", 1, "rear")),
    ),
    PlotSpec(
        "Anti-skid state (1 = sliding)",
        tuple(SeriesSpec("sliding", i, f"wheelset {i + 1}") for i in range(4)),
    ),
)
"""In the Traces tab."""
TRACE_PLOTS = LIVE_PLOTS + DETAIL_PLOTS


def uplot_series(plot: PlotSpec) -> tuple[uplot.Series, ...]:
    return (uplot.Series(label="t [s]"),) + tuple(
        uplot.Series(label=s.label, stroke=COLORS[i % len(COLORS)], width=1.5, points={"show": False})
        for i, s in enumerate(plot.series)
    )


def window_data(
    history: SignalHistory, plot: PlotSpec, window: float, max_points: int = MAX_POINTS
) -> tuple[np.ndarray, ...]:
    """uPlot data ``(t, y1, y2, ...)`` of ``plot`` over the last ``window`` seconds (before the
    first tick: :func:`placeholder`)."""
    t, values = history.decimated(window, plot.channels(), max_points)
    if len(t) == 0:
        return placeholder(plot, window)
    factors = np.array([s.factor for s in plot.series])
    return (t, *(values * factors).T)


def placeholder(plot: PlotSpec, window: float) -> tuple[np.ndarray, ...]:
    """Zeros over ``[0, window]``: what a plot shows before the first tick (module docstring)."""
    return (np.array([0.0, window]), *np.zeros((len(plot.series), 2)))


def to_csv(signals: Mapping[str, np.ndarray], units: Mapping[str, str] | None = None) -> bytes:
    """CSV of every signal: ``time`` first, one column per 1-D signal, ``name_1..name_n`` per
    wheelset column; headers carry the unit in brackets when ``units`` names it."""
    units = units or {}
    names = ["time"] + [k for k in signals if k != "time"]
    header, columns = [], []
    for name in names:
        v = np.asarray(signals[name])
        unit = f" [{units[name]}]" if name in units else ""
        if v.ndim == 1:
            header.append(f"{name}{unit}")
            columns.append(v)
        else:
            for j in range(v.shape[1]):
                header.append(f"{name}_{j + 1}{unit}")
                columns.append(v[:, j])
    buf = io.StringIO()
    writer = csv.writer(buf, lineterminator="\n")
    writer.writerow(header)
    if columns:
        writer.writerows(np.column_stack(columns).tolist())
    return buf.getvalue().encode()


def add_trace_plot(
    gui: viser.GuiApi, plot: PlotSpec, window: float, aspect: float = 2.0
) -> viser.GuiUplotHandle:
    """The uPlot widget of ``plot`` in the current GUI container, showing :func:`placeholder`."""
    return gui.add_uplot(
        data=placeholder(plot, window),
        series=uplot_series(plot), title=plot.title, aspect=aspect,
        legend={"show": True, "live": False}, scales={"x": {"time": False}},
        axes=(uplot.Axis(), uplot.Axis(size=56)),  # room for labels like -0.002
    )  # fmt: skip


class TracePlots:
    """uPlot widgets of ``specs`` (added to the current GUI container) and their update."""

    def __init__(
        self, gui: viser.GuiApi, specs: tuple[PlotSpec, ...], window: float, aspect: float = 2.0
    ) -> None:
        self.specs = specs
        self.handles = [add_trace_plot(gui, p, window, aspect) for p in specs]

    def update(self, history: SignalHistory, window: float) -> None:
        """Every plot to the last ``window`` seconds of ``history``."""
        for spec, handle in zip(self.specs, self.handles, strict=True):
            handle.data = window_data(history, spec, window)
