"""The real-time pacer (``rollerrig.pacing.Pacer``) against the wall clock: a tick is never let go
before its deadline (the last ``SPIN`` seconds of a wait are spun, not slept), a late tick is
counted as an overrun (the model's own or, when the thread's time off the CPU explains it,
off-CPU), the report adds up, and deferred work runs in the slack only (or, when
there is none, after ``DEFER_MAX_AGE``)."""

from __future__ import annotations

import math
import time
from collections.abc import Iterator

import numpy as np

from rollerrig.pacing import DEFER_MAX_AGE, LATE_TOLERANCE, Pacer


def test_a_tick_is_held_until_its_deadline_and_not_longer_than_the_spin() -> None:
    dt = 1e-3
    pacer = Pacer(dt)
    pacer.wait(0.0)  # the anchor
    wall_0 = pacer._anchor[0]  # noqa: SLF001 - the deadlines' origin (the first wait's clock reading)
    for k in range(1, 21):
        pacer.wait(k * dt)
        # never before the deadline (measured from the test's own reading after the first wait
        # returned, a preemption there made the bound wrong: the CI of 123e5d7 failed on it)
        assert time.perf_counter() >= wall_0 + k * dt
    report = pacer.report()
    assert report["ticks"] == 21
    assert 0.0 < report["idle_share"] <= 1.0


def test_a_late_tick_is_an_overrun() -> None:
    dt = 1e-3
    pacer = Pacer(dt)
    pacer.wait(0.0)
    time.sleep(5 * dt)
    lateness = pacer.wait(dt)  # due 1 ms after the anchor, arrives about 5 ms after it
    assert lateness > LATE_TOLERANCE * dt
    assert pacer.overruns == 1 and pacer.report()["overrun_share"] == 0.5
    assert pacer.overruns_off_cpu == 1  # asleep: off the CPU, not computing


def _compute(cpu_seconds: float) -> None:
    """Work of ``cpu_seconds`` of this thread's CPU time (however long the machine holds it off)."""
    end = time.thread_time() + cpu_seconds
    while time.thread_time() < end:
        pass


def test_a_model_slower_than_its_period_is_late_on_its_own_account() -> None:
    """Ticks that compute 1.5 ms each on a 1 ms period: every late one is the model's (its CPU
    time alone makes it late), none is put down to the thread being off the CPU."""
    dt = 1e-3
    pacer = Pacer(dt)
    for k in range(8):
        pacer.wait(k * dt)
        _compute(1.5e-3)
    report = pacer.report()
    assert report["overruns"] == 7  # all but the anchor
    assert report["overruns_off_cpu"] == 0 and report["own_overruns"] == 7
    assert report["own_overrun_share"] == 7 / 8


def _stall_then_compute(ticks: int, cpu_seconds: float) -> Pacer:
    """A pacer whose first tick loses 4 ms off the CPU (a sleep stands for the kernel taking the
    CPU), then ``ticks`` ticks of ``cpu_seconds`` of work each."""
    dt = 1e-3
    pacer = Pacer(dt)
    pacer.wait(0.0)
    time.sleep(4e-3)
    for k in range(1, ticks + 1):
        pacer.wait(k * dt)
        _compute(cpu_seconds)
    return pacer


def test_a_thread_off_the_cpu_makes_off_cpu_overruns_through_its_catch_up() -> None:
    """After the stall, ticks of 0.2 ms of work: the late tick and the catch-up after it are
    off-CPU overruns, and the model's own share is zero; the same stall followed by 1.5 ms
    ticks is the model's from the second late tick on."""
    report = _stall_then_compute(11, 2e-4).report()
    assert report["overruns"] >= 3  # the deadlines of 1, 2, 3 ms passed in the stall
    assert report["overruns_off_cpu"] == report["overruns"] and report["own_overruns"] == 0

    slow = _stall_then_compute(7, 1.5e-3)
    # the first late tick is the stall's; from then on the model falls further behind on its own
    assert slow.overruns == 7 and slow.overruns_off_cpu == 1


def _slices(count: int, seconds: float, log: list[float]) -> Iterator[None]:
    """Deferred work of ``count`` slices of ``seconds`` each (busy), each logging its start."""
    for _ in range(count):
        log.append(time.perf_counter())
        end = time.perf_counter() + seconds
        while time.perf_counter() < end:
            pass
        yield


