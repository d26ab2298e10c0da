"""Drive a rig model alone (no HIL blocks) and sample it through its ports: the tests' probe.

:func:`run` advances a :class:`rollerrig.rig_model.exudyn_rig.model.RigModel` to ``t_end`` and records, at
the state time of every ``period`` and at the end, what the sensors give (``measure()``, keys
``measured.<field>``) and the ground truth (``truth()``, keys ``truth.<field>``), plus ``time``.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import fields

import numpy as np

from rollerrig.rig_model.sensors import RigMeasurements, RigTruth


def run(
    model, t_end: float, period: float | None = 1e-3, hook: Callable[[float], None] | None = None
) -> dict[str, np.ndarray]:
    """Advance ``model`` to ``t_end`` [s], sampling every ``period`` [s] (None: the end only);
    ``hook(t)`` runs before each solver step too (e.g. to set torques)."""
    rows: list[tuple[RigMeasurements, RigTruth]] = []
    state = {"next": model.time}

    def sample(t: float) -> None:
        if period is not None and t >= state["next"] - 1e-9 * period:
            rows.append((model.measure(), model.truth()))
            while state["next"] <= t + 1e-9 * period:
                state["next"] += period
        if hook is not None:
            hook(t)

    try:
        model.advance(t_end, sample)
    finally:
        if not rows or rows[-1][1].time < model.time:
            rows.append((model.measure(), model.truth()))
        run.last = _arrays(rows)
    return run.last


def _arrays(rows: list[tuple[RigMeasurements, RigTruth]]) -> dict[str, np.ndarray]:
    out: dict[str, np.ndarray] = {"time": np.array([t.time for _, t in rows])}
    for prefix, cls, k in (("measured", RigMeasurements, 0), ("truth", RigTruth, 1)):
        for f in fields(cls):
            if f.name != "time":
                out[f"{prefix}.{f.name}"] = np.array([getattr(r[k], f.name) for r in rows])
    return out
