"""The scaled MDM roller rig (``data/rigs/*.toml``): scale, rollers, material, actuator limits."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated, Literal

from pydantic import Field

from rollerrig.rig_model.base.config import PositiveFloat, StrictModel, load_toml, resolve_data_path
from rollerrig.rig_model.base.scaling import Scaling
from rollerrig.rig_model.base.vehicle import ProfileConfig, resolve_profile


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


def load_rig(path: str | Path) -> RigConfig:
    """A rig file (absolute, or a shipped name such as ``rigs/mdm_1to5.toml``), its roller
    profile file resolved relative to the rig file, then the shipped data
    (:func:`rollerrig.rig_model.base.vehicle.resolve_profile`)."""
    file = resolve_data_path(path)
    rig = load_toml(file, RigConfig)
    profile = resolve_profile(rig.roller.profile, file, "roller.profile")
    return rig.model_copy(update={"roller": rig.roller.model_copy(update={"profile": profile})})
