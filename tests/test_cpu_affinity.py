"""A CPU of its own and a real-time priority (``rollerrig.cpu_affinity``): every thread of a
process is pinned, the errors name the CPU or priority, and a dashboard session with
``realtime_cpu`` runs its simulation process on that CPU alone and its own process on the
others; with ``realtime_priority`` its simulation thread runs under SCHED_FIFO while paced in
real time, and threads it starts do not."""

from __future__ import annotations

import os
import resource
import shutil
import subprocess
import sys
import threading
from collections.abc import Callable
from pathlib import Path

import pytest

from rollerrig.cpu_affinity import (
    allowed_cpus,
    check_realtime_cpu,
    check_realtime_priority,
    pin_process,
    realtime,
    set_normal_priority,
    set_realtime_priority,
)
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


# ------------------------------------------------------------------ the real-time priority
def may_use_fifo(priority: int = 10) -> bool:
    """Whether this user may run a thread under SCHED_FIFO at ``priority`` (tried in a thread)."""
    try:
        check_realtime_priority(priority)
    except PermissionError:
        return False
    return True


FIFO_ALLOWED = pytest.mark.skipif(not may_use_fifo(), reason="this user may not use SCHED_FIFO")


def in_a_thread(fn: Callable[[], object]) -> object:
    """``fn()`` in a thread of its own (so that this test's thread keeps its policy)."""
    out: list[object] = []
    thread = threading.Thread(target=lambda: out.append(fn()))
    thread.start()
    thread.join()
    return out[0]


def policy(tid: int = 0) -> int:
    return os.sched_getscheduler(tid) & ~os.SCHED_RESET_ON_FORK


def test_a_priority_outside_the_range_is_named() -> None:
    for priority in (0, 100, -3):
        with pytest.raises(ValueError, match=r"realtime priority -?\d+ is outside SCHED_FIFO's range 1-99"):
            check_realtime_priority(priority)


def test_without_the_right_the_priority_is_refused_naming_what_grants_it() -> None:
    """A user without the right (here: an rtprio limit of 0 and, for root, no CAP_SYS_NICE) gets
    one message that says what would grant it."""
    code = """
from rollerrig.cpu_affinity import check_realtime_priority
try:
    check_realtime_priority(10)
except PermissionError as exc:
    print(exc)
"""
    command = [sys.executable, "-c", code]
    if os.geteuid() == 0:  # root may use SCHED_FIFO whatever its limit says: drop the capability
        if shutil.which("setpriv") is None:
            pytest.skip("root, and no setpriv (util-linux) to drop CAP_SYS_NICE")
        command = ["setpriv", "--inh-caps=-sys_nice", "--bounding-set=-sys_nice", *command]

    def no_rtprio_limit() -> None:
        resource.setrlimit(resource.RLIMIT_RTPRIO, (0, 0))

    out = subprocess.run(command, capture_output=True, text=True, check=False, preexec_fn=no_rtprio_limit)
    if out.returncode != 0 and command[0] == "setpriv":
        pytest.skip(f"setpriv could not drop CAP_SYS_NICE here: {out.stderr.strip()[:200]}")
    assert out.returncode == 0, out.stderr
    assert "realtime priority 10: this user may not use SCHED_FIFO (it needs root, CAP_SYS_NICE" in out.stdout


@pytest.mark.skipif(os.geteuid() != 0, reason="needs root to set the policy, then give up the right")
def test_a_user_without_the_right_can_still_return_to_the_normal_policy() -> None:
    """A thread at the real-time policy whose process then gives up root (as one granted the
    policy by an rtprio limit has no CAP_SYS_NICE): the normal policy is still allowed (the kernel
    refuses to clear SCHED_RESET_ON_FORK without the capability, so it is kept)."""
    code = """
import os
from rollerrig.cpu_affinity import set_normal_priority, set_realtime_priority
set_realtime_priority(10)
os.setresuid(65534, 65534, 65534)
set_normal_priority()
print(os.sched_getscheduler(0) & ~os.SCHED_RESET_ON_FORK == os.SCHED_OTHER)
"""
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=False)
    assert out.stdout.strip() == "True", out.stderr


