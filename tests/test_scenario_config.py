"""Scenario files and their validation (rig_model/scenario.py).

Checks: the shipped scenarios carry the paper's Table 1 / section 4 values, each smoke variant
differs from its full scenario only in name, duration and window, bad input gives one
ConfigError naming the key, --set overrides are typed and validated like the file, the 2D
stand-in of the rig imbalance reproduces the centripetal forces it replaces, and the resolved
config written by a run loads back into the same scenario.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from rollerrig.hardware import build_hardware
from rollerrig.results import write_config
from rollerrig.rig_model.base.config import ConfigError
from rollerrig.rig_model.config import DisturbanceConfig
from rollerrig.rig_model.virtual_rig import synthetic_imbalance
from rollerrig.scenario import SCENARIO_DIR, load_scenario, parse_override

PAPER = ("scenario1_hunting", "scenario2_imbalance_nofilter", "scenario2_imbalance_filter")
#: Scenario 2 with out-of-round wheels (issue 20, item 3; docs/disturbances.md)
OUT_OF_ROUND = ("scenario2_polygon_synchronous", "scenario2_wheel_flat_synchronous")
FULL = (
    *PAPER,
    "scenario2_imbalance_synchronous",
    "scenario2_imbalance_robust",
    "scenario2_regulation_filter",
    "scenario2_regulation_synchronous",
    *OUT_OF_ROUND,
)


@pytest.fixture(scope="module")
def scenarios():
    names = [*FULL, *(f"{n}_smoke" for n in FULL)]
    return {n: load_scenario(n) for n in names}


def test_paper_values_table_1(scenarios) -> None:
    for name, s in scenarios.items():
        c = s.config
        assert c.hil.adhesion.mu_static == 0.05, name
        assert c.hil.initial_omega == 150.0, name
        ramp = c.hil.torque_demand
        assert (ramp.delay, ramp.slope, ramp.limit) == (0.5, 5000.0, 20000.0), name
        assert s.rig_model_config().initial_wheel_speed == 150.0
    s1 = scenarios["scenario1_hunting"].config
    assert s1.disturbances.bogie_offset_y == 0.0006
    assert not s1.hil.filter.enabled
    for name in ("scenario2_imbalance_nofilter", "scenario2_imbalance_filter"):
        d = scenarios[name].config.disturbances
        assert all(i.unbalance_left > 0 for i in (*d.wheelset_imbalance, *d.roller_imbalance))
        assert d.bogie_offset_y == 0.0
    assert not scenarios["scenario2_imbalance_nofilter"].config.hil.filter.enabled
    assert scenarios["scenario2_imbalance_filter"].config.hil.filter.enabled
    assert scenarios["scenario2_imbalance_filter"].config.hil.filter.kind == "elliptic_bank"


def test_noise_and_uncertainty_are_on_in_every_scenario(scenarios) -> None:
    """The paper includes measurement noise and parameter uncertainty (3.1.3, 3.4)."""
    for name, s in scenarios.items():
        d = s.config.disturbances
        assert d.noise.enabled and d.noise.w_rm_rms > 0 and d.noise.t_mis_rms > 0, name
        u = d.uncertainty
        assert min(u.mass_std, u.stiffness_std, u.damping_std) > 0, name


def test_canceller_and_regulation_variants(scenarios) -> None:
    """The canceller variants differ from the bank's only in the filter and the acceptance; the
    regulation variants only in the wheelsets' imbalance: 50 g m per wheel plane full scale."""
    c = scenarios
    pairs = (
        ("scenario2_imbalance_filter", "scenario2_imbalance_synchronous"),
        ("scenario2_regulation_filter", "scenario2_regulation_synchronous"),
    )
    for bank, sync in pairs:
        assert c[sync].config.hil.filter.kind == "synchronous" and c[sync].config.hil.filter.enabled
        a, b = c[bank].config.model_dump(), c[sync].config.model_dump()
        for d in (a, b):
            for key in ("name", "description", "acceptance"):
                d.pop(key)
            d["hil"].pop("filter")
        assert a == b, sync
    phi_l4 = c["scenario2_regulation_filter"].rig.scaling.length ** 4
    for name in ("scenario2_regulation_filter", "scenario2_regulation_synchronous"):
        d = c[name].config.disturbances
        for imb in d.wheelset_imbalance:
            assert imb.unbalance_left * phi_l4 == pytest.approx(0.050)
            assert imb.unbalance_right * phi_l4 == pytest.approx(0.050)
        a, b = c[name].config.model_dump(), c["scenario2_imbalance_filter"].config.model_dump()
        for d in (a, b):
            for key in ("name", "description", "acceptance"):
                d.pop(key)
            d["hil"].pop("filter")
            d["disturbances"].pop("wheelset_imbalance")
        assert a == b, name


