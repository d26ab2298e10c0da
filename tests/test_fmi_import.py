"""FMUs as HIL blocks (``kind = "fmu"``, :mod:`rollerrig.fmu_block`).

References: a pythonfmu FMU re-implementing the paper's torque ramp (section 4) gives the same
run as the built-in :class:`rollerrig.hil_blocks.torque_demand.TorqueRamp` with the same parameters; an
anti-skid FMU wrapping the built-in :class:`rollerrig.hil_blocks.antiskid.AntiSkid` (direct feedthrough
through its getters) gives the built-in run; the Modelica Reference FMU ``Stair``, built here
from its vendored C sources with CMake (``tests/third_party/reference_fmus``, upstream's files
unchanged: their git blob ids are checked against ``UPSTREAM.sha1``), gives its documented
output ``Stair_out.csv`` as the torque demand. Each bad-FMU case gives its one message.

2D Scenario 2 smoke (imbalance stand-in, noise, filter bank) shortened to 1 s.
"""

from __future__ import annotations

import hashlib
import json
import math
import shutil
import subprocess
import sys
import zipfile
from pathlib import Path
from typing import Any
from xml.etree import ElementTree

import numpy as np
import pytest

pytest.importorskip("fmpy")
pythonfmu = pytest.importorskip("pythonfmu")

from rollerrig.cli import main  # noqa: E402
from rollerrig.fmu_block import FmuController, FmuInstance, FmuTorqueDemand, unzip_fmu  # noqa: E402
from rollerrig.hil_blocks.fmu_config import FmuBlockConfig  # noqa: E402
from rollerrig.metrics import compute_metrics  # noqa: E402
from rollerrig.results import to_toml  # noqa: E402
from rollerrig.rig_model.base.config import ConfigError, read_toml  # noqa: E402
from rollerrig.scenario import load_scenario, resolve_scenario_path  # noqa: E402
from rollerrig.simulation import HilSimulation  # noqa: E402

SCENARIO = "scenario2_imbalance_filter_smoke"
SHORT = {"backend": "2d", "duration": 1.0, "metrics": {"window": [0.5, 1.0]}}
REFERENCE_FMUS = Path(__file__).parent / "third_party" / "reference_fmus"

RAMP_SCRIPT = '''
from pythonfmu import Fmi2Causality, Fmi2Slave, Fmi2Variability, Real

PARAMETER = {"causality": Fmi2Causality.parameter, "variability": Fmi2Variability.fixed}
from pythonfmu.enums import Fmi2Status

from rollerrig.fmu_slave import NAMESPACES

NAMESPACES.append(globals())  # pythonfmu 0.7.0 loader (rollerrig.fmu_export)


class PaperRamp(Fmi2Slave):
    """C(t) = 0 for t < delay, min(slope (t - delay), limit) after (paper section 4); output at
    the communication point; doStep fails from t >= fail_at (if >= 0)."""

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.delay, self.slope, self.limit, self.fail_at = 0.5, 5000.0, 20000.0, -1.0
        self.torque = 0.0
        for name in ("delay", "slope", "limit", "fail_at"):
            self.register_variable(Real(name, **PARAMETER))
        self.register_variable(Real("torque", causality=Fmi2Causality.output))

    def _ramp(self, t):
        return 0.0 if t < self.delay else min(self.limit, self.slope * (t - self.delay))

    def exit_initialization_mode(self):
        self.torque = self._ramp(0.0)

    def do_step(self, t, h):
        if 0.0 <= self.fail_at <= t:
            self.log(f"ramp: asked to fail at t = {t}", Fmi2Status.error)
            return False
        self.torque = self._ramp(t + h)
        return True
'''

