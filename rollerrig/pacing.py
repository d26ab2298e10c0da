"""Soft real-time pacing of the HIL clock: sleep when ahead of the wall clock, count overruns.

With ``pacing = "realtime"`` (scenario key, or ``HilSimulation(..., pacing="realtime")``) the
simulation holds every tick ``k`` back until its deadline on the wall clock,

    deadline_k = wall_0 + (t_k - t_0)

(``(wall_0, t_0)`` the anchor: the first tick, or the first tick after a pause), so the model
runs in step with real time as a rig would, and a dashboard or an external clock sees the
model's time advance at 1 s per s. A tick that starts later than its deadline by more than
``LATE_TOLERANCE`` of a period (the sleep's own jitter is about 0.1 ms on Linux) is an
**overrun**: the model did not keep up for that period. It is not skipped or re-anchored: the
model runs on without sleeping until it has caught up, so the lateness of the ticks after a
slow period shows how long the catch-up took. :meth:`Pacer.report` gives the count, the share
and the worst lateness.

**Late because the model was slow, or because it was off the CPU.** Each wait also reads the
thread's CPU time (``time.thread_time``), so the pacer knows how much the thread computed between
two ticks. It replays the ticks as if the thread had had its CPU all the time: a tick would have
started at its deadline or when the one before it, started at its own replayed time, had done
its computing, whichever is later. A late tick that in this replay is within ``LATE_TOLERANCE``
was made late by the time the thread spent off the CPU although it had work (another task had
its CPU: the kernel's threads, another process on a shared CPU; or it was blocked): it is an
**off-CPU overrun** (``overruns_off_cpu``); the others are the model's own
(``own_overrun_share``). The split cannot tell a thread that was preempted from one that blocked
of its own accord (in a tick the simulation waits on nothing; the dashboard's snapshot, sent to
its pipe in the slack, took at most 0.09 ms), and a pause of the whole virtual machine may count
as the guest's CPU time, hence as the model's.
On this 2-core virtual machine a bare spin loop, with nothing else running, loses its CPU for
1.5-4.6 ms a few times in 15 s (to the kernel's workers, ``benchmarks/machine_stalls.py``), and
each such stall makes the next few ticks late while the model catches up.

A pause of the caller (no tick for more than ``PAUSE_GAP`` seconds of wall time, e.g. the
dashboard's pause button between two ``advance`` calls) is not an overrun: the anchor moves to
the next tick (:meth:`Pacer.resume_after_pause`).

**Work in the slack** (:meth:`Pacer.defer`). Work that is not part of the HIL loop (the
dashboard's snapshot of the state, a young-generation garbage collection) must not run between
two ticks in place of a tick: done at a chunk boundary, 1-3 ms of it made the ticks of the next
few milliseconds late (with the simulation on a CPU of its own, :mod:`rollerrig.cpu_affinity`:
4.5-7.4 % of the ticks of a paced dashboard run with a Chromium page, 1.2-2.4 % in the slack).
Given to the pacer as an iterator of slices, it runs one slice at a time inside the waits, only
while the time left before the deadline exceeds what a slice took (:attr:`Pacer.slice_budget`:
the ``SLICE_QUANTILE`` of the last ``SLICE_MEMORY`` slices; ``SLICE_BUDGET`` before the first).
So it costs no deadline as long as the model leaves slack; once a work has waited
``DEFER_MAX_AGE`` seconds, a slice that finds no slack runs anyway, one per wait (a model slower
than real time still publishes; the ticks it delays are counted as overruns).
"""

from __future__ import annotations

import time
from collections import deque
from collections.abc import Iterator
from typing import Any

LATE_TOLERANCE = 0.25
"""Lateness [fraction of the HIL period] below which a tick counts as on time."""
PAUSE_GAP = 0.25
"""Wall seconds without a tick, at an ``advance`` call, taken as a pause of the caller."""
SPIN = 3e-4
"""The last part of a wait [s] that is spun on the clock instead of slept: a sleep wakes up about
0.1 ms late on this virtual machine, and on cold caches."""
SLICE_BUDGET = 3e-4
"""Wall time [s] a slice of deferred work is assumed to take until one has been measured."""
DEFER_MAX_AGE = 0.1
"""Wall seconds deferred work waits for slack; then its next slice runs in any case."""
SLICE_MEMORY = 32
"""Slices whose wall times make the budget (a slow one, e.g. preempted, is forgotten after)."""
SLICE_QUANTILE = 0.75
"""The budget is this quantile of those wall times (not their maximum: one slice that was
preempted would hold every later one back to ``DEFER_MAX_AGE``)."""


def run_to_end(work: Iterator[None]) -> None:
    """Run every remaining slice of ``work`` now (no slack waited for)."""
    for _ in work:
        pass


