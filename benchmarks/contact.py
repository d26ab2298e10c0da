"""Time per wheel-roller pair: contact detection + contact forces, and a brute-force comparison.

Run: ``.venv/bin/python benchmarks/contact.py`` (prints figures; no assertions). The public
per-pair functions are timed (``detect_contacts``, ``contact_wrench``, ``pair_wrench``: the
compiled kernels of :mod:`rollerrig.rig_model.contact.kernels` behind their argument checks); the first
call of the process is timed separately (it loads the kernels from numba's ``__pycache__``
cache, or compiles them when the cache is missing or stale); ``--cold-jit`` also times a
compilation from scratch in a subprocess with an empty cache directory.

Pose: default scaled profiles (S1002 wheel, UIC60 roller band, 1:5) from ``data/``, the wheel
frame shifted laterally by ``--lateral`` (default -1.5 mm: a single tread contact; at 0 the S1002
flange side overlaps the band edge) and yawed, lowered onto the roller until the deepest contact
has the target penetration, rolling at ~100 rad/s with 0.1 % longitudinal creepage.

Brute force: the same contact point from a general-purpose constrained minimisation
(``scipy.optimize.minimize``, SLSQP) over the four surface parameters ``(x_w, y_w, x_r, y_r)``:
minimise the gap ``(p_w - p_r) . n_r`` subject to ``(p_w - p_r)`` being normal to the roller
(two tangential components zero), started at the nominal point. Penetrations of both methods are
printed so the comparison is seen to be like for like.
"""

from __future__ import annotations

import argparse
import math
import os
import subprocess
import sys
import tempfile
import time
import timeit

import numpy as np
from quick import add_quick_flag, apply_quick
from scipy.optimize import minimize
from scipy.spatial.transform import Rotation

from rollerrig.rig_model.base.rig import load_rig
from rollerrig.rig_model.base.vehicle import load_vehicle
from rollerrig.rig_model.contact import BodyMotion, contact_wrench, detect_contacts, pair_wrench
from rollerrig.rig_model.profiles import Profile, build_profile


