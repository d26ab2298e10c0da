"""Sweep files (``data/sweeps/*.toml``): a base scenario and the axes of a test campaign.

A sweep names a base scenario and the axes along which its runs differ; each axis sets dotted
scenario keys exactly as ``rollerrig run --set`` does (:func:`rollerrig.scenario.load_scenario`)::

    name = "adhesion_speed"
    scenario = "scenario2_imbalance_filter"   # a file (relative to the sweep file) or a name
    set = ["duration=4", "metrics.window=[2.0, 4.0]"]    # --set overrides of every run

    [grid]                                   # full factorial: every combination of the values
    "hil.adhesion.mu_static" = [0.02, 0.06, 0.10]
    "hil.filter.enabled" = [false, true]

    [sample]                                 # Latin hypercube (scipy.stats.qmc.LatinHypercube)
    count = 8                                #   count points, stratified in every range
    seed = 1
    [sample.ranges]
    "hil.initial_omega" = [80.0, 190.0]      #   [low, high], uniform per stratum

    [scale.imbalance]                        # a factor on values of the base scenario
    keys = ["disturbances.wheelset_imbalance.unbalance_left", ...]   # lists: every element
    values = [0.0, 1.0, 2.0]                 #   grid values, or range = [0.0, 4.0] (sampled)

    [derived]                                # keys that follow an axis: key = factor x value
    "hil.adhesion.mu_dynamic" = { axis = "hil.adhesion.mu_static", factor = 0.8 }

    [montecarlo]                             # parameter uncertainty, [disturbances.uncertainty]
    count = 20                               #   runs with seeds drawn from seed
    seed = 2026
    mass_std = 0.05                          #   relative std (None: the base scenario's)
    stiffness_std = 0.1
    damping_std = 0.1
    noise_seed = false                       #   also draw disturbances.noise.seed per run

    [morris]                                 # SALib sensitivity design (rollerrig.sensitivity):
    trajectories = 8                         #   Morris r (k + 1) runs, or [sobol] base_samples = N
    seed = 1                                 #   (N (k + 2) runs); alone, with set and output only
    [morris.ranges]                          #   a factor [low, high] on the base value per key
    "disturbances.uncertainty.factors.bogie.mass" = [0.9, 1.1]

    [output]                                 # per-run files besides metrics.json and config
    timeseries = false
    plots = false

The runs are the product grid x sample points x Monte Carlo draws (a missing section counts
once), in that order: index ``i`` of the campaign; a sensitivity sweep's runs are the rows of
its SALib design (:func:`rollerrig.sensitivity.design`), in order, each parameter an axis whose
column is the factor. Every run is resolved and validated here,
before anything runs, so an unknown key, an empty axis, a value out of range or a bad
combination is one :class:`ConfigError` naming the sweep file and the axis.

A run's id (:func:`run_id`) is a hash of its resolved scenario, vehicle and rig (everything but
``[output]``): the same configuration has the same id on any machine and in any campaign, which
is what lets an interrupted campaign resume (:mod:`rollerrig.campaign`).
"""

from __future__ import annotations

import difflib
import hashlib
import itertools
import json
import math
import re
from dataclasses import dataclass
from pathlib import Path
from typing import Annotated, Any, Literal

import numpy as np
from pydantic import Field, model_validator
from scipy.stats import qmc

from rollerrig.provenance import decisive_config
from rollerrig.results import toml_value
from rollerrig.rig_model.base.config import DATA_DIR, ConfigError, StrictModel, validate_dict
from rollerrig.rig_model.base.vehicle import N_WHEELSETS
from rollerrig.scenario import (
    Scenario,
    load_scenario,
    parse_override,
    read_file_of_kind,
    resolve_scenario_path,
)
from rollerrig.sensitivity import MorrisConfig, SobolConfig, design

SWEEP_DIR = DATA_DIR / "sweeps"
#: Guard against a typo that would expand into an endless campaign.
MAX_RUNS = 100_000
UNCERTAINTY_SEED = "disturbances.uncertainty.seed"
NOISE_SEED = "disturbances.noise.seed"

