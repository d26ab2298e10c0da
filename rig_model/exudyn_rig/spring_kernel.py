"""The rig's linear spring-dampers as a compiled (numba) kernel of its one force object (paper
3.1.1: the primary suspension per axlebox, the secondary per bogie side with its rotational
stiffness, the traction rod, the rig's restraint of the half carbody; ``solver.springs =
"object"``, issue 21).

Each element has the formula of the Exudyn connector it stands for.

* ``CartesianSpringDamper`` (:func:`add_spring_forces`) between two points of two rigid bodies:
  with the points ``p_0``, ``p_1`` (global) and their velocities ``v_0``, ``v_1``, the force
  ``f = k * (p_1 - p_0 - offset) + d * (v_1 - v_0)`` (component by component, global frame)
  acts on body 0 and ``-f`` on body 1.
* ``RigidBodySpringDamper`` in the intrinsic formulation that ``CreateRigidBodySpringDamper``
  makes (:func:`add_rigid_spring_forces`): 6x6 stiffness and damping on the SE(3) logarithm of
  the relative pose, evaluated and applied in the mid frame.

A point ``b`` (body frame) of a body with position ``x``, rotation ``A`` and local angular
velocity ``w`` (a rotation-vector node) is at ``x + A b`` and moves at ``v + A (w x b)``; a
force ``F`` at a point ``x + r`` and a torque ``M`` (global) are the generalized force ``F`` on
the node's displacement and the body-frame torque ``A^T (r x F + M)`` on its rotation vector.
``tests/test_springs.py`` holds the whole system's right-hand side against Exudyn's connectors.

Tables, one row per element: Cartesian (:data:`N_SPRING_COLS` values): body slots 0 and 1
(:data:`SLOT_FRONT_WHEELSET` ...), the points in their body frames ``b_0`` (3), ``b_1`` (3),
the stiffness (3) [N/m], the damping (3) [N s/m] and the offset (3) [m]; rigid-body
(:data:`N_RIGID_COLS`): body slots (0 may be :data:`SLOT_GROUND`, whose point is global), the
points (3 + 3), the stiffness and the damping (6 x 6 each, row-major) and the offset (6).
"""

from __future__ import annotations

import math
import sys

import numpy as np
from numba import njit

from rollerrig.rig_model import kernel_cache
from rollerrig.rig_model.exudyn_rig import rotation_kernel
from rollerrig.rig_model.exudyn_rig.rotation_kernel import rotation_from_vector

#: Body slots of the force object's rigid bodies: where their six generalized forces sit in its
#: vector (:func:`rollerrig.rig_model.exudyn_rig.kernel.generalized_forces`).
SLOT_FRONT_WHEELSET, SLOT_REAR_WHEELSET, SLOT_BOGIE, SLOT_CARBODY = 0, 1, 2, 3
SLOT_OFFSET = (0, 6, 12, 20)
#: Columns of a row of the spring table (module docstring).
COL_SLOT0, COL_SLOT1, COL_POINT0, COL_POINT1, COL_STIFFNESS, COL_DAMPING, COL_OFFSET = 0, 1, 2, 5, 8, 11, 14
N_SPRING_COLS = 17
#: Columns of a row of the rigid-body spring table (module docstring); slot -1 is the ground.
COL_R_SLOT0, COL_R_SLOT1, COL_R_POINT0, COL_R_POINT1 = 0, 1, 2, 5
COL_R_STIFFNESS, COL_R_DAMPING, COL_R_OFFSET = 8, 44, 80
N_RIGID_COLS = 86
SLOT_GROUND = -1


