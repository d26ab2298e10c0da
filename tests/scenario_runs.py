"""Shared runner of the tests that simulate a scenario end to end: load it with overrides, run it
without a progress bar and check that it ran to its duration."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from rollerrig.scenario import Scenario, load_scenario
from rollerrig.simulation import HilSimulation


def run_scenario(
    name: str | Path, overrides: list[str] | None = None
) -> tuple[Scenario, HilSimulation, dict[str, np.ndarray]]:
    """``name`` (shipped scenario or file) with ``overrides`` (``key=value``) run to its end: the
    scenario, the simulation (its model, :attr:`~HilSimulation.realtime_factor`) and the record.
    Fails the test with the reason if the run stopped early (``sim.failure``)."""
    scenario = load_scenario(name, overrides)
    sim = HilSimulation(scenario)
    record = sim.run(progress=False)
    assert sim.failure is None, sim.failure
    return scenario, sim, record