__all__ = [
    "MAX_RUNS",
    "SWEEP_DIR",
    "Axis",
    "DerivedKeyConfig",
    "MonteCarloConfig",
    "PlannedRun",
    "SampleConfig",
    "ScaleAxisConfig",
    "Sweep",
    "SweepConfig",
    "SweepOutputConfig",
    "load_sweep",
    "resolve_sweep_path",
    "run_id",
]

_DOTTED_KEY = re.compile(r"[A-Za-z_][A-Za-z0-9_]*(\.[A-Za-z_][A-Za-z0-9_]*)*")
_AXIS_NAME = re.compile(r"[a-z][a-z0-9_]*")
AxisValues = Annotated[list[Any], Field(min_length=1)]
Range = tuple[float, float]
Std = Annotated[float, Field(ge=0.0, le=0.3)] | None


def _check_range(name: str, bounds: Range) -> None:
    low, high = bounds
    if not (math.isfinite(low) and math.isfinite(high) and low < high):
        raise ValueError(f"{name}: range must be [low, high] with finite low < high, got {list(bounds)}")


class SampleConfig(StrictModel):
    """Latin hypercube sampling: ``count`` points over the ``ranges`` (dotted key ->
    ``[low, high]``) and the scale axes given a ``range``; ``seed`` makes it reproducible."""

    count: Annotated[int, Field(ge=1, le=MAX_RUNS)]
    seed: int = 0
    ranges: dict[str, Range] = {}

    @model_validator(mode="after")
    def _ranges(self) -> SampleConfig:
        for key, bounds in self.ranges.items():
            _check_range(f"'{key}'", bounds)
        return self


class ScaleAxisConfig(StrictModel):
    """A named factor axis: multiplies the base scenario's numeric values at ``keys`` (a list on
    the way, e.g. an array of tables, means every element) by each of ``values`` (grid) or by a
    factor sampled in ``range`` (with ``[sample]``)."""

    keys: Annotated[list[str], Field(min_length=1)]
    values: AxisValues | None = None
    range: Range | None = None

    @model_validator(mode="after")
    def _one_kind(self) -> ScaleAxisConfig:
        if (self.values is None) == (self.range is None):
            raise ValueError("give exactly one of 'values' (grid) or 'range' (sampled)")
        if self.values is not None:
            for v in self.values:
                if isinstance(v, bool) or not isinstance(v, int | float) or not math.isfinite(v):
                    raise ValueError(f"values must be finite numbers, got {v!r}")
        if self.range is not None:
            _check_range("range", self.range)
        return self


class MonteCarloConfig(StrictModel):
    """Monte Carlo over the parameter uncertainty (``[disturbances.uncertainty]``,
    :class:`rollerrig.rig_model.config.UncertaintyConfig`): ``count`` runs whose uncertainty seeds (and,
    with ``noise_seed``, measurement-noise seeds) are drawn without repetition from ``seed``;
    the relative stds, when given, replace the base scenario's for every run. The uncertainty
    acts on the 3D rig's bodies and suspensions; the 2D virtual rigs have neither."""

    count: Annotated[int, Field(ge=1, le=MAX_RUNS)]
    seed: int = 0
    mass_std: Std = None
    stiffness_std: Std = None
    damping_std: Std = None
    noise_seed: bool = False


class DerivedKeyConfig(StrictModel):
    """A scenario key that follows an axis: ``key = factor x`` the axis value in every run (e.g.
    ``mu_dynamic`` at 0.8 ``mu_static``, the default ratio)."""

    axis: str
    factor: float

    @model_validator(mode="after")
    def _finite(self) -> DerivedKeyConfig:
        if not math.isfinite(self.factor):
            raise ValueError(f"factor must be finite, got {self.factor}")
        return self


class SweepOutputConfig(StrictModel):
    """Per-run files besides ``metrics.json`` and the resolved config: the ``timeseries``.csv
    and the PNG ``plots`` of :mod:`rollerrig.plots` (both off: a campaign keeps its metrics)."""

    timeseries: bool = False
    plots: bool = False


