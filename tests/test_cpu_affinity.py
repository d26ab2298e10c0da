"""Pinning for a CPU of its own (``rollerrig.cpu_affinity``): every thread of a process is
pinned, the errors name the CPU, and a dashboard session with ``realtime_cpu`` runs its
simulation process on that CPU alone and its own process on the others."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

from rollerrig.cpu_affinity import allowed_cpus, check_realtime_cpu, pin_process
from rollerrig.dashboard.session import SimulationSession
from tests.test_dashboard import smoke_2d

TWO_CPUS = pytest.mark.skipif(len(os.sched_getaffinity(0)) < 2, reason="needs two CPUs")


def thread_affinities(pid: int) -> list[set[int]]:
    return [os.sched_getaffinity(int(t.name)) for t in Path(f"/proc/{pid}/task").iterdir()]


@TWO_CPUS
def test_every_thread_of_the_process_is_pinned() -> None:
    """In a child process with a second thread started before the pinning: both threads end on
    the one CPU (``os.sched_setaffinity(0, ...)`` alone would pin only the calling thread)."""
    cpu = max(os.sched_getaffinity(0))
    code = f"""
import os, threading
from pathlib import Path
from rollerrig.cpu_affinity import pin_process
stop = threading.Event()
threading.Thread(target=stop.wait, daemon=True).start()
pinned = pin_process(0, {{{cpu}}})
cpus = {{c for t in Path('/proc/self/task').iterdir() for c in os.sched_getaffinity(int(t.name))}}
print(pinned, sorted(cpus))
"""
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.split(maxsplit=1) == ["2", f"[{cpu}]\n"]


def test_a_cpu_not_allowed_is_named() -> None:
    allowed = allowed_cpus()
    with pytest.raises(ValueError, match=r"realtime CPU 4096 is not one this process may use: \["):
        check_realtime_cpu(4096)
    if len(allowed) >= 2:
        cpu = min(allowed)
        assert check_realtime_cpu(cpu) == allowed - {cpu}


def test_the_only_cpu_cannot_be_kept_by_the_simulation() -> None:
    cpu = min(os.sched_getaffinity(0))
    code = f"""
from rollerrig.cpu_affinity import check_realtime_cpu, pin_process
pin_process(0, {{{cpu}}})
try:
    check_realtime_cpu({cpu})
except ValueError as exc:
    print(exc)
"""
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert f"realtime CPU {cpu} is the only CPU allowed" in out.stdout


def test_realtime_cpu_needs_a_simulation_process() -> None:
    with pytest.raises(ValueError, match="realtime_cpu needs isolation='process'"):
        SimulationSession(smoke_2d, lambda sim: [], isolation="thread", realtime_cpu=0)


@TWO_CPUS
def test_a_session_keeps_its_cpu_to_the_simulation_process() -> None:
    before = os.sched_getaffinity(0)
    cpu = max(before)
    session = None
    try:
        session = SimulationSession(smoke_2d, lambda sim: [], isolation="process", realtime_cpu=cpu)
        assert all(a == {cpu} for a in thread_affinities(session.pid))
        assert all(cpu not in a for a in thread_affinities(os.getpid()))
        assert session.call(lambda sim: sorted(os.sched_getaffinity(0))).result(30.0) == [cpu]
    finally:
        if session is not None:
            session.close()
        pin_process(0, before)
    assert os.sched_getaffinity(0) == before


def test_the_dashboard_refuses_a_cpu_it_may_not_use(capsys: pytest.CaptureFixture[str]) -> None:
    """``rollerrig dashboard --realtime-cpu N`` checks N before it starts anything."""
    from rollerrig.dashboard.app import main

    with pytest.raises(SystemExit) as exit_info:
        main(["--realtime-cpu", "4096", "--port", "0"])
    assert exit_info.value.code == 2
    assert "--realtime-cpu: realtime CPU 4096 is not one this process may use" in capsys.readouterr().err
