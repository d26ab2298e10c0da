"""Every array of the rig's compiled evaluation but the state, as one numba ``StructRef``
(:func:`rollerrig.rig_model.exudyn_rig.kernel.rig_evaluate`; issue 21, "fewer arrays per call").

A call from Python into a compiled function unboxes each of its array arguments, nested tuples
included: for the 51 arrays of the evaluation (the profiles, grids, tables and scratch of the four
contact pairs, the outputs, the force object's tables) that was about 3.7 us of every one of its
8000 calls per simulated second (docs/scenarios.md, "The Python-numba boundary"). A ``StructRef``
holds them as one object whose unboxing reads one pointer. The arrays are not copied: the
structure refers to the same buffers the model reads and writes.

:func:`evaluation_buffers` builds it through a cached constructor (a ``StructRefProxy``'s own
constructor compiles anew in every process). With ``NUMBA_DISABLE_JIT=1`` (the interpreted
reference) it is a plain namespace of the same names, which the interpreted kernel reads alike.
"""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np
from numba import config, njit, types
from numba.experimental import structref

#: The fields, in the constructor's order (what each holds: :mod:`.kernel`'s docstring).
FIELDS = (
    "index", "rig", "torques", "contact", "state", "rotation", "body", "pairs", "count", "values",
    "loads", "support", "health", "force_object",
)  # fmt: skip


@structref.register
class EvaluationBuffersType(types.StructRef):
    """The numba type of :class:`EvaluationBuffers` (its field types: those of the arrays)."""

    def preprocess_fields(self, fields: tuple) -> tuple:
        return tuple((name, types.unliteral(typ)) for name, typ in fields)


class EvaluationBuffers(structref.StructRefProxy):
    """The Python face of the structure (built by :func:`evaluation_buffers`; read only in
    compiled code: the model keeps its own references to the arrays)."""


structref.define_proxy(EvaluationBuffers, EvaluationBuffersType, list(FIELDS))


@njit(cache=True)
def _new(index, rig, torques, contact, state, rotation, body, pairs, count, values, loads, support,
         health, force_object) -> EvaluationBuffers:  # noqa: ANN001 (the field types)  # fmt: skip
    return EvaluationBuffers(
        index, rig, torques, contact, state, rotation, body, pairs, count, values, loads, support,
        health, force_object,
    )  # fmt: skip


def evaluation_buffers(**arrays: np.ndarray | tuple) -> EvaluationBuffers | SimpleNamespace:
    """The structure of ``arrays`` (every name of :data:`FIELDS`, nothing else); a namespace when
    numba's compilation is off."""
    missing, unknown = set(FIELDS) - set(arrays), set(arrays) - set(FIELDS)
    if missing or unknown:
        raise TypeError(f"evaluation_buffers: missing {sorted(missing)}, unknown {sorted(unknown)}")
    if config.DISABLE_JIT:
        return SimpleNamespace(**arrays)
    return _new(*(arrays[name] for name in FIELDS))
