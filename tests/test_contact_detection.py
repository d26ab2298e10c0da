"""Contact detection (paper 3.1.2, eqs (1)-(12)) against independent computations.

The reference is a brute force that knows nothing of the paper's reduction to F(y_w): a batched
Newton solve of the four raw stationarity conditions (normals antiparallel, distance vector
along the roller normal) in all four surface parameters (x_w, y_w, x_r, y_r), with the normals
from the cross product of the parametric tangents, started from many points along the wheel,
then filtered with the same acceptance rules (indentation, convexity, inside the profiles).
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from contact_cases import (
    ANALYTIC_PAIRS,
    CENTRED_Y,
    PHI,
    R_ROLLER,
    R_WHEEL,
    RIG,
    ROLLER,
    VEHICLE,
    WHEEL,
    place,
)
from scipy.optimize import brentq
from scipy.spatial.transform import Rotation

from rollerrig.rig_model.contact import ContactDetector, ContactPoint, detect_contacts
from rollerrig.rig_model.contact.kernels import detection as detection_kernel
from rollerrig.rig_model.profiles import (
    CircularCrown,
    Cone,
    Cylinder,
    Mirrored,
    Profile,
)

POS_TOL = 1e-6  # contact positions [m]
PEN_TOL = 1e-8  # penetrations [m]


# ---------------------------------------------------------------------------------------------
# brute force
# ---------------------------------------------------------------------------------------------


def _unit(v: np.ndarray) -> np.ndarray:
    return v / np.linalg.norm(v, axis=-1, keepdims=True)


def _surfaces(
    wheel: Profile, roller: Profile, R: np.ndarray, origin: np.ndarray, U: np.ndarray
) -> dict[str, np.ndarray]:
    """Points, unit normals and roller tangents for parameter rows ``U = (x_w, y_w, x_r, y_r)``."""
    xw, yw, xr, yr = U.T
    w, wp, _ = wheel.eval(yw)
    r, rp, _ = roller.eval(yr)
    with np.errstate(invalid="ignore"):
        sw = np.sqrt(w * w - xw * xw)
        sr = np.sqrt(r * r - xr * xr)
    one, zero = np.ones_like(xw), np.zeros_like(xw)
    pw = np.stack([xw, yw, -sw], axis=1)
    tw_x = np.stack([one, zero, xw / sw], axis=1)
    tw_y = np.stack([zero, one, -w * wp / sw], axis=1)
    nw = np.einsum("mij,mj->mi", R, _unit(-np.cross(tw_x, tw_y)))  # outward = away from the axis
    tr_x = np.stack([one, zero, -xr / sr], axis=1)
    tr_y = np.stack([zero, one, r * rp / sr], axis=1)
    nr = _unit(np.cross(tr_x, tr_y))
    p_wheel = origin + np.einsum("mij,mj->mi", R, pw)
    p_roller = np.stack([xr, yr, sr], axis=1)
    return {"pw": p_wheel, "pr": p_roller, "nw": nw, "nr": nr, "tx": _unit(tr_x), "ty": _unit(tr_y)}


def _residual(
    wheel: Profile, roller: Profile, R: np.ndarray, origin: np.ndarray, U: np.ndarray
) -> np.ndarray:
    s = _surfaces(wheel, roller, R, origin, U)
    d = s["pw"] - s["pr"]
    n_sum = s["nr"] + s["nw"]
    return np.stack([n_sum[:, 0], n_sum[:, 1], np.sum(d * s["tx"], 1), np.sum(d * s["ty"], 1)], axis=1)


def _newton(wheel: Profile, roller: Profile, R: np.ndarray, origin: np.ndarray, U: np.ndarray) -> np.ndarray:
    """Batched Newton with a forward-difference Jacobian; rows that fail become NaN."""
    h = 1e-9
    for _ in range(40):
        probes = np.concatenate([U] + [U + h * np.eye(4)[k] for k in range(4)])
        Rs, Os = np.concatenate([R] * 5), np.concatenate([origin] * 5)
        F = _residual(wheel, roller, Rs, Os, probes).reshape(5, -1, 4)
        J = np.stack([(F[k + 1] - F[0]) / h for k in range(4)], axis=2)
        ok = np.all(np.isfinite(J), axis=(1, 2)) & np.all(np.isfinite(F[0]), axis=1)
        ok &= np.abs(np.linalg.det(np.where(ok[:, None, None], J, np.eye(4)))) > 1e-30
        step = np.zeros_like(U)
        step[ok] = np.linalg.solve(J[ok], -F[0][ok][:, :, None])[:, :, 0]
        U = np.where(ok[:, None], U + np.clip(step, -2e-3, 2e-3), np.nan)
    F = _residual(wheel, roller, R, origin, U)
    return np.where(np.all(np.abs(F) < 1e-11, axis=1)[:, None], U, np.nan)


def _lateral_curvature(p: Profile, y: np.ndarray) -> np.ndarray:
    w, dw, d2w = p.eval(y)
    return -d2w / (1.0 + dw * dw) ** 1.5


def brute_force_contacts(
    wheel: Profile,
    roller: Profile,
    poses: list[tuple[np.ndarray, np.ndarray]],
    thresholds: list[float],
    n_starts: int = 24,
) -> list[list[dict[str, np.ndarray]]]:
    """Accepted stationary points of the gap for every pose, from ``n_starts`` starts each."""
    yw0 = np.linspace(wheel.y_min, wheel.y_max, n_starts + 2)[1:-1]
    R = np.repeat(np.array([p[0] for p in poses]), n_starts, axis=0)
    origin = np.repeat(np.array([p[1] for p in poses]), n_starts, axis=0)
    yw = np.tile(yw0, len(poses))
    xw = -wheel.w(yw) * R[:, 2, 0]  # the wheel's lowest point in the roller frame
    p0 = origin + np.einsum("mij,mj->mi", R, np.stack([xw, yw, -np.sqrt(wheel.w(yw) ** 2 - xw**2)], axis=1))
    U0 = np.stack([xw, yw, p0[:, 0], np.clip(p0[:, 1], roller.y_min, roller.y_max)], axis=1)
    U = _newton(wheel, roller, R, origin, U0)
    s = _surfaces(wheel, roller, R, origin, np.nan_to_num(U))
    pen = np.sum((s["pw"] - s["pr"]) * s["nr"], axis=1)
    inside = (
        (U[:, 1] >= wheel.y_min)
        & (U[:, 1] <= wheel.y_max)
        & (U[:, 3] >= roller.y_min)
        & (U[:, 3] <= roller.y_max)
    )
    antiparallel = np.linalg.norm(s["nr"] + s["nw"], axis=1) < 1e-9
    convex = (
        _lateral_curvature(wheel, np.nan_to_num(U[:, 1])) + _lateral_curvature(roller, np.nan_to_num(U[:, 3]))
        > 0
    )
    keep = np.isfinite(U[:, 0]) & inside & antiparallel & convex
    out: list[list[dict[str, np.ndarray]]] = []
    for i, thr in enumerate(thresholds):
        found: list[dict[str, np.ndarray]] = []
        for j in range(i * n_starts, (i + 1) * n_starts):
            if keep[j] and pen[j] < thr and all(np.linalg.norm(s["pw"][j] - f["pw"]) > 1e-6 for f in found):
                found.append({"pw": s["pw"][j], "pr": s["pr"][j], "pen": pen[j], "u": U[j]})
        out.append(found)
    return out


def random_poses(
    wheel: Profile, roller: Profile, n: int, seed: int, y_centre: float = 0.0
) -> tuple[list[tuple[np.ndarray, np.ndarray]], list[float]]:
    """Working range: lateral +-10 mm, yaw and roll +-10 mrad, any spin angle (+-0.5 rad, moves the
    point around the wheel: x_w != 0), overlaps up to 100 um; every second pose also asks for
    near-contacts with gaps up to 0.2 mm."""
    rng = np.random.default_rng(seed)
    poses, thresholds = [], []
    for i in range(n):
        yaw, roll = rng.uniform(-0.01, 0.01, 2)
        R = Rotation.from_euler("ZXY", [yaw, roll, rng.uniform(-0.5, 0.5)]).as_matrix()
        origin = place(
            wheel,
            roller,
            R,
            rng.uniform(-1e-3, 1e-3),
            y_centre + rng.uniform(-0.01, 0.01),
            rng.uniform(0, 1e-4),
        )
        poses.append((R, origin))
        thresholds.append(0.0 if i % 2 == 0 else 2e-4)
    return poses, thresholds


def _compare(wheel: Profile, roller: Profile, poses: list, thresholds: list) -> tuple[int, int]:
    det = ContactDetector(wheel, roller)
    reference = brute_force_contacts(wheel, roller, poses, thresholds)
    n_contacts = n_multi = 0
    for (R, origin), thr, ref in zip(poses, thresholds, reference, strict=True):
        found = det.detect(R, origin, max_penetration_check=thr)
        assert len(found) == len(ref), (R, origin, [c.y_w for c in found], [f["u"][1] for f in ref])
        for c in found:
            match = min(ref, key=lambda f: np.linalg.norm(f["pw"] - c.p_wheel))
            assert np.linalg.norm(match["pw"] - c.p_wheel) < POS_TOL
            assert np.linalg.norm(match["pr"] - c.p_roller) < POS_TOL
            assert abs(match["pen"] - c.penetration) < PEN_TOL
            assert c.penetration < thr
        n_contacts += len(found)
        n_multi += len(found) > 1
    return n_contacts, n_multi


def test_matches_brute_force_on_default_tabulated_profiles() -> None:
    """S1002 on the UIC60 head band (1:5), 200 random poses around the centred wheelset."""
    poses, thresholds = random_poses(WHEEL, ROLLER, 200, seed=11, y_centre=CENTRED_Y)
    n_contacts, n_multi = _compare(WHEEL, ROLLER, poses, thresholds)
    assert n_contacts >= 180 and n_multi >= 1  # the test exercises single and multiple contacts


@pytest.mark.parametrize(
    ("wheel", "roller", "seed"),
    [(*pair, seed) for seed, pair in enumerate(ANALYTIC_PAIRS.values(), start=1)],
    ids=list(ANALYTIC_PAIRS),
)
def test_matches_brute_force_on_analytic_and_synthetic_profiles(
    wheel: Profile, roller: Profile, seed: int
) -> None:
    poses, thresholds = random_poses(wheel, roller, 70, seed=seed)
    n_contacts, _ = _compare(wheel, roller, poses, thresholds)
    assert n_contacts >= 60


def test_crown_on_cylinder_closed_form() -> None:
    """Aligned torus on a cylinder: contact under the crest, penetration = -overlap exactly."""
    wheel, roller = CircularCrown(R_WHEEL, 0.05), Cylinder(R_ROLLER)
    for gy, delta in [(0.0, 1e-5), (0.004, 7e-5), (-0.009, 3e-6)]:
        (c,) = detect_contacts(wheel, roller, np.eye(3), np.array([0.0, gy, R_WHEEL + R_ROLLER - delta]))
        assert c.penetration == pytest.approx(-delta, abs=1e-15)
        assert (c.y_w, c.y_r) == pytest.approx((0.0, gy), abs=1e-12)
        np.testing.assert_allclose(c.normal, [0, 0, 1], atol=1e-12)
        assert c.curvature_wheel == pytest.approx((1 / R_WHEEL, 1 / 0.05), rel=1e-9)
        assert c.curvature_roller == pytest.approx((1 / R_ROLLER, 0.0), abs=1e-9)
    # rolled by phi about x: the contact is where the torus normal is vertical, y_w = -rho sin(phi)
    phi, rho = 0.008, 0.05
    R = Rotation.from_euler("x", phi).as_matrix()
    (c,) = detect_contacts(wheel, roller, R, np.array([0.0, 0.0, R_WHEEL + R_ROLLER - 2e-5]))
    assert c.y_w == pytest.approx(-rho * math.sin(phi), abs=1e-12)
    centre = np.array([0.0, 0.0, R_WHEEL + R_ROLLER - 2e-5]) + R @ np.array([0, 0, -(R_WHEEL - rho)])
    assert c.penetration == pytest.approx(
        centre[2] - rho - R_ROLLER, abs=1e-14
    )  # sphere of radius rho on a plane


@pytest.mark.parametrize("analytic", [False, True], ids=["tabulated", "analytic"])
def test_contact_geometry_is_consistent(analytic: bool) -> None:
    """Points on both surfaces, unit right-handed triad, penetration along the normal; curvatures
    from finite differences of the surfaces themselves (the tabulated splines have jumps of the
    third derivative at their knots, so there the lateral curvature is checked against the
    spline's own second derivative)."""
    wheel, roller = (
        (CircularCrown(R_WHEEL, 0.05), CircularCrown(R_ROLLER, 0.03)) if analytic else (WHEEL, ROLLER)
    )
    poses, _ = random_poses(wheel, roller, 30, seed=3, y_centre=0.0 if analytic else CENTRED_Y)
    checked = 0
    for R, origin in poses:
        for c in detect_contacts(wheel, roller, R, origin):
            checked += 1
            x, y, z = c.p_roller
            assert math.hypot(x, z) == pytest.approx(float(roller.w(y)), abs=1e-13)
            local = R.T @ (c.p_wheel - origin)
            assert math.hypot(local[0], local[2]) == pytest.approx(float(wheel.w(local[1])), abs=1e-13)
            assert (local[0], local[1], c.x_r, c.y_r) == pytest.approx((c.x_w, c.y_w, x, y), abs=1e-13)
            triad = np.array([c.tangent_long, c.tangent_lat, c.normal])
            np.testing.assert_allclose(triad @ triad.T, np.eye(3), atol=1e-12)
            assert np.linalg.det(triad) == pytest.approx(1.0)
            assert c.tangent_long[0] > 0.99 and c.normal[2] > 0.0
            assert np.dot(c.p_wheel - c.p_roller, c.normal) == pytest.approx(c.penetration, abs=1e-15)
            np.testing.assert_allclose(np.cross(c.normal, c.p_wheel - c.p_roller), 0.0, atol=1e-12)
            for prof, yy, xx, k in (
                (wheel, c.y_w, c.x_w, c.curvature_wheel),
                (roller, c.y_r, c.x_r, c.curvature_roller),
            ):
                h = 1e-5
                if analytic:  # lateral: circle through three meridian points (convex > 0)
                    (a, fa), (b, fb), (e, fe) = ((v, float(prof.w(v))) for v in (yy - h, yy, yy + h))
                    area2 = (b - a) * (fe - fa) - (e - a) * (fb - fa)
                    sides = (
                        math.dist((a, fa), (b, fb))
                        * math.dist((b, fb), (e, fe))
                        * math.dist((a, fa), (e, fe))
                    )
                    assert k[1] == pytest.approx(-2 * area2 / sides, rel=1e-6)
                else:
                    _, slope, second = prof.eval(yy)
                    assert k[1] == pytest.approx(-second / (1 + slope**2) ** 1.5, rel=1e-12)
                # rolling direction: normal curvature of the parallel circle through the point (Meusnier)
                rad = float(prof.w(yy))
                pts = [np.array([v, math.sqrt(rad**2 - v**2)]) for v in (xx - h, xx, xx + h)]
                second_diff = (pts[0] + pts[2] - 2 * pts[1]) / h**2
                k_circle = (
                    abs(np.dot(second_diff, pts[1] / rad))
                    / np.dot(pts[2] - pts[0], pts[2] - pts[0])
                    * (2 * h) ** 2
                )
                assert k[0] == pytest.approx(k_circle / math.sqrt(1 + float(prof.dw(yy)) ** 2), rel=1e-5)
    assert checked >= 25


def _wheelset_pairs(rot: np.ndarray, pos: np.ndarray) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """(R, origin) of each wheel in its band frame for a wheelset pose in the rig frame (y left)."""
    s, b = VEHICLE.geometry.half_tape_circle_spacing / PHI, RIG.roller.band_half_spacing
    return {
        side: (rot, pos + rot @ np.array([0.0, sign * s, 0.0]) - np.array([0.0, sign * b, 0.0]))
        for side, sign in (("left", 1.0), ("right", -1.0))
    }


PROFILES = {"left": (WHEEL, ROLLER), "right": (Mirrored(WHEEL), Mirrored(ROLLER))}
MIRROR = np.diag([1.0, -1.0, 1.0])


def _assert_mirror_images(a: list[ContactPoint], b: list[ContactPoint]) -> None:
    assert len(a) == len(b) >= 1
    for ca, cb in zip(a, sorted(b, key=lambda c: -c.y_w), strict=True):
        np.testing.assert_allclose(MIRROR @ ca.p_wheel, cb.p_wheel, atol=1e-12)
        np.testing.assert_allclose(MIRROR @ ca.p_roller, cb.p_roller, atol=1e-12)
        np.testing.assert_allclose(MIRROR @ ca.normal, cb.normal, atol=1e-12)
        assert ca.penetration == pytest.approx(cb.penetration, abs=1e-14)
        assert (ca.y_w, ca.y_r) == pytest.approx((-cb.y_w, -cb.y_r), abs=1e-12)
        assert ca.curvature_wheel == pytest.approx(cb.curvature_wheel, rel=1e-9)


def test_symmetric_wheelset_gives_mirror_image_contacts() -> None:
    """Both wheels of a wheelset (mirrored profiles) on both roller bands."""
    height = place(WHEEL, ROLLER, np.eye(3), 0.0, CENTRED_Y, 3e-5)[2]
    for pitch in (0.0, 0.3):  # pitch is mirror-symmetric and moves the point around the wheel
        rot = Rotation.from_euler("y", pitch).as_matrix()
        pairs = _wheelset_pairs(rot, np.array([0.0, 0.0, height]))
        found = {side: detect_contacts(*PROFILES[side], *pairs[side]) for side in pairs}
        _assert_mirror_images(found["left"], found["right"])
    rng = np.random.default_rng(8)  # a general pose and its mirror image swap the two sides
    n_general = 0
    for _ in range(10):
        rot = Rotation.from_euler("zxy", rng.uniform(-0.01, 0.01, 3)).as_matrix()
        pos = np.array([rng.uniform(-1e-3, 1e-3), rng.uniform(-2e-3, 2e-3), height])
        pairs = _wheelset_pairs(rot, pos)
        mirrored = _wheelset_pairs(MIRROR @ rot @ MIRROR, MIRROR @ pos)
        left = detect_contacts(*PROFILES["left"], *pairs["left"])
        right_of_mirror = detect_contacts(*PROFILES["right"], *mirrored["right"])
        if left:
            _assert_mirror_images(left, right_of_mirror)
            n_general += 1
        else:
            assert not right_of_mirror
    assert n_general >= 5


class TwoBumps(Profile):
    """A cylinder with two Gaussian bumps (heights h1, h2 at y1, y2): two convex crests."""

    def __init__(self) -> None:
        self.y_min, self.y_max = -0.01, 0.01
        self.bumps = ((-0.004, 3e-5, 1.5e-3), (0.003, 2e-5, 1.0e-3))  # (centre, height, width)

    def eval(self, y: np.ndarray | float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        y = np.asarray(y, dtype=float)
        w, dw, d2w = np.full_like(y, R_WHEEL), np.zeros_like(y), np.zeros_like(y)
        for c, h, s in self.bumps:
            g = h * np.exp(-((y - c) ** 2) / s**2)
            w = w + g
            dw = dw - 2 * (y - c) / s**2 * g
            d2w = d2w + (4 * (y - c) ** 2 / s**4 - 2 / s**2) * g
        return w, dw, d2w


def test_two_contacts_on_one_wheel() -> None:
    wheel, roller = TwoBumps(), Cylinder(R_ROLLER)
    crests = [brentq(lambda y: float(wheel.dw(y)), c - 5e-4, c + 5e-4, xtol=1e-15) for c, _, _ in wheel.bumps]
    heights = [float(wheel.w(y)) for y in crests]
    z = R_ROLLER + min(heights) - 5e-6  # both crests overlap: 5 um and 5 um + height difference
    found = detect_contacts(wheel, roller, np.eye(3), np.array([0.0, 0.0, z]))
    assert [c.y_w for c in found] == pytest.approx(crests, abs=1e-10)
    assert [c.penetration for c in found] == pytest.approx([z - R_ROLLER - h for h in heights], abs=1e-14)
    # lifted so that only the higher crest touches: one contact
    z_high = R_ROLLER + max(heights) - 1e-6
    (only,) = detect_contacts(wheel, roller, np.eye(3), np.array([0.0, 0.0, z_high]))
    assert only.y_w == pytest.approx(crests[int(np.argmax(heights))], abs=1e-10)
    # near-contacts with a positive gap are returned on request only
    near = detect_contacts(wheel, roller, np.eye(3), np.array([0.0, 0.0, z_high]), max_penetration_check=1e-3)
    assert len(near) == 2 and max(c.penetration for c in near) > 0.0


def test_more_contacts_than_the_scratch_keeps() -> None:
    """``detect_into`` on scratch rows for one contact (``detection.with_rows``) finds both crests
    of the two-bump wheel: it runs again on rows of its own, which hold what ``detect`` finds with
    the full scratch, row for row."""
    det = ContactDetector(TwoBumps(), Cylinder(R_ROLLER))
    heights = [float(det.wheel.w(c)) for c, _, _ in TwoBumps().bumps]
    origin = np.array([0.0, 0.0, R_ROLLER + min(heights) - 5e-6])
    a = det.kernel_args
    full = detection_kernel.detect(np.eye(3), origin, *a, 0.0)
    work = detection_kernel.with_rows(detection_kernel.workspace(a.grid.shape[1]), 1)
    assert detection_kernel.capacity(work[7]) == 1 and full.shape[0] == 2
    rows, n = detection_kernel.detect_into(np.eye(3), origin, *a, 0.0, work)
    assert n == 2 and rows is not work[7]
    np.testing.assert_array_equal(rows[:n], full)


def test_sign_change_without_a_root_is_rejected() -> None:
    """A sampled sign change where the exact F has no root (as at a pole, where F jumps through
    infinity) gives no contact: the refined point fails the |F| and parallelism checks."""
    wheel, roller = Cone(R_WHEEL, 0.05), CircularCrown(R_ROLLER, 0.06)
    det = ContactDetector(wheel, roller)
    R, origin = np.eye(3), np.array([0.0, 0.0, R_WHEEL + R_ROLLER - 1e-5])
    (true_contact,) = det.detect(R, origin)
    ((index, f, inside, key),) = det.scan(R, origin)
    k = int(np.argmin(np.abs(det.y_grid - (true_contact.y_w + 4e-3))))  # far from the true root
    fake = np.nan_to_num(f, nan=1.0).copy()
    fake[:, :] = np.abs(fake) + 1e-3  # no sign change anywhere ...
    fake[:, k + 1] = -fake[:, k + 1]  # ... except a jump at k, k+1
    assert det.detect_on_grid(R, origin, [(index, fake, np.ones_like(inside), key)]) == []
    # the unaltered grid values give the true contact
    assert len(det.detect_on_grid(R, origin, det.scan(R, origin))) == 1


def test_bad_pose_shapes() -> None:
    with pytest.raises(ValueError, match="3x3"):
        detect_contacts(Cylinder(0.09), Cylinder(0.09), np.eye(2), np.zeros(3))


def test_grid_scan_matches_exact_f() -> None:
    """The vectorised grid values of F (eqs (4)-(12), roller tables) equal the exact scalar F."""
    det = ContactDetector(WHEEL, ROLLER)
    poses, _ = random_poses(WHEEL, ROLLER, 20, seed=21, y_centre=CENTRED_Y)
    compared = 0
    for R, origin in poses:
        for piece, f, inside, _ in det.scan(R, origin):
            for branch in (0, 1):
                for k in range(0, det.y_grid.size, 7):
                    exact = det.f_exact(det.y_grid[k], branch, piece, R, origin)
                    if exact is None:
                        assert np.isnan(f[branch, k])
                    elif inside[branch, k]:
                        assert f[branch, k] == pytest.approx(exact, abs=1e-7)  # table interpolation
                        compared += 1
    assert compared > 500


class Shoulder(Profile):
    """``w = R + eps (y - c) - k (y - c)^3 / 3``: a convex crest and a concave hollow only
    ``2 sqrt(eps / k)`` apart (a pair of roots of F closer than the grid)."""

    def __init__(self, centre: float, eps: float = 4e-8, k: float = 100.0) -> None:
        self.y_min, self.y_max = -0.005, 0.005
        self.c, self.eps, self.k = centre, eps, k

    def eval(self, y: np.ndarray | float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        t = np.asarray(y, dtype=float) - self.c
        return R_WHEEL + self.eps * t - self.k * t**3 / 3, self.eps - self.k * t**2, -2 * self.k * t


def test_root_pair_between_grid_points_is_found() -> None:
    """Both roots of F lie between two grid points (no sampled sign change): the crest must
    still be found, with the closed-form penetration (normal vertical on a cylinder roller)."""
    grid = ContactDetector(Shoulder(0.0), Cylinder(R_ROLLER)).y_grid
    centre = 0.5 * (grid[50] + grid[51])
    wheel = Shoulder(centre)
    det = ContactDetector(wheel, Cylinder(R_ROLLER))
    crest = centre + math.sqrt(wheel.eps / wheel.k)
    assert grid[50] < centre - math.sqrt(wheel.eps / wheel.k) and crest < grid[51]
    z = R_ROLLER + float(wheel.w(crest)) - 5e-6
    (_, f, _, _) = det.scan(np.eye(3), np.array([0.0, 0.0, z]))[0]
    assert np.all(f[1, 45:57] > 0.0)  # the grid sees no sign change near the pair
    found = det.detect(np.eye(3), np.array([0.0, 0.0, z]))
    crest_contacts = [c for c in found if abs(c.y_w - crest) < 1e-6]
    assert len(crest_contacts) == 1
    assert crest_contacts[0].y_w == pytest.approx(crest, abs=1e-10)
    assert crest_contacts[0].penetration == pytest.approx(-5e-6, abs=1e-12)


@pytest.mark.parametrize("threshold", [0.0, 2e-4, 1e-3])
def test_gap_window_finds_what_the_whole_grid_finds(threshold: float) -> None:
    """The detection evaluates the grid only where the gap bound allows a contact
    (``rollerrig.rig_model.contact.kernels.detection._gap_window``); on the whole grid (``detect_on_grid`` of
    the full ``scan``) it finds exactly the same contacts, over random poses of the default profiles:
    lateral offsets up to the flange, yaw and roll, from clear of the roller to deep overlap."""
    det = ContactDetector(WHEEL, ROLLER)
    rng = np.random.default_rng(3)
    compared = touching = 0
    for _ in range(150):
        yaw, roll = rng.uniform(-0.02, 0.02), rng.uniform(-0.01, 0.01)
        R = Rotation.from_euler("zx", [yaw, roll]).as_matrix()
        y = CENTRED_Y + rng.uniform(-8e-3, 8e-3)
        origin = place(WHEEL, ROLLER, R, 0.0, y, rng.uniform(-3e-4, 1.5e-4), samples=300)
        windowed = det.detect(R, origin, max_penetration_check=threshold)
        whole = det.detect_on_grid(R, origin, det.scan(R, origin), max_penetration_check=threshold)
        assert [(c.y_w, c.penetration) for c in windowed] == [(c.y_w, c.penetration) for c in whole]
        compared += 1
        touching += bool(whole)
    assert compared == 150 and 30 < touching < 150  # both clear and touching poses were seen


def test_bucketed_interval_lookups_agree_with_bisect() -> None:
    """The profile spline's interval and the roller table's key count come from bucket tables
    (``detection._spline_interval``, ``detection._count_at_or_below``) instead of a bisection: for
    values on and between the breakpoints, beyond both ends, infinite and NaN they give what
    ``bisect_right`` gives (NaN: the count of all, as a bisection whose every comparison fails)."""
    from bisect import bisect_right

    from rollerrig.rig_model.contact.kernels import detection as kernel

    rng = np.random.default_rng(11)
    spline = ROLLER.kernel_data()
    packed = kernel.pack_profile(spline)
    breaks = np.asarray(spline.breaks)
    i_br = 6 + spline.x0.size
    keys = np.sort(rng.uniform(-1.0, 2.0, 300)) ** 3  # uneven spacing
    start = kernel._bucket_starts(keys, keys.size)
    for table, lookup in (
        (breaks, lambda u: kernel._spline_interval(packed, i_br, breaks.size, u)),
        (keys, lambda u: kernel._count_at_or_below(keys, start, u)),
    ):
        span = table[-1] - table[0]
        values = [*table, *rng.uniform(table[0] - 0.1 * span, table[-1] + 0.1 * span, 2000)]
        values += [np.nextafter(table[5], -np.inf), np.inf, -np.inf]
        for u in values:
            assert lookup(float(u)) == bisect_right(table.tolist(), u), u
        assert lookup(math.nan) == table.size
