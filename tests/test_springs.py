"""The linear spring-dampers computed in the rig's force object (``solver.springs = "object"``,
:mod:`rollerrig.rig_model.exudyn_rig.spring_kernel`) against Exudyn's own connectors: the whole
system's right-hand side (every generalized force Exudyn's explicit solver sees) of the same
states, computed by Exudyn once with its ``CartesianSpringDamper`` and ``RigidBodySpringDamper``
connectors and once with the object carrying the springs; and the kernels compiled against the
same kernels interpreted."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import exudyn as exu
import numpy as np
import pytest

from rollerrig.rig_model.config import load_rig_model
from rollerrig.rig_model.exudyn_rig.model import RigModel


def _model(springs: str, kind: str = "explicit", **disturbances: float) -> RigModel:
    cfg = load_rig_model()
    cfg.solver.kind, cfg.solver.step, cfg.solver.springs = kind, 5e-4, springs
    for key, value in disturbances.items():
        setattr(cfg.disturbances, key, value)
    return RigModel(cfg)


def _right_hand_side(model: RigModel, q: np.ndarray, v: np.ndarray) -> np.ndarray:
    """Exudyn's ODE2 right-hand side (all forces but the inertial ones) of the state ``(q, v)``."""
    settings = exu.SimulationSettings()
    settings.solution.file.write = False  # no solution file in the working folder
    settings.timeIntegration.solverType = exu.DynamicSolverType.RK44
    settings.timeIntegration.numberOfSteps, settings.timeIntegration.endTime = 1, 1e-3
    solver = exu.MainSolverExplicit()
    solver.InitializeSolver(model.mbs, settings)
    model.mbs.systemData.SetODE2Coordinates(q.tolist(), exu.ConfigurationType.Current)
    model.mbs.systemData.SetODE2Coordinates_t(v.tolist(), exu.ConfigurationType.Current)
    solver.ComputeODE2RHS(model.mbs)
    return np.array(solver.GetSystemResidual())


LINEAR_CONNECTORS = ("ConnectorCartesianSpringDamper", "ConnectorRigidBodySpringDamper")


def _linear_connectors(model: RigModel) -> list[str]:
    mbs = model.mbs
    objects = (mbs.GetObject(i) for i in range(mbs.systemData.NumberOfObjects()))
    linear = (o for o in objects if o["objectType"] in LINEAR_CONNECTORS)
    return [o["name"] for o in linear if o["name"] != "bump_stop"]  # the bump stop's force is nonlinear


@pytest.mark.parametrize(
    ("disturbances", "angle"),
    [({}, 1e-3), ({"bogie_offset_y": 6e-4, "bogie_offset_x": -3e-4}, 1e-3), ({}, 0.05)],
)
def test_the_object_s_springs_give_exudyn_s_forces(disturbances: dict[str, float], angle: float) -> None:
    """Random states about the static pose (displacements of 0.1 mm and ``angle`` rad of every
    body, velocities of 1 cm/s and 0.1 rad/s on every coordinate; 0.05 rad takes the relative
    rotations past the 0.02 rad where the SE(3) logarithm leaves its series): the right-hand
    sides agree to rounding, relative to the largest force, on every coordinate (the carbody's
    too)."""
    with_object, with_connectors = _model("object", **disturbances), _model("connectors", **disturbances)
    carried = [s.name for s in (*with_object.system.object_springs, *with_object.system.object_rigid_springs)]
    assert len(carried) == 9 and _linear_connectors(with_object) == []
    assert sorted(_linear_connectors(with_connectors)) == sorted(carried)
    q0, v0 = (a.copy() for a in with_connectors._current())
    rotation = np.zeros(q0.size, dtype=bool)
    for k in (
        *with_object.system.wheelset_ode2,
        with_object.system.bogie_ode2,
        with_object.system.carbody_ode2,
    ):
        rotation[k + 3 : k + 6] = True
    rng = np.random.default_rng(5)
    for _ in range(4):
        q = q0 + np.where(rotation, angle, 1e-4) * rng.standard_normal(q0.size)
        v = v0 + np.where(rotation, 0.1, 1e-2) * rng.standard_normal(v0.size)
        expected = _right_hand_side(with_connectors, q, v)
        got = _right_hand_side(with_object, q, v)
        spring_scale = np.abs(expected - _right_hand_side(_without_springs(), q, v)).max()
        assert spring_scale > 1.0  # the springs do act in these states
        np.testing.assert_allclose(got, expected, rtol=0.0, atol=1e-12 * np.abs(expected).max())


