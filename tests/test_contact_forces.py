"""Wheel-roller contact forces (rollerrig.rig_model.contact), eqs. (13)-(15).

Test geometry (roller frame: x forward, y along the roller axis, z up): a roller of radius R at the
origin spinning about +y, a wheel of the same radius above it (axis along y, centre at
z = 2R - delta), cylindrical wheel tread and a crowned roller band of lateral radius R/2, so that
A = B = 1/R: a circular Hertz contact equivalent to a sphere of radius R/2 on a plane.
"""

from __future__ import annotations

import csv
import math
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
from scipy.integrate import cumulative_trapezoid
from scipy.spatial.transform import Rotation

from rollerrig.rig_model.base.rig import MaterialConfig
from rollerrig.rig_model.contact import (
    BodyMotion,
    ContactPoint,
    contact_wrench,
    detect_contacts,
    pair_wrench,
    she_saturation,
)
from rollerrig.rig_model.profiles import CircularCrown, Cylinder

R = 0.092
DELTA = 4e-6
OMEGA = 100.0  # roller spin [rad/s]; surface speed ~9.2 m/s
MATERIAL = MaterialConfig(youngs_modulus=2.1e11, poisson_ratio=0.25)
E_STAR = MATERIAL.youngs_modulus / (2.0 * (1.0 - 0.25**2))
G = MATERIAL.shear_modulus
TABLE = Path(__file__).resolve().parent.parent / "data" / "contact" / "kalker_coefficients.csv"


def _c11_circle_nu025() -> float:
    with TABLE.open(newline="") as fh:
        rows = csv.DictReader(line for line in fh if not line.startswith("#"))
        (c11,) = [float(r["c11"]) for r in rows if r["nu"] == "0.25" and r["a_over_b"] == "1"]
    return c11


def _contact(delta: float = DELTA, t_long_sign: float = 1.0, t_lat_sign: float = 1.0) -> ContactPoint:
    n = np.array([0.0, 0.0, 1.0])
    return ContactPoint(
        p_wheel=np.array([0.0, 0.0, R - delta]),
        p_roller=np.array([0.0, 0.0, R]),
        normal=n,
        tangent_long=t_long_sign * np.array([1.0, 0.0, 0.0]),
        tangent_lat=t_lat_sign * np.array([0.0, 1.0, 0.0]),
        penetration=-delta,
        x_w=0.0,
        y_w=0.0,
        x_r=0.0,
        y_r=0.0,
        curvature_wheel=(1.0 / R, 0.0),
        curvature_roller=(1.0 / R, 2.0 / R),
    )


def _motions(
    wheel_spin: float,
    roller_spin: float = OMEGA,
    delta: float = DELTA,
    wheel_velocity: tuple[float, float, float] = (0.0, 0.0, 0.0),
    wheel_extra_omega: tuple[float, float, float] = (0.0, 0.0, 0.0),
) -> tuple[BodyMotion, BodyMotion]:
    """Wheel spins about -y (counter-rotating) with ``wheel_spin`` > 0 rolling with the roller."""
    wheel = BodyMotion(
        origin=np.array([0.0, 0.0, 2.0 * R - delta]),
        velocity=np.array(wheel_velocity),
        angular_velocity=np.array([0.0, -wheel_spin, 0.0]) + np.array(wheel_extra_omega),
    )
    roller = BodyMotion(np.zeros(3), np.zeros(3), np.array([0.0, roller_spin, 0.0]))
    return wheel, roller


def _spin_for_creepage(xi: float) -> float:
    """Wheel spin giving (u_w - u_r) / mean(u_w, u_r) = xi (equal lever arms R - delta/2)."""
    return OMEGA * (1.0 + xi / 2.0) / (1.0 - xi / 2.0)


def _she_reference(linear: float, limit: float) -> float:
    """|T| = T_s (1 - (1 - u/3)^3) for u <= 3, T_s beyond (algebraic form of eq. (15))."""
    u = linear / limit
    return limit * (1.0 - (1.0 - u / 3.0) ** 3) if u <= 3.0 else limit


