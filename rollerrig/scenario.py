"""Scenario files (``data/scenarios/*.toml``): one HIL experiment of the paper's section 4.

A scenario names the vehicle and rig files, the HIL blocks (``[hil]``, a
:class:`rollerrig.hil_blocks.diagram.HilConfig`), the rig model sections (``[model]``, ``[solver]``,
``[disturbances]`` of :class:`rollerrig.rig_model.config.RigModelConfig`), the 2D virtual rig
(``[virtual_rig]``, :class:`rollerrig.rig_model.virtual_rig.VirtualRollerRigConfig`), the rig backend,
the duration, the metrics window, the outputs and the ``[acceptance]`` table checked by
``rollerrig check``::

    name = "scenario1_hunting"
    backend = "3d"                 # "3d": MDM rig in Exudyn + rear bogie on the 2D virtual rig
    duration = 8.0                 # "2d": all four wheelsets on 2D virtual roller rigs (fast)
    [hil.adhesion]
    mu_static = 0.05
    [disturbances]
    bogie_offset_y = 0.0006        # Gy(t0), scaled [m]
    [metrics]
    window = [4.0, 8.0]
    [acceptance]
    torque_error_band_rel_max = 0.02

``vehicle`` and ``rig`` name files relative to the scenario file, else in the shipped data
(``vehicles/manchester_wagon.toml``, the default); the profiles they use are found the same way
relative to the vehicle or rig file. ``rollerrig init DIR`` writes copies that refer to each
other relative to their own files (:mod:`rollerrig.workdir`).

``hil.initial_omega`` (the paper's ``w_init``) is the one initial speed: of the wheelset blocks,
of the virtual train (``x' = w r``) and of the rigs (3D and 2D). The keys of the same quantity in
the blocks' own sections (:data:`DERIVED_KEYS`: ``hil.train.initial_velocity``,
``hil.wheelset.initial_omega``, ``virtual_rig.initial_omega``) are refused in a scenario (unless
equal to the value they take) and left out of a written config.toml, so that what a results
folder says is what ran.

Adhesion level: an override of ``hil.adhesion.mu_static`` without ``hil.adhesion.mu_dynamic``
moves ``mu_dynamic`` with it, keeping the file's ratio
(:meth:`rollerrig.hil_blocks.adhesion.AdhesionConfig.with_mu_static`, the rule of the dashboard's live mu);
setting both sets both. The ``description`` of a scenario loaded with overrides ends with them
(``... [--set hil.adhesion.mu_static=0.03]``), so that config.toml and the report do not
describe the file's values.

Imbalance: with the 3D backend it is physical, ``[disturbances] wheelset_imbalance`` /
``roller_imbalance`` of the MDM rig (front bogie). The 2D backend has no bodies; its virtual
rigs add a stand-in disturbance to ``T_mis``, derived from the same tables
(:func:`rollerrig.rig_model.virtual_rig.synthetic_imbalance`). Measurement noise
(``[disturbances.noise]``) is the rig's, on both backends. The rig's drives and sensors as
devices (``[devices]``, :class:`rollerrig.rig_model.config.DevicesConfig`, ``docs/devices.md``) act on the
MDM rig's wheelsets of either backend; ``kind = "ideal"`` is the rig without them.

Overrides: :func:`load_scenario` takes ``key=value`` strings with dotted keys
(``hil.adhesion.mu_static=0.04``, ``solver.kind="explicit"``, ``duration=2``); values are TOML
(bare words fall back to strings) and are validated together with the file, so an unknown key
or a value out of range gives one :class:`rollerrig.rig_model.config.ConfigError` naming the key.
"""

from __future__ import annotations

import difflib
import math
import re
import tomllib
from dataclasses import dataclass
from pathlib import Path
from typing import Annotated, Any, Literal

from pydantic import Field, ValidationError, model_validator

