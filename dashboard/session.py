"""The simulation behind the dashboard: runs, paces and publishes one HIL simulation.

:class:`SimulationSession` is the UI side. It sends commands (start, pause, step, reset,
pacing, live parameters, a function to run on the simulation) and receives :class:`Snapshot`
objects, immutable records of the state after a chunk (time, body poses, contacts, live
parameters), with the recorded rows the UI has not seen yet, which go into a
:class:`rollerrig.dashboard.history.SignalHistory` (:attr:`SimulationSession.history`; a reset keeps the
run before it as :attr:`SimulationSession.previous_history`). So no chunk copies the whole record
and the memory of a long session stays bounded; the UI reads the history's windows.

:class:`SessionLoop` is the simulation side: it owns the simulation object (built by a factory,
e.g. ``rollerrig.simulation.HilSimulation``), executes the commands between two chunks and emits
the messages. Where it runs is the session's ``isolation``:

* ``"process"`` (the dashboard's): in a child process (``multiprocessing`` "spawn"), messages
  pickled through a pipe. The simulation then has an interpreter lock of its own: the UI thread,
  viser's event loop and the serialisation of every client's messages run on the other core
  and do not slow it (``benchmarks/dashboard_cost.py``). The factory, the contact adapter and the
  functions given to :meth:`SimulationSession.call` are pickled with ``cloudpickle`` (closures
  and lambdas work; what they capture is copied, so the factory is sent again with every
  reset and picks up the parameters changed since); results and snapshots come back pickled.
  As with every "spawn" process, a script that starts a session (or ``rollerrig.dashboard.app.serve``)
  must do so under ``if __name__ == "__main__":`` (the child imports the script's module).
* ``"thread"``: in a thread of this process, the same messages handed over directly (for a
  simulation that cannot be pickled, or to debug it with breakpoints).

Either way the UI never blocks the simulation (it waits for no chunk) and the simulation never
touches a widget (DESIGN.md, viser).

Pacing: ``"realtime"`` holds simulated time to wall-clock time (when the model is fast enough);
``"fast"`` runs chunks back to back. The simulation paces itself (``set_pacing``,
:meth:`rollerrig.simulation.HilSimulation.set_pacing`: every HIL tick held to its deadline,
overruns counted): the loop hands it the mode and puts its ``pacing_report()`` into the
snapshot. The achieved speed is ``speed = simulated seconds / wall seconds`` over the last second
of running (1.0 = real time; the real-time factor RTF = wall / simulated = 1 / speed).

A simulation error (any exception from ``advance``, a factory or a live parameter) stops the run
and is kept in the snapshot's ``error`` until a reset; the loop survives it. A simulation process
that dies (killed, out of memory) is reported in the snapshot's ``error`` too; a reset starts a
new one.
"""

from __future__ import annotations

import contextlib
import gc
import itertools
import multiprocessing
import pickle
import queue
import signal
import threading
import time
from collections import deque
from collections.abc import Callable, Iterator, Mapping
from concurrent.futures import Future
from dataclasses import dataclass, replace
from typing import Any, Literal, Protocol

import cloudpickle
import numpy as np

from rollerrig.cpu_affinity import (
    check_realtime_cpu,
    check_realtime_priority,
    pin_process,
    set_normal_priority,
    set_realtime_priority,
)
from rollerrig.dashboard.history import Channel, SignalHistory
from rollerrig.dashboard.scene import ContactForce, Pose
from rollerrig.pacing import run_to_end

Pacing = Literal["realtime", "fast"]
State = Literal["paused", "running", "finished", "error"]
Isolation = Literal["process", "thread"]
LiveName = Literal["mu", "filter", "torque_demand", "brake"]
LIVE_NAMES = ("mu", "filter", "torque_demand", "brake")