def test_normal_force_equals_hertz_closed_form() -> None:
    w = contact_wrench(_contact(), *_motions(OMEGA), MATERIAL, mu=0.3)
    r_eff = R / 2.0  # A + B = 2/R
    assert w.normal_force == pytest.approx(4.0 / 3.0 * E_STAR * math.sqrt(r_eff) * DELTA**1.5, rel=1e-10)
    assert w.semi_axis_a == pytest.approx(math.sqrt(r_eff * DELTA), rel=1e-10)  # a^2 = R delta
    assert w.semi_axis_b == pytest.approx(w.semi_axis_a, rel=1e-10)
    assert w.force_on_wheel[2] == pytest.approx(w.normal_force, rel=1e-14)


@pytest.mark.parametrize("crown_on", ["wheel", "roller"])
def test_detected_contact_normal_force_is_hertz_closed_form(crown_on: str) -> None:
    # end to end with rollerrig.rig_model.contact: a crown of radius R/2 on one body, the other a cylinder,
    # both rolling radii R: A = B = 1/R, i.e. a sphere of radius R/2 on a plane
    crowned = CircularCrown(R, R / 2.0, -0.01, 0.01)
    cylinder = Cylinder(R, -0.01, 0.01)
    wheel, roller = (crowned, cylinder) if crown_on == "wheel" else (cylinder, crowned)
    (contact,) = detect_contacts(wheel, roller, np.eye(3), np.array([0.0, 0.0, 2.0 * R - DELTA]))
    assert contact.penetration == pytest.approx(-DELTA, rel=1e-9)
    w = contact_wrench(contact, *_motions(OMEGA), MATERIAL, mu=0.3)
    r_eff = R / 2.0
    assert w.normal_force == pytest.approx(4.0 / 3.0 * E_STAR * math.sqrt(r_eff) * DELTA**1.5, rel=1e-8)
    assert w.semi_axis_a == pytest.approx(math.sqrt(r_eff * DELTA), rel=1e-8)
    assert w.tangential_long == pytest.approx(0.0, abs=1e-9 * w.normal_force)


def test_pure_rolling_gives_no_tangential_force() -> None:
    w = contact_wrench(_contact(), *_motions(OMEGA), MATERIAL, mu=0.3)
    assert w.creepage_long == 0.0 and w.creepage_lat == 0.0 and w.spin == 0.0
    assert w.tangential_long == 0.0 and w.tangential_lat == 0.0 and w.spin_moment == 0.0
    np.testing.assert_allclose(w.force_on_wheel[:2], 0.0, atol=0.0)


def test_small_longitudinal_creepage_is_kalker_linear() -> None:
    xi = 1e-5
    mu = 0.3
    w = contact_wrench(_contact(), *_motions(_spin_for_creepage(xi)), MATERIAL, mu=mu)
    assert w.creepage_long == pytest.approx(xi, rel=1e-9)
    f11 = G * w.semi_axis_a * w.semi_axis_b * _c11_circle_nu025()
    expected = -_she_reference(f11 * xi, mu * w.normal_force)
    assert w.tangential_long == pytest.approx(expected, rel=1e-9)
    # slope at zero creepage is the Kalker coefficient
    assert w.tangential_long / xi == pytest.approx(-f11, rel=0.02)
    tiny = contact_wrench(_contact(), *_motions(_spin_for_creepage(1e-10)), MATERIAL, mu=mu)
    assert tiny.tangential_long / 1e-10 == pytest.approx(-f11, rel=1e-5)


