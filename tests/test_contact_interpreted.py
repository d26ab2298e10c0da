"""The contact kernels (rollerrig.rig_model.contact.kernels, the one implementation of the contact maths)
compiled by numba against the same functions interpreted by Python (``NUMBA_DISABLE_JIT=1``),
plus the parts of the kernels that have a direct reference: the profile evaluator against
``Profile.eval_scalar``, the table interpolation against ``np.interp``, the spline that stands
in for a user profile class, a near-double root inside one grid cell, and the errors.

Independent checks of the maths itself (brute-force detection, Hertz closed forms, Kalker's
table, SHE limits, load balance) are in test_contact_detection.py, test_hertz.py,
test_kalker.py, test_contact_forces.py and test_rig_contact.py.
"""

from __future__ import annotations

import dataclasses
import os
import pickle
import subprocess
import sys
from pathlib import Path

import contact_interpreted_cases as cases
import numpy as np
import pytest
from contact_cases import R_ROLLER, R_WHEEL, RIG, ROLLER, WHEEL
from scipy.optimize import brentq

from rollerrig.rig_model.contact import BodyMotion, ContactDetector, contact_wrench, detect_contacts
from rollerrig.rig_model.contact.kernels import detection as detection_kernel
from rollerrig.rig_model.profiles import (
    CircularCrown,
    Cone,
    Cylinder,
    Mirrored,
    Profile,
    Shifted,
    TabulatedProfile,
)

#: Compiled and interpreted code run the same operations on the same floats, so the results are
#: equal to rounding: LLVM may contract a * b + c into one fused multiply-add and evaluates
#: small integer powers as products where Python calls pow.
REL = 1e-9


@pytest.fixture(scope="module")
def interpreted(tmp_path_factory: pytest.TempPathFactory) -> dict[str, object]:
    out = tmp_path_factory.mktemp("interpreted") / "results.pkl"
    env = {**os.environ, "NUMBA_DISABLE_JIT": "1"}
    here = Path(__file__).parent
    env["PYTHONPATH"] = os.pathsep.join([str(here), env.get("PYTHONPATH", "")])
    subprocess.run(
        [sys.executable, str(here / "contact_interpreted_cases.py"), str(out)], env=env, check=True
    )
    with out.open("rb") as fh:
        return pickle.load(fh)


@pytest.fixture(scope="module")
def compiled() -> dict[str, object]:
    return cases.results()


def _close(a: np.ndarray, b: np.ndarray) -> None:
    """Equal to ``REL`` of each value, values near zero against ``1e-6`` of their column's
    largest magnitude."""
    assert a.shape == b.shape
    if a.size:
        floor = 1e-6 * np.max(np.abs(b), axis=0, keepdims=True)
        assert np.all(np.abs(a - b) <= REL * np.maximum(np.abs(b), floor)), np.max(np.abs(a - b))


