"""What a campaign shows at the end: the listing of its runs, the summary table and the plots.

Plots (matplotlib, Agg) in ``OUT/plots/``, from the complete runs of the campaign table:

* ``vs_<axis>.png``: every metric against that axis (one panel per metric), one line per
  combination of the other grid axes (points when sampled);
* ``heatmap_<metric>.png`` when the sweep has two axes (numeric ones first; a boolean or text
  axis counts when it is a grid axis): the metric over them, one panel per combination of the
  other grid axes (cells for two grid axes, the mean of their runs; coloured points when an
  axis is sampled);
* Monte Carlo: ``distributions.png``, the histogram of every metric with its 5, 50 and 95 %
  quantiles (per combination of the grid axes), and those quantiles in ``quantiles.csv``;
* a ``[morris]`` or ``[sobol]`` design: only ``morris_indices.png`` / ``sobol_indices.png``
  (:func:`rollerrig.sensitivity_report.plot_indices`), once every run is complete; the summary
  prints the indices instead of the factor columns.

The metrics plotted are the numeric ``metrics.*`` columns that vary between runs (not the
real-time factor, a figure of the machine).
"""

from __future__ import annotations

import csv
import itertools
import math
import re
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from rollerrig.metrics import METRIC_UNITS
from rollerrig.sensitivity_report import campaign_indices, format_indices, plot_indices
from rollerrig.sweep import Axis, Sweep

QUANTILES = (0.05, 0.50, 0.95)
#: Metrics shown in the printed summary (flattened metrics.json keys), with short headers.
SUMMARY_METRICS = {
    "metrics.torque_error_band_full": "band [N m]",
    "metrics.torque_mean_full": "mean [N m]",
    "metrics.torque_error_band_relative": "band/mean",
    "metrics.speed_error_steady.front": "e_w front [rad/s]",
}
SUMMARY_ROWS = 40
#: Wall-clock figures and the records of how a run was made (provenance, real-time pacing): in
#: the table, not in the plots (column names or their prefixes).
MACHINE_METRICS = ("metrics.realtime_factor", "metrics.provenance.", "metrics.pacing.")
#: Parameters per output in the printed indices of a sensitivity campaign.
SENSITIVITY_TOP = 10
MAX_GROUPS = 10  # one colour each (matplotlib's tab10)

__all__ = ["QUANTILES", "format_plan", "format_summary", "metric_quantiles", "plot_campaign"]


def _fmt(value: Any) -> str:
    if value is None:
        return "-"
    if isinstance(value, float):
        return "nan" if math.isnan(value) else f"{value:.4g}"
    return str(value)


def _text_table(head: Sequence[str], body: list[list[str]]) -> str:
    widths = [max(len(x[c]) for x in [list(head), *body]) for c in range(len(head))]
    lines = [
        "  ".join(x.ljust(w) for x, w in zip(row, widths, strict=True)).rstrip() for row in [head, *body]
    ]
    lines.insert(1, "  ".join("-" * w for w in widths))
    return "\n".join(lines)


def format_plan(sweep: Sweep, states: dict[str, str]) -> str:
    """The ``--dry-run`` listing: every run with its id, its state in the results folder
    (``complete``, ``failed`` -- finished but no result, ``--retry-failed`` runs it again -- or
    ``to run``) and its axis values."""
    axes = [a.name for a in sweep.axes]
    head = ["index", "run_id", "state", *axes]
    body = [
        [str(r.index), r.run_id, states.get(r.run_id, "to run"), *(_fmt(r.axes[a]) for a in axes)]
        for r in sweep.runs
    ]
    c = sweep.config
    complete = sum(1 for s in states.values() if s == "complete")
    title = (
        f"sweep {c.name}: base {sweep.base}, {len(sweep.runs)} runs, {complete} complete, "
        f"{len(states) - complete} failed, {len(sweep.runs) - len(states)} to run"
    )
    return title + "\n" + _text_table(head, body)


