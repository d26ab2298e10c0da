"""The scenario behind the dashboard: which file, its overrides, the rebuild parameters.

:class:`ScenarioState` holds the loaded scenario (file and ``--set`` overrides, kept for every
reset and scenario change) and the :class:`RebuildParameters` set in the page (imbalance,
backend), builds the session's simulations from them and writes the current parameters back as
a scenario file (Save parameters). No widget here: :mod:`rollerrig.dashboard.controls` shows it.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Literal

from rollerrig.catalog import is_scenario_file
from rollerrig.results import to_toml
from rollerrig.rig_model.base.config import ConfigError, read_toml
from rollerrig.scenario import SCENARIO_DIR, Scenario, apply_overrides, load_scenario, resolve_scenario_path
from rollerrig.simulation import HilSimulation

DEFAULT_SCENARIO_GLOBS = ("scenario2*filter*.toml", "scenario2*.toml")
"""The default scenario: Scenario 2 (imbalance) with the filter, the first file matching."""
BACKEND_LABELS = {"3D Exudyn rig (slow)": "3d", "2D virtual rigs (fast, no 3D motion)": "2d"}
"""Labels of the rig backends in the page."""


@dataclass(frozen=True)
class RebuildParameters:
    """Parameters that need a new simulation: they apply on reset."""

    imbalance_scaled: float
    """Imbalance magnitude [kg m, rig scale]: the largest unbalance of the scenario's wheelsets and
    rollers (the others keep their ratio to it), see :func:`imbalance_overrides`."""
    backend: Literal["3d", "2d"]
    """``"3d"``: the Exudyn MDM rig (slow, moving 3D scene); ``"2d"``: 2D virtual rigs (fast)."""


def scenario_files(directory: Path = SCENARIO_DIR) -> list[Path]:
    """The scenario files offered by the picker (:func:`rollerrig.catalog.is_scenario_file`: a
    results folder also holds its vehicle.toml and rig.toml)."""
    return [path for path in sorted(directory.glob("*.toml")) if is_scenario_file(path)]


def default_scenario(directory: Path = SCENARIO_DIR) -> Path:
    """Scenario 2 with the filter (see :data:`DEFAULT_SCENARIO_GLOBS`)."""
    for pattern in DEFAULT_SCENARIO_GLOBS:
        found = sorted(directory.glob(pattern))
        if found:
            return found[0]
    raise ConfigError(f"{directory}: no Scenario 2 file ({' or '.join(DEFAULT_SCENARIO_GLOBS)}); name one")


def _unbalances(scenario: Scenario) -> list[float]:
    d = scenario.config.disturbances
    return [
        u
        for imb in (*d.wheelset_imbalance, *d.roller_imbalance)
        for u in (imb.unbalance_left, imb.unbalance_right)
    ]


def imbalance_of(scenario: Scenario) -> float:
    """Imbalance magnitude of ``scenario`` [kg m] (see :class:`RebuildParameters`)."""
    return max(_unbalances(scenario))


def imbalance_overrides(scenario: Scenario, magnitude: float) -> list[str]:
    """``--set`` overrides giving ``scenario`` the imbalance ``magnitude`` [kg m]: the rig
    imbalances are scaled by ``magnitude / largest`` (the pattern of wheels, rollers and phases
    is kept) or, when the scenario has none, every wheel and running band gets ``magnitude`` in
    phase. The 2D backend derives its stand-in from the same tables."""
    if not math.isfinite(magnitude) or magnitude < 0.0:
        raise ConfigError(f"imbalance magnitude must be a finite number >= 0 kg m, got {magnitude!r}")
    c = scenario.config
    largest = max(_unbalances(scenario))
    out = []
    for key in ("wheelset_imbalance", "roller_imbalance"):
        tables = []
        for imb in getattr(c.disturbances, key):
            if largest > 0.0:
                ul, ur = imb.unbalance_left * magnitude / largest, imb.unbalance_right * magnitude / largest
                pl, pr = imb.phase_left, imb.phase_right
            else:
                ul, ur, pl, pr = magnitude, magnitude, 0.0, 0.0
            tables.append(
                f"{{unbalance_left = {ul!r}, phase_left = {pl!r}, "
                f"unbalance_right = {ur!r}, phase_right = {pr!r}}}"
            )
        out.append(f"disturbances.{key}=[{', '.join(tables)}]")
    return out


def chunk_quantum(sim: HilSimulation) -> float:
    """Chunk quantum [s]: the solver step of the 3D backend (the variable-step solver's maximum
    step), the HIL sample time of the 2D backend."""
    return sim.model.config.solver.step if sim.model is not None else sim.dt


class ScenarioState:
    """The scenario file, its overrides and the rebuild parameters (module docstring).

    ``record_seconds`` [s]: each simulation keeps the last that many seconds of its record
    (``HilSimulation(record_rows=...)``; the CSV export holds them), so a long session stays
    bounded in memory.
    """

    def __init__(
        self, scenario_path: str | Path | None, overrides: Sequence[str], record_seconds: float
    ) -> None:
        self.overrides = list(overrides)
        self.path = default_scenario() if scenario_path is None else resolve_scenario_path(scenario_path)
        self.folder = self.path.parent  # the picker's folder: shipped, a working folder or results
        self.scenario = load_scenario(self.path, self.overrides)
        self.rebuild = RebuildParameters(imbalance_of(self.scenario), self.scenario.config.backend)
        self.record_seconds = record_seconds

    def make_simulation(self) -> HilSimulation:
        """A new simulation of the current scenario with the current rebuild parameters (the
        session's factory: called in the simulation's process at start and on every reset)."""
        scenario = load_scenario(self.path, self.overrides + self.rebuild_overrides())
        rows = int(math.ceil(self.record_seconds / scenario.config.hil.dt)) + 1
        return HilSimulation(scenario, record_rows=rows)

    def rebuild_overrides(self) -> list[str]:
        """``--set`` strings of the current :class:`RebuildParameters`."""
        r = self.rebuild
        return imbalance_overrides(self.scenario, r.imbalance_scaled) + [f'backend="{r.backend}"']

    def load(self, path: Path) -> Scenario:
        """Switch to the scenario file ``path`` (its own rebuild parameters); ConfigError if it is
        invalid or needs another vehicle or rig than the 3D scene shows."""
        scenario = load_scenario(path, self.overrides)
        if (scenario.vehicle, scenario.rig) != (self.scenario.vehicle, self.scenario.rig):
            raise ConfigError(
                f"{path.name} uses another vehicle or rig than the 3D scene: start the dashboard with it."
            )
        self.path, self.scenario = path, scenario
        self.rebuild = RebuildParameters(imbalance_of(scenario), scenario.config.backend)
        return scenario

    def scenario_toml(self, live: Mapping[str, Any]) -> bytes:
        """The loaded scenario with the ``live`` parameters (of the session's snapshot) and the
        rebuild parameters as TOML (a live brake scale multiplies the brake step's level or the
        levels of its profile)."""
        c = self.scenario.config
        data = apply_overrides(read_toml(self.path), self.overrides + self.rebuild_overrides())
        hil = data.setdefault("hil", {})
        mu = float(live.get("mu", c.hil.adhesion.mu_static))
        adhesion = c.hil.adhesion.with_mu_static(mu)
        hil.setdefault("adhesion", {}).update(mu_static=mu, mu_dynamic=adhesion.mu_dynamic)
        hil.setdefault("filter", {})["enabled"] = bool(live.get("filter", c.hil.filter.enabled))
        k = float(live.get("torque_demand", 1.0))
        ramp = c.hil.torque_demand
        hil.setdefault("torque_demand", {}).update(slope=ramp.slope * k, limit=max(ramp.limit * k, 1.0))
        if "brake" in live and c.hil.brake.enabled:  # the brake control scales the step or profile
            b, brake = float(live["brake"]), c.hil.brake
            section = hil.setdefault("brake", {})
            if brake.profile is None:
                section["level"] = brake.level * b
            else:
                section["profile"] = [[t, level * b] for t, level in brake.profile]
        header = f"# saved by the rollerrig dashboard from {self.path.name}\n"
        return (header + to_toml(data)).encode()