class SweepConfig(StrictModel):
    """One sweep file, validated (see the module docstring)."""

    name: Annotated[str, Field(min_length=1, pattern=r"^[A-Za-z0-9_.-]+$")]
    description: str = ""
    scenario: str
    set: list[str] = []
    grid: dict[str, AxisValues] = {}
    sample: SampleConfig | None = None
    scale: dict[str, ScaleAxisConfig] = {}
    montecarlo: MonteCarloConfig | None = None
    derived: dict[str, DerivedKeyConfig] = {}
    morris: MorrisConfig | None = None
    sobol: SobolConfig | None = None
    output: SweepOutputConfig = SweepOutputConfig()

    @model_validator(mode="after")
    def _sensitivity_alone(self) -> SweepConfig:
        if self.morris is not None and self.sobol is not None:
            raise ValueError("give one of [morris] or [sobol] (one design per campaign)")
        if (self.morris or self.sobol) and (
            self.grid or self.sample or self.scale or self.montecarlo or self.derived
        ):
            raise ValueError(
                "a [morris] or [sobol] design is the whole campaign: no [grid], [sample], [scale], "
                "[montecarlo] or [derived] beside it"
            )
        return self

    @property
    def sensitivity(self) -> MorrisConfig | SobolConfig | None:
        """The SALib design section, if any."""
        return self.morris or self.sobol


@dataclass(frozen=True)
class Axis:
    """One axis of a campaign: its column ``name`` in the table (the dotted key, or the scale
    axis name), its ``kind``, the grid ``values`` (empty when sampled or drawn) and the scenario
    ``keys`` it sets."""

    name: str
    kind: Literal["grid", "sample", "scale", "montecarlo", "sensitivity"]
    values: tuple[Any, ...]
    keys: tuple[str, ...]


@dataclass(frozen=True)
class PlannedRun:
    """One run of a campaign: its position ``index``, its axis values, the ``--set`` overrides
    of the base scenario that make it (the sweep's ``set`` first), the resolved scenario and its
    id."""

    index: int
    axes: dict[str, Any]
    overrides: tuple[str, ...]
    scenario: Scenario
    run_id: str


@dataclass(frozen=True)
class Sweep:
    """A validated sweep: the file's model, where it came from, the base scenario file, the
    axes and every run, resolved."""

    config: SweepConfig
    source: Path
    base: Path
    axes: tuple[Axis, ...]
    runs: tuple[PlannedRun, ...]

    @property
    def is_montecarlo(self) -> bool:
        return self.config.montecarlo is not None

    @property
    def is_sensitivity(self) -> bool:
        return self.config.sensitivity is not None


def run_id(scenario: Scenario) -> str:
    """Stable id of a run (16 hex digits of a SHA-256): what decides it
    (:func:`rollerrig.provenance.decisive_config`: the resolved scenario, vehicle and rig, the
    profile files by their contents) as canonical JSON (sorted keys, ``repr`` floats), without
    ``[output]``, which only says what is written. Equal on any machine for the same
    configuration; an edited profile file makes its runs new ones on resume."""
    content = decisive_config(scenario)
    content["scenario"].pop("output")
    text = json.dumps(content, sort_keys=True, separators=(",", ":"))
    return hashlib.sha256(text.encode()).hexdigest()[:16]


def resolve_sweep_path(path: str | Path) -> Path:
    """A sweep path as given, or a bare name looked up in ``data/sweeps/`` (".toml" added), or
    the shipped sweep of that file name (``data/sweeps/x.toml`` from any folder); not found: the
    message names the closest shipped names."""
    p = Path(path)
    if p.is_file():
        return p
    for candidate in (SWEEP_DIR / p, SWEEP_DIR / f"{p}.toml", SWEEP_DIR / p.name):
        if candidate.is_file():
            return candidate
    shipped = sorted(f.stem for f in SWEEP_DIR.glob("*.toml"))
    close = difflib.get_close_matches(p.name.removesuffix(".toml"), shipped, n=3, cutoff=0.6)
    hint = f"; did you mean {' or '.join(close)}?" if close else ""
    raise ConfigError(f"{p}: sweep file not found (also looked in {SWEEP_DIR}){hint}")


def _base_scenario_path(name: str, sweep_file: Path) -> Path:
    """The base scenario: relative to the sweep file if such a file exists, else as
    :func:`rollerrig.scenario.resolve_scenario_path` finds it (a path or a name)."""
    try:
        return resolve_scenario_path(name, base=sweep_file.parent)
    except ConfigError as exc:
        raise ConfigError(f"{sweep_file}: [scenario] {exc}") from None