def test_smoke_variants_differ_only_in_length(scenarios) -> None:
    for name in FULL:
        full = scenarios[name].config.model_dump()
        smoke = scenarios[f"{name}_smoke"].config.model_dump()
        assert smoke["duration"] == 2.0
        for d in (full, smoke):
            for key in ("name", "duration", "metrics"):
                d.pop(key)
        assert smoke == full, name


def test_unknown_key_names_the_key_and_the_allowed_ones(tmp_path: Path) -> None:
    f = tmp_path / "bad.toml"
    f.write_text('name = "x"\nduration = 1.0\n[hil.adhesion]\nmu_statik = 0.05\n')
    with pytest.raises(ConfigError) as err:
        load_scenario(f)
    msg = str(err.value)
    assert "[hil.adhesion.mu_statik] unknown key" in msg and "mu_static" in msg and str(f) in msg


@pytest.mark.parametrize(
    ("scenario", "override", "key", "allowed"),
    [
        (
            "scenario2_imbalance_synchronous_smoke",
            "hil.filter.tracking_tim=0.1",
            "hil.filter.tracking_tim",
            "tracking_time",
        ),
        ("scenario2_imbalance_filter_smoke", "hil.filter.n_bands=3", "hil.filter.n_bands", "ripple_db"),
    ],
)
def test_unknown_key_of_a_filter_kind_names_the_key_as_written(
    scenario: str, override: str, key: str, allowed: str
) -> None:
    """The filter section is a tagged union: the key in the message is the one the user wrote
    (pydantic's location carries the union's tag), with the keys of that kind."""
    with pytest.raises(ConfigError) as err:
        load_scenario(scenario, [override])
    msg = str(err.value)
    assert f"[{key}] unknown key" in msg and allowed in msg, msg
    assert "synchronous." not in msg and "elliptic_bank." not in msg, msg


@pytest.mark.parametrize(
    ("override", "fragment"),
    [
        ("duration=-1", "[duration]"),
        ("hil.adhesion.mu_static=2.0", "[hil.adhesion.mu_static]"),
        ("solver.kind=rk4", "[solver.kind]"),
        ("backend=4d", "[backend]"),
        ("metrics.window=[1.0, 9.0]", "metrics.window"),
        ("solver.step=3e-4", "integer multiple"),
        ("hil.imbalance.mass_eccentricity_scaled=1e-4", "[hil.imbalance] unknown key"),
        ("disturbances.noise.cutoff_hz=600", "Nyquist"),
        ("hil.nonsense=1", "[hil.nonsense] unknown key"),
        ("hil.dt=0.002", "Nyquist"),
    ],
)
def test_bad_overrides_give_one_message(override: str, fragment: str) -> None:
    with pytest.raises(ConfigError) as err:
        load_scenario("scenario1_hunting", [override])
    assert fragment in str(err.value)
    assert "--set" in str(err.value)


def test_variable_solver_step_must_not_exceed_hil_dt() -> None:
    load_scenario("scenario1_hunting", ['solver.kind="variable"', "solver.step=3e-4"])
    with pytest.raises(ConfigError, match="maximum step"):
        load_scenario("scenario1_hunting", ['solver.kind="variable"', "solver.step=2e-3"])