from rollerrig.hil_blocks.adhesion import AdhesionConfig
from rollerrig.hil_blocks.diagram import HilConfig
from rollerrig.hil_blocks.fmu_config import FmuBlockConfig
from rollerrig.rig_model.base.config import (
    DATA_DIR,
    ConfigError,
    StrictModel,
    portable_reference,
    read_toml,
    resolve_reference,
    validate_dict,
)
from rollerrig.rig_model.base.rig import RigConfig, load_rig
from rollerrig.rig_model.base.vehicle import VehicleConfig, load_vehicle
from rollerrig.rig_model.config import (
    MAX_INITIAL_WHEEL_SPEED,
    DevicesConfig,
    DisturbanceConfig,
    ModelConfig,
    RigModelConfig,
    SolverConfig,
)
from rollerrig.rig_model.virtual_rig import VirtualRollerRigConfig

SCENARIO_DIR = DATA_DIR / "scenarios"

__all__ = [
    "DERIVED_KEYS",
    "SCENARIO_DIR",
    "AcceptanceConfig",
    "MetricsConfig",
    "OutputConfig",
    "Scenario",
    "ScenarioConfig",
    "apply_overrides",
    "has_rig_imbalance",
    "load_scenario",
    "parse_override",
    "resolve_scenario_path",
]


class MetricsConfig(StrictModel):
    """Metrics window ``[t0, t1]`` [s] (``t1`` None: the end of the run), the wheelset index
    (0-based, 0 = front wheelset of the MDM rig) whose torque error is evaluated, and the span
    [s] at the end of the run over which the final ``Gy`` amplitude is taken."""

    window: tuple[Annotated[float, Field(ge=0.0)], Annotated[float, Field(gt=0.0)] | None] = (
        0.0,
        None,
    )
    wheelset: Annotated[int, Field(ge=0, le=3)] = 0
    gy_final_span: Annotated[float, Field(gt=0.0)] = 0.5

    @model_validator(mode="after")
    def _ordered(self) -> MetricsConfig:
        t0, t1 = self.window
        if t1 is not None and not t0 < t1:
            raise ValueError(f"window must be [t0, t1] with t0 < t1, got {list(self.window)}")
        return self


class OutputConfig(StrictModel):
    """What ``rollerrig run`` writes besides metrics.json and config.toml: ``timeseries``.csv,
    PNG ``plots``, a MATLAB ``mat`` file (scipy.io.savemat); ``csv_every`` writes every n-th
    HIL tick to the CSV (1 = all). None of it changes the simulation."""

    timeseries: bool = True
    plots: bool = True
    mat: bool = False
    csv_every: Annotated[int, Field(ge=1)] = 1


class AcceptanceConfig(StrictModel):
    """Relations ``rollerrig check`` verifies on metrics.json (None = not checked).

    ``*_rel_*``: ``torque_error_band_full / torque_mean_full`` bounds; ``speed_error_steady_max``
    [rad/s] bounds both (front, rear) values; ``gy_final_over_initial_max``;
    ``band_reduction_min``: ``torque_error_band_unfiltered_full / torque_error_band_full``
    (the filter's gain in the same run); ``antiskid_activations_min``: number of times the
    anti-skid of the evaluated wheelset entered the sliding state; ``error_harmonic_share_min``:
    share of the error variance at the wheel rotation frequency (near-sinusoidal imbalance);
    ``pacing_overrun_share_max``: share of the ticks of a real-time run (``pacing = "realtime"``)
    later than their deadline (a paced run whose table sets none is held to
    :data:`rollerrig.metrics.PACED_OVERRUN_SHARE_MAX`).
    Braking (the ``"braking"`` metrics, :mod:`rollerrig.braking_metrics`):
    ``wheel_lock_time_max`` [s], ``distance_extension_max`` [-], ``stopping_over_ideal_min``
    (``stopping_distance / stopping_distance_ideal``), ``deceleration_bound_ratio_max`` (the
    100 ms deceleration over g times the best adhesion available plus the running resistance,
    worst tick), ``adhesion_recovery_min``, ``wsp_activations_min``.

    Which of them a run is checked against: :func:`rollerrig.metrics.run_criteria` (the one rule
    of ``rollerrig check``, the report, the campaign table and the tests).
    """

    torque_error_band_rel_max: Annotated[float, Field(gt=0.0)] | None = None
    torque_error_band_rel_min: Annotated[float, Field(ge=0.0)] | None = None
    speed_error_steady_max: Annotated[float, Field(gt=0.0)] | None = None
    gy_final_over_initial_max: Annotated[float, Field(gt=0.0)] | None = None
    band_reduction_min: Annotated[float, Field(gt=0.0)] | None = None
    antiskid_activations_min: Annotated[int, Field(ge=0)] | None = None
    error_harmonic_share_min: Annotated[float, Field(ge=0.0, le=1.0)] | None = None
    pacing_overrun_share_max: Annotated[float, Field(ge=0.0, le=1.0)] | None = None
    wheel_lock_time_max: Annotated[float, Field(ge=0.0)] | None = None
    distance_extension_max: Annotated[float, Field(ge=0.0)] | None = None
    stopping_over_ideal_min: Annotated[float, Field(gt=0.0)] | None = None
    deceleration_bound_ratio_max: Annotated[float, Field(gt=0.0)] | None = None
    adhesion_recovery_min: Annotated[float, Field(gt=0.0)] | None = None
    wsp_activations_min: Annotated[int, Field(ge=0)] | None = None


