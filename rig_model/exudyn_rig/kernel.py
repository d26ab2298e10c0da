"""The rig's loads for one solver evaluation of the state, in one compiled call (paper 3.1.1-3.1.2).

:func:`rig_evaluate` takes the Exudyn ODE2 coordinates ``q`` and velocities ``v`` of the rig and
gives everything the loads, the sensors and the truth need: the wheelset poses and motions (the
rotation matrix of each rotation-vector node by Rodrigues' formula, the convention of Exudyn's
RotVecLG node; ``q_t`` of the rotational part is the local angular velocity), the four
wheel-roller pairs (:func:`rollerrig.rig_model.contact.kernels.pairs.rig_pairs`), the seven load vectors of
the model (contact force and torque plus the bogie motor torque on each wheelset, the motor's
reaction on the bogie, each roller's coordinate load: contact torque, motor torque and the
gravity torque of its eccentric masses) and the support reaction of each roller
(:func:`rollerrig.rig_model.sensors.support_reaction`: ``m_e a_e - F_contact - m g``).

Layout of the small arrays (the model packs them once,
:class:`rollerrig.rig_model.exudyn_rig.model.RigModel`, with the others in the one structure of
:mod:`.evaluation_buffers`):

* ``index`` int64: first ODE2 coordinate of the front and the rear wheelset node, then of the
  front and the rear roller coordinate;
* ``rig`` float64: ``ws_ref`` (2 x 3, the wheelsets' reference positions), roller inertia,
  gravity, roller weight (z component, negative), then per roller the total unbalance
  ``(U_x, U_z)`` [kg m] at angle 0 (:class:`rollerrig.rig_model.exudyn_rig.disturbances.RollerImbalance`);
* ``torques``: bogie motor torque front, rear (about each axle), roller torque front, rear
  (about +y) [N m, scaled];
* ``state`` out (2, 14): per wheelset position (3), velocity (3), global angular velocity (3),
  spin speed about the axle (1), then roller angle, roller speed, (unused) x 2;
  ``rotation`` out (2, 3, 3);
* ``loads`` out (:data:`N_LOADS`): wheelset force front (3), torque front (3), force rear (3),
  torque rear (3), bogie torque (3), roller load front, rear;
* ``support`` out (2, 3): force of each roller support on its roller [N];
* ``health`` out (3,): 1 if every coordinate and velocity is finite (else 0), the largest
  velocity coordinate magnitude, the largest wheelset lateral displacement [m] (the model's
  divergence guard).
"""

from __future__ import annotations

import math
import sys

import numpy as np
from numba import njit

from rollerrig.rig_model import kernel_cache, out_of_round, profiles
from rollerrig.rig_model.contact.kernels import detection as detection_kernel
from rollerrig.rig_model.contact.kernels import forces as force_kernel
from rollerrig.rig_model.contact.kernels import out_of_round as out_of_round_kernel
from rollerrig.rig_model.contact.kernels import pairs as pairs_kernel
from rollerrig.rig_model.contact.kernels import tabulated as tabulated_kernel
from rollerrig.rig_model.exudyn_rig import evaluation_buffers, rotation_kernel, spring_kernel
from rollerrig.rig_model.exudyn_rig.evaluation_buffers import EvaluationBuffers
from rollerrig.rig_model.exudyn_rig.rotation_kernel import rotation_from_vector

#: Values in the loads output: 2 x (force, torque) + bogie torque + 2 roller loads.
N_LOADS = 17
#: Generalized forces of the one force object (:func:`generalized_forces`): 3 nodes x 6 + 2 rollers,
#: and with the springs in it the half carbody's 6 after them.
N_GENERALIZED = 20
N_GENERALIZED_SPRINGS = 26
LOAD_FORCE = (0, 6)  # offsets of the wheelset forces
LOAD_TORQUE = (3, 9)  # offsets of the wheelset torques
LOAD_BOGIE = 12
LOAD_ROLLER = (15, 16)
#: Columns of the per-wheelset ``state`` output.
STATE_POSITION, STATE_VELOCITY, STATE_OMEGA, STATE_SPIN, STATE_ROLLER_ANGLE, STATE_ROLLER_SPEED = (
    0,
    3,
    6,
    9,
    10,
    11,
)
N_STATE_COLS = 14
#: Values of ``rig`` before the per-roller unbalances.
RIG_INERTIA, RIG_GRAVITY, RIG_WEIGHT = 6, 7, 8
RIG_UNBALANCE = 9