_BARE: list[RigModel] = []


def _without_springs() -> RigModel:
    """A model whose Cartesian springs are neither connectors nor in the object (the scale of
    their forces): built once."""
    if not _BARE:
        model = _model("connectors")
        mbs = model.mbs
        for i in range(mbs.systemData.NumberOfObjects()):
            if mbs.GetObject(i)["objectType"] in LINEAR_CONNECTORS:
                mbs.SetObjectParameter(i, "activeConnector", False)
        _BARE.append(model)
    return _BARE[0]


def test_springs_stay_connectors_where_the_object_cannot_carry_them() -> None:
    """The implicit solver (no force object) and ``rig_loads = "callbacks"`` keep every spring
    as Exudyn's connector, whatever ``solver.springs`` says."""
    implicit = _model("object", kind="implicit")
    assert len(_linear_connectors(implicit)) == 9 and implicit.system.object_springs == []
    cfg = load_rig_model()
    cfg.solver.kind, cfg.solver.step, cfg.solver.rig_loads = "explicit", 5e-4, "callbacks"
    callbacks = RigModel(cfg)
    assert len(_linear_connectors(callbacks)) == 9 and callbacks.system.object_springs == []


_SEEDED_CASE = """
import sys
import numpy as np
from rollerrig.rig_model.exudyn_rig import kernel, spring_kernel
rng = np.random.default_rng(11)
q, v = rng.standard_normal(40), rng.standard_normal(40)  # rotations of about 1 rad
nodes = np.array([0, 6, 12, 20], dtype=np.int64)
reference = rng.standard_normal((4, 3))
rotations = np.zeros((4, 3, 3))
for i, k in enumerate(nodes):
    kernel.rotation_from_vector(q[k + 3], q[k + 4], q[k + 5], rotations[i])
springs = rng.standard_normal((9, spring_kernel.N_SPRING_COLS))
springs[:, :2] = rng.integers(0, 4, (9, 2))
rigid = rng.standard_normal((6, spring_kernel.N_RIGID_COLS))
rigid[:, 0], rigid[:, 1] = [-1, 0, 1, 2, 3, 3], [3, 2, 3, 0, 1, 2]
rigid[3:, 2:8] *= 30.0  # far points: large relative rotations of the bodies' markers matter
out = np.zeros(kernel.N_GENERALIZED_SPRINGS)
spring_kernel.add_spring_forces(q, v, nodes, reference, rotations, springs, out)
spring_kernel.add_rigid_spring_forces(
    q, v, nodes, reference, rotations, rigid, np.zeros((5, 3, 3)), np.zeros((5, 9)), out
)
np.save(sys.argv[1], out)
"""


def test_the_spring_kernel_compiled_is_the_kernel_interpreted(tmp_path: Path) -> None:
    """The kernel compiled by numba and the same function run by Python (``NUMBA_DISABLE_JIT=1``)
    on seeded tables of nine Cartesian and six rigid-body springs between random bodies (and the
    ground): equal to rounding."""
    results = {}
    for mode, env in (("compiled", {}), ("interpreted", {"NUMBA_DISABLE_JIT": "1"})):
        path = tmp_path / f"{mode}.npy"
        subprocess.run([sys.executable, "-c", _SEEDED_CASE, str(path)], env={**os.environ, **env}, check=True)
        results[mode] = np.load(path)
    assert np.abs(results["compiled"]).max() > 1.0
    np.testing.assert_allclose(results["compiled"], results["interpreted"], rtol=1e-12, atol=1e-12)
