"""Out-of-round wheels and rollers in the contact, compiled (numba); the geometry is
:mod:`rollerrig.rig_model.out_of_round` (its :func:`radius_deviation`, compiled here).

:func:`deviate_contact`: one detected contact row (columns ``COL_*`` of
:mod:`rollerrig.rig_model.contact.kernels.detection`, nominal surfaces of revolution) becomes the contact of
the out-of-round surfaces. With ``dr_w`` the wheel's radius deviation at the contact point and
``dr_r`` the roller's (``n`` the contact normal, from the roller into the wheel):

* the penetration ``p_n`` (< 0 in overlap) becomes ``p_n - (dr_w + dr_r)``: the normal approach,
  hence the Hertz force of eq. (13);
* the wheel point moves by ``-dr_w n`` and the roller point by ``+dr_r n`` (each surface grows
  outwards), so the contact point (their mid point) and with it the rolling radii of the
  creepages and the lever arms of the force follow the deviated surfaces;
* the curvatures (the Hertz shape of eq. (13)) stay those of the nominal surfaces, as in a
  moving-irregularity model (a Hertz spring of the nominal radii, the out-of-roundness as a
  displacement input between wheel and rail): the polar curve ``R + dr(psi)`` has the
  rolling-direction curvature ``1/R - (dr + dr'')/R^2``, which at a haversine flat's centre is
  negative (concave, outside a Hertz contact) for any flat of the published sizes
  (``dr'' = d/2 (2 pi R/L)^2``);
* the approach rate ``d(dr_w + dr_r)/dt = dr_w' Omega_w + dr_r' Omega_r`` is returned: the caller
  subtracts ``rate n`` from the wheel velocity, which adds it to the approach speed of eq. (13)'s
  damping and leaves the tangential velocities (``n`` is normal to both tangents) unchanged.

Contact angles: the wheel's ``psi_w = atan2(z_b, x_b)`` of the contact point in the wheelset's
body frame (spin included), the roller's ``atan2(z, x) + theta_r`` (its band frame does not turn,
the roller turns by ``theta_r`` about +y).
"""

from __future__ import annotations

import math
import sys

import numpy as np
from numba import njit

from rollerrig.rig_model import kernel_cache, out_of_round
from rollerrig.rig_model.contact.kernels.detection import (
    COL_NORMAL,
    COL_P_ROLLER,
    COL_P_WHEEL,
    COL_PENETRATION,
)

Arr = np.ndarray

#: :func:`rollerrig.rig_model.out_of_round.radius_deviation`, compiled.
radius_deviation = njit(cache=True, error_model="numpy")(out_of_round.radius_deviation)


@njit(cache=True, error_model="numpy", _nrt=False)
def deviate_contact(
    row: Arr, wheel_origin: Arr, rotation: Arr, roller_angle: float, wheel_spin: float, roller_spin: float,
    wheel_geometry: Arr, roller_geometry: Arr,
) -> float:  # fmt: skip
    """Turn the detected ``row`` (overwritten) into the contact of the deviated surfaces (module
    docstring) and return the approach rate [m/s]. ``wheel_origin`` (3,) the wheel-frame origin
    in the row's frame, ``rotation`` (3, 3) the wheelset's (body -> global, spin included),
    ``roller_angle`` [rad], ``wheel_spin`` and ``roller_spin`` [rad/s] about the axle and +y,
    the packed rotors ``wheel_geometry`` and ``roller_geometry``
    (:func:`rollerrig.rig_model.out_of_round.geometry`)."""
    dx = row[COL_P_WHEEL] - wheel_origin[0]
    dy = row[COL_P_WHEEL + 1] - wheel_origin[1]
    dz = row[COL_P_WHEEL + 2] - wheel_origin[2]
    xb = rotation[0, 0] * dx + rotation[1, 0] * dy + rotation[2, 0] * dz
    zb = rotation[0, 2] * dx + rotation[1, 2] * dy + rotation[2, 2] * dz
    psi_w = math.atan2(zb, xb)
    psi_r = math.atan2(row[COL_P_ROLLER + 2], row[COL_P_ROLLER]) + roller_angle
    dr_w, d1_w = radius_deviation(wheel_geometry, psi_w)
    dr_r, d1_r = radius_deviation(roller_geometry, psi_r)
    row[COL_PENETRATION] -= dr_w + dr_r
    for j in range(3):
        n = row[COL_NORMAL + j]
        row[COL_P_WHEEL + j] -= dr_w * n
        row[COL_P_ROLLER + j] += dr_r * n
    return d1_w * wheel_spin + d1_r * roller_spin


# compiled code of the geometry module: flush when it changes (rollerrig.rig_model.kernel_cache)
kernel_cache.flush_stale(sys.modules[__name__], [out_of_round.__file__])
