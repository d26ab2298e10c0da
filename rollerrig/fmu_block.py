"""An FMU as a block of the HIL diagram (``kind = "fmu"``, :mod:`rollerrig.hil_blocks.fmu_config`): FMI 2.0
co-simulation through fmpy, one ``doStep`` per HIL tick.

Each HIL tick at ``t_k = k dt`` the block, in the diagram's order (outputs from the current
state and inputs first, then the update, :mod:`rollerrig.hil_blocks.block`)::

    setReal(inputs at t_k)      the block's input ports (those the FMU has)
    getReal(outputs)            the outputs at the communication point t_k
    doStep(t_k, dt)             the FMU's state to t_k+1

so an FMU whose outputs follow its inputs at the same communication point (direct feedthrough,
as FMI 2.0 allows) acts like the built-in block; one that updates its outputs only in ``doStep``
reacts one tick later. The FMU starts at ``t = 0`` (``setupExperiment``), its parameters get the
section's ``parameters`` as start values before initialisation.

Ports (:data:`PORTS`; the FMU variable of port ``p`` is ``variables.get(p, p)``):

    torque_demand  inputs  t [s]
                   outputs torque_full [N.m] (required)
    antiskid       inputs  demand_full [N.m], omega [rad/s], omega_dot [rad/s2],
                           velocity [m/s], acceleration [m/s2]
                   outputs torque_full [N.m] (required, C_s), sliding [1]
    controller     inputs  motor_torque_full [N.m], tangential_force_full [N], omega_ws,
                           omega_hat, omega_roller [rad/s]
                   outputs roller_torque_scaled [N.m] (required, u), speed_error [rad/s]
    wsp            inputs  braking [1] (1 while the brake is demanded, else 0), omega [rad/s]
                           (this wheelset's measured speed), omega_1 .. omega_4 [rad/s] (the
                           measured speeds of the vehicle's four wheelsets)
                   outputs valve [1] (required: 0 apply, 1 hold, 2 dump, 3 refill),
                           reference_speed [m/s]

(meanings: ``docs/fmi.md``). An input port the FMU lacks is not sent (unless the section maps
it: then it must exist); for an optional output it lacks the adapter says what it records (the
anti-skid's ``sliding`` 0, the controller's ``speed_error`` its definition ``w_ws - w_hat``, the
WSP's ``reference_speed`` NaN). Inputs are Real variables, outputs Real or Integer (read as a
float). One anti-skid, one controller and one WSP FMU instance per wheelset. A WSP valve output
that is not one of the four states is a :class:`FmuBlockError` at the tick it appears.

Checks when the block is built, each one :class:`FmuBlockError` (a
:class:`rollerrig.rig_model.base.config.ConfigError`: nothing runs) naming the FMU and the variable: not
an FMU (not a zip with a ``modelDescription.xml``, or not FMI 2.0 co-simulation), a mapped
port that is not one of the block's, a missing variable, an input port on a variable that is
not ``causality="input"``, an output port on one that is not ``"output"``, a declared unit that
is not the port's, a parameter that is not ``causality="parameter"``. A failed ``doStep`` at run
time raises it too, with the time and the FMU's own log messages: the simulation stops there
and keeps what it recorded (:meth:`rollerrig.simulation.HilSimulation.run`).
"""

from __future__ import annotations

import atexit
import shutil
import zipfile
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, ClassVar

from rollerrig.fmu_ports import fmi_unit
from rollerrig.hil_blocks.brake import APPLY, DUMP, HOLD, REFILL
from rollerrig.hil_blocks.fmu_config import FmuBlockConfig
from rollerrig.rig_model.base.config import ConfigError
from rollerrig.rig_model.base.vehicle import N_WHEELSETS
from rollerrig.scenario import Scenario


class FmuBlockError(ConfigError):
    """A bad FMU block: one message naming the FMU and the variable (module docstring)."""


@dataclass(frozen=True)
class BlockPorts:
    """The ports of a block kind: inputs and outputs (name -> project unit), required outputs."""

    inputs: dict[str, str]
    outputs: dict[str, str]
    required: tuple[str, ...]