@njit(cache=True, error_model="numpy", inline="always")
def _body_point(
    q: np.ndarray, v: np.ndarray, k: int, reference: np.ndarray, rotation: np.ndarray, b: np.ndarray
) -> tuple[float, float, float, float, float, float]:
    """Position and velocity (global) of the point ``b`` (body frame) of the body whose node's
    first ODE2 coordinate is ``k``."""
    wx, wy, wz = v[k + 3], v[k + 4], v[k + 5]  # local angular velocity
    cx, cy, cz = wy * b[2] - wz * b[1], wz * b[0] - wx * b[2], wx * b[1] - wy * b[0]  # w x b
    r = rotation
    ax = r[0, 0] * b[0] + r[0, 1] * b[1] + r[0, 2] * b[2]
    ay = r[1, 0] * b[0] + r[1, 1] * b[1] + r[1, 2] * b[2]
    az = r[2, 0] * b[0] + r[2, 1] * b[1] + r[2, 2] * b[2]
    px, py, pz = reference[0] + q[k] + ax, reference[1] + q[k + 1] + ay, reference[2] + q[k + 2] + az
    ux = v[k] + r[0, 0] * cx + r[0, 1] * cy + r[0, 2] * cz
    uy = v[k + 1] + r[1, 0] * cx + r[1, 1] * cy + r[1, 2] * cz
    uz = v[k + 2] + r[2, 0] * cx + r[2, 1] * cy + r[2, 2] * cz
    return px, py, pz, ux, uy, uz


@njit(cache=True, error_model="numpy", inline="always")
def _apply(
    out: np.ndarray, slot: int, rotation: np.ndarray, b: np.ndarray, fx: float, fy: float, fz: float
) -> None:
    """Add the force ``(fx, fy, fz)`` (global) at the point ``b`` (body frame) of the body in
    ``slot`` to its generalized forces in ``out``: the force and the body-frame torque
    ``b x (A^T f)``."""
    o = SLOT_OFFSET[slot]
    r = rotation
    lx = r[0, 0] * fx + r[1, 0] * fy + r[2, 0] * fz  # A^T f
    ly = r[0, 1] * fx + r[1, 1] * fy + r[2, 1] * fz
    lz = r[0, 2] * fx + r[1, 2] * fy + r[2, 2] * fz
    out[o] += fx
    out[o + 1] += fy
    out[o + 2] += fz
    out[o + 3] += b[1] * lz - b[2] * ly
    out[o + 4] += b[2] * lx - b[0] * lz
    out[o + 5] += b[0] * ly - b[1] * lx


@njit(cache=True, error_model="numpy")
def add_spring_forces(
    q: np.ndarray, v: np.ndarray, nodes: np.ndarray, reference: np.ndarray, rotations: np.ndarray,
    springs: np.ndarray, out: np.ndarray,
) -> None:  # fmt: skip
    """Add the generalized forces of every spring of the table ``springs`` (module docstring) to
    ``out`` (the force object's vector). ``nodes`` (4,) int64: the first ODE2 coordinate of the
    body in each slot; ``reference`` (4, 3): their reference positions [m]; ``rotations`` (4, 3, 3):
    their rotation matrices at ``q``."""
    for s in range(springs.shape[0]):
        row = springs[s]
        i, j = int(row[COL_SLOT0]), int(row[COL_SLOT1])
        b0, b1 = row[COL_POINT0 : COL_POINT0 + 3], row[COL_POINT1 : COL_POINT1 + 3]
        p0x, p0y, p0z, u0x, u0y, u0z = _body_point(q, v, nodes[i], reference[i], rotations[i], b0)
        p1x, p1y, p1z, u1x, u1y, u1z = _body_point(q, v, nodes[j], reference[j], rotations[j], b1)
        k, d, off = COL_STIFFNESS, COL_DAMPING, COL_OFFSET
        fx = row[k] * (p1x - p0x - row[off]) + row[d] * (u1x - u0x)
        fy = row[k + 1] * (p1y - p0y - row[off + 1]) + row[d + 1] * (u1y - u0y)
        fz = row[k + 2] * (p1z - p0z - row[off + 2]) + row[d + 2] * (u1z - u0z)
        _apply(out, i, rotations[i], b0, fx, fy, fz)
        _apply(out, j, rotations[j], b1, -fx, -fy, -fz)


