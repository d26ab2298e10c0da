"""Out-of-round wheels and rollers (issue 20, item 3; ``docs/disturbances.md``), against
independent computations.

* all round (the default): no geometry rows, and the 3D contact through the feature's path
  with zero deviations (every contact through ``deviate_contact``) is bit for bit the contact
  without it, on seeded random rig states (``tests/test_rig_contact.py``);
* :func:`rollerrig.rig_model.out_of_round.radius_deviation`: its derivative against central finite
  differences of itself; the flat's depth at its centre, zero outside it, the polygon's and the
  eccentricity's closed forms;
* a static deviation in the 3D contact: the normal force of the deviated contact against the
  Hertz closed form ``N ∝ delta^1.5`` from the nominal one (eq. (13), no damping at rest);
* the 2D rig: zero deviations give the round rig, a polygon's normal-force spectrum peaks at
  ``n omega / (2 pi)``, a static eccentricity settles at the Hertz equilibrium on the
  suspension;
* bad config input: one message naming the key.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from pydantic import ValidationError
from test_rig_contact import FUSED, R_ROLLER, R_WHEEL, deepest, random_state, rig_contact, wheelset_pose

from rollerrig.rig_model.base.rig import load_rig
from rollerrig.rig_model.base.vehicle import load_vehicle
from rollerrig.rig_model.config import OutOfRoundConfig, OutOfRoundSetConfig, load_rig_model
from rollerrig.rig_model.contact import RigContact
from rollerrig.rig_model.out_of_round import N_GEOMETRY, geometry, pack_rotors, radius_deviation
from rollerrig.rig_model.virtual_rig import VirtualRollerRig, VirtualRollerRigConfig

ARRAYS = ("wheelset_force", "wheelset_torque", "roller_force", "roller_torque", "contact_count")


def _with_rows(rows: np.ndarray) -> RigContact:
    """:func:`test_rig_contact.rig_contact` with the out-of-round rows ``rows`` (4, N_GEOMETRY)."""
    base = rig_contact()
    rc = RigContact(
        wheel_left=base.wheel[1], wheel_right=base.wheel[-1], roller_left=base.roller[1],
        roller_right=base.roller[-1], material=load_rig_model().rig.material, mu=load_rig_model().model.mu,
        damping=base.kernel_args[6][2], wheel_half_spacing=base.kernel_args[6][0],
        band_half_spacing=load_rig_model().rig.roller.band_half_spacing,
        roller_axes=np.array([base.band_origin[(0, 1)], base.band_origin[(1, 1)]]) * [1.0, 0.0, 1.0],
        out_of_round=rows,
    )  # fmt: skip
    return rc


@pytest.fixture(scope="module")
def states() -> list[tuple[np.ndarray, ...]]:
    rng = np.random.default_rng(20261224)
    return [random_state(rng) for _ in range(40)]


def test_round_default_has_no_rows() -> None:
    cfg = load_rig_model()
    assert not cfg.disturbances.out_of_round.active
    assert pack_rotors(cfg.disturbances.out_of_round, R_WHEEL, R_ROLLER) == []
    # an order or phase without an amplitude is still round
    quiet = OutOfRoundSetConfig(wheelset=(OutOfRoundConfig(polygon_order=7, polygon_phase=1.0),) * 2)
    assert pack_rotors(quiet, R_WHEEL, R_ROLLER) == []
    assert FUSED.kernel_args[-1].shape == (0, N_GEOMETRY)
    assert FUSED.kernel_args[6][8] == 0.0  # the detection's gap bound: touching contacts only


def test_zero_deviation_path_is_bit_for_bit_the_round_contact(states: list[tuple[np.ndarray, ...]]) -> None:
    """Zero rows: every contact goes through ``deviate_contact`` (the approach rate, the moved
    points), which must leave every bit as the contact without the feature; roller angles drawn."""
    zero = _with_rows(np.zeros((4, N_GEOMETRY)))
    assert zero.kernel_args[-1].shape == (4, N_GEOMETRY)
    rng = np.random.default_rng(3)
    in_contact = 0
    for state in states:
        ref = FUSED.evaluate(*state)
        got = zero.evaluate(*state, roller_angle=rng.uniform(-math.pi, math.pi, 2))
        for name in ARRAYS:
            assert getattr(got, name).tobytes() == getattr(ref, name).tobytes(), name
        for pg, pr in zip(got.pairs, ref.pairs, strict=True):
            for cg, cr in zip(pg.contacts, pr.contacts, strict=True):
                for name in ("force_on_wheel", "moment_on_wheel", "point", "normal_force", "creepage_long"):
                    assert np.asarray(getattr(cg, name)).tobytes() == np.asarray(getattr(cr, name)).tobytes()
                in_contact += 1
    assert in_contact > 40


def test_a_deviation_changes_the_contact(states: list[tuple[np.ndarray, ...]]) -> None:
    """The comparison above can fail: a 20 um wheel polygon changes the loads."""
    rows = np.zeros((4, N_GEOMETRY))
    rows[:2] = geometry(OutOfRoundConfig(polygon_order=5, polygon_amplitude=20e-6), R_WHEEL)
    rows[2:] = geometry(OutOfRoundConfig(), R_ROLLER)
    rc = _with_rows(rows)
    state = next(s for s in states if np.all(FUSED.evaluate(*s).contact_count >= 1))
    assert not np.array_equal(rc.evaluate(*state).wheelset_force, FUSED.evaluate(*state).wheelset_force)


def _rotor(**kw: float) -> tuple[float, ...]:
    return geometry(OutOfRoundConfig(**kw), R_WHEEL)


@pytest.mark.parametrize(
    "kw",
    [
        {"polygon_order": 7, "polygon_amplitude": 3e-5, "polygon_phase": 0.4},
        {"eccentricity": 2e-5, "eccentricity_phase": -1.1},
        {"flat_depth": 1.8e-4, "flat_length": 0.01, "flat_phase": 2.0},
        {"polygon_order": 3, "polygon_amplitude": 1e-5, "eccentricity": 5e-6, "flat_depth": 1e-4,
         "flat_length": 0.008, "flat_phase": -2.5},
    ],
)  # fmt: skip
def test_derivatives_are_the_finite_differences(kw: dict[str, float]) -> None:
    g = _rotor(**kw)
    h = 1e-6
    for psi in np.linspace(-math.pi, math.pi, 397):
        d1 = radius_deviation(g, psi)[1]
        p, m = radius_deviation(g, psi + h)[0], radius_deviation(g, psi - h)[0]
        assert abs((p - m) / (2 * h) - d1) <= 1e-5 * abs(d1) + 1e-10


def test_closed_forms_of_polygon_eccentricity_and_flat() -> None:
    psi = np.linspace(-math.pi, math.pi, 1001)
    poly = _rotor(polygon_order=9, polygon_amplitude=4e-5, polygon_phase=0.3)
    np.testing.assert_allclose(
        [radius_deviation(poly, p)[0] for p in psi], 4e-5 * np.cos(9 * (psi - 0.3)), rtol=0, atol=1e-18
    )
    ecc = _rotor(eccentricity=1e-5, eccentricity_phase=1.0)
    np.testing.assert_allclose(
        [radius_deviation(ecc, p)[0] for p in psi], 1e-5 * np.cos(psi - 1.0), rtol=0, atol=1e-18
    )
    depth, length, phase = 1.8e-4, 0.01, 3.0  # near +-pi: the wrap is exercised
    flat = _rotor(flat_depth=depth, flat_length=length, flat_phase=phase)
    assert radius_deviation(flat, phase) == (-depth, 0.0)
    half = length / (2 * R_WHEEL)
    for u in np.linspace(-math.pi, math.pi, 2001):
        dr = radius_deviation(flat, phase + u)[0]
        if abs(u) >= half:
            assert dr == 0.0
        else:  # the haversine in the arc length s from the flat's start
            s = R_WHEEL * (u + half)
            assert dr == pytest.approx(-0.5 * depth * (1 - math.cos(2 * math.pi * s / length)), abs=1e-18)
    assert abs(radius_deviation(flat, phase + half * (1 - 1e-9))[0]) < 1e-20  # continuous at the edge


def test_static_deviation_follows_the_hertz_closed_form(states: list[tuple[np.ndarray, ...]]) -> None:
    """At rest (no velocities: no damping, no creep, no approach rate) a wheel eccentricity ``e``
    centred on the contact adds ``dr = e cos(psi - phase)`` to the approach ``delta``; Hertz
    (eq. (13), the nominal shape kept) ``N = k delta^1.5`` then gives
    ``(N(dr) / N(0))^(2/3) - 1 = dr / delta`` whatever ``k`` and ``delta``: for ``2 e`` and ``-e``
    that is exactly 2 and -1 times the value for ``e`` (contacts with ``delta > 2 e``)."""
    e = 1e-6
    contacts = {}
    for label, ecc, phase in (("e", e, -0.5), ("2e", 2 * e, -0.5), ("-e", e, 0.5)):
        rows = np.zeros((4, N_GEOMETRY))
        rows[:2] = _rotor(eccentricity=ecc, eccentricity_phase=phase * math.pi)  # the bottom of a wheel
        contacts[label] = _with_rows(rows)
    checked = 0
    for position, rotation, *_ in states:
        rest = (position, rotation, np.zeros((2, 3)), np.zeros((2, 3)), np.zeros(2))
        ref = FUSED.evaluate(*rest)
        got = {label: rc.evaluate(*rest) for label, rc in contacts.items()}
        for k, pr in enumerate(ref.pairs):
            if any(len(g.pairs[k].contacts) != len(pr.contacts) for g in got.values()):
                continue  # a contact appeared or vanished: no nominal force to compare
            for c, cr in enumerate(pr.contacts):
                if not cr.normal_force > 0.0:
                    continue
                x = {
                    lab: (g.pairs[k].contacts[c].normal_force / cr.normal_force) ** (2 / 3) - 1
                    for lab, g in got.items()
                }
                assert x["e"] > 0.0
                if x["e"] > 0.5:
                    continue  # delta < 2 e: -e (nearly) lifts the wheel, the force is clipped at 0
                assert x["2e"] / x["e"] == pytest.approx(2.0, rel=1e-6)
                assert x["-e"] / x["e"] == pytest.approx(-1.0, rel=1e-6)
                checked += 1
    assert checked > 20


def test_bad_config_names_the_key() -> None:
    with pytest.raises(ValidationError, match="flat_length"):
        OutOfRoundConfig(flat_depth=1e-4)
    with pytest.raises(ValidationError, match="polygon_amplitude"):
        OutOfRoundConfig(polygon_amplitude=-1e-5)
    with pytest.raises(ValueError, match="flat_length"):
        geometry(OutOfRoundConfig(flat_depth=1e-4, flat_length=0.05), 0.005)


# --- the 2D backend (rollerrig.rig_model.virtual_rig) ---------------------------------------------------


def _rig2d(wheel: dict | None, roller: dict | None = None, **config: float) -> VirtualRollerRig:
    """A 2D rig of the MDM wheelset and roller, out of round as ``wheel`` / ``roller`` say (None
    for both: round, the rig without the feature)."""
    rig, vehicle = load_rig("rigs/mdm_1to5.toml"), load_vehicle("vehicles/manchester_wagon.toml")
    shapes = None
    if wheel is not None or roller is not None:
        shapes = (
            geometry(
                OutOfRoundConfig(**(wheel or {})), vehicle.wheelset.nominal_wheel_radius / rig.scale.phi_L
            ),
            geometry(OutOfRoundConfig(**(roller or {})), rig.roller.radius),
        )
    return VirtualRollerRig(VirtualRollerRigConfig(**config), vehicle, rig, 1e-3, out_of_round=shapes)


def _history(rig: VirtualRollerRig, n: int, torques: np.ndarray | None = None) -> np.ndarray:
    """``(wheel speed, roller speed, contact force, normal force)`` after each of ``n`` samples."""
    out = np.empty((n, 4))
    for k in range(n):
        motor, roller = (0.0, 0.0) if torques is None else torques[k]
        rig.advance(motor, roller)
        out[k] = rig.wheel_speed, rig.roller_speed, rig.support_force, rig.normal_force
    return out


def test_2d_zero_deviation_is_the_round_rig() -> None:
    """Zero deviations run the vertical wheelset and the normal-force-dependent creep law, which
    must then give the round rig (to rounding: ``K delta_0^1.5`` is ``N_0 / 2`` to the last bits);
    a 20 um polygon changes it (the comparison can fail)."""
    torques = np.random.default_rng(5).uniform(-2.0, 2.0, (1500, 2))
    round_ = _history(_rig2d(None), 1500, torques)
    zero = _history(_rig2d({}, {}), 1500, torques)
    np.testing.assert_allclose(zero, round_, rtol=1e-12, atol=1e-9)
    poly = _history(_rig2d({"polygon_order": 3, "polygon_amplitude": 2e-5}), 1500, torques)
    assert np.max(np.abs(poly[:, 2] - round_[:, 2])) > 0.1


@pytest.mark.parametrize(("rotor", "order"), [("wheel", 3), ("wheel", 5), ("roller", 2)])
def test_2d_polygon_excites_n_times_the_rotor_speed(rotor: str, order: int) -> None:
    """The normal-force spectrum at constant speed peaks at ``n omega / (2 pi)`` [Hz] of the
    polygon's rotor (closed form; wheel speed 150 rad/s, roller ``-150 r/R``)."""
    shape = {"polygon_order": order, "polygon_amplitude": 1e-5}
    rig = _rig2d(shape if rotor == "wheel" else {}, shape if rotor == "roller" else {})
    n = _history(rig, 4096)[1024:, 3]
    freq = np.fft.rfftfreq(n.size, 1e-3)
    spectrum = np.abs(np.fft.rfft((n - n.mean()) * np.hanning(n.size)))
    speed = abs(rig.wheel_speed if rotor == "wheel" else rig.roller_speed)
    expected = order * speed / (2 * math.pi)
    assert abs(freq[np.argmax(spectrum)] - expected) <= freq[1]  # within one bin (0.33 Hz)