def _is_number(v: Any) -> bool:
    return isinstance(v, int | float) and not isinstance(v, bool) and math.isfinite(v)


def metric_columns(rows: list[dict[str, Any]]) -> list[str]:
    """The numeric ``metrics.*`` columns that differ between the rows, except those measuring
    the machine or the run rather than the rig (:data:`MACHINE_METRICS`)."""
    names = dict.fromkeys(
        k for r in rows for k in r if k.startswith("metrics.") and not k.startswith(MACHINE_METRICS)
    )
    out = []
    for name in names:
        values = [r.get(name) for r in rows]
        numbers = [v for v in values if _is_number(v)]
        if numbers and all(v is None or _is_number(v) for v in values) and len(set(numbers)) > 1:
            out.append(name)
    return out


def metric_quantiles(
    rows: list[dict[str, Any]], metrics: list[str], groups: list[Axis]
) -> list[dict[str, Any]]:
    """5/50/95 % quantiles (:data:`QUANTILES`) of each metric over the rows, per combination of
    the ``groups`` axes: ``{"metric", "group", "n", "q05", "q50", "q95"}``."""
    out = []
    for label, members in _groups(rows, groups):
        for name in metrics:
            values = np.array([r[name] for r in members if _is_number(r.get(name))], dtype=float)
            if values.size == 0:
                continue
            q = np.quantile(values, QUANTILES)
            out.append(
                {
                    "metric": name,
                    "group": label,
                    "n": int(values.size),
                    **dict(zip(("q05", "q50", "q95"), q.tolist(), strict=True)),
                }
            )
    return out


def format_summary(
    sweep: Sweep, rows: list[dict[str, Any]], ran: int, skipped: int, interrupted: bool
) -> str:
    """The text printed at the end of a campaign: counts, the first :data:`SUMMARY_ROWS` rows
    with the main metrics, the failed runs and, for Monte Carlo, the quantiles."""
    complete = [r for r in rows if r["status"] == "complete"]
    failed = [r for r in rows if r["status"] != "complete"]
    total = len(sweep.runs)
    lines = [
        f"campaign {sweep.config.name}: {total} runs, {len(complete)} complete, {len(failed)} failed, "
        f"{total - len(rows)} not run (now: ran {ran}, skipped {skipped} already finished"
        + (", interrupted" if interrupted else "")
        + ")"
    ]
    # a sensitivity design's tens of factor columns are in campaign.csv; its indices below
    axes = [] if sweep.is_sensitivity else [a.name for a in sweep.axes]
    metrics = [m for m in SUMMARY_METRICS if any(m in r for r in rows)]
    head = ["index", *axes, "status", "check", *(SUMMARY_METRICS[m] for m in metrics)]
    body = [
        [
            str(r["index"]),
            *(_fmt(r.get(a)) for a in axes),
            r["status"],
            _fmt(r.get("acceptance")),
            # a failed (e.g. diverged) run's numbers are no result: not shown as one
            *(_fmt(r.get(m) if r["status"] == "complete" else None) for m in metrics),
        ]
        for r in rows[:SUMMARY_ROWS]
    ]
    if body:
        lines.append(_text_table(head, body))
    if len(rows) > SUMMARY_ROWS:
        lines.append(f"... {len(rows) - SUMMARY_ROWS} more rows in campaign.csv")
    for r in failed:
        lines.append(f"failed run {r['index']} ({r['run_id']}): {r.get('error')}")
    sens = sweep.config.sensitivity
    if sens is not None and complete:
        if len(complete) < len(sweep.runs):
            lines.append(
                f"sensitivity indices: need every run of the design ({len(complete)} of {len(sweep.runs)})"
            )
        else:
            indices = campaign_indices(sens, complete)
            lines.append(f"{sens.method} indices ({SENSITIVITY_TOP} largest per output):")
            lines.append(format_indices(sens, indices, SENSITIVITY_TOP))
    if sweep.is_montecarlo and complete:
        groups = [a for a in sweep.axes if a.values]
        q = metric_quantiles(complete, [m for m in metric_columns(complete) if m in SUMMARY_METRICS], groups)
        if q:
            lines.append("Monte Carlo quantiles (5 / 50 / 95 %):")
            lines.append(
                _text_table(
                    ["metric", "group", "n", "q05", "q50", "q95"],
                    [
                        [x["metric"], x["group"], str(x["n"]), *(_fmt(x[k]) for k in ("q05", "q50", "q95"))]
                        for x in q
                    ],
                )
            )
    return "\n".join(lines)


