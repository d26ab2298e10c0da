"""The FMI 2.0 co-simulation slaves of an exported scenario (pythonfmu ``Fmi2Slave``).

An exported FMU (:mod:`rollerrig.fmu_export`) carries in its ``resources/`` the scenario as
resolved (``config.toml`` with ``vehicle.toml`` and ``rig.toml``), :data:`SPEC_FILE` (the part,
the rollerrig version and the default communication step) and a two-line script that imports
one of the classes below: the FMU runs this module in the Python of its master, which must
have rollerrig installed (``docs/fmi.md``).

Time: the scenario's HIL clock (``hil.dt``). A communication step ``h`` must be a whole number
``n >= 1`` of HIL samples; ``doStep(t, h)`` with any other ``h``, or from a ``t`` that is not
the FMU's time, fails with one message (``fmi2Error``) and changes nothing.

* :class:`HilSlave` (``--part hil``): ``doStep(t, h)`` holds the inputs, then
  :meth:`rollerrig.simulation.HilSimulation.advance` to ``t + h``: the HIL ticks at
  ``t, t + dt, .., t + h - dt`` run on the held inputs (zero-order hold, as the diagram holds its
  actuator torques). The outputs at the communication point ``t + h`` are the signals of the
  last of those ticks, sampled at ``sample_time = t + h - dt`` (discrete blocks hold their
  outputs until the next sample); before the first step they are NaN.
* :class:`RigSlave` (``--part rig``): ``doStep(t, h)`` applies the input torques
  (``RigPorts.apply``) and advances the rig to ``t + h``; the outputs are ``measure()`` and the
  ground truth of the state at the communication point (also at ``t = 0``).
"""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any
from xml.etree.ElementTree import SubElement

from pythonfmu import Boolean, Fmi2Causality, Fmi2Slave, Fmi2Variability, Integer, Real
from pythonfmu.default_experiment import DefaultExperiment
from pythonfmu.enums import Fmi2Status

from rollerrig import __version__
from rollerrig.fmu_ports import (
    HIL_INPUTS,
    PARAMETERS,
    RIG_INPUTS,
    RIG_OUTPUTS,
    Port,
    fmi_unit,
    hil_outputs,
    unit_definitions,
)
from rollerrig.rig_model.base.vehicle import N_WHEELSETS
from rollerrig.scenario import Scenario, load_scenario

#: The FMU's description of itself in ``resources/``: part, rollerrig version, step, scenario file.
SPEC_FILE = "rollerrig_fmu.json"
#: The module namespaces of the FMU scripts, one reference per instantiation (the pythonfmu 0.7.0
#: loader releases one it does not own each time: :mod:`rollerrig.fmu_export`).
NAMESPACES: list[dict[str, Any]] = []
_VARIABLE_TYPES = {"Real": Real, "Integer": Integer, "Boolean": Boolean}


class HeldTorqueDemand:
    """The torque-demand block of an exported ``--part hil`` FMU: the FMI input, held
    [N m, full scale] (the diagram calls it like :class:`rollerrig.hil_blocks.torque_demand.TorqueRamp`)."""

    def __init__(self, value_full: float = 0.0) -> None:
        self.value_full = value_full

    def reset(self) -> None:
        """Nothing to reset: the value is the input's."""

    def step_values(self, t: float) -> float:
        """The held input [N m, full scale] (at any ``t``)."""
        return self.value_full


