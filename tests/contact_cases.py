"""Shared cases of the contact tests: the default rig profiles, a flat-topped tabulated roller
and the placement of a wheel on a roller with a prescribed overlap (independent of the detection
under test: a dense sample of the two surfaces)."""

from __future__ import annotations

import numpy as np

from rollerrig.rig_model.base.rig import load_rig
from rollerrig.rig_model.base.vehicle import load_vehicle
from rollerrig.rig_model.profiles import (
    CircularCrown,
    Cone,
    Cylinder,
    Profile,
    TabulatedProfile,
    build_profile,
)

RIG = load_rig("rigs/mdm_1to5.toml")
VEHICLE = load_vehicle("vehicles/manchester_wagon.toml")
PHI = RIG.scale.phi_L
R_WHEEL = VEHICLE.wheelset.nominal_wheel_radius / PHI
R_ROLLER = RIG.roller.radius
WHEEL = build_profile(VEHICLE.wheel_profile, R_WHEEL, PHI, "wheel")
ROLLER = build_profile(RIG.roller.profile, R_ROLLER, PHI, "roller")
#: lateral position of the wheel frame in the band frame when the wheelset is centred [m]
CENTRED_Y = VEHICLE.geometry.half_tape_circle_spacing / PHI - RIG.roller.band_half_spacing

_Y_FLAT = np.linspace(-0.01, 0.01, 201)
#: tabulated roller: flat (cylindrical) centre |y| < 3 mm, shoulders of radius 20 mm
FLAT_TOP_ROLLER = TabulatedProfile(
    _Y_FLAT,
    np.where(
        np.abs(_Y_FLAT) < 0.003, R_ROLLER, R_ROLLER - 0.02 + np.sqrt(0.02**2 - (np.abs(_Y_FLAT) - 0.003) ** 2)
    ),
)


#: analytic and synthetic wheel-roller pairs by name, each exercising one kind of roller piece:
#: a curved roller (``y_r`` from ``r'^-1``), a straight one (``y_r`` from the axis point), a
#: coned one, and a spline of straight and curved pieces
ANALYTIC_PAIRS: dict[str, tuple[Profile, Profile]] = {
    "cone-on-crown": (Cone(R_WHEEL, 0.05), CircularCrown(R_ROLLER, 0.06)),
    "crown-on-cylinder": (CircularCrown(R_WHEEL, 0.05), Cylinder(R_ROLLER)),
    "crown-on-cone": (CircularCrown(R_WHEEL, 0.08), Cone(R_ROLLER, -0.02)),
    "crown-on-flat-top-spline": (CircularCrown(R_WHEEL, 0.05), FLAT_TOP_ROLLER),
}


def place(
    wheel: Profile, roller: Profile, R: np.ndarray, x: float, y: float, overlap: float, samples: int = 800
) -> np.ndarray:
    """Wheel-frame origin for which the deepest vertical overlap of a dense sample (``samples``
    points across the wheel, 9 around it) is ``overlap``."""
    origin = np.array([x, y, R_WHEEL + R_ROLLER])
    X, Y = np.meshgrid(np.linspace(-2e-3, 2e-3, 9), np.linspace(wheel.y_min, wheel.y_max, samples))
    X = X - wheel.w(Y) * R[2, 0]  # around the wheel's lowest point in the roller frame
    P = origin[:, None] + R @ np.stack([X.ravel(), Y.ravel(), -np.sqrt(wheel.w(Y) ** 2 - X**2).ravel()])
    over = (P[1] > roller.y_min) & (P[1] < roller.y_max)
    gap = P[2, over] - np.sqrt(roller.w(P[1, over]) ** 2 - P[0, over] ** 2)
    origin[2] -= gap.min() + overlap
    return origin