class Simulation(Protocol):
    """What the dashboard needs from a HIL simulation (``rollerrig.simulation.HilSimulation``)."""

    t: float
    dt: float

    def advance(self, t_end: float) -> None: ...

    def record(self) -> dict[str, np.ndarray]: ...

    def record_since(self, tick: int) -> tuple[int, dict[str, np.ndarray]]: ...

    def body_poses(self) -> dict[str, Pose]: ...

    def contacts(self) -> list[Any]: ...

    def set_mu(self, mu: float) -> None: ...

    def set_filter_enabled(self, enabled: bool) -> None: ...

    def set_torque_demand(self, scale: float | None = None, cap: float | None = None) -> None: ...

    def set_brake_demand(self, scale: float) -> None: ...

    def set_pacing(self, pacing: Pacing) -> None: ...

    def pacing_report(self) -> Mapping[str, Any] | None: ...

    def defer(self, work: Iterator[None]) -> None: ...

    def finish_deferred(self) -> None: ...


SimulationFactory = Callable[[], Simulation]
ContactAdapter = Callable[[Simulation], list[ContactForce]]


@dataclass(frozen=True)
class Snapshot:
    """State after the last published chunk; ``version`` counts chunks since the session started;
    ``speed`` is simulated / wall seconds; ``simulation_cpu`` the CPU seconds the simulation's
    thread has used so far."""

    time: float
    state: State
    pacing: Pacing
    speed: float
    error: str | None
    poses: dict[str, Pose]
    contacts: list[ContactForce]
    live: Mapping[str, Any]
    version: int
    pacing_report: Mapping[str, Any] | None = None
    simulation_cpu: float = 0.0


@dataclass(frozen=True)
class LoopSettings:
    """How the :class:`SessionLoop` runs (see :class:`SimulationSession`)."""

    chunk: float
    quantum: Callable[[Simulation], float]
    target_wall: float
    publish_period: float
    duration: float | None
    pacing: Pacing
    signals: frozenset[str]
    """Recorded signals the history needs (``"time"`` and the channels' signals)."""
    realtime_cpu: int | None = None
    """The CPU the simulation process keeps to itself (:mod:`rollerrig.cpu_affinity`), or None."""
    realtime_priority: int | None = None
    """The ``SCHED_FIFO`` priority of the simulation's thread while the pacing is real time
    (:mod:`rollerrig.cpu_affinity`), or None."""


@dataclass(frozen=True)
class _Command:
    name: str
    value: Any = None
    call_id: int | None = None


class SpeedMeter:
    """Simulated seconds per wall second over the last ``span`` wall seconds of running."""

    def __init__(self, span: float = 1.0) -> None:
        self.span = span
        self._points: deque[tuple[float, float]] = deque()

    def clear(self) -> None:
        """Forget the points (a start, a reset, a pacing change)."""
        self._points.clear()

    def add(self, wall: float, simulated: float) -> None:
        """A point: wall clock [s] (``time.perf_counter``) and simulated time [s]."""
        self._points.append((wall, simulated))
        while len(self._points) > 2 and wall - self._points[0][0] > self.span:
            self._points.popleft()

    def speed(self) -> float:
        """Simulated / wall seconds over the span (0 before two points)."""
        if len(self._points) < 2:
            return 0.0
        (w0, t0), (w1, t1) = self._points[0], self._points[-1]
        return (t1 - t0) / (w1 - w0) if w1 > w0 else 0.0


