"""Out-of-round wheels and rollers: the radius deviation of a rotor's surface, locked to its angle.

One rotor's deviation (:class:`rollerrig.rig_model.config.OutOfRoundConfig`) is packed once into
:data:`N_GEOMETRY` floats (:func:`geometry`); :func:`radius_deviation` gives the deviation
``dr(psi)`` [m, scaled] of the surface at the angle ``psi`` [rad] of the rotor frame (0 = +x,
pi/2 = +z) and its derivative in ``psi``: a polygon, an eccentricity and a haversine
flat (formulae and sources: the config's docstring and ``docs/disturbances.md``). Plain math, so
that the same function runs interpreted in the 2D rig (:mod:`rollerrig.rig_model.virtual_rig`) and compiled
in the 3D contact (:mod:`rollerrig.rig_model.contact.kernels.out_of_round`).

Where the deviation acts: in the contact, never as an added load. With ``dr_w`` of the wheel and
``dr_r`` of the roller at the contact point, the normal approach grows by ``dr_w + dr_r`` (the
Hertz force) and the rolling radii by ``dr_w`` and ``dr_r`` (the creepage and the lever arms of
the contact force). Angles of the contact point (wheel and roller turning about +y by their
angles ``theta``; a rotor-frame angle ``psi`` is seen at the global angle ``psi - theta`` in the
x-z plane): a wheel on top of its roller touches it at its bottom, ``psi_w = theta_w - pi/2``, the
roller at its top, ``psi_r = theta_r + pi/2`` (:func:`wheel_contact_angle`,
:func:`roller_contact_angle`; the 3D contact takes the angle of the actual contact point).
"""

from __future__ import annotations

import math
from collections.abc import Sequence

from rollerrig.rig_model.config import OutOfRoundConfig, OutOfRoundSetConfig

__all__ = [
    "N_GEOMETRY",
    "geometry",
    "max_deviation_sum",
    "pack_rotors",
    "radius_deviation",
    "roller_contact_angle",
    "wheel_contact_angle",
]

#: Floats of one packed rotor (:func:`geometry`), in this order.
N_GEOMETRY = 8
G_AMPLITUDE, G_ORDER, G_PHASE, G_ECCENTRICITY, G_ECCENTRICITY_PHASE = 0, 1, 2, 3, 4
G_FLAT_DEPTH, G_FLAT_HALF_ANGLE, G_FLAT_PHASE = 5, 6, 7


def geometry(config: OutOfRoundConfig, radius_scaled: float) -> tuple[float, ...]:
    """The :data:`N_GEOMETRY` floats of one rotor of nominal radius ``radius_scaled`` [m]: the
    flat's length becomes its half angle ``flat_length / (2 radius)`` [rad]. Raises ValueError
    for a flat longer than the circumference."""
    half_angle = config.flat_length / (2.0 * radius_scaled)
    if half_angle >= math.pi:
        raise ValueError(
            f"out_of_round: flat_length = {config.flat_length} m exceeds the circumference of a "
            f"rotor of radius {radius_scaled} m"
        )
    return (
        config.polygon_amplitude, float(config.polygon_order), config.polygon_phase,
        config.eccentricity, config.eccentricity_phase,
        config.flat_depth, half_angle, config.flat_phase,
    )  # fmt: skip


def pack_rotors(
    config: OutOfRoundSetConfig, wheel_radius_scaled: float, roller_radius_scaled: float
) -> list[tuple[float, ...]]:
    """The packed front and rear wheelset, then front and rear roller of the MDM rig (the rows
    of :class:`rollerrig.rig_model.contact.RigContact`'s ``out_of_round``); empty when all are round."""
    if not config.active:
        return []
    return [geometry(w, wheel_radius_scaled) for w in config.wheelset] + [
        geometry(r, roller_radius_scaled) for r in config.roller
    ]


def max_deviation_sum(rows: Sequence[Sequence[float]]) -> float:
    """Largest ``dr_w + dr_r`` [m] over the two wheelset-roller pairs of :func:`pack_rotors`'
    rows, bounded by the polygon amplitudes and eccentricities (a flat only lowers the surface)."""
    bump = [row[G_AMPLITUDE] + row[G_ECCENTRICITY] for row in rows]
    return max(bump[0] + bump[2], bump[1] + bump[3])


def radius_deviation(g: Sequence[float], psi: float) -> tuple[float, float]:
    """``(dr [m], d dr / d psi [m/rad])`` of the packed rotor ``g``
    at its angle ``psi`` [rad], eqs. (D1)-(D2) of ``docs/disturbances.md``: the polygon
    ``A cos(n (psi - phase))``, the eccentricity ``e cos(psi - phase_e)`` and the haversine
    flat ``-d/2 (1 + cos(pi u / alpha))`` for ``|u| < alpha`` (``u = psi - phase_f`` wrapped to
    ``[-pi, pi)``, ``alpha`` the half angle; ``= -d/2 (1 - cos(2 pi s / L))`` with
    ``s = R (u + alpha)``, ``L = 2 R alpha``)."""
    amplitude, order = g[G_AMPLITUDE], g[G_ORDER]
    u = order * (psi - g[G_PHASE])
    c, s = math.cos(u), math.sin(u)
    dr = amplitude * c
    d1 = -amplitude * order * s
    e = g[G_ECCENTRICITY]
    u = psi - g[G_ECCENTRICITY_PHASE]
    c, s = math.cos(u), math.sin(u)
    dr += e * c
    d1 -= e * s
    depth, half = g[G_FLAT_DEPTH], g[G_FLAT_HALF_ANGLE]
    if depth > 0.0:
        u = (psi - g[G_FLAT_PHASE] + math.pi) % (2.0 * math.pi) - math.pi
        if abs(u) < half:
            k = math.pi / half
            c, s = math.cos(k * u), math.sin(k * u)
            dr -= 0.5 * depth * (1.0 + c)
            d1 += 0.5 * depth * k * s
    return dr, d1


def wheel_contact_angle(theta_wheel: float) -> float:
    """Rotor-frame angle [rad] of the bottom of a wheel turned by ``theta_wheel`` about +y."""
    return theta_wheel - 0.5 * math.pi


def roller_contact_angle(theta_roller: float) -> float:
    """Rotor-frame angle [rad] of the top of a roller turned by ``theta_roller`` about +y."""
    return theta_roller + 0.5 * math.pi
