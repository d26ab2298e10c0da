"""Cost of the FMI co-simulation (docs/fmi.md), both directions, on one scenario.

Export: set-up time (building the simulation) and wall time per simulated second of
``HilSimulation.run`` (what ``rollerrig run`` runs) against the exported ``--part hil`` FMU
driven by a plain master loop on fmpy's ``FMU2Slave`` (set the demand, ``doStep``, read every
output; set-up = extract, load, instantiate, initialise) at a communication step of 1 and 10
HIL samples, the same FMU under ``fmpy.simulate_fmu`` with the demand as an input table (set-up
included), and the ``--part rig`` FMU at 1 sample (commands zero).

Import: the wall time of one step of a torque-demand block (set inputs, read outputs,
``doStep``; 2000 steps from a reset), built-in against an FMU block of a pythonfmu torque ramp
(Python behind the FMI C API) and of the Reference FMU ``Stair`` (C, built from
``tests/third_party/reference_fmus`` with CMake): the difference is the import overhead per HIL
tick; and whole runs with each demand block. Each variant ``--repeat`` times, interleaved; the minimum is
printed (a shared machine's load only ever adds)::

    .venv/bin/python benchmarks/fmi.py [--scenario scenario2_imbalance_filter_smoke] [--backend 2d]
                                       [--duration 2] [--repeat 3] [--quick]
"""

from __future__ import annotations

import argparse
import math
import shutil
import subprocess
import sys
import tempfile
import time
import zipfile
from collections.abc import Callable
from pathlib import Path

import fmpy
import numpy as np
import pythonfmu
from fmpy.fmi2 import FMU2Slave
from quick import add_quick_flag, apply_quick

from rollerrig.fmu_block import FmuInstance, FmuTorqueDemand, unzip_fmu
from rollerrig.fmu_export import export_fmu
from rollerrig.hil_blocks.torque_demand import TorqueRamp
from rollerrig.results import to_toml
from rollerrig.rig_model.base.config import read_toml
from rollerrig.scenario import load_scenario, resolve_scenario_path
from rollerrig.simulation import HilSimulation

REFERENCE_FMUS = Path(__file__).resolve().parent.parent / "tests" / "third_party" / "reference_fmus"
RAMP = """
from pythonfmu import Fmi2Causality, Fmi2Slave, Fmi2Variability, Real

PARAMETER = {"causality": Fmi2Causality.parameter, "variability": Fmi2Variability.fixed}
from rollerrig.fmu_slave import NAMESPACES

NAMESPACES.append(globals())


class BenchRamp(Fmi2Slave):
    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.delay, self.slope, self.limit, self.torque = 0.5, 5000.0, 20000.0, 0.0
        for name in ("delay", "slope", "limit"):
            self.register_variable(Real(name, **PARAMETER))
        self.register_variable(Real("torque", causality=Fmi2Causality.output))

    def do_step(self, t, h):
        t = t + h
        self.torque = 0.0 if t < self.delay else min(self.limit, self.slope * (t - self.delay))
        return True
"""


def _stair(folder: Path) -> Path:
    build = folder / "stair"
    beside = Path(sys.executable).with_name("cmake")  # the PyPI package (a dependency of fmpy)
    cmake = str(beside) if beside.is_file() else shutil.which("cmake") or "cmake"
    subprocess.run([cmake, "-S", str(REFERENCE_FMUS), "-B", str(build)], check=True, capture_output=True)
    subprocess.run([cmake, "--build", str(build)], check=True, capture_output=True)
    fmu = folder / "Stair.fmu"
    with zipfile.ZipFile(fmu, "w") as z:
        z.write(REFERENCE_FMUS / "Stair" / "FMI2.xml", "modelDescription.xml")
        z.write(build / "Stair.so", "binaries/linux64/Stair.so")
    return fmu


def _scenario(folder: Path, name: str, overrides: dict, demand: dict | None) -> Path:
    data = read_toml(resolve_scenario_path(name))
    data.update(overrides)
    if demand is not None:
        data["hil"]["torque_demand"] = demand
    path = folder / f"bench_{len(list(folder.glob('bench_*')))}.toml"
    path.write_text(to_toml(data))
    return path


def _master(
    fmu: Path, stop: float, step: float, demand: Callable[[float], float] | None
) -> tuple[float, float]:
    """A plain co-simulation master on fmpy's FMU2Slave: per step set the demand (if any), doStep,
    read every output (what a tool does each communication point). Returns the wall times [s]
    of the set-up (extract, load, instantiate, initialise: the simulation is built) and of the
    steps."""
    start = time.perf_counter()
    md = fmpy.read_model_description(str(fmu))
    unzipped = fmpy.extract(str(fmu))
    slave = FMU2Slave(guid=md.guid, unzipDirectory=unzipped, modelIdentifier=md.coSimulation.modelIdentifier)
    slave.instantiate()
    slave.setupExperiment(startTime=0.0)
    slave.enterInitializationMode()
    slave.exitInitializationMode()
    refs = {v.name: v.valueReference for v in md.modelVariables}
    outputs = [v.valueReference for v in md.modelVariables if v.causality == "output" and v.type == "Real"]
    n = round(stop / step)
    stepping = time.perf_counter()
    for k in range(n):
        t = k * step
        if demand is not None:
            slave.setReal([refs["torque_demand_full"]], [demand(t)])
        slave.doStep(currentCommunicationPoint=t, communicationStepSize=step)
        slave.getReal(outputs)
    end = time.perf_counter()
    slave.terminate()
    slave.freeInstance()
    slave.freeLibrary()
    shutil.rmtree(unzipped, ignore_errors=True)
    return stepping - start, end - stepping


