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
from rollerrig.rig_model.kernel_cache import entry_point

#: Exudyn's own threshold of its check for memory allocations during a solve
#: (``exudyn.solver.solverCheckMemoryAllocationsThreshold``, read when the module is imported).
EXUDYN_ALLOCATION_THRESHOLD = exudyn.solver.solverCheckMemoryAllocationsThreshold
#: Allocations of the object's returned vector per solver step, at most (measured: 8 per RK44
#: step of 4 stages, 128027 in 16000 steps; DOPRI5 has 7 stages).
ALLOCATIONS_PER_STEP = 14


class ForceObject:
    """The force user function ``f(mbs, t, item, q, q_t)`` of the rig's one force object.

    ``evaluate_loads()`` evaluates every load of the configuration Exudyn evaluates now into
    ``loads`` (layout of :mod:`rollerrig.rig_model.exudyn_rig.kernel`), the wheelset rotations
    into ``rotation``, and returns the system's ODE2 coordinates and velocities. :meth:`bind` gives
    the bodies' coordinates and the springs the object carries once the system is built, and
    compiles (or loads) the kernel.
    """

    def __init__(
        self,
        evaluate_loads: Callable[[], tuple[np.ndarray, np.ndarray]],
        loads: np.ndarray,
        rotation: np.ndarray,
    ) -> None:
        self._evaluate_loads, self._loads, self._rotation = evaluate_loads, loads, rotation
        self._generalized = np.zeros(rig_kernel.N_GENERALIZED)
        self._rotations = np.zeros((4, 3, 3))
        self._nodes = np.full(4, -1, dtype=np.int64)
        self._reference = np.zeros((4, 3))
        self._springs = _spring_tables(
            np.zeros((0, spring_kernel.N_SPRING_COLS)), np.zeros((0, spring_kernel.N_RIGID_COLS))
        )
        self._generalize = rig_kernel.generalized_forces

    def bind(
        self, nodes: np.ndarray, reference: np.ndarray, cartesian: np.ndarray, rigid: np.ndarray,
        q: np.ndarray, v: np.ndarray,
    ) -> None:  # fmt: skip
        """The first ODE2 coordinate of the front and rear wheelset, the bogie and the half carbody
        (int64; -1 for the carbody when the object does not hold it, nor the springs), their
        reference positions (4, 3) [m], the Cartesian and rigid-body spring tables the object
        computes (:mod:`rollerrig.rig_model.exudyn_rig.spring_kernel`; no rows: none); one call
        with the state ``q``, ``v`` now (numba loads or compiles the kernel here, not in the first
        HIL period), then none through numba's type dispatch."""
        self._nodes[:], self._reference[:] = nodes, reference
        self._springs = _spring_tables(cartesian, rigid)
        size = rig_kernel.N_GENERALIZED_SPRINGS if nodes[3] >= 0 else rig_kernel.N_GENERALIZED
        self._generalized = np.zeros(size)
        self._call(q, v)
        self._generalize = entry_point(rig_kernel.generalized_forces)

    def _call(self, q: np.ndarray, v: np.ndarray) -> None:
        self._generalize(
            q, v, self._nodes, self._reference, self._rotation, self._loads, self._springs, self._rotations,
            self._generalized,
        )  # fmt: skip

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
        the model reads the state as numpy arrays once (two state reads, about as cheap as
        converting the lists)."""
        self._call(*self._evaluate_loads())
        return self._generalized


def _spring_tables(cartesian: np.ndarray, rigid: np.ndarray) -> tuple:
    """The ``springs`` argument of :func:`rollerrig.rig_model.exudyn_rig.kernel.generalized_forces`:
    both tables and the rigid-body springs' scratch."""
    return (
        np.ascontiguousarray(cartesian, dtype=float), np.ascontiguousarray(rigid, dtype=float),
        np.zeros((5, 3, 3)), np.zeros((5, 9)),
    )  # fmt: skip


def object_bodies(
    system: ExudynRig, equilibrium: Equilibrium
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """What :meth:`ForceObject.bind` needs of the built ``system``: the first ODE2 coordinate of
    each body slot of :mod:`rollerrig.rig_model.exudyn_rig.spring_kernel` (front and rear wheelset,
    bogie, half carbody), their reference positions (``equilibrium``'s) and the tables of the
    springs the object computes (:attr:`rollerrig.rig_model.exudyn_rig.builder.ExudynRig.object_springs`,
    ``object_rigid_springs``)."""
    k = spring_kernel
    names = (*WHEELSET_NAMES, "bogie", "half_carbody")
    slot = {name: i for i, name in enumerate(names)} | {"ground": k.SLOT_GROUND}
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
    return nodes, reference, cartesian, rigid