def test_no_placement_asks_nothing_of_linux(monkeypatch: pytest.MonkeyPatch) -> None:
    """``rollerrig run`` without --realtime-cpu or --realtime-priority works where there is no
    CPU affinity (not Linux): ``realtime(None, None, ...)`` touches nothing."""
    monkeypatch.delattr(os, "sched_getaffinity")
    monkeypatch.delattr(os, "sched_setaffinity")
    with realtime(None, None, paced=False):
        pass


def test_a_priority_must_be_a_whole_number() -> None:
    for priority in (True, 10.5, "10"):
        with pytest.raises(ValueError, match="a whole number in SCHED_FIFO's range 1-99"):
            check_realtime_priority(priority)  # type: ignore[arg-type]


@FIFO_ALLOWED
def test_the_priority_is_the_threads_alone_and_not_of_the_threads_it_starts() -> None:
    def body() -> tuple[int, int, int]:
        set_realtime_priority(10)
        started = in_a_thread(policy)
        mine = policy()
        set_normal_priority()
        return mine, started, policy()

    assert in_a_thread(body) == (os.SCHED_FIFO, os.SCHED_OTHER, os.SCHED_OTHER)
    assert policy() == os.SCHED_OTHER


@FIFO_ALLOWED
def test_the_realtime_block_sets_and_restores_the_policy_and_refuses_an_unpaced_run() -> None:
    def body() -> tuple[int, int]:
        with realtime(None, 10, paced=True):
            inside = policy()
        return inside, policy()

    assert in_a_thread(body) == (os.SCHED_FIFO, os.SCHED_OTHER)
    with (
        pytest.raises(ValueError, match="only for a run paced in real time"),
        realtime(None, 10, paced=False),
    ):
        pass


def test_realtime_priority_needs_a_cpu_of_its_own() -> None:
    with pytest.raises(ValueError, match="realtime_priority needs realtime_cpu"):
        SimulationSession(smoke_2d, lambda sim: [], isolation="process", realtime_priority=10)


@TWO_CPUS
@FIFO_ALLOWED
def test_a_session_runs_its_simulation_thread_at_the_priority_while_paced_in_real_time() -> None:
    """The simulation process's thread (its main thread: ``pid``) is at the priority while the
    pacing is real time, at the normal policy while fast, and during a call (work without a
    wait); a reset builds at the normal policy and returns to the priority."""
    before = os.sched_getaffinity(0)
    session = None

    def simulation_policy() -> int:
        session.call(lambda sim: None).result(30.0)  # the commands before it have run
        return policy(session.pid)

    try:
        session = SimulationSession(
            smoke_2d, lambda sim: [], isolation="process", realtime_cpu=max(before), realtime_priority=10
        )
        assert simulation_policy() == os.SCHED_FIFO  # the default pacing
        assert session.call(lambda sim: policy()).result(30.0) == os.SCHED_OTHER
        session.set_pacing("fast")
        assert simulation_policy() == os.SCHED_OTHER
        session.set_pacing("realtime")
        assert simulation_policy() == os.SCHED_FIFO
        session.reset()
        assert simulation_policy() == os.SCHED_FIFO
    finally:
        if session is not None:
            session.close()
        pin_process(0, before)


def test_the_commands_refuse_a_priority_they_cannot_apply(capsys: pytest.CaptureFixture[str]) -> None:
    """``rollerrig dashboard --realtime-priority`` needs ``--realtime-cpu``; ``rollerrig run
    --realtime-priority`` needs a paced run; both refuse before building anything."""
    from rollerrig.cli import main as cli_main
    from rollerrig.dashboard.app import main

    with pytest.raises(SystemExit) as exit_info:
        main(["--realtime-priority", "10", "--port", "0"])
    assert exit_info.value.code == 2
    assert "--realtime-priority needs --realtime-cpu" in capsys.readouterr().err
    assert (
        cli_main(
            [
                "run",
                "scenario2_imbalance_filter_smoke",
                "--realtime-priority",
                "10",
                "--out",
                "/nonexistent/x",
            ]
        )
        == 2
    )
    assert "only for a run paced in real time" in capsys.readouterr().err