class ScenarioSlave(Fmi2Slave):
    """What both parts share: the scenario from the resources, the parameters, the units and
    the check of the communication step (module docstring)."""

    def __init__(self, **kwargs: Any) -> None:
        super().__init__(**kwargs)
        resources = Path(self.resources)
        spec = json.loads((resources / SPEC_FILE).read_text())
        self._scenario_file = resources / spec["scenario"]
        self.base = base = load_scenario(self._scenario_file)
        self._dt = base.config.hil.dt
        self.description = (
            f"rollerrig {spec['part']} of scenario {base.config.name} (rollerrig {spec['version']})"
        )
        self.author = "rollerrig"
        self.version = spec["version"]
        self.default_experiment = DefaultExperiment(
            start_time=0.0, stop_time=base.config.duration, step_size=spec["communication_step"]
        )
        if spec["version"] != __version__:
            self.log(
                f"{self.instance_name}: exported by rollerrig {spec['version']}, running on {__version__}",
                Fmi2Status.warning,
            )
        self._units: dict[int, str] = {}
        self.parameters: dict[str, Any] = {}
        dump = base.config.model_dump()
        self._parameter_keys: dict[str, str] = {}  # those the scenario has (none of an FMU block's)
        for p in PARAMETERS:
            value = _dotted(dump, p.key)
            if value is None:
                continue
            self.parameters[p.name], self._parameter_keys[p.name] = value, p.key
            self._register(p.name, p.type, p.unit, p.description, Fmi2Causality.parameter, self.parameters)
        self.values: dict[str, Any] = {}
        self.time = 0.0

    def _register(
        self,
        name: str,
        kind: str,
        unit: str,
        description: str,
        causality: Fmi2Causality,
        store: dict[str, Any],
    ) -> None:
        variability = {
            Fmi2Causality.parameter: Fmi2Variability.fixed,
            Fmi2Causality.input: Fmi2Variability.discrete,
            Fmi2Causality.output: Fmi2Variability.discrete,
        }[causality]
        cls = _VARIABLE_TYPES[kind]
        var = cls(
            name,
            causality=causality,
            variability=variability,
            description=description,
            getter=lambda: store[name],
            setter=None if causality == Fmi2Causality.output else lambda v: store.__setitem__(name, v),
        )
        self.register_variable(var)
        if kind == "Real":
            self._units[var.value_reference] = fmi_unit(unit)

    def _register_ports(self, ports: tuple[Port, ...] | list[Port], causality: Fmi2Causality) -> None:
        for port in ports:
            self._register(port.name, port.type, port.unit, port.description, causality, self.values)

    def to_xml(self, model_options: dict[str, str] | None = None) -> Any:
        """pythonfmu's model description plus the units (``unit`` on every Real variable and the
        ``<UnitDefinitions>`` they name, before ``<LogCategories>`` as the FMI 2.0 schema orders
        them) and the ``<InitialUnknowns>``: every output (calculated at initialisation)."""
        root = super().to_xml(model_options or {})
        outputs = root.find("ModelStructure/Outputs")
        if outputs is not None:
            initial = SubElement(root.find("ModelStructure"), "InitialUnknowns")
            for unknown in outputs:
                SubElement(initial, "Unknown", index=unknown.get("index"))
        variables = root.find("ModelVariables")
        for vr, node in enumerate(variables):
            if vr in self._units:
                node.find("Real").set("unit", self._units[vr])
        cosim = list(root).index(root.find("CoSimulation"))
        root.insert(cosim + 1, unit_definitions(set(self._units.values())))
        return root

    def _scenario(self) -> Scenario:
        """The scenario with the FMU parameters as its overrides."""
        overrides = [
            f"{key}={json.dumps(self.parameters[name])}" for name, key in self._parameter_keys.items()
        ]
        return load_scenario(self._scenario_file, overrides)

    def _samples(self, current_time: float, step_size: float) -> int | None:
        """HIL samples in the step; None (and an error logged) if it is not a whole number >= 1
        or the step does not start at the FMU's time."""
        n = round(step_size / self._dt)
        if n < 1 or abs(step_size - n * self._dt) > 1e-9 * self._dt:
            self.log(
                f"{self.instance_name}: communication step {step_size!r} s is not a whole number of "
                f"HIL samples hil.dt = {self._dt!r} s (use a multiple, e.g. {self._dt!r})",
                Fmi2Status.error,
            )
            return None
        if abs(current_time - self.time) > 1e-9 * self._dt:
            self.log(
                f"{self.instance_name}: doStep from t = {current_time!r} s, but the FMU is at "
                f"t = {self.time!r} s (steps must follow each other)",
                Fmi2Status.error,
            )
            return None
        return n

    def _fail(self, exc: Exception) -> bool:
        self.log(f"{self.instance_name}: {type(exc).__name__}: {exc}", Fmi2Status.error)
        return False


