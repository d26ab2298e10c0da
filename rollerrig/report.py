"""One self-contained HTML report of result folders: ``rollerrig report RESULTS_DIR... --out FILE``.

For each folder written by ``rollerrig run`` the page holds: the metrics against the scenario's
``[acceptance]`` table (:func:`rollerrig.metrics.check_acceptance`, pass/fail), every metric
with its unit, the paper-style plots (the folder's PNG files; re-plotted from
``timeseries.csv`` with :func:`rollerrig.plots.plot_run` when missing), the spectrum of the
estimated torque (the folder's ``spectrum.png``, else re-plotted the same way), the config that
produced it (``config.toml``, ``vehicle.toml``, ``rig.toml``) and its provenance. With several
folders a comparison table comes first: their key metrics side by side and the config keys in
which they differ. Images are embedded (base64 PNG), styles inline: the file opens offline and
can be mailed as it is. The result folders are only read.
"""

from __future__ import annotations

import base64
import contextlib
import html
import json
import math
import tempfile
from dataclasses import dataclass, field
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

from rollerrig import __version__
from rollerrig.metrics import METRIC_UNITS, check_acceptance, run_criteria
from rollerrig.plots import plot_run
from rollerrig.results import flatten, read_timeseries
from rollerrig.rig_model.base.config import ConfigError
from rollerrig.scenario import Scenario, load_scenario

#: The plots of a results folder, in page order, with their captions (paper figures).
PLOT_FILES = {
    "torque.png": "Real vs estimated torque, full scale (paper Figs 11, 14, 16)",
    "speed_error.png": "Speed error of the MDM rig wheelsets (paper Figs 12, 15, 17)",
    "lateral_displacement.png": "Lateral displacement of the rig wheelsets, scaled (paper Fig. 13)",
}
SPECTRUM_FILE = "spectrum.png"
SPECTRUM_CAPTION = "PSD of the estimated torque before (C~) and after (C_hat) the filter (paper Fig. 6)"

#: The rows of the comparison table (flattened metric keys).
COMPARED = (
    "torque_error_band_full",
    "torque_error_band_aligned_full",
    "torque_error_band_unfiltered_full",
    "torque_mean_full",
    "torque_error_band_relative",
    "speed_error_steady.front",
    "speed_error_steady.rear",
    "gy_final_over_initial",
    "error_harmonic_share",
    "antiskid_activations",
    "wheel_rotation_frequency_hz",
    "train_speed_kmh",
    "window",
    "realtime_factor",
)

__all__ = [
    "RunResult",
    "format_value",
    "load_run",
    "render_report",
    "write_report",
]


@dataclass
class RunResult:
    """What the report shows of one results folder."""

    folder: Path
    metrics: dict[str, Any]
    scenario: Scenario
    acceptance: list[dict[str, Any]]
    texts: dict[str, str]
    figures: list[tuple[str, str, bytes]] = field(default_factory=list)  # (file, caption, PNG)
    notes: list[str] = field(default_factory=list)


def format_value(value: Any) -> str:
    """A metric or config value as the report prints it: numbers to 4 significant digits,
    None as ``n/a``, lists in brackets, tables as ``{key = value, ...}``."""
    if value is None:
        return "n/a"
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, int):
        return str(value)
    if isinstance(value, float):
        return f"{value:.4g}" if math.isfinite(value) else str(value)
    if isinstance(value, list | tuple):
        return "[" + ", ".join(format_value(v) for v in value) + "]"
    if isinstance(value, dict):
        return "{" + ", ".join(f"{k} = {format_value(v)}" for k, v in value.items()) + "}"
    return str(value)


def _read_json(path: Path) -> dict[str, Any]:
    if not path.is_file():
        raise ConfigError(f"{path}: file not found (not a folder written by 'rollerrig run')")
    try:
        data = json.loads(path.read_text())
    except json.JSONDecodeError as exc:
        raise ConfigError(f"{path}: not valid JSON: {exc}") from None
    if not isinstance(data, dict):
        raise ConfigError(f"{path}: expected a JSON object of metrics")
    return data