# ---------------------------------------------------------------------------------------------
# plots
# ---------------------------------------------------------------------------------------------


def _groups(rows: list[dict[str, Any]], axes: list[Axis]) -> list[tuple[str, list[dict[str, Any]]]]:
    """Rows split by the combinations of the ``axes`` values; when they make more than
    :data:`MAX_GROUPS` groups, by the axes with the fewest values that stay within it (the rest
    fall together); one group "all" without axes."""
    chosen: list[Axis] = []
    for axis in sorted(axes, key=lambda a: len(a.values)):
        if math.prod(len(a.values) for a in chosen) * len(axis.values) <= MAX_GROUPS:
            chosen.append(axis)
    axes = [a for a in axes if a in chosen]
    if not axes:
        return [("all", rows)]
    combos = list(itertools.product(*(a.values for a in axes)))
    out = []
    for combo in combos:
        members = [r for r in rows if all(r.get(a.name) == v for a, v in zip(axes, combo, strict=True))]
        if members:
            out.append(
                (", ".join(f"{_short(a.name)}={_fmt(v)}" for a, v in zip(axes, combo, strict=True)), members)
            )
    return out


def _short(name: str) -> str:
    return name.removeprefix("metrics.")


#: Units of the scenario keys the shipped sweeps vary (an axis not named here is shown bare).
AXIS_UNITS = {
    "hil.initial_omega": "rad/s",
    "hil.adhesion.mu_static": "-",
    "hil.adhesion.mu_dynamic": "-",
    "duration": "s",
    "disturbances.bogie_offset_y": "m, scaled",
}


def _label(name: str) -> str:
    """A metric column or an axis with its unit: ``torque_error_band_full [N m]``
    (:data:`rollerrig.metrics.METRIC_UNITS`, :data:`AXIS_UNITS`; a scale axis is a factor)."""
    short = _short(name)
    unit = METRIC_UNITS.get(short) if name.startswith("metrics.") else AXIS_UNITS.get(name)
    return f"{short} [{unit}]" if unit else short


def _file_name(name: str) -> str:
    return re.sub(r"[^A-Za-z0-9_]+", "_", name.removeprefix("metrics.")).strip("_")


def _x_values(axis: Axis, rows: list[dict[str, Any]]) -> tuple[np.ndarray, list[str] | None]:
    """Numeric x of the rows along ``axis``; booleans and texts at their grid positions with
    tick labels."""
    values = [r[axis.name] for r in rows]
    if all(_is_number(v) for v in values):
        return np.array(values, dtype=float), None
    order = list(axis.values) or sorted(set(values), key=str)
    return np.array([order.index(v) for v in values], dtype=float), [_fmt(v) for v in order]


def _figure(n_panels: int, width: float = 4.2, height: float = 3.2) -> tuple[Any, np.ndarray]:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    ncols = min(3, n_panels)
    nrows = math.ceil(n_panels / ncols)
    fig, axs = plt.subplots(nrows, ncols, figsize=(width * ncols, height * nrows), squeeze=False)
    for ax in axs.flat[n_panels:]:
        ax.set_visible(False)
    return fig, axs.flat