ANTISKID_SCRIPT = '''
from pythonfmu import Fmi2Causality, Fmi2Slave, Fmi2Variability, Real

PARAMETER = {"causality": Fmi2Causality.parameter, "variability": Fmi2Variability.fixed}

from rollerrig.hil_blocks.antiskid import AntiSkid, AntiSkidConfig
from rollerrig.fmu_slave import NAMESPACES

NAMESPACES.append(globals())  # pythonfmu 0.7.0 loader (rollerrig.fmu_export)
INPUTS = ("demand_full", "omega", "omega_dot", "velocity", "acceleration")


class WrappedAntiSkid(Fmi2Slave):
    """The built-in anti-skid of one wheelset; its outputs at a communication point are those of
    the inputs set there (feedthrough, computed once), doStep moves on."""

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.wheel_radius, self.dt = 0.46, 1e-3
        for name in ("wheel_radius", "dt"):
            self.register_variable(Real(name, **PARAMETER))
        for name in INPUTS:
            setattr(self, name, 0.0)
            self.register_variable(Real(name, causality=Fmi2Causality.input))
        self._out = None
        for i, name in enumerate(("torque_full", "sliding")):
            getter = lambda i=i: self._step()[i]  # noqa: E731
            self.register_variable(Real(name, causality=Fmi2Causality.output, getter=getter))

    def exit_initialization_mode(self):
        self.asd = AntiSkid(AntiSkidConfig(), self.wheel_radius, self.dt)

    def _step(self):
        if self._out is None:
            self._out = self.asd.step_values(*(getattr(self, n) for n in INPUTS))
        return self._out

    def do_step(self, t, h):
        self._step()
        self._out = None
        return True
'''


CONTROLLER_SCRIPT = '''
from pythonfmu import Fmi2Causality, Fmi2Slave, Real

from rollerrig.hil_blocks.controller import Controller, ControllerConfig
from rollerrig.fmu_slave import NAMESPACES
from rollerrig.scenario import load_scenario

NAMESPACES.append(globals())  # pythonfmu 0.7.0 loader (rollerrig.fmu_export)
INPUTS = ("motor_torque_full", "tangential_force_full", "omega_ws", "omega_hat", "omega_roller")


class WrappedController(Fmi2Slave):
    """The built-in controller of one wheelset (the scenario's vehicle and rig, default gains);
    outputs of the inputs set at the communication point (feedthrough), once per point."""

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        for name in INPUTS:
            setattr(self, name, 0.0)
            self.register_variable(Real(name, causality=Fmi2Causality.input))
        self._out = None
        for i, name in ((0, "roller_torque_scaled"), (3, "speed_error")):
            getter = lambda i=i: self._step()[i]  # noqa: E731
            self.register_variable(Real(name, causality=Fmi2Causality.output, getter=getter))

    def exit_initialization_mode(self):
        s = load_scenario("scenario2_imbalance_filter_smoke")
        self.controller = Controller(ControllerConfig(), s.vehicle, s.rig, s.config.hil.dt)

    def _step(self):
        if self._out is None:
            self._out = self.controller.step_values(*(getattr(self, n) for n in INPUTS))
        return self._out

    def do_step(self, t, h):
        self._step()
        self._out = None
        return True
'''

