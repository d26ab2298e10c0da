"""The four wheel-roller pairs of the rig in one compiled (numba) call; the checked public face is
:class:`rollerrig.rig_model.contact.rig_pairs.RigContact`.

:func:`rig_pairs` (:func:`pair_loads`, compiled without reference counting): from the body
states, per pair the wheel frame (:func:`wheel_frame`), the detection
(:func:`rollerrig.rig_model.contact.kernels.detection.detect_count`, or its tabulated form
:func:`rollerrig.rig_model.contact.kernels.tabulated.tabulated_count`; the rows in the detection's
scratch), the sort by ``y_w`` and the wrench (:func:`rollerrig.rig_model.contact.kernels.forces.wrench_into`)
of each contact, summed per pair, per wheelset and per roller into preallocated arrays.
"""

from __future__ import annotations

import sys

import numpy as np
from numba import njit

from rollerrig.rig_model import kernel_cache, profiles
from rollerrig.rig_model import out_of_round as out_of_round_geometry
from rollerrig.rig_model.contact.kernels import detection, forces, out_of_round, tabulated
from rollerrig.rig_model.contact.kernels.detection import (
    COL_CURVATURE_ROLLER,
    COL_CURVATURE_WHEEL,
    COL_NORMAL,
    COL_P_ROLLER,
    COL_P_WHEEL,
    COL_PENETRATION,
    COL_TANGENT_LAT,
    COL_TANGENT_LONG,
    COL_Y_W,
    wheel_frame,
)
from rollerrig.rig_model.contact.kernels.forces import N_WRENCH_OUT, WRENCH_OK, wrench_into
from rollerrig.rig_model.contact.kernels.out_of_round import deviate_contact
from rollerrig.rig_model.contact.kernels.tabulated import tabulated_count

Arr = np.ndarray

# ---------------------------------------------------------------------------------------------
# The four wheel-roller pairs of the rig in one call (rollerrig.rig_model.contact.rig_pairs.RigContact)
# ---------------------------------------------------------------------------------------------

#: Columns of a row of ``body_out`` of :func:`rig_pairs` (one row per wheelset / roller).
BODY_FORCE, BODY_TORQUE, BODY_ROLLER_FORCE, BODY_ROLLER_TORQUE = 0, 3, 6, 9
N_BODY_COLS = 10
#: Columns of a row of ``pair_out``: the sums of :class:`rollerrig.rig_model.contact.forces.PairWrench`.
PAIR_FORCE, PAIR_MOMENT_WHEEL, PAIR_MOMENT_ROLLER = 0, 3, 6
N_PAIR_COLS = 9
#: Parameters of :func:`rig_pairs` (``params``), in this order.
N_RIG_PARAMS = 9  # s, mu, damping, V_min, E*, G, nu, MIN_CURVATURE_RATIO, max_penetration
#: Status returned by :func:`rig_pairs`: all written; a pair has more contacts than
#: ``contact_out`` holds (``count_out`` then holds the numbers found); a wrench status was not
#: ``WRENCH_OK`` (the caller runs the reference path, which raises its error).
RIG_OK, RIG_CAPACITY, RIG_WRENCH_FAILED = 0, 1, 2
#: Status of :func:`pair_loads` alone: a pair has more contacts than the detection's scratch keeps
#: (``count_out`` holds the numbers found); :func:`rig_pairs` then runs it again on scratch with
#: more rows.
RIG_DETECTION_CAPACITY = 3

_RIG_PAIRS = ((0, 1), (0, -1), (1, 1), (1, -1))  # rig_contact.PAIRS


