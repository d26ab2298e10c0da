"""A CPU of its own for the paced simulation: pinning processes, all their threads, to CPUs.

A paced HIL run needs about half of one core; a software-rendered browser page on the same
two-core machine takes more than one (measured: 0.9-1.2 cores of Chromium with SwiftShader while
the dashboard runs). Left to the scheduler, the simulation shares both cores with it and misses
its deadlines (17-22 % of the ticks late, ``benchmarks/paced.py``). As on a real-time test rig,
where the loop owns an isolated core, ``rollerrig dashboard --realtime-cpu N`` pins the
simulation process to CPU ``N`` and the dashboard's own process to the others; a browser on the
same machine is started on those others too (``taskset -c 0 chromium ...``; the dashboard cannot
move another program). Then 0.75-3 % of the ticks are late (``docs/scenarios.md``).

Linux only (``os.sched_setaffinity``); the errors name the CPU and what is allowed.
"""

from __future__ import annotations

import os
from collections.abc import Iterable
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
