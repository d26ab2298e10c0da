"""The exported FMUs (``rollerrig fmu export``, :mod:`rollerrig.fmu_export`) under an independent
FMI master, fmpy: they validate, and simulated with inputs replaying what the scenario itself
commands they reproduce ``rollerrig run`` of the same scenario (``--part hil``) and the rig's
recorded measurements under the recorded commands (``--part rig``), within 1e-9 relative.

2D Scenario 2 smoke (imbalance stand-in, noise and the filter bank on) shortened to 1 s, the
communication step one HIL sample; one short (0.1 s) 3D check of ``--part rig``.
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pytest

fmpy = pytest.importorskip("fmpy")
pytest.importorskip("pythonfmu")

from fmpy.validation import validate_fmu  # noqa: E402

from rollerrig.cli import main  # noqa: E402
from rollerrig.fmu_export import export_fmu  # noqa: E402
from rollerrig.hil_blocks.diagram import PER_WHEELSET, TRAIN  # noqa: E402
from rollerrig.recorder import TRUTH  # noqa: E402
from rollerrig.scenario import load_scenario  # noqa: E402
from rollerrig.simulation import HilSimulation  # noqa: E402

SCENARIO = "scenario2_imbalance_filter_smoke"
SHORT_2D = ['backend="2d"', "duration=1.0", "metrics.window=[0.5, 1.0]"]
RTOL = 1e-9


def _per_wheelset(record: dict[str, np.ndarray], name: str) -> np.ndarray:
    """The recorded column of an FMU variable name (``torque_real_full[2]`` -> wheelset 2)."""
    base, _, index = name.partition("[")
    values = record[base]
    return values[:, int(index[:-1]) - 1] if index else values


def _assert_close(actual: np.ndarray, expected: np.ndarray, name: str) -> None:
    """Equal within ``RTOL`` of each value, or of the signal's largest value where it crosses zero
    (a relative difference of a value near zero is roundoff, not a different run: measured on the
    3D rig, 1.3e-11 N on a support force of 0.007 N whose run peaks at 0.46 N); NaN where the
    record has NaN (e.g. Gy on 2D rigs)."""
    finite = expected[np.isfinite(expected)]
    scale = float(np.max(np.abs(finite))) if finite.size else 0.0
    np.testing.assert_allclose(actual, expected, rtol=RTOL, atol=RTOL * scale, equal_nan=True, err_msg=name)


@pytest.fixture(scope="module")
def hil_fmu(tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("fmu") / "hil.fmu"
    argv = ["fmu", "export", SCENARIO, "--part", "hil", "--out", str(out)]
    for o in SHORT_2D:
        argv += ["--set", o]
    assert main(argv) == 0
    return out


@pytest.fixture(scope="module")
def reference() -> dict[str, np.ndarray]:
    """``rollerrig run`` of the same scenario: the record of the HIL simulation."""
    sim = HilSimulation(load_scenario(SCENARIO, SHORT_2D))
    record = sim.run(progress=False)
    assert sim.failure is None
    return record


def _demand_input(record: dict[str, np.ndarray]) -> np.ndarray:
    """The scenario's own torque ramp at every HIL sample, as an fmpy input table."""
    table = np.zeros(len(record["time"]), dtype=[("time", float), ("torque_demand_full", float)])
    table["time"] = record["time"]
    table["torque_demand_full"] = record["torque_demand_full"]
    return table


def _replay_demand(
    fmu: Path, record: dict[str, np.ndarray], stop: float = 1.0, start_values: dict[str, object] | None = None
) -> np.ndarray:
    """The FMU run by fmpy with a 1 ms communication step to ``stop``, fed the torque ramp of
    ``record`` (:func:`_demand_input`), its parameters set to ``start_values``."""
    return fmpy.simulate_fmu(
        str(fmu),
        stop_time=stop,
        step_size=1e-3,
        output_interval=1e-3,
        input=_demand_input(record),
        start_values=start_values or {},
    )