def test_deferred_work_runs_in_the_slack_and_makes_no_tick_late() -> None:
    """Ten slices of 0.2 ms given to a pacer whose ticks leave ~0.9 ms of slack each: all run,
    none forced, each started with at least its own length left before the tick's deadline."""
    dt = 1e-3
    pacer = Pacer(dt)
    pacer.wait(0.0)
    starts: list[float] = []
    pacer.defer(_slices(10, 2e-4, starts))
    for k in range(1, 31):
        pacer.wait(k * dt)
    report = pacer.report()
    assert len(starts) == 10 and pacer.pending == 0
    assert report["forced_slices"] == 0
    assert report["deferred_slices"] == 11  # ten slices and the one that ends the iterator
    wall_0 = pacer._anchor[0]  # noqa: SLF001 - the deadlines of the ticks
    for start in starts[1:]:  # the first, before any was measured, had SLICE_BUDGET
        deadline = wall_0 + math.ceil((start - wall_0) / dt) * dt
        assert deadline - start >= 2e-4  # started with at least one slice's time left


def test_deferred_work_without_slack_waits_then_runs_one_slice_per_tick() -> None:
    """Ticks that arrive at their deadline (no slack): the work waits ``DEFER_MAX_AGE``, then
    one slice runs per wait, counted as forced; finish_deferred runs the rest at once."""
    dt = 1e-3
    pacer = Pacer(dt)
    starts: list[float] = []
    anchor = time.perf_counter()
    pacer.wait(0.0)
    pacer.defer(_slices(50, 1e-5, starts))
    given = time.perf_counter()
    k = 0
    while time.perf_counter() - given < DEFER_MAX_AGE + 0.02:  # about 20 waits past the age
        k += 1
        while time.perf_counter() < anchor + k * dt + 1e-4:  # arrive just after the deadline
            pass
        pacer.wait(k * dt)
    assert starts and min(starts) - given >= DEFER_MAX_AGE
    ran = len(starts)
    assert 0 < ran <= 25 < 50  # one per wait once forced, not all of them
    assert pacer.report()["forced_slices"] == ran
    pacer.finish_deferred()
    assert len(starts) == 50 and pacer.pending == 0


def test_a_simulation_without_pacing_runs_deferred_work_at_once() -> None:
    from rollerrig.scenario import load_scenario
    from rollerrig.simulation import HilSimulation

    sim = HilSimulation(load_scenario("scenario2_imbalance_filter_smoke", ['backend="2d"']))
    starts: list[float] = []
    sim.defer(_slices(3, 0.0, starts))
    assert len(starts) == 3
    sim.set_pacing("realtime")
    sim.defer(_slices(3, 0.0, starts))
    assert len(starts) == 3 and sim.pacer.pending == 1
    sim.set_pacing("fast")  # the work left runs before the pacer goes
    assert len(starts) == 6


def test_one_slow_slice_does_not_hold_back_the_rest() -> None:
    """The budget is a quantile of the recent slices, not their maximum: after one slice of 2 ms
    (more than a tick's slack) the next waits for ``DEFER_MAX_AGE`` and runs forced, and from
    then on the quick slices fit the slack again. A maximum would force every one of the 21
    quick slices; the quantile forces one, and on a loaded machine (this test shares it with the
    rest of the suite) now and then one more, when the process was held off the CPU for longer
    than ``DEFER_MAX_AGE`` (a timing test: the count is the operating system's, the bound is
    the policy's)."""
    dt = 1e-3
    pacer = Pacer(dt)
    pacer.wait(0.0)

    def work() -> Iterator[None]:
        end = time.perf_counter() + 2e-3
        while time.perf_counter() < end:
            pass
        yield
        for _ in range(20):
            yield

    pacer.defer(work())
    k = 0
    while pacer.pending and k < 1000:
        k += 1
        pacer.wait(k * dt)
    assert pacer.pending == 0
    assert 1 <= pacer.report()["forced_slices"] <= 5
    assert pacer.slice_budget < 1e-3


def test_a_paced_run_prepares_its_noise_in_the_slack_and_records_the_same() -> None:
    """Paced, the rigs' next noise blocks are made in the waits' slack (``HilSimulation``'s
    deferred work; a block made at once in a tick cost 0.3-0.5 ms there): the pacer ran slices
    and the record is that of the same run as fast as possible, to the last bit."""
    from rollerrig.scenario import load_scenario
    from rollerrig.simulation import HilSimulation

    overrides = ['backend="2d"']  # 1.3 s: past the first noise block (1024 ticks)
    fast = HilSimulation(load_scenario("scenario2_imbalance_filter_smoke", overrides))
    fast.advance(1.3)
    paced = HilSimulation(
        load_scenario("scenario2_imbalance_filter_smoke", [*overrides, 'pacing="realtime"'])
    )
    paced.advance(1.3)
    assert paced.pacing_report()["deferred_slices"] >= 4  # a block per wheelset at least
    a, b = fast.record(), paced.record()
    assert a.keys() == b.keys()
    assert all(np.array_equal(a[k], b[k], equal_nan=True) for k in a)
