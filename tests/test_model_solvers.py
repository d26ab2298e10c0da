"""Exudyn rig model: implicit, explicit and variable-step solvers give the same motion.

0.2 s with a traction torque (creep forces and roller loads active), reference explicit RK44 at
0.5 ms; and 0.1 s of the same with the lateral offset Gy(t0) = 0.6 mm (hunting). With the offset a wheel
passes through a two-point contact at ~55 ms (the contact jumps across the tread); the jump rings
the ~230 Hz wheel-on-contact modes, which generalized-alpha damps (rho_inf = 0.8) and RK44 does
not, so T_mis differs there (measured rms difference ~10 %) while speeds and Gy agree."""

from __future__ import annotations

import numpy as np
import pytest
import rig_probe

from rollerrig.rig_model.config import load_rig_model
from rollerrig.rig_model.exudyn_rig.model import RigModel

T_END = 0.2


def _run(kind: str, step: float, gy0: float = 0.0, t_end: float = T_END) -> dict[str, np.ndarray]:
    cfg = load_rig_model()
    cfg.solver.kind = kind
    cfg.solver.step = step
    cfg.disturbances.bogie_offset_y = gy0
    model = RigModel(cfg)
    model.apply([0.0, 0.0], [1.0, 1.0])
    rows = rig_probe.run(model, t_end, period=5e-3)
    assert model.time == pytest.approx(t_end)
    return rows


def _on_times(rows: dict[str, np.ndarray], times: np.ndarray) -> dict[str, np.ndarray]:
    """Recorded signals linearly interpolated to ``times`` (the variable-step solver records at
    the first step start at or after each sample time)."""
    out = {"time": times}
    for key, value in rows.items():
        if key != "time" and value.dtype.kind == "f":
            flat = value.reshape(len(value), -1)
            cols = [np.interp(times, rows["time"], flat[:, j]) for j in range(flat.shape[1])]
            out[key] = np.column_stack(cols).reshape((len(times), *value.shape[1:]))
    return out


def _assert_speeds_agree(rows: dict[str, np.ndarray], ref: dict[str, np.ndarray], rel: float) -> None:
    for key in ("truth.wheel_speed", "truth.roller_speed"):
        gain, gain_ref = rows[key] - rows[key][0], ref[key] - ref[key][0]
        assert np.abs(gain - gain_ref).max() < rel * np.abs(gain_ref[-1]).max(), key


def _assert_force_agrees(rows: dict[str, np.ndarray], ref: dict[str, np.ndarray], rel: float) -> None:
    force, force_ref = rows["measured.support_force"], ref["measured.support_force"]
    late = ref["time"] > 0.02  # after the torque step
    assert np.abs(force[late] - force_ref[late]).max() < rel * np.abs(force_ref[late]).max()


@pytest.fixture(scope="module")
def reference() -> dict[str, np.ndarray]:
    return _run("explicit", 5e-4)


def test_implicit_generalized_alpha_agrees_with_explicit(reference) -> None:
    rows = _run("implicit", 2e-4)
    np.testing.assert_allclose(rows["time"], reference["time"], atol=1e-9)
    _assert_speeds_agree(rows, reference, rel=0.01)
    _assert_force_agrees(rows, reference, rel=0.01)


def test_variable_step_dopri5_agrees_with_explicit(reference) -> None:
    rows = _run("variable", 1e-3)
    rows = _on_times(rows, reference["time"][reference["time"] <= rows["time"][-1]])
    reference = {k: v[: len(rows["time"])] for k, v in reference.items()}
    _assert_speeds_agree(rows, reference, rel=0.01)
    _assert_force_agrees(rows, reference, rel=0.01)


def test_implicit_and_explicit_agree_on_hunting() -> None:
    """0.1 s: through the two-point contact at ~55 ms and the first half hunting cycle."""
    ref = _run("explicit", 5e-4, gy0=6e-4, t_end=0.1)
    rows = _run("implicit", 2e-4, gy0=6e-4, t_end=0.1)
    _assert_speeds_agree(rows, ref, rel=0.01)
    gy, gy_ref = rows["truth.lateral_displacement"], ref["truth.lateral_displacement"]
    assert np.abs(gy - gy_ref).max() < 0.01 * np.abs(gy_ref).max()