def test_2d_static_deviation_is_the_hertz_equilibrium() -> None:
    """At rest a wheel eccentricity ``e`` at the bottom lifts the wheelset on its suspension:
    the settled normal force solves ``2 K (delta_0 + e - z)^1.5 = N_0 + k_p z`` (Hertz closed
    form, solved here by bisection), ``N = N_0 + k_p z``; ``K`` is the Hertz stiffness of the
    contact tables at the rig's curvatures (``rollerrig.rig_model.contact.hertz.hertz_stiffness``)."""
    from scipy.optimize import brentq

    from rollerrig.rig_model.contact.hertz import effective_modulus, hertz_stiffness

    e = 3e-6
    rig = _rig2d({"eccentricity": e, "eccentricity_phase": -0.5 * math.pi}, {}, initial_omega=0.0)
    material = load_rig("rigs/mdm_1to5.toml").material
    k_table = hertz_stiffness(
        0.5 * (1 / rig.wheel_radius + 1 / rig.roller_radius), 0.5 / 0.06,
        effective_modulus(material.youngs_modulus, material.poisson_ratio),
    )  # fmt: skip
    assert rig.hertz_stiffness == pytest.approx(k_table, rel=1e-6)
    n0, k_p, d0 = rig.normal_load, rig.suspension_stiffness, rig.static_approach
    z = brentq(lambda z: 2 * rig.hertz_stiffness * (d0 + e - z) ** 1.5 - n0 - k_p * z, -1e-4, d0 + e)
    settled = _history(rig, 8000)[-1, 3]
    assert settled == pytest.approx(n0 + k_p * z, rel=1e-7)
    assert settled - n0 == pytest.approx(k_p * e, rel=0.05)  # the stiff contact: z ~ e