@pytest.mark.parametrize("v_min", [None, 1.0])
def test_below_the_rolling_speed_floor_the_creepage_is_slip_over_the_floor(v_min: float | None) -> None:
    """Low-speed creep regularisation: at a rolling speed V below the floor V_min the creepage
    is the slip velocity over V_min, ``xi = dv / V_min = xi_true V / V_min`` (so the creep force
    is a viscous friction f11 dv / V_min), above it the plain ``dv / V``; the default floor is
    4 m/s (``DEFAULT_MIN_ROLLING_SPEED``, typed in here from its derivation)."""
    floor = 4.0 if v_min is None else v_min
    kwargs = {} if v_min is None else {"min_rolling_speed": v_min}
    xi_true, mu = 1e-5, 0.3
    for speed in (0.25 * floor, 0.5 * floor, 2.0 * floor):
        omega = speed / (R - DELTA / 2.0)  # the roller's surface speed at the contact
        wheel, roller = _motions(omega * (1.0 + xi_true / 2.0) / (1.0 - xi_true / 2.0), roller_spin=omega)
        w = contact_wrench(_contact(), wheel, roller, MATERIAL, mu=mu, **kwargs)
        mean_speed = speed / (1.0 - xi_true / 2.0)  # of wheel and roller
        expected_xi = xi_true * min(mean_speed / floor, 1.0)
        assert w.creepage_long == pytest.approx(expected_xi, rel=1e-9), speed
        f11 = G * w.semi_axis_a * w.semi_axis_b * _c11_circle_nu025()
        assert w.tangential_long == pytest.approx(
            -_she_reference(f11 * expected_xi, mu * w.normal_force), rel=1e-9
        )


def test_driven_wheel_pushes_roller_forward() -> None:
    # wheel surface faster than the roller surface (traction): the wheel receives a backward force
    # (against its surface motion, +x here), the roller is driven in its sense of rotation
    w = contact_wrench(_contact(), *_motions(_spin_for_creepage(2e-3)), MATERIAL, mu=0.3)
    assert w.force_on_wheel[0] < 0.0
    assert w.moment_on_wheel[1] > 0.0  # opposes the wheel spin (about -y)
    assert w.moment_on_roller[1] > 0.0  # along the roller spin (+y): accelerates the roller
    # roller torque about its axis = contact force x roller radius
    assert w.moment_on_roller[1] == pytest.approx(-w.force_on_wheel[0] * (R - DELTA / 2), rel=1e-12)


def test_large_slip_saturates_at_mu_n() -> None:
    mu = 0.3
    for xi in (0.05, 0.3):
        w = contact_wrench(_contact(), *_motions(_spin_for_creepage(xi)), MATERIAL, mu=mu)
        assert math.hypot(w.tangential_long, w.tangential_lat) == pytest.approx(
            mu * w.normal_force, rel=1e-12
        )
        assert w.tangential_long < 0.0


def _circle_coefficients_nu025() -> dict[str, float]:
    with TABLE.open(newline="") as fh:
        rows = csv.DictReader(line for line in fh if not line.startswith("#"))
        (row,) = [r for r in rows if r["nu"] == "0.25" and r["a_over_b"] == "1"]
    return {k: float(row[k]) for k in ("c11", "c22", "c23", "c33")}


@pytest.mark.parametrize("xi", [0.0, 0.05])
def test_spin_terms_linear_and_saturated(xi: float) -> None:
    # spin about the normal plus (optionally) a large longitudinal creepage that saturates
    mu = 0.3
    wheel, roller = _motions(_spin_for_creepage(xi), wheel_extra_omega=(0.0, 0.0, 2.0))
    w = contact_wrench(_contact(), wheel, roller, MATERIAL, mu=mu)
    c = _circle_coefficients_nu025()
    cc = math.sqrt(w.semi_axis_a * w.semi_axis_b)
    f11, f23, f33 = G * cc**2 * c["c11"], G * cc**3 * c["c23"], G * cc**4 * c["c33"]
    assert w.creepage_lat == 0.0 and w.spin != 0.0
    linear = math.hypot(f11 * w.creepage_long, f23 * w.spin)
    eps = _she_reference(linear, mu * w.normal_force) / linear
    assert w.spin_moment == pytest.approx(-eps * f33 * w.spin, rel=1e-9)
    assert abs(w.tangential_lat) == pytest.approx(eps * f23 * abs(w.spin), rel=1e-9)
    if xi > 0:
        assert eps < 0.5  # saturated case really saturates


