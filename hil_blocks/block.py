"""The interface every HIL block follows (Simulink discrete-block discipline, PathSim's blocks).

A block is a small class built from its config section and the sample time ``dt``. It owns its
state and has these methods:

* ``step(u)`` takes one input dataclass ``u`` (the block's ``...Input``) and returns one output
  dataclass (its ``...Output``): first the outputs from the current state and the input (direct
  feedthrough where the block has it), then the state update to the next sample. Each block's
  docstring says which of its outputs react to the input only one tick later.
* ``step_values(...)``: the same step on plain floats, the input record's fields as arguments
  and the output record's fields returned as a tuple in their order (``step`` wraps it; the
  filters' ``step_all`` takes one sequence per field). :meth:`rollerrig.hil_blocks.diagram.HilDiagram.tick`
  calls it, so a tick builds no records: a slotted dataclass costs about 0.15 us, a tuple
  0.03 us, and a tick would build some 40.
* ``reset()`` puts the state back to its initial value.

Live changes (adhesion level, filter on/off, torque demand scale) are public methods of the block
that owns the parameter (``RailAdhesion.set_mu``, ``MultiStateFilter.set_enabled``,
``TorqueRamp.set_scale`` ...), never writes into a block from outside.

The maths of a block's step is a module-level plain function on floats and :data:`Floats` /
:data:`MutableFloats` (``wheelset_step``, ``controller_step`` ...) that ``step_values`` calls
with the block's ``params`` and ``state``: the compiled tick (:mod:`rollerrig.compiled_tick`)
calls the same functions (``docs/architecture.md``, "The two faces of a block"). The wiring of the blocks
is :mod:`rollerrig.hil_blocks.diagram`. Inputs and outputs are ``dataclass(slots=True)`` records of plain
floats; treat them as values.
"""

from __future__ import annotations

from collections.abc import MutableSequence, Sequence
from typing import Protocol, TypeVar

import numpy as np

Floats = Sequence[float] | np.ndarray
"""The parameters of a block's plain step function (:mod:`rollerrig.compiled_tick`): a tuple of
floats in the interpreted tick (fast to index), a float64 array in the compiled one."""
MutableFloats = MutableSequence[float] | np.ndarray
"""The state (or the live parameters) of a block's plain step function, updated in place: a list
of floats owned by the block, or the row of an array the compiled tick shares with it."""

In = TypeVar("In", contravariant=True)
Out = TypeVar("Out", covariant=True)


class Block(Protocol[In, Out]):
    """A discrete block of the HIL diagram (module docstring)."""

    def reset(self) -> None:
        """Back to the initial state."""

    def step(self, u: In) -> Out:
        """Outputs of this sample from the state and ``u``, then the state update (the same as
        ``Out(*self.step_values(*fields of u))``)."""


def require_positive(block: str, **values: float) -> None:
    """Check a block's constructor arguments: each of ``values`` must satisfy ``value > 0``
    (NaN does not); the first that does not raises ``ValueError("<block>: <name> must be > 0,
    got <value>")``, in the order given."""
    for name, value in values.items():
        if not value > 0.0:
            raise ValueError(f"{block}: {name} must be > 0, got {value!r}")