def _per_call(fn, calls: int) -> float:
    """Best mean wall time of ``fn()`` [s] over 20 batches of ``calls / 20`` calls (the best batch
    is the least disturbed by other processes on a shared machine)."""
    batch = max(calls // 20, 1)
    return min(timeit.repeat(fn, repeat=20, number=batch)) / batch


def _surface_wheel(profile: Profile, rot: np.ndarray, origin: np.ndarray, x: float, y: float) -> np.ndarray:
    w = float(profile.w(y))
    return origin + rot @ np.array([x, y, -math.sqrt(w * w - x * x)])


def _roller_frame(
    profile: Profile, x: float, y: float
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    r, dr, _ = (float(v) for v in profile.eval(y))
    s = math.sqrt(r * r - x * x)
    p = np.array([x, y, s])
    t1 = np.array([1.0, 0.0, -x / s])
    t2 = np.array([0.0, 1.0, r * dr / s])
    n = np.cross(t1, t2)
    return p, t1 / np.linalg.norm(t1), t2 / np.linalg.norm(t2), n / np.linalg.norm(n)


def brute_force_penetration(wheel: Profile, roller: Profile, rot: np.ndarray, origin: np.ndarray) -> float:
    """Penetration [m] of the deepest point found by SLSQP over (x_w, y_w, x_r, y_r) in mm."""
    scale = 1e-3

    def gap(q: np.ndarray) -> tuple[float, float, float]:
        xw, yw, xr, yr = q * scale
        d = _surface_wheel(wheel, rot, origin, xw, yw)
        p, t1, t2, n = _roller_frame(roller, xr, yr)
        d = d - p
        return float(d @ n), float(d @ t1), float(d @ t2)

    res = minimize(
        lambda q: gap(q)[0] / scale,
        np.zeros(4),
        method="SLSQP",
        constraints=[
            {"type": "eq", "fun": lambda q: gap(q)[1] / scale},
            {"type": "eq", "fun": lambda q: gap(q)[2] / scale},
        ],
        options={"ftol": 1e-14, "maxiter": 200},
    )
    return gap(res.x)[0]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--penetration", type=float, default=30e-6, help="target penetration [m]")
    parser.add_argument(
        "--lateral",
        type=float,
        default=-1.5e-3,
        help="lateral offset of the wheel frame from the band centre [m]",
    )
    parser.add_argument("--yaw", type=float, default=5e-3, help="wheel yaw [rad]")
    parser.add_argument("--repeat", type=int, default=4000, help="calls per timing")
    parser.add_argument(
        "--cold-jit", action="store_true", help="also time a numba compilation with an empty cache"
    )
    add_quick_flag(parser)
    args = apply_quick(parser.parse_args(), repeat=50)

    rig = load_rig("rigs/mdm_1to5.toml")
    vehicle = load_vehicle("vehicles/manchester_wagon.toml")
    phi = rig.scale.phi_L
    wheel_radius = vehicle.wheelset.nominal_wheel_radius / phi
    wheel = build_profile(vehicle.wheel_profile, wheel_radius, phi, "wheel")
    roller = build_profile(rig.roller.profile, rig.roller.radius, phi, "roller")

    rot = Rotation.from_euler("z", args.yaw).as_matrix()
    y_lat = args.lateral
    height = float(roller.w(y_lat)) + float(wheel.w(0.0)) - args.penetration
    origin = np.array([0.0, y_lat, height])

    start = time.perf_counter()
    detect_contacts(wheel, roller, rot, origin)
    t_first = time.perf_counter() - start
    for _ in range(4):  # lift/lower the wheel until the deepest point has the target penetration
        contacts = detect_contacts(wheel, roller, rot, origin)
        if not contacts:
            raise SystemExit(f"benchmark pose: no contact detected at O = {origin}")
        deepest = min(contacts, key=lambda c: c.penetration)
        origin = origin + np.array([0.0, 0.0, (-args.penetration - deepest.penetration) / deepest.normal[2]])
    contacts = detect_contacts(wheel, roller, rot, origin)

    omega_r = 100.0
    roller_motion = BodyMotion(np.zeros(3), np.zeros(3), np.array([0.0, omega_r, 0.0]))
    omega_w = omega_r * rig.roller.radius / wheel_radius * 1.001
    wheel_motion = BodyMotion(origin, np.zeros(3), rot @ np.array([0.0, -omega_w, 0.0]))
    material = rig.material
    mu = 0.3

    t_detect = _per_call(lambda: detect_contacts(wheel, roller, rot, origin), args.repeat)
    t_forces = _per_call(
        lambda: [contact_wrench(c, wheel_motion, roller_motion, material, mu) for c in contacts], args.repeat
    )
    t_single = _per_call(
        lambda: contact_wrench(contacts[0], wheel_motion, roller_motion, material, mu), args.repeat
    )
    t_total = _per_call(
        lambda: pair_wrench(
            detect_contacts(wheel, roller, rot, origin), wheel_motion, roller_motion, material, mu
        ),
        args.repeat,
    )
    t_brute = _per_call(lambda: brute_force_penetration(wheel, roller, rot, origin), 20)
    p_brute = brute_force_penetration(wheel, roller, rot, origin)

    pair = pair_wrench(contacts, wheel_motion, roller_motion, material, mu)
    deepest = min(c.penetration for c in contacts)
    print(
        f"pose: penetration target {args.penetration * 1e6:.1f} um, lateral {args.lateral * 1e3:.2f} mm, "
        f"yaw {args.yaw * 1e3:.1f} mrad; {len(contacts)} contact(s)"
    )
    for c, w in zip(contacts, pair.contacts, strict=True):
        print(
            f"  contact y_w = {c.y_w * 1e3:+.3f} mm: penetration {c.penetration * 1e6:.2f} um, "
            f"N = {w.normal_force:.1f} N, "
            f"a/b = {w.semi_axis_a * 1e3:.3f}/{w.semi_axis_b * 1e3:.3f} mm, xi = {w.creepage_long:.2e}, "
            f"Tx = {w.tangential_long:.2f} N, Ty = {w.tangential_lat:.3f} N"
        )
    print(f"{'us per pair (public API, compiled kernels)':44s}")
    for label, t in (
        ("detection (detect_contacts)", t_detect),
        ("forces (contact_wrench, all points)", t_forces),
        ("  one contact_wrench", t_single),
        ("total (detect + pair_wrench)", t_total),
    ):
        print(f"  {label:42s} {t * 1e6:9.1f}")
    print(f"first call in this process (cache load or compile): {t_first:.2f} s")
    if args.cold_jit:
        print(f"numba compilation with an empty cache (subprocess): {_cold_jit_seconds():.1f} s")
    print(
        f"brute-force detection (SLSQP, 4 par): {t_brute * 1e6:9.1f} us per pair -> "
        f"x{t_brute / t_detect:.0f} the semi-analytic detection"
    )
    print(f"penetration: semi-analytic {deepest * 1e6:.4f} um, brute force {p_brute * 1e6:.4f} um")


def _cold_jit_seconds() -> float:
    """Wall time of the first detection + force call in a fresh interpreter whose numba cache
    directory is empty (``NUMBA_CACHE_DIR``): the compilation of all kernels."""
    code = (
        "import time, numpy as np\n"
        "from rollerrig.rig_model.contact import detect_contacts\n"
        "from rollerrig.rig_model.contact import BodyMotion, pair_wrench\n"
        "from rollerrig.rig_model.config import load_rig\n"
        "from rollerrig.rig_model.profiles import CircularCrown\n"
        "p = CircularCrown(0.09, 0.03)\n"
        "m = BodyMotion(np.zeros(3), np.zeros(3), np.zeros(3))\n"
        "t = time.perf_counter()\n"
        "c = detect_contacts(p, p, np.eye(3), np.array([0.0, 0.0, 0.18 - 1e-5]))\n"
        "pair_wrench(c, m, m, load_rig('rigs/mdm_1to5.toml').material, 0.3)\n"
        "print(time.perf_counter() - t)\n"
    )
    with tempfile.TemporaryDirectory() as cache:
        env = {**os.environ, "NUMBA_CACHE_DIR": cache}
        out = subprocess.run(
            [sys.executable, "-c", code], env=env, capture_output=True, text=True, check=True
        )
    return float(out.stdout.split()[-1])


if __name__ == "__main__":
    main()
