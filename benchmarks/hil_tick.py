"""Time of one HIL tick (the diagram's blocks for 4 wheelsets) and of the 2D simulation.

Run: ``.venv/bin/python benchmarks/hil_tick.py``. Prints the wall time of one
:meth:`rollerrig.hil_blocks.diagram.HilDiagram.tick` in the anti-skid phase (filter on and off),
interpreted and compiled (:class:`rollerrig.compiled_tick.CompiledTick`, the same blocks' plain
functions in one numba kernel), its
per-block costs (each block's ``step_values``, what the tick calls), one sample of the four 2D
rigs, and the wall time per simulated second of the 2D backend (Scenario 1 and 2 set-up).
"""

from __future__ import annotations

import argparse
import time

from quick import add_quick_flag, apply_quick

from rollerrig.compiled_tick import CompiledTick
from rollerrig.hil_blocks.diagram import HilConfig, HilDiagram
from rollerrig.rig_model.base.rig import load_rig
from rollerrig.rig_model.base.vehicle import load_vehicle
from rollerrig.rig_model.virtual_rig import VirtualRigSet, VirtualRollerRigConfig
from rollerrig.scenario import load_scenario
from rollerrig.simulation import HilSimulation

VEHICLE = load_vehicle("vehicles/manchester_wagon.toml")
RIG = load_rig("rigs/mdm_1to5.toml")


def per_call_us(fn, n: int = 5000, repeats: int = 5) -> float:
    """Best-of-``repeats`` mean time of ``fn()`` [us]."""
    best = float("inf")
    for _ in range(repeats):
        t0 = time.perf_counter()
        for _ in range(n):
            fn()
        best = min(best, (time.perf_counter() - t0) / n)
    return best * 1e6


def running(config: HilConfig) -> tuple[HilDiagram, VirtualRigSet]:
    """A diagram on four 2D rigs after 1.5 s (ramp past the adhesion limit, anti-skid active)."""
    rigs = VirtualRigSet(VirtualRollerRigConfig(), VEHICLE, RIG, config.dt, count=4)
    diagram = HilDiagram(config, VEHICLE, RIG, rigs)
    rigs.advance(1.5, diagram.tick)
    return diagram, rigs


def tick_us(config: HilConfig, compiled: bool = False) -> float:
    """Time of one tick [us] of the diagram after 1.5 s, interpreted or ``compiled``."""
    diagram, rigs = running(config)
    tick = CompiledTick(diagram) if compiled else diagram.tick
    tick(rigs.time)  # the first call loads (or compiles) the kernel
    state = {"t": rigs.time}
    return per_call_us(lambda: tick(state["t"]), n=1000, repeats=5)


def block_costs() -> dict[str, float]:
    """Cost of each block's ``step_values`` (what the tick calls) at the state after 1.5 s."""
    d, rigs = running(HilConfig())
    forces = [2000.0 / 0.46] * 4
    return {
        "virtual train (1 per vehicle)": per_call_us(lambda: d.train.step_values(forces)),
        "wheelset block": per_call_us(lambda: d.wheelsets[0].step_values(2000.0, 69.0, 1.07e5)),
        "anti-skid": per_call_us(lambda: d.antiskids[0].step_values(3000.0, 150.5, 0.1, 69.0, 0.05)),
        "controller": per_call_us(lambda: d.controllers[0].step_values(2000.0, 4300.0, 150.5, 150.5, -150.5)),
        "estimator": per_call_us(lambda: d.estimators[0].step_values(-150.5, 7.0)),
        "multi-state filter (4 channels, once per tick)": per_call_us(
            lambda: d.filter.step_values([2000.0] * 4, [150.5] * 4, [0.0] * 4, [0.0] * 4)
        ),
        "rig.measure (4 rigs)": per_call_us(rigs.measure),
        "one sample of the 4 rigs": per_call_us(lambda: rigs.advance(rigs.time + rigs.dt), n=2000),
    }


def wall_per_simulated_second(name: str, seconds: float = 2.0) -> float:
    sim = HilSimulation(
        load_scenario(name, ["backend=2d", f"duration={seconds}", f"metrics.window=[0, {seconds}]"])
    )
    t0 = time.perf_counter()
    sim.advance(seconds)
    return (time.perf_counter() - t0) / seconds


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    add_quick_flag(parser)
    args = apply_quick(parser.parse_args(), sim_time=0.2)
    print("HIL tick (HilDiagram.tick, 4 wheelsets, dt = 1 ms), best of 5 x 1000, interpreted / compiled:")
    for label, config in (
        ("filter on ", HilConfig()),
        ("filter off", HilConfig(filter={"enabled": False})),
        ("canceller ", HilConfig(filter={"kind": "synchronous"})),
    ):
        print(f"  {label}: {tick_us(config):7.1f} us / {tick_us(config, compiled=True):5.1f} us")
    print("Per-block step_values cost [us] (x4 per tick except the train):")
    for name, us in block_costs().items():
        print(f"  {name:32s} {us:6.1f}")
    print("2D backend, wall time per simulated second (ticks, rigs, recording):")
    for name in ("scenario1_hunting", "scenario2_imbalance_filter"):
        print(f"  {name:28s}: {wall_per_simulated_second(name, getattr(args, 'sim_time', 2.0)):.3f} s")


if __name__ == "__main__":
    main()
