"""The FMI interface of rollerrig: the port tables of the exported FMUs, their parameters and the
units (FMI 2.0, ``docs/fmi.md``).

Two FMUs can be exported from a scenario (:mod:`rollerrig.fmu_export`):

* ``--part hil``: the whole HIL simulation (rig + diagram + clock). Inputs :data:`HIL_INPUTS`
  (torque demand, adhesion level of the virtual rail, filter switch); outputs every recorded
  signal (:data:`rollerrig.recorder.RECORD_UNITS`) but the demand, per wheelset ``name[i]``,
  ``i = 1..4``.
* ``--part rig``: the hardware behind the rig ports (:class:`rollerrig.hil_blocks.diagram.RigPorts`).
  Inputs :data:`RIG_INPUTS` (roller and bogie motor torques, scaled, per wheelset); outputs
  :data:`RIG_OUTPUTS` (what ``measure()`` gives, then ground truth).

Both take :data:`PARAMETERS`: the scenario's main values by their dotted keys, set as the
scenario's ``--set`` overrides when the FMU is initialised.

Units are FMI unit names (``N.m``, ``m/s2``, ``1``) declared in ``<UnitDefinitions>`` with
their SI base-unit exponents, so that an importing tool can check and convert them;
:func:`fmi_unit` maps the project's unit strings (``"N m"``, ``"m/s^2"``, ``"-"``) to them.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal
from xml.etree.ElementTree import Element, SubElement

from rollerrig.hil_blocks.diagram import TRAIN
from rollerrig.recorder import RECORD_UNITS
from rollerrig.rig_model.base.vehicle import N_WHEELSETS

#: The project's unit strings -> FMI unit names.
_FMI_UNIT_NAMES = {"N m": "N.m", "m/s^2": "m/s2", "-": "1", "N m/s": "N.m/s", "rad/s^2": "rad/s2"}
#: FMI unit name -> SI base-unit exponents (kg, m, s, rad) of its ``<BaseUnit>``, and its
#: ``factor`` to them where it is not 1 (bar = 1e5 Pa).
BASE_UNITS: dict[str, dict[str, int]] = {
    "bar": {"kg": 1, "m": -1, "s": -2, "factor": 100000},
    "s": {"s": 1},
    "m": {"m": 1},
    "rad": {"rad": 1},
    "N": {"kg": 1, "m": 1, "s": -2},
    "N.m": {"kg": 1, "m": 2, "s": -2},
    "N.m/s": {"kg": 1, "m": 2, "s": -3},
    "rad/s": {"rad": 1, "s": -1},
    "m/s": {"m": 1, "s": -1},
    "m/s2": {"m": 1, "s": -2},
    "rad/s2": {"rad": 1, "s": -2},
    "1": {},
}


def fmi_unit(unit: str) -> str:
    """The FMI unit name of a project unit string (``"N m"`` -> ``"N.m"``); FMI names pass."""
    name = _FMI_UNIT_NAMES.get(unit, unit)
    if name not in BASE_UNITS:
        raise ValueError(f"unit {unit!r} has no FMI definition (known: {sorted(BASE_UNITS)})")
    return name


def unit_definitions(units: set[str]) -> Element:
    """The ``<UnitDefinitions>`` element of these FMI unit names, each with its ``<BaseUnit>``."""
    root = Element("UnitDefinitions")
    for name in sorted(units):
        unit = SubElement(root, "Unit", name=name)
        SubElement(unit, "BaseUnit", {k: str(v) for k, v in BASE_UNITS[name].items()})
    return root


@dataclass(frozen=True)
class Port:
    """One FMI variable of an exported FMU: name, project unit string, description."""

    name: str
    unit: str
    description: str
    type: Literal["Real", "Boolean"] = "Real"


@dataclass(frozen=True)
class Parameter:
    """An FMU parameter: its FMI name, the scenario's dotted key it overrides, unit, type."""

    name: str
    key: str
    unit: str
    description: str
    type: Literal["Real", "Integer", "Boolean"] = "Real"


