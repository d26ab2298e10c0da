"""The full-scale vehicle (``data/vehicles/*.toml``): Manchester Benchmark vehicle 1 by default.

A vehicle is a carbody on two bogies of two wheelsets each (:data:`N_WHEELSETS`); the virtual
train, the HIL diagram and the rig side all count wheelsets 1-4 in that order (1 leads).
"""

from __future__ import annotations

from pathlib import Path
from typing import Literal

from pydantic import model_validator

from rollerrig.rig_model.base.config import (
    NonNegativeFloat,
    PositiveFloat,
    StrictModel,
    load_toml,
    resolve_data_path,
    resolve_reference,
)

#: Wheelsets of the vehicle: two bogies of two (paper 3.2, Fig. 8).
N_WHEELSETS = 4


class BodyConfig(StrictModel):
    """Rigid body inertia at full scale: mass [kg], principal inertias [kg m^2], CG height [m]."""

    mass: PositiveFloat
    Ixx: PositiveFloat
    Iyy: PositiveFloat
    Izz: PositiveFloat
    cg_height: PositiveFloat


class WheelsetConfig(BodyConfig):
    """The wheelset body, with its nominal rolling radius [m]."""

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


class SuspensionConfig(StrictModel):
    """Translational stiffness [N/m] and damping [N s/m] of one element, full scale."""

    kx: PositiveFloat
    ky: PositiveFloat
    kz: PositiveFloat
    cx: NonNegativeFloat
    cy: NonNegativeFloat
    cz: NonNegativeFloat


class PrimarySuspensionConfig(SuspensionConfig):
    """Per axlebox."""


class SecondarySuspensionConfig(SuspensionConfig):
    """Per bogie side, plus yaw and anti-roll stiffness [N m/rad]."""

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
    """A revolute-surface profile (wheel or roller band).

    ``kind = "tabulated"`` reads ``file`` (SIMPACK ``.prw``/``.prr`` or two-column y z; a path
    relative to the vehicle or rig file that names it, else to the shipped data: loading
    resolves it to an absolute path, :func:`resolve_profile`) restricted to ``y_range``
    (full-scale metres, profile coordinates);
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
        return self.carbody.mass + 2 * self.bogie.mass + N_WHEELSETS * self.wheelset.mass


def resolve_profile(profile: ProfileConfig, naming_file: Path, key: str) -> ProfileConfig:
    """``profile`` with its ``file`` (if any) resolved to an absolute path: relative to
    ``naming_file`` (the vehicle or rig file) first, then the shipped data; a missing file is a
    :class:`ConfigError` naming ``naming_file`` and ``key``."""
    if profile.file is None:
        return profile
    resolved = resolve_reference(profile.file, naming_file, f"{key}.file")
    return profile.model_copy(update={"file": str(resolved)})


def load_vehicle(path: str | Path) -> VehicleConfig:
    """A vehicle file (absolute, or a shipped name such as ``vehicles/manchester_wagon.toml``),
    its wheel profile file resolved (:func:`resolve_profile`)."""
    file = resolve_data_path(path)
    vehicle = load_toml(file, VehicleConfig)
    return vehicle.model_copy(
        update={"wheel_profile": resolve_profile(vehicle.wheel_profile, file, "wheel_profile")}
    )
