"""The rig evaluation without copies: its arrays as one structure
(:mod:`rollerrig.rig_model.exudyn_rig.evaluation_buffers`), into which the compiled evaluation writes
the model's own arrays, also after the contact rows' buffer grew (the structure is rebuilt on the
new buffer), a wrong set of names refused; and the state it reads as views of Exudyn's vectors,
which hold what Exudyn's copies hold at every evaluation of a run."""

from __future__ import annotations

import exudyn as exu
import numpy as np
import pytest

from rollerrig.rig_model.config import load_rig_model
from rollerrig.rig_model.contact.kernels import detection as detection_kernel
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


def test_state_views_hold_the_state_exudyn_evaluates(model: RigModel) -> None:
    """At every evaluation of three advances (the solver's stages, the sensors' reads between
    them), the views the model evaluates are what Exudyn's copies of its current state hold."""
    sd, current = model.mbs.systemData, exu.ConfigurationType.Current
    evaluate, seen = model._evaluate, []

    def checked(q: np.ndarray, v: np.ndarray, compute_contact: bool = True) -> None:
        np.testing.assert_array_equal(q, sd.GetODE2Coordinates(current))
        np.testing.assert_array_equal(v, sd.GetODE2Coordinates_t(current))
        seen.append(q[model.system.roller_ode2[0]])  # the roller angle moves from stage to stage
        evaluate(q, v, compute_contact)

    model._evaluate = checked
    try:
        for _ in range(3):
            model.advance(model.time + 0.005, lambda t: None)
            model.measure()
    finally:
        model._evaluate = evaluate
    assert len(seen) >= 3 * 10 * 3 and len(set(seen)) > len(seen) // 2


def test_evaluation_with_more_contacts_than_the_detection_scratch_keeps(model: RigModel) -> None:
    """Detection scratch that keeps no contact row (``detection.with_rows(work, 0)``) makes every
    pair of the compiled evaluation run again on scratch of its own
    (``pairs.RIG_DETECTION_CAPACITY``): the same loads and contacts as with the model's scratch."""
    q, v = _perturbed_state(model)
    model._evaluate(q, v)
    expected = model._loads.copy(), model._object[-1].copy(), model._values.copy(), model._count.copy()
    contact = model.contact
    kept = contact.kernel_args
    args = list(kept)
    args[9] = tuple(detection_kernel.with_rows(work, 0) for work in args[9])
    try:
        contact.kernel_args = tuple(args)
        model._buffers = model._pack_buffers()
        model._loads[:] = 0.0
        model._evaluate(q, v)
        np.testing.assert_array_equal(model._count, expected[3])
        np.testing.assert_array_equal(model._loads, expected[0])
        np.testing.assert_array_equal(model._object[-1], expected[1])
        np.testing.assert_array_equal(model._values, expected[2])
    finally:
        contact.kernel_args = kept
        model._buffers = model._pack_buffers()