def test_she_saturation_properties() -> None:
    limit = 250.0
    linear = np.linspace(0.0, 10.0 * limit, 20001)
    saturated = np.array([she_saturation(f, limit) * f for f in linear])
    assert np.all(saturated <= limit * (1.0 + 1e-15))  # never exceeds mu N
    assert np.all(np.diff(saturated) >= -1e-12)  # monotonic
    ref = np.array([_she_reference(f, limit) for f in linear])
    np.testing.assert_allclose(saturated, ref, rtol=1e-12, atol=1e-10)
    # slope 1 at zero: eps -> 1
    assert she_saturation(1e-6, limit) == pytest.approx(1.0, abs=1e-8)
    # continuity of value and slope at F* = 3 mu N
    h = 1e-6 * limit
    below = she_saturation(3 * limit - h, limit) * (3 * limit - h)
    above = she_saturation(3 * limit + h, limit) * (3 * limit + h)
    assert below == pytest.approx(limit, rel=1e-12) and above == pytest.approx(limit, rel=1e-15)
    assert she_saturation(0.5, 0.0) == 0.0  # no normal force: no tangential force


def test_zero_wrench_without_penetration() -> None:
    for delta in (0.0, -1e-6):  # touching, and a gap of 1 um
        w = contact_wrench(
            _contact(delta), *_motions(_spin_for_creepage(0.01), delta=delta), MATERIAL, mu=0.3
        )
        assert w.normal_force == 0.0
        for vec in (w.force_on_wheel, w.moment_on_wheel, w.moment_on_roller):
            np.testing.assert_array_equal(vec, 0.0)


def test_separating_fast_gives_no_force() -> None:
    # damping term larger than the elastic force: N clipped at 0, no tangential force either
    w = contact_wrench(
        _contact(), *_motions(_spin_for_creepage(0.01), wheel_velocity=(0.0, 0.0, 1.0)), MATERIAL, mu=0.3
    )
    assert w.normal_force == 0.0
    np.testing.assert_array_equal(w.force_on_wheel, 0.0)


def test_damping_adds_to_approaching_contact() -> None:
    wheel, roller = _motions(OMEGA, wheel_velocity=(0.0, 0.0, -1e-3))
    w = contact_wrench(_contact(), wheel, roller, MATERIAL, mu=0.3, damping=4e3)
    w0 = contact_wrench(_contact(), *_motions(OMEGA), MATERIAL, mu=0.3, damping=4e3)
    assert w.normal_force - w0.normal_force == pytest.approx(4.0, rel=1e-9)


def _general_case(seed: int) -> tuple[ContactPoint, BodyMotion, BodyMotion]:
    """A rotated contact frame with offsets and slip in all three creepages."""
    rng = np.random.default_rng(seed)
    rot = Rotation.from_rotvec(rng.normal(scale=0.4, size=3)).as_matrix()
    t_long, t_lat, n = rot[:, 0], rot[:, 1], rot[:, 2]
    p_roller = rng.normal(scale=0.05, size=3)
    p_wheel = p_roller - 5e-6 * n
    contact = ContactPoint(
        p_wheel=p_wheel,
        p_roller=p_roller,
        normal=n,
        tangent_long=t_long,
        tangent_lat=t_lat,
        penetration=-5e-6,
        x_w=0.0,
        y_w=0.01,
        x_r=0.0,
        y_r=0.01,
        curvature_wheel=(1.0 / 0.09, -3.0),
        curvature_roller=(1.0 / 0.092, 1.0 / 0.06),
    )
    o_roller = p_roller - 0.092 * n + rng.normal(scale=0.01, size=3)
    o_wheel = p_roller + 0.09 * n + rng.normal(scale=0.01, size=3)
    axis = t_lat + 0.05 * rng.normal(size=3)
    roller = BodyMotion(o_roller, rng.normal(scale=0.01, size=3), 100.0 * axis)
    # wheel: roughly rolling with the roller, plus small slips
    v_contact_roller = roller.velocity + np.cross(roller.angular_velocity, p_roller - o_roller)
    omega_w = -100.0 * axis + rng.normal(scale=0.5, size=3)
    v_wheel = v_contact_roller - np.cross(omega_w, p_roller - o_wheel) + rng.normal(scale=0.01, size=3)
    return contact, BodyMotion(o_wheel, v_wheel, omega_w), roller


