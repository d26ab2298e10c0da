"""The four pairs of the rig in one compiled call (``RigContact``, ``kernels.pairs.rig_pairs``)
against the public API composed pair by pair here (frames from numpy cross products,
``detect_contacts`` and ``pair_wrench`` of each pair, sums in numpy).

Seeded random rig states of the working range: lateral offsets up to +-5 mm (flange contact with
two contact points included), yaw up to +-5 mrad, wheel speeds 60-200 rad/s with roller creep up to
+-2 %, small extra velocities; the height and roll of each wheelset are solved so that each
wheel's deepest point has a drawn penetration of 0-20 um, or a gap (the wheel out of contact).
Every load per wheelset and roller, every pair sum and every per-contact value must agree.
"""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from rollerrig.rig_model.config import load_rig_model
from rollerrig.rig_model.contact import (
    DEFAULT_CONTACT_DAMPING,
    PAIRS,
    BodyMotion,
    RigContact,
    RigContactResult,
    detect_contacts,
    pair_wrench,
    wheel_frame_rotation,
)
from rollerrig.rig_model.contact.kernels import detection as detection_kernel
from rollerrig.rig_model.profiles import Mirrored, build_profile

CFG = load_rig_model()
PHI = CFG.rig.scale.phi_L
R_WHEEL = CFG.vehicle.wheelset.nominal_wheel_radius / PHI
R_ROLLER = CFG.rig.roller.radius
HALF_WHEELBASE = 0.5 * CFG.vehicle.geometry.bogie_wheelbase / PHI
WHEEL_HALF_SPACING = CFG.vehicle.geometry.half_tape_circle_spacing / PHI
ROLLER_AXES = np.array([[HALF_WHEELBASE, 0.0, -R_ROLLER], [-HALF_WHEELBASE, 0.0, -R_ROLLER]])
WHEEL = build_profile(CFG.vehicle.wheel_profile, R_WHEEL, PHI, body="wheel")
ROLLER = build_profile(CFG.rig.roller.profile, R_ROLLER, PHI, body="roller")
N_STATES = 120


def rig_contact(wheel: object = WHEEL, roller: object = ROLLER) -> RigContact:
    """The rig's contact model as ``rollerrig.rig_model.exudyn_rig.parameters.rig_contact`` makes it."""
    return RigContact(
        wheel_left=wheel,
        wheel_right=Mirrored(wheel),
        roller_left=roller,
        roller_right=Mirrored(roller),
        material=CFG.rig.material,
        mu=CFG.model.mu,
        damping=DEFAULT_CONTACT_DAMPING,
        wheel_half_spacing=WHEEL_HALF_SPACING,
        band_half_spacing=CFG.rig.roller.band_half_spacing,
        roller_axes=ROLLER_AXES,
    )


FUSED = rig_contact()


def frame(rotation: np.ndarray) -> np.ndarray:
    """Wheel frame without the spin, by numpy cross products: ``e_y`` the axle,
    ``e_x = e_y x e_z`` normalised, ``e_z = e_x x e_y``."""
    e_y = rotation[:, 1]
    e_x = np.cross(e_y, [0.0, 0.0, 1.0])
    e_x /= np.linalg.norm(e_x)
    return np.column_stack([e_x, e_y, np.cross(e_x, e_y)])


def wheel_pose(rc: RigContact, i: int, side: int, position: np.ndarray, rotation: np.ndarray) -> tuple:
    """Lever (axle centre -> wheel origin) and wheel-frame origin in the band frame of a pair."""
    lever = rotation @ np.array([0.0, side * WHEEL_HALF_SPACING, 0.0])
    return lever, position + lever - rc.band_origin[(i, side)]


def pairs_reference(rc: RigContact, state: tuple[np.ndarray, ...]) -> RigContactResult:
    """The loads of the four pairs from the public API, pair by pair."""
    position, rotation, velocity, angular_velocity, roller_speed = state
    ws_force, ws_torque = np.zeros((2, 3)), np.zeros((2, 3))
    roller_torque, roller_force = np.zeros(2), np.zeros((2, 3))
    pairs = []
    for i, side in PAIRS:
        lever, origin = wheel_pose(rc, i, side, position[i], rotation[i])
        omega = angular_velocity[i]
        wheel = BodyMotion(origin, velocity[i] + np.cross(omega, lever), omega)
        roller = BodyMotion(np.zeros(3), np.zeros(3), np.array([0.0, roller_speed[i], 0.0]))
        contacts = detect_contacts(rc.wheel[side], rc.roller[side], frame(rotation[i]), origin)
        pair = pair_wrench(contacts, wheel, roller, CFG.rig.material, rc.mu, rc.damping)
        pairs.append(pair)
        ws_force[i] += pair.force_on_wheel
        ws_torque[i] += pair.moment_on_wheel + np.cross(lever, pair.force_on_wheel)
        roller_torque[i] += pair.moment_on_roller[1]
        roller_force[i] -= pair.force_on_wheel
    return RigContactResult(ws_force, ws_torque, roller_torque, roller_force, tuple(pairs))


