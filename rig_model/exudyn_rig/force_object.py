"""The rig's one force object: the contact and motor loads, and the linear spring-dampers
(``solver.springs = "object"``), as the generalized forces of one ``ObjectGenericODE2``
(``solver.rig_loads = "object"``, explicit solvers; issue 21, lever 2).

Seven load user functions cost Exudyn seven Python calls per evaluation of the state; one
``ObjectGenericODE2`` on the front and rear wheelset, the bogie and the two rollers (and, with
the springs, the half carbody) costs one, and the springs in it save Exudyn's connectors.
:class:`ForceObject` is its force user function: it has the model evaluate every load of the
configuration Exudyn evaluates (the compiled :func:`rollerrig.rig_model.exudyn_rig.kernel.rig_evaluate`)
and returns them as generalized forces (:func:`rollerrig.rig_model.exudyn_rig.kernel.generalized_forces`:
the torques in the body frame, ``A^T tau``, as a rotation-vector node takes them).
"""

from __future__ import annotations

from collections.abc import Callable

import exudyn.solver
import numpy as np

from rollerrig.rig_model.exudyn_rig import kernel as rig_kernel
from rollerrig.rig_model.exudyn_rig import spring_kernel
from rollerrig.rig_model.exudyn_rig.builder import ExudynRig
from rollerrig.rig_model.exudyn_rig.equilibrium import Equilibrium
from rollerrig.rig_model.exudyn_rig.parameters import WHEELSET_NAMES

#: Exudyn's own threshold of its check for memory allocations during a solve
#: (``exudyn.solver.solverCheckMemoryAllocationsThreshold``, read when the module is imported).
EXUDYN_ALLOCATION_THRESHOLD = exudyn.solver.solverCheckMemoryAllocationsThreshold
#: Allocations of the object's returned vector per solver step, at most (measured: 8 per RK44
#: step of 4 stages, 128027 in 16000 steps; DOPRI5 has 7 stages).
ALLOCATIONS_PER_STEP = 14


class ForceObject:
    """The force user function ``f(mbs, t, item, q, q_t)`` of the rig's one force object.

    ``evaluate_loads()`` evaluates every load of the configuration Exudyn evaluates now, and with
    them the object's generalized forces into the array :meth:`bind` gives once the system is
    built (:func:`rollerrig.rig_model.exudyn_rig.kernel.rig_evaluate`, the same compiled call).
    """

    def __init__(self, evaluate_loads: Callable[[], None]) -> None:
        self._evaluate_loads = evaluate_loads
        self._generalized = np.zeros(rig_kernel.N_GENERALIZED)

    def bind(self, generalized: np.ndarray) -> None:
        """The array the model's evaluation fills with the generalized forces (its size: the
        object's coordinates)."""
        self._generalized = generalized

    @staticmethod
    def expect_allocations(steps: int) -> None:
        """Before a solve of ``steps`` steps: Exudyn copies the vector each call returns into a
        new vector of its own and, after the solve, warns about "a large amount of memory
        allocations" beyond a fixed count. Those allocations are this object's by design (the
        object is still the cheaper path, docs/scenarios.md), so the count is raised by what it
        makes; any other allocation still trips the check."""
        exudyn.solver.solverCheckMemoryAllocationsThreshold = (
            EXUDYN_ALLOCATION_THRESHOLD + ALLOCATIONS_PER_STEP * steps
        )

    def __call__(self, mbs: object, t: float, item: int, q: list, q_t: list) -> np.ndarray:
        """Exudyn's call: its arguments (Python lists of the object's coordinates) are not used,
        the model evaluates the whole state through views of Exudyn's vectors."""
        self._evaluate_loads()
        return self._generalized


def object_arguments(system: ExudynRig, equilibrium: Equilibrium, with_object: bool) -> tuple:
    """The ``force_object`` argument of :func:`rollerrig.rig_model.exudyn_rig.kernel.rig_evaluate`
    for the built ``system``: the first ODE2 coordinate of each body slot of
    :mod:`rollerrig.rig_model.exudyn_rig.spring_kernel` (front and rear wheelset, bogie, half
    carbody: -1 unless the object holds it), their reference positions (``equilibrium``'s), the
    tables of the springs the object computes
    (:attr:`rollerrig.rig_model.exudyn_rig.builder.ExudynRig.object_springs`,
    ``object_rigid_springs``) with their scratch, the rotations' scratch and the generalized forces
    (size 0 ``without_object``: none computed)."""
    k = spring_kernel
    front, rear = WHEELSET_NAMES
    slot = {front: k.SLOT_FRONT_WHEELSET, rear: k.SLOT_REAR_WHEELSET, "bogie": k.SLOT_BOGIE}
    slot |= {"half_carbody": k.SLOT_CARBODY}
    names = sorted(slot, key=slot.__getitem__)  # in slot order
    slot["ground"] = k.SLOT_GROUND
    carbody = system.carbody_ode2 if system.springs_in_object else -1
    nodes = np.array([*system.wheelset_ode2, system.bogie_ode2, carbody], dtype=np.int64)
    reference = np.array([equilibrium.positions[n] for n in names], dtype=float)
    cartesian = np.zeros((len(system.object_springs), k.N_SPRING_COLS))
    for row, spring in zip(cartesian, system.object_springs, strict=True):
        row[k.COL_SLOT0], row[k.COL_SLOT1] = (slot[b] for b in spring.bodies)
        row[k.COL_POINT0 : k.COL_POINT0 + 3], row[k.COL_POINT1 : k.COL_POINT1 + 3] = spring.local_positions
        row[k.COL_STIFFNESS : k.COL_STIFFNESS + 3] = spring.stiffness
        row[k.COL_DAMPING : k.COL_DAMPING + 3] = spring.damping
        row[k.COL_OFFSET : k.COL_OFFSET + 3] = spring.offset
    rigid = np.zeros((len(system.object_rigid_springs), k.N_RIGID_COLS))
    for row, spring in zip(rigid, system.object_rigid_springs, strict=True):
        row[k.COL_R_SLOT0], row[k.COL_R_SLOT1] = (slot[b] for b in spring.bodies)
        row[k.COL_R_POINT0 : k.COL_R_POINT0 + 3] = spring.local_positions[0]
        row[k.COL_R_POINT1 : k.COL_R_POINT1 + 3] = spring.local_positions[1]
        row[k.COL_R_STIFFNESS : k.COL_R_STIFFNESS + 36] = spring.stiffness.ravel()
        row[k.COL_R_DAMPING : k.COL_R_DAMPING + 36] = spring.damping.ravel()
        row[k.COL_R_OFFSET : k.COL_R_OFFSET + 6] = spring.offset
    size = rig_kernel.N_GENERALIZED_SPRINGS if system.springs_in_object else rig_kernel.N_GENERALIZED
    springs = (cartesian, rigid, np.zeros((5, 3, 3)), np.zeros((5, 9)))
    return nodes, reference, springs, np.zeros((4, 3, 3)), np.zeros(size if with_object else 0)
