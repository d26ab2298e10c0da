"""How long the machine itself holds a busy thread off its CPU: the floor of any paced run.

    .venv/bin/python benchmarks/machine_stalls.py [--seconds S] [--cpus N ...]

On each CPU (pinned in turn, ``rollerrig.cpu_affinity``) a bare loop reads the wall clock and
the thread's CPU time for ``--seconds`` seconds, with nothing of rollerrig running. A gap of the
wall clock between two reads is time the loop did not run: when the thread's CPU time did not
advance over it, the thread was off its CPU (another task ran there: the kernel's workers, other
processes). Prints per CPU the gaps over 0.5, 1 and 2 ms, the longest, and how much of the
longest was off the CPU; then the tasks that used the most CPU time meanwhile (``/proc``).

A 1 ms HIL tick that meets such a gap is late, and so are the ticks of its catch-up, whatever the
model costs; ``rollerrig.pacing`` counts those as off-CPU overruns.
"""

from __future__ import annotations

import argparse
import os
import time
from pathlib import Path

from quick import add_quick_flag, apply_quick

from rollerrig.cpu_affinity import allowed_cpus, pin_process

THRESHOLDS_MS = (0.5, 1.0, 2.0)


def spin(seconds: float) -> list[tuple[float, float]]:
    """``(wall gap, CPU time over it)`` [s] of every gap over 0.5 ms of a busy loop."""
    gaps = []
    start = last = time.perf_counter()
    last_cpu = time.thread_time()
    while last - start < seconds:
        now, cpu = time.perf_counter(), time.thread_time()
        if now - last > THRESHOLDS_MS[0] * 1e-3:
            gaps.append((now - last, cpu - last_cpu))
        last, last_cpu = now, cpu
    return gaps


def task_times() -> dict[str, tuple[str, int]]:
    """``(name, CPU clock ticks, user + system)`` of every thread on the machine, by thread id (a
    kernel worker's name changes with its work)."""
    times = {}
    for stat in Path("/proc").glob("[0-9]*/task/[0-9]*/stat"):
        try:
            text = stat.read_text()
        except OSError:
            continue  # the task ended meanwhile
        name = text[text.index("(") + 1 : text.rindex(")")]
        fields = text[text.rindex(")") + 2 :].split()
        times[stat.parent.name] = (name, int(fields[11]) + int(fields[12]))
    return times


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seconds", type=float, default=15.0, help="spin time per CPU [s]")
    parser.add_argument("--cpus", type=int, nargs="+", default=None, help="default: every allowed CPU")
    add_quick_flag(parser)
    args = apply_quick(parser.parse_args(), seconds=0.5)
    affinity = allowed_cpus()
    cpus = sorted(affinity) if args.cpus is None else args.cpus
    for cpu in set(cpus) - affinity:
        parser.error(f"--cpus: CPU {cpu} is not one this process may use: {sorted(affinity)}")
    before = task_times()
    try:
        for cpu in cpus:
            pin_process(0, {cpu})
            gaps = spin(args.seconds)
            counts = ", ".join(
                f"{sum(wall > ms * 1e-3 for wall, _ in gaps)} over {ms:g} ms" for ms in THRESHOLDS_MS
            )
            wall, on_cpu = max(gaps, default=(0.0, 0.0))
            print(
                f"CPU {cpu}: {args.seconds:g} s of spinning, gaps: {counts}; longest {1e3 * wall:.2f} ms, "
                f"{1e3 * max(wall - on_cpu, 0.0):.2f} ms of it off the CPU"
            )
    finally:
        pin_process(0, affinity)
    after = task_times()
    tick = os.sysconf("SC_CLK_TCK")
    own = str(os.getpid())
    used = sorted(
        ((ticks - before.get(tid, ("", 0))[1], name) for tid, (name, ticks) in after.items() if tid != own),
        reverse=True,
    )
    busiest = ", ".join(f"{name} {1e3 * ticks / tick:.0f} ms" for ticks, name in used[:5] if ticks > 0)
    print(f"other tasks' CPU time meanwhile: {busiest or 'none measurable'}")


if __name__ == "__main__":
    main()
