"""The rig's one force object: the contact and motor loads as the generalized forces of one
``ObjectGenericODE2`` (``solver.rig_loads = "object"``, explicit solvers; issue 21, lever 2).

Seven load user functions cost Exudyn seven Python calls per evaluation of the state; one
``ObjectGenericODE2`` on the front and rear wheelset, the bogie and the two rollers costs one.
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
    into ``rotation``, and returns the system's ODE2 coordinates. :meth:`bind` gives the bogie's
    first ODE2 coordinate once the system is built and compiles (or loads) the kernel.
    """

    def __init__(
        self, evaluate_loads: Callable[[], np.ndarray], loads: np.ndarray, rotation: np.ndarray
    ) -> None:
        self._evaluate_loads, self._loads, self._rotation = evaluate_loads, loads, rotation
        self._generalized = np.zeros(rig_kernel.N_GENERALIZED)
        self._bogie_rotation = np.zeros((3, 3))
        self._bogie_index = -1
        self._generalize = rig_kernel.generalized_forces

    def bind(self, bogie_index: int, q: np.ndarray) -> None:
        """The bogie node's first ODE2 coordinate; one call with the coordinates ``q`` now (numba
        loads or compiles the kernel here, not in the first HIL period), then none through numba's
        type dispatch."""
        self._bogie_index = bogie_index
        self._generalize(q, bogie_index, self._rotation, self._loads, self._bogie_rotation, self._generalized)
        self._generalize = entry_point(rig_kernel.generalized_forces)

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
        the model reads the state as numpy arrays once."""
        q_all = self._evaluate_loads()
        self._generalize(
            q_all, self._bogie_index, self._rotation, self._loads, self._bogie_rotation, self._generalized
        )
        return self._generalized