# -------------------------------------------------------------------------- simulation side
class SessionLoop:
    """The simulation side of a session: builds ``factory()``'s simulation now (exceptions
    propagate), then :meth:`run` executes commands and advances chunks until ``"close"``.

    Messages to the UI side, through ``emit``: ``("history", dt)`` a new run (empty history at
    HIL sample time ``dt`` [s]); ``("snapshot", snapshot, first, rows)`` the state after a chunk
    and the recorded rows from absolute tick ``first`` on; ``("result", call_id, ok, value)``
    the outcome of a ``"call"`` command. The chunk adapts within [``quantum``, ``chunk``] so
    that one ``advance`` takes about ``target_wall`` wall seconds; chunk ends are whole multiples
    of ``quantum(simulation)`` [s], asked again after every rebuild."""

    def __init__(
        self, factory: SimulationFactory, contact_adapter: ContactAdapter, settings: LoopSettings,
        emit: Callable[[tuple], None],
    ) -> None:  # fmt: skip
        self.factory = factory
        self.contact_adapter = contact_adapter
        self.settings = settings
        self._emit = emit
        self._pacing: Pacing = settings.pacing
        self._live: dict[str, Any] = {}
        self._state: State = "paused"
        self._error: str | None = None
        self._meter = SpeedMeter()
        self._version = 0
        self._published = -float("inf")
        self._publishing = False  # a snapshot is in the simulation's deferred work
        self._poses: dict[str, Pose] = {}
        self._build()
        self._apply_priority()
        self._publish()

    def run(self, next_command: Callable[[bool], _Command | None]) -> None:
        """Until a ``"close"`` command: ``next_command(block)`` gives the next command (None
        when there is none; ``block``: wait a while for one, the run is not advancing)."""
        while True:
            cmd = next_command(self._state != "running")
            if cmd is not None:
                if cmd.name == "close":
                    return
                self._execute(cmd)
            elif self._state == "running":
                self._advance()

    def _execute(self, cmd: _Command) -> None:
        if cmd.name == "start" and self._state in ("paused", "running"):
            self._state = "running"
            self._meter.clear()
        elif cmd.name == "pause" and self._state == "running":
            self._state = "paused"
        elif cmd.name == "step" and self._state == "paused":
            self._advance()
        elif cmd.name == "reset":
            self.factory = cmd.value
            self._rebuild()
        elif cmd.name == "factory":
            self.factory, duration = cmd.value
            self.settings = replace(self.settings, duration=duration)
            self._live.clear()
            self._rebuild()
        elif cmd.name == "pacing":
            self._pacing = cmd.value
            self._sim.set_pacing(self._pacing)
            self._apply_priority()
            self._meter.clear()
        elif cmd.name == "live":
            name, value = cmd.value
            self._live[name] = value
            try:
                self._apply_live(name, value)
            except Exception as exc:  # noqa: BLE001 - shown in the page
                self._fail(exc)
        elif cmd.name == "call":
            with self._normal_priority():  # e.g. the CSV export: it computes without a wait
                try:
                    self._emit(("result", cmd.call_id, True, cmd.value(self._sim)))
                except Exception as exc:  # noqa: BLE001 - handed to the caller
                    self._emit(("result", cmd.call_id, False, exc))
        self._publish()

    @contextlib.contextmanager
    def _normal_priority(self) -> Iterator[None]:
        """The thread at the normal policy for work without waits (a build, a call), then as
        :meth:`_apply_priority` says."""
        if self.settings.realtime_priority is None:
            yield
            return
        set_normal_priority()
        try:
            yield
        finally:
            self._apply_priority()

    def _apply_priority(self) -> None:
        """The thread at ``settings.realtime_priority`` while the pacing is real time (it then
        sleeps in every wait), at the normal policy otherwise and while a simulation is built or
        a call runs; nothing without a priority."""
        if self.settings.realtime_priority is None:
            return
        if self._pacing == "realtime":
            set_realtime_priority(self.settings.realtime_priority)
        else:
            set_normal_priority()

    def _apply_live(self, name: str, value: Any) -> None:
        if name == "mu":
            self._sim.set_mu(float(value))
        elif name == "filter":
            self._sim.set_filter_enabled(bool(value))
        elif name == "brake":
            self._sim.set_brake_demand(float(value))
        else:
            self._sim.set_torque_demand(scale=float(value))

    def _build(self) -> None:
        """A simulation of ``factory``, with the pacing, a new history and its chunk quantum."""
        self._sim = self.factory()
        self._sim.set_pacing(self._pacing)
        self._publishing = False
        # what exists now lives as long as the run: out of the collector's generations, so that a
        # collection while running (in the slack, _publish_slices) scans the young objects only
        gc.unfreeze()
        gc.collect()
        gc.freeze()
        self._emit(("history", float(self._sim.dt)))
        self._seen = 0  # rows of the record sent so far
        q = float(self.settings.quantum(self._sim))
        if not 0.0 < q <= self.settings.chunk:
            raise ValueError(
                f"SimulationSession: need 0 < quantum <= chunk = {self.settings.chunk} s, got {q!r}"
            )
        self.quantum = self.chunk = q

    def _rebuild(self) -> None:
        self._error = None
        self._state = "paused"
        self._emit(("history", float(self._sim.dt)))  # empty until the new simulation is built
        self._seen = 0
        with self._normal_priority():  # a build computes for seconds without a wait
            try:
                self._build()
                for name, value in self._live.items():
                    self._apply_live(name, value)
            except Exception as exc:  # noqa: BLE001 - shown in the page
                self._fail(exc)
        self._meter.clear()

    def _fail(self, exc: BaseException) -> None:
        self._state = "error"
        self._error = f"{type(exc).__name__}: {exc}"

    def _advance(self) -> None:
        q, duration = self.quantum, self.settings.duration
        t_end = q * (round(self._sim.t / q) + max(1, round(self.chunk / q)))
        if duration is not None:
            t_end = min(t_end, duration)
        start = time.perf_counter()
        try:
            self._sim.advance(t_end)
        except Exception as exc:  # noqa: BLE001 - shown in the page
            self._fail(exc)
        wall = time.perf_counter() - start
        if wall > 0.0 and self._state != "error":
            ratio = min(2.0, max(0.25, self.settings.target_wall / wall))
            self.chunk = min(self.settings.chunk, max(self.quantum, self.chunk * ratio))
        if self._state != "error" and duration is not None and self._sim.t >= duration - 1e-9:
            self._state = "finished"
        self._version += 1
        now = time.perf_counter()
        self._meter.add(now, self._sim.t)
        if self._state != "running":
            self._publish()
        elif now - self._published >= self.settings.publish_period and not self._publishing:
            # paced: in the slack of the coming ticks' waits, not in place of a tick (at once
            # when "fast"); the young garbage collected there too, not at a chunk boundary
            self._publishing = True
            self._published = now
            self._sim.defer(self._publish_slices(collect=True))

    def _publish(self) -> None:
        """The snapshot of now, at once."""
        self._sim.finish_deferred()  # an earlier snapshot still in the slack goes first
        run_to_end(self._publish_slices(collect=False))

    def _publish_slices(self, collect: bool) -> Iterator[None]:
        """The snapshot as slices of work (``rollerrig.pacing.Pacer.defer``): the poses (the
        snapshot's time is theirs); the contacts (those of a later tick when the slack of one
        wait does not hold both slices: a millisecond, not seen in the scene); the rows recorded
        since the last snapshot; the message; with ``collect``, a young-generation garbage
        collection."""
        sim = self._sim
        first, rows, t_state = self._seen, {}, float(sim.t)  # the time of the poses
        try:
            self._poses = sim.body_poses()
            yield
            contacts = self.contact_adapter(sim)
            yield
            first, record = sim.record_since(self._seen)
            rows = {name: v for name, v in record.items() if name in self.settings.signals}
            self._seen = first + len(record["time"])
        except Exception as exc:  # noqa: BLE001 - shown in the page
            self._fail(exc)
            contacts = []
        yield
        snapshot = Snapshot(
            time=t_state,
            state=self._state,
            pacing=self._pacing,
            speed=self._meter.speed(),
            error=self._error,
            poses=self._poses,
            contacts=contacts,
            live=dict(self._live),
            version=self._version,
            pacing_report=sim.pacing_report(),
            simulation_cpu=time.thread_time(),
        )
        self._published = time.perf_counter()
        self._publishing = False
        self._emit(("snapshot", snapshot, first, rows))
        if collect:
            yield
            gc.collect(1)