def deepest(rc: RigContact, i: int, side: int, position: np.ndarray, rotation: np.ndarray) -> float:
    """Most negative penetration (or smallest gap, up to 5 mm) of one wheel [m]."""
    _, origin = wheel_pose(rc, i, side, position, rotation)
    found = detect_contacts(rc.wheel[side], rc.roller[side], frame(rotation), origin, 5e-3)
    return min((c.penetration for c in found), default=np.inf)


def wheelset_pose(
    rc: RigContact, i: int, lateral: float, yaw: float, targets: tuple[float, float]
) -> tuple[np.ndarray, np.ndarray] | None:
    """Axle centre and rotation of wheelset ``i`` with the penetrations ``targets`` (left, right)
    [m] of its wheels, or None if not found: Newton on height and roll from 3 mm above the
    nominal height (``d pen / d z = 1``, ``d pen / d roll = +-s``; steps of at most 0.2 mm at
    the wheels, so that a flange never starts deep inside the roller)."""
    z, roll, limit = R_WHEEL + 3e-3, 0.0, 2e-4
    for _ in range(80):
        position = np.array([ROLLER_AXES[i][0], lateral, z])
        rotation = Rotation.from_euler("ZX", [yaw, roll]).as_matrix()
        pen = np.array([deepest(rc, i, side, position, rotation) for side in (1, -1)])
        err = pen - np.asarray(targets)
        if not np.all(np.isfinite(err)):
            return None
        if np.max(np.abs(err)) < 2e-7:
            return position, rotation
        # pen_left ~ dz + s droll, pen_right ~ dz - s droll
        z -= np.clip(0.5 * (err[0] + err[1]), -limit, limit)
        roll -= np.clip(0.5 * (err[0] - err[1]), -limit, limit) / WHEEL_HALF_SPACING
    return None


def random_state(rng: np.random.Generator) -> tuple[np.ndarray, ...]:
    """One rig state (the arguments of ``RigContact.evaluate``) of the working range."""
    position = np.empty((2, 3))
    rotation = np.empty((2, 3, 3))
    for i in range(2):
        while True:
            targets = tuple(
                -rng.uniform(0.0, 20e-6) if rng.random() < 0.85 else rng.uniform(2e-6, 50e-6)
                for _ in range(2)
            )
            pose = wheelset_pose(FUSED, i, rng.uniform(-5e-3, 5e-3), rng.uniform(-5e-3, 5e-3), targets)
            if pose is not None:
                break
        position[i], rotation[i] = pose
    wheel_speed = rng.uniform(60.0, 200.0, 2)
    angular_velocity = rotation[:, :, 1] * wheel_speed[:, None] + rng.uniform(-0.5, 0.5, (2, 3))
    velocity = rng.uniform(-0.02, 0.02, (2, 3))
    roller_speed = -wheel_speed * R_WHEEL / R_ROLLER * (1.0 + rng.uniform(-0.02, 0.02, 2))
    return position, rotation, velocity, angular_velocity, roller_speed


@pytest.fixture(scope="module")
def states() -> list[tuple[np.ndarray, ...]]:
    rng = np.random.default_rng(20261213)
    return [random_state(rng) for _ in range(N_STATES)]


def close(actual: object, desired: object, atol: float) -> None:
    np.testing.assert_allclose(actual, desired, rtol=1e-10, atol=atol)


def assert_same(fused: RigContactResult, ref: RigContactResult) -> None:
    """Every load and per-contact value of ``fused`` equals ``ref`` (to rounding)."""
    scale = max(1.0, float(np.max(np.abs(ref.wheelset_force))))
    for name in ("wheelset_force", "wheelset_torque", "roller_force", "roller_torque"):
        close(getattr(fused, name), getattr(ref, name), 1e-10 * scale)
    assert len(fused.pairs) == len(ref.pairs) == len(PAIRS)
    for k, (pf, pr) in enumerate(zip(fused.pairs, ref.pairs, strict=True)):
        assert fused.contact_count[k] == len(pf.contacts) == len(pr.contacts)
        for name in ("force_on_wheel", "moment_on_wheel", "moment_on_roller"):
            close(getattr(pf, name), getattr(pr, name), 1e-10 * scale)
        for cf, cr in zip(pf.contacts, pr.contacts, strict=True):
            for name in ("force_on_wheel", "moment_on_wheel", "moment_on_roller", "point"):
                np.testing.assert_allclose(
                    getattr(cf, name), getattr(cr, name), rtol=1e-10, atol=1e-12 * scale
                )
            for name in ("normal_force", "tangential_long", "tangential_lat", "spin_moment"):
                np.testing.assert_allclose(
                    getattr(cf, name), getattr(cr, name), rtol=1e-10, atol=1e-10 * scale
                )
            for name in ("creepage_long", "creepage_lat", "spin", "semi_axis_a", "semi_axis_b"):
                close(getattr(cf, name), getattr(cr, name), 1e-14)