@njit(cache=True, error_model="numpy")
def rig_evaluate(q: np.ndarray, v: np.ndarray, compute_contact: bool, buffers: EvaluationBuffers) -> int:
    """State, contact (when ``compute_contact``; otherwise the contact outputs of the previous
    call are kept, for the same state), loads and support reactions (module docstring), and the
    generalized forces of the rig's one force object (:func:`generalized_forces`), from the state
    ``(q, v)`` into ``buffers`` (:mod:`.evaluation_buffers`: one object, so that a call from Python
    unboxes one pointer instead of 51 arrays). Its fields: ``index``, ``rig``, ``torques`` (module
    docstring); ``contact``, the tuple of the constant arguments of
    :func:`rollerrig.rig_model.contact.kernels.pairs.rig_pairs` (profiles, grids, pieces, gap bounds, band
    origins, parameters, Hertz and Kalker tables, scratch, out-of-round geometry; the roller angles of
    ``state`` feed the latter); the outputs ``state``, ``rotation``, ``body``, ``pairs``, ``count``,
    ``values`` (``rig_pairs``'s), ``loads``, ``support``, ``health``; ``force_object``: the
    arguments of :func:`generalized_forces` beyond the state and the loads, ``(nodes, reference,
    springs, rotations, out)``, an ``out`` of size 0: no force object (one call: a second kernel call
    would cost the unboxing of its arrays again). Returns the status of ``rig_pairs`` (``RIG_OK``
    when ``compute_contact`` is False)."""
    b = buffers
    index, rig, torques, contact, state, rotation = b.index, b.rig, b.torques, b.contact, b.state, b.rotation
    body, pair_out, count_out, contact_out = b.body, b.pairs, b.count, b.values
    loads, support, health, force_object = b.loads, b.support, b.health, b.force_object
    wheels, rollers, grids, pieces, bounds, band, params, hertz, kalker, works, tables, geometry = contact
    finite, v_max = 1.0, 0.0
    for j in range(q.size):
        if not (math.isfinite(q[j]) and math.isfinite(v[j])):
            finite = 0.0
        elif abs(v[j]) > v_max:
            v_max = abs(v[j])
    health[0], health[1] = finite, v_max
    health[2] = max(abs(q[index[0] + 1] + rig[1]), abs(q[index[1] + 1] + rig[4]))
    for i in range(2):
        k = index[i]
        rotation_from_vector(q[k + 3], q[k + 4], q[k + 5], rotation[i])
        r = rotation[i]
        wx, wy, wz = v[k + 3], v[k + 4], v[k + 5]  # local angular velocity
        for j in range(3):
            state[i, STATE_POSITION + j] = rig[3 * i + j] + q[k + j]
            state[i, STATE_VELOCITY + j] = v[k + j]
            state[i, STATE_OMEGA + j] = r[j, 0] * wx + r[j, 1] * wy + r[j, 2] * wz
        state[i, STATE_SPIN] = wy
        state[i, STATE_ROLLER_ANGLE] = q[index[2 + i]]
        state[i, STATE_ROLLER_SPEED] = v[index[2 + i]]
    status = pairs_kernel.RIG_OK
    if compute_contact:
        status = pairs_kernel.rig_pairs(
            state[:, STATE_POSITION : STATE_POSITION + 3], rotation,
            state[:, STATE_VELOCITY : STATE_VELOCITY + 3], state[:, STATE_OMEGA : STATE_OMEGA + 3],
            state[:, STATE_ROLLER_SPEED], state[:, STATE_ROLLER_ANGLE], wheels, rollers, grids,
            pieces, bounds, band, params, hertz, kalker, works, tables, geometry, body, pair_out, count_out,
            contact_out,
        )  # fmt: skip
    inertia, gravity, weight_z = rig[RIG_INERTIA], rig[RIG_GRAVITY], rig[RIG_WEIGHT]
    for j in range(3):
        loads[LOAD_BOGIE + j] = 0.0
    for i in range(2):
        motor = torques[i]
        f, t = LOAD_FORCE[i], LOAD_TORQUE[i]
        for j in range(3):
            axle = rotation[i, j, 1]
            loads[f + j] = body[i, pairs_kernel.BODY_FORCE + j]
            loads[t + j] = body[i, pairs_kernel.BODY_TORQUE + j] + motor * axle
            loads[LOAD_BOGIE + j] -= motor * axle
        # roller i: eccentric masses rotated by its angle, gravity torque and inertial force
        theta, omega = state[i, STATE_ROLLER_ANGLE], state[i, STATE_ROLLER_SPEED]
        ux0, uz0 = rig[RIG_UNBALANCE + 2 * i], rig[RIG_UNBALANCE + 2 * i + 1]
        c, s = math.cos(theta), math.sin(theta)
        ux, uz = c * ux0 + s * uz0, -s * ux0 + c * uz0
        roller_load = body[i, pairs_kernel.BODY_ROLLER_TORQUE] + torques[2 + i] + ux * gravity
        loads[LOAD_ROLLER[i]] = roller_load
        alpha = roller_load / inertia
        support[i, 0] = -(omega * omega) * ux + alpha * uz - body[i, pairs_kernel.BODY_ROLLER_FORCE]
        support[i, 1] = -body[i, pairs_kernel.BODY_ROLLER_FORCE + 1]
        support[i, 2] = (
            -(omega * omega) * uz - alpha * ux - body[i, pairs_kernel.BODY_ROLLER_FORCE + 2] - weight_z
        )
    nodes, reference, springs, rotations, generalized = force_object
    if generalized.size != 0:
        generalized_forces(q, v, nodes, reference, rotation, loads, springs, rotations, generalized)
    return status