def _loop_process(conn: Any, payload: bytes) -> None:
    """The child process of an ``isolation="process"`` session: the :class:`SessionLoop` of the
    cloudpickled ``(factory, contact_adapter, settings)``, commands and messages through ``conn``.
    Ctrl-C is the parent's to handle (it sends ``"close"``); a closed pipe ends the process."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)

    def emit(message: tuple) -> None:
        try:
            data = pickle.dumps(message, pickle.HIGHEST_PROTOCOL)
        except Exception as exc:  # a call's result or exception that cannot be pickled
            if message[0] != "result":
                raise
            data = pickle.dumps(("result", message[1], False, RuntimeError(f"cannot send the result: {exc}")))
        conn.send_bytes(data)

    def next_command(block: bool) -> _Command | None:
        if not conn.poll(0.5 if block else 0.0):
            return None
        return cloudpickle.loads(conn.recv_bytes())

    try:
        factory, adapter, settings = cloudpickle.loads(payload)
        if settings.realtime_cpu is not None:
            pin_process(0, {settings.realtime_cpu})
        loop = SessionLoop(factory, adapter, settings, emit)
    except Exception as exc:  # noqa: BLE001 - re-raised by the parent's constructor
        emit(("failed", exc))
        return
    with contextlib.suppress(EOFError, BrokenPipeError, ConnectionResetError):  # the parent is gone
        loop.run(next_command)


# -------------------------------------------------------------------------------- UI side
class SimulationSession:
    """Runs ``factory()``'s simulation in a :class:`SessionLoop` (see the module docstring).

    ``chunk`` [s] is the largest simulated time per ``advance`` call; the chunk adapts within
    [``quantum``, ``chunk``] so that one call takes about ``target_wall`` wall seconds (the
    scene then updates about 1 / target_wall times a second, and a pause acts within about
    that time, whatever the model's speed); chunk ends are whole multiples of
    ``quantum(simulation)`` [s] (the solver's fixed step or the HIL sample time, so that no
    solver step is stretched). ``step`` advances one chunk.
    While running, a snapshot is published after a chunk when ``publish_period`` wall seconds
    have passed since the last one (a fast model runs chunks of 20 ms in a few wall ms; its
    snapshots, and the history rows they carry, come in batches then), after every command and
    when the run stops. ``duration``
    [s] or None: the run stops (state ``"finished"``) there. ``contact_adapter`` turns the
    simulation's ``contacts()`` into :class:`ContactForce` objects. ``live`` holds the live
    parameters last applied (``mu``, ``filter``, ``torque_demand`` = scale of the scenario's
    demand ramp, ``brake`` = scale of its brake demand in [0, 1]); they are re-applied to a fresh
    simulation after a reset. The :attr:`history` keeps ``channels`` for the last
    ``history_seconds`` [s] of the run. ``realtime_cpu`` (``isolation="process"`` only): the
    simulation process runs on that CPU alone and this process on the others
    (:mod:`rollerrig.cpu_affinity`); ``realtime_priority`` (with ``realtime_cpu`` only): its
    thread runs under ``SCHED_FIFO`` at that priority while the pacing is real time. The
    constructor returns once the simulation is built (its exception if the build fails).
    """

    def __init__(
        self,
        factory: SimulationFactory,
        contact_adapter: ContactAdapter,
        chunk: float = 0.02,
        quantum: Callable[[Simulation], float] = lambda sim: 1e-3,
        target_wall: float = 1.0 / 25.0,
        publish_period: float = 1.0 / 50.0,
        duration: float | None = None,
        pacing: Pacing = "realtime",
        channels: tuple[Channel, ...] = (("time", None),),
        history_seconds: float = 60.0,
        isolation: Isolation = "thread",
        start_timeout: float = 300.0,
        realtime_cpu: int | None = None,
        realtime_priority: int | None = None,
    ) -> None:
        if not chunk > 0.0:
            raise ValueError(f"SimulationSession: chunk must be > 0 s, got {chunk!r}")
        if isolation not in ("process", "thread"):
            raise ValueError(f"SimulationSession: isolation must be 'process' or 'thread', got {isolation!r}")
        other_cpus = None
        if realtime_cpu is not None:
            if isolation != "process":
                raise ValueError("SimulationSession: realtime_cpu needs isolation='process'")
            other_cpus = check_realtime_cpu(realtime_cpu)
        if realtime_priority is not None:
            if realtime_cpu is None:  # measured: beside a browser page on shared CPUs it is worse
                raise ValueError("SimulationSession: realtime_priority needs realtime_cpu (a CPU of its own)")
            check_realtime_priority(realtime_priority)
        self.factory = factory
        self.max_chunk = chunk
        self.channels = channels
        self.history_seconds = history_seconds
        self.isolation = isolation
        self.history: SignalHistory | None = None
        self.previous_history: SignalHistory | None = None
        self._snapshot: Snapshot | None = None
        self._lock = threading.Lock()
        self._send_lock = threading.Lock()
        self._calls: dict[int, Future] = {}
        self._live: dict[str, Any] = {}  # the live parameters set since the last scenario change
        self._pacing: Pacing = pacing  # the pacing last set
        self._call_ids = itertools.count()
        self._closed = False
        self._ended: str | None = None  # why the simulation side ended
        self._started = threading.Event()
        self._start_error: BaseException | None = None
        settings = LoopSettings(
            chunk, quantum, target_wall, publish_period, duration, pacing,
            frozenset({"time", *(name for name, _ in channels)}), realtime_cpu, realtime_priority,
        )  # fmt: skip
        if isolation == "thread":
            self._commands: queue.Queue[_Command] = queue.Queue()
            loop = SessionLoop(factory, contact_adapter, settings, self._receive)
            self._worker: threading.Thread | multiprocessing.process.BaseProcess = threading.Thread(
                target=self._run_thread, args=(loop,), name="rollerrig-simulation", daemon=True
            )
            self._worker.start()
            return
        self._contact_adapter, self._settings = contact_adapter, settings
        self._restart_lock = threading.Lock()
        if other_cpus is not None:  # before the start: the child (spawned) pins itself
            pin_process(0, other_cpus)
        self._start_process(factory, settings)
        if not self._started.wait(start_timeout):
            self.close()
            raise TimeoutError(
                f"SimulationSession: the simulation process did not start within {start_timeout} s"
            )
        if self._start_error is not None:
            self.close()
            raise self._start_error

    # ---------------------------------------------------------------- UI side (any thread)
    def snapshot(self) -> Snapshot:
        with self._lock:
            assert self._snapshot is not None
            return self._snapshot

    def start(self) -> None:
        self._send(_Command("start"))

    def pause(self) -> None:
        self._send(_Command("pause"))

    def step(self) -> None:
        """Advance one chunk while paused."""
        self._send(_Command("step"))

    def reset(self) -> None:
        """Rebuild the simulation with ``factory`` (picks up rebuild-time parameters), paused.
        A simulation process that has died is started again (with the live parameters and the
        pacing last set)."""
        if not self._restarted():
            self._send(_Command("reset", self.factory))

    def set_factory(self, factory: SimulationFactory, duration: float | None) -> None:
        """Use another factory (another scenario) and reset now; the live parameters set so far
        are forgotten (the new simulation starts with its scenario's values)."""
        self.factory = factory
        self._live.clear()
        if self.isolation == "process":
            self._settings = replace(self._settings, duration=duration)
        if not self._restarted(keep_live=False):
            self._send(_Command("factory", (factory, duration)))

    def set_pacing(self, pacing: Pacing) -> None:
        if pacing not in ("realtime", "fast"):
            raise ValueError(f"pacing must be 'realtime' or 'fast', got {pacing!r}")
        self._pacing = pacing
        self._send(_Command("pacing", pacing))

    def set_live(self, name: LiveName, value: Any) -> None:
        """Apply a live parameter to the running simulation (between two chunks)."""
        if name not in LIVE_NAMES:
            raise ValueError(f"unknown live parameter {name!r}")
        self._live[name] = value
        self._send(_Command("live", (name, value)))

    def call(self, fn: Callable[[Simulation], Any]) -> Future:
        """Run ``fn(simulation)`` on the simulation side; the future gets its result."""
        future: Future = Future()
        call_id = next(self._call_ids)
        self._calls[call_id] = future
        self._send(_Command("call", fn, call_id))
        return future

    def close(self, timeout: float = 10.0) -> None:
        """Stop the simulation side (after the chunk in progress)."""
        if not self._closed:
            self._closed = True
            self._send(_Command("close"))
        self._worker.join(timeout)
        if self.isolation == "process":
            if self._worker.is_alive():
                self._worker.terminate()
                self._worker.join(timeout)
            self._conn.close()
            self._receiver.join(timeout)

    @property
    def alive(self) -> bool:
        return self._worker.is_alive()

    @property
    def pid(self) -> int | None:
        """Process id of the simulation (None with ``isolation="thread"``: this process)."""
        return self._worker.pid if self.isolation == "process" else None

    @property
    def thread_cpu(self) -> float:
        """CPU seconds of the simulation's thread so far, as of the last snapshot (benchmarks)."""
        return self.snapshot().simulation_cpu

    def _send(self, cmd: _Command) -> None:
        if self.isolation == "thread":
            self._commands.put(cmd)
            return
        if self._ended is not None:
            future = self._calls.pop(cmd.call_id, None) if cmd.call_id is not None else None
            if future is not None:  # (else the receiving thread has failed it)
                future.set_exception(RuntimeError(self._ended))
            return
        data = cloudpickle.dumps(cmd)
        # OSError: the simulation process is gone, _receive_process reports it
        with self._send_lock, contextlib.suppress(OSError):
            self._conn.send_bytes(data)

    def _receive(self, message: tuple) -> None:
        """A message of the :class:`SessionLoop` (its docstring), in the thread that receives it."""
        kind = message[0]
        if kind == "snapshot":
            _, snapshot, first, rows = message
            if rows and self.history is not None:
                self.history.extend(first, rows)
            with self._lock:
                self._snapshot = snapshot
            self._started.set()
        elif kind == "history":
            if self.history is not None and self.history.total > 0:
                self.previous_history = self.history
            self.history = SignalHistory(self.channels, self.history_seconds, message[1])
        elif kind == "result":
            _, call_id, ok, value = message
            future = self._calls.pop(call_id)
            if ok:
                future.set_result(value)
            else:
                future.set_exception(value)
        elif kind == "failed":  # the process ends now: a reset may start the next one already
            self._start_error = exc = message[1]
            self._ended = f"the simulation failed to start: {type(exc).__name__}: {exc}"
            self._started.set()
            with self._lock:  # a restarted process: its error shows in the snapshot
                if self._snapshot is not None:
                    error = f"{type(exc).__name__}: {exc}"
                    self._snapshot = replace(self._snapshot, state="error", error=error)

    # ------------------------------------------------------------------ transports
    def _run_thread(self, loop: SessionLoop) -> None:
        def next_command(block: bool) -> _Command | None:
            try:
                return self._commands.get(block=block, timeout=0.5 if block else None)
            except queue.Empty:
                return None

        loop.run(next_command)

    def _start_process(self, factory: SimulationFactory, settings: LoopSettings) -> None:
        """A simulation process running a :class:`SessionLoop` of ``factory``, and the thread
        receiving its messages."""
        self._ended = None
        self._start_error = None
        self._started.clear()
        context = multiprocessing.get_context("spawn")
        self._conn, child = context.Pipe(duplex=True)
        payload = cloudpickle.dumps((factory, self._contact_adapter, settings))
        self._worker = context.Process(
            target=_loop_process, args=(child, payload), name="rollerrig-simulation", daemon=True
        )
        self._worker.start()
        child.close()
        self._receiver = threading.Thread(
            target=self._receive_process, name="rollerrig-receiver", daemon=True
        )
        self._receiver.start()

    def _restarted(self, keep_live: bool = True) -> bool:
        """Start the simulation process again if it has died (not if closed); True if so. The
        pacing, and with ``keep_live`` the live parameters, last set carry over."""
        if self.isolation != "process":
            return False
        with self._restart_lock:
            if self._ended is None or self._closed:
                return False
            self._receiver.join()
            self._start_process(self.factory, replace(self._settings, pacing=self._pacing))
            for name, value in list(self._live.items()) if keep_live else ():
                self._send(_Command("live", (name, value)))
            return True

    def _receive_process(self) -> None:
        try:
            while True:
                self._receive(pickle.loads(self._conn.recv_bytes()))
        except (EOFError, OSError):
            pass
        self._worker.join(5.0)
        self._ended = "the simulation process ended" + (
            "" if self._closed else f" unexpectedly (exit code {self._worker.exitcode})"
        )
        while self._calls:
            self._calls.popitem()[1].set_exception(RuntimeError(self._ended))
        self._started.set()
        with self._lock:  # (a failed start has put its own error there)
            if self._snapshot is not None and not self._closed and self._start_error is None:
                self._snapshot = replace(self._snapshot, state="error", error=self._ended)