@njit(cache=True, error_model="numpy", inline="always")
def _rotation_vector(r: np.ndarray) -> tuple[float, float, float]:
    """The rotation vector of the rotation matrix ``r`` (the matrix logarithm, through its Euler
    parameters by Shepperd's branches, as Exudyn's ``LogSO3``: angle ``2 atan2(|e|, e_0)``)."""
    trace = r[0, 0] + r[1, 1] + r[2, 2]
    if trace > 0.0:
        s = 2.0 * math.sqrt(1.0 + trace)
        e0, e1, e2, e3 = 0.25 * s, (r[2, 1] - r[1, 2]) / s, (r[0, 2] - r[2, 0]) / s, (r[1, 0] - r[0, 1]) / s
    elif r[0, 0] > r[1, 1] and r[0, 0] > r[2, 2]:
        s = 2.0 * math.sqrt(1.0 + r[0, 0] - r[1, 1] - r[2, 2])
        e0, e1, e2, e3 = (r[2, 1] - r[1, 2]) / s, 0.25 * s, (r[0, 1] + r[1, 0]) / s, (r[0, 2] + r[2, 0]) / s
    elif r[1, 1] > r[2, 2]:
        s = 2.0 * math.sqrt(1.0 + r[1, 1] - r[0, 0] - r[2, 2])
        e0, e1, e2, e3 = (r[0, 2] - r[2, 0]) / s, (r[0, 1] + r[1, 0]) / s, 0.25 * s, (r[1, 2] + r[2, 1]) / s
    else:
        s = 2.0 * math.sqrt(1.0 + r[2, 2] - r[0, 0] - r[1, 1])
        e0, e1, e2, e3 = (r[1, 0] - r[0, 1]) / s, (r[0, 2] + r[2, 0]) / s, (r[1, 2] + r[2, 1]) / s, 0.25 * s
    norm = math.sqrt(e1 * e1 + e2 * e2 + e3 * e3)
    if norm == 0.0:
        return 0.0, 0.0, 0.0
    scale = 2.0 * math.atan2(norm, e0) / norm
    return scale * e1, scale * e2, scale * e3


@njit(cache=True, error_model="numpy", inline="always")
def _log_translation(ox: float, oy: float, oz: float, d: np.ndarray, out: np.ndarray) -> None:
    """``out = T^-T(Omega) d``: the translation of the SE(3) logarithm, with Exudyn's inverse
    tangent operator of the SO(3) exponential ``T^-1 = beta I + skew(Omega / 2) + c Omega Omega^T``
    (``TExpSO3Inv``, with its series up to 0.02 rad)."""
    phi2 = ox * ox + oy * oy + oz * oz
    phi = math.sqrt(phi2)
    if phi <= 0.02:
        c = 1.0 / 12.0 + phi2 / 720.0 + phi2 * phi2 / 30240.0
        beta = 1.0 - c * phi2
    else:
        half = 0.5 * phi
        beta = half * math.cos(half) / math.sin(half)
        c = (1.0 - beta) / phi2
    dot = c * (ox * d[0] + oy * d[1] + oz * d[2])
    out[0] = beta * d[0] - 0.5 * (oy * d[2] - oz * d[1]) + dot * ox
    out[1] = beta * d[1] - 0.5 * (oz * d[0] - ox * d[2]) + dot * oy
    out[2] = beta * d[2] - 0.5 * (ox * d[1] - oy * d[0]) + dot * oz


@njit(cache=True, error_model="numpy", inline="always")
def _marker(
    q: np.ndarray, v: np.ndarray, nodes: np.ndarray, reference: np.ndarray, rotations: np.ndarray,
    slot: int, b: np.ndarray, rotation: np.ndarray, motion: np.ndarray,
) -> None:  # fmt: skip
    """The rotation (into ``rotation``), and the position, velocity and global angular velocity
    of the point ``b`` (into ``motion`` (9,)) of the body in ``slot``; slot -1 is the ground
    (``b`` global, at rest)."""
    if slot < 0:
        for i in range(3):
            for j in range(3):
                rotation[i, j] = 1.0 if i == j else 0.0
            motion[i], motion[3 + i], motion[6 + i] = b[i], 0.0, 0.0
        return
    k, r = nodes[slot], rotations[slot]
    for i in range(3):
        for j in range(3):
            rotation[i, j] = r[i, j]
    px, py, pz, ux, uy, uz = _body_point(q, v, k, reference[slot], r, b)
    motion[0], motion[1], motion[2], motion[3], motion[4], motion[5] = px, py, pz, ux, uy, uz
    for i in range(3):
        motion[6 + i] = r[i, 0] * v[k + 3] + r[i, 1] * v[k + 4] + r[i, 2] * v[k + 5]


