"""Typed configuration: TOML files under ``data/`` validated into pydantic models.

Every model forbids unknown keys. Loading problems (missing file, TOML syntax, unknown key,
wrong type, value out of range) raise one :class:`ConfigError` whose message names the file,
the dotted key and what is allowed, for example::

    data/vehicles/bad.toml: [wheelset.mass] Input should be greater than 0 (got -3.0)

Files: ``data/vehicles/*.toml`` (full-scale vehicle, :class:`VehicleConfig`),
``data/rigs/*.toml`` (scaled rig, :class:`RigConfig`).
"""

from __future__ import annotations

import tomllib
from pathlib import Path
from typing import Annotated, Any, Literal, TypeVar

from pydantic import BaseModel, ConfigDict, Field, ValidationError, model_validator

from rig_model.scaling import Scaling

DATA_DIR = Path(__file__).resolve().parent.parent / "data"

PositiveFloat = Annotated[float, Field(gt=0.0)]
NonNegativeFloat = Annotated[float, Field(ge=0.0)]


class ConfigError(ValueError):
    """A configuration file could not be loaded; the message names file, key and the rule."""


class StrictModel(BaseModel):
    """Base of every config section: unknown keys are errors, assignments are re-validated."""

    model_config = ConfigDict(extra="forbid", validate_assignment=True)


T = TypeVar("T", bound=BaseModel)


def _allowed_keys(model: type[BaseModel], loc: tuple[Any, ...]) -> list[str] | None:
    """Field names allowed at ``loc`` (the parent of an unknown key), or None if unknown."""
    current: Any = model
    for part in loc:
        if not (isinstance(current, type) and issubclass(current, BaseModel)):
            return None
        field = current.model_fields.get(part)
        if field is None:
            return None
        current = field.annotation
    if isinstance(current, type) and issubclass(current, BaseModel):
        return sorted(current.model_fields)
    return None


def format_validation_error(source: str, model: type[BaseModel], err: ValidationError) -> str:
    """One readable message for all problems of ``err``, each naming the dotted key."""
    lines = []
    for e in err.errors():
        loc = tuple(e["loc"])
        key = ".".join(str(p) for p in loc) or "<top level>"
        if e["type"] == "extra_forbidden":
            allowed = _allowed_keys(model, loc[:-1])
            hint = f"; allowed keys here: {', '.join(allowed)}" if allowed else ""
            lines.append(f"{source}: [{key}] unknown key{hint}")
        else:
            got = e.get("input")
            got_txt = "" if isinstance(got, dict) else f" (got {got!r})"
            lines.append(f"{source}: [{key}] {e['msg']}{got_txt}")
    return "\n".join(lines)


def read_toml(path: str | Path) -> dict[str, Any]:
    """Parse a TOML file, turning a missing file or a syntax error into :class:`ConfigError`."""
    path = Path(path)
    if not path.is_file():
        raise ConfigError(f"{path}: file not found")
    try:
        with path.open("rb") as fh:
            return tomllib.load(fh)
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError(f"{path}: TOML syntax error: {exc}") from exc


def validate_dict(data: dict[str, Any], model: type[T], source: str) -> T:
    """Validate ``data`` into ``model``; errors become one :class:`ConfigError` naming ``source``."""
    try:
        return model.model_validate(data)
    except ValidationError as exc:
        raise ConfigError(format_validation_error(source, model, exc)) from None


def load_toml(path: str | Path, model: type[T]) -> T:
    """Read and validate a TOML file into ``model``."""
    return validate_dict(read_toml(path), model, str(path))


def resolve_data_path(name: str | Path, base: Path | None = None) -> Path:
    """A data file path: absolute as given, else relative to ``base`` or to ``data/``."""
    p = Path(name)
    if p.is_absolute():
        return p
    if base is not None and (base / p).exists():
        return base / p
    return DATA_DIR / p


# ---------------------------------------------------------------------------------------------
# Vehicle (full scale), data/vehicles/*.toml
# ---------------------------------------------------------------------------------------------