def _override_root(key: str, base: dict[str, Any]) -> str:
    """The part of a dotted key an override must set: up to the first list on the way (an array
    of tables is set whole), else the key itself."""
    node: Any = base
    parts = key.split(".")
    for k, part in enumerate(parts):
        if isinstance(node, list):
            return ".".join(parts[:k])
        if not isinstance(node, dict) or part not in node:
            return key
        node = node[part]
    return key


def _overlap(a: str, b: str) -> bool:
    pa, pb = a.split("."), b.split(".")
    n = min(len(pa), len(pb))
    return pa[:n] == pb[:n]


def _scaled(node: Any, parts: list[str], factor: float, where: str) -> Any:
    """``node`` with the numbers at the dotted path ``parts`` multiplied by ``factor`` (lists on
    the way: every element)."""
    if isinstance(node, list):
        return [_scaled(x, parts, factor, where) for x in node]
    if not parts:
        if isinstance(node, bool) or not isinstance(node, int | float):
            raise ConfigError(f"{where}: the base value is {node!r}, not a number")
        return node * factor
    if not isinstance(node, dict) or parts[0] not in node:
        raise ConfigError(f"{where}: the base scenario has no such key")
    out = dict(node)
    out[parts[0]] = _scaled(node[parts[0]], parts[1:], factor, where)
    return out