@pytest.mark.parametrize("seed", range(5))
def test_force_and_moment_balance_wheel_vs_roller(seed: int) -> None:
    contact, wheel, roller = _general_case(seed)
    w = contact_wrench(contact, wheel, roller, MATERIAL, mu=0.3)
    assert w.normal_force > 0 and abs(w.spin_moment) > 0 and abs(w.tangential_lat) > 0
    point = 0.5 * (contact.p_wheel + contact.p_roller)
    np.testing.assert_allclose(w.point, point, rtol=1e-15)
    f = w.force_on_wheel
    np.testing.assert_allclose(
        f,
        w.normal_force * contact.normal
        + w.tangential_long * contact.tangent_long
        + w.tangential_lat * contact.tangent_lat,
        rtol=1e-12,
    )
    spin = w.spin_moment * contact.normal
    np.testing.assert_allclose(
        w.moment_on_wheel, np.cross(point - wheel.origin, f) + spin, rtol=1e-12, atol=1e-15
    )
    np.testing.assert_allclose(
        w.moment_on_roller, np.cross(point - roller.origin, -f) - spin, rtol=1e-12, atol=1e-15
    )
    # total moment about any common point vanishes (action = reaction at the same point)
    total = w.moment_on_wheel + np.cross(wheel.origin - roller.origin, f) + w.moment_on_roller
    np.testing.assert_allclose(total, 0.0, atol=1e-12 * np.linalg.norm(f))


@pytest.mark.parametrize("seed", range(3))
def test_result_independent_of_tangent_orientation(seed: int) -> None:
    # flipping t_long and/or t_lat (either handedness) describes the same physics
    contact, wheel, roller = _general_case(seed)
    ref = contact_wrench(contact, wheel, roller, MATERIAL, mu=0.3)
    for sl, st in ((-1, 1), (1, -1), (-1, -1)):
        flipped = replace(
            contact, tangent_long=sl * contact.tangent_long, tangent_lat=st * contact.tangent_lat
        )
        w = contact_wrench(flipped, wheel, roller, MATERIAL, mu=0.3)
        np.testing.assert_allclose(w.force_on_wheel, ref.force_on_wheel, rtol=1e-12)
        np.testing.assert_allclose(w.moment_on_wheel, ref.moment_on_wheel, rtol=1e-12)
        np.testing.assert_allclose(w.moment_on_roller, ref.moment_on_roller, rtol=1e-12)


def _simplified_theory(a: float, b: float, flow: float, slip) -> tuple[float, float, float]:
    """Kalker's simplified theory (traction proportional to elastic displacement) in the linear
    regime: displacement u with du/dx = -flow * slip, u = 0 where material enters the patch.
    ``flow`` = +-1 is the direction of the material along x; ``slip(x, y)`` the rigid slip
    velocity of wheel minus roller per unit rolling speed, (long, lat) components.
    Returns (Fx, Fy, Mz) up to one positive factor.
    """
    fx = fy = mz = 0.0
    for y in np.linspace(-b, b, 61)[1:-1]:
        half = a * math.sqrt(1.0 - (y / b) ** 2)
        x = np.linspace(-half, half, 400)
        s = slip(x, y)
        integral = cumulative_trapezoid(s, x, axis=0, initial=0.0)
        if flow < 0:  # material enters at x = +half
            integral = integral - integral[-1]
        u = -flow * integral
        fx += np.trapezoid(u[:, 0], x)
        fy += np.trapezoid(u[:, 1], x)
        mz += np.trapezoid(x * u[:, 1] - y * u[:, 0], x)
    return fx, fy, mz