PORTS: dict[str, BlockPorts] = {
    "torque_demand": BlockPorts({"t": "s"}, {"torque_full": "N m"}, ("torque_full",)),
    "antiskid": BlockPorts(
        {
            "demand_full": "N m",
            "omega": "rad/s",
            "omega_dot": "rad/s^2",
            "velocity": "m/s",
            "acceleration": "m/s^2",
        },
        {"torque_full": "N m", "sliding": "-"},
        ("torque_full",),
    ),
    "controller": BlockPorts(
        {
            "motor_torque_full": "N m",
            "tangential_force_full": "N",
            "omega_ws": "rad/s",
            "omega_hat": "rad/s",
            "omega_roller": "rad/s",
        },
        {"roller_torque_scaled": "N m", "speed_error": "rad/s"},
        ("roller_torque_scaled",),
    ),
    "wsp": BlockPorts(
        {"braking": "-", "omega": "rad/s", **{f"omega_{j + 1}": "rad/s" for j in range(N_WHEELSETS)}},
        {"valve": "-", "reference_speed": "m/s"},
        ("valve",),
    ),
}
#: The valve states a WSP FMU may give (:mod:`rollerrig.hil_blocks.brake`).
VALVE_STATES = (APPLY, HOLD, DUMP, REFILL)


class FmuInstance:
    """One instance of an FMI 2.0 co-simulation FMU wired to a block's ports (module docstring)."""

    def __init__(self, config: FmuBlockConfig, block: str, dt: float, instance: str, unzipped: Path) -> None:
        self.name = f"{config.file} ([hil.{block}])"
        try:
            from fmpy import read_model_description
            from fmpy.fmi2 import FMU2Slave, fmi2CallbackFunctions, fmi2CallbackLoggerTYPE
        except ImportError:
            raise FmuBlockError(
                f"{self.name}: FMU blocks need fmpy: pip install 'rollerrig[fmi]' (docs/fmi.md)"
            ) from None
        self.dt = dt
        self.messages: list[str] = []
        md = _model_description(read_model_description, unzipped, self.name)
        ports = PORTS[block]
        for port in config.variables:
            if port not in ports.inputs and port not in ports.outputs:
                known = ", ".join([*ports.inputs, *ports.outputs])
                raise FmuBlockError(f"{self.name}: variables maps '{port}', not a port of {block} ({known})")
        by_name = {v.name: v for v in md.modelVariables}
        self._inputs: list[tuple[str, int]] = []
        for port, unit in ports.inputs.items():
            var = self._variable(by_name, config, port, "input", unit, required=port in config.variables)
            if var is not None:
                self._inputs.append((port, var.valueReference))
        self._outputs: list[tuple[str, int] | None] = []  # (type, value reference) per output port
        for port, unit in ports.outputs.items():
            var = self._variable(by_name, config, port, "output", unit, required=port in ports.required)
            self._outputs.append(None if var is None else (var.type, var.valueReference))
        self._parameters: list[tuple[Any, float | int | bool]] = []
        for pname, value in config.parameters.items():
            var = by_name.get(pname)
            if var is None or var.causality != "parameter":
                what = "missing" if var is None else f"causality '{var.causality}'"
                raise FmuBlockError(f"{self.name}: parameter '{pname}' is {what}, not an FMU parameter")
            self._parameters.append((var, value))

        def logger(component: Any, name: bytes, status: int, category: bytes, message: bytes) -> None:
            self.messages.append(message.decode("utf-8", "replace"))

        self._callbacks = fmi2CallbackFunctions()
        self._callbacks.logger = fmi2CallbackLoggerTYPE(logger)
        try:  # loads the FMU's binary for this platform, then instantiates it
            self.fmu = FMU2Slave(
                guid=md.guid,
                unzipDirectory=str(unzipped),
                modelIdentifier=md.coSimulation.modelIdentifier,
                instanceName=instance,
            )
            self.fmu.instantiate(callbacks=self._callbacks, loggingOn=True)
        except Exception as exc:  # noqa: BLE001 - fmpy raises plain Exception / OSError
            raise FmuBlockError(f"{self.name}: could not instantiate the FMU: {exc}{self._log()}") from None
        self._initialise()
        self._input_refs = [vr for _, vr in self._inputs]
        self._real_refs = [o[1] for o in self._outputs if o is not None and o[0] == "Real"]
        self._integer_refs = [o[1] for o in self._outputs if o is not None and o[0] == "Integer"]
        self._k = 0

    def _variable(
        self,
        by_name: dict[str, Any],
        config: FmuBlockConfig,
        port: str,
        causality: str,
        unit: str,
        required: bool,
    ) -> Any:
        name = config.variables.get(port, port)
        var = by_name.get(name)
        if var is None:
            if required:
                raise FmuBlockError(f"{self.name}: variable '{name}' (port {port}) not found in the FMU")
            return None
        if var.causality != causality:
            raise FmuBlockError(
                f"{self.name}: variable '{name}' (port {port}) has causality '{var.causality}', "
                f"expected '{causality}'"
            )
        declared = var.unit or (var.declaredType.unit if var.declaredType is not None else None)
        if declared and declared != fmi_unit(unit):
            raise FmuBlockError(
                f"{self.name}: variable '{name}' (port {port}) has unit '{declared}', "
                f"expected '{fmi_unit(unit)}'"
            )
        allowed = ("Real",) if causality == "input" else ("Real", "Integer")
        if var.type not in allowed:
            raise FmuBlockError(
                f"{self.name}: variable '{name}' (port {port}) is a {var.type}, "
                f"expected {' or '.join(allowed)}"
            )
        return var

    def _log(self) -> str:
        return f" (FMU log: {' | '.join(self.messages[-5:])})" if self.messages else ""

    def _initialise(self) -> None:
        """Set up the experiment from ``t = 0``, the parameters' start values, initialise."""
        fmu = self.fmu
        setters = {"Real": fmu.setReal, "Integer": fmu.setInteger, "Boolean": fmu.setBoolean}
        try:
            fmu.setupExperiment(startTime=0.0)
            fmu.enterInitializationMode()
            for var, value in self._parameters:
                setters[var.type]([var.valueReference], [value])
            fmu.exitInitializationMode()
        except Exception as exc:  # noqa: BLE001 - FMICallException and ctypes errors alike
            raise FmuBlockError(f"{self.name}: could not initialise the FMU: {exc}{self._log()}") from None
        self._k = 0

    def reset(self) -> None:
        """Back to ``t = 0`` (``fmi2Reset`` and a new initialisation, parameters included)."""
        self.fmu.reset()
        self._initialise()

    @property
    def time(self) -> float:
        """The communication point [s] of the next :meth:`step`."""
        return self._k * self.dt

    def step(self, inputs: dict[str, float]) -> list[float | None]:
        """Set the inputs, read the outputs at this communication point, then ``doStep`` by ``dt``;
        the outputs in the order of the block's output ports (None for an absent optional one)."""
        fmu, t = self.fmu, self.time
        try:
            if self._input_refs:
                fmu.setReal(self._input_refs, [inputs[port] for port, _ in self._inputs])
            reals = iter(fmu.getReal(self._real_refs) if self._real_refs else ())
            integers = iter(fmu.getInteger(self._integer_refs) if self._integer_refs else ())
            out = [
                None if o is None else float(next(reals if o[0] == "Real" else integers))
                for o in self._outputs
            ]
            fmu.doStep(currentCommunicationPoint=t, communicationStepSize=self.dt)
        except Exception as exc:  # noqa: BLE001 - FMICallException and ctypes errors alike
            raise FmuBlockError(f"{self.name}: the FMU failed at t = {t:.6g} s: {exc}{self._log()}") from None
        self._k += 1
        return out