class ScenarioConfig(StrictModel):
    """One scenario file, validated (see the module docstring)."""

    name: str
    description: str = ""
    vehicle: str = "vehicles/manchester_wagon.toml"
    rig: str = "rigs/mdm_1to5.toml"
    backend: Literal["3d", "2d"] = "3d"
    duration: Annotated[float, Field(gt=0.0, le=3600.0)]
    pacing: Literal["fast", "realtime"] = Field(
        "fast", description="fast: as fast as the machine allows; realtime: held to the wall clock"
    )
    hil: HilConfig = HilConfig()
    virtual_rig: VirtualRollerRigConfig = VirtualRollerRigConfig()
    model: ModelConfig = ModelConfig()
    solver: SolverConfig = SolverConfig()
    disturbances: DisturbanceConfig = DisturbanceConfig()
    devices: DevicesConfig = DevicesConfig()
    metrics: MetricsConfig = MetricsConfig()
    output: OutputConfig = OutputConfig()
    acceptance: AcceptanceConfig = AcceptanceConfig()

    @model_validator(mode="after")
    def _consistent(self) -> ScenarioConfig:
        if not _FOLDER_NAME.fullmatch(self.name):
            raise ValueError(
                f"name = {self.name!r} must be a plain folder name (letters, digits, '.', '_', '-', "
                "starting with a letter or digit): a run's default folder is results/<name>"
            )
        steps = self.duration / self.hil.dt
        if steps < 1.0 - 1e-9 or abs(steps - round(steps)) > 1e-6 * max(steps, 1.0):
            last_tick = math.floor(steps + 1e-9) * self.hil.dt
            raise ValueError(
                f"duration = {self.duration} s must be a whole number of HIL periods hil.dt = "
                f"{self.hil.dt} s (the run would end at the last tick, {last_tick:g} s)"
            )
        t0, t1 = self.metrics.window
        end = self.duration if t1 is None else t1
        if not t0 < end <= self.duration + 1e-12:
            raise ValueError(f"metrics.window {[t0, t1]} must lie inside [0, duration = {self.duration}] s")
        dt = self.hil.dt
        if self.backend == "3d":
            if self.hil.initial_omega > MAX_INITIAL_WHEEL_SPEED:
                raise ValueError(
                    f"hil.initial_omega = {self.hil.initial_omega} rad/s is above the largest initial "
                    f"wheel speed of the 3D rig model, {MAX_INITIAL_WHEEL_SPEED} rad/s"
                )
            h = self.solver.step
            if self.solver.kind == "variable":
                if h > dt * (1.0 + 1e-9):
                    raise ValueError(
                        f"solver.step = {h} s (the variable solver's maximum step) must not exceed "
                        f"hil.dt = {dt} s, so that the HIL blocks tick at every sample"
                    )
            elif abs(dt / h - round(dt / h)) > 1e-6 or round(dt / h) < 1:
                raise ValueError(
                    f"hil.dt = {dt} s must be an integer multiple of solver.step = {h} s "
                    "(fixed-step solvers tick the HIL blocks at step boundaries)"
                )
        if self.disturbances.noise.cutoff_hz >= 0.5 / dt:
            raise ValueError(
                f"disturbances.noise.cutoff_hz = {self.disturbances.noise.cutoff_hz} must be below "
                f"the Nyquist frequency 1 / (2 hil.dt) = {0.5 / dt:g} Hz"
            )
        return self