class HilSlave(ScenarioSlave):
    """``--part hil``: the HIL simulation of the scenario (module docstring)."""

    def __init__(self, **kwargs: Any) -> None:
        super().__init__(**kwargs)
        cfg = self.base.config
        self.values.update(
            torque_demand_full=0.0,
            mu_static=cfg.hil.adhesion.mu_static,
            filter_enabled=cfg.hil.filter.enabled,
        )
        self._register_ports(HIL_INPUTS, Fmi2Causality.input)
        self._outputs = hil_outputs()
        self.values.update({p.name: math.nan for p in self._outputs})
        self._register_ports(self._outputs, Fmi2Causality.output)
        self.sim: Any = None

    def exit_initialization_mode(self) -> None:
        from rollerrig.simulation import HilSimulation

        self._demand = HeldTorqueDemand()
        self.sim = HilSimulation(self._scenario(), demand=self._demand)
        self._mu = self.sim.scenario.config.hil.adhesion.mu_static
        self._filter = self.sim.scenario.config.hil.filter.enabled

    def do_step(self, current_time: float, step_size: float) -> bool:
        n = self._samples(current_time, step_size)
        if n is None:
            return False
        v = self.values
        try:
            self._demand.value_full = float(v["torque_demand_full"])
            if v["mu_static"] != self._mu:  # set_mu only on a change: it rebuilds the law
                self.sim.set_mu(float(v["mu_static"]))
                self._mu = v["mu_static"]
            if bool(v["filter_enabled"]) != self._filter:
                self._filter = bool(v["filter_enabled"])
                self.sim.set_filter_enabled(self._filter)
            self.sim.advance((self.sim.ticks + n) * self._dt)
        except Exception as exc:  # noqa: BLE001 - reported to the master as fmi2Error
            return self._fail(exc)
        self.time = self.sim.ticks * self._dt
        last = self.sim.latest()
        v["sample_time"] = last["time"]
        for name, value in last.items():
            if isinstance(value, list):
                for i in range(N_WHEELSETS):
                    v[f"{name}[{i + 1}]"] = value[i]
            elif name not in ("time", "torque_demand_full"):
                v[name] = value
        return True


class RigSlave(ScenarioSlave):
    """``--part rig``: the hardware behind the rig ports (module docstring)."""

    def __init__(self, **kwargs: Any) -> None:
        super().__init__(**kwargs)
        self.values.update({p.name: 0.0 for p in RIG_INPUTS})
        self._register_ports(RIG_INPUTS, Fmi2Causality.input)
        self.values.update({p.name: math.nan for p in RIG_OUTPUTS})
        self._register_ports(RIG_OUTPUTS, Fmi2Causality.output)
        self.rig: Any = None

    def exit_initialization_mode(self) -> None:
        from rollerrig.hardware import build_hardware

        self.rig, self._model = build_hardware(self._scenario())
        self._sample()

    def _sample(self) -> None:
        """The outputs: ``measure()`` and the truth of the rig state now."""
        m = self.rig.measure()
        wheel, gy, imbalance = self.rig.wheelset_truth()
        channels = {
            "roller_speed": m.roller_speed,
            "roller_angle": m.roller_angle,
            "support_force": m.support_force,
            "wheel_speed": wheel,
            "gy_scaled": gy,
            "imbalance_force": imbalance,
        }
        for name, values in channels.items():
            for i, value in enumerate(values):
                self.values[f"{name}[{i + 1}]"] = value

    def do_step(self, current_time: float, step_size: float) -> bool:
        n = self._samples(current_time, step_size)
        if n is None:
            return False
        v = self.values
        roller = [float(v[f"roller_torque_scaled[{i + 1}]"]) for i in range(N_WHEELSETS)]
        motor = [float(v[f"motor_torque_scaled[{i + 1}]"]) for i in range(N_WHEELSETS)]
        target = round(self.time / self._dt) + n
        try:
            self.rig.apply(roller, motor)
            self.rig.advance(target * self._dt)
        except Exception as exc:  # noqa: BLE001 - reported to the master as fmi2Error
            return self._fail(exc)
        self.time = target * self._dt
        self._sample()
        return True


def _dotted(data: dict[str, Any], key: str) -> Any:
    """The value at a dotted key of a nested dict (None where the key is absent)."""
    for part in key.split("."):
        if not isinstance(data, dict) or part not in data:
            return None
        data = data[part]
    return data