class _FmuStandIn:
    """What the FMU stand-ins of the blocks share: their :class:`FmuInstance`, ``reset()``, and one
    step of the block's inputs given in the order of ``PORTS[KIND].inputs`` (the WSP, whose inputs
    are the wheel speeds by name, builds its own)."""

    KIND: ClassVar[str]

    def __init__(self, fmu: FmuInstance) -> None:
        self.fmu = fmu

    def reset(self) -> None:
        self.fmu.reset()

    def _step(self, *inputs: float) -> list[float | None]:
        """:meth:`FmuInstance.step` of ``inputs``, named by the block kind's input ports in order."""
        return self.fmu.step(dict(zip(PORTS[self.KIND].inputs, inputs, strict=True)))


class FmuTorqueDemand(_FmuStandIn):
    """``[hil.torque_demand] kind = "fmu"``: the demand from an FMU (module docstring)."""

    KIND = "torque_demand"

    def step_values(self, t: float) -> float:
        """Demanded torque [N m, full scale] at ``t`` [s]."""
        return self._step(t)[0]


class FmuAntiSkid(_FmuStandIn):
    """``[hil.antiskid] kind = "fmu"``: one wheelset's anti-skid from an FMU (module docstring);
    the speed and acceleration errors and the limit, which an FMU need not give, are NaN."""

    KIND = "antiskid"

    def step_values(self, *inputs: float) -> tuple[float, int, float, float, float]:
        """One tick of the inputs of :class:`rollerrig.hil_blocks.diagram.AntiSkidBlock` (the
        ports ``PORTS["antiskid"].inputs``, in order): its outputs."""
        torque, sliding = self._step(*inputs)
        nan = float("nan")
        return torque, 0 if sliding is None else round(sliding), nan, nan, nan


#: where the controller's ``omega_ws`` and ``omega_hat`` stand among its inputs
_OMEGA_WS, _OMEGA_HAT = (list(PORTS["controller"].inputs).index(port) for port in ("omega_ws", "omega_hat"))


