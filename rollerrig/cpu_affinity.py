"""A CPU of its own and a real-time priority for the paced simulation.

A paced HIL run needs about half of one core; a software-rendered browser page on the same
two-core machine takes more than one (measured: 0.9-1.2 cores of Chromium with SwiftShader while
the dashboard runs). Left to the scheduler, the simulation shares both cores with it and misses
its deadlines (17-22 % of the ticks late, ``benchmarks/paced.py``). As on a real-time test rig,
where the loop owns an isolated core, ``rollerrig dashboard --realtime-cpu N`` pins the
simulation process to CPU ``N`` and the dashboard's own process to the others; a browser on the
same machine is started on those others too (``taskset -c 0 chromium ...``; the dashboard cannot
move another program).

Pinned, the simulation still loses its CPU now and then to what the kernel runs there (its
workers, DAMON, the machine's agents: ``benchmarks/machine_stalls.py``), for milliseconds at a
time, and with the page those stalls made 2.0-3.8 % of the ticks late, nearly all of them off
the CPU (``rollerrig.pacing``). ``--realtime-priority P`` also runs the simulation's thread
under the kernel's real-time policy ``SCHED_FIFO`` at priority ``P`` (1-99): a normal task no
longer preempts it, and runs in its waits instead (0.05-0.45 % late in 17 of 18 runs,
``docs/scenarios.md``). The thread sleeps in every wait of a paced run but its last
``rollerrig.pacing.SPIN`` seconds, which it spins, so it leaves its CPU to the rest for the
sleeping part (a model slower than real time never sleeps: the kernel then holds the thread to
95 % of each second, ``/proc/sys/kernel/sched_rt_runtime_us``, and the ticks it misses are
counted as usual); without pacing it would keep its CPU, so the priority is refused there
(:func:`realtime`, ``rollerrig run --realtime-cpu N --realtime-priority P`` for a headless paced
run; the dashboard also asks for ``--realtime-cpu``, because beside a browser page on shared
CPUs a real-time thread made it worse).
The policy needs the right to it (root, ``CAP_SYS_NICE`` or an ``rtprio`` limit); threads and
processes started later run at the normal policy (``SCHED_RESET_ON_FORK``).

Linux only (``os.sched_setaffinity``, ``os.sched_setscheduler``); the errors name the CPU or
priority and what is allowed.
"""

from __future__ import annotations

import numbers
import os
import threading
from collections.abc import Iterable, Iterator
from contextlib import contextmanager
from pathlib import Path


def allowed_cpus() -> set[int]:
    """The CPUs this process may run on."""
    if not hasattr(os, "sched_getaffinity"):
        raise OSError("CPU pinning needs Linux (os.sched_setaffinity)")
    return set(os.sched_getaffinity(0))


def check_realtime_cpu(cpu: int) -> set[int]:
    """The CPUs left for everything else when the simulation keeps ``cpu`` to itself; raises
    ``ValueError`` naming the CPUs allowed when ``cpu`` is not one of them or is the only one."""
    allowed = allowed_cpus()
    if cpu not in allowed:
        raise ValueError(f"realtime CPU {cpu} is not one this process may use: {sorted(allowed)}")
    rest = allowed - {cpu}
    if not rest:
        raise ValueError(f"realtime CPU {cpu} is the only CPU allowed: nothing left for the rest")
    return rest


def pin_process(pid: int, cpus: Iterable[int]) -> int:
    """Pin every thread of process ``pid`` (0: this one) to ``cpus``; returns the threads
    pinned (a thread that ended meanwhile is skipped). Threads started later inherit the
    affinity of the thread that starts them."""
    cpus = set(cpus)
    tasks = Path(f"/proc/{pid if pid else os.getpid()}/task")
    pinned = 0
    for task in tasks.iterdir():
        try:
            os.sched_setaffinity(int(task.name), cpus)
        except ProcessLookupError:
            continue
        pinned += 1
    return pinned


def _fifo_range() -> tuple[int, int]:
    if not hasattr(os, "sched_setscheduler"):
        raise OSError("a real-time priority needs Linux (os.sched_setscheduler)")
    return os.sched_get_priority_min(os.SCHED_FIFO), os.sched_get_priority_max(os.SCHED_FIFO)


def set_realtime_priority(priority: int) -> None:
    """Run the calling thread under ``SCHED_FIFO`` at ``priority`` (module docstring); raises
    ``ValueError`` for a priority outside the policy's range and ``PermissionError`` naming what
    grants the right when this user may not use it."""
    low, high = _fifo_range()
    if isinstance(priority, bool) or not isinstance(priority, numbers.Integral):
        raise ValueError(f"realtime priority {priority!r}: a whole number in SCHED_FIFO's range {low}-{high}")
    if not low <= priority <= high:
        raise ValueError(f"realtime priority {priority!r} is outside SCHED_FIFO's range {low}-{high}")
    try:
        os.sched_setscheduler(0, os.SCHED_FIFO | os.SCHED_RESET_ON_FORK, os.sched_param(int(priority)))
    except PermissionError as exc:
        raise PermissionError(
            f"realtime priority {priority}: this user may not use SCHED_FIFO (it needs root, "
            "CAP_SYS_NICE or an rtprio limit: ulimit -r, /etc/security/limits.conf)"
        ) from exc


def set_normal_priority() -> None:
    """Run the calling thread under the normal policy again (``SCHED_OTHER``, keeping
    ``SCHED_RESET_ON_FORK``: a user without ``CAP_SYS_NICE`` may not clear that flag)."""
    os.sched_setscheduler(0, os.SCHED_OTHER | os.SCHED_RESET_ON_FORK, os.sched_param(0))


def check_realtime_priority(priority: int) -> None:
    """Raise what :func:`set_realtime_priority` would, without changing this thread (it tries in
    a thread of its own that then ends)."""
    errors: list[BaseException] = []

    def attempt() -> None:
        try:
            set_realtime_priority(priority)
        except (ValueError, OSError) as exc:
            errors.append(exc)

    probe = threading.Thread(target=attempt, name="rollerrig-priority-check")
    probe.start()
    probe.join()
    if errors:
        raise errors[0]


def check_realtime(cpu: int | None, priority: int | None, paced: bool) -> None:
    """Raise what :func:`realtime` would refuse (``ValueError``, ``OSError``), changing nothing."""
    if priority is not None and not paced:
        raise ValueError(
            f"realtime priority {priority}: only for a run paced in real time "
            "(pacing = 'realtime'), whose thread sleeps in its waits"
        )
    if cpu is not None:
        check_realtime_cpu(cpu)
    if priority is not None:
        check_realtime_priority(priority)


@contextmanager
def realtime(cpu: int | None, priority: int | None, paced: bool) -> Iterator[None]:
    """This process pinned to ``cpu`` and this thread at the real-time ``priority`` (each when
    not None) for the ``with`` block, as before afterwards. A priority needs a ``paced`` run (a
    thread that never waits would keep its CPU from every normal task; :func:`check_realtime`)."""
    check_realtime(cpu, priority, paced)
    affinity = allowed_cpus() if cpu is not None else None  # (nothing of Linux's asked otherwise)
    if affinity is not None:
        pin_process(0, {cpu})
    try:
        if priority is not None:
            set_realtime_priority(priority)
        try:
            yield
        finally:
            if priority is not None:
                set_normal_priority()
    finally:
        if affinity is not None:
            pin_process(0, affinity)