def test_docs_list_every_port_and_parameter() -> None:
    """docs/fmi.md's tables name every port and parameter of both directions."""
    from rollerrig.fmu_block import PORTS
    from rollerrig.fmu_ports import HIL_INPUTS, PARAMETERS, RIG_INPUTS, RIG_OUTPUTS, hil_outputs

    docs = (Path(__file__).parent.parent / "docs" / "fmi.md").read_text()
    names = {p.name.partition("[")[0] for p in (*HIL_INPUTS, *hil_outputs(), *RIG_INPUTS, *RIG_OUTPUTS)}
    names |= {p.name for p in PARAMETERS} | {p.key for p in PARAMETERS}
    for ports in PORTS.values():
        names |= set(ports.inputs) | set(ports.outputs)
    missing = sorted(n for n in names if f"`{n}" not in docs)
    assert missing == []


def test_exported_fmus_validate(hil_fmu: Path, tmp_path: Path) -> None:
    rig = export_fmu(load_scenario(SCENARIO, SHORT_2D), "rig", tmp_path / "rig.fmu")
    assert validate_fmu(str(hil_fmu)) == []
    assert validate_fmu(str(rig)) == []
    md = fmpy.read_model_description(str(hil_fmu))
    units = {v.name: v.unit for v in md.modelVariables}
    assert units["torque_real_full[1]"] == "N.m" and units["omega_ws[4]"] == "rad/s"
    assert units["train_acceleration"] == "m/s2" and units["initial_omega"] == "rad/s"
    assert md.defaultExperiment.stepSize == "0.001"
    causality = {v.name: v.causality for v in md.modelVariables}
    assert causality["torque_demand_full"] == causality["mu_static"] == "input"
    assert causality["noise_seed"] == "parameter"


def test_hil_fmu_reproduces_the_run(hil_fmu: Path, reference: dict[str, np.ndarray]) -> None:
    result = _replay_demand(hil_fmu, reference)
    n = len(reference["time"])
    assert len(result) == n + 1  # t = 0 and the 1000 communication points after it
    # the outputs at t_c are those of the last tick of the step, sampled at t_c - dt
    np.testing.assert_array_equal(result["sample_time"][1:], reference["time"])
    assert np.isnan(result["sample_time"][0])
    names = [v for v in result.dtype.names if v not in ("time", "sample_time")]
    assert len(names) == 4 * (len(PER_WHEELSET) + len(TRUTH)) + len(TRAIN)  # every recorded signal
    for name in names:
        _assert_close(result[name][1:], _per_wheelset(reference, name), name)
    assert np.max(reference["torque_real_full"]) > 2000.0  # the ramp did run


def test_lower_adhesion_input_is_the_set_run(hil_fmu: Path, reference: dict[str, np.ndarray]) -> None:
    """mu_static = 0.035 through the FMI input from t = 0 gives the run with
    ``--set hil.adhesion.mu_static=0.035`` (mu_dynamic at the scenario's ratio 0.04 / 0.05)."""
    mu = 0.035
    low = HilSimulation(
        load_scenario(
            SCENARIO,
            [*SHORT_2D, f"hil.adhesion.mu_static={mu}", f"hil.adhesion.mu_dynamic={0.04 / 0.05 * mu!r}"],
        )
    ).run(progress=False)
    result = _replay_demand(hil_fmu, reference, start_values={"mu_static": mu})
    torque = result["torque_real_full[1]"][1:]
    np.testing.assert_allclose(torque, low["torque_real_full"][:, 0], rtol=1e-9, atol=1e-9 * np.max(torque))
    late = reference["time"] > 0.8  # mu = 0.035: the anti-skid holds the torque below the demand
    assert np.max(result["sliding[1]"][1:]) == 1 and np.max(reference["sliding"][:, 0]) == 0
    assert np.mean(torque[late]) < 0.95 * np.mean(reference["torque_real_full"][late, 0])


def test_filter_switch_and_parameters(hil_fmu: Path, reference: dict[str, np.ndarray]) -> None:
    """The filter switch off through its input and w_init = 145 rad/s through the FMU parameter
    give the run with ``--set hil.filter.enabled=false hil.initial_omega=145``."""
    expected = HilSimulation(
        load_scenario(SCENARIO, [*SHORT_2D, "hil.filter.enabled=false", "hil.initial_omega=145.0"])
    ).run(progress=False)
    parameters = {"filter_enabled": False, "initial_omega": 145.0}
    result = _replay_demand(hil_fmu, reference, start_values=parameters)
    for name in ("torque_filtered_full[1]", "omega_ws[3]", "train_velocity"):
        _assert_close(result[name][1:], _per_wheelset(expected, name), name)
    # off: the filtered torque is the estimate itself
    np.testing.assert_array_equal(
        result["torque_filtered_full[1]"][1:], result["torque_estimated_full[1]"][1:]
    )