@njit(cache=True, error_model="numpy", _nrt=False)
def rig_pairs(
    position: Arr, rotation: Arr, velocity: Arr, angular_velocity: Arr, roller_speed: Arr,
    roller_angle: Arr,
    wheels: tuple, rollers: tuple, grids: tuple, pieces: tuple, bounds: tuple,
    band_origin: Arr, params: Arr, hertz_table: Arr, kalker_table: Arr, works: tuple, tables: tuple,
    geometry: Arr, body_out: Arr, pair_out: Arr, count_out: Arr, contact_out: Arr,
) -> int:  # fmt: skip
    """:func:`pair_loads`, run again on scratch with more rows (:func:`_pair_loads_grown`) when a
    pair has more contacts than the detection's scratch keeps (``RIG_DETECTION_CAPACITY``, never
    returned). Compiled without reference counting, so that the rig's evaluation calls it without
    counting its 50-odd arrays; the retry, which allocates, counts."""
    status = pair_loads(
        position, rotation, velocity, angular_velocity, roller_speed, roller_angle, wheels, rollers, grids,
        pieces, bounds, band_origin, params, hertz_table, kalker_table, works, tables, geometry, body_out,
        pair_out, count_out, contact_out,
    )  # fmt: skip
    if status == RIG_DETECTION_CAPACITY:
        status = _pair_loads_grown(
            position, rotation, velocity, angular_velocity, roller_speed, roller_angle, wheels, rollers,
            grids, pieces, bounds, band_origin, params, hertz_table, kalker_table, works, tables, geometry,
            body_out, pair_out, count_out, contact_out,
        )  # fmt: skip
    return status


@njit(cache=True, error_model="numpy", _nrt=True)  # explicit: a callee inherits an unset _nrt
def _pair_loads_grown(
    position: Arr, rotation: Arr, velocity: Arr, angular_velocity: Arr, roller_speed: Arr,
    roller_angle: Arr,
    wheels: tuple, rollers: tuple, grids: tuple, pieces: tuple, bounds: tuple,
    band_origin: Arr, params: Arr, hertz_table: Arr, kalker_table: Arr, works: tuple, tables: tuple,
    geometry: Arr, body_out: Arr, pair_out: Arr, count_out: Arr, contact_out: Arr,
) -> int:  # fmt: skip
    """:func:`pair_loads` on the detection scratch ``works`` (left, right) with contact rows of
    their own for twice the largest count of ``count_out``."""
    rows = 2 * int(count_out.max())
    grown = (detection.with_rows(works[0], rows), detection.with_rows(works[1], rows))
    return pair_loads(
        position, rotation, velocity, angular_velocity, roller_speed, roller_angle, wheels, rollers, grids,
        pieces, bounds, band_origin, params, hertz_table, kalker_table, grown, tables, geometry, body_out,
        pair_out, count_out, contact_out,
    )  # fmt: skip