@njit(cache=True, error_model="numpy", _nrt=False)
def generalized_forces(
    q: np.ndarray, v: np.ndarray, nodes: np.ndarray, reference: np.ndarray, rotation: np.ndarray,
    loads: np.ndarray, springs: tuple, rotations: np.ndarray, out: np.ndarray,
) -> None:  # fmt: skip
    """The loads of :func:`rig_evaluate` and the spring-dampers of ``springs`` as the generalized
    forces ``out`` of the rig's one force object (``ObjectGenericODE2`` on the nodes front
    wheelset, rear wheelset, bogie: displacement and rotation vector each; front roller, rear
    roller: their angle; with springs also the half carbody: :data:`N_GENERALIZED_SPRINGS` values,
    else :data:`N_GENERALIZED`). A rotation-vector (Lie group) node takes the torque in its body
    frame, ``A^T tau``, with ``A`` from its rotation vector (the wheelsets': ``rotation``; the
    bogie's and the carbody's from ``q``, into the scratch ``rotations`` (4, 3, 3)); the forces and
    the roller loads as they are. ``nodes`` (4,) int64: the first ODE2 coordinate of the front and
    rear wheelset, the bogie and the carbody (-1: the object holds neither the carbody nor
    springs); ``reference`` (4, 3): their reference positions [m];
    ``springs``: the Cartesian and the rigid-body spring tables and the latter's scratch
    (:mod:`rollerrig.rig_model.exudyn_rig.spring_kernel`; tables without rows: no springs)."""
    cartesian, rigid, frames, vectors = springs
    bogie = nodes[2]
    scratch = rotations[2]
    for i in range(2):
        f, t = LOAD_FORCE[i], LOAD_TORQUE[i]
        r = rotation[i]
        for j in range(3):
            out[6 * i + j] = loads[f + j]
            out[6 * i + 3 + j] = r[0, j] * loads[t] + r[1, j] * loads[t + 1] + r[2, j] * loads[t + 2]
    rotation_from_vector(q[bogie + 3], q[bogie + 4], q[bogie + 5], scratch)
    b = LOAD_BOGIE
    for j in range(3):
        out[12 + j] = 0.0
        out[15 + j] = scratch[0, j] * loads[b] + scratch[1, j] * loads[b + 1] + scratch[2, j] * loads[b + 2]
    out[18], out[19] = loads[LOAD_ROLLER[0]], loads[LOAD_ROLLER[1]]
    carbody = nodes[3]
    if carbody < 0:
        return
    rotation_from_vector(q[carbody + 3], q[carbody + 4], q[carbody + 5], rotations[3])
    for i in range(2):
        for j in range(3):
            for c in range(3):
                rotations[i, j, c] = rotation[i, j, c]
    for j in range(20, N_GENERALIZED_SPRINGS):
        out[j] = 0.0
    spring_kernel.add_spring_forces(q, v, nodes, reference, rotations, cartesian, out)
    spring_kernel.add_rigid_spring_forces(q, v, nodes, reference, rotations, rigid, frames, vectors, out)


# rig_evaluate carries compiled code of the contact kernels (and the profile constants they use) in
# its own cache entry: flush it whenever those sources change (rollerrig.rig_model.kernel_cache).
kernel_cache.flush_stale(
    sys.modules[__name__],
    [
        detection_kernel.__file__,
        tabulated_kernel.__file__,
        force_kernel.__file__,
        pairs_kernel.__file__,
        profiles.__file__,
        out_of_round_kernel.__file__,
        out_of_round.__file__,
        spring_kernel.__file__,
        rotation_kernel.__file__,
        evaluation_buffers.__file__,
    ],  # fmt: skip
)