def test_compiled_equals_interpreted(compiled: dict, interpreted: dict) -> None:
    """Every contact (point, normal, penetration, y_w, y_r), every wrench and every four-pair
    evaluation of the seeded cases: the same number, the same values."""
    assert compiled.keys() == interpreted.keys()
    n_contacts = 0
    for key in compiled:
        for a, b in zip(compiled[key], interpreted[key], strict=True):
            _close(np.asarray(a), np.asarray(b))
            n_contacts += len(a) if key.startswith("detect") else 0
    assert n_contacts >= 80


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
    packed = detection_kernel.pack_profile(profile.kernel_data())
    ys = np.random.default_rng(0).uniform(profile.y_min, profile.y_max, 300)
    for y in [profile.y_min, profile.y_max, *ys.tolist()]:
        assert detection_kernel.profile_eval(packed, y) == pytest.approx(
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
    packed = detection_kernel.pack_pieces([(True, xp, xp, fp)])
    start = packed[3 + 3 * xp.size :]
    out = np.empty_like(x)
    detection_kernel._interp(x, xp, fp, start, out)
    np.testing.assert_array_equal(out, np.interp(x, xp, fp))


class _UserProfile(Profile):
    """A user profile class that only defines ``eval``: ``w = R - 2 y^2 + 30 y^3``."""

    def __init__(self) -> None:
        self.y_min, self.y_max = -0.01, 0.01

    def eval(self, y: np.ndarray | float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        y = np.asarray(y, dtype=float)
        return R_WHEEL - 2.0 * y * y + 30.0 * y**3, -4.0 * y + 90.0 * y * y, -4.0 + 180.0 * y


def test_user_profile_runs_in_the_kernels() -> None:
    """A profile class without kernel data of its own is tabulated into a cubic Hermite spline,
    which reproduces a cubic up to rounding (of w'' from the knot values: ~1e-8 1/m): the
    kernel's evaluations equal the class's, and the crest on a cylinder has the closed-form
    penetration."""
    user = _UserProfile()
    packed = detection_kernel.pack_profile(user.kernel_data())
    for y in np.random.default_rng(2).uniform(user.y_min, user.y_max, 200).tolist():
        w, dw, d2w = detection_kernel.profile_eval(packed, y)
        ref = user.eval_scalar(y)
        assert (w, dw) == pytest.approx(ref[:2], rel=0, abs=1e-12)
        assert d2w == pytest.approx(ref[2], rel=0, abs=1e-7)
    origin = np.array([0.0, 0.0, R_WHEEL + R_ROLLER - 1e-5])
    (c,) = detect_contacts(user, Cylinder(R_ROLLER), np.eye(3), origin)
    assert c.penetration == pytest.approx(-1e-5, abs=1e-14)
    assert c.y_w == pytest.approx(0.0, abs=1e-12)


def test_root_pair_between_grid_points_on_a_spline() -> None:
    """A convex crest and a concave hollow 40 um apart inside one grid cell (no sampled sign
    change of F) on a spline wheel through a cubic: the crest (root of the spline's w', Brent)
    is found, with the penetration of a vertical normal on a cylinder."""
    eps, k = 4e-8, 100.0
    grid = ContactDetector(Cylinder(R_WHEEL, -0.005, 0.005), Cylinder(R_ROLLER)).y_grid
    centre = 0.5 * (grid[50] + grid[51])
    y = np.linspace(-0.005, 0.005, 2001)
    wheel = TabulatedProfile(y, R_WHEEL + eps * (y - centre) - k * (y - centre) ** 3 / 3)
    assert centre - np.sqrt(eps / k) > grid[50] and centre + np.sqrt(eps / k) < grid[51]
    crest = brentq(lambda v: float(wheel.dw(v)), centre, grid[51], xtol=1e-15)  # of the spline itself
    z = R_ROLLER + float(wheel.w(crest)) - 5e-6
    det = ContactDetector(wheel, Cylinder(R_ROLLER))
    ((_, f, _, _),) = det.scan(np.eye(3), np.array([0.0, 0.0, z]))
    assert np.all(f[1, 45:57] > 0.0)  # the grid sees no sign change near the pair
    found = [c for c in det.detect(np.eye(3), np.array([0.0, 0.0, z])) if abs(c.y_w - crest) < 1e-6]
    assert len(found) == 1
    assert found[0].y_w == pytest.approx(crest, abs=1e-10)
    assert found[0].penetration == pytest.approx(-5e-6, abs=1e-12)


def test_wrench_errors_name_the_bad_input() -> None:
    R, origin = np.eye(3), np.array([0.0, 0.0, R_WHEEL + R_ROLLER - 1e-5])
    (c,) = detect_contacts(CircularCrown(R_WHEEL, 0.05), Cylinder(R_ROLLER), R, origin)
    roller = BodyMotion(np.zeros(3), np.zeros(3), np.array([0.0, 150.0, 0.0]))
    wheel = BodyMotion(origin, np.zeros(3), np.array([0.0, -150.0, 0.0]))
    nan_wheel = BodyMotion(origin, np.array([np.nan, 0.0, 0.0]), wheel.angular_velocity)
    concave = dataclasses.replace(c, curvature_wheel=(c.curvature_wheel[0], -1e3))
    flat = dataclasses.replace(c, p_wheel=c.p_wheel[:2])
    for contact, motion, match in (
        (c, nan_wheel, "wheel_motion.velocity"),
        (concave, wheel, "curvature sums must be positive"),
        (flat, wheel, "contact.p_wheel"),
    ):
        with pytest.raises(ValueError, match=match):
            contact_wrench(contact, motion, roller, RIG.material, 0.3)