def test_missing_files() -> None:
    with pytest.raises(ConfigError, match="scenario file not found"):
        load_scenario("no_such_scenario")
    with pytest.raises(ConfigError, match="file not found"):
        load_scenario("scenario1_hunting", ['vehicle="vehicles/none.toml"'])


def test_override_values_are_typed() -> None:
    assert parse_override("a.b=2") == (["a", "b"], 2)
    assert parse_override("x=2.5e-4") == (["x"], 2.5e-4)
    assert parse_override("x=true") == (["x"], True)
    assert parse_override('x="implicit"') == (["x"], "implicit")
    assert parse_override("x=implicit") == (["x"], "implicit")
    assert parse_override("x=[1.0, 2]") == (["x"], [1.0, 2])
    for bad in ("novalue", "=3", "a..b=1"):
        with pytest.raises(ConfigError):
            parse_override(bad)
    s = load_scenario("scenario1_hunting", ["duration=3", "metrics.window=[1.0, 3.0]"])
    assert s.config.duration == 3.0 and s.window == (1.0, 3.0)


def _centripetal_force_x(d: DisturbanceConfig, theta: np.ndarray, omega: float) -> np.ndarray:
    """Brute force: x force of every eccentric mass of the front wheelset (turning by +theta
    about y) and the front roller (turning by -theta), summed over the masses, as it appears in
    T_mis (mass times acceleration, with the sign the support/contact supplies)."""
    total = np.zeros_like(theta)
    for imb, sense in ((d.wheelset_imbalance[0], 1.0), (d.roller_imbalance[0], -1.0)):
        for u, phase in ((imb.unbalance_left, imb.phase_left), (imb.unbalance_right, imb.phase_right)):
            # position of the mass in the rotor frame (cos, sin) * e, rotated about +y by angle a:
            # x = e (cos(phase) cos(a) + sin(phase) sin(a))
            a = sense * theta
            x = u * (np.cos(phase) * np.cos(a) + np.sin(phase) * np.sin(a))
            total += -(omega**2) * x
    return total


@pytest.mark.parametrize(
    "tables",
    [
        {"wheelset_imbalance": [{"unbalance_left": 2e-5}, {}], "roller_imbalance": [{}, {}]},
        {
            "wheelset_imbalance": [{}, {}],
            "roller_imbalance": [{"unbalance_right": 3e-5, "phase_right": 1.1}, {}],
        },
        {
            "wheelset_imbalance": [
                {"unbalance_left": 1.2e-5, "unbalance_right": 0.8e-5, "phase_right": 0.4},
                {},
            ],
            "roller_imbalance": [{"unbalance_left": 1e-5, "phase_left": 2.0, "unbalance_right": 5e-6}, {}],
        },
    ],
)
def test_synthetic_imbalance_reproduces_the_centripetal_forces(tables) -> None:
    d = DisturbanceConfig.model_validate(tables)
    p_wheel, p_roller = synthetic_imbalance(d)
    theta = np.linspace(0.0, 4.0 * math.pi, 500)  # the wheel's angle; the roller's is -theta
    omega = 150.0
    expected = _centripetal_force_x(d, theta, omega)
    stand_in = omega**2 * (p_wheel * np.exp(1j * theta) + p_roller * np.exp(-1j * -theta)).imag
    np.testing.assert_allclose(stand_in, expected, atol=1e-12 * omega**2)


def test_pure_couple_gives_no_synthetic_force() -> None:
    d = DisturbanceConfig.model_validate(
        {
            "wheelset_imbalance": [
                {"unbalance_left": 1e-5, "unbalance_right": 1e-5, "phase_right": math.pi},
                {},
            ]
        }
    )
    assert abs(synthetic_imbalance(d)[0]) == pytest.approx(0.0, abs=1e-18)


