"""The UI thread: periodic tasks that read the session's state and update the page.

:class:`UiLoop` runs each :class:`Task` every ``period`` wall seconds (at most at the loop's
``rate``), in one thread, and never waits for the simulation: a task reads the latest snapshot
or the signal history and sends what changed. Every view is updated whether or not its tab or
panel is shown in some browser (the server does not know what a page shows, and a page opened
later gets the current state from viser's message buffer), so each view is current when shown.
A task's exception is shown in the page (``on_error``) and the loop goes on.

All tasks due in one iteration run inside one ``atomic()`` block (viser's ``server.atomic``):
their messages leave together, so the server's event loop wakes up and serialises once per
iteration for each client instead of once per changed widget (each wake-up takes the server
process's interpreter lock).
"""

from __future__ import annotations

import threading
import time
from collections.abc import Callable
from contextlib import AbstractContextManager
from dataclasses import dataclass


@dataclass
class Task:
    """``run()`` every ``period`` [s] of wall time."""

    name: str
    period: float
    run: Callable[[], None]
    due: float = 0.0


class UiLoop:
    """Runs ``tasks`` in a daemon thread at up to ``rate`` [Hz] until :meth:`close`, each
    iteration's inside ``atomic()``."""

    def __init__(
        self,
        tasks: list[Task],
        rate: float,
        on_error: Callable[[str], None],
        atomic: Callable[[], AbstractContextManager[None]],
    ) -> None:
        self.tasks = tasks
        self.rate = rate
        self.on_error = on_error
        self.atomic = atomic
        self._closed = threading.Event()
        self._thread = threading.Thread(target=self._run, name="rollerrig-ui", daemon=True)
        self._thread.start()

    def _run(self) -> None:
        period = 1.0 / self.rate
        next_frame = time.perf_counter()
        while not self._closed.is_set():
            now = time.perf_counter()
            with self.atomic():
                for task in self.tasks:
                    if now < task.due:
                        continue
                    task.due = now + task.period
                    try:
                        task.run()
                    except Exception as exc:  # noqa: BLE001 - keep the page alive, show the cause
                        self.on_error(f"dashboard update failed ({task.name}): {type(exc).__name__}: {exc}")
            next_frame += period
            delay = next_frame - time.perf_counter()
            if delay < 0.0:
                next_frame = time.perf_counter()
            self._closed.wait(max(delay, 0.0))

    def close(self, timeout: float = 5.0) -> None:
        self._closed.set()
        self._thread.join(timeout)
