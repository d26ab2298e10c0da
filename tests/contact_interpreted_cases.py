"""Seeded contact cases run twice by ``tests/test_contact_interpreted.py``: compiled (numba) and
interpreted (the same kernels with ``NUMBA_DISABLE_JIT=1``, in a subprocess that runs this file).

``python tests/contact_interpreted_cases.py OUT.pkl`` writes :func:`results` to ``OUT.pkl``.
"""

from __future__ import annotations

import pickle
import sys

import numpy as np
from contact_cases import (
    ANALYTIC_PAIRS,
    CENTRED_Y,
    FLAT_TOP_ROLLER,
    PHI,
    R_ROLLER,
    R_WHEEL,
    RIG,
    ROLLER,
    VEHICLE,
    WHEEL,
    place,
)
from scipy.spatial.transform import Rotation

from rollerrig.rig_model.contact import BodyMotion, ContactDetector, RigContact, contact_wrench
from rollerrig.rig_model.profiles import Cone, Mirrored, Profile, Shifted

#: (name, wheel, roller, poses, lateral centre) of the detection cases
PAIRS: list[tuple[str, Profile, Profile, int, float]] = [
    ("s1002-uic60", WHEEL, ROLLER, 40, CENTRED_Y),
    ("mirrored", Mirrored(WHEEL), ROLLER, 10, -CENTRED_Y),
    *((name, wheel, roller, 10, 0.0) for name, (wheel, roller) in ANALYTIC_PAIRS.items()),
    (
        "wrapped",
        Shifted(Mirrored(Cone(R_WHEEL, 0.05)), 1e-3),
        Mirrored(Shifted(FLAT_TOP_ROLLER, -5e-4)),
        10,
        0.0,
    ),
]


def poses(wheel: Profile, roller: Profile, n: int, seed: int, y_centre: float) -> list[tuple]:
    """Working range: lateral +-10 mm, yaw and roll of log-uniform size 1e-7..1e-2 rad, spin
    angle +-0.5 rad, overlaps up to 100 um; every second pose also asks for near-contacts with
    gaps up to 0.2 mm."""
    rng = np.random.default_rng(seed)
    out = []
    for i in range(n):
        yaw, roll = np.sign(rng.uniform(-1, 1, 2)) * 10.0 ** rng.uniform(-7.0, -2.0, 2)
        R = Rotation.from_euler("ZXY", [yaw, roll, rng.uniform(-0.5, 0.5)]).as_matrix()
        lateral = y_centre + rng.uniform(-0.01, 0.01)
        origin = place(wheel, roller, R, rng.uniform(-1e-3, 1e-3), lateral, rng.uniform(0, 1e-4), samples=400)
        out.append((R, origin, 0.0 if i % 2 == 0 else 2e-4))
    return out


def _motions(rng: np.random.Generator, R: np.ndarray, origin: np.ndarray) -> tuple[BodyMotion, BodyMotion]:
    """Rolling at 60-200 rad/s about the wheel axis with slip of log-uniform size 1e-6..1e-2
    (longitudinal, lateral, spin rates) and vertical velocities of some 0.1 m/s."""
    omega_r = rng.uniform(60.0, 200.0)
    slip = 10.0 ** rng.uniform(-6.0, -2.0)
    omega_w = omega_r * (1.0 + slip * rng.choice([-1.0, 1.0]))
    roller = BodyMotion(np.zeros(3), np.zeros(3), np.array([0.0, omega_r, 0.0]))
    wheel = BodyMotion(
        origin,
        np.array([0.0, rng.normal(0.0, slip * omega_r * R_ROLLER), rng.normal(0.0, 0.3)]),
        R @ np.array([rng.normal(0.0, slip * omega_r), -omega_w, rng.normal(0.0, slip * omega_r)]),
    )
    return wheel, roller


def rig_states(n: int, seed: int) -> list[tuple[np.ndarray, ...]]:
    """Random body states of the two wheelsets near their running position."""
    rng = np.random.default_rng(seed)
    half_wheelbase = 0.5 * VEHICLE.geometry.bogie_wheelbase / PHI
    states = []
    for _ in range(n):
        pos = np.array([[half_wheelbase, 0.0, R_WHEEL - 4e-6], [-half_wheelbase, 0.0, R_WHEEL - 4e-6]])
        pos[:, 1] += rng.uniform(-3e-3, 3e-3, 2)
        pos[:, 2] += rng.uniform(-4e-6, 4e-6, 2)
        rot = np.stack(
            [Rotation.from_rotvec(rng.normal(0.0, [2e-3, 0.5, 2e-3])).as_matrix() for _ in range(2)]
        )
        vel = rng.normal(0.0, [0.01, 0.01, 0.01], (2, 3))
        omega = np.array([r[:, 1] * 150.0 for r in rot]) + rng.normal(0.0, 0.1, (2, 3))
        states.append((pos, rot, vel, omega, np.array([-150.3, -149.8])))
    return states


def results() -> dict[str, object]:
    """Every contact row, wrench and rig evaluation of the cases (plain numpy arrays)."""
    out: dict[str, object] = {}
    rng = np.random.default_rng(7)
    for k, (name, wheel, roller, n, y_centre) in enumerate(PAIRS):
        det = ContactDetector(wheel, roller)
        rows, wrenches = [], []
        for R, origin, thr in poses(wheel, roller, n, seed=11 + k, y_centre=y_centre):
            contacts = det.detect(R, origin, thr)
            rows.append(np.array([np.r_[c.p_wheel, c.normal, c.penetration, c.y_w, c.y_r] for c in contacts]))
            wheel_motion, roller_motion = _motions(rng, R, origin)
            mu = rng.uniform(0.02, 0.5)
            wrenches.append(
                np.array(
                    [
                        np.r_[
                            w.force_on_wheel,
                            w.moment_on_wheel,
                            w.normal_force,
                            w.tangential_long,
                            w.spin_moment,
                        ]
                        for w in (
                            contact_wrench(c, wheel_motion, roller_motion, RIG.material, mu) for c in contacts
                        )
                    ]
                )
            )
        out[f"detect/{name}"] = rows
        out[f"wrench/{name}"] = wrenches
    half_wheelbase = 0.5 * VEHICLE.geometry.bogie_wheelbase / PHI
    rig = RigContact(
        WHEEL, Mirrored(WHEEL), ROLLER, Mirrored(ROLLER), RIG.material, 0.3, 5e3,
        VEHICLE.geometry.half_tape_circle_spacing / PHI, RIG.roller.band_half_spacing,
        np.array([[half_wheelbase, 0.0, -R_ROLLER], [-half_wheelbase, 0.0, -R_ROLLER]]),
    )  # fmt: skip
    evaluations = []
    for state in rig_states(6, seed=3):
        r = rig.evaluate(*state)
        evaluations.append(
            np.r_[r.wheelset_force.ravel(), r.wheelset_torque.ravel(), r.roller_torque, r.contact_count]
        )
    out["rig"] = evaluations
    return out


if __name__ == "__main__":
    with open(sys.argv[1], "wb") as fh:
        pickle.dump(results(), fh)