def has_rig_imbalance(d: DisturbanceConfig) -> bool:
    """Any wheelset or roller of the MDM rig unbalanced."""
    return any(
        imb.unbalance_left > 0.0 or imb.unbalance_right > 0.0
        for imb in (*d.wheelset_imbalance, *d.roller_imbalance)
    )


#: A scenario's name: its default results folder ``results/<name>`` (no path separators).
_FOLDER_NAME = re.compile(r"[A-Za-z0-9][A-Za-z0-9._-]*")


@dataclass(frozen=True)
class Scenario:
    """A validated scenario with its vehicle and rig loaded; ``source`` names the file and the
    overrides (for messages); ``files``: the scenario, vehicle and rig files it was read from."""

    config: ScenarioConfig
    vehicle: VehicleConfig
    rig: RigConfig
    source: str
    files: tuple[Path, ...] = ()

    @property
    def window(self) -> tuple[float, float]:
        t0, t1 = self.config.metrics.window
        return t0, (self.config.duration if t1 is None else t1)

    def rig_model_config(self) -> RigModelConfig:
        """The :class:`RigModelConfig` of the 3D backend (initial speed = ``hil.initial_omega``)."""
        c = self.config
        return RigModelConfig(
            vehicle=self.vehicle,
            rig=self.rig,
            model=c.model,
            solver=c.solver,
            disturbances=c.disturbances,
            devices=c.devices,
            initial_wheel_speed=c.hil.initial_omega,
        )


def parse_override(text: str) -> tuple[list[str], Any]:
    """``"a.b.c=value"`` -> (``["a", "b", "c"]``, value). The value is read as TOML (numbers,
    booleans, quoted strings, arrays); anything else is taken as a plain string."""
    key, sep, value = text.partition("=")
    key = key.strip()
    if not sep or not key or any(not part for part in key.split(".")):
        raise ConfigError(f"--set {text!r}: expected key=value with a dotted key, e.g. duration=2")
    try:
        parsed = tomllib.loads(f"v = {value.strip()}")["v"]
    except tomllib.TOMLDecodeError:
        parsed = value.strip()
    return key.split("."), parsed


def apply_overrides(data: dict[str, Any], overrides: list[str]) -> dict[str, Any]:
    """A copy of ``data`` with each ``key=value`` override set at its dotted key."""
    out = _deep_copy(data)
    for text in overrides:
        path, value = parse_override(text)
        node = out
        for part in path[:-1]:
            child = node.setdefault(part, {})
            if not isinstance(child, dict):
                raise ConfigError(f"--set {text!r}: '{part}' is a value, not a table")
            node = child
        node[path[-1]] = value
    return out


def _deep_copy(data: dict[str, Any]) -> dict[str, Any]:
    return {k: _deep_copy(v) if isinstance(v, dict) else v for k, v in data.items()}


