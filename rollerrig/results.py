"""The files of a scenario run in its results folder.

``write_results(out_dir, scenario, record, ...)`` writes:

* ``timeseries.csv`` (unless ``output.timeseries`` is off): time and every recorded signal,
  one column per wheelset (``_1`` .. ``_4``, 1-2 = MDM rig front bogie), the unit in each
  header cell (``torque_real_full_1 [N m]``); beside it ``channels.csv``, every column with its
  unit and its scale (full-scale vehicle, rig, both, dimensionless) in one table;
* ``metrics.json``: :func:`rollerrig.metrics.compute_metrics` plus ``status`` (``"complete"``
  or the failure) and ``provenance`` (:func:`rollerrig.provenance.run_provenance`: code and
  library versions, config hash, seeds, start and wall time, machine);
* ``config.toml`` (+ ``vehicle.toml``, ``rig.toml``): the resolved scenario, every default
  filled in (but the keys set from ``hil.initial_omega``, :data:`rollerrig.scenario.DERIVED_KEYS`),
  runnable again with ``rollerrig run DIR/config.toml`` (same metrics, same config
  hash); profile files outside the shipped data are copied beside them (``wheel_profile.prw``,
  ``roller_profile.prr``), shipped ones are named by their shipped name;
* the PNG plots of :mod:`rollerrig.plots` (paper Figs 11-17);
* ``timeseries.mat`` (MATLAB, ``scipy.io.savemat``) when ``output.mat`` is set.
"""

from __future__ import annotations

import csv
import json
import math
import shutil
import time
from contextlib import AbstractContextManager, nullcontext
from datetime import datetime
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from rollerrig.metrics import SUMMARY_KEYS, compute_metrics
from rollerrig.plots import plot_run
from rollerrig.provenance import run_provenance
from rollerrig.recorder import RECORD_SCALES, RECORD_UNITS
from rollerrig.rig_model.base.config import DATA_DIR, ConfigError, portable_reference, resolve_data_path
from rollerrig.rig_model.base.vehicle import N_WHEELSETS
from rollerrig.scenario import DERIVED_KEYS, Scenario

if TYPE_CHECKING:
    from rollerrig.simulation import HilSimulation

__all__ = [
    "RUN_FILES",
    "RUN_MARKERS",
    "check_output_folder",
    "flatten",
    "prepare_output_folder",
    "read_csv",
    "read_timeseries",
    "run_and_write",
    "to_toml",
    "toml_value",
    "write_channels",
    "write_config",
    "write_csv",
    "write_mat",
    "write_results",
]


def flatten(data: dict[str, Any], prefix: str = "", lists: bool = False) -> dict[str, Any]:
    """Nested dicts as one level of dotted keys: ``{"a": {"b": 1}}`` -> ``{"a.b": 1}``. Lists
    stay values, or with ``lists`` become keys too: ``{"w": [0, 2]}`` -> ``{"w.0": 0, "w.1": 2}``
    (every metric of a metrics.json a column of a campaign's table, whatever it holds)."""
    out: dict[str, Any] = {}
    for key, value in data.items():
        name = f"{prefix}{key}"
        if isinstance(value, dict):
            out.update(flatten(value, name + ".", lists))
        elif lists and isinstance(value, list | tuple):
            out.update(flatten({str(k): v for k, v in enumerate(value)}, name + ".", lists))
        else:
            out[name] = value
    return out


def _columns(record: dict[str, np.ndarray]) -> tuple[list[str], np.ndarray]:
    names, cols = [], []
    for name, arr in record.items():
        unit = RECORD_UNITS.get(name, "-")
        if arr.ndim == 1:
            names.append(f"{name} [{unit}]")
            cols.append(arr[:, None])
        else:
            names.extend(f"{name}_{k + 1} [{unit}]" for k in range(arr.shape[1]))
            cols.append(arr)
    return names, np.hstack(cols) if cols else np.empty((0, 0))