class BodyConfig(StrictModel):
    """Rigid body inertia at full scale: mass [kg], principal inertias [kg m^2], CG height [m]."""

    mass: PositiveFloat
    Ixx: PositiveFloat
    Iyy: PositiveFloat
    Izz: PositiveFloat
    cg_height: PositiveFloat


class WheelsetConfig(BodyConfig):
    nominal_wheel_radius: PositiveFloat


class VehicleGeometry(StrictModel):
    """Full-scale vehicle geometry [m]; heights above rail top."""

    bogie_wheelbase: PositiveFloat
    bogie_centre_distance: PositiveFloat
    primary_half_lateral_spacing: PositiveFloat
    secondary_half_lateral_spacing: PositiveFloat
    back_to_back: PositiveFloat
    flange_back_to_tape_circle: PositiveFloat
    primary_attachment_height: PositiveFloat
    secondary_attachment_height: PositiveFloat

    @property
    def half_tape_circle_spacing(self) -> float:
        """Lateral distance of each nominal rolling circle from the wheelset centre [m]."""
        return 0.5 * self.back_to_back + self.flange_back_to_tape_circle


class PrimarySuspensionConfig(StrictModel):
    """Per axlebox: stiffness [N/m] and damping [N s/m], full scale."""

    kx: PositiveFloat
    ky: PositiveFloat
    kz: PositiveFloat
    cx: NonNegativeFloat
    cy: NonNegativeFloat
    cz: NonNegativeFloat


class SecondarySuspensionConfig(StrictModel):
    """Per bogie side: stiffness [N/m], damping [N s/m], yaw/anti-roll [N m/rad], full scale."""

    kx: PositiveFloat
    ky: PositiveFloat
    kz: PositiveFloat
    cx: NonNegativeFloat
    cy: NonNegativeFloat
    cz: NonNegativeFloat
    yaw_stiffness: NonNegativeFloat = 0.0
    anti_roll_stiffness: NonNegativeFloat = 0.0


class BumpStopConfig(StrictModel):
    """Lateral bogie-carbody bump stop, piecewise-linear force [N] vs displacement [m]."""

    enabled: bool = False
    displacement: list[NonNegativeFloat]
    force: list[NonNegativeFloat]
    height: PositiveFloat

    @model_validator(mode="after")
    def _check_table(self) -> BumpStopConfig:
        if len(self.displacement) != len(self.force) or len(self.displacement) < 2:
            raise ValueError("displacement and force must have the same length (>= 2)")
        if any(b <= a for a, b in zip(self.displacement, self.displacement[1:], strict=False)):
            raise ValueError("displacement must be strictly increasing")
        return self


class ProfileConfig(StrictModel):
    """A revolute-surface profile.

    ``kind = "tabulated"`` reads ``file`` (SIMPACK ``.prw``/``.prr`` or two-column y z; path
    relative to ``data/``) restricted to ``y_range`` (full-scale metres, profile coordinates);
    the analytic kinds use ``conicity`` (cone) or ``crown_radius`` (full-scale metres).
    The nominal radius comes from the body (wheel radius, roller radius).
    """

    kind: Literal["tabulated", "cylinder", "cone", "crown"]
    file: str | None = None
    y_range: tuple[float, float] | None = None
    conicity: float = 0.0
    crown_radius: PositiveFloat | None = None
    smoothing: NonNegativeFloat = 0.0

    @model_validator(mode="after")
    def _check_kind(self) -> ProfileConfig:
        if self.kind == "tabulated" and not self.file:
            raise ValueError("kind = 'tabulated' needs 'file'")
        if self.kind == "crown" and self.crown_radius is None:
            raise ValueError("kind = 'crown' needs 'crown_radius'")
        if self.y_range is not None and not self.y_range[0] < self.y_range[1]:
            raise ValueError("y_range must be (low, high) with low < high")
        return self