def _record(overrides: list[str]) -> dict[str, np.ndarray]:
    from rollerrig.scenario import load_scenario
    from rollerrig.simulation import HilSimulation

    base = ["backend=2d", "duration=0.6", "metrics.window=[0.3, 0.6]"]
    sim = HilSimulation(load_scenario("scenario2_imbalance_filter_smoke", [*base, *overrides]))
    record = sim.run(progress=False)
    assert sim.failure is None, sim.failure
    return record


def test_2d_run_with_round_rotors_written_out_is_the_run_without_them() -> None:
    """A scenario that writes out round rotors (orders and phases, no amplitude) runs bit for bit
    as the one without ``[disturbances.out_of_round]``; a polygon changes the record (the
    comparison can fail). (The default against the commit before the feature, once: the whole
    record and the metrics of this 2D run and of the 3D one bit for bit, docs/disturbances.md.)"""
    plain = _record([])
    written = _record(
        ["disturbances.out_of_round.wheelset=[{polygon_order=3, polygon_phase=1.0}, {flat_phase=2.0}]"]
    )
    assert sorted(plain) == sorted(written)
    assert all(plain[k].tobytes() == written[k].tobytes() for k in plain)
    poly = _record(["disturbances.out_of_round.wheelset=[{polygon_order=3, polygon_amplitude=4e-6}, {}]"])
    assert not np.array_equal(poly["torque_estimated_full"], plain["torque_estimated_full"])