def load_run(folder: str | Path) -> RunResult:
    """Read a results folder (metrics.json, config.toml with vehicle.toml and rig.toml, the
    plots or timeseries.csv). :class:`ConfigError` naming the file when metrics.json or the
    config is missing or malformed; missing plots and time series are notes on the page."""
    folder = Path(folder)
    if not folder.is_dir():
        raise ConfigError(f"{folder}: not a folder (give folders written by 'rollerrig run')")
    metrics = _read_json(folder / "metrics.json")
    scenario = load_scenario(folder / "config.toml")
    criteria, _ = run_criteria(scenario.config.acceptance.model_dump(), metrics, scenario.config)
    acceptance = check_acceptance(metrics, criteria)
    texts = {name: (folder / name).read_text() for name in ("config.toml", "vehicle.toml", "rig.toml")}
    run = RunResult(folder, metrics, scenario, acceptance, texts)
    record = None
    csv = folder / "timeseries.csv"
    figures = {**PLOT_FILES, SPECTRUM_FILE: SPECTRUM_CAPTION}
    missing = [name for name in figures if not (folder / name).is_file()]
    if missing:
        if csv.is_file():
            try:
                record = read_timeseries(csv)
            except ValueError as exc:
                run.notes.append(f"timeseries.csv not readable ({exc}): missing plots not redrawn")
        else:
            run.notes.append("timeseries.csv missing: plots that are not in the folder are not shown")
    replotted: dict[str, bytes] = {}
    if record is not None and len(record["time"]) > 1:
        with tempfile.TemporaryDirectory() as tmp:
            for path in plot_run(Path(tmp), scenario, record):
                replotted[path.name] = path.read_bytes()
    for name, caption in figures.items():
        if (folder / name).is_file():
            run.figures.append((name, caption, (folder / name).read_bytes()))
        elif name in replotted:
            run.figures.append((name, caption + "; redrawn from timeseries.csv", replotted[name]))
        elif name == SPECTRUM_FILE and record is not None:
            run.notes.append("no spectrum: the metrics window holds too few samples")
    return run


# ---------------------------------------------------------------------------------------------
# HTML
# ---------------------------------------------------------------------------------------------

STYLE = """
body { font-family: system-ui, sans-serif; margin: 1.5em auto; max-width: 1100px; color: #222; }
h1 { font-size: 1.5em; } h2 { border-bottom: 2px solid #ccc; padding-top: .6em; }
table { border-collapse: collapse; margin: .5em 0 1em; font-size: .9em; }
th, td { border: 1px solid #ccc; padding: .25em .6em; text-align: left; vertical-align: top; }
th { background: #f3f3f3; } td.num { text-align: right; font-variant-numeric: tabular-nums; }
tr.pass td.result { background: #d9f2d9; } tr.fail td.result { background: #f8d0d0; font-weight: bold; }
.status-ok { color: #070; } .status-failed { color: #b00; font-weight: bold; } .note { color: #8a5a00; }
figure { display: inline-block; margin: .3em; max-width: 100%; }
figure img { max-width: 100%; border: 1px solid #ddd; } figcaption { font-size: .8em; color: #555; }
pre { background: #f7f7f7; padding: .6em; overflow-x: auto; font-size: .8em; }
"""


def _e(value: Any) -> str:
    return html.escape(str(value), quote=True)


def _run_labels(runs: list[RunResult]) -> list[str]:
    """Folder names, or the full paths when two folders share a name."""
    names = [r.folder.name for r in runs]
    return names if len(set(names)) == len(names) else [str(r.folder) for r in runs]


def _acceptance_summary(run: RunResult) -> str:
    met = sum(r["ok"] for r in run.acceptance)
    return f"{met} of {len(run.acceptance)} met" if run.acceptance else "no criteria"


def _acceptance_table(run: RunResult) -> str:
    if not run.acceptance:
        return "<p>The scenario has no <code>[acceptance]</code> criteria.</p>"
    rows = "".join(
        f'<tr class="{"pass" if r["ok"] else "fail"}" data-key="{_e(r["key"])}">'
        f'<td>{_e(r["criterion"])}</td><td class="num">{_e(format_value(r["value"]))}</td>'
        f"<td>{_e(r['op'])} {_e(format_value(r['limit']))}</td>"
        f'<td class="result">{"pass" if r["ok"] else "FAIL"}</td></tr>'
        for r in run.acceptance
    )
    head = "<tr><th>criterion</th><th>value</th><th>limit</th><th>result</th></tr>"
    return f'<table class="acceptance">{head}{rows}</table><p>{_e(_acceptance_summary(run))}</p>'


