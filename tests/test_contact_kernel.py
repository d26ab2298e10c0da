"""The compiled contact kernels (rig_model.contact_kernel) against the numpy reference path.

The numba backend must reproduce the numpy backend of :class:`rig_model.contact.ContactDetector`
contact for contact (same number, same order, same coordinates, normals, penetrations and
curvatures) on seeded random poses of the working range; the profile evaluator and the table
interpolation must equal ``Profile.eval_scalar`` and ``np.interp``.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
from contact_cases import (
    CENTRED_Y,
    FLAT_TOP_ROLLER,
    R_ROLLER,
    R_WHEEL,
    RIG,
    ROLLER,
    WHEEL,
    place,
)
from scipy.optimize import brentq
from scipy.spatial.transform import Rotation

from rig_model import contact_kernel
from rig_model.contact import ContactDetector, ContactPoint, detect_contacts
from rig_model.contact_forces import BodyMotion, contact_wrench, pair_wrench
from rig_model.profiles import (
    CircularCrown,
    Cone,
    Cylinder,
    Mirrored,
    Profile,
    Shifted,
    TabulatedProfile,
)

#: Tolerances numba vs numpy. Both run the same operations on the exact F, and most contacts
#: come out bit for bit equal; but the grid values of F (which only bracket the roots and start
#: the secant) are computed in a different operation order, so the secant may stop at another
#: iterate within its tolerance ROOT_XTOL = 1e-14 m of the root. Measured maxima over these
#: poses: positions 2e-15 m, normals 5e-14, penetrations 5e-17 m, curvatures 5e-13 relative.
POS_TOL = 1e-12  # [m]
UNIT_TOL = 1e-12  # normals, tangents [-]
PEN_TOL = 1e-15  # [m] (penetrations are ~1e-5 m; the gap is stationary at the root)
CURV_REL = 1e-11  # curvatures, relative (w'' varies by ~1e-14 m times the third derivative)


def _poses(
    wheel: Profile, roller: Profile, n: int, seed: int, y_centre: float = 0.0, log_angles: bool = False
) -> list[tuple[np.ndarray, np.ndarray, float]]:
    """Working range: lateral +-10 mm, yaw and roll +-10 mrad (``log_angles``: of log-uniform
    size 1e-7..1e-2 rad), spin angle +-0.5 rad, overlaps up to 100 um; every second pose also
    asks for near-contacts with gaps up to 0.2 mm."""
    rng = np.random.default_rng(seed)
    poses = []
    for i in range(n):
        yaw, roll = rng.uniform(-0.01, 0.01, 2)
        if log_angles:
            yaw, roll = np.sign([yaw, roll]) * 10.0 ** rng.uniform(-7.0, -2.0, 2)
        R = Rotation.from_euler("ZXY", [yaw, roll, rng.uniform(-0.5, 0.5)]).as_matrix()
        lateral = y_centre + rng.uniform(-0.01, 0.01)
        origin = place(wheel, roller, R, rng.uniform(-1e-3, 1e-3), lateral, rng.uniform(0, 1e-4), samples=400)
        poses.append((R, origin, 0.0 if i % 2 == 0 else 2e-4))
    return poses


def _assert_same(a: ContactPoint, b: ContactPoint) -> None:
    for field in ("p_wheel", "p_roller"):
        np.testing.assert_allclose(getattr(a, field), getattr(b, field), rtol=0, atol=POS_TOL, err_msg=field)
    for field in ("normal", "tangent_long", "tangent_lat"):
        np.testing.assert_allclose(getattr(a, field), getattr(b, field), rtol=0, atol=UNIT_TOL, err_msg=field)
    assert (a.x_w, a.y_w, a.x_r, a.y_r) == pytest.approx((b.x_w, b.y_w, b.x_r, b.y_r), rel=0, abs=POS_TOL)
    assert a.penetration == pytest.approx(b.penetration, rel=0, abs=PEN_TOL)
    assert a.curvature_wheel == pytest.approx(b.curvature_wheel, rel=CURV_REL, abs=1e-9)
    assert a.curvature_roller == pytest.approx(b.curvature_roller, rel=CURV_REL, abs=1e-9)


def _compare(wheel: Profile, roller: Profile, poses: list) -> tuple[int, int]:
    """Both backends on every pose; returns (contacts compared, poses with several contacts)."""
    ref = ContactDetector(wheel, roller, backend="numpy")
    fast = ContactDetector(wheel, roller, backend="numba")
    assert (ref.backend, fast.backend) == ("numpy", "numba")
    n_contacts = n_multi = 0
    for R, origin, thr in poses:
        expected = ref.detect(R, origin, max_penetration_check=thr)
        got = fast.detect(R, origin, max_penetration_check=thr)
        assert len(got) == len(expected), (R, origin, thr, [c.y_w for c in expected], [c.y_w for c in got])
        for a, b in zip(got, expected, strict=True):
            _assert_same(a, b)
        n_contacts += len(got)
        n_multi += len(got) > 1
    return n_contacts, n_multi


def test_numba_equals_numpy_on_default_profiles() -> None:
    """S1002 on the UIC60 band (1:5), 200 random poses around the centred wheelset; and the
    mirrored (opposite-side) wheel on the same band, which runs the Mirrored kernel data."""
    n_contacts, n_multi = _compare(WHEEL, ROLLER, _poses(WHEEL, ROLLER, 200, seed=11, y_centre=CENTRED_Y))
    assert n_contacts >= 180 and n_multi >= 1
    mirrored = Mirrored(WHEEL)
    n_contacts, _ = _compare(mirrored, ROLLER, _poses(mirrored, ROLLER, 40, seed=12, y_centre=-CENTRED_Y))
    assert n_contacts >= 35


@pytest.mark.parametrize(
    ("wheel", "roller", "seed"),
    [
        (Cone(R_WHEEL, 0.05), CircularCrown(R_ROLLER, 0.06), 1),
        (CircularCrown(R_WHEEL, 0.05), Cylinder(R_ROLLER), 2),
        (CircularCrown(R_WHEEL, 0.08), Cone(R_ROLLER, -0.02), 3),
        (CircularCrown(R_WHEEL, 0.05), FLAT_TOP_ROLLER, 4),
        (Shifted(Mirrored(Cone(R_WHEEL, 0.05)), 1e-3), Mirrored(Shifted(FLAT_TOP_ROLLER, -5e-4)), 5),
    ],
    ids=["cone-on-crown", "crown-on-cylinder", "crown-on-cone", "crown-on-flat-top-spline", "wrapped"],
)
def test_numba_equals_numpy_on_analytic_profiles(wheel: Profile, roller: Profile, seed: int) -> None:
    n_contacts, _ = _compare(wheel, roller, _poses(wheel, roller, 50, seed=seed))
    assert n_contacts >= 40


@pytest.mark.parametrize(
    "profile",
    [
        Cylinder(0.09),
        Cone(0.09, 0.05),
        CircularCrown(0.09, 0.03),
        WHEEL,
        ROLLER,
        Mirrored(WHEEL),
        Shifted(ROLLER, 2e-3),
        Shifted(Mirrored(Shifted(CircularCrown(0.09, 0.03), 1e-3)), -4e-3),
        Mirrored(Shifted(Cone(0.09, -0.02), 3e-3)),
    ],
    ids=["cylinder", "cone", "crown", "s1002", "uic60", "mirrored", "shifted", "nested", "mirror-shift-cone"],
)
def test_profile_eval_equals_eval_scalar(profile: Profile) -> None:
    packed = contact_kernel.pack_profile(profile.kernel_data())
    ys = np.random.default_rng(0).uniform(profile.y_min, profile.y_max, 300)
    for y in [profile.y_min, profile.y_max, *ys.tolist()]:
        assert contact_kernel.profile_eval(packed, y) == pytest.approx(
            profile.eval_scalar(y), rel=1e-15, abs=1e-15
        )


def test_table_interpolation_equals_np_interp() -> None:
    rng = np.random.default_rng(1)
    xp = np.cumsum(rng.uniform(0.1, 2.0, 500))
    fp = rng.normal(size=500)
    x = np.concatenate(
        [
            rng.uniform(xp[0] - 5, xp[-1] + 5, 2000),
            xp,
            [np.nan, xp[0], xp[-1]],
            np.sort(rng.uniform(xp[0], xp[-1], 500)),
        ]
    )
    packed = contact_kernel.pack_pieces([(True, xp, xp, fp)])
    start = packed[3 + 3 * xp.size :]
    out = np.empty_like(x)
    contact_kernel._interp(x, xp, fp, start, out)
    np.testing.assert_array_equal(out, np.interp(x, xp, fp))


class _UserProfile(Profile):
    """A profile class without kernel data (numpy path only)."""

    def __init__(self) -> None:
        self.y_min, self.y_max = -0.01, 0.01

    def eval(self, y: np.ndarray | float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        y = np.asarray(y, dtype=float)
        return R_WHEEL - 2.0 * y * y, -4.0 * y, np.full_like(y, -4.0)


def test_backend_selection() -> None:
    user = _UserProfile()
    assert ContactDetector(user, Cylinder(R_ROLLER), backend="auto").backend == "numpy"
    assert ContactDetector(WHEEL, ROLLER, backend="auto").backend == "numba"
    assert ContactDetector(WHEEL, ROLLER).backend == "numpy"  # the class default: reference path
    with pytest.raises(ValueError, match="kernel_data.*wheel.*_UserProfile"):
        ContactDetector(user, Cylinder(R_ROLLER), backend="numba")
    with pytest.raises(ValueError, match="backend must be one of"):
        ContactDetector(WHEEL, ROLLER, backend="fortran")  # type: ignore[arg-type]
    # detect_contacts with "auto": a user profile still works (numpy path; closed-form penetration
    # of the crest on a cylinder), the default profiles give the numpy path's contacts
    origin = np.array([0.0, 0.0, R_WHEEL + R_ROLLER - 1e-5])
    (c,) = detect_contacts(user, Cylinder(R_ROLLER), np.eye(3), origin)
    assert c.penetration == pytest.approx(-1e-5, abs=1e-15)
    fast = detect_contacts(WHEEL, ROLLER, np.eye(3), np.array([0.0, CENTRED_Y, R_WHEEL + R_ROLLER]), 1e-3)
    ref = detect_contacts(
        WHEEL, ROLLER, np.eye(3), np.array([0.0, CENTRED_Y, R_WHEEL + R_ROLLER]), 1e-3, "numpy"
    )
    assert len(fast) == len(ref) >= 1
    for a, b in zip(fast, ref, strict=True):
        _assert_same(a, b)


# ---------------------------------------------------------------------------------------------
# forces
# ---------------------------------------------------------------------------------------------

MATERIAL = RIG.material
WRENCH_SCALARS = (
    "normal_force", "tangential_long", "tangential_lat", "spin_moment",
    "creepage_long", "creepage_lat", "spin", "semi_axis_a", "semi_axis_b",
)  # fmt: skip
WRENCH_VECTORS = ("force_on_wheel", "moment_on_wheel", "moment_on_roller", "point")
#: Same operations on the same floats (measured: all 199 wrenches below bit for bit equal); a few
#: powers (g**2 in Kalker's asymptotes for g < 0.1) are evaluated differently (pow vs product),
#: so the comparison allows relative rounding of 1e-13.
WRENCH_REL = 1e-13


def _random_motions(
    rng: np.random.Generator, R: np.ndarray, origin: np.ndarray, contact: ContactPoint
) -> tuple[BodyMotion, BodyMotion]:
    """Rolling at 60-200 rad/s about the wheel axis, at ``contact`` with slip of log-uniform size
    1e-6..1e-2 (longitudinal, lateral, spin rates; plus the geometric spin of the contact angle)
    and vertical velocities of some 0.1 m/s (approaching and separating contacts)."""
    omega_r = rng.uniform(60.0, 200.0)
    slip = 10.0 ** rng.uniform(-6.0, -2.0)
    rolling_radii = float(ROLLER.w(contact.y_r)) / float(WHEEL.w(contact.y_w))
    omega_w = omega_r * rolling_radii * (1.0 + slip * rng.choice([-1.0, 1.0]))
    roller = BodyMotion(np.zeros(3), np.zeros(3), np.array([0.0, omega_r, 0.0]))
    wheel = BodyMotion(
        origin,
        np.array([0.0, rng.normal(0.0, slip * omega_r * R_ROLLER), rng.normal(0.0, 0.3)]),
        R @ np.array([rng.normal(0.0, slip * omega_r), -omega_w, rng.normal(0.0, slip * omega_r)]),
    )
    return wheel, roller


def test_wrench_numba_equals_numpy() -> None:
    """Every field of ContactWrench and PairWrench, on the contacts (and near-contacts, zero
    wrench) of 200 random poses of the default profiles, with random motions and friction."""
    rng = np.random.default_rng(7)
    n_loaded = n_partial = n_sliding = n_zero = 0
    for R, origin, thr in _poses(WHEEL, ROLLER, 200, seed=13, y_centre=CENTRED_Y, log_angles=True):
        contacts = detect_contacts(WHEEL, ROLLER, R, origin, thr)
        if not contacts:
            continue
        wheel, roller = _random_motions(rng, R, origin, min(contacts, key=lambda c: c.penetration))
        mu = rng.uniform(0.02, 0.5)
        for c in contacts:
            ref = contact_wrench(c, wheel, roller, MATERIAL, mu, backend="numpy")
            got = contact_wrench(c, wheel, roller, MATERIAL, mu, backend="numba")
            for field in WRENCH_SCALARS:
                assert getattr(got, field) == pytest.approx(getattr(ref, field), rel=WRENCH_REL, abs=0), field
            for field in WRENCH_VECTORS:
                scale = max(np.abs(getattr(ref, field)).max(), 1e-300)
                np.testing.assert_allclose(
                    getattr(got, field), getattr(ref, field), rtol=0, atol=WRENCH_REL * scale, err_msg=field
                )
            n_loaded += ref.normal_force > 0.0
            n_zero += ref.normal_force == 0.0  # lifted, or separating faster than damping allows
            # both branches of eq. (15): |T| < mu N (u < 3) and |T| = mu N (u > 3)
            use = math.hypot(ref.tangential_long, ref.tangential_lat) / max(mu * ref.normal_force, 1e-300)
            n_partial += 0.0 < use < 0.99
            n_sliding += use > 1.0 - 1e-12
        pair_ref = pair_wrench(contacts, wheel, roller, MATERIAL, 0.3, backend="numpy")
        pair_got = pair_wrench(contacts, wheel, roller, MATERIAL, 0.3, backend="numba")
        for field in ("force_on_wheel", "moment_on_wheel", "moment_on_roller"):
            scale = max(np.abs(getattr(pair_ref, field)).max(), 1e-300)
            np.testing.assert_allclose(
                getattr(pair_got, field), getattr(pair_ref, field), rtol=0, atol=WRENCH_REL * scale
            )
    assert min(n_loaded / 15, n_partial, n_sliding, n_zero) >= 10  # all regimes exercised


def test_wrench_errors_are_the_reference_errors() -> None:
    """Bad data gives the numpy path's error with either backend (the kernel defers to it)."""
    R, origin = np.eye(3), np.array([0.0, 0.0, R_WHEEL + R_ROLLER - 1e-5])
    (c,) = detect_contacts(CircularCrown(R_WHEEL, 0.05), Cylinder(R_ROLLER), R, origin)
    wheel, roller = _random_motions(np.random.default_rng(0), R, origin, c)
    nan_wheel = BodyMotion(origin, np.array([np.nan, 0.0, 0.0]), wheel.angular_velocity)
    concave = dataclasses.replace(c, curvature_wheel=(c.curvature_wheel[0], -1e3))
    flat = dataclasses.replace(c, p_wheel=c.p_wheel[:2])
    for contact, motion, match in (
        (c, nan_wheel, "wheel_motion.velocity"),
        (concave, wheel, "curvature sums must be positive"),
        (flat, wheel, "contact.p_wheel"),
    ):
        for backend in ("numpy", "numba"):
            with pytest.raises(ValueError, match=match):
                contact_wrench(contact, motion, roller, MATERIAL, 0.3, backend=backend)
    with pytest.raises(ValueError, match="backend must be one of"):
        contact_wrench(c, wheel, roller, MATERIAL, 0.3, backend="fortran")  # type: ignore[arg-type]


