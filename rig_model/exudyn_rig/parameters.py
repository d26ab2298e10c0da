"""Scaled parameters of the rig's bodies and connectors (paper 3.1.1, Iwnicki scaling).

Plain functions of the config: the full-scale vehicle (Manchester Benchmark wagon) divided by
the similitude factors of :class:`rollerrig.rig_model.base.scaling.Scaling` (mass ``phi_L^3``, inertia
``phi_L^5``, stiffness and damping ``phi_L^3``, rotational stiffness ``phi_L^5``, lengths
``phi_L``), times the seeded parameter-uncertainty factors
(:mod:`rollerrig.rig_model.exudyn_rig.disturbances`). Geometry: front wheelset at ``x = +a/2`` (``a`` the
scaled wheelbase), rear at ``-a/2``; axes x forward, y left, z up; rail (roller) top at ``z = 0``; roller
axes at ``z = -R``.

Mass-weight mismatch (paper 3.1.1): weight scales with ``phi_L^3``, inertial forces with
``phi_L^4``, so every vehicle body gets a constant vertical offset force ``f m g``
(``ModelConfig.weight_offset_factor``; default ``f = 1/phi_L - 1``: the contact load is then
weight / phi_L, similar to full scale).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from rollerrig.rig_model.config import RigModelConfig, UncertaintyConfig
from rollerrig.rig_model.contact import DEFAULT_CONTACT_DAMPING, DEFAULT_MIN_ROLLING_SPEED, RigContact
from rollerrig.rig_model.contact.geometry_table import TableRange
from rollerrig.rig_model.exudyn_rig.disturbances import DIRECTIONS, ParameterFactors, RollerImbalance
from rollerrig.rig_model.out_of_round import N_GEOMETRY, pack_rotors
from rollerrig.rig_model.profiles import Mirrored, build_profile

BODY_NAMES = ("half_carbody", "bogie", "wheelset_front", "wheelset_rear")
WHEELSET_NAMES = ("wheelset_front", "wheelset_rear")
ROLLER_NAMES = ("roller_front", "roller_rear")
PRIMARY_NAMES = ("primary_front_left", "primary_front_right", "primary_rear_left", "primary_rear_right")
SECONDARY_NAMES = ("secondary_left", "secondary_right")
ELEMENT_NAMES = PRIMARY_NAMES + SECONDARY_NAMES


@dataclass(frozen=True)
class BodyParameters:
    """A rigid body of the rig: mass [kg], principal inertias (Ixx, Iyy, Izz) about the CG
    [kg m^2], nominal CG height above the roller tops [m] (before the static sink)."""

    mass: float
    inertia: np.ndarray
    height: float


@dataclass(frozen=True)
class SpringParameters:
    """A suspension element between ``body0`` and ``body1`` at ``(x, y)`` [m] and the nominal
    attachment height [m] (before the static sink): stiffness and damping (x, y, z)."""

    name: str
    body0: str
    body1: str
    x: float
    y: float
    height: float
    stiffness: np.ndarray  # [N/m]
    damping: np.ndarray  # [N s/m]


@dataclass(frozen=True)
class RigParameters:
    """Every scaled value the rig model is built from (see the module docstring)."""

    gravity: float
    weight_offset_factor: float
    wheel_radius: float
    roller_radius: float
    half_wheelbase: float
    wheel_half_spacing: float
    band_half_spacing: float
    bodies: dict[str, BodyParameters]
    roller_axes: np.ndarray  # (2, 3): point of each roller axis at y = 0 [m]
    roller_inertia: float
    roller_weight: np.ndarray  # (3,) [N], pointing down
    roller_imbalance: tuple[RollerImbalance, RollerImbalance]
    springs: tuple[SpringParameters, ...]
    secondary_rotational_stiffness: np.ndarray  # (6, 6) anti-roll and yaw [N m/rad]
    traction_rod: tuple[float, float]  # stiffness [N/m], damping [N s/m]
    bump_stop: tuple[np.ndarray, np.ndarray, float] | None  # gap [m], force [N], height [m]
    restraint: tuple[np.ndarray, np.ndarray]  # (6, 6) stiffness and damping to ground
    factors: ParameterFactors

    def vertical_load(self, name: str) -> float:
        """Weight plus offset force of a vehicle body [N] (positive down)."""
        return self.bodies[name].mass * self.gravity * (1.0 + self.weight_offset_factor)


def parameter_factors(uncertainty: UncertaintyConfig) -> ParameterFactors:
    """The uncertainty factors the rig model draws for ``uncertainty``: per body
    (:data:`BODY_NAMES`) and per suspension element (:data:`ELEMENT_NAMES`); a pure function of
    the seed, the stds and the explicit factors, so a run's rig can be recorded without building
    the model."""
    return ParameterFactors.draw(uncertainty, list(BODY_NAMES), list(ELEMENT_NAMES))


def rig_parameters(config: RigModelConfig) -> RigParameters:
    """The scaled parameters of ``config`` (module docstring)."""
    veh, geo, sc = config.vehicle, config.vehicle.geometry, config.rig.scaling
    factors = parameter_factors(config.disturbances.uncertainty)
    L = sc.length
    f = config.model.weight_offset_factor
    wheel_radius = veh.wheelset.nominal_wheel_radius / L
    roller_radius = config.rig.roller.radius
    half_wheelbase = 0.5 * geo.bogie_wheelbase / L
    band_half_spacing = config.rig.roller.band_half_spacing
    gravity = config.model.gravity

    def body(b, mass_share: float, name: str, height: float) -> BodyParameters:
        inertia = mass_share * np.array([b.Ixx, b.Iyy, b.Izz]) / sc.inertia * factors.inertia[name]
        return BodyParameters(mass_share * b.mass / sc.mass * factors.mass[name], inertia, height)

    bodies = {
        "half_carbody": body(veh.carbody, 0.5, "half_carbody", veh.carbody.cg_height / L),
        "bogie": body(veh.bogie, 1.0, "bogie", veh.bogie.cg_height / L),
        "wheelset_front": body(veh.wheelset, 1.0, "wheelset_front", wheel_radius),
        "wheelset_rear": body(veh.wheelset, 1.0, "wheelset_rear", wheel_radius),
    }
    roller_axes = np.array([[half_wheelbase, 0.0, -roller_radius], [-half_wheelbase, 0.0, -roller_radius]])
    return RigParameters(
        gravity=gravity,
        weight_offset_factor=1.0 / sc.phi_L - 1.0 if f is None else f,
        wheel_radius=wheel_radius,
        roller_radius=roller_radius,
        half_wheelbase=half_wheelbase,
        wheel_half_spacing=geo.half_tape_circle_spacing / L,
        band_half_spacing=band_half_spacing,
        bodies=bodies,
        roller_axes=roller_axes,
        # + the roller motor's rotor with realistic devices (+ 0.0 otherwise: the same bits)
        roller_inertia=config.rig.roller.spin_inertia
        + (0.0 if config.devices.ideal else config.devices.roller.motor_inertia),
        roller_weight=np.array([0.0, 0.0, -config.rig.roller.mass * gravity]),
        roller_imbalance=tuple(
            RollerImbalance.from_config(imb, band_half_spacing)
            for imb in config.disturbances.roller_imbalance
        ),
        springs=_springs(config, factors, half_wheelbase),
        secondary_rotational_stiffness=_secondary_rotational(config, factors),
        traction_rod=(
            config.model.restraint.traction_rod_stiffness_full / sc.stiffness,
            config.model.restraint.traction_rod_damping_full / sc.damping,
        ),
        bump_stop=_bump_stop(config),
        restraint=_restraint(config, bodies["half_carbody"]),
        factors=factors,
    )


def _springs(
    config: RigModelConfig, factors: ParameterFactors, half_wheelbase: float
) -> tuple[SpringParameters, ...]:
    """Primary suspension, one element per axlebox at ``(+-a/2, +-b_p)``; secondary, one per
    bogie side at ``+-b_s``; nominal attachment heights of the vehicle."""
    veh, sc = config.vehicle, config.rig.scaling
    geo, ps, ss = veh.geometry, veh.primary_suspension, veh.secondary_suspension

    fk, fc = (
        {name: np.array([table[name][d] for d in DIRECTIONS]) for name in table}
        for table in (factors.stiffness, factors.damping)
    )

    b_p = geo.primary_half_lateral_spacing / sc.length
    b_s = geo.secondary_half_lateral_spacing / sc.length
    h_p = geo.primary_attachment_height / sc.length
    h_s = geo.secondary_attachment_height / sc.length
    k_p = np.array([ps.kx, ps.ky, ps.kz]) / sc.stiffness
    c_p = np.array([ps.cx, ps.cy, ps.cz]) / sc.damping
    k_s = np.array([ss.kx, ss.ky, ss.kz]) / sc.stiffness
    c_s = np.array([ss.cx, ss.cy, ss.cz]) / sc.damping
    places = (
        ("wheelset_front", half_wheelbase, b_p),
        ("wheelset_front", half_wheelbase, -b_p),
        ("wheelset_rear", -half_wheelbase, b_p),
        ("wheelset_rear", -half_wheelbase, -b_p),
    )
    springs = [
        SpringParameters(name, "bogie", ws, x, y, h_p, k_p * fk[name], c_p * fc[name])
        for name, (ws, x, y) in zip(PRIMARY_NAMES, places, strict=True)
    ]
    springs += [
        SpringParameters(name, "bogie", "half_carbody", 0.0, y, h_s, k_s * fk[name], c_s * fc[name])
        for name, y in zip(SECONDARY_NAMES, (b_s, -b_s), strict=True)
    ]
    return tuple(springs)


def _secondary_rotational(config: RigModelConfig, factors: ParameterFactors) -> np.ndarray:
    """Anti-roll and yaw stiffness of the secondary suspension [N m/rad] (6x6, joint frame).

    The two sides' springs make both, so each is scaled by the mean of the two sides' factors in
    the direction that carries it: roll by ``kz`` (the springs' vertical compression
    ``+-b_s phi``), yaw by ``kx`` (their longitudinal shear ``+-b_s psi``)."""
    ss, sc = config.vehicle.secondary_suspension, config.rig.scaling
    k_rot = np.diag([0.0, 0.0, 0.0, ss.anti_roll_stiffness, 0.0, ss.yaw_stiffness]) / sc.rotational_stiffness
    left, right = factors.stiffness["secondary_left"], factors.stiffness["secondary_right"]
    k_rot[3, 3] *= 0.5 * (left["z"] + right["z"])
    k_rot[5, 5] *= 0.5 * (left["x"] + right["x"])
    return k_rot


def _bump_stop(config: RigModelConfig) -> tuple[np.ndarray, np.ndarray, float] | None:
    """The lateral bogie-carbody bump stop table (gap [m], force [N], nominal height [m]), when
    ``model.nonlinear_suspension`` or the vehicle's ``bump_stops.enabled``."""
    stops, sc = config.vehicle.bump_stops, config.rig.scaling
    if not (config.model.nonlinear_suspension or stops.enabled):
        return None
    return (
        np.array(stops.displacement) / sc.length,
        np.array(stops.force) / sc.force,
        stops.height / sc.length,
    )