def test_communication_step_multiple_of_dt(hil_fmu: Path, reference: dict[str, np.ndarray]) -> None:
    """A step of 10 samples gives the signals of every 10th tick (the demand held 10 ms: the same
    as the run while the demand is 0, t < 0.5 s); a step of 1.5 samples is refused."""
    result = fmpy.simulate_fmu(str(hil_fmu), stop_time=0.4, step_size=1e-2, output_interval=1e-2)
    np.testing.assert_allclose(result["sample_time"][1:], reference["time"][9:400:10], rtol=1e-12)
    _assert_close(result["omega_hat[1]"][1:], reference["omega_hat"][9:400:10, 0], "omega_hat[1]")
    messages: list[tuple[int, bytes]] = []
    refused = fmpy.simulate_fmu(
        str(hil_fmu),
        stop_time=0.01,
        step_size=1.5e-3,
        output_interval=1.5e-3,
        logger=lambda c, name, status, category, message: messages.append((status, message)),
        debug_logging=True,
    )
    assert np.all(refused["time"] == 0.0)  # fmpy ends the simulation at the failed first step
    assert messages == [
        (
            3,
            b"HilSlave: communication step 0.0015 s is not a whole number of HIL samples hil.dt = 0.001 s "
            b"(use a multiple, e.g. 0.001)",
        )
    ]  # fmi2Error


