"""The fused four-pair kernel (``RigContact(backend="fused")``, ``contact_kernel.rig_pairs``)
against the per-pair path (``backend="pairs"``: frames in numpy, ``detect_contacts`` and
``pair_wrench`` pair by pair, sums in numpy).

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

from rig_model.config import load_rig_model
from rig_model.contact import detect_contacts
from rig_model.contact_forces import DEFAULT_CONTACT_DAMPING
from rig_model.profiles import Cylinder, Mirrored, build_profile
from rig_model.rig_contact import PAIRS, RigContact, RigContactResult, wheel_frame_rotation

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


def rig_contact(backend: str, wheel: object = WHEEL, roller: object = ROLLER) -> RigContact:
    """The rig's contact model as ``RigModel._build_contact`` makes it."""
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
        backend=backend,
    )


FUSED = rig_contact("fused")
PAIRS_PATH = rig_contact("pairs")


def deepest(rc: RigContact, i: int, side: int, position: np.ndarray, rotation: np.ndarray) -> float:
    """Most negative penetration (or smallest gap, up to 5 mm) of one wheel [m]."""
    lever = rotation @ rc.wheel_offset[side]
    origin = position + lever - rc.band_origin[(i, side)]
    found = detect_contacts(rc.wheel[side], rc.roller[side], wheel_frame_rotation(rotation), origin, 5e-3)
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
            pose = wheelset_pose(PAIRS_PATH, i, rng.uniform(-5e-3, 5e-3), rng.uniform(-5e-3, 5e-3), targets)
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


def test_fused_equals_pairs_on_random_states(states: list[tuple[np.ndarray, ...]]) -> None:
    counts = []
    for state in states:
        fused = FUSED.evaluate(*state)
        assert_same(fused, PAIRS_PATH.evaluate(*state))
        counts.append(fused.contact_count.copy())
    counts = np.array(counts)
    # the sample covers the cases: all wheels in contact, a wheel lifted, two-point contact
    assert np.any(np.all(counts >= 1, axis=1))
    assert np.any(counts == 0)
    assert np.any(counts >= 2)
    assert FUSED.backend == "fused" and PAIRS_PATH.backend == "pairs"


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
    multi = [s for s in states if max(len(p.contacts) for p in PAIRS_PATH.evaluate(*s).pairs) >= 2][:5]
    assert multi
    rc = rig_contact("fused")
    rc._capacity = 1  # noqa: SLF001 - force the RIG_CAPACITY retry
    for state in multi:
        assert_same(rc.evaluate(*state), PAIRS_PATH.evaluate(*state))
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


class _NoKernelCylinder(Cylinder):
    """A profile without kernel data (as a user subclass): the fused backend cannot take it."""

    def kernel_data(self) -> None:
        return None


def test_backend_selection() -> None:
    with pytest.raises(ValueError, match="backend must be one of"):
        rig_contact("numba")
    plain = _NoKernelCylinder(R_WHEEL)
    with pytest.raises(ValueError, match="backend 'fused' needs kernel_data"):
        rig_contact("fused", wheel=plain)
    assert rig_contact("auto", wheel=plain).backend == "pairs"
    assert rig_contact("auto").backend == "fused"


def test_rejected_force_data_raise_the_reference_error(states: list[tuple[np.ndarray, ...]]) -> None:
    """A non-finite velocity in contact: the force kernel rejects it, the fused evaluation is
    repeated by the per-pair path, which raises the reference path's error."""
    state = next(s for s in states if all(p.contacts for p in PAIRS_PATH.evaluate(*s).pairs))
    velocity = state[2].copy()
    velocity[0, 0] = np.nan
    bad = (state[0], state[1], velocity, *state[3:])
    with pytest.raises(ValueError, match=r"wheel_motion\.velocity must be 3 finite values") as ref:
        PAIRS_PATH.evaluate(*bad)
    with pytest.raises(ValueError) as fused:
        FUSED.evaluate(*bad)
    assert str(fused.value) == str(ref.value)
