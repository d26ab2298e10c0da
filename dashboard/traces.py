"""Live traces: which recorded signals are plotted, the rolling window, and the CSV export.

The plots (full-scale torques, paper Figs 11-17): real, estimated and filtered torque of each
wheelset of the front bogie (the rig), ``w_ws`` and ``w_hat``, the speed error ``w_ws - w_hat``
front and rear, the lateral displacement ``Gy`` front and rear, the roller motor torques and the
anti-skid state. Data come from the simulation's ``record()`` (a dict of numpy arrays, one row
per HIL tick, ``(n,)`` or ``(n, n_wheelsets)``); the window keeps the last ``window`` seconds,
decimated by a stride to at most ``max_points`` points per series (uPlot draws that many fast).
"""

from __future__ import annotations

import csv
import io
from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np
import viser.uplot as uplot

MAX_POINTS = 500
"""Points per series sent to the browser at most."""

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


def _torque(ws: int, name: str) -> PlotSpec:
    return PlotSpec(
        f"Torque wheelset {ws + 1} ({name}) [kN m, full scale]",
        (
            SeriesSpec("torque_real_full", ws, "real C_s", 1e-3),
            SeriesSpec("torque_estimated_full", ws, "estimated C~", 1e-3),
            SeriesSpec("torque_filtered_full", ws, "filtered C_hat", 1e-3),
        ),
    )


TRACE_PLOTS: tuple[PlotSpec, ...] = (
    _torque(0, "front"),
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
        "Speed error w_ws - w_hat [rad/s]",
        (SeriesSpec("speed_error", 0, "front"), SeriesSpec("speed_error", 1, "rear")),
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


def missing_signals(
    signals: Mapping[str, np.ndarray], plots: tuple[PlotSpec, ...] = TRACE_PLOTS
) -> list[str]:
    """Names the plots need that ``signals`` lacks (empty: all there)."""
    needed = {"time"} | {s.signal for p in plots for s in p.series}
    return sorted(needed - set(signals))


def uplot_series(plot: PlotSpec) -> tuple[uplot.Series, ...]:
    return (uplot.Series(label="t [s]"),) + tuple(
        uplot.Series(label=s.label, stroke=COLORS[i % len(COLORS)], width=1.5, points={"show": False})
        for i, s in enumerate(plot.series)
    )


def window_slice(time: np.ndarray, window: float, max_points: int = MAX_POINTS) -> slice:
    """Rows of the last ``window`` seconds of ``time``, every k-th so at most ``max_points``."""
    n = len(time)
    if n == 0:
        return slice(0, 0)
    start = int(np.searchsorted(time, time[-1] - window, side="left"))
    stride = max(1, -(-(n - start) // max_points))
    # align the stride to absolute indices so the decimated points do not jitter between updates
    start += (-start) % stride
    return slice(start, n, stride)


def window_data(
    signals: Mapping[str, np.ndarray], plot: PlotSpec, window: float, max_points: int = MAX_POINTS
) -> tuple[np.ndarray, ...]:
    """uPlot data ``(t, y1, y2, ...)`` of ``plot`` over the last ``window`` seconds."""
    time = np.asarray(signals["time"], dtype=float)
    sl = window_slice(time, window, max_points)
    out = [time[sl]]
    for s in plot.series:
        v = np.asarray(signals[s.signal], dtype=float)
        col = v[sl] if s.column is None or v.ndim == 1 else v[sl, s.column]
        out.append(col * s.factor)
    return tuple(out)


def empty_data(plot: PlotSpec) -> tuple[np.ndarray, ...]:
    return tuple(np.zeros(0) for _ in range(len(plot.series) + 1))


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