def write_channels(path: Path, record: dict[str, np.ndarray]) -> None:
    """channels.csv: every column of timeseries.csv with its unit and scale
    (:data:`rollerrig.recorder.RECORD_SCALES`: full, rig, both or dimensionless), in one place."""
    names, _ = _columns({k: v[:0] for k, v in record.items()})
    with path.open("w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(["column", "unit", "scale"])
        for cell in names:
            label, _, unit = cell.rpartition(" [")
            base = label if label in RECORD_SCALES else label.rpartition("_")[0]
            w.writerow([cell, unit.removesuffix("]"), RECORD_SCALES[base]])


def write_csv(path: Path, record: dict[str, np.ndarray], every: int = 1) -> None:
    """timeseries.csv: header ``name[_wheelset] [unit]``, one row per (every-th) tick."""
    names, data = _columns(record)
    with path.open("w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(names)
        for row in data[::every]:
            w.writerow([f"{v:.9g}" for v in row])


def read_csv(path: Path) -> tuple[list[str], np.ndarray]:
    """Header and data of a timeseries.csv."""
    with path.open() as fh:
        header = next(csv.reader(fh))
    data = np.loadtxt(path, delimiter=",", skiprows=1, ndmin=2)
    return header, data


def read_timeseries(path: Path) -> dict[str, np.ndarray]:
    """A timeseries.csv back as the record it was written from (:func:`write_csv`): ``(n,)``
    arrays for scalar signals, ``(n, 4)`` for per-wheelset ones (consecutive columns
    ``name_1 .. name_4``). A header cell without its ``[unit]`` is a :class:`ValueError`."""
    header, data = read_csv(path)
    labels = []
    for cell in header:
        label, sep, unit = cell.rpartition(" [")
        if not sep or not unit.endswith("]"):
            raise ValueError(f"{path}: header cell {cell!r} is not 'name [unit]'")
        labels.append(label)
    record: dict[str, np.ndarray] = {}
    col = 0
    while col < len(labels):
        base = labels[col].removesuffix("_1")
        group = [f"{base}_{k + 1}" for k in range(N_WHEELSETS)]
        if base != labels[col] and labels[col : col + N_WHEELSETS] == group:
            record[base] = data[:, col : col + N_WHEELSETS]
            col += N_WHEELSETS
        else:
            record[labels[col]] = data[:, col]
            col += 1
    return record


def toml_value(v: Any) -> str:
    """One value as TOML text: numbers (``repr``, round-trips), booleans, strings, arrays and
    inline tables (None entries of a table are omitted, as in :func:`to_toml`)."""
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int | float):
        if isinstance(v, float) and not math.isfinite(v):
            return "inf" if v > 0 else ("-inf" if v < 0 else "nan")
        return repr(v)
    if isinstance(v, str):
        return json.dumps(v)  # a JSON string is a valid TOML basic string
    if isinstance(v, list | tuple):
        return "[" + ", ".join(toml_value(x) for x in v) + "]"
    if isinstance(v, dict):
        return "{" + ", ".join(f"{k} = {toml_value(x)}" for k, x in v.items() if x is not None) + "}"
    raise TypeError(f"cannot write {type(v).__name__} as TOML")


def to_toml(data: dict[str, Any], prefix: str = "") -> str:
    """TOML text of nested dicts/lists of plain values (None entries are omitted: they are the
    defaults); lists of dicts become arrays of tables."""
    scalars, tables, arrays = [], [], []
    for k, v in data.items():
        if v is None:
            continue
        if isinstance(v, dict):
            tables.append((k, v))
        elif isinstance(v, list | tuple) and v and all(isinstance(x, dict) for x in v):
            arrays.append((k, v))
        else:
            scalars.append(f"{k} = {toml_value(v)}")
    out = "\n".join(scalars) + ("\n" if scalars else "")
    for k, v in tables:
        name = f"{prefix}{k}"
        out += f"\n[{name}]\n" + to_toml(v, name + ".")
    for k, items in arrays:
        name = f"{prefix}{k}"
        for item in items:
            out += f"\n[[{name}]]\n" + to_toml(item, name + ".")
    return out


def _profile_reference(out_dir: Path, file: str | None, stem: str) -> str | None:
    """How the results folder's vehicle.toml / rig.toml names a profile file: its shipped name,
    or a copy ``out_dir/<stem><suffix>`` of a file outside the shipped data (the folder then
    holds every file the run used)."""
    if file is None:
        return None
    path = resolve_data_path(file).resolve()
    if path.is_relative_to(DATA_DIR):
        return portable_reference(path)
    copy = out_dir / f"{stem}{path.suffix}"
    if copy.resolve() != path:
        shutil.copyfile(path, copy)
    return copy.name


def write_config(out_dir: Path, scenario: Scenario) -> None:
    """config.toml (the scenario as run, all defaults) with vehicle.toml and rig.toml beside it
    (and copies of profile files outside the shipped data)."""
    cfg = scenario.config.model_dump(mode="json")
    for key in DERIVED_KEYS:  # set from hil.initial_omega, not by the file
        *parents, leaf = key.split(".")
        node = cfg
        for part in parents:
            node = node[part]
        del node[leaf]
    cfg["vehicle"] = "vehicle.toml"
    cfg["rig"] = "rig.toml"
    vehicle = scenario.vehicle.model_dump(mode="json")
    vehicle["wheel_profile"]["file"] = _profile_reference(
        out_dir, scenario.vehicle.wheel_profile.file, "wheel_profile"
    )
    rig = scenario.rig.model_dump(mode="json")
    rig["roller"]["profile"]["file"] = _profile_reference(
        out_dir, scenario.rig.roller.profile.file, "roller_profile"
    )
    header = f"# resolved from {scenario.source}\n"
    (out_dir / "config.toml").write_text(header + to_toml(cfg))
    (out_dir / "vehicle.toml").write_text(to_toml(vehicle))
    (out_dir / "rig.toml").write_text(to_toml(rig))


def write_mat(path: Path, record: dict[str, np.ndarray], metrics: dict[str, Any]) -> None:
    """MATLAB file: one variable per signal (MATLAB-safe names), units in ``units``."""
    from scipy.io import savemat

    data: dict[str, Any] = {name: arr for name, arr in record.items()}
    data["units"] = {name: RECORD_UNITS.get(name, "-") for name in record}
    data["metrics"] = _mat_struct(metrics)
    savemat(path, data, do_compression=True, long_field_names=True)


def _mat_struct(values: dict[str, Any]) -> dict[str, Any]:
    """``values`` as a MATLAB struct: None -> NaN at every depth, text left out."""
    return {
        k: _mat_struct(v) if isinstance(v, dict) else (np.nan if v is None else v)
        for k, v in values.items()
        if not isinstance(v, str)
    }


def write_results(
    out_dir: str | Path,
    scenario: Scenario,
    record: dict[str, np.ndarray],
    realtime_factor: float,
    failure: str | None = None,
    start_time: datetime | None = None,
    wall_time_s: float | None = None,
    pacing: dict[str, Any] | None = None,
) -> dict[str, Any]:
    """Write every output of a run into ``out_dir`` (created); returns the metrics written.

    Metrics whose window the (failed) run did not reach are written as None with the reason.
    ``start_time`` (timezone-aware) and ``wall_time_s`` (model build and simulation) go into the
    provenance (None: not measured); ``pacing`` (:meth:`HilSimulation.pacing_report` of a
    real-time run) is added as is."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    write_config(out, scenario)
    if scenario.config.output.timeseries:
        write_csv(out / "timeseries.csv", record, scenario.config.output.csv_every)
        write_channels(out / "channels.csv", record)
    try:
        metrics = compute_metrics(record, scenario, realtime_factor)
        note = None
    except ValueError as exc:
        metrics = dict.fromkeys(SUMMARY_KEYS)
        rtf = realtime_factor if math.isfinite(realtime_factor) else None
        metrics.update(window=list(scenario.window), realtime_factor=rtf)
        note = str(exc)
    metrics["status"] = "complete" if failure is None else f"failed: {failure}"
    if pacing is not None:
        metrics["pacing"] = pacing
    if note:
        metrics["note"] = note
    metrics["provenance"] = run_provenance(scenario, start_time, wall_time_s)
    (out / "metrics.json").write_text(json.dumps(metrics, indent=2) + "\n")
    if scenario.config.output.mat:
        write_mat(out / "timeseries.mat", record, metrics)
    if scenario.config.output.plots and len(record["time"]) > 1:
        plot_run(out, scenario, record)
    return metrics


#: The files whose presence means a folder holds a run (written first and last by a run).
RUN_MARKERS = ("config.toml", "metrics.json")
#: What a previous run left that a new run in the same folder may not write again (a run with
#: ``output.plots`` off, no MATLAB file, no CSV): removed by ``--overwrite`` so that nothing in the
#: folder is from another run.
_RUN_OUTPUTS = ("metrics.json", "timeseries.csv", "channels.csv", "timeseries.mat", "*.png")
#: Every file a run may write into its folder (:func:`write_results`; names and glob patterns):
#: its config files, the profile copies, and the outputs.
RUN_FILES = ("config.toml", "vehicle.toml", "rig.toml", "wheel_profile.*", "roller_profile.*", *_RUN_OUTPUTS)
#: The file that marks a campaign's folder (:mod:`rollerrig.campaign_store`).
_CAMPAIGN_MARKER = "sweep.toml"


def _scenario_inputs(scenario: Scenario) -> set[Path]:
    """The files ``scenario`` was read from: the scenario, vehicle, rig and profile files."""
    profiles = [scenario.vehicle.wheel_profile.file, scenario.rig.roller.profile.file]
    return {Path(f).resolve() for f in scenario.files} | {
        resolve_data_path(f).resolve() for f in profiles if f is not None
    }


def check_output_folder(out_dir: Path, scenario: Scenario, overwrite: bool = False) -> None:
    """Check, before anything is built or written, that a run of ``scenario`` may write into
    ``out_dir``; a :class:`ConfigError` naming the folder and the files otherwise:

    * a path that is a file, or below one, is refused;
    * a folder that holds any file a run writes (:data:`RUN_FILES`: an earlier run, or a user's own
      ``vehicle.toml``) is refused unless ``overwrite``, naming the two ways on (another ``--out``,
      or ``--overwrite``), so that nothing is replaced without a word;
    * a file the run would write that is one of the scenario's own inputs (its scenario, vehicle,
      rig or profile file) is refused even with ``overwrite``, unless the folder holds a run (its
      ``metrics.json``): a run's ``config.toml`` run again in place rewrites the files that run
      wrote; a campaign's folder is refused too.

    Why refuse rather than pick a fresh folder: ``rollerrig check results/NAME`` and the
    documented commands name the folder, and a silently suffixed output would leave them
    reading the old run. Nothing is created or removed here: :func:`prepare_output_folder` does
    that once the model is built."""
    out_dir = Path(out_dir)
    for folder in (out_dir, *out_dir.parents):
        if folder.exists() and not folder.is_dir():
            raise ConfigError(f"{out_dir}: {folder} is a file, not a folder; choose another --out DIR")
    if not out_dir.is_dir():
        return
    if (out_dir / _CAMPAIGN_MARKER).is_file():
        raise ConfigError(
            f"{out_dir}: holds a campaign ({_CAMPAIGN_MARKER}); a single run goes into a folder of its "
            "own: choose another folder with --out DIR"
        )
    held = sorted({p for pattern in RUN_FILES for p in out_dir.glob(pattern) if p.is_file()})
    if held and not overwrite:
        what = "a run" if any(p.name in RUN_MARKERS for p in held) else "files a run writes"
        names = ", ".join(p.name for p in held[:6]) + (", ..." if len(held) > 6 else "")
        raise ConfigError(
            f"{out_dir}: already holds {what} ({names}); choose another folder with --out DIR, or add "
            "--overwrite to replace it"
        )
    reads = _scenario_inputs(scenario)
    inputs = [p for p in held if p.resolve() in reads]
    if inputs and not (out_dir / "metrics.json").is_file():  # a run's own config files may be rewritten
        raise ConfigError(
            f"{out_dir}: the run would overwrite {', '.join(p.name for p in inputs)}, which this scenario "
            "reads; choose another folder with --out DIR"
        )


def prepare_output_folder(out_dir: Path, overwrite: bool = False) -> None:
    """Create ``out_dir`` for a run that :func:`check_output_folder` accepted and whose model is
    built; with ``overwrite`` the outputs of an earlier run there are removed first (the config
    files are rewritten by the run). An error of the file system is a :class:`ConfigError`."""
    out_dir = Path(out_dir)
    try:
        out_dir.mkdir(parents=True, exist_ok=True)
        if overwrite:
            for pattern in _RUN_OUTPUTS:
                for stale in out_dir.glob(pattern):
                    stale.unlink()
    except OSError as exc:
        raise ConfigError(f"{out_dir}: cannot write the results there: {exc.strerror or exc}") from None


def run_and_write(
    out_dir: str | Path, sim: HilSimulation, start_time: datetime, start: float, progress: bool = False,
    during_run: AbstractContextManager[object] | None = None,
) -> dict[str, Any]:  # fmt: skip
    """Run ``sim`` to its scenario's end (:meth:`HilSimulation.run`; a failure stops it) and
    :func:`write_results` into ``out_dir``: its real-time factor, failure and pacing report, and
    the wall time since ``start`` (``time.perf_counter()`` before the model was built) as of the
    run's end. ``during_run``: entered for the run alone, not the writing (e.g.
    :func:`rollerrig.cpu_affinity.realtime`). Returns the metrics written."""
    with during_run or nullcontext():
        record = sim.run(progress=progress)
    wall_time_s = time.perf_counter() - start
    return write_results(
        out_dir, sim.scenario, record, sim.realtime_factor, sim.failure,
        start_time=start_time, wall_time_s=wall_time_s, pacing=sim.pacing_report(),
    )  # fmt: skip