def _metrics_table(run: RunResult) -> str:
    flat = flatten({k: v for k, v in run.metrics.items() if k != "provenance"})
    rows = "".join(
        f'<tr data-metric="{_e(k)}"><th>{_e(k)}</th><td class="num">{_e(format_value(v))}</td>'
        f"<td>{_e(METRIC_UNITS.get(k, ''))}</td></tr>"
        for k, v in flat.items()
    )
    return f'<table class="metrics"><tr><th>metric</th><th>value</th><th>unit</th></tr>{rows}</table>'


def _provenance_table(run: RunResult) -> str:
    prov = run.metrics.get("provenance")
    if not isinstance(prov, dict):
        return '<p class="note">No provenance recorded (a result written before rollerrig recorded it).</p>'
    rows = "".join(
        f'<tr data-provenance="{_e(k)}"><th>{_e(k)}</th><td>{_e(format_value(v))}</td></tr>'
        for k, v in flatten(prov).items()
    )
    return f'<table class="provenance">{rows}</table>'


def _figures(run: RunResult) -> str:
    out = []
    for name, caption, png in run.figures:
        data = base64.b64encode(png).decode("ascii")
        out.append(
            f'<figure data-file="{_e(name)}"><img src="data:image/png;base64,{data}" alt="{_e(caption)}">'
            f"<figcaption>{_e(name)}: {_e(caption)}</figcaption></figure>"
        )
    return "".join(out) or "<p>No plots.</p>"


def _run_section(index: int, label: str, run: RunResult) -> str:
    c = run.scenario.config
    status = str(run.metrics.get("status", "unknown"))
    status_class = "status-ok" if status == "complete" else "status-failed"
    notes = "".join(f'<p class="note">{_e(n)}</p>' for n in run.notes)
    configs = "".join(
        f"<details><summary>{_e(name)}</summary><pre>{_e(text)}</pre></details>"
        for name, text in run.texts.items()
    )
    return (
        f'<section class="run" id="run-{index}" data-folder="{_e(run.folder)}">'
        f"<h2>{index}. {_e(label)}: {_e(c.name)}</h2>"
        f"<p>{_e(c.description)}</p>"
        f"<p>Folder <code>{_e(run.folder)}</code>; backend {_e(c.backend)}, duration {c.duration:g} s, "
        f"metrics window [{run.scenario.window[0]:g}, {run.scenario.window[1]:g}] s; "
        f'status <span class="{status_class}">{_e(status)}</span></p>{notes}'
        f"<h3>Acceptance</h3>{_acceptance_table(run)}"
        f"<h3>Metrics</h3>{_metrics_table(run)}"
        f"<h3>Plots</h3>{_figures(run)}"
        f"<h3>Config</h3><p>The resolved scenario as run; <code>rollerrig run config.toml</code> in the "
        f"folder runs it again.</p>{configs}"
        f"<h3>Provenance</h3>{_provenance_table(run)}"
        "</section>"
    )


def _differing_config(runs: list[RunResult]) -> dict[str, list[Any]]:
    """The parameters (dotted keys of the scenario, ``vehicle.*``, ``rig.*``) whose resolved
    values differ between the runs; profile files are compared through the config hash row."""
    flats = []
    for run in runs:
        cfg = run.scenario.config.model_dump(mode="json")
        del cfg["description"]
        cfg["vehicle"] = run.scenario.vehicle.model_dump(mode="json")
        cfg["rig"] = run.scenario.rig.model_dump(mode="json")
        del cfg["vehicle"]["wheel_profile"]["file"], cfg["rig"]["roller"]["profile"]["file"]
        flats.append(flatten(cfg))
    keys = sorted(set().union(*flats))
    return {k: [f.get(k) for f in flats] for k in keys if len({json.dumps(f.get(k)) for f in flats}) > 1}