class FmuController(_FmuStandIn):
    """``[hil.controller] kind = "fmu"``: one wheelset's controller from an FMU (module docstring);
    the linear and switching terms, which an FMU need not give, are NaN, the saturation flag
    False; without a ``speed_error`` output the speed error is its definition
    ``omega_ws - omega_hat`` (paper 3.3)."""

    KIND = "controller"

    def step_values(self, *inputs: float) -> tuple[float, float, float, float, bool]:
        """One tick of the inputs of :class:`rollerrig.hil_blocks.diagram.ControllerBlock` (the
        ports ``PORTS["controller"].inputs``, in order): its outputs."""
        torque, error = self._step(*inputs)
        nan = float("nan")
        if error is None:
            error = inputs[_OMEGA_WS] - inputs[_OMEGA_HAT]
        return torque, nan, nan, error, False


class FmuWsp(_FmuStandIn):
    """``[hil.wsp] kind = "fmu"``: the WSP of wheelset ``wheelset`` (0-based) from an FMU (module
    docstring); the slip speed and the wheel deceleration, which an FMU need not give, are NaN,
    and so is the reference speed without a ``reference_speed`` output."""

    def __init__(self, fmu: FmuInstance, wheelset: int) -> None:
        super().__init__(fmu)
        self.wheelset = wheelset

    def step_values(self, braking: bool, wheel_speeds: Sequence[float]) -> tuple[int, float, float, float]:
        inputs = {f"omega_{j + 1}": w for j, w in enumerate(wheel_speeds)}
        inputs["braking"] = 1.0 if braking else 0.0
        inputs["omega"] = wheel_speeds[self.wheelset]
        t = self.fmu.time
        valve, v_ref = self.fmu.step(inputs)
        if valve not in VALVE_STATES:
            raise FmuBlockError(
                f"{self.fmu.name}: output 'valve' = {valve!r} at t = {t:.6g} s is not a valve state "
                f"(0 apply, 1 hold, 2 dump, 3 refill)"
            )
        nan = float("nan")
        return int(valve), nan if v_ref is None else v_ref, nan, nan


def unzip_fmu(file: Path, name: str) -> Path:
    """The FMU extracted into a temporary folder (removed at exit); :class:`FmuBlockError` if the
    file is missing or not a zip with a ``modelDescription.xml``."""
    import tempfile

    if not file.is_file():
        raise FmuBlockError(f"{name}: file not found")
    if not zipfile.is_zipfile(file):
        raise FmuBlockError(f"{name}: not an FMU (not a zip archive)")
    with zipfile.ZipFile(file) as z:
        if "modelDescription.xml" not in z.namelist():
            raise FmuBlockError(f"{name}: not an FMU (no modelDescription.xml in the archive)")
        folder = Path(tempfile.mkdtemp(prefix="rollerrig_fmu_"))
        atexit.register(shutil.rmtree, folder, ignore_errors=True)
        z.extractall(folder)
    return folder


def _model_description(read: Any, unzipped: Path, name: str) -> Any:
    try:
        md = read(str(unzipped))
    except Exception as exc:  # noqa: BLE001 - fmpy's parser raises several kinds
        raise FmuBlockError(f"{name}: not a valid FMU model description: {exc}") from None
    if md.fmiVersion != "2.0" or md.coSimulation is None:
        raise FmuBlockError(
            f"{name}: FMI {md.fmiVersion} without FMI 2.0 co-simulation; "
            "rollerrig imports FMI 2.0 co-simulation FMUs"
        )
    return md


@dataclass(frozen=True)
class FmuBlocks:
    """The FMU blocks of a scenario (None where the block is built in)."""

    demand: FmuTorqueDemand | None
    antiskids: list[FmuAntiSkid] | None
    controllers: list[FmuController] | None
    wsps: list[FmuWsp] | None


def fmu_blocks(scenario: Scenario) -> FmuBlocks:
    """The FMU blocks the scenario's ``[hil]`` sections ask for: one instance for the demand, one
    per wheelset for the anti-skid, the controller and the WSP."""
    hil = scenario.config.hil

    def instances(name: str) -> list[FmuInstance] | None:
        section = getattr(hil, name)
        if not isinstance(section, FmuBlockConfig):
            return None
        folder = unzip_fmu(Path(section.file), f"{section.file} ([hil.{name}])")
        count = 1 if name == "torque_demand" else N_WHEELSETS
        return [FmuInstance(section, name, hil.dt, f"{name}{i + 1}", folder) for i in range(count)]

    demand, antiskids, controllers, wsps = (
        instances(n) for n in ("torque_demand", "antiskid", "controller", "wsp")
    )
    return FmuBlocks(
        None if demand is None else FmuTorqueDemand(demand[0]),
        None if antiskids is None else [FmuAntiSkid(f) for f in antiskids],
        None if controllers is None else [FmuController(f) for f in controllers],
        None if wsps is None else [FmuWsp(f, i) for i, f in enumerate(wsps)],
    )