def test_export_refuses_a_step_off_the_hil_clock(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    argv = ["fmu", "export", SCENARIO, "--part", "rig", "--out", str(tmp_path / "x.fmu"), "--step", "0.0015"]
    assert main(argv) == 2
    assert "whole number of HIL samples" in capsys.readouterr().err
    assert not (tmp_path / "x.fmu").exists()


def test_missing_rollerrig_gives_one_message(hil_fmu: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """Instantiated in a Python where rollerrig cannot be imported, the FMU says what it needs."""
    monkeypatch.setitem(sys.modules, "rollerrig.fmu_slave", None)
    monkeypatch.delitem(sys.modules, "rollerrig_hil_fmu", raising=False)
    messages: list[bytes] = []
    with pytest.raises(Exception, match="instantiate"):
        fmpy.simulate_fmu(
            str(hil_fmu),
            stop_time=0.01,
            logger=lambda c, name, status, category, message: messages.append(message),
            debug_logging=True,
        )
    text = b" ".join(messages).decode()
    assert "runs rollerrig in the Python that loads it" in text and "rollerrig[fmi]" in text


def _rig_reference(
    overrides: list[str], chunk: float = 0.05
) -> tuple[dict[str, np.ndarray], dict[str, np.ndarray], float]:
    """A run of the scenario (advanced in ``chunk`` s, as ``HilSimulation.run``) with the
    measurement the diagram read at every tick (the rig's ``measure()`` again after the tick: the
    same sample) and the torque scale phi_T."""
    measured: dict[str, list[list[float]]] = {"roller_speed": [], "roller_angle": [], "support_force": []}

    def probe(sim: HilSimulation) -> None:
        m = sim.rig.measure()
        for name, rows in measured.items():
            rows.append(list(getattr(m, name)))

    sim = HilSimulation(load_scenario(SCENARIO, overrides), on_tick=probe)
    record = sim.run(progress=False, chunk=chunk)
    assert sim.failure is None
    return record, {k: np.array(v) for k, v in measured.items()}, sim.diagram.phi_T


def _replay_rig(fmu: Path, record: dict[str, np.ndarray], phi_t: float, stop: float) -> np.ndarray:
    """The rig FMU driven by the recorded commands: roller torques and C_s / phi_T per tick."""
    n = len(record["time"])
    fields = [("time", float)]
    fields += [(f"roller_torque_scaled[{i + 1}]", float) for i in range(4)]
    fields += [(f"motor_torque_scaled[{i + 1}]", float) for i in range(4)]
    table = np.zeros(n, dtype=fields)
    table["time"] = record["time"]
    for i in range(4):
        table[f"roller_torque_scaled[{i + 1}]"] = record["roller_torque_scaled"][:, i]
        table[f"motor_torque_scaled[{i + 1}]"] = record["torque_real_full"][:, i] / phi_t
    dt = float(record["time"][1] - record["time"][0])
    return fmpy.simulate_fmu(str(fmu), stop_time=stop, step_size=dt, output_interval=dt, input=table)


def _check_rig(result: np.ndarray, record: dict[str, np.ndarray], measured: dict[str, np.ndarray]) -> None:
    n = len(record["time"])
    for name, values in measured.items():
        for i in range(4):
            _assert_close(result[f"{name}[{i + 1}]"][:n], values[:, i], f"{name}[{i + 1}]")
    for i in range(4):
        _assert_close(result[f"wheel_speed[{i + 1}]"][:n], record["wheel_speed_rig"][:, i], "wheel_speed")
        _assert_close(result[f"gy_scaled[{i + 1}]"][:n], record["gy_scaled"][:, i], "gy_scaled")
    # the estimator's own reading of the measurement: w_hat = -kappa w_rm, one constant rolling-
    # radius ratio kappa per wheelset (the rig's, issue 23)
    kappa = -record["omega_hat"] / measured["roller_speed"]
    np.testing.assert_allclose(kappa, np.broadcast_to(kappa[0], kappa.shape), rtol=1e-12)


def test_rig_fmu_reproduces_the_recorded_measurements(tmp_path: Path) -> None:
    record, measured, phi_t = _rig_reference(SHORT_2D)
    fmu = export_fmu(load_scenario(SCENARIO, SHORT_2D), "rig", tmp_path / "rig.fmu")
    result = _replay_rig(fmu, record, phi_t, 1.0)
    _check_rig(result, record, measured)
    assert np.ptp(measured["support_force"][:, 0]) > 1.0  # the rig was driven


def test_rig_fmu_reproduces_the_3d_rig(tmp_path: Path) -> None:
    """The MDM rig in Exudyn (front bogie) with the 2D rear bogie, 0.1 s. The run advances in
    chunks of one communication step, as the FMU does: each ``advance`` is a new Exudyn
    ``SolveDynamic``, and with 50 ms chunks the roundoff differs (measured: 3.4e-11 N on a
    support force of 0.011 N near its zero crossing, 3e-9 relative there)."""
    overrides = ["duration=0.1", "metrics.window=[0.0, 0.1]"]
    record, measured, phi_t = _rig_reference(overrides, chunk=1e-3)
    fmu = export_fmu(load_scenario(SCENARIO, overrides), "rig", tmp_path / "rig3d.fmu")
    result = _replay_rig(fmu, record, phi_t, 0.1)
    _check_rig(result, record, measured)
    assert np.all(np.isfinite(measured["support_force"]))


def test_hil_fmu_reproduces_the_3d_run(tmp_path: Path) -> None:
    """The whole 3D loop (MDM rig in Exudyn), 0.1 s, against the simulation advanced to each
    communication point ``k dt`` as the FMU advances it (each ``advance`` is one Exudyn
    ``SolveDynamic``; ends computed as ``t + chunk`` instead change the roundoff: measured
    2.2e-18 m on a Gy of 2.3e-10 m at its zero crossing, 9e-9 relative there)."""
    overrides = ["duration=0.1", "metrics.window=[0.0, 0.1]", "hil.torque_demand.delay=0.0"]
    scenario = load_scenario(SCENARIO, overrides)
    sim = HilSimulation(scenario)
    for k in range(1, 101):
        sim.advance(k * 1e-3)
    reference = sim.record()
    fmu = export_fmu(scenario, "hil", tmp_path / "hil3d.fmu")
    result = _replay_demand(fmu, reference, stop=0.1)
    names = [v for v in result.dtype.names if v not in ("time", "sample_time")]
    for name in names:
        _assert_close(result[name][1:], _per_wheelset(reference, name), name)
    assert np.max(reference["torque_real_full"]) > 400.0  # the ramp from t = 0
