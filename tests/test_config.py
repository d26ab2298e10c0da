"""Config loading: defaults load, and every bad-input path gives one clear error naming file and key."""

from __future__ import annotations

from pathlib import Path

import pytest

from rollerrig.rig_model.base.config import ConfigError, load_toml, read_toml
from rollerrig.rig_model.base.rig import RigConfig, load_rig
from rollerrig.rig_model.base.scaling import Scaling
from rollerrig.rig_model.base.vehicle import VehicleConfig, load_vehicle

REFERENCE = Path(__file__).resolve().parents[2] / "shared" / "reference"


def test_default_vehicle_matches_reference_values() -> None:
    """The shipped vehicle file carries the verified Manchester vehicle-1 values of shared/reference."""
    v = load_vehicle("vehicles/manchester_wagon.toml")
    ref_path = REFERENCE / "manchester_benchmark_vehicle1.toml"
    if not ref_path.exists():
        pytest.skip("shared/reference not beside the checkout")
    ref = read_toml(ref_path)
    for section in ("carbody", "bogie", "wheelset"):
        for key in ("mass", "Ixx", "Iyy", "Izz", "cg_height"):
            assert getattr(getattr(v, section), key) == ref[section][key], (section, key)
    for key in ("kx", "ky", "kz", "cx", "cy", "cz"):
        assert getattr(v.primary_suspension, key) == ref["primary_suspension"][key]
    for key in ("kx", "ky", "kz", "cy", "cz"):
        assert getattr(v.secondary_suspension, key) == ref["secondary_suspension"][key]
    assert v.wheelset.nominal_wheel_radius == ref["wheelset"]["nominal_wheel_radius"]
    assert v.geometry.bogie_wheelbase == ref["geometry"]["bogie_wheelbase"]
    assert v.total_mass == pytest.approx(32000 + 2 * 2615 + 4 * 1813)


def test_default_rig_roller_radius_is_scaled_wheel_radius() -> None:
    v = load_vehicle("vehicles/manchester_wagon.toml")
    r = load_rig("rigs/mdm_1to5.toml")
    assert r.scale.phi_L == 5.0
    assert r.roller.radius == pytest.approx(v.wheelset.nominal_wheel_radius / r.scale.phi_L)
    # rail-head centre as on track: gauge face (1.435/2 m) + the head's gauge-point offset 40.35 mm
    head_centre_full = 1.435 / 2 + 0.04035
    assert r.roller.band_half_spacing == pytest.approx(head_centre_full / r.scale.phi_L, abs=2e-6)
    assert r.roller.band_half_spacing > v.geometry.half_tape_circle_spacing / r.scale.phi_L


def test_scaling_factors_are_iwnicki_powers() -> None:
    s = Scaling(5.0)
    assert (s.length, s.time, s.angular_speed, s.velocity) == (5.0, 1.0, 1.0, 5.0)
    assert s.mass == 125.0 and s.weight == 125.0
    assert s.force == 625.0
    assert s.torque == 3125.0 and s.inertia == 3125.0
    assert s.stiffness == 125.0 and s.damping == 125.0
    # consistency: torque = force x length, inertia = mass x length^2, k/m keeps frequencies
    assert s.torque == s.force * s.length
    assert s.inertia == s.mass * s.length**2
    assert s.stiffness / s.mass == 1.0
    with pytest.raises(ValueError, match="phi_L"):
        Scaling(0.0)


def _write_vehicle(tmp_path: Path, old: str, new: str) -> Path:
    text = (Path(__file__).resolve().parents[1] / "data/vehicles/manchester_wagon.toml").read_text()
    assert old in text
    p = tmp_path / "bad.toml"
    p.write_text(text.replace(old, new, 1))
    return p


def test_unknown_key_names_file_key_and_allowed_keys(tmp_path: Path) -> None:
    p = _write_vehicle(tmp_path, "mass = 1813.0", "mas = 1813.0\nmass = 1813.0")
    with pytest.raises(ConfigError) as info:
        load_toml(p, VehicleConfig)
    msg = str(info.value)
    assert str(p) in msg and "[wheelset.mas] unknown key" in msg
    assert "allowed keys here:" in msg and "mass" in msg


@pytest.mark.parametrize(
    ("old", "new", "message"),
    [
        ("kz = 430.0e3", 'kz = "stiff"', r"\[secondary_suspension\.kz\].*number"),  # wrong type
        ("mass = 2615.0", "mass = -2615.0", r"\[bogie\.mass\] Input should be greater than 0"),  # range
        ("Iyy = 112.0", "", r"\[wheelset\.Iyy\] Field required"),  # missing key
        ("0.030, 0.035", "0.035, 0.030", r"\[bump_stops\].*strictly increasing"),  # table order
    ],
    ids=["wrong-type", "out-of-range", "missing-key", "bump-stops-not-increasing"],
)
def test_a_bad_vehicle_value_names_its_key(tmp_path: Path, old: str, new: str, message: str) -> None:
    p = _write_vehicle(tmp_path, old, new)
    with pytest.raises(ConfigError, match=message):
        load_toml(p, VehicleConfig)


def test_missing_file(tmp_path: Path) -> None:
    with pytest.raises(ConfigError, match="file not found"):
        load_toml(tmp_path / "nope.toml", RigConfig)


def test_toml_syntax_error(tmp_path: Path) -> None:
    p = tmp_path / "broken.toml"
    p.write_text("[scale\nphi_L = 5\n")
    with pytest.raises(ConfigError, match="TOML syntax error"):
        load_toml(p, RigConfig)


def test_rig_scale_out_of_range_and_time_scaling_rejected(tmp_path: Path) -> None:
    text = (Path(__file__).resolve().parents[1] / "data/rigs/mdm_1to5.toml").read_text()
    p = tmp_path / "rig.toml"
    p.write_text(text.replace("phi_L = 5.0", "phi_L = 0.5"))
    with pytest.raises(ConfigError, match=r"\[scale\.phi_L\] Input should be greater than 1"):
        load_toml(p, RigConfig)
    p.write_text(text.replace("phi_t = 1.0", "phi_t = 2.0"))
    with pytest.raises(ConfigError, match=r"\[scale\.phi_t\]"):
        load_toml(p, RigConfig)


def test_none_text_is_none_only_where_the_key_admits_none() -> None:
    """TOML has no null: ``"none"`` writes None at a key whose type admits it, and is an error
    naming the key elsewhere."""
    from rollerrig.scenario import load_scenario

    scenario = load_scenario(
        "scenario2_imbalance_filter_smoke",
        ["devices.encoder.counts_per_rev=none", "devices.roller.bandwidth_hz=none"],
    )
    assert scenario.config.devices.encoder.counts_per_rev is None
    assert scenario.config.devices.roller.bandwidth_hz is None
    with pytest.raises(ConfigError, match=r"devices\.latency_ticks"):
        load_scenario("scenario2_imbalance_filter_smoke", ["devices.latency_ticks=none"])