def per_wheelset(name: str, unit: str, description: str) -> list[Port]:
    """``name[1] .. name[4]``: one port per wheelset (1 leads; 1-2 on the MDM rig)."""
    return [Port(f"{name}[{i + 1}]", unit, f"{description}, wheelset {i + 1}") for i in range(N_WHEELSETS)]


#: Inputs of ``--part hil`` (held over each communication step).
HIL_INPUTS: tuple[Port, ...] = (
    Port("torque_demand_full", "N m", "demanded motor torque C per wheelset, full scale (paper 4)"),
    Port(
        "mu_static", "-", "adhesion level of the virtual rail (static friction; mu_dynamic keeps its ratio)"
    ),
    Port("filter_enabled", "-", "disturbance filter on (true) or off", type="Boolean"),
)


def hil_outputs() -> list[Port]:
    """Outputs of ``--part hil``: ``sample_time`` then every recorded signal of the last HIL tick
    of the step (:data:`rollerrig.recorder.RECORD_UNITS`), per wheelset ``name[i]``, but the
    torque demand, which is the input."""
    ports = [Port("sample_time", "s", "sample time of the HIL tick whose signals the outputs give")]
    for name, unit in RECORD_UNITS.items():
        if name in ("time", "torque_demand_full"):
            continue
        if name in _SCALAR_SIGNALS:
            ports.append(Port(name, unit, name))
        else:
            ports += per_wheelset(name, unit, name)
    return ports


_SCALAR_SIGNALS = TRAIN  # the diagram's scalar (train) signals; every other one is per wheelset

#: Inputs of ``--part rig`` (held over each communication step), scaled rig values.
RIG_INPUTS: tuple[Port, ...] = (
    *per_wheelset("roller_torque_scaled", "N m", "roller motor torque about the roller's +y, scaled"),
    *per_wheelset("motor_torque_scaled", "N m", "bogie motor torque on the wheelset, scaled"),
)
#: Outputs of ``--part rig`` at the communication point: ``measure()``, then ground truth.
RIG_OUTPUTS: tuple[Port, ...] = (
    *per_wheelset("roller_speed", "rad/s", "measured roller speed w_rm (noise included)"),
    *per_wheelset("roller_angle", "rad", "measured roller angle (encoder)"),
    *per_wheelset("support_force", "N", "measured tangential support force T_mis, scaled"),
    *per_wheelset("wheel_speed", "rad/s", "truth: wheelset speed"),
    *per_wheelset("gy_scaled", "m", "truth: lateral displacement Gy, scaled (NaN on 2D rigs)"),
    *per_wheelset("imbalance_force", "N", "truth: 2D stand-in imbalance force, scaled"),
)

#: The scenario's main values as FMU parameters (both parts).
PARAMETERS: tuple[Parameter, ...] = (
    Parameter("initial_omega", "hil.initial_omega", "rad/s", "initial wheel speed w_init"),
    Parameter("mu_dynamic", "hil.adhesion.mu_dynamic", "-", "dynamic friction of the adhesion law"),
    Parameter("antiskid_speed_threshold", "hil.antiskid.speed_threshold", "m/s", "anti-skid slip speed"),
    Parameter("antiskid_rate_down", "hil.antiskid.rate_down", "N m/s", "anti-skid torque fall rate"),
    Parameter("antiskid_rate_up", "hil.antiskid.rate_up", "N m/s", "anti-skid torque recovery rate"),
    Parameter("sliding_gain_scaled", "hil.controller.sliding_gain_scaled", "N m", "controller gain k"),
    Parameter("noise_enabled", "disturbances.noise.enabled", "-", "measurement noise on", type="Boolean"),
    Parameter("noise_seed", "disturbances.noise.seed", "-", "measurement noise seed", type="Integer"),
)