class VehicleConfig(StrictModel):
    """Full-scale vehicle (Manchester Benchmark vehicle 1 by default)."""

    name: str
    carbody: BodyConfig
    bogie: BodyConfig
    wheelset: WheelsetConfig
    geometry: VehicleGeometry
    primary_suspension: PrimarySuspensionConfig
    secondary_suspension: SecondarySuspensionConfig
    bump_stops: BumpStopConfig
    wheel_profile: ProfileConfig

    @property
    def total_mass(self) -> float:
        """Carbody + 2 bogies + 4 wheelsets [kg]."""
        return self.carbody.mass + 2 * self.bogie.mass + 4 * self.wheelset.mass


# ---------------------------------------------------------------------------------------------
# Rig (scaled), data/rigs/*.toml
# ---------------------------------------------------------------------------------------------


class ScaleConfig(StrictModel):
    """Iwnicki similitude: length factor ``phi_L`` (full/scaled) and time factor (must be 1)."""

    phi_L: Annotated[float, Field(gt=1.0, le=20.0)]
    phi_t: Literal[1.0] = 1.0


class RollerConfig(StrictModel):
    """Scaled rollers: rolling radius [m], spin inertia [kg m^2], mass [kg], running bands."""

    radius: PositiveFloat
    spin_inertia: PositiveFloat
    mass: PositiveFloat
    band_half_spacing: PositiveFloat
    profile: ProfileConfig


class MaterialConfig(StrictModel):
    """Wheel and roller steel (both bodies the same material)."""

    youngs_modulus: Annotated[float, Field(gt=1e9, lt=1e12)]
    poisson_ratio: Annotated[float, Field(ge=0.0, le=0.5)]

    @property
    def shear_modulus(self) -> float:
        return self.youngs_modulus / (2.0 * (1.0 + self.poisson_ratio))


class RigLimits(StrictModel):
    """Actuator limits: roller torque at full scale (scaled = / phi_T) and roller speed."""

    roller_torque_full: PositiveFloat = 20000.0
    roller_speed: PositiveFloat = 200.0


class RigConfig(StrictModel):
    """The scaled MDM roller rig (1:5)."""

    name: str
    scale: ScaleConfig
    roller: RollerConfig
    material: MaterialConfig
    limits: RigLimits = RigLimits()

    @property
    def scaling(self) -> Scaling:
        return Scaling(self.scale.phi_L)


def load_vehicle(path: str | Path) -> VehicleConfig:
    return load_toml(resolve_data_path(path), VehicleConfig)


def load_rig(path: str | Path) -> RigConfig:
    return load_toml(resolve_data_path(path), RigConfig)


# ---------------------------------------------------------------------------------------------
# Rig model, solver and disturbances (Exudyn model, rig_model/model.py)
# ---------------------------------------------------------------------------------------------


class RestraintConfig(StrictModel):
    """How the rig holds the half carbody (it rests on one bogie only, so the rig must hold it).

    Explicit solvers reject joints, so the restraint is a stiff spring-damper from the half
    carbody's CG to ground in x (reacts the traction force), y (no lateral drift), pitch and yaw
    (the secondary springs of one bogie give no pitch/yaw stiffness). Vertical and roll are left
    to the secondary suspension. Each direction is given as the natural frequency [Hz] of the
    half carbody alone on that spring and a damping ratio; defaults put these modes at 50 Hz,
    above the 10-31.8 Hz band of the imbalance and the < 10 Hz torque content (paper 3.1.3).

    ``traction_rod_stiffness_full`` [N/m, full scale, scaled by phi_L^3]: longitudinal
    bogie-carbody link (traction rod; design value, the Manchester benchmark has none). Without it
    only the soft secondary kx holds the bogie: the traction force would shift the wheels ~25 mm
    (scaled) off the roller tops, where the wheel load's negative geometric stiffness
    (-load / (r_wheel + r_roller)) is of the order of the secondary kx.
    ``traction_rod_damping_full`` [N s/m, full scale]: its bush damping (design value, damping
    ratio ~0.15 of the ~4.5 Hz bogie-on-traction-rod mode; on free rollers the wheelsets can roll
    fore and aft over the rollers, so the creep forces do not damp that mode).
    """

    frequency_x: PositiveFloat = 50.0
    frequency_y: PositiveFloat = 50.0
    frequency_pitch: PositiveFloat = 50.0
    frequency_yaw: PositiveFloat = 50.0
    damping_ratio: NonNegativeFloat = 0.2
    traction_rod_stiffness_full: NonNegativeFloat = 5.0e6
    traction_rod_damping_full: NonNegativeFloat = 5.0e4