@njit(cache=True, error_model="numpy", _nrt=False)
def pair_loads(
    position: Arr, rotation: Arr, velocity: Arr, angular_velocity: Arr, roller_speed: Arr,
    roller_angle: Arr,
    wheels: tuple, rollers: tuple, grids: tuple, pieces: tuple, bounds: tuple,
    band_origin: Arr, params: Arr, hertz_table: Arr, kalker_table: Arr, works: tuple, tables: tuple,
    geometry: Arr, body_out: Arr, pair_out: Arr, count_out: Arr, contact_out: Arr,
) -> int:  # fmt: skip
    """Contact loads of the four pairs from the body states (``RigContact.evaluate``, same
    operations in the same order): for pair ``k`` of ``(wheelset i, side)`` the wheel frame
    (:func:`wheel_frame`), the contacts of :func:`detect` sorted by ``y_w``
    (stable), the :func:`wrench_into` of each, their sums and the sums per body.

    States: axle centres ``position`` (2, 3), rotations (2, 3, 3), velocities (2, 3), global
    angular velocities (2, 3), roller spins (2,) [rad/s about +y], roller angles (2,) [rad
    about +y]. Profiles, grids and roller pieces: tuples ``(left, right)`` (index 0: side +1)
    of the packed arrays of :class:`rollerrig.rig_model.contact.ContactDetector`; ``band_origin`` (4, 3)
    the roller band frame origins per pair; ``params`` the ``N_RIG_PARAMS`` values (the last,
    ``params[8]``, the detection's bound on the nominal gap, 0 when all round); the Hertz and
    Kalker tables; ``works`` ``(left, right)`` scratch arrays of :func:`workspace` for the two wheel grids;
    ``tables`` ``(left, right)`` the geometry tables of
    :mod:`rollerrig.rig_model.contact.kernels.tabulated` (empty: the exact detection, as it is);
    ``geometry`` the out-of-round rotors (rows: front and rear wheelset, front and rear roller,
    :func:`rollerrig.rig_model.out_of_round.geometry`), or no rows when all are round: then the contacts
    are the detected ones as they are (the roller angles unused), else each detected contact
    goes through :func:`rollerrig.rig_model.contact.kernels.out_of_round.deviate_contact` before its wrench.

    Outputs (preallocated, overwritten): ``body_out`` (2, ``N_BODY_COLS``): per wheelset the
    force and the moment about the axle centre, per roller the force on it and its torque about
    +y; ``pair_out`` (4, ``N_PAIR_COLS``); ``count_out`` (4,) int64 contacts per pair;
    ``contact_out`` (4, capacity, ``N_WRENCH_OUT``) the :func:`wrench_into` rows, by ``y_w``.
    Returns ``RIG_OK``, ``RIG_CAPACITY``, ``RIG_WRENCH_FAILED`` or ``RIG_DETECTION_CAPACITY``
    (:func:`rig_pairs`). Compiled without reference counting: it returns no array."""
    half_spacing, mu, damping, min_speed = params[0], params[1], params[2], params[3]
    e_star, shear, nu, min_ratio, max_pen = params[4], params[5], params[6], params[7], params[8]
    capacity = contact_out.shape[1]
    body_out[:] = 0.0
    vectors = works[0][9]  # scratch of detection.workspace: no allocation per call
    r_wheel = vectors[0:3]
    origin, wheel_velocity, wheel_omega = vectors[3], vectors[4], vectors[5]
    roller_zero, roller_omega, contact_velocity = vectors[6], vectors[7], vectors[8]
    roller_zero[:] = 0.0
    roller_omega[:] = 0.0
    deviated = geometry.shape[0] != 0
    status = RIG_OK
    for k in range(4):
        i, side = _RIG_PAIRS[k]
        s = 0 if side == 1 else 1
        wheel_frame(rotation[i], r_wheel)
        yx, yy, yz = rotation[i, 0, 1], rotation[i, 1, 1], rotation[i, 2, 1]
        offset = side * half_spacing
        lx, ly, lz = yx * offset, yy * offset, yz * offset  # lever: axle centre -> wheel origin
        wx, wy, wz = angular_velocity[i, 0], angular_velocity[i, 1], angular_velocity[i, 2]
        for j in range(3):
            origin[j] = position[i, j] + (lx, ly, lz)[j] - band_origin[k, j]
            wheel_omega[j] = angular_velocity[i, j]
        wheel_velocity[0] = velocity[i, 0] + (wy * lz - wz * ly)
        wheel_velocity[1] = velocity[i, 1] + (wz * lx - wx * lz)
        wheel_velocity[2] = velocity[i, 2] + (wx * ly - wy * lx)
        roller_omega[1] = roller_speed[i]
        n = tabulated_count(
            r_wheel, origin, wheels[s], rollers[s], grids[s], pieces[s], bounds[s], max_pen, works[s],
            tables[s],
        )  # fmt: skip
        rows = works[s][7]
        count_out[k] = n
        if n > detection.capacity(rows):  # more contacts than the scratch keeps (rig_pairs)
            return RIG_DETECTION_CAPACITY
        if n > capacity:
            status = RIG_CAPACITY
        if status != RIG_OK:
            continue
        order = works[s][6]  # scratch: stable insertion sort by y_w
        for a in range(n):
            order[a] = a
        for a in range(1, n):
            b = a
            while b > 0 and rows[order[b - 1], COL_Y_W] > rows[order[b], COL_Y_W]:
                order[b - 1], order[b] = order[b], order[b - 1]
                b -= 1
        pf0 = pf1 = pf2 = pmw0 = pmw1 = pmw2 = pmr0 = pmr1 = pmr2 = 0.0
        for c in range(n):
            row = rows[order[c]]
            out = contact_out[k, c]
            v_wheel = wheel_velocity
            if deviated:
                spin = wx * yx + wy * yy + wz * yz
                rate = deviate_contact(
                    row, origin, rotation[i], roller_angle[i], spin, roller_speed[i],
                    geometry[i], geometry[2 + i],
                )  # fmt: skip
                for j in range(3):
                    contact_velocity[j] = wheel_velocity[j] - rate * row[COL_NORMAL + j]
                v_wheel = contact_velocity
            wrench_into(
                out, row[COL_P_WHEEL : COL_P_WHEEL + 3], row[COL_P_ROLLER : COL_P_ROLLER + 3],
                row[COL_NORMAL : COL_NORMAL + 3], row[COL_TANGENT_LONG : COL_TANGENT_LONG + 3],
                row[COL_TANGENT_LAT : COL_TANGENT_LAT + 3],
                origin, v_wheel, wheel_omega, roller_zero, roller_zero, roller_omega,
                row[COL_PENETRATION], row[COL_CURVATURE_WHEEL], row[COL_CURVATURE_WHEEL + 1],
                row[COL_CURVATURE_ROLLER], row[COL_CURVATURE_ROLLER + 1],
                mu, damping, min_speed, e_star, shear, nu, hertz_table, kalker_table, min_ratio,
            )  # fmt: skip
            if out[N_WRENCH_OUT - 1] != WRENCH_OK:
                status = RIG_WRENCH_FAILED
                break
            pf0 += out[0]
            pf1 += out[1]
            pf2 += out[2]
            pmw0 += out[3]
            pmw1 += out[4]
            pmw2 += out[5]
            pmr0 += out[6]
            pmr1 += out[7]
            pmr2 += out[8]
        if status != RIG_OK:
            continue
        pf = (pf0, pf1, pf2)
        pmw = (pmw0, pmw1, pmw2)
        pmr = (pmr0, pmr1, pmr2)
        for j in range(3):
            pair_out[k, PAIR_FORCE + j] = pf[j]
            pair_out[k, PAIR_MOMENT_WHEEL + j] = pmw[j]
            pair_out[k, PAIR_MOMENT_ROLLER + j] = pmr[j]
        # per body: wheelset moment about the axle centre = pair moment + lever x force
        fx, fy, fz = pf[0], pf[1], pf[2]
        body = body_out[i]
        body[BODY_FORCE] += fx
        body[BODY_FORCE + 1] += fy
        body[BODY_FORCE + 2] += fz
        body[BODY_TORQUE] += pmw[0] + (ly * fz - lz * fy)
        body[BODY_TORQUE + 1] += pmw[1] + (lz * fx - lx * fz)
        body[BODY_TORQUE + 2] += pmw[2] + (lx * fy - ly * fx)
        body[BODY_ROLLER_TORQUE] += pmr[1]
        body[BODY_ROLLER_FORCE] -= fx
        body[BODY_ROLLER_FORCE + 1] -= fy
        body[BODY_ROLLER_FORCE + 2] -= fz
    return status


# these kernels carry compiled code of the detection and force kernels (and the profile-kind
# constants): flush them whenever those sources change (rollerrig.rig_model.kernel_cache)
kernel_cache.flush_stale(
    sys.modules[__name__],
    [
        detection.__file__,
        tabulated.__file__,
        forces.__file__,
        profiles.__file__,
        out_of_round.__file__,
        out_of_round_geometry.__file__,
    ],  # fmt: skip
)
