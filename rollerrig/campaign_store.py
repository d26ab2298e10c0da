"""The results folder of a campaign: one folder per run and the campaign table, resumable.

Layout of ``OUT`` (``rollerrig sweep SWEEP --out OUT``)::

    OUT/sweep.toml             the sweep file as last run
    OUT/runs/<run_id>/         one folder per finished run: metrics.json, config.toml,
                               vehicle.toml, rig.toml (timeseries.csv and plots if asked) and
                               run.json (its axis values, overrides, status, error, wall time,
                               worker, session, finish time)
    OUT/campaign.parquet       the campaign table: one row per finished run of the sweep,
    OUT/campaign.csv           in run order (columns: :func:`table_row`)
    OUT/plots/                 :mod:`rollerrig.campaign_report`

Nothing is lost and nothing counted twice: a run folder appears at once, complete (written
into ``runs/.tmp-*`` and renamed; ``run.json`` marks it finished), the folder of a run id is
written once (a second result of the same run, e.g. after a worker died after finishing, is
dropped), and the table is rewritten from the finished runs after each one (written beside and
renamed over the old one). The table is a function of the folders: a run whose folder exists
is finished, whatever happened to the table, so a campaign resumes from its folders. A lock
(``OUT/.lock``, ``fcntl.flock``) keeps a second campaign out of the same folder.

Running the same sweep again resumes it; a folder that holds something else (another sweep's
``sweep.toml``, a single run, any other file) is refused without ``overwrite``
(:func:`check_campaign_folder`), so that one campaign never silently replaces another's
``sweep.toml`` and table.
"""

from __future__ import annotations

import fcntl
import json
import os
import shutil
import uuid
from collections.abc import Iterable, Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

import pyarrow as pa
import pyarrow.csv as pa_csv
import pyarrow.parquet as pq

from rollerrig.metrics import acceptance_verdict
from rollerrig.results import flatten
from rollerrig.rig_model.base.config import ConfigError, read_toml
from rollerrig.scenario import ScenarioConfig, load_scenario
from rollerrig.sweep import PlannedRun, Sweep

RUNS_DIR = "runs"
RUN_FILE = "run.json"
METRICS_FILE = "metrics.json"
TABLE_PARQUET = "campaign.parquet"
TABLE_CSV = "campaign.csv"
RUN_COLUMNS = ("status", "error", "wall_time_s", "worker", "host", "session", "finished_at")

__all__ = [
    "METRICS_FILE",
    "RUNS_DIR",
    "RUN_FILE",
    "TABLE_CSV",
    "TABLE_PARQUET",
    "CampaignStore",
    "check_campaign_folder",
    "run_states",
    "read_table",
    "table_row",
]


def table_row(
    run: PlannedRun, info: dict[str, Any], metrics: dict[str, Any], base: ScenarioConfig | None = None
) -> dict[str, Any]:
    """One row of the campaign table: ``run_id``, ``index``, the axis values (column = axis
    name), :data:`RUN_COLUMNS` from ``run.json``, ``acceptance`` (``"pass"``, ``"fail"`` or None
    without criteria) and ``acceptance_failed`` (the failing criteria): the run against the
    table as it fits its own settings (:func:`rollerrig.metrics.acceptance_verdict`; ``base``:
    the campaign's base scenario, which the table was written for), and every metric as
    ``metrics.<dotted key>``."""
    row: dict[str, Any] = {"run_id": run.run_id, "index": run.index, **run.axes}
    row.update({k: info.get(k) for k in RUN_COLUMNS})
    verdict, failing = acceptance_verdict(
        {"status": "complete" if info.get("status") == "complete" else "failed", **metrics},
        run.scenario.config,
        base,
    )
    row.update(acceptance=verdict, acceptance_failed=" ".join(failing) or None)
    row.update({f"metrics.{k}": v for k, v in flatten(metrics, lists=True).items()})
    return row