def _run(path: Path) -> tuple[float, float]:
    """Wall times [s] of building the HIL simulation of a scenario file and of its run."""
    start = time.perf_counter()
    sim = HilSimulation(load_scenario(path))
    built = time.perf_counter()
    sim.run(progress=False)
    return built - start, time.perf_counter() - built


def _whole(f: Callable[[], object]) -> tuple[float, float]:
    """``(nan, wall)``: a call whose set-up cannot be timed apart."""
    return math.nan, _wall(f)


def _wall(f: Callable[[], object]) -> float:
    start = time.perf_counter()
    f()
    return time.perf_counter() - start


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--scenario", default="scenario2_imbalance_filter_smoke")
    p.add_argument("--backend", choices=("2d", "3d"), default="2d")
    p.add_argument("--duration", type=float, default=2.0)
    p.add_argument("--repeat", type=int, default=3)
    add_quick_flag(p)
    args = apply_quick(p.parse_args(), duration=0.2, repeat=1)
    d = args.duration
    overrides = {"backend": args.backend, "duration": d, "metrics": {"window": [0.0, d]}}
    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp)
        base = _scenario(folder, args.scenario, overrides, None)
        scenario = load_scenario(base)
        hil = export_fmu(scenario, "hil", folder / "hil.fmu")
        rig = export_fmu(scenario, "rig", folder / "rig.fmu")
        dt = scenario.config.hil.dt
        record = HilSimulation(scenario).run(progress=False)
        ramp_block = TorqueRamp(scenario.config.hil.torque_demand, scenario.config.hil.dt)
        ramp_at = ramp_block.step_values
        table = np.zeros(len(record["time"]), dtype=[("time", float), ("torque_demand_full", float)])
        table["time"], table["torque_demand_full"] = record["time"], record["torque_demand_full"]
        ramp = Path(
            pythonfmu.FmuBuilder.build_FMU(_write(folder / "bench_ramp.py", RAMP), dest=folder / "r.fmu")
        )
        stair = _stair(folder)
        ramp_file = _scenario(
            folder,
            args.scenario,
            overrides,
            {"kind": "fmu", "file": str(ramp), "variables": {"torque_full": "torque"}},
        )
        stair_file = _scenario(
            folder,
            args.scenario,
            overrides,
            {"kind": "fmu", "file": str(stair), "variables": {"torque_full": "counter"}},
        )
        variants: dict[str, Callable[[], tuple[float, float]]] = {
            "run (HilSimulation.run)": lambda: _run(base),
            "hil FMU, step = dt": lambda: _master(hil, d, dt, ramp_at),
            "hil FMU, step = 10 dt": lambda: _master(hil, d, 10 * dt, ramp_at),
            "hil FMU under fmpy.simulate_fmu, step = dt": lambda: _whole(
                lambda: fmpy.simulate_fmu(
                    str(hil), stop_time=d, step_size=dt, output_interval=dt, input=table
                )
            ),
            "rig FMU, step = dt": lambda: _master(rig, d, dt, None),
            "run, demand = pythonfmu ramp FMU": lambda: _run(ramp_file),
            "run, demand = Stair (C) FMU": lambda: _run(stair_file),
        }
        config = load_scenario(ramp_file).config.hil
        stair_config = load_scenario(stair_file).config.hil.torque_demand
        blocks = {  # Stair ends at t = 9 s (counter <= 10): 2000 steps from a reset each time
            "built-in TorqueRamp.step_values": ramp_block,
            "pythonfmu ramp FmuTorqueDemand": FmuTorqueDemand(
                FmuInstance(config.torque_demand, "torque_demand", dt, "bench", unzip_fmu(ramp, "ramp"))
            ),
            "Stair (C) FmuTorqueDemand": FmuTorqueDemand(
                FmuInstance(stair_config, "torque_demand", dt, "b", unzip_fmu(stair, "s"))
            ),
        }
        steps = 2000
        per_step: dict[str, list[float]] = {k: [] for k in blocks}
        for _ in range(args.repeat):
            for name, block in blocks.items():
                block.reset()
                step = block.step_values
                per_step[name].append(_wall(lambda step=step: [step(k * dt) for k in range(steps)]) / steps)
        walls: dict[str, list[tuple[float, float]]] = {k: [] for k in variants}
        for _ in range(args.repeat):
            for name, f in variants.items():
                walls[name].append(f())
    ticks = round(d / dt)
    print(
        f"{args.scenario}, backend {args.backend}, {d} s simulated ({ticks} HIL ticks), min of {args.repeat}"
    )
    print(f"  {'':44s} {'set-up [s]':>10s} {'wall per simulated s':>21s}")
    for name, w in walls.items():
        setup = min(s for s, _ in w)
        label = "(in the next)" if math.isnan(setup) else f"{setup:10.3f}"
        print(f"  {name:44s} {label:>10s} {min(r for _, r in w) / d:21.3f}")
    for name, values in per_step.items():
        print(f"  one block step, {name:33s} {1e6 * min(values):8.1f} us")


def _write(path: Path, text: str) -> Path:
    path.write_text(text)
    return path


if __name__ == "__main__":
    main()
