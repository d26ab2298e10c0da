"""Profiles: analytic derivatives, tabulated splines, SIMPACK reader, config builder, bad inputs."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from rollerrig.rig_model.base.rig import load_rig
from rollerrig.rig_model.base.vehicle import ProfileConfig, load_vehicle
from rollerrig.rig_model.profiles import (
    CircularCrown,
    Cone,
    Cylinder,
    Mirrored,
    Profile,
    ProfileError,
    Shifted,
    TabulatedProfile,
    build_profile,
    read_profile_points,
)

DATA = Path(__file__).resolve().parent.parent / "data"
S1002 = DATA / "profiles" / "MBench_S1002_v3.prw"
UIC60 = DATA / "profiles" / "uic60_true.prr"
HEAD = (-0.035, 0.035)  # rail head without the vertical sides (data/rigs/mdm_1to5.toml)
R_WHEEL = 0.46 / 5
R_ROLLER = 0.092


def _file_points(path: Path) -> np.ndarray:
    """The raw ``y z`` rows between point.begin and point.end, without the reader (comments '!')."""
    rows, inside = [], False
    for line in path.read_text().splitlines():
        s = line.split("!", 1)[0].strip()
        if s == "point.begin":
            inside = True
        elif s == "point.end":
            inside = False
        elif inside and s:
            rows.append([float(v) for v in s.split()[:2]])
    return np.array(rows)


def _simpack(body: str, points: str, header: str = "version = 1\n  type = 1") -> str:
    head = f"header.begin\n  {header}\nheader.end\n"
    return f"{head}spline.begin\n{body}\n  point.begin\n{points}  point.end\nspline.end\n"


POINTS_MM = "".join(f"    {y:.6f} {0.01 * y * y:.6f}\n" for y in np.linspace(-10.0, 20.0, 31))


def _finite_difference_check(p: Profile, y: np.ndarray, h: float = 1e-6) -> None:
    w, dw, d2w = p.eval(y)
    np.testing.assert_allclose(dw, (p.w(y + h) - p.w(y - h)) / (2 * h), rtol=1e-6, atol=1e-8)
    np.testing.assert_allclose(d2w, (p.dw(y + h) - p.dw(y - h)) / (2 * h), rtol=1e-5, atol=1e-4)
    scalar = np.array([p.eval_scalar(float(v)) for v in y]).T
    np.testing.assert_allclose(scalar, np.array([w, dw, d2w]), rtol=1e-14, atol=1e-15)


@pytest.mark.parametrize(
    "profile",
    [
        Cylinder(0.09),
        Cone(0.09, 0.05),
        CircularCrown(0.092, 0.06),
        Mirrored(Cone(0.09, 0.05)),
        Shifted(CircularCrown(0.092, 0.06), 0.002),
    ],
    ids=["cylinder", "cone", "crown", "mirrored", "shifted"],
)
def test_analytic_derivatives_match_finite_differences(profile: Profile) -> None:
    _finite_difference_check(profile, np.linspace(profile.y_min + 1e-5, profile.y_max - 1e-5, 37))


def test_analytic_closed_forms() -> None:
    y = np.linspace(-0.01, 0.01, 11)
    np.testing.assert_allclose(Cone(0.09, 0.05).w(y), 0.09 - 0.05 * y)  # documented sign
    crown = CircularCrown(0.092, 0.06)
    np.testing.assert_allclose(crown.w(y), 0.092 - 0.06 + np.sqrt(0.06**2 - y**2))
    assert crown.d2w(0.0) == pytest.approx(-1 / 0.06)  # convex: curvature 1/crown_radius at the crest
    np.testing.assert_allclose(Mirrored(Cone(0.09, 0.05)).w(y), 0.09 + 0.05 * y)
    np.testing.assert_allclose(Shifted(crown, 0.003).w(y), crown.w(y - 0.003))
    m = Mirrored(Cone(0.09, 0.05, -0.01, 0.02))
    assert (m.y_min, m.y_max) == (-0.02, 0.01)


def test_tabulated_spline_reproduces_file_points_and_is_c2() -> None:
    wheel = TabulatedProfile.from_file(S1002, 0.2, nominal_radius=R_WHEEL, body="wheel")
    raw = _file_points(S1002)  # mm, before mirror.y = 1
    np.testing.assert_allclose(wheel.w(-raw[:, 0] / 1000 * 0.2), R_WHEEL + raw[:, 1] / 1000 * 0.2, atol=1e-15)
    assert wheel.y_points.size == raw.shape[0]
    knots = wheel.spline.x[1:-1]
    for f in (wheel.w, wheel.dw, wheel.d2w):  # continuous up to the second derivative
        np.testing.assert_allclose(f(knots - 1e-12), f(knots + 1e-12), rtol=1e-5, atol=1e-6)
    _finite_difference_check(wheel, np.linspace(wheel.y_min + 1e-4, wheel.y_max - 1e-4, 53), h=1e-7)


def test_s1002_and_uic60_orientation_and_offsets() -> None:
    """Wheel radius = R + z (flange largest, ~+28 mm full scale), roller radius = R - z."""
    wheel = TabulatedProfile.from_file(S1002, nominal_radius=0.46, body="wheel")
    y = np.linspace(wheel.y_min, wheel.y_max, 20001)
    top = np.argmax(wheel.w(y))
    assert wheel.w(y[top]) - 0.46 == pytest.approx(0.028, abs=0.5e-3)
    assert -0.06 < y[top] < -0.05  # flange at negative y after mirror.y
    assert wheel.w(0.0) == pytest.approx(0.46, abs=1e-5)  # tape circle at y = 0
    roller = TabulatedProfile.from_file(UIC60, 0.2, nominal_radius=R_ROLLER, body="roller", y_range=HEAD)
    assert roller.w(0.0) == pytest.approx(R_ROLLER, abs=1e-9)
    assert (roller.y_min, roller.y_max) == pytest.approx((-0.007, 0.007), abs=1e-4)
    ys = np.linspace(roller.y_min, roller.y_max, 1001)
    assert np.all(roller.w(ys) <= R_ROLLER + 1e-9) and np.all(roller.d2w(ys) < 0.0)  # convex head


def test_simpack_units_mirror_inversion_shift(tmp_path: Path) -> None:
    base = "  units.len.f = 1000.\n"
    files = {
        "mm.prw": _simpack(base, POINTS_MM),
        "mirror.prw": _simpack(base + "  mirror.y = 1\n", POINTS_MM),
        "inverted.prw": _simpack(base + "  inversion = 1\n", POINTS_MM),
        "shift.prw": _simpack(base + "  shift.y = 2.0\n  shift.z = -1.0\n", POINTS_MM),
    }
    metres = "".join(f"    {y / 1000:.9f} {0.01 * y * y / 1000:.9f}\n" for y in np.linspace(-10.0, 20.0, 31))
    files["m.prw"] = _simpack("  units.len.f = 1.\n", metres)
    for name, text in files.items():
        (tmp_path / name).write_text(text)
    y_mm = np.linspace(-10.0, 20.0, 31)
    mm = read_profile_points(tmp_path / "mm.prw")
    np.testing.assert_allclose(mm.y, y_mm / 1000)
    np.testing.assert_allclose(mm.z, 0.01 * y_mm**2 / 1000, atol=1e-12)
    m = read_profile_points(tmp_path / "m.prw")
    np.testing.assert_allclose(m.y, mm.y, atol=1e-12)
    np.testing.assert_allclose(m.z, mm.z, atol=1e-12)
    mirrored = read_profile_points(tmp_path / "mirror.prw")
    np.testing.assert_allclose(mirrored.y, -mm.y[::-1])  # sorted ascending again
    np.testing.assert_allclose(mirrored.z, mm.z[::-1])
    inverted = read_profile_points(tmp_path / "inverted.prw")  # order only: same geometry
    np.testing.assert_allclose(inverted.y, mm.y)
    np.testing.assert_allclose(inverted.z, mm.z)
    shifted = read_profile_points(tmp_path / "shift.prw")
    np.testing.assert_allclose(shifted.y, mm.y + 0.002)
    np.testing.assert_allclose(shifted.z, mm.z - 0.001)
    assert mm.profile_type == "wheel"
    wheel = TabulatedProfile.from_file(tmp_path / "mm.prw", 0.5, nominal_radius=0.2, body="wheel")
    np.testing.assert_allclose(wheel.w(mm.y * 0.5), 0.2 + mm.z * 0.5, atol=1e-15)


def test_two_column_file(tmp_path: Path) -> None:
    path = tmp_path / "roller.txt"
    path.write_text("# y z in mm\n" + "".join(f"{y}, {0.02 * y * y}\n" for y in range(-8, 9)))
    roller = TabulatedProfile.from_file(path, 0.2, nominal_radius=0.1, body="roller")
    # z = 0.02 y^2 in mm is z = 20 y^2 in m; scaled by 0.2: z_s = 100 y_s^2
    y_s = np.linspace(-0.0016, 0.0016, 17)
    np.testing.assert_allclose(roller.w(y_s), 0.1 - 100.0 * y_s**2, atol=1e-15)
    assert roller.d2w(0.0) == pytest.approx(-200.0, rel=1e-9)


def test_smoothing_spline_is_configurable(tmp_path: Path) -> None:
    rng = np.random.default_rng(5)
    y = np.linspace(-0.01, 0.01, 201)
    exact = 0.1 - y**2 / (2 * 0.05)
    noisy = exact + rng.normal(0.0, 2e-6, y.size)
    interp = TabulatedProfile(y, noisy)
    smooth = TabulatedProfile(y, noisy, smoothing=2e-6)
    np.testing.assert_allclose(interp.w(y), noisy, atol=1e-15)
    rms = np.sqrt(np.mean((smooth.w(y) - noisy) ** 2))
    assert rms <= 2e-6 * 1.001 and rms > 1e-6
    inner = y[5:-5]
    assert np.max(np.abs(smooth.d2w(inner) + 20.0)) < 0.2 * np.max(np.abs(interp.d2w(inner) + 20.0))
    knots = smooth.spline.x[1:-1]
    np.testing.assert_allclose(smooth.d2w(knots - 1e-12), smooth.d2w(knots + 1e-12), atol=1e-6)


def test_build_profile_from_configs() -> None:
    rig = load_rig("rigs/mdm_1to5.toml")
    vehicle = load_vehicle("vehicles/manchester_wagon.toml")
    phi = rig.scale.phi_L
    roller = build_profile(rig.roller.profile, rig.roller.radius, phi, "roller")
    wheel = build_profile(vehicle.wheel_profile, vehicle.wheelset.nominal_wheel_radius / phi, phi, "wheel")
    head = rig.roller.profile.y_range
    ref = TabulatedProfile.from_file(UIC60, nominal_radius=R_ROLLER * phi, body="roller", y_range=head)
    ys = np.linspace(roller.y_min, roller.y_max, 101)
    np.testing.assert_allclose(roller.w(ys), ref.w(ys * phi) / phi, atol=1e-15)  # lengths and offsets / phi
    assert wheel.w(0.0) == pytest.approx(0.092, abs=1e-6)
    assert max(wheel.w(np.linspace(wheel.y_min, wheel.y_max, 4001))) - 0.092 == pytest.approx(
        0.028 / phi, abs=1e-4
    )
    crown = build_profile(ProfileConfig(kind="crown", crown_radius=0.3), 0.092, phi, "roller")
    assert isinstance(crown, CircularCrown) and crown.crown_radius == pytest.approx(0.06)
    assert (crown.y_min, crown.y_max) == pytest.approx((-0.014, 0.014))
    cone = build_profile(
        ProfileConfig(kind="cone", conicity=0.025, y_range=(-0.05, 0.04)), 0.092, phi, "wheel"
    )
    assert isinstance(cone, Cone) and (cone.y_min, cone.y_max) == pytest.approx((-0.01, 0.008))
    assert isinstance(build_profile(ProfileConfig(kind="cylinder"), 0.092, phi, "roller"), Cylinder)


def _expect_error(path: Path, *needles: str, **kwargs: object) -> None:
    with pytest.raises(ProfileError) as info:
        TabulatedProfile.from_file(path, nominal_radius=0.1, body=kwargs.pop("body", "wheel"), **kwargs)  # type: ignore[arg-type]
    msg = str(info.value)
    assert str(path) in msg
    for needle in needles:
        assert needle in msg, msg


def _line_of(text: str, marker: str) -> str:
    """``:<line>`` of the first line of ``text`` containing ``marker`` (1-based)."""
    return f":{next(i for i, line in enumerate(text.splitlines(), start=1) if marker in line)}"


def test_bad_profile_inputs(tmp_path: Path) -> None:
    _expect_error(UIC60, "not strictly monotonic", "uic60_true.prr:12", body="roller")  # vertical sides
    _expect_error(tmp_path / "missing.prw", "not found")
    units = "  units.len.f = 1000.\n"
    texts = {
        "nan.prw": _simpack(units, POINTS_MM.replace("-9.000000", "nan", 1)),
        "few.prw": _simpack(units, "  0 0\n  1 0\n  2 0\n"),
        "zigzag.prw": _simpack(units, "  0 0\n  1 0\n  3 0\n  2.5 0\n  4 0\n"),
        "nounits.prw": _simpack("", POINTS_MM),
        "badkey.prw": _simpack(units + "  colour = 3\n", POINTS_MM),
        "badnum.prw": _simpack("  units.len.f = abc\n", POINTS_MM),
        "unclosed.prw": _simpack(units, POINTS_MM).replace("spline.end\n", ""),
        "badpoint.prw": _simpack(units, POINTS_MM + "  1 2 3 4\n"),
        "nopoints.prw": "header.begin\n  type = 1\nheader.end\nspline.begin\n  units.len.f = 1.\n"
        "spline.end\n",
        "badsection.prw": _simpack(units, POINTS_MM).replace("header.begin", "foo.begin"),
        "bad.txt": "1 2\n3\n",
        "profile.ban": "1 2\n",
    }
    needles = {
        "nan.prw": ["NaN", _line_of(texts["nan.prw"], "nan")],
        "few.prw": ["3 profile points", "at least 4"],
        "zigzag.prw": ["monotonic", _line_of(texts["zigzag.prw"], "2.5 0")],
        "nounits.prw": ["missing 'units.len.f'"],
        "badkey.prw": ["unknown key 'colour'", _line_of(texts["badkey.prw"], "colour")],
        "badnum.prw": ["needs a number", _line_of(texts["badnum.prw"], "abc")],
        "unclosed.prw": ["'spline' is not closed"],
        "badpoint.prw": ["expected a point", _line_of(texts["badpoint.prw"], "1 2 3 4")],
        "nopoints.prw": ["no point.begin"],
        "badsection.prw": ["unexpected 'foo.begin'", ":1"],
        "bad.txt": ["two numbers", ":2"],
        "profile.ban": ["unknown profile format '.ban'"],
    }
    for name, text in texts.items():
        (tmp_path / name).write_text(text)
        _expect_error(tmp_path / name, *needles[name])
    (tmp_path / "rail.prr").write_text(_simpack("  units.len.f = 1000.\n", POINTS_MM, header="type = 0"))
    _expect_error(tmp_path / "rail.prr", "rail profile", "used for the wheel", body="wheel")
    _expect_error(UIC60, "low < high", body="roller", y_range=(0.01, -0.01))
    with pytest.raises(ProfileError, match="strictly increasing"):
        TabulatedProfile(np.array([0.0, 1.0, 1.0, 2.0]), np.ones(4))
    with pytest.raises(ProfileError, match="NaN"):
        TabulatedProfile(np.arange(5.0), np.array([1, 1, np.nan, 1, 1.0]))
    with pytest.raises(ProfileError, match="inside"):
        CircularCrown(0.092, 0.01)
    with pytest.raises(ProfileError, match="radius"):
        Cylinder(-1.0)