def _column(values: list[Any]) -> pa.Array:
    """A table column; values that share no Arrow type (e.g. a number here, a text there) or that
    a CSV cell cannot hold (an axis of tables, ``hil.filter = [{...}, ...]``, or of arrays) are
    kept as their JSON text."""
    as_text = pa.array([None if v is None else json.dumps(v) for v in values], type=pa.string())
    if any(isinstance(v, dict | list | tuple) for v in values):
        return as_text
    try:
        return pa.array(values)
    except (pa.ArrowInvalid, pa.ArrowTypeError):
        return as_text


def _arrow_table(rows: list[dict[str, Any]]) -> pa.Table:
    names = list(dict.fromkeys(k for row in rows for k in row))
    return pa.table({name: _column([row.get(name) for row in rows]) for name in names})


def read_table(out_dir: str | Path) -> list[dict[str, Any]]:
    """The rows of ``OUT/campaign.parquet`` (dicts, in run order)."""
    return pq.read_table(Path(out_dir) / TABLE_PARQUET).to_pylist()


def _replace_file(path: Path, write: Any) -> None:
    """``write(tmp_path)`` then rename over ``path``: readers see the old or the new file."""
    tmp = path.with_name(f".{path.name}.{uuid.uuid4().hex}.tmp")
    try:
        write(tmp)
        os.replace(tmp, path)
    finally:
        tmp.unlink(missing_ok=True)


class CampaignStore:
    """The results folder of one campaign (module docstring); open it with :meth:`open`."""

    def __init__(self, out_dir: Path, sweep: Sweep) -> None:
        self.out = out_dir
        self.runs_dir = out_dir / RUNS_DIR
        self.sweep = sweep
        self._rows: dict[str, dict[str, Any]] = {}
        self._recorded: set[str] = set()  # run ids written by this store (this invocation)
        self.base = load_scenario(sweep.base, list(sweep.config.set)).config  # its table's scenario

    @classmethod
    @contextmanager
    def open(cls, out_dir: str | Path, sweep: Sweep, overwrite: bool = False) -> Iterator[CampaignStore]:
        """Lock ``out_dir`` (created) for this campaign, clear what an interrupted write left,
        load the finished runs of ``sweep``; the table is written on leaving. A folder of
        something else is refused unless ``overwrite`` (:func:`check_campaign_folder`)."""
        out = Path(out_dir)
        check_campaign_folder(out, sweep, overwrite)
        out.mkdir(parents=True, exist_ok=True)
        with (out / ".lock").open("w") as lock:
            try:
                fcntl.flock(lock, fcntl.LOCK_EX | fcntl.LOCK_NB)
            except BlockingIOError:
                raise ConfigError(f"{out}: another 'rollerrig sweep' is writing into this folder") from None
            store = cls(out, sweep)
            store._prepare()
            try:
                yield store
            finally:  # a run folder renamed just before an interruption gets its row too
                store._load_rows()
                store.write_table()

    def _prepare(self) -> None:
        self.runs_dir.mkdir(exist_ok=True)
        for stale in self.runs_dir.glob(".tmp-*"):
            shutil.rmtree(stale, ignore_errors=True)
        _replace_file(self.out / "sweep.toml", lambda p: shutil.copyfile(self.sweep.source, p))
        self._load_rows()

    def _load_rows(self) -> None:
        """Rows of the finished runs not loaded yet, from their folders."""
        for run in self.sweep.runs:
            if run.run_id not in self._rows:
                row = self._load_row(run)
                if row is not None:
                    self._rows[run.run_id] = row

    def _load_row(self, run: PlannedRun) -> dict[str, Any] | None:
        folder = self.runs_dir / run.run_id
        if not (folder / RUN_FILE).is_file():
            return None
        info = json.loads((folder / RUN_FILE).read_text())
        metrics_file = folder / METRICS_FILE
        metrics = json.loads(metrics_file.read_text()) if metrics_file.is_file() else {}
        return table_row(run, info, metrics, self.base)

    # ------------------------------------------------------------------ state
    def pending(self, retry_failed: bool = False) -> list[PlannedRun]:
        """The runs of the sweep still to run: not finished, or (``retry_failed``) failed."""
        out = []
        for run in self.sweep.runs:
            row = self._rows.get(run.run_id)
            if row is None or (retry_failed and row["status"] != "complete"):
                out.append(run)
        return out

    def rows(self) -> list[dict[str, Any]]:
        """The table rows of the finished runs, in run order."""
        return [self._rows[r.run_id] for r in self.sweep.runs if r.run_id in self._rows]

    # ------------------------------------------------------------------ writing
    def record(
        self, run: PlannedRun, info: dict[str, Any], files: dict[str, bytes], replace: bool = False
    ) -> dict[str, Any] | None:
        """Write a finished run: its files and ``run.json`` (``info``) as ``runs/<run_id>/``,
        then its table row. Returns the row, or None for a duplicate result: a run already
        recorded now, or before unless ``replace`` is set and it had failed (a retried run)."""
        final = self.runs_dir / run.run_id
        previous = self._rows.get(run.run_id)
        if run.run_id in self._recorded or (
            previous is not None and not (replace and previous["status"] != "complete")
        ):
            return None
        self._recorded.add(run.run_id)
        tmp = self.runs_dir / f".tmp-{run.run_id}-{uuid.uuid4().hex[:8]}"
        tmp.mkdir()
        for name, content in files.items():
            (tmp / Path(name).name).write_bytes(content)
        full_info = {"run_id": run.run_id, "index": run.index, "axes": run.axes}
        full_info.update(overrides=list(run.overrides), **info)
        (tmp / RUN_FILE).write_text(json.dumps(full_info, indent=2) + "\n")
        if final.exists():  # a failed run being replaced: its folder is kept aside
            superseded = self.runs_dir / ".superseded"
            superseded.mkdir(exist_ok=True)
            os.rename(final, superseded / f"{run.run_id}-{uuid.uuid4().hex[:8]}")
        os.rename(tmp, final)
        metrics = json.loads(files[METRICS_FILE]) if METRICS_FILE in files else {}
        row = table_row(run, full_info, metrics, self.base)
        self._rows[run.run_id] = row
        self.write_table()
        return row

    def write_table(self) -> None:
        """``campaign.parquet`` and ``campaign.csv`` from the finished runs (each file replaced
        whole)."""
        rows = self.rows()
        if not rows:
            return
        table = _arrow_table(rows)
        _replace_file(self.out / TABLE_PARQUET, lambda p: pq.write_table(table, p))
        _replace_file(self.out / TABLE_CSV, lambda p: pa_csv.write_csv(table, p))