WSP_SCRIPT = '''
from pythonfmu import Fmi2Causality, Fmi2Slave, Fmi2Variability, Integer, Real

PARAMETER = {"causality": Fmi2Causality.parameter, "variability": Fmi2Variability.fixed}

from rollerrig.hil_blocks.wsp import Wsp, WspConfig
from rollerrig.fmu_slave import NAMESPACES

NAMESPACES.append(globals())  # pythonfmu 0.7.0 loader (rollerrig.fmu_export)
INPUTS = ("braking", "omega", "omega_1", "omega_2", "omega_3", "omega_4")


class WrappedWsp(Fmi2Slave):
    """The built-in WSP (default thresholds) of the wheelset whose speed is ``omega``: the built-in
    block of wheelset 0 fed (omega, omega_1..4), the same fastest wheel and own wheel; outputs of
    the inputs set at the communication point (feedthrough), once per point. From
    ``bad_valve_at`` on (if >= 0) the valve output is 7, no valve state."""

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.wheel_radius, self.dt, self.bad_valve_at = 0.46, 1e-3, -1.0
        for name in ("wheel_radius", "dt", "bad_valve_at"):
            self.register_variable(Real(name, **PARAMETER))
        for name in INPUTS:
            setattr(self, name, 0.0)
            self.register_variable(Real(name, causality=Fmi2Causality.input))
        self.t = 0.0
        self._out = None
        self.register_variable(
            Integer(
                "valve",
                causality=Fmi2Causality.output,
                variability=Fmi2Variability.discrete,
                getter=self._valve,
            )
        )
        self.register_variable(
            Real("reference_speed", causality=Fmi2Causality.output, getter=lambda: self._step()[1])
        )

    def exit_initialization_mode(self):
        self.wsp = Wsp(WspConfig(), self.wheel_radius, self.dt, wheelset=0)

    def _valve(self):
        return 7 if 0.0 <= self.bad_valve_at <= self.t else self._step()[0]

    def _step(self):
        if self._out is None:
            speeds = [self.omega, self.omega_1, self.omega_2, self.omega_3, self.omega_4]
            self._out = self.wsp.step_values(self.braking > 0.5, speeds)
        return self._out

    def do_step(self, t, h):
        self._step()
        self._out = None
        self.t = t + h
        return True
'''
BRAKING = "braking_low_adhesion_smoke"
BRAKING_SHORT = ['backend="2d"', "duration=4", "metrics.window=[0.0, 4.0]"]


def _build(script: str, folder: Path, name: str) -> Path:
    """A pythonfmu FMU from ``script`` (module ``name``), written into ``folder``."""
    folder.mkdir(parents=True, exist_ok=True)
    source = folder / f"{name}.py"
    source.write_text(script)
    return Path(pythonfmu.FmuBuilder.build_FMU(source, dest=folder / f"{name}.fmu"))