class _Planner:
    """Expands a validated :class:`SweepConfig` into axes and runs (module docstring)."""

    def __init__(self, config: SweepConfig, source: Path, base: Path) -> None:
        self.c, self.source, self.base = config, source, base
        self.where = str(source)
        self.sweep_set = [*config.set, *self._fixed_overrides()]
        self.base_dump = self._load([], f"{self.where}: [set]").config.model_dump(mode="json")
        self._check_keys()

    def _fixed_overrides(self) -> list[str]:
        out = [
            f"output.timeseries={toml_value(self.c.output.timeseries)}",
            f"output.plots={toml_value(self.c.output.plots)}",
            "output.mat=false",
        ]
        mc = self.c.montecarlo
        if mc is not None:
            for name in ("mass_std", "stiffness_std", "damping_std"):
                value = getattr(mc, name)
                if value is not None:
                    out.append(f"disturbances.uncertainty.{name}={value!r}")
        return out

    def _load(self, overrides: list[str], context: str) -> Scenario:
        try:
            return load_scenario(self.base, [*self.sweep_set, *overrides])
        except ConfigError as exc:
            raise ConfigError(f"{context}: {exc}") from None

    # ----------------------------------------------------------------- keys
    def _check_keys(self) -> None:
        """Dotted keys well formed, no key set by two axes or by an axis and ``set``."""
        c = self.c
        owners: list[tuple[str, str]] = []  # (override root, section)
        for key in c.grid:
            owners.append((self._checked_key(key, f"[grid] '{key}'"), f"[grid] '{key}'"))
        for key in c.sample.ranges if c.sample else {}:
            owners.append((self._checked_key(key, f"[sample.ranges] '{key}'"), f"[sample.ranges] '{key}'"))
        for name, axis in c.scale.items():
            if not _AXIS_NAME.fullmatch(name):
                raise ConfigError(
                    f"{self.where}: [scale.{name}] an axis name is lower case letters, digits and '_'"
                )
            for key in axis.keys:
                where = f"[scale.{name}] key '{key}'"
                self._checked_key(key, where)
                owners.append((_override_root(key, self.base_dump), f"[scale.{name}]"))
        for key in c.derived:
            owners.append((self._checked_key(key, f"[derived] '{key}'"), f"[derived] '{key}'"))
        sens = c.sensitivity
        for key in sens.ranges if sens else {}:
            where = f"[{sens.method}.ranges] '{key}'"
            self._checked_key(key, where)
            owners.append((_override_root(key, self.base_dump), where))
        if c.montecarlo is not None:
            owners.append((UNCERTAINTY_SEED, "[montecarlo]"))
            if c.montecarlo.noise_seed:
                owners.append((NOISE_SEED, "[montecarlo] noise_seed"))
        for (a, sa), (b, sb) in itertools.combinations(owners, 2):
            if _overlap(a, b) and sa != sb:
                raise ConfigError(f"{self.where}: {sa} and {sb} both set '{min(a, b, key=len)}'")
        for text in c.set:  # a scale axis scales what ``set`` gives; other axes replace it
            path, _ = parse_override(text)
            key = ".".join(path)
            for root, section in owners:
                if _overlap(key, root) and not section.startswith(("[scale.", "[morris.", "[sobol.")):
                    raise ConfigError(f"{self.where}: [set] '{text}' sets what {section} varies")
        if c.sample is not None and not c.sample.ranges and not any(a.range for a in c.scale.values()):
            raise ConfigError(f"{self.where}: [sample] has no ranges (and no [scale] axis has a range)")
        for name, axis in c.scale.items():
            if axis.range is not None and c.sample is None:
                raise ConfigError(f"{self.where}: [scale.{name}] a range needs [sample] (count, seed)")

    def _checked_key(self, key: str, where: str) -> str:
        if not _DOTTED_KEY.fullmatch(key):
            raise ConfigError(
                f"{self.where}: {where} is not a dotted scenario key (e.g. hil.adhesion.mu_static)"
            )
        return key

    # ----------------------------------------------------------------- axes
    def axes(self) -> list[Axis]:
        c = self.c
        axes = [Axis(key, "grid", tuple(values), (key,)) for key, values in c.grid.items()]
        for name, axis in c.scale.items():
            if axis.values is not None:
                axes.append(Axis(name, "scale", tuple(axis.values), tuple(axis.keys)))
        for key in c.sample.ranges if c.sample else {}:
            axes.append(Axis(key, "sample", (), (key,)))
        for name, axis in c.scale.items():
            if axis.range is not None:
                axes.append(Axis(name, "scale", (), tuple(axis.keys)))
        for key in c.sensitivity.ranges if c.sensitivity else {}:
            axes.append(Axis(key, "sensitivity", (), (key,)))
        if c.montecarlo is not None:
            axes.append(Axis(UNCERTAINTY_SEED, "montecarlo", (), (UNCERTAINTY_SEED,)))
            if c.montecarlo.noise_seed:
                axes.append(Axis(NOISE_SEED, "montecarlo", (), (NOISE_SEED,)))
        names = [a.name for a in axes]
        for name in {n for n in names if names.count(n) > 1}:
            raise ConfigError(f"{self.where}: two axes are named '{name}' (a [scale] name is also a key)")
        for axis in axes:
            if len({repr(v) for v in axis.values}) != len(axis.values):
                raise ConfigError(f"{self.where}: axis '{axis.name}' repeats a value: {list(axis.values)}")
        by_name = {a.name: a for a in axes if a.kind != "montecarlo"}
        for key, d in c.derived.items():
            followed = by_name.get(d.axis)
            if followed is None:
                raise ConfigError(
                    f"{self.where}: [derived] '{key}' follows '{d.axis}', which is not an axis of this "
                    f"sweep (axes: {', '.join(by_name) or 'none'})"
                )
            if any(isinstance(v, bool) or not isinstance(v, int | float) for v in followed.values):
                raise ConfigError(
                    f"{self.where}: [derived] '{key}' follows '{d.axis}', whose values are not numbers"
                )
        return axes

    def _axis_overrides(self, axis: Axis, value: Any) -> list[str]:
        """The ``--set`` strings of one axis value, its derived keys included."""
        derived = [
            f"{key}={toml_value(d.factor * float(value))}"
            for key, d in self.c.derived.items()
            if d.axis == axis.name
        ]
        if axis.kind not in ("scale", "sensitivity"):
            return [f"{axis.name}={toml_value(value)}", *derived]
        data = self.base_dump
        for key in axis.keys:
            section = (
                f"[scale.{axis.name}] key"
                if axis.kind == "scale"
                else f"[{self.c.sensitivity.method}.ranges]"
            )
            where = f"{self.where}: {section} '{key}'"
            data = _scaled(data, key.split("."), float(value), where)
        out = []
        for root in dict.fromkeys(_override_root(key, self.base_dump) for key in axis.keys):
            node: Any = data
            for part in root.split("."):
                node = node[part]
            out.append(f"{root}={toml_value(node)}")
        return [*out, *derived]

    def _check_axis_values(self, axes: list[Axis]) -> None:
        """Each grid value alone on the base: a bad key or value is named by its axis."""
        for axis in axes:
            for value in axis.values:
                section = "grid" if axis.kind == "grid" else "scale"
                where = f"{self.where}: [{section}] '{axis.name}' = {value!r}"
                self._load(self._axis_overrides(axis, value), where)

    # ----------------------------------------------------------------- points
    def _sample_points(self, axes: list[Axis]) -> list[dict[str, Any]]:
        sampled = [a for a in axes if a.kind in ("sample", "scale") and not a.values]
        if not sampled:
            return [{}]
        s = self.c.sample
        assert s is not None
        ranges = [s.ranges[a.name] if a.kind == "sample" else self.c.scale[a.name].range for a in sampled]
        unit = qmc.LatinHypercube(d=len(sampled), rng=np.random.default_rng(s.seed)).random(s.count)
        low, high = np.array([r[0] for r in ranges]), np.array([r[1] for r in ranges])
        points = qmc.scale(unit, low, high)
        return [{a.name: float(x) for a, x in zip(sampled, row, strict=True)} for row in points]

    def _montecarlo_points(self) -> list[dict[str, Any]]:
        mc = self.c.montecarlo
        if mc is None:
            return [{}]
        rng = np.random.default_rng(mc.seed)
        # 31-bit seeds, room for the noise generator's per-wheelset seeds (seed + i)
        population = 2**31 - N_WHEELSETS
        seeds = rng.choice(population, size=mc.count, replace=False)
        points = [{UNCERTAINTY_SEED: int(s)} for s in seeds]
        if mc.noise_seed:
            for point, s in zip(points, rng.choice(population, size=mc.count, replace=False), strict=True):
                point[NOISE_SEED] = int(s)
        return points

    def _sensitivity_points(self) -> list[dict[str, Any]]:
        """The rows of the SALib design (:func:`rollerrig.sensitivity.design`), in order."""
        sens = self.c.sensitivity
        if sens is None:
            return [{}]
        return [{k: float(x) for k, x in zip(sens.ranges, row, strict=True)} for row in design(sens)]

    def runs(self, axes: list[Axis]) -> list[PlannedRun]:
        self._check_axis_values(axes)
        grid_axes = [a for a in axes if a.values]
        c = self.c
        sens = self._sensitivity_points()
        total = math.prod(len(a.values) for a in grid_axes) * len(sens)
        total *= (
            c.sample.count if any(not a.values and a.kind != "montecarlo" for a in axes) and c.sample else 1
        )
        total *= c.montecarlo.count if c.montecarlo else 1
        if total > MAX_RUNS:
            raise ConfigError(f"{self.where}: {total} runs, more than the {MAX_RUNS} a campaign may hold")
        grid = [
            dict(zip((a.name for a in grid_axes), combo, strict=True))
            for combo in itertools.product(*(a.values for a in grid_axes))
        ]
        samples, draws = self._sample_points(axes), self._montecarlo_points()
        by_name = {a.name: a for a in axes}
        runs: list[PlannedRun] = []
        seen: dict[str, int] = {}
        for index, (g, s, d, e) in enumerate(itertools.product(grid, samples, draws, sens)):
            values = {**g, **s, **d, **e}
            overrides = [ov for name, v in values.items() for ov in self._axis_overrides(by_name[name], v)]
            label = ", ".join(f"{k} = {v!r}" for k, v in values.items()) or "the base scenario"
            scenario = self._load(overrides, f"{self.where}: run {index} ({label})")
            rid = run_id(scenario)
            if rid in seen:
                raise ConfigError(
                    f"{self.where}: runs {seen[rid]} and {index} ({label}) resolve to the same configuration"
                )
            seen[rid] = index
            runs.append(PlannedRun(index, values, (*self.sweep_set, *overrides), scenario, rid))
        return runs


def load_sweep(path: str | Path) -> Sweep:
    """Read and validate a sweep file and resolve every run (nothing runs).

    Raises :class:`ConfigError` with one message naming the sweep file and the section or axis
    (and, for a bad scenario value, the scenario's key and rule).
    """
    file = resolve_sweep_path(path)
    data = read_file_of_kind(file, "sweep", path)
    config = validate_dict(data, SweepConfig, str(file))
    base = _base_scenario_path(config.scenario, file)
    planner = _Planner(config, file, base)
    axes = planner.axes()
    runs = planner.runs(axes)
    return Sweep(config, file, base, tuple(axes), tuple(runs))
