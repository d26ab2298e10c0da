"""The rig evaluation's arrays as one structure (:mod:`rollerrig.rig_model.exudyn_rig.evaluation_buffers`):
the compiled evaluation writes into the model's own arrays, also after the contact rows' buffer
grew (the structure is rebuilt on the new buffer), and a wrong set of names is refused."""

from __future__ import annotations

import numpy as np
import pytest

from rollerrig.rig_model.config import load_rig_model
from rollerrig.rig_model.contact.kernels import forces as force_kernel
from rollerrig.rig_model.exudyn_rig.evaluation_buffers import FIELDS, evaluation_buffers
from rollerrig.rig_model.exudyn_rig.model import RigModel


@pytest.fixture(scope="module")
def model() -> RigModel:
    cfg = load_rig_model()
    cfg.solver.kind, cfg.solver.step = "explicit", 5e-4  # with the force object
    return RigModel(cfg)


def _perturbed_state(model: RigModel) -> tuple[np.ndarray, np.ndarray]:
    q, v = (np.array(a) for a in model._current())
    rng = np.random.default_rng(7)
    return q + 1e-5 * rng.standard_normal(q.size), v + 1e-2 * rng.standard_normal(v.size)


def test_evaluation_writes_into_the_models_arrays(model: RigModel) -> None:
    """Every output of a new state lands in the arrays the model reads (not in copies)."""
    q, v = _perturbed_state(model)
    before = {name: getattr(model, f"_{name}").copy() for name in ("state", "loads", "support", "body")}
    model._evaluate(q, v)
    for name, old in before.items():
        assert not np.array_equal(getattr(model, f"_{name}"), old), name
    generalized = model._object[-1]
    assert generalized.size and np.all(np.isfinite(generalized)) and np.any(generalized != 0.0)


def test_evaluation_after_the_contact_buffer_grew(model: RigModel) -> None:
    """A contact buffer of no capacity makes the kernel ask for more (``RIG_CAPACITY``): the model
    grows it, rebuilds the structure on it, and gets the loads of the full-size buffer."""
    q, v = _perturbed_state(model)
    model._evaluate(q, v)
    expected = model._loads.copy(), model._object[-1].copy(), model._values[:, :1].copy()
    model._values = np.zeros((4, 0, force_kernel.N_WRENCH_OUT))
    model._buffers = model._pack_buffers()
    model._loads[:] = 0.0
    model._evaluate(q, v)
    assert model._values.shape[1] >= 2 * int(model._count.max()) >= 2
    np.testing.assert_array_equal(model._loads, expected[0])
    np.testing.assert_array_equal(model._object[-1], expected[1])
    np.testing.assert_array_equal(model._values[:, :1], expected[2])


def test_a_wrong_set_of_names_is_refused() -> None:
    arrays = {name: np.zeros(1) for name in FIELDS}
    del arrays["loads"]
    with pytest.raises(TypeError, match=r"missing \['loads'\]"):
        evaluation_buffers(**arrays)
    with pytest.raises(TypeError, match=r"unknown \['load'\]"):
        evaluation_buffers(**arrays, loads=np.zeros(1), load=np.zeros(1))