class ModelConfig(StrictModel):
    """Options of the scaled-rig multibody model.

    ``weight_offset_factor`` f: every vehicle body gets a constant vertical offset force
    f x (its weight), so the static contact load is (1 + f) x weight. Iwnicki scaling (paper
    3.1.1) scales weight with phi_L^3 but inertial forces with phi_L^4; the scaled weight is
    phi_L times too large compared with the dynamics, so the load similar to the full-scale
    vehicle is weight / phi_L, i.e. f = 1/phi_L - 1 (an upward offset of 0.8 x weight at 1:5).
    ``None`` (default) selects that similar value; 0 keeps the plain scaled weight.
    ``mu``: wheel-roller friction coefficient of the rig (dry steel; degraded adhesion is
    simulated by the HIL wheelset block, not by the rig).
    ``nonlinear_suspension``: add the vehicle's lateral bogie-carbody bump stops (force table)
    as a nonlinear force element. ``contact_damping`` k_v [N s/m] of eq. (13); ``None`` uses
    ``rig_model.contact_forces.DEFAULT_CONTACT_DAMPING``.
    """

    weight_offset_factor: Annotated[float, Field(gt=-1.0, le=10.0)] | None = None
    mu: Annotated[float, Field(gt=0.0, le=1.0)] = 0.3
    gravity: PositiveFloat = 9.81
    nonlinear_suspension: bool = False
    contact_damping: NonNegativeFloat | None = None
    restraint: RestraintConfig = RestraintConfig()


class SolverConfig(StrictModel):
    """Exudyn time integration.

    ``kind``: ``implicit`` generalized-alpha at fixed step (default), ``explicit`` RK44 at fixed
    step, ``variable`` DOPRI5 with step control. ``step`` [s] is the fixed step (the initial and
    maximum step for ``variable``); measured limits (rig_model.model): implicit 2e-4, RK44 5e-4,
    DOPRI5 maximum 1e-3. ``spectral_radius`` is generalized-alpha's rho_inf.
    ``loads_jacobian`` adds numerical load Jacobians to Newton (slower; it did not converge
    better here). ``adaptive_step`` (implicit): when Newton fails (e.g. as a contact point jumps
    or a wheel unloads for an instant), Exudyn retries the step with a smaller one, down to
    ``minimum_step``; ``False`` turns such a failure into an error at once.
    ``max_lateral_displacement`` [m] and ``max_speed`` [rad/s] bound the state: crossing them
    stops the run with :class:`rig_model.model.RigSimulationError` (divergence guard).
    """

    kind: Literal["implicit", "explicit", "variable"] = "implicit"
    step: Annotated[float, Field(gt=0.0, le=0.01)] = 2.0e-4
    spectral_radius: Annotated[float, Field(ge=0.0, le=1.0)] = 0.8
    newton_relative_tolerance: PositiveFloat = 1.0e-6
    newton_absolute_tolerance: PositiveFloat = 1.0e-8
    newton_max_iterations: Annotated[int, Field(ge=1, le=100)] = 25
    loads_jacobian: bool = False
    adaptive_step: bool = True
    relative_tolerance: PositiveFloat = 1.0e-6
    absolute_tolerance: PositiveFloat = 1.0e-8
    minimum_step: PositiveFloat = 1.0e-7
    max_lateral_displacement: PositiveFloat = 0.02
    max_speed: PositiveFloat = 400.0


class ImbalanceConfig(StrictModel):
    """Dynamic imbalance of one rotor (wheelset or roller), paper 3.1.3.

    Two eccentric masses, one in each wheel (or running-band) plane: unbalance U = m e [kg m]
    and angular position ``phase`` [rad] in the rotor frame (0 = +x, pi/2 = +z). Equal phases
    give a static imbalance, opposite phases a couple (products of inertia); the rotating force is
    U omega^2.
    """

    unbalance_left: NonNegativeFloat = 0.0
    phase_left: float = 0.0
    unbalance_right: NonNegativeFloat = 0.0
    phase_right: float = 0.0


