"""The compiled tick (rollerrig.compiled_tick) against the interpreted diagram (the reference).

The maths of each block is written once, as plain functions in rollerrig.hil_blocks; the
interpreted tick calls them through the block classes, the compiled tick calls the same
function objects compiled by numba. The same scenario run both ways must give every recorded
signal bit for bit (no fastmath; the canceller's amplitude is ``sqrt(a^2 + b^2)`` rather than
``math.hypot``, which CPython and numba compute with different algorithms).
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from rollerrig.compiled_tick import (
    BLOCK_MODULES,
    PLAIN_FUNCTIONS,
    CompiledTick,
    compiled_tick_for,
    flush_stale_kernel,
)
from rollerrig.hil_blocks.adhesion import AdhesionConfig, AdhesionLaw
from rollerrig.hil_blocks.controller import Controller, ControllerConfig
from rollerrig.hil_blocks.diagram import HilConfig, HilDiagram
from rollerrig.hil_blocks.wheelset import WheelsetBlock, WheelsetBlockConfig, wheelset_step
from rollerrig.rig_model.base.rig import load_rig
from rollerrig.rig_model.base.vehicle import load_vehicle
from rollerrig.rig_model.virtual_rig import VirtualRigSet, VirtualRollerRigConfig
from rollerrig.scenario import load_scenario
from rollerrig.simulation import HilSimulation

VEHICLE = load_vehicle("vehicles/manchester_wagon.toml")
RIG = load_rig("rigs/mdm_1to5.toml")


def _record(name: str, overrides: list[str], compiled: bool) -> tuple[HilSimulation, dict[str, np.ndarray]]:
    sim = HilSimulation(load_scenario(name, overrides), compiled_tick=compiled)
    record = sim.run(progress=False)
    assert sim.failure is None, sim.failure
    return sim, record


def _assert_same_record(compiled: dict[str, np.ndarray], interpreted: dict[str, np.ndarray]) -> None:
    assert compiled.keys() == interpreted.keys()
    for name, reference in interpreted.items():
        value = compiled[name]
        assert value.shape == reference.shape, name
        np.testing.assert_array_equal(value, reference, err_msg=name)


@pytest.mark.parametrize(
    "name",
    [
        "scenario1_hunting_smoke",
        "scenario2_imbalance_filter_smoke",
        "scenario2_imbalance_synchronous_smoke",
    ],
)
def test_compiled_tick_gives_the_interpreted_record_2d(name: str) -> None:
    sim_c, compiled = _record(name, ["backend=2d"], compiled=True)
    sim_i, interpreted = _record(name, ["backend=2d"], compiled=False)
    assert (sim_c.tick_path, sim_c.tick_fallback) == ("compiled", None)
    assert sim_i.tick_path == "interpreted"
    assert compiled["time"].size == round(2.0 / 1e-3)
    # the runs exercise the anti-skid (slides) and the filter: the comparison covers their branches
    assert np.any(interpreted["sliding"] == 1.0)
    _assert_same_record(compiled, interpreted)


def test_compiled_tick_gives_the_interpreted_record_with_the_identified_inertia() -> None:
    sim_c, compiled = _record("scenario2_imbalance_robust_smoke", ["backend=2d"], compiled=True)
    _, interpreted = _record("scenario2_imbalance_robust_smoke", ["backend=2d"], compiled=False)
    estimator = sim_c.diagram.estimators[0]
    assert sim_c.tick_path == "compiled" and estimator.identifier is not None
    assert estimator.inertia_full != estimator.wheelset_inertia_full  # it identified something
    _assert_same_record(compiled, interpreted)


@pytest.mark.parametrize("name", ["braking_low_adhesion_smoke", "braking_adhesion_change_smoke"])
def test_compiled_tick_gives_the_interpreted_braking_record_2d(name: str) -> None:
    """WSP (every valve state, the reference axle's probe), cylinders, patches, the stop at standstill."""
    sim_c, compiled = _record(name, ["backend=2d"], compiled=True)
    sim_i, interpreted = _record(name, ["backend=2d"], compiled=False)
    assert sim_c.tick_path == "compiled"
    assert sim_c.stopped_at_standstill and sim_i.stopped_at_standstill
    assert set(np.unique(interpreted["wsp_state"])) == {0.0, 1.0, 2.0, 3.0}
    _assert_same_record(compiled, interpreted)


def test_the_cancellers_general_branch_two_rotors_two_harmonics() -> None:
    """Rollers of 1.5 times the wheel's radius (two rotors per channel) and two harmonics: the
    canceller's loops, not its written-out default."""
    runs = []
    for compiled in (True, False):
        scenario = load_scenario(
            "scenario2_imbalance_synchronous_smoke",
            ["backend=2d", "hil.filter.harmonics=2", "duration=1.0", "metrics.window=[0.5, 1.0]"],
        )
        roller = scenario.rig.roller.model_copy(update={"radius": 1.5 * scenario.rig.roller.radius})
        scenario = dataclasses.replace(scenario, rig=scenario.rig.model_copy(update={"roller": roller}))
        sim = HilSimulation(scenario, compiled_tick=compiled)
        assert all(len(rotors) == 2 for rotors in sim.diagram.filter._rotors)  # noqa: SLF001
        assert sim.tick_path == ("compiled" if compiled else "interpreted")
        runs.append(sim.run(progress=False))
    _assert_same_record(*runs)
    assert np.all(np.abs(runs[1]["disturbance_filtered_full"][500:]) > 0.0)


@pytest.mark.parametrize(
    "name", ["scenario2_imbalance_synchronous_smoke", "scenario2_imbalance_filter_smoke"]
)
def test_compiled_tick_gives_the_interpreted_record_3d(name: str) -> None:
    overrides = ["duration=0.3", "metrics.window=[0.1, 0.3]", "hil.torque_demand.delay=0.0"]
    sim_c, compiled = _record(name, overrides, compiled=True)
    _, interpreted = _record(name, overrides, compiled=False)
    assert sim_c.model is not None and sim_c.tick_path == "compiled"
    _assert_same_record(compiled, interpreted)


def test_live_changes_reach_the_compiled_tick() -> None:
    """set_mu, the filter switch and the demand act on the arrays the kernel shares with the blocks."""
    records = []
    for compiled in (True, False):
        sim = HilSimulation(
            load_scenario("scenario2_imbalance_filter_smoke", ["backend=2d"]), compiled_tick=compiled
        )
        sim.advance(0.8)
        sim.set_mu(0.08)
        sim.set_filter_enabled(False)
        sim.set_torque_demand(scale=0.5)
        sim.advance(1.2)
        records.append(sim.record())
    _assert_same_record(*records)
    assert records[0]["mu_available"][-1, 0] == pytest.approx(0.08)


def test_user_blocks_fall_back_with_their_reason() -> None:
    rigs = VirtualRigSet(VirtualRollerRigConfig(), VEHICLE, RIG, 1e-3, count=4)
    own = [Controller(ControllerConfig(), VEHICLE, RIG, 1e-3) for _ in range(4)]
    subclassed = [type("MyController", (Controller,), {})(ControllerConfig(), VEHICLE, RIG, 1e-3)] * 4
    assert compiled_tick_for(HilDiagram(HilConfig(), VEHICLE, RIG, rigs, controllers=own)) is None
    diagram = HilDiagram(HilConfig(), VEHICLE, RIG, rigs, controllers=subclassed)
    assert "controller" in compiled_tick_for(diagram)
    with pytest.raises(ValueError, match="controller is not the built-in block"):
        CompiledTick(diagram)


def test_a_non_finite_measurement_raises_the_estimators_error() -> None:
    rigs = VirtualRigSet(VirtualRollerRigConfig(), VEHICLE, RIG, 1e-3, count=4)
    diagram = HilDiagram(HilConfig(), VEHICLE, RIG, rigs)
    tick = CompiledTick(diagram)
    tick(0.0)
    measure = rigs.measure

    def broken():
        m = measure()
        m.support_force[2] = math.nan
        return m

    rigs.measure = broken
    with pytest.raises(ValueError, match="TorqueEstimator.step: non-finite input"):
        tick(1e-3)


def test_the_plain_functions_run_interpreted() -> None:
    """The functions numba compiles are ordinary Python: the class calls them, and a call by hand
    on the class's arrays gives the class's step (one implicit Euler step, module docstring)."""
    assert all(callable(fn) and not hasattr(fn, "py_func") for fn in PLAIN_FUNCTIONS)
    ws = WheelsetBlock(WheelsetBlockConfig(), AdhesionConfig(), VEHICLE, 1e-3)
    twin = WheelsetBlock(WheelsetBlockConfig(), AdhesionConfig(), VEHICLE, 1e-3)
    by_hand = wheelset_step(
        twin.params, AdhesionLaw(AdhesionConfig()).params, twin.state, 2000.0, 69.0, 1.1e5
    )
    assert ws.step_values(2000.0, 69.0, 1.1e5) == by_hand
    assert ws.state[0] == twin.state[0] > 150.0  # the motor torque speeds the wheel up


def test_every_compiled_function_stamps_the_kernel_cache() -> None:
    """numba stamps the cached kernel with compiled_tick.py only: every module a plain function
    comes from must be among the sources whose change flushes it (rollerrig.rig_model.kernel_cache)."""
    assert {fn.__module__ for fn in PLAIN_FUNCTIONS} <= {m.__name__ for m in BLOCK_MODULES}
    flush_stale_kernel()  # stamps the sources (a fresh cache: flushes it once)
    assert flush_stale_kernel() is False  # the sources unchanged since: nothing to flush