@njit(cache=True, error_model="numpy", inline="always")
def _transposed_times(a: np.ndarray, x: np.ndarray, y: np.ndarray, out: np.ndarray) -> None:
    """``out = a^T (x - y)`` for a (3, 3) and 3-vectors."""
    for c in range(3):
        out[c] = a[0, c] * (x[0] - y[0]) + a[1, c] * (x[1] - y[1]) + a[2, c] * (x[2] - y[2])


@njit(cache=True, error_model="numpy")
def add_rigid_spring_forces(
    q: np.ndarray, v: np.ndarray, nodes: np.ndarray, reference: np.ndarray, rotations: np.ndarray,
    rigid: np.ndarray, frames: np.ndarray, vectors: np.ndarray, out: np.ndarray,
) -> None:  # fmt: skip
    """Add the generalized forces of every rigid-body spring-damper of the table ``rigid`` to
    ``out``: Exudyn's ``RigidBodySpringDamper`` in its intrinsic formulation (the one Exudyn's
    ``CreateRigidBodySpringDamper`` makes). With the marker rotations ``A_0``, ``A_1``, points
    ``p_0``, ``p_1``, the relative rotation vector ``Omega = log(A_0^T A_1)`` and the mid frame
    ``A_m = A_0 exp(Omega / 2)``: the displacement ``u = (T^-T(Omega) A_0^T (p_1 - p_0), Omega)``
    (the SE(3) logarithm), its rate ``(A_m^T (v_1 - v_0), A_m^T (w_1 - w_0))``, the wrench
    ``(f, m) = K (u - offset) + D rate`` in the mid frame; ``A_m f`` and the torque ``A_m m`` act on
    body 0 at ``p_0 + A_m u_t / 2`` and their opposites on body 1 at ``p_1 - A_m u_t / 2``.
    ``frames`` (5, 3, 3) and ``vectors`` (5, 9) are scratch; the other arguments as
    :func:`add_spring_forces`."""
    a0, a1, mid, half, relative = frames[0], frames[1], frames[2], frames[3], frames[4]
    motion0, motion1, u, rate, work = vectors[0], vectors[1], vectors[2], vectors[3], vectors[4]
    for s in range(rigid.shape[0]):
        row = rigid[s]
        i, j = int(row[COL_R_SLOT0]), int(row[COL_R_SLOT1])
        b0, b1 = row[COL_R_POINT0 : COL_R_POINT0 + 3], row[COL_R_POINT1 : COL_R_POINT1 + 3]
        _marker(q, v, nodes, reference, rotations, i, b0, a0, motion0)
        _marker(q, v, nodes, reference, rotations, j, b1, a1, motion1)
        _product(a0, a1, True, relative)
        ox, oy, oz = _rotation_vector(relative)
        rotation_from_vector(0.5 * ox, 0.5 * oy, 0.5 * oz, half)
        _product(a0, half, False, mid)
        _transposed_times(a0, motion1[0:3], motion0[0:3], work[0:3])
        _log_translation(ox, oy, oz, work[0:3], u[0:3])
        u[3], u[4], u[5] = ox, oy, oz
        _transposed_times(mid, motion1[3:6], motion0[3:6], rate[0:3])
        _transposed_times(mid, motion1[6:9], motion0[6:9], rate[3:6])
        stiffness = row[COL_R_STIFFNESS : COL_R_STIFFNESS + 36]
        damping = row[COL_R_DAMPING : COL_R_DAMPING + 36]
        offset = row[COL_R_OFFSET : COL_R_OFFSET + 6]
        for a in range(6):
            total = 0.0
            for b in range(6):
                total += stiffness[6 * a + b] * (u[b] - offset[b]) + damping[6 * a + b] * rate[b]
            work[3 + a] = total
        fx, fy, fz = _rotated(mid, work[3:6])
        mx, my, mz = _rotated(mid, work[6:9])
        sx, sy, sz = _rotated(mid, u[0:3])  # A_m u_t
        shift, wrench = (0.5 * sx, 0.5 * sy, 0.5 * sz), (fx, fy, fz, mx, my, mz)
        _apply_wrench(out, q, nodes, reference, rotations, i, motion0, 1.0, shift, wrench)
        _apply_wrench(out, q, nodes, reference, rotations, j, motion1, -1.0, shift, wrench)