class UncertaintyConfig(StrictModel):
    """Seeded parameter uncertainty: relative standard deviations of masses, stiffnesses, dampings.

    Each body mass (and its inertias by the same factor), each suspension stiffness and damping
    is multiplied by ``1 + std * n`` with ``n`` standard normal (clipped to +-3) drawn from
    ``numpy.random.default_rng(seed)``.
    """

    seed: int = 0
    mass_std: Annotated[float, Field(ge=0.0, le=0.3)] = 0.0
    stiffness_std: Annotated[float, Field(ge=0.0, le=0.3)] = 0.0
    damping_std: Annotated[float, Field(ge=0.0, le=0.3)] = 0.0


class SensorNoiseConfig(StrictModel):
    """Measurement noise on the rig sensors, generated by ``hil_blocks.noise.MeasurementNoise``
    (band-limited white noise; one independent generator per roller, seeds ``seed``, ``seed + 1``).
    One sample is drawn per ``RigModel.measurements()`` call, which is assumed to happen every
    ``sample_time`` [s] (the HIL tick). Off unless ``enabled``. The HIL loop may add its own
    noise instead; enable only one of the two."""

    enabled: bool = False
    w_rm_rms: NonNegativeFloat = 0.002
    t_mis_rms: NonNegativeFloat = 0.2
    cutoff_hz: PositiveFloat = 50.0
    order: Annotated[int, Field(ge=1, le=8)] = 2
    sample_time: Annotated[float, Field(gt=0.0, le=0.01)] = 1.0e-3
    seed: int = 0


class DisturbanceConfig(StrictModel):
    """Simulated disturbances of the rig, paper 3.1.3 (all off by default).

    ``bogie_offset_x`` / ``bogie_offset_y`` [m, scaled]: initial longitudinal / lateral offset of
    the bogie with its wheelsets relative to the rollers (``bogie_offset_y`` is ``Gy(t0)``).
    """

    bogie_offset_x: Annotated[float, Field(ge=-0.01, le=0.01)] = 0.0
    bogie_offset_y: Annotated[float, Field(ge=-0.01, le=0.01)] = 0.0
    wheelset_imbalance: tuple[ImbalanceConfig, ImbalanceConfig] = (
        ImbalanceConfig(),
        ImbalanceConfig(),
    )
    roller_imbalance: tuple[ImbalanceConfig, ImbalanceConfig] = (
        ImbalanceConfig(),
        ImbalanceConfig(),
    )
    uncertainty: UncertaintyConfig = UncertaintyConfig()
    noise: SensorNoiseConfig = SensorNoiseConfig()


class RigModelConfig(StrictModel):
    """Everything :class:`rig_model.model.RigModel` needs: vehicle (full scale), rig (scaled),
    model options, solver, disturbances and the initial wheel speed [rad/s] (paper: 150)."""

    vehicle: VehicleConfig
    rig: RigConfig
    model: ModelConfig = ModelConfig()
    solver: SolverConfig = SolverConfig()
    disturbances: DisturbanceConfig = DisturbanceConfig()
    initial_wheel_speed: Annotated[float, Field(ge=0.0, le=400.0)] = 150.0


def load_rig_model(
    vehicle: str | Path = "vehicles/manchester_wagon.toml",
    rig: str | Path = "rigs/mdm_1to5.toml",
    model: str | Path | None = None,
) -> RigModelConfig:
    """Combine the vehicle and rig files; ``model`` optionally names a TOML with the
    ``[model]``, ``[solver]``, ``[disturbances]`` sections and ``initial_wheel_speed``."""
    data: dict[str, Any] = {
        "vehicle": load_vehicle(vehicle).model_dump(),
        "rig": load_rig(rig).model_dump(),
    }
    source = f"{vehicle} + {rig}"
    if model is not None:
        path = resolve_data_path(model)
        data.update(read_toml(path))
        source = str(path)
    return validate_dict(data, RigModelConfig, source)