def _restraint(config: RigModelConfig, half_carbody: BodyParameters) -> tuple[np.ndarray, np.ndarray]:
    """Stiffness and damping (6x6) of the rig's hold on the half carbody: x, y, pitch and yaw
    at the configured natural frequencies (:class:`rollerrig.rig_model.config.RestraintConfig`)."""
    r = config.model.restraint
    kr = np.zeros((6, 6))
    cr = np.zeros((6, 6))
    m_cb, i_cb = half_carbody.mass, half_carbody.inertia
    for dof, f_hz, m in (
        (0, r.frequency_x, m_cb),
        (1, r.frequency_y, m_cb),
        (4, r.frequency_pitch, i_cb[1]),
        (5, r.frequency_yaw, i_cb[2]),
    ):
        kr[dof, dof] = m * (2.0 * math.pi * f_hz) ** 2
        cr[dof, dof] = 2.0 * r.damping_ratio * math.sqrt(kr[dof, dof] * m)
    return kr, cr


def rig_contact(config: RigModelConfig, params: RigParameters) -> RigContact:
    """The four wheel-roller pairs: the vehicle's wheel profile and the rig's roller band,
    scaled. As read, the wheel profile's y axis points away from the wheelset centre (flange at
    -y): that is the left wheel in our frames (wheel y = global +y); the right wheel and right
    band are mirror images (:mod:`rollerrig.rig_model.profiles`)."""
    phi = config.rig.scaling.phi_L
    wheel_left = build_profile(config.vehicle.wheel_profile, params.wheel_radius, phi, body="wheel")
    roller = build_profile(config.rig.roller.profile, params.roller_radius, phi, body="roller")
    model, f_contact, material = config.model, params.factors.contact, config.rig.material
    damping = DEFAULT_CONTACT_DAMPING if model.contact_damping is None else model.contact_damping
    min_speed = DEFAULT_MIN_ROLLING_SPEED if model.min_rolling_speed is None else model.min_rolling_speed
    material = material.model_copy(
        update={"youngs_modulus": material.youngs_modulus * f_contact["youngs_modulus"]}
    )
    return RigContact(
        wheel_left=wheel_left,
        wheel_right=Mirrored(wheel_left),
        roller_left=roller,
        roller_right=Mirrored(roller),
        material=material,
        mu=model.mu,
        damping=damping * f_contact["damping"],
        wheel_half_spacing=params.wheel_half_spacing,
        band_half_spacing=params.band_half_spacing,
        roller_axes=params.roller_axes,
        out_of_round=np.array(
            pack_rotors(config.disturbances.out_of_round, params.wheel_radius, params.roller_radius),
            dtype=float,
        ).reshape(-1, N_GEOMETRY),
        min_rolling_speed=min_speed,
        geometry_table=TableRange() if model.contact_geometry == "tabulated" else None,
    )