class Pacer:
    """The deadline clock of one simulation at HIL period ``dt`` [s] (module docstring)."""

    def __init__(self, dt: float) -> None:
        if not dt > 0.0:
            raise ValueError(f"Pacer: dt must be positive, got {dt!r}")
        self.dt = dt
        self.ticks = 0
        self.overruns = 0
        self.worst_lateness = 0.0
        self.slept = 0.0
        self.paused = 0.0
        self._anchor: tuple[float, float] | None = None  # (wall, simulated) of the anchor tick
        self._last_wall: float | None = None
        self._started: float | None = None
        self._deferred: deque[tuple[Iterator[None], float]] = deque()  # (work, wall when given)
        self._slice_walls: deque[float] = deque(maxlen=SLICE_MEMORY)
        self.slices = 0
        self.forced_slices = 0
        self.overruns_off_cpu = 0
        # (wall, thread CPU time) at the start of the last tick as replayed with the CPU kept
        self._replayed_start: tuple[float, float] | None = None

    @property
    def slice_budget(self) -> float:
        """Slack [s] a slice of deferred work needs to run before a deadline."""
        if not self._slice_walls:
            return SLICE_BUDGET
        walls = sorted(self._slice_walls)
        return walls[int(SLICE_QUANTILE * (len(walls) - 1))]

    @property
    def pending(self) -> int:
        """Deferred works not finished yet."""
        return len(self._deferred)

    def defer(self, work: Iterator[None]) -> None:
        """Run ``work`` (an iterator: each ``next`` one slice) in the slack of the coming waits
        (module docstring), after the works deferred before it."""
        self._deferred.append((work, time.perf_counter()))

    def finish_deferred(self) -> None:
        """Run every deferred work to its end now (the run stops: nothing waits for slack)."""
        while self._deferred:
            run_to_end(self._deferred.popleft()[0])

    def _run_slices(self, deadline: float) -> float:
        """Slices of the deferred work while they fit before ``deadline``, else one, forced, when
        the oldest work has waited ``DEFER_MAX_AGE``; returns the clock after them."""
        now = time.perf_counter()
        budget = self.slice_budget
        while self._deferred:
            work, given = self._deferred[0]
            fits = deadline - now >= budget
            forced = not fits and now - given > DEFER_MAX_AGE
            if not (fits or forced):
                break
            if next(work, StopIteration) is StopIteration:
                self._deferred.popleft()
            end = time.perf_counter()
            self._slice_walls.append(end - now)
            self.slices += 1
            self.forced_slices += forced
            now = end
            if forced:
                break
        return now

    def resume_after_pause(self) -> None:
        """Call before the caller hands control back to the model: after a gap of more than
        ``PAUSE_GAP`` seconds since the last tick the anchor moves to the next tick."""
        if self._last_wall is None:
            return
        gap = time.perf_counter() - self._last_wall
        if gap > PAUSE_GAP:
            self._anchor = None
            self._replayed_start = None
            self.paused += gap

    def wait(self, t_sample: float) -> float:
        """Hold the tick of ``t_sample`` [s] until its deadline; returns its lateness [s] (<= 0:
        on time, after sleeping ``-lateness``)."""
        now = time.perf_counter()
        if self._anchor is None:
            self._anchor = (now, t_sample)
            if self._started is None:
                self._started = now
        wall_0, t_0 = self._anchor
        deadline = wall_0 + t_sample - t_0
        if self._deferred:
            now = self._run_slices(deadline)
        lateness = now - deadline
        if lateness < 0.0:
            if -lateness > SPIN:
                time.sleep(-lateness - SPIN)
            while time.perf_counter() < deadline:
                pass
            self.slept -= lateness
        tolerance = LATE_TOLERANCE * self.dt
        late = lateness > tolerance
        if late:
            self.overruns += 1
            cpu = time.thread_time()
            if self._replayed_start is None:
                self._replayed_start = (now, cpu)
            replayed_wall, replayed_cpu = self._replayed_start
            replayed_arrival = replayed_wall + cpu - replayed_cpu  # had the thread kept its CPU
            if replayed_arrival - deadline <= tolerance:
                self.overruns_off_cpu += 1
            self._replayed_start = (max(deadline, replayed_arrival), cpu)
        self.worst_lateness = max(self.worst_lateness, lateness)
        self.ticks += 1
        self._last_wall = time.perf_counter()
        if not late:  # on time: the replay starts again from this tick's start
            self._replayed_start = (max(deadline, now), time.thread_time())
        return lateness

    def report(self) -> dict[str, Any]:
        """``{"pacing": "realtime", "ticks", "overruns", "overrun_share", "overruns_off_cpu",
        "own_overruns", "own_overrun_share", "worst_lateness_ms", "idle_share", "deferred_slices",
        "forced_slices"}``: the overruns that the thread's time off the CPU explains, and the
        share of the others (module docstring); the idle share is the fraction of the paced wall
        time spent sleeping (the head-room: 0.5 means the model needed half of real time;
        deferred work is not counted as idle); the slices of deferred work run, and those run
        without slack."""
        paced = 0.0
        own = self.overruns - self.overruns_off_cpu
        if self._started is not None and self._last_wall is not None:
            paced = self._last_wall - self._started - self.paused
        return {
            "pacing": "realtime",
            "ticks": self.ticks,
            "overruns": self.overruns,
            "overrun_share": self.overruns / self.ticks if self.ticks else 0.0,
            "overruns_off_cpu": self.overruns_off_cpu,
            "own_overruns": own,
            "own_overrun_share": own / self.ticks if self.ticks else 0.0,
            "worst_lateness_ms": 1e3 * self.worst_lateness,
            "idle_share": self.slept / paced if paced > 0.0 else 0.0,
            "deferred_slices": self.slices,
            "forced_slices": self.forced_slices,
        }