def _save(fig: Any, path: Path, legend_from: Any = None) -> Path:
    """Lay out and write ``fig``; with ``legend_from`` (an axes) its legend, when it has more
    than one entry, goes below the panels."""
    import matplotlib.pyplot as plt

    bottom = 0.0
    if legend_from is not None:
        handles, labels = legend_from.get_legend_handles_labels()
        if len(labels) > 1:
            ncol = min(3, len(labels))
            rows = math.ceil(len(labels) / ncol)
            bottom = (0.1 + 0.22 * rows) / fig.get_figheight()
            fig.legend(handles, labels, loc="lower center", ncol=ncol, fontsize=8, frameon=False)
    fig.tight_layout(rect=(0.0, bottom, 1.0, 1.0))
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def _plot_vs_axis(
    out: Path, sweep: Sweep, axis: Axis, rows: list[dict[str, Any]], metrics: list[str]
) -> Path:
    others = [a for a in sweep.axes if a.values and a is not axis]
    fig, panels = _figure(len(metrics))
    ticks: list[str] | None = None
    for ax, name in zip(panels, metrics, strict=False):
        for label, members in _groups(rows, others):
            members = [r for r in members if _is_number(r.get(name))]
            if not members:
                continue
            x, ticks = _x_values(axis, members)
            y = np.array([r[name] for r in members], dtype=float)
            order = np.argsort(x, kind="stable")
            unique_x = len(set(x.tolist())) == len(x)
            ax.plot(x[order], y[order], "o-" if unique_x and axis.values else "o", ms=4, lw=1, label=label)
        ax.set_xlabel(_label(axis.name) + (" [factor]" if axis.kind == "scale" else ""))
        ax.set_title(_label(name), fontsize=9)
        if ticks is not None:
            ax.set_xticks(range(len(ticks)), ticks)
        ax.grid(alpha=0.3)
    fig.suptitle(f"{sweep.config.name}: metrics vs {axis.name} ({len(rows)} complete runs)")
    return _save(fig, out / f"vs_{_file_name(axis.name)}.png", legend_from=panels[0])


def _plot_heatmap(
    out: Path, sweep: Sweep, x_axis: Axis, y_axis: Axis, rows: list[dict[str, Any]], name: str
) -> Path:
    others = [a for a in sweep.axes if a.values and a not in (x_axis, y_axis)]
    groups = _groups(rows, others)
    fig, panels = _figure(len(groups), width=4.6, height=3.8)
    values = [r[name] for r in rows if _is_number(r.get(name))]
    vmin, vmax = (min(values), max(values)) if values else (0.0, 1.0)
    for ax, (label, members) in zip(panels, groups, strict=False):
        members = [r for r in members if _is_number(r.get(name))]
        if x_axis.values and y_axis.values:
            grid = np.full((len(y_axis.values), len(x_axis.values)), np.nan)
            for j, yv in enumerate(y_axis.values):
                for i, xv in enumerate(x_axis.values):
                    cell = [r[name] for r in members if r[x_axis.name] == xv and r[y_axis.name] == yv]
                    if cell:
                        grid[j, i] = float(np.mean(cell))
            image = ax.imshow(grid, origin="lower", aspect="auto", cmap="viridis", vmin=vmin, vmax=vmax)
            ax.set_xticks(range(len(x_axis.values)), [_fmt(v) for v in x_axis.values])
            ax.set_yticks(range(len(y_axis.values)), [_fmt(v) for v in y_axis.values])
            if grid.size <= 64:
                middle = 0.5 * (vmin + vmax)
                for (j, i), v in np.ndenumerate(grid):
                    if math.isfinite(v):
                        color = "k" if v > middle else "w"
                        ax.text(i, j, f"{v:.3g}", ha="center", va="center", fontsize=7, color=color)
        else:
            x = [r[x_axis.name] for r in members]
            y = [r[y_axis.name] for r in members]
            image = ax.scatter(x, y, c=[r[name] for r in members], cmap="viridis", vmin=vmin, vmax=vmax, s=40)
        ax.set_xlabel(_label(x_axis.name))
        ax.set_ylabel(_label(y_axis.name))
        ax.set_title("" if label == "all" else label, fontsize=9)
        fig.colorbar(image, ax=ax, label=_label(name))
    fig.suptitle(f"{sweep.config.name}: {name.removeprefix('metrics.')}")
    return _save(fig, out / f"heatmap_{_file_name(name)}.png")


