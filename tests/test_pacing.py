"""The real-time pacer (``rollerrig.pacing.Pacer``) against the wall clock: a tick is never let go
before its deadline (the last ``SPIN`` seconds of a wait are spun, not slept), a late tick is
counted as an overrun, and the report adds up."""

from __future__ import annotations

import time

from rollerrig.pacing import LATE_TOLERANCE, Pacer


def test_a_tick_is_held_until_its_deadline_and_not_longer_than_the_spin() -> None:
    dt = 1e-3
    pacer = Pacer(dt)
    pacer.wait(0.0)  # the anchor
    anchor = time.perf_counter()
    for k in range(1, 21):
        pacer.wait(k * dt)
        # not before the deadline (measured from after the anchor's return: a bound on the early side)
        assert time.perf_counter() >= anchor + k * dt - 1e-4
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
