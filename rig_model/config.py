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