@pytest.mark.parametrize(("rotor", "order"), [("wheel", 5), ("roller", 2)])
def test_3d_polygon_excites_n_times_the_rotor_speed(rotor: str, order: int) -> None:
    """The same closed form on the Exudyn rig: the front-left wheel's normal-force spectrum
    peaks at ``n omega / (2 pi)`` of the polygon's rotor (front wheelset or front roller) at
    150 rad/s, within one bin (2 Hz), no torques."""
    import rig_probe

    from rollerrig.rig_model.exudyn_rig.model import RigModel

    cfg = load_rig_model()
    cfg.solver.kind = "explicit"
    cfg.solver.step = 5e-4
    cfg.initial_wheel_speed = 150.0
    polygon = OutOfRoundConfig(polygon_order=order, polygon_amplitude=2e-6)
    field = "wheelset" if rotor == "wheel" else "roller"
    setattr(cfg.disturbances.out_of_round, field, (polygon, OutOfRoundConfig()))
    rows = rig_probe.run(RigModel(cfg), 0.6)
    keep = rows["time"] >= 0.1
    normal = rows["truth.normal_force"][keep, 0]
    speed = np.abs(rows["truth.wheel_speed" if rotor == "wheel" else "truth.roller_speed"][keep, 0]).mean()
    freq = np.fft.rfftfreq(normal.size, 1e-3)
    spectrum = np.abs(np.fft.rfft((normal - normal.mean()) * np.hanning(normal.size)))
    assert abs(freq[np.argmax(spectrum)] - order * speed / (2 * math.pi)) <= freq[1]


