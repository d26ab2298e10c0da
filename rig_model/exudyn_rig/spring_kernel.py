"""The rig's linear Cartesian spring-dampers as a compiled (numba) kernel of its one force object
(paper 3.1.1: the primary suspension per axlebox, the secondary per bogie side, the traction rod;
``solver.springs = "object"``, issue 21).

Each element is Exudyn's ``ObjectConnectorCartesianSpringDamper`` between two points of two rigid
bodies, the formula of Exudyn's connector: with the points ``p_0``, ``p_1`` (global) and their
velocities ``v_0``, ``v_1``, the force

    f = k * (p_1 - p_0 - offset) + d * (v_1 - v_0)    (component by component, global frame)

acts on body 0 and ``-f`` on body 1. A point ``b`` (body frame) of a body with position ``x``,
rotation ``A`` and local angular velocity ``w`` (a rotation-vector node) is at ``x + A b`` and
moves at ``v + A (w x b)``; a force ``F`` there is the generalized force ``F`` on the node's
displacement and the body-frame torque ``b x (A^T F)`` on its rotation vector
(``tests/test_springs.py`` holds the whole system's right-hand side against Exudyn's connectors).

Table (``springs``, one row per element, :data:`N_SPRING_COLS` values): body slots 0 and 1
(:data:`SLOT_FRONT_WHEELSET` ...), the points in their body frames ``b_0`` (3), ``b_1`` (3),
the stiffness (3) [N/m], the damping (3) [N s/m] and the offset (3) [m].
"""

from __future__ import annotations

import numpy as np
from numba import njit

#: Body slots of the force object's rigid bodies: where their six generalized forces sit in its
#: vector (:func:`rollerrig.rig_model.exudyn_rig.kernel.generalized_forces`).
SLOT_FRONT_WHEELSET, SLOT_REAR_WHEELSET, SLOT_BOGIE, SLOT_CARBODY = 0, 1, 2, 3
SLOT_OFFSET = (0, 6, 12, 20)
#: Columns of a row of the spring table (module docstring).
COL_SLOT0, COL_SLOT1, COL_POINT0, COL_POINT1, COL_STIFFNESS, COL_DAMPING, COL_OFFSET = 0, 1, 2, 5, 8, 11, 14
N_SPRING_COLS = 17


@njit(cache=True, error_model="numpy")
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


@njit(cache=True, error_model="numpy")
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