@njit(cache=True, error_model="numpy", inline="always")
def _apply_wrench(
    out: np.ndarray, q: np.ndarray, nodes: np.ndarray, reference: np.ndarray, rotations: np.ndarray,
    slot: int, motion: np.ndarray, sign: float, half_shift: tuple, wrench: tuple,
) -> None:  # fmt: skip
    """Add ``sign`` times the ``wrench`` (force and torque, global) to the generalized forces of
    the body in ``slot`` (none for the ground), the force acting at its marker point (``motion``'s
    position) moved by ``sign`` times ``half_shift``."""
    if slot < 0:
        return
    fx, fy, fz, mx, my, mz = wrench
    k, r = nodes[slot], rotations[slot]
    # from the body's centre to where the force acts (global)
    lx = motion[0] + sign * half_shift[0] - (reference[slot, 0] + q[k])
    ly = motion[1] + sign * half_shift[1] - (reference[slot, 1] + q[k + 1])
    lz = motion[2] + sign * half_shift[2] - (reference[slot, 2] + q[k + 2])
    tx = sign * (ly * fz - lz * fy + mx)
    ty = sign * (lz * fx - lx * fz + my)
    tz = sign * (lx * fy - ly * fx + mz)
    o = SLOT_OFFSET[slot]
    out[o] += sign * fx
    out[o + 1] += sign * fy
    out[o + 2] += sign * fz
    out[o + 3] += r[0, 0] * tx + r[1, 0] * ty + r[2, 0] * tz  # A^T tau
    out[o + 4] += r[0, 1] * tx + r[1, 1] * ty + r[2, 1] * tz
    out[o + 5] += r[0, 2] * tx + r[1, 2] * ty + r[2, 2] * tz


@njit(cache=True, error_model="numpy", inline="always")
def _product(a: np.ndarray, b: np.ndarray, transpose_a: bool, out: np.ndarray) -> None:
    """``out = a b`` (or ``a^T b``) for (3, 3) matrices."""
    for r in range(3):
        for c in range(3):
            if transpose_a:
                out[r, c] = a[0, r] * b[0, c] + a[1, r] * b[1, c] + a[2, r] * b[2, c]
            else:
                out[r, c] = a[r, 0] * b[0, c] + a[r, 1] * b[1, c] + a[r, 2] * b[2, c]


@njit(cache=True, error_model="numpy", inline="always")
def _rotated(a: np.ndarray, x: np.ndarray) -> tuple[float, float, float]:
    """``a x`` for a (3, 3) and a 3-vector."""
    return (
        a[0, 0] * x[0] + a[0, 1] * x[1] + a[0, 2] * x[2],
        a[1, 0] * x[0] + a[1, 1] * x[1] + a[1, 2] * x[2],
        a[2, 0] * x[0] + a[2, 1] * x[1] + a[2, 2] * x[2],
    )


# add_rigid_spring_forces calls the rotation kernel: flush this module's cache when it changes
kernel_cache.flush_stale(sys.modules[__name__], [rotation_kernel.__file__])