def _plot_distributions(
    out: Path, sweep: Sweep, rows: list[dict[str, Any]], metrics: list[str]
) -> list[Path]:
    groups_axes = [a for a in sweep.axes if a.values]
    q = metric_quantiles(rows, metrics, groups_axes)
    fig, panels = _figure(len(metrics))
    for ax, name in zip(panels, metrics, strict=False):
        for (label, members), color in zip(
            _groups(rows, groups_axes), itertools.cycle(["C0", "C1", "C2", "C3"]), strict=False
        ):
            values = [r[name] for r in members if _is_number(r.get(name))]
            if not values:
                continue
            ax.hist(values, bins=min(20, max(5, len(values) // 3)), histtype="step", color=color, label=label)
            for x in (e for e in q if e["metric"] == name and e["group"] == label):
                for key, style in (("q05", ":"), ("q50", "-"), ("q95", ":")):
                    ax.axvline(x[key], color=color, ls=style, lw=1)
        mine = [e for e in q if e["metric"] == name]
        if len(mine) == 1:
            e = mine[0]
            ax.set_title(
                f"{_short(name)}: 5/50/95 % = {e['q05']:.3g} / {e['q50']:.3g} / {e['q95']:.3g}", fontsize=8
            )
        else:
            ax.set_title(_label(name), fontsize=9)
        ax.set_xlabel(_label(name))
        ax.locator_params(axis="x", nbins=5)
        ax.set_ylabel("runs")
        ax.grid(alpha=0.3)
    fig.suptitle(f"{sweep.config.name}: Monte Carlo, {len(rows)} runs (lines: 5, 50, 95 % quantiles)")
    paths = [_save(fig, out / "distributions.png", legend_from=panels[0])]
    with (out / "quantiles.csv").open("w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=["metric", "group", "n", "q05", "q50", "q95"])
        w.writeheader()
        w.writerows(q)
    paths.append(out / "quantiles.csv")
    return paths


def plot_campaign(out_dir: str | Path, sweep: Sweep, rows: list[dict[str, Any]]) -> list[Path]:
    """The plots of the module docstring into ``out_dir`` (created) from the complete rows;
    returns the files written."""
    out = Path(out_dir)
    complete = [r for r in rows if r["status"] == "complete"]
    metrics = metric_columns(complete)
    if not complete or not metrics:
        return []
    out.mkdir(parents=True, exist_ok=True)
    for old in [*out.glob("*.png"), out / "quantiles.csv"]:  # the folder is the campaign's own
        old.unlink(missing_ok=True)
    sens = sweep.config.sensitivity
    if sens is not None:  # one figure of the indices, not a plot per factor
        if len(complete) < len(sweep.runs):
            return []
        return [plot_indices(sens, campaign_indices(sens, complete), out / f"{sens.method}_indices.png")]
    varying = [
        a for a in sweep.axes if a.kind != "montecarlo" and len({repr(r[a.name]) for r in complete}) > 1
    ]
    paths = [_plot_vs_axis(out, sweep, a, complete, metrics) for a in varying]
    numeric = [a for a in varying if all(_is_number(r[a.name]) for r in complete)]
    pair = [*numeric, *(a for a in varying if a not in numeric and a.values)][:2]
    if len(pair) == 2:
        paths += [_plot_heatmap(out, sweep, pair[0], pair[1], complete, m) for m in metrics]
    if sweep.is_montecarlo:
        paths += _plot_distributions(out, sweep, complete, metrics)
    return paths