def check_campaign_folder(out_dir: Path, sweep: Sweep, overwrite: bool = False) -> None:
    """Refuse (:class:`ConfigError`, unless ``overwrite``) to run ``sweep`` into ``out_dir`` when
    the folder holds something other than this campaign: a ``sweep.toml`` of another sweep name,
    or no ``sweep.toml`` but other files (a single run's results, anything else). A missing or
    empty folder, or one of the same sweep (resuming, also after the sweep file was edited: the
    run ids decide what is done), is accepted."""
    if overwrite or not out_dir.is_dir():
        return
    previous = out_dir / "sweep.toml"
    if previous.is_file():
        try:
            name = read_toml(previous).get("name")
        except ConfigError:
            name = None
        if name == sweep.config.name:
            return
        what = f"the campaign of sweep {name!r}" if name else f"an unreadable {previous.name}"
    elif any(p.name != ".lock" for p in out_dir.iterdir()):
        what = "files of something other than a campaign"
    else:
        return
    raise ConfigError(
        f"{out_dir}: holds {what}, not of sweep {sweep.config.name!r}; choose another folder with "
        "--out DIR, or add --overwrite to write this campaign into it"
    )


def run_states(out_dir: str | Path, ids: Iterable[str]) -> dict[str, str]:
    """The status (``"complete"``, ``"failed"``) of those of ``ids`` that have a finished run
    folder in ``out_dir`` (for listings: a failed run has finished but is no result)."""
    runs = Path(out_dir) / RUNS_DIR
    states = {}
    for i in ids:
        info = runs / i / RUN_FILE
        if info.is_file():
            try:
                states[i] = str(json.loads(info.read_text()).get("status", "complete"))
            except json.JSONDecodeError:
                states[i] = "unreadable run.json"
    return states