def _short_hash(run: RunResult) -> str:
    prov = run.metrics.get("provenance")
    digest = prov.get("config_hash") if isinstance(prov, dict) else None
    return "n/a" if not digest else digest[: len("sha256:") + 12] + "..."


def _row(header: str, cells: list[str], attrs: str = "", num: bool = False) -> str:
    cls = ' class="num"' if num else ""
    return f"<tr{attrs}><th>{header}</th>" + "".join(f"<td{cls}>{_e(c)}</td>" for c in cells) + "</tr>"


def _comparison(runs: list[RunResult], labels: list[str]) -> str:
    head = "<tr><th></th>" + "".join(
        f'<th><a href="#run-{i}">{_e(s)}</a></th>' for i, s in enumerate(labels, 1)
    )
    rows = [
        _row("scenario", [r.scenario.config.name for r in runs]),
        _row("status", [str(r.metrics.get("status", "unknown")) for r in runs]),
        _row("acceptance", [_acceptance_summary(r) for r in runs]),
        _row("config hash", [_short_hash(r) for r in runs]),
    ]
    flats = [flatten({k: v for k, v in r.metrics.items() if k != "provenance"}) for r in runs]
    for key in COMPARED:
        header = f"{_e(key)} [{_e(METRIC_UNITS[key])}]"
        rows.append(
            _row(header, [format_value(f.get(key)) for f in flats], f' data-metric="{_e(key)}"', True)
        )
    for key, values in _differing_config(runs).items():
        attrs = f' class="config-diff" data-config="{_e(key)}"'
        rows.append(_row(f"config: {_e(key)}", [format_value(v) for v in values], attrs))
    return (
        f'<section id="comparison"><h2>Side by side</h2><table class="comparison">{head}</tr>{"".join(rows)}'
        "</table><p>Config rows: the parameters whose values differ between the runs (the config hash "
        "also covers the contents of the profile files).</p></section>"
    )


def render_report(runs: list[RunResult], generated: datetime | None = None) -> str:
    """The HTML page of ``runs`` (module docstring)."""
    generated = generated or datetime.now(UTC)
    labels = _run_labels(runs)
    nav = "".join(f'<li><a href="#run-{i}">{_e(s)}</a></li>' for i, s in enumerate(labels, 1))
    body = _comparison(runs, labels) if len(runs) > 1 else ""
    body += "".join(
        _run_section(i, label, run) for i, (label, run) in enumerate(zip(labels, runs, strict=True), 1)
    )
    title = "rollerrig report: " + ", ".join(labels)
    return (
        '<!DOCTYPE html>\n<html lang="en"><head><meta charset="utf-8">'
        f"<title>{_e(title)}</title><style>{STYLE}</style></head><body>"
        f"<h1>{_e(title)}</h1><p>Generated {_e(generated.isoformat(timespec='seconds'))} by rollerrig "
        f"{_e(__version__)}; {len(runs)} run{'s' if len(runs) != 1 else ''}.</p><ol>{nav}</ol>"
        f"{body}</body></html>\n"
    )


def write_report(folders: list[str | Path], out: str | Path) -> Path:
    """Read every folder, then write the report to ``out`` (through a temporary file beside it,
    so that a failure leaves an existing report as it was); returns the path. ``out`` must name an
    HTML file (``*.html``, ``*.htm``: never a run's ``metrics.json`` or a folder)."""
    if not folders:
        raise ConfigError("rollerrig report: give at least one results folder")
    out = Path(out)
    if out.is_dir():
        raise ConfigError(f"--out {out} is a folder; give a file such as {out}.html")
    if out.suffix.lower() not in (".html", ".htm"):
        raise ConfigError(f"--out {out}: the report is an HTML page; name it *.html")
    runs = [load_run(f) for f in folders]
    tmp = out.with_name(out.name + ".tmp")
    try:
        out.parent.mkdir(parents=True, exist_ok=True)
        tmp.write_text(render_report(runs), encoding="utf-8")
        tmp.replace(out)
    except OSError as exc:
        with contextlib.suppress(OSError):
            tmp.unlink(missing_ok=True)
        raise ConfigError(f"--out {out}: cannot write it: {exc.strerror or exc}") from None
    return out
