"""Test campaigns on Dask (``dask.distributed``): every run of a sweep as one task, resumable.

:func:`run_campaign` takes a :class:`rollerrig.sweep.Sweep` and a results folder
(:mod:`rollerrig.campaign_store`). The runs not finished in that folder are submitted as Dask
tasks, one per run, to a ``LocalCluster`` of single-threaded worker processes (one per core by
default) or, with ``scheduler="tcp://HOST:PORT"``, to an existing cluster: the same code on a
laptop and on a cluster. Each task (:func:`execute_run`) is the ordinary scenario runner,
``HilSimulation(scenario).run()`` and ``rollerrig.results.write_results``, on the run's resolved
scenario, into a temporary folder on the worker; the task returns the files and the client
writes them as the run's folder as soon as the task ends (no shared file system needed), with
the run's row of the campaign table.

Failures and interruptions:

* a run that fails (solver divergence, a model that cannot be built) is a finished run with
  status ``failed`` and its error; the campaign goes on;
* a worker that dies is the scheduler's business: the tasks it was running are given to
  another worker (Dask's ``distributed.scheduler.allowed-failures``, 3 by default, bounds the
  deaths per task; beyond it the run is recorded failed with ``KilledWorker``), and an exception
  escaping a task is retried ``RETRIES`` times (``client.submit(..., retries=...)``); a run
  whose result arrives twice is recorded once (the store keys it by run id);
* Ctrl-C cancels what has not finished and closes the cluster; the folders and the table hold
  every finished run, and running the same campaign again runs only the rest.
"""

from __future__ import annotations

import json
import logging
import os
import signal
import socket
import tempfile
import threading
import time
import uuid
from collections.abc import Iterator
from contextlib import contextmanager, nullcontext
from dataclasses import dataclass, field
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

from distributed import Client, Future, LocalCluster, as_completed, get_worker
from distributed.client import FutureCancelledError
from tqdm import tqdm

from rollerrig.campaign_store import METRICS_FILE, CampaignStore
from rollerrig.results import run_and_write, write_config
from rollerrig.rig_model.base.config import ConfigError
from rollerrig.scenario import Scenario
from rollerrig.simulation import HilSimulation
from rollerrig.sweep import PlannedRun, Sweep

#: Re-runs of a task that raised (the runner itself turns simulation failures into results).
RETRIES = 2
#: Seconds to wait for an existing scheduler to answer.
CONNECT_TIMEOUT = 20.0

__all__ = [
    "CONNECT_TIMEOUT",
    "RETRIES",
    "CampaignResult",
    "RunTask",
    "execute_run",
    "run_campaign",
    "usable_cores",
]


@dataclass(frozen=True)
class RunTask:
    """What a worker gets for one run: its id and its resolved scenario (validated by the client,
    so a worker needs no copy of the sweep or scenario files)."""

    run_id: str
    scenario: Scenario


def _worker_address() -> str:
    try:
        return get_worker().address
    except ValueError:  # called outside a Dask worker (a direct call)
        return "local"


def execute_run(task: RunTask) -> tuple[dict[str, Any], dict[str, bytes]]:
    """Run one scenario in the worker: :func:`rollerrig.results.run_and_write` of
    ``HilSimulation(scenario)`` into a temporary folder.

    Returns ``(info, files)``: ``info`` has ``status`` (``"complete"`` or ``"failed"``), ``error``
    (None or the message), ``wall_time_s`` (build, run and files), ``worker``, ``host``, ``pid``
    and ``finished_at`` (UTC, ISO 8601); ``files`` the run's files by name. A run whose model
    cannot be built still returns its config and a metrics.json with the failure.
    """
    start_time, start = datetime.now(UTC), time.perf_counter()
    with tempfile.TemporaryDirectory(prefix=f"rollerrig-{task.run_id}-") as tmp:
        out = Path(tmp)
        try:
            sim = HilSimulation(task.scenario)
        except Exception as exc:  # noqa: BLE001 - a run that cannot start is a failed run
            error: str | None = f"could not build the model: {type(exc).__name__}: {exc}"
            write_config(out, task.scenario)
            (out / METRICS_FILE).write_text(json.dumps({"status": f"failed: {error}"}, indent=2) + "\n")
        else:
            run_and_write(out, sim, start_time, start)
            error = sim.failure
        files = {p.name: p.read_bytes() for p in sorted(out.iterdir()) if p.is_file()}
    info = {
        "status": "complete" if error is None else "failed",
        "error": error,
        "wall_time_s": time.perf_counter() - start,
        "worker": _worker_address(),
        "host": socket.gethostname(),
        "pid": os.getpid(),
        "finished_at": datetime.now(UTC).isoformat(timespec="seconds"),
    }
    return info, files


@dataclass
class CampaignResult:
    """What one invocation did: ``total`` runs in the sweep, ``skipped`` already finished,
    ``ran`` finished now (``failed`` of them failed), ``interrupted``; ``session`` tags the rows
    written now; ``rows`` are the table rows of every finished run."""

    out_dir: Path
    session: str
    total: int
    skipped: int = 0
    ran: int = 0
    failed: int = 0
    interrupted: bool = False
    rows: list[dict[str, Any]] = field(default_factory=list)

    @property
    def all_complete(self) -> bool:
        """Every run of the sweep finished with status ``complete``."""
        return len(self.rows) == self.total and all(r["status"] == "complete" for r in self.rows)