def test_2d_backend_uses_the_rig_imbalance() -> None:
    """The 2D rigs stand in for the MDM rig's wheelset at their place in the bogie; the 3D
    backend's rear virtual rigs carry none (the rear bogie is never on the MDM rig)."""
    s = load_scenario("scenario2_imbalance_nofilter", ["backend=2d"])
    rigs, model = build_hardware(s)
    assert model is None
    for i, rig in enumerate(rigs.rigs):
        assert rig.imbalance == synthetic_imbalance(s.config.disturbances, i % 2)
        assert abs(rig.imbalance[0]) > 0.0 and abs(rig.imbalance[1]) > 0.0
    combined, model = build_hardware(load_scenario("scenario2_imbalance_nofilter_smoke"))
    assert model is not None and all(r.imbalance == (0j, 0j) for r in combined.secondary.rigs)


def test_resolved_config_loads_back(tmp_path: Path, scenarios) -> None:
    for name in ("scenario1_hunting", "scenario2_imbalance_filter"):
        s = scenarios[name]
        out = tmp_path / name
        out.mkdir()
        write_config(out, s)
        again = load_scenario(out / "config.toml")
        assert again.vehicle == s.vehicle and again.rig == s.rig
        a, b = again.config.model_dump(), s.config.model_dump()
        for d in (a, b):
            d.pop("vehicle")
            d.pop("rig")
        assert a == b


def test_every_scenario_file_is_listed() -> None:
    names = sorted(p.stem for p in SCENARIO_DIR.glob("*.toml"))
    braking = ("braking_low_adhesion", "braking_extremely_low_adhesion", "braking_adhesion_change")
    assert names == sorted([*FULL, *braking, *(f"{n}_smoke" for n in (*FULL, *braking))])


def test_out_of_round_variants_are_scenario2_with_the_published_defects(scenarios) -> None:
    """The out-of-round variants differ from ``scenario2_imbalance_synchronous`` only in the
    wheels' out-of-roundness, the canceller's 4 harmonics and the acceptance (and the wheel flat
    in its contact geometry: the exact scan, docs/scenarios.md, "Tabulated contact geometry"); at
    full scale (lengths x phi_L) the polygon is of order 3 and 0.1 mm, the flat 50 mm long and as
    deep as the sagitta ``L^2 / (8 R)`` of a fresh flat on the 0.46 m wheel (0.68 mm); the rollers
    stay round."""
    ref = scenarios["scenario2_imbalance_synchronous"].config.model_dump()
    assert scenarios["scenario2_wheel_flat_synchronous"].config.model.contact_geometry == "exact"
    for name in OUT_OF_ROUND:
        assert scenarios[name].config.hil.filter.harmonics == 4
        a, b = scenarios[name].config.model_dump(), dict(ref)
        for d in (a, b):
            for key in ("name", "description", "acceptance"):
                d.pop(key)
            d["disturbances"] = {k: v for k, v in d["disturbances"].items() if k != "out_of_round"}
            d["hil"] = {k: v for k, v in d["hil"].items() if k != "filter"}
            d["model"] = {k: v for k, v in d["model"].items() if k != "contact_geometry"}
        assert a == b, name
    phi_l = scenarios["scenario2_polygon_synchronous"].rig.scaling.length
    poly = scenarios["scenario2_polygon_synchronous"].config.disturbances.out_of_round
    assert [(w.polygon_order, w.polygon_amplitude * phi_l) for w in poly.wheelset] == [
        (3, pytest.approx(1e-4))
    ] * 2
    assert not any(r.active for r in poly.roller)
    flat = scenarios["scenario2_wheel_flat_synchronous"].config.disturbances.out_of_round
    front, rear = flat.wheelset
    radius = scenarios["scenario2_wheel_flat_synchronous"].vehicle.wheelset.nominal_wheel_radius
    assert front.flat_length * phi_l == pytest.approx(0.050)
    assert front.flat_depth * phi_l == pytest.approx(0.050**2 / (8 * radius), rel=0.01)
    assert not rear.active and not any(r.active for r in flat.roller)