def resolve_scenario_path(path: str | Path, base: Path | None = None) -> Path:
    """A scenario file: ``path`` relative to ``base`` (the folder of a file naming it) if given
    and found there, else as given (relative to the current folder), else a shipped scenario
    name (``scenario1_hunting``, ".toml" optional) in :data:`SCENARIO_DIR`, else the shipped
    scenario of that file name (``data/scenarios/scenario1_hunting.toml`` as the README writes it,
    from any folder). Not found: the message names the closest shipped names."""
    p = Path(path)
    candidates = [base / p] if base is not None and not p.is_absolute() else []
    candidates += [p, SCENARIO_DIR / p, SCENARIO_DIR / f"{p}.toml", SCENARIO_DIR / p.name]
    for candidate in candidates:
        if candidate.is_file():
            return candidate
    shipped = sorted(f.stem for f in SCENARIO_DIR.glob("*.toml"))
    close = difflib.get_close_matches(p.name.removesuffix(".toml"), shipped, n=3, cutoff=0.6)
    hint = f"; did you mean {' or '.join(close)}?" if close else ""
    raise ConfigError(
        f"{p}: scenario file not found (also looked in {SCENARIO_DIR}; 'rollerrig list' shows the "
        f"scenarios){hint}"
    )


def _fmu_files(hil: HilConfig, folder: Path) -> dict[str, FmuBlockConfig]:
    """The ``kind = "fmu"`` sections of ``[hil]`` with their ``file`` made absolute (relative
    to the scenario's folder)."""
    return {
        name: section.model_copy(update={"file": str((folder / section.file).resolve())})
        for name in ("torque_demand", "antiskid", "controller")
        if isinstance(section := getattr(hil, name), FmuBlockConfig)
    }


#: Dotted keys set from ``hil.initial_omega`` (module docstring): refused in a scenario, left out
#: of a written config.toml.
DERIVED_KEYS = ("hil.train.initial_velocity", "hil.wheelset.initial_omega", "virtual_rig.initial_omega")


def _derived_values(config: ScenarioConfig, vehicle: VehicleConfig) -> dict[str, float]:
    """What the keys of :data:`DERIVED_KEYS` take in a run of ``config``: ``hil.initial_omega``,
    as a train speed ``w r`` [m/s] (full-scale nominal wheel radius)."""
    w0 = config.hil.initial_omega
    return {
        "hil.train.initial_velocity": w0 * vehicle.wheelset.nominal_wheel_radius,
        "hil.wheelset.initial_omega": w0,
        "virtual_rig.initial_omega": w0,
    }


def _reject_derived(data: dict[str, Any], effective: dict[str, float], source: str) -> None:
    """A key of :data:`DERIVED_KEYS` set in ``data`` to anything but the value it takes (a
    config.toml written before these keys were left out holds them at that value) is a
    :class:`ConfigError` pointing to ``hil.initial_omega``."""
    for key in DERIVED_KEYS:
        *parents, leaf = key.split(".")
        node: Any = data
        for part in parents:
            node = node.get(part) if isinstance(node, dict) else None
        if not isinstance(node, dict) or leaf not in node:
            continue
        value, takes = node[leaf], effective[key]
        if isinstance(value, int | float) and math.isclose(value, takes, rel_tol=1e-9, abs_tol=1e-12):
            continue
        raise ConfigError(
            f"{source}: [{key}] = {value!r} would be ignored: it is set from hil.initial_omega (the "
            f"initial wheel speed of the HIL blocks, the train x' = w r and the rigs; here {takes:.6g}); "
            "set hil.initial_omega instead"
        )


def _mu_dynamic_follows(raw: dict[str, Any], data: dict[str, Any], overrides: list[str]) -> None:
    """An override of ``hil.adhesion.mu_static`` alone: ``mu_dynamic`` keeps the file's ratio
    (:meth:`AdhesionConfig.with_mu_static`); left as it is when the values are invalid (the
    validation names them)."""
    keys = {".".join(parse_override(text)[0]) for text in overrides}
    if "hil.adhesion.mu_static" not in keys or "hil.adhesion.mu_dynamic" in keys:
        return
    adhesion = data["hil"]["adhesion"]
    try:
        base = AdhesionConfig.model_validate(raw.get("hil", {}).get("adhesion", {}))
        adhesion["mu_dynamic"] = base.with_mu_static(float(adhesion["mu_static"])).mu_dynamic
    except (ValidationError, TypeError, ValueError, AttributeError):
        return