def usable_cores() -> int:
    """Cores this process may run on (the CPU affinity, which containers and batch systems
    restrict; ``os.cpu_count()`` counts the whole machine): the local cluster's default size."""
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # not on Linux
        return os.cpu_count() or 1


@contextmanager
def _dask_client(scheduler: str | None, workers: int | None) -> Iterator[Client]:
    """A client of the scheduler at ``scheduler``, or of a new ``LocalCluster`` with ``workers``
    single-threaded worker processes (default: one per core), closed on leaving."""
    if scheduler is not None:
        try:
            client = Client(scheduler, timeout=CONNECT_TIMEOUT)
        except (OSError, TimeoutError) as exc:
            raise ConfigError(f"--scheduler {scheduler}: cannot connect: {exc}") from None
        with client:
            yield client
        return
    n = workers or usable_cores()
    with _sigint_ignored():  # the worker processes inherit it: Ctrl-C is the client's alone
        cluster = LocalCluster(
            n_workers=n,
            threads_per_worker=1,
            processes=True,
            dashboard_address=":0",  # any free port (the dashboard itself needs bokeh)
            silence_logs=logging.ERROR,
        )
    with cluster, Client(cluster) as client:
        yield client


@contextmanager
def _sigint_ignored() -> Iterator[None]:
    """SIGINT ignored (main thread only) while the block starts processes: a terminal's Ctrl-C
    then reaches the client, which stops the campaign and the cluster in order, and not the
    worker processes (an ignored signal stays ignored in a child, and Python keeps it so)."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    previous = signal.signal(signal.SIGINT, signal.SIG_IGN)
    try:
        yield
    finally:
        signal.signal(signal.SIGINT, previous)


def _outcome(future: Future) -> tuple[dict[str, Any], dict[str, bytes]] | None:
    """The result of a run's task; a task that failed for good (e.g. ``KilledWorker``) becomes a
    failed run; None for a cancelled task (not finished)."""
    try:
        return future.result()
    except FutureCancelledError:
        return None
    except Exception as exc:  # noqa: BLE001 - recorded as the run's failure
        error = f"task failed: {type(exc).__name__}: {exc}"
        info = {"status": "failed", "error": error, "wall_time_s": None, "worker": None, "host": None}
        info["finished_at"] = datetime.now(UTC).isoformat(timespec="seconds")
        return info, {}


def run_campaign(
    sweep: Sweep,
    out_dir: str | Path,
    *,
    client: Client | None = None,
    scheduler: str | None = None,
    workers: int | None = None,
    retry_failed: bool = False,
    progress: bool = True,
    overwrite: bool = False,
) -> CampaignResult:
    """Run the unfinished runs of ``sweep`` on Dask into ``out_dir`` (module docstring).

    ``client``: an existing Dask client (kept open); otherwise ``scheduler`` (an address) or a
    ``LocalCluster`` of ``workers`` processes. ``retry_failed`` runs failed runs again;
    ``progress`` shows a tqdm bar (done / failed / total, ETA); ``overwrite`` writes into a folder
    of something else (:func:`rollerrig.campaign_store.check_campaign_folder`). Ctrl-C ends the
    campaign cleanly (``interrupted``); bad input (a scheduler that does not answer, a folder
    in use) raises :class:`ConfigError` before any run starts.
    """
    result = CampaignResult(Path(out_dir), uuid.uuid4().hex[:12], len(sweep.runs))
    # an existing scheduler is reached before anything is written; a local cluster is started
    # only when there is something to run
    remote = (
        _dask_client(scheduler, None) if client is None and scheduler is not None else nullcontext(client)
    )
    with remote as given, CampaignStore.open(out_dir, sweep, overwrite) as store:
        todo = store.pending(retry_failed)
        result.skipped = result.total - len(todo)
        if todo:
            try:
                with nullcontext(given) if given is not None else _dask_client(None, workers) as dask_client:
                    _run_tasks(dask_client, store, todo, result, retry_failed, progress)
            except KeyboardInterrupt:  # while the cluster starts or closes
                result.interrupted = True
        result.rows = store.rows()
    return result


def _run_tasks(
    client: Client,
    store: CampaignStore,
    todo: list[PlannedRun],
    result: CampaignResult,
    retry_failed: bool,
    progress: bool,
) -> None:
    """Submit ``todo``, record each run as it ends; Ctrl-C cancels the rest."""
    futures: dict[Future, PlannedRun] = {
        client.submit(
            execute_run,
            RunTask(run.run_id, run.scenario),
            key=f"rollerrig-run-{run.run_id}",
            retries=RETRIES,
            pure=False,
        ): run
        for run in todo
    }
    bar = tqdm(total=len(todo), unit="run", desc=store.sweep.config.name, disable=not progress)
    bar.set_postfix_str(f"done 0 failed 0 of {len(todo)} (skipped {result.skipped})")
    try:
        for future in as_completed(futures):
            run = futures[future]
            outcome = _outcome(future)
            future.release()
            if outcome is None:
                continue
            info, files = outcome
            info["session"] = result.session
            row = store.record(run, info, files, replace=retry_failed)
            if row is None:
                continue
            result.ran += 1
            result.failed += row["status"] != "complete"
            bar.update()
            bar.set_postfix_str(
                f"done {result.ran - result.failed} failed {result.failed} of {len(todo)} "
                f"(skipped {result.skipped})"
            )
    except KeyboardInterrupt:
        result.interrupted = True
        client.cancel([f for f in futures if not f.done()])
    finally:
        bar.close()