def test_wheel_frame_is_the_cross_product_frame(states: list[tuple[np.ndarray, ...]]) -> None:
    for state in states[:20]:
        for rotation in state[1]:
            np.testing.assert_allclose(wheel_frame_rotation(rotation), frame(rotation), atol=1e-15)


def test_fused_equals_pairs_on_random_states(states: list[tuple[np.ndarray, ...]]) -> None:
    counts = []
    for state in states:
        fused = FUSED.evaluate(*state)
        assert_same(fused, pairs_reference(FUSED, state))
        counts.append(fused.contact_count.copy())
    counts = np.array(counts)
    # the sample covers the cases: all wheels in contact, a wheel lifted, two-point contact
    assert np.any(np.all(counts >= 1, axis=1))
    assert np.any(counts == 0)
    assert np.any(counts >= 2)


def test_fused_loads_balance_between_wheelset_and_roller(states: list[tuple[np.ndarray, ...]]) -> None:
    """Action and reaction: the roller force is minus the wheelset force; the wheelset force is
    the sum of its two pairs; the roller torque is the y moment of its pairs on the roller."""
    for state in states[:30]:
        res = FUSED.evaluate(*state)
        np.testing.assert_array_equal(res.roller_force, -res.wheelset_force)
        for i in range(2):
            ks = [k for k, (ws, _side) in enumerate(PAIRS) if ws == i]
            np.testing.assert_allclose(res.wheelset_force[i], sum(res.pairs[k].force_on_wheel for k in ks))
            np.testing.assert_allclose(
                res.roller_torque[i], sum(res.pairs[k].moment_on_roller[1] for k in ks)
            )
            for k in ks:
                total = sum((c.force_on_wheel for c in res.pairs[k].contacts), np.zeros(3))
                np.testing.assert_allclose(res.pairs[k].force_on_wheel, total)


def test_contact_capacity_grows_for_multi_point_contact(states: list[tuple[np.ndarray, ...]]) -> None:
    multi = [s for s in states if max(FUSED.evaluate(*s).contact_count) >= 2][:5]
    assert multi
    rc = rig_contact()
    rc._capacity = 1  # noqa: SLF001 - force the RIG_CAPACITY retry
    for state in multi:
        assert_same(rc.evaluate(*state), pairs_reference(rc, state))
    assert rc._capacity >= 2  # noqa: SLF001


def test_lifted_rig_has_no_loads() -> None:
    position = np.array([[HALF_WHEELBASE, 0.0, R_WHEEL + 1e-3], [-HALF_WHEELBASE, 0.0, R_WHEEL + 1e-3]])
    rotation = np.stack([np.eye(3), np.eye(3)])
    omega = np.array([[0.0, 100.0, 0.0], [0.0, 100.0, 0.0]])
    res = FUSED.evaluate(position, rotation, np.zeros((2, 3)), omega, np.array([-50.0, -50.0]))
    np.testing.assert_array_equal(res.contact_count, 0)
    for name in ("wheelset_force", "wheelset_torque", "roller_force", "roller_torque"):
        np.testing.assert_array_equal(getattr(res, name), 0.0)
    assert all(p.contacts == () for p in res.pairs)


def test_state_shape_error_names_the_argument(states: list[tuple[np.ndarray, ...]]) -> None:
    position, rotation, velocity, omega, speed = states[0]
    with pytest.raises(ValueError, match="rotation must have shape"):
        FUSED.evaluate(position, rotation[0], velocity, omega, speed)


def test_rejected_state_names_the_argument(states: list[tuple[np.ndarray, ...]]) -> None:
    """A non-finite velocity in contact: the force kernel rejects it, the error names it."""
    state = next(s for s in states if np.all(FUSED.evaluate(*s).contact_count >= 1))
    velocity = state[2].copy()
    velocity[0, 0] = np.nan
    with pytest.raises(ValueError, match=r"velocity must be finite"):
        FUSED.evaluate(state[0], state[1], velocity, *state[3:])


def test_pairs_with_more_contacts_than_the_detection_scratch_keeps(
    states: list[tuple[np.ndarray, ...]],
) -> None:
    """The detection's scratch keeps ``detection.CAPACITY`` contact rows; a pair with more makes
    the pair kernel run the detection again on rows of its own (``detection.detect_into``). With
    no rows kept in the scratch, every contact takes that path, and the multi-point states must
    give the same loads and contacts as with the full scratch."""
    multi = [s for s in states if max(FUSED.evaluate(*s).contact_count) >= 2][:5]
    assert multi
    rc = rig_contact()
    args = list(rc.kernel_args)
    args[9] = tuple(detection_kernel.with_rows(work, 0) for work in args[9])
    rc.kernel_args = tuple(args)
    assert all(detection_kernel.capacity(work[7]) == 0 for work in rc.kernel_args[9])
    for state in multi:
        assert_same(rc.evaluate(*state), FUSED.evaluate(*state))