@pytest.fixture(scope="module")
def ramp_fmu(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return _build(RAMP_SCRIPT, tmp_path_factory.mktemp("ramp"), "paper_ramp")


@pytest.fixture(scope="module")
def stair_fmu(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """The Reference FMU ``Stair`` built from the vendored C sources with CMake."""
    beside = Path(sys.executable).with_name("cmake")  # the PyPI package (a dependency of fmpy)
    cmake = str(beside) if beside.is_file() else shutil.which("cmake")
    assert cmake is not None, "cmake is needed (pip install cmake; it comes with fmpy)"
    build = tmp_path_factory.mktemp("stair_build")
    subprocess.run(
        [cmake, "-S", str(REFERENCE_FMUS), "-B", str(build), "-DCMAKE_BUILD_TYPE=Release"], check=True
    )
    subprocess.run([cmake, "--build", str(build)], check=True)
    fmu = build / "Stair.fmu"
    with zipfile.ZipFile(fmu, "w") as z:
        z.write(REFERENCE_FMUS / "Stair" / "FMI2.xml", "modelDescription.xml")
        z.write(build / "Stair.so", "binaries/linux64/Stair.so")
    return fmu


def test_vendored_reference_fmu_sources_are_upstream_unchanged() -> None:
    """Every vendored file has the git blob id upstream's tree gives it at the recorded commit
    (``sha1(b"blob <size>\\0" + content)``, what ``git hash-object`` prints), and no other source
    or header stands beside them but our ``CMakeLists.txt``."""
    manifest = REFERENCE_FMUS / "UPSTREAM.sha1"
    expected = dict(
        reversed(line.split()) for line in manifest.read_text().splitlines() if not line.startswith("#")
    )
    for name, blob_id in expected.items():
        content = (REFERENCE_FMUS / name).read_bytes()
        assert hashlib.sha1(b"blob %d\0" % len(content) + content).hexdigest() == blob_id, name
    ours = {"CMakeLists.txt", "README.md", "UPSTREAM.sha1"}
    present = {p.relative_to(REFERENCE_FMUS).as_posix() for p in REFERENCE_FMUS.rglob("*") if p.is_file()}
    assert present == set(expected) | ours


def _scenario_file(
    folder: Path,
    hil: dict[str, Any],
    name: str = "fmu_scenario.toml",
    base: str = SCENARIO,
    short: dict[str, Any] = SHORT,
) -> Path:
    """The shipped scenario ``base``, with ``short``'s top-level keys and these ``[hil]``
    sections replaced."""
    data = read_toml(resolve_scenario_path(base))
    data.update(short)
    data["hil"].update(hil)
    path = folder / name
    path.write_text(to_toml(data))
    return path


def _run(path: Path | str, overrides: list[str] | None = None) -> tuple[HilSimulation, dict[str, np.ndarray]]:
    sim = HilSimulation(load_scenario(path, overrides))
    record = sim.run(progress=False)
    return sim, record


def _metrics(sim: HilSimulation, record: dict[str, np.ndarray]) -> dict[str, Any]:
    m = compute_metrics(record, sim.scenario, 1.0)
    return {k: v for k, v in m.items() if isinstance(v, float)}


def test_ramp_fmu_gives_the_built_in_run(ramp_fmu: Path, tmp_path: Path) -> None:
    section = {
        "kind": "fmu",
        "file": str(ramp_fmu),
        "variables": {"torque_full": "torque"},
        "parameters": {"delay": 0.3, "slope": 6000.0, "limit": 15000.0},
    }
    sim, record = _run(_scenario_file(tmp_path, {"torque_demand": section}))
    assert sim.failure is None
    builtin = {"delay": 0.3, "slope": 6000.0, "limit": 15000.0}
    ref_sim, reference = _run(_scenario_file(tmp_path, {"torque_demand": builtin}, "builtin.toml"))
    # the FMU evaluates the ramp at t_k + dt, the built-in block at (k + 1) dt: equal within rounding
    np.testing.assert_allclose(
        record["torque_demand_full"], reference["torque_demand_full"], rtol=1e-12, atol=1e-9
    )
    np.testing.assert_allclose(
        record["torque_real_full"], reference["torque_real_full"], rtol=1e-9, atol=1e-6
    )
    metrics, expected = _metrics(sim, record), _metrics(ref_sim, reference)
    assert metrics.keys() == expected.keys() and len(metrics) > 5
    for key, value in expected.items():
        assert metrics[key] == pytest.approx(value, rel=1e-9, abs=1e-9), key
    assert reference["torque_demand_full"][-1] == pytest.approx(6000.0 * (0.999 - 0.3))


def test_reset_starts_the_fmu_again_with_its_parameters(ramp_fmu: Path) -> None:
    config = FmuBlockConfig(
        kind="fmu", file=str(ramp_fmu), variables={"torque_full": "torque"}, parameters={"delay": 0.001}
    )
    block = FmuTorqueDemand(FmuInstance(config, "torque_demand", 1e-3, "reset", unzip_fmu(ramp_fmu, "ramp")))
    first = [block.step_values(k * 1e-3) for k in range(5)]
    block.reset()
    assert [block.step_values(k * 1e-3) for k in range(5)] == first
    assert first == pytest.approx([0.0, 0.0, 5.0, 10.0, 15.0])  # slope 5000 N m/s from 1 ms on


def test_antiskid_fmu_gives_the_built_in_run(tmp_path: Path) -> None:
    """At mu = 0.035 the anti-skid slides and modulates: the FMU of it, one instance per
    wheelset, gives the built-in run exactly (same arithmetic, inputs passed as doubles)."""
    fmu = _build(ANTISKID_SCRIPT, tmp_path / "asd", "wrapped_antiskid")
    section = {"kind": "fmu", "file": str(fmu), "parameters": {"wheel_radius": 0.46, "dt": 1e-3}}
    mu = {"mu_static": 0.035, "mu_dynamic": 0.028}
    sim, record = _run(_scenario_file(tmp_path, {"antiskid": section, "adhesion": mu}))
    assert sim.failure is None
    ref_sim, reference = _run(_scenario_file(tmp_path, {"adhesion": mu}, "builtin.toml"))
    assert np.max(reference["sliding"]) == 1
    np.testing.assert_array_equal(record["torque_real_full"], reference["torque_real_full"])
    np.testing.assert_array_equal(record["sliding"], reference["sliding"])
    assert _metrics(sim, record) == _metrics(ref_sim, reference)


def test_controller_fmu_gives_the_built_in_run(tmp_path: Path) -> None:
    """The controller as an FMU (the built-in one wrapped, one instance per wheelset, its
    ``speed_error`` output left unmapped-by-name and so read): the built-in run bit for bit."""
    fmu = _build(CONTROLLER_SCRIPT, tmp_path / "ctrl", "wrapped_controller")
    sim, record = _run(_scenario_file(tmp_path, {"controller": {"kind": "fmu", "file": str(fmu)}}))
    assert sim.failure is None
    ref_sim, reference = _run(_scenario_file(tmp_path, {}, "builtin.toml"))
    for name in ("roller_torque_scaled", "speed_error", "omega_hat", "torque_filtered_full"):
        np.testing.assert_array_equal(record[name], reference[name], err_msg=name)
    assert _metrics(sim, record) == _metrics(ref_sim, reference)
    assert np.ptp(reference["roller_torque_scaled"][:, 0]) > 0.1  # the controller acted (N m, scaled)


class _RecordingFmu:
    """A stand-in :class:`FmuInstance`: records the inputs by port, gives fixed outputs."""

    def __init__(self, outputs: list[float | None]) -> None:
        self.outputs, self.inputs = outputs, {}

    def step(self, inputs: dict[str, float]) -> list[float | None]:
        self.inputs = inputs
        return self.outputs


@pytest.mark.parametrize(("error_output", "speed_error"), [(None, 150.5 - 149.25), (0.125, 0.125)])
def test_controller_stand_in_names_its_inputs_by_port(error_output: float | None, speed_error: float) -> None:
    """The inputs go to the FMU by the ports' names in order; without a ``speed_error`` output
    the speed error is its definition ``omega_ws - omega_hat`` (paper 3.3), with one the FMU's."""
    fmu = _RecordingFmu([7.5, error_output])
    out = FmuController(fmu).step_values(2000.0, 4300.0, 150.5, 149.25, -150.0)
    assert fmu.inputs == {
        "motor_torque_full": 2000.0,
        "tangential_force_full": 4300.0,
        "omega_ws": 150.5,
        "omega_hat": 149.25,
        "omega_roller": -150.0,
    }
    assert out[0] == 7.5 and math.isnan(out[1]) and math.isnan(out[2]) and out[3:] == (speed_error, False)


@pytest.fixture(scope="module")
def wsp_fmu(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return _build(WSP_SCRIPT, tmp_path_factory.mktemp("wsp"), "wrapped_wsp")


def test_wsp_fmu_gives_the_built_in_run(wsp_fmu: Path, tmp_path: Path) -> None:
    """Full-service braking at mu 0.05: the WSP as an FMU (the built-in one wrapped, one instance
    per wheelset, told its own wheel by the ``omega`` input) holds, dumps and refills exactly as
    the built-in WSP: the valve states, pressures, wheel speeds and the reference speed bit for
    bit, and the metrics equal."""
    section = {"kind": "fmu", "file": str(wsp_fmu), "parameters": {"wheel_radius": 0.46, "dt": 1e-3}}
    sim = HilSimulation(
        load_scenario(_scenario_file(tmp_path, {"wsp": section}, "wsp_fmu.toml", BRAKING, {}), BRAKING_SHORT)
    )
    record = sim.run(progress=False)
    assert sim.failure is None
    ref_sim = HilSimulation(load_scenario(BRAKING, BRAKING_SHORT))
    reference = ref_sim.run(progress=False)
    for i in range(4):  # every wheelset's WSP went through all four valve states
        assert set(np.unique(reference["wsp_state"][:, i])) == {0.0, 1.0, 2.0, 3.0}
    for name in ("wsp_state", "wsp_reference_speed", "brake_pressure", "omega_ws", "torque_real_full"):
        np.testing.assert_array_equal(record[name], reference[name], err_msg=name)
    assert compute_metrics(record, sim.scenario, 1.0) == compute_metrics(reference, ref_sim.scenario, 1.0)


def test_a_wsp_valve_that_is_no_state_stops_the_run_with_one_message(wsp_fmu: Path, tmp_path: Path) -> None:
    section = {
        "kind": "fmu",
        "file": str(wsp_fmu),
        "parameters": {"wheel_radius": 0.46, "dt": 1e-3, "bad_valve_at": 0.25},
    }
    sim = HilSimulation(
        load_scenario(
            _scenario_file(tmp_path, {"wsp": section}, "bad_valve.toml", BRAKING, {}), BRAKING_SHORT
        )
    )
    record = sim.run(progress=False)
    assert sim.failure is not None
    assert f"{wsp_fmu} ([hil.wsp]): output 'valve' = 7.0 at t = 0.25 s is not a valve state" in sim.failure
    assert record["time"][-1] == pytest.approx(0.249)  # the ticks before are kept


def test_reference_fmu_stair_as_torque_demand(stair_fmu: Path, tmp_path: Path) -> None:
    """Stair's ``counter`` (Integer output, documented in Stair_out.csv: 1 from t = 0, one more
    every second) as the demand [N m]: at every HIL sample the value of the documented table."""
    section = {"kind": "fmu", "file": str(stair_fmu), "variables": {"torque_full": "counter"}}
    path = _scenario_file(tmp_path, {"torque_demand": section})
    sim = HilSimulation(load_scenario(path, ["duration=2.5", "metrics.window=[0.5, 2.5]"]))
    record = sim.run(progress=False)
    assert sim.failure is None
    table = np.loadtxt(REFERENCE_FMUS / "Stair" / "Stair_out.csv", delimiter=",", skiprows=1)
    t = record["time"]
    # the documented output, a step function held between its rows (events at whole seconds)
    documented = table[np.searchsorted(table[:, 0], t + 1e-9, side="right") - 1, 1]
    np.testing.assert_array_equal(record["torque_demand_full"], documented)
    assert set(np.unique(documented)) == {1.0, 2.0, 3.0}


# ---------------------------------------------------------------- bad FMUs


def _rewrite(fmu: Path, out: Path, edit: Any) -> Path:
    """A copy of ``fmu`` whose modelDescription.xml is passed through ``edit(root)``."""
    with zipfile.ZipFile(fmu) as src, zipfile.ZipFile(out, "w") as dst:
        for item in src.infolist():
            data = src.read(item)
            if item.filename == "modelDescription.xml":
                root = ElementTree.fromstring(data)
                edit(root)
                data = ElementTree.tostring(root, encoding="UTF-8", xml_declaration=True)
            dst.writestr(item, data)
    return out


def _with_unit(unit: str) -> Any:
    def edit(root: ElementTree.Element) -> None:
        units = ElementTree.Element("UnitDefinitions")
        ElementTree.SubElement(units, "Unit", name=unit)
        root.insert(1, units)
        for var in root.iter("ScalarVariable"):
            if var.get("name") == "torque":
                var.find("Real").set("unit", unit)

    return edit


def _bad(tmp_path: Path, section: dict[str, Any]) -> str:
    with pytest.raises(ConfigError) as info:
        HilSimulation(load_scenario(_scenario_file(tmp_path, {"torque_demand": section})))
    return str(info.value)


def test_not_an_fmu(tmp_path: Path) -> None:
    text = tmp_path / "notes.fmu"
    text.write_text("not a zip")
    message = _bad(tmp_path, {"kind": "fmu", "file": "notes.fmu"})
    assert message == f"{text} ([hil.torque_demand]): not an FMU (not a zip archive)"
    zipped = tmp_path / "empty.fmu"
    with zipfile.ZipFile(zipped, "w") as z:
        z.writestr("readme.txt", "x")
    message = _bad(tmp_path, {"kind": "fmu", "file": str(zipped)})
    assert message.endswith("not an FMU (no modelDescription.xml in the archive)")


def test_missing_variable(ramp_fmu: Path, tmp_path: Path) -> None:
    message = _bad(tmp_path, {"kind": "fmu", "file": str(ramp_fmu)})  # torque_full not mapped
    assert (
        message
        == f"{ramp_fmu} ([hil.torque_demand]): variable 'torque_full' (port torque_full) not found in the FMU"
    )
    message = _bad(tmp_path, {"kind": "fmu", "file": str(ramp_fmu), "variables": {"torq": "torque"}})
    assert "variables maps 'torq', not a port of torque_demand (t, torque_full)" in message


def test_wrong_causality(ramp_fmu: Path, tmp_path: Path) -> None:
    message = _bad(tmp_path, {"kind": "fmu", "file": str(ramp_fmu), "variables": {"torque_full": "slope"}})
    assert message.endswith(
        "variable 'slope' (port torque_full) has causality 'parameter', expected 'output'"
    )
    section = {"kind": "fmu", "file": str(ramp_fmu), "variables": {"torque_full": "torque"}}
    message = _bad(tmp_path, {**section, "parameters": {"torque": 1.0}})
    assert message.endswith("parameter 'torque' is causality 'output', not an FMU parameter")


def test_unit_mismatch(ramp_fmu: Path, tmp_path: Path) -> None:
    section = {"kind": "fmu", "variables": {"torque_full": "torque"}}
    kilo = _rewrite(ramp_fmu, tmp_path / "kilo.fmu", _with_unit("kN.m"))
    message = _bad(tmp_path, {**section, "file": str(kilo)})
    assert message == (
        f"{kilo} ([hil.torque_demand]): variable 'torque' (port torque_full) has unit 'kN.m', expected 'N.m'"
    )
    same = _rewrite(ramp_fmu, tmp_path / "newton.fmu", _with_unit("N.m"))  # the port's unit: accepted
    HilSimulation(load_scenario(_scenario_file(tmp_path, {"torque_demand": {**section, "file": str(same)}})))


def test_failed_do_step_keeps_what_was_written(
    ramp_fmu: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    section = {
        "kind": "fmu",
        "file": str(ramp_fmu),
        "variables": {"torque_full": "torque"},
        "parameters": {"fail_at": 0.6},
    }
    out = tmp_path / "out"
    assert (
        main(
            [
                "run",
                str(_scenario_file(tmp_path, {"torque_demand": section})),
                "--out",
                str(out),
                "--quiet",
                "--no-plots",
            ]
        )
        == 1
    )
    err = capsys.readouterr().err
    assert f"{ramp_fmu} ([hil.torque_demand]): the FMU failed at t = 0.6 s" in err
    assert "ramp: asked to fail at t = 0.6" in err  # the FMU's own log message
    assert json.loads((out / "metrics.json").read_text())["status"] != "complete"
    rows = np.loadtxt(out / "timeseries.csv", delimiter=",", skiprows=1)
    assert rows[-1, 0] == pytest.approx(0.599) and len(rows) == 600  # ticks 0 .. 0.599 s kept
    assert math.isclose(rows[-1, 1], 5000.0 * (0.599 - 0.5), rel_tol=1e-9)  # the demand column