@pytest.mark.parametrize("roller_spin", [OMEGA, -OMEGA])
def test_spin_coupling_signs_match_simplified_theory(roller_spin: float) -> None:
    """Signs of Kalker's f23 terms (Ty from spin, M_sp from lateral creepage) depend on the rolling
    direction; an independent simplified-theory integration fixes them."""
    flow = math.copysign(1.0, roller_spin)  # roller top surface moves along +x for +spin
    base_spin = math.copysign(OMEGA, roller_spin)
    # pure spin: extra wheel angular velocity about the normal (no lateral slip at the point)
    omega_n = 0.5
    w = contact_wrench(
        _contact(),
        *_motions(base_spin, roller_spin, wheel_extra_omega=(0.0, 0.0, omega_n)),
        MATERIAL,
        mu=1e3,
    )
    assert w.spin != 0.0 and w.creepage_lat == 0.0
    _, fy_ref, _ = _simplified_theory(
        w.semi_axis_a, w.semi_axis_b, flow, lambda x, y: np.column_stack((-w.spin * y + 0 * x, w.spin * x))
    )
    assert np.sign(w.tangential_lat) == np.sign(fy_ref) != 0
    # pure lateral creepage: wheel centre moving along y
    w = contact_wrench(
        _contact(), *_motions(base_spin, roller_spin, wheel_velocity=(0.0, 0.01, 0.0)), MATERIAL, mu=1e3
    )
    assert w.creepage_lat != 0.0 and w.spin == 0.0
    fx_ref, fy_ref, mz_ref = _simplified_theory(
        w.semi_axis_a, w.semi_axis_b, flow, lambda x, y: np.column_stack((0 * x, w.creepage_lat + 0 * x))
    )
    assert np.sign(w.tangential_lat) == np.sign(fy_ref) == -np.sign(w.creepage_lat)
    assert np.sign(w.spin_moment) == np.sign(mz_ref) != 0


def test_pair_wrench_sums_contacts() -> None:
    contacts = [_contact(), _general_case(1)[0]]
    wheel, roller = _motions(_spin_for_creepage(1e-3))
    pair = pair_wrench(contacts, wheel, roller, MATERIAL, mu=0.3)
    singles = [contact_wrench(c, wheel, roller, MATERIAL, mu=0.3) for c in contacts]
    assert len(pair.contacts) == 2
    np.testing.assert_allclose(pair.force_on_wheel, sum(s.force_on_wheel for s in singles), rtol=1e-14)
    np.testing.assert_allclose(pair.moment_on_wheel, sum(s.moment_on_wheel for s in singles), rtol=1e-14)
    np.testing.assert_allclose(pair.moment_on_roller, sum(s.moment_on_roller for s in singles), rtol=1e-14)
    empty = pair_wrench([], wheel, roller, MATERIAL, mu=0.3)
    np.testing.assert_array_equal(empty.force_on_wheel, 0.0)


@pytest.mark.parametrize(
    "kwargs,match",
    [
        ({"mu": -0.1}, "mu"),
        ({"mu": math.nan}, "mu"),
        ({"mu": 0.3, "damping": -1.0}, "damping"),
        ({"mu": 0.3, "min_rolling_speed": 0.0}, "min_rolling_speed"),
    ],
)
def test_bad_parameters_raise(kwargs: dict[str, float], match: str) -> None:
    with pytest.raises(ValueError, match=match):
        contact_wrench(_contact(), *_motions(OMEGA), MATERIAL, **kwargs)


def test_nan_motion_raises() -> None:
    wheel, roller = _motions(OMEGA)
    bad = BodyMotion(wheel.origin, np.array([0.0, math.nan, 0.0]), wheel.angular_velocity)
    with pytest.raises(ValueError, match="wheel_motion.velocity"):
        contact_wrench(_contact(), bad, roller, MATERIAL, mu=0.3)
    bad_roller = BodyMotion(roller.origin, roller.velocity, np.array([math.inf, 0.0, 0.0]))
    with pytest.raises(ValueError, match="roller_motion.angular_velocity"):
        contact_wrench(_contact(), wheel, bad_roller, MATERIAL, mu=0.3)
    short = BodyMotion(wheel.origin, np.zeros(2), wheel.angular_velocity)
    with pytest.raises(ValueError, match="wheel_motion.velocity"):
        contact_wrench(_contact(), short, roller, MATERIAL, mu=0.3)
    bad_contact = replace(_contact(), penetration=math.nan)
    with pytest.raises(ValueError, match="penetration"):
        contact_wrench(bad_contact, wheel, roller, MATERIAL, mu=0.3)