def test_root_pair_between_grid_points_numba() -> None:
    """The near-double-root search of the kernel: a convex crest and a concave hollow 40 um
    apart inside one grid cell (no sampled sign change of F) on a spline wheel through a cubic;
    the crest (root of the spline's w', Brent) must be found by both backends, with the
    penetration of a vertical normal on a cylinder."""
    eps, k = 4e-8, 100.0
    grid = ContactDetector(Cylinder(R_WHEEL, -0.005, 0.005), Cylinder(R_ROLLER)).y_grid
    centre = 0.5 * (grid[50] + grid[51])
    y = np.linspace(-0.005, 0.005, 2001)
    wheel = TabulatedProfile(y, R_WHEEL + eps * (y - centre) - k * (y - centre) ** 3 / 3)
    assert centre - np.sqrt(eps / k) > grid[50] and centre + np.sqrt(eps / k) < grid[51]
    crest = brentq(lambda v: float(wheel.dw(v)), centre, grid[51], xtol=1e-15)  # of the spline itself
    z = R_ROLLER + float(wheel.w(crest)) - 5e-6
    ref = ContactDetector(wheel, Cylinder(R_ROLLER), backend="numpy")
    ((_, f, _, _),) = ref.scan(np.eye(3), np.array([0.0, 0.0, z]))
    assert np.all(f[1, 45:57] > 0.0)  # the grid sees no sign change near the pair
    fast = ContactDetector(wheel, Cylinder(R_ROLLER), backend="numba")
    for det in (ref, fast):
        found = [c for c in det.detect(np.eye(3), np.array([0.0, 0.0, z])) if abs(c.y_w - crest) < 1e-6]
        assert len(found) == 1
        assert found[0].y_w == pytest.approx(crest, abs=1e-10)
        assert found[0].penetration == pytest.approx(-5e-6, abs=1e-12)