def _described(description: str, overrides: list[str]) -> str:
    """``description`` followed by the overrides that change the simulation (not ``output.*``)."""
    shown = [text.strip() for text in overrides if not text.strip().startswith("output.")]
    if not shown:
        return description
    tail = f"[--set {' '.join(shown)}]"
    return f"{description} {tail}" if description else tail


#: What to do with a file of another kind than the command expected (:func:`config_file_kind`).
FILE_KIND_HINTS = {
    "scenario": "run it with 'rollerrig run FILE'",
    "sweep": "run it with 'rollerrig sweep FILE'",
    "rig": "a scenario names it with rig = \"...\"; 'rollerrig validate FILE' checks it",
    "vehicle": "a scenario names it with vehicle = \"...\"; 'rollerrig validate FILE' checks it",
}


def config_file_kind(data: dict[str, Any]) -> str | None:
    """Which kind of rollerrig file the parsed TOML ``data`` is, by its top-level keys:
    ``"scenario"`` (``name`` and ``duration``), ``"sweep"`` (``scenario`` without ``duration``),
    ``"rig"`` (``scale`` and ``roller``), ``"vehicle"`` (``carbody`` or ``wheelset``), else None."""
    if "name" in data and "duration" in data:
        return "scenario"
    if "scenario" in data and "duration" not in data:
        return "sweep"
    if "scale" in data and "roller" in data:
        return "rig"
    if "carbody" in data or "wheelset" in data:
        return "vehicle"
    return None


def read_file_of_kind(file: Path, expected: str, given: str | Path) -> dict[str, Any]:
    """The parsed TOML of ``file``; a :class:`ConfigError` when it is a rollerrig file of another
    kind than ``expected`` (:func:`config_file_kind`), saying what to do with it (``given``: the
    name the user gave)."""
    data = read_toml(file)
    kind = config_file_kind(data)
    if kind not in (expected, None):
        hint = FILE_KIND_HINTS[kind].replace("FILE", str(given))
        raise ConfigError(f"{file}: a {kind} file, not a {expected}: {hint}")
    return data


def load_scenario(path: str | Path, overrides: list[str] | None = None) -> Scenario:
    """Read, override and validate a scenario and load its vehicle and rig files.

    The vehicle and rig are found relative to the scenario file first, then in the shipped data
    (:func:`rollerrig.rig_model.base.config.resolve_reference`); the loaded config names them portably
    (a shipped name, else the absolute path: :func:`rollerrig.rig_model.base.config.portable_reference`),
    so that it can be written anywhere and still refer to the same files.

    Raises :class:`ConfigError` with one message naming the file (and ``--set``), the dotted
    key and the rule; nothing is built or run.
    """
    file = resolve_scenario_path(path)
    raw = read_file_of_kind(file, "scenario", path)
    overrides = overrides or []
    data = apply_overrides(raw, overrides)
    source = str(file) + (f" (with --set {' '.join(overrides)})" if overrides else "")
    _mu_dynamic_follows(raw, data, overrides)
    if isinstance(data.get("description", ""), str):
        data["description"] = _described(data.get("description", ""), overrides)
    config = validate_dict(data, ScenarioConfig, source)
    vehicle_file = resolve_reference(config.vehicle, file, "vehicle")
    rig_file = resolve_reference(config.rig, file, "rig")
    hil = config.hil.model_copy(update=_fmu_files(config.hil, file.parent))
    config = config.model_copy(
        update={"vehicle": portable_reference(vehicle_file), "rig": portable_reference(rig_file), "hil": hil}
    )
    vehicle = load_vehicle(vehicle_file)
    _reject_derived(data, _derived_values(config, vehicle), source)
    return Scenario(config, vehicle, load_rig(rig_file), source, (file, vehicle_file, rig_file))