def test_a_bump_closes_a_nominal_gap() -> None:
    """The detection's gap bound (``params[8]``, the largest positive ``dr_w + dr_r``): a front
    wheelset about 1 um clear of its rollers (no contact when round) touches them with a 3 um
    eccentricity at its bottom, with the Hertz force of the approach ``e - gap``, scaled from
    the round wheelset lowered into an approach of about 2 um (``N ~ delta^1.5``, the same
    contact shape; the nominal gap and approach measured by the detection)."""
    e = 3e-6
    rows = np.zeros((4, N_GEOMETRY))
    rows[0] = _rotor(eccentricity=e, eccentricity_phase=-0.5 * math.pi)
    rc = _with_rows(rows)
    assert rc.kernel_args[6][8] == e
    rest = (np.zeros((2, 3)), np.zeros((2, 3)), np.zeros(2))
    poses = {}
    for label, target in (("gap", 1e-6), ("approach", -2e-6)):
        front = wheelset_pose(FUSED, 0, 0.0, 0.0, (target, target))
        rear = wheelset_pose(FUSED, 1, 0.0, 0.0, (1e-6, 1e-6))
        assert front is not None and rear is not None
        poses[label] = (np.stack([front[0], rear[0]]), np.stack([front[1], rear[1]]))
    clear = FUSED.evaluate(*poses["gap"], *rest)
    assert np.all(clear.contact_count == 0)
    bumped = rc.evaluate(*poses["gap"], *rest)
    lowered = FUSED.evaluate(*poses["approach"], *rest)
    np.testing.assert_array_equal(lowered.contact_count, [1, 1, 0, 0])
    # the bound holds for every pair: the round rear wheelset's points within it are returned,
    # still clear after the (zero) deviation, so without force
    np.testing.assert_array_equal(bumped.contact_count, [1, 1, 1, 1])
    assert all(c.normal_force == 0.0 for k in (2, 3) for c in bumped.pairs[k].contacts)
    np.testing.assert_array_equal(bumped.wheelset_force[1], 0.0)
    for k, side in ((0, 1), (1, -1)):  # Hertz from the lowered contact: N ~ (e - gap)^1.5
        gap = deepest(FUSED, 0, side, poses["gap"][0][0], poses["gap"][1][0])
        approach = -deepest(FUSED, 0, side, poses["approach"][0][0], poses["approach"][1][0])
        assert 0.0 < gap < e and approach > 0.0
        want = lowered.pairs[k].contacts[0].normal_force * ((e - gap) / approach) ** 1.5
        assert bumped.pairs[k].contacts[0].normal_force == pytest.approx(want, rel=1e-4)
