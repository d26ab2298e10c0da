"""Exudyn rig model: static equilibrium, state handling, traction, bad input (paper 3.1.1).

Runs use RK44 at 0.5 ms unless a test says otherwise (the fixed step that resolves the wheelset's
contact modes, see rollerrig.rig_model.exudyn_rig.model); simulated times are short to keep the file fast.
"""

from __future__ import annotations

import exudyn as exu
import numpy as np
import pytest
import rig_probe

from rollerrig.rig_model.config import ImbalanceConfig, UncertaintyConfig, load_rig_model
from rollerrig.rig_model.exudyn_rig.builder import bump_stop_force
from rollerrig.rig_model.exudyn_rig.disturbances import (
    ParameterFactors,
    RollerImbalance,
    wheelset_imbalance_inertia,
)
from rollerrig.rig_model.exudyn_rig.kinematics import rotation_matrix
from rollerrig.rig_model.exudyn_rig.model import RigModel, RigSimulationError


def _config(kind: str = "explicit", step: float = 5e-4, **disturbances):
    cfg = load_rig_model()
    cfg.solver.kind = kind
    cfg.solver.step = step
    for key, value in disturbances.items():
        setattr(cfg.disturbances, key, value)
    return cfg


def _vertical_load_from_config(cfg) -> float:
    """Weight + offset of half carbody, bogie and two wheelsets [N], from the config alone."""
    veh, phi = cfg.vehicle, cfg.rig.scale.phi_L
    mass_full = 0.5 * veh.carbody.mass + veh.bogie.mass + 2 * veh.wheelset.mass
    offset = cfg.model.weight_offset_factor
    factor = 1.0 / phi if offset is None else 1.0 + offset  # (1 + f), default f = 1/phi - 1
    return mass_full / phi**3 * cfg.model.gravity * factor


@pytest.fixture(scope="module")
def settled() -> tuple[RigModel, dict[str, np.ndarray]]:
    model = RigModel(_config())
    rows = rig_probe.run(model, 0.05)
    return model, rows


def test_static_equilibrium_contact_load_equals_weight_plus_offset(settled) -> None:
    settled, rows = settled
    expected = _vertical_load_from_config(settled.config)
    initial = rows["truth.contact_force"][0][:, 2]
    for fz in (initial, settled.truth().contact_force[:, 2]):
        assert fz.sum() == pytest.approx(expected, rel=5e-3)
        # left = right (pairs: front-left, front-right, rear-left, rear-right)
        assert fz[0] == pytest.approx(fz[1], rel=5e-3)
        assert fz[2] == pytest.approx(fz[3], rel=5e-3)
    normal = settled.truth().normal_force
    assert normal.sum() == pytest.approx(expected, rel=5e-3)
    assert normal[0] == pytest.approx(normal[1], rel=5e-3)


def test_static_equilibrium_has_no_drop_transient(settled) -> None:
    """Positions after 50 ms equal the initial ones (no sag left to settle)."""
    settled, _ = settled
    poses = settled.body_poses()
    for name, position in settled.equilibrium.positions.items():
        np.testing.assert_allclose(poses[name][0], position, atol=2e-7, err_msg=name)


def test_state_unpacking_matches_exudyn_node_outputs() -> None:
    """The compiled evaluation reads position, rotation and angular velocity from the raw
    LG-node coordinates; they must equal Exudyn's own node outputs (with yaw and roll present)."""
    model = RigModel(_config(bogie_offset_y=6e-4))
    model.advance(0.01)
    position, rotation, velocity, omega = model.wheelset_kinematics()
    mbs = model.mbs
    for i, name in enumerate(("wheelset_front", "wheelset_rear")):
        node = model.system.node_index[name]
        rot = np.asarray(mbs.GetNodeOutput(node, exu.OutputVariableType.RotationMatrix)).reshape(3, 3)
        np.testing.assert_allclose(rotation[i], rot, atol=1e-12)
        q = mbs.systemData.GetODE2Coordinates()
        k = mbs.GetNodeODE2Index(node)
        np.testing.assert_allclose(rotation_matrix(q[k + 3 : k + 6]), rot, atol=1e-12)
        w = mbs.GetNodeOutput(node, exu.OutputVariableType.AngularVelocity)
        np.testing.assert_allclose(omega[i], w, atol=1e-9)
        np.testing.assert_allclose(
            position[i], mbs.GetNodeOutput(node, exu.OutputVariableType.Position), atol=1e-15
        )
        np.testing.assert_allclose(
            velocity[i], mbs.GetNodeOutput(node, exu.OutputVariableType.Velocity), atol=1e-12
        )
    assert abs(model.truth().yaw).max() > 1e-5  # the check above saw a yawed wheelset


class CheckedLoads(RigModel):
    """A RigModel whose seven Exudyn load functions, or its one force object, compare at every
    call what they return with a fresh evaluation (by ``reference``) of the configuration Exudyn
    evaluates them in; the object's generalized forces from the loads by numpy (the body-frame
    torque ``A^T tau`` of a rotation-vector node)."""

    NAMES = ("force0", "force1", "torque0", "torque1", "bogie", "roller0", "roller1")

    def __init__(self, config, reference: RigModel) -> None:
        self.reference, self.checked = reference, []
        super().__init__(config)

    def load_functions(self):
        f = super().load_functions()
        functions = (*f.wheelset_force, *f.wheelset_torque, f.bogie_torque, *f.roller_load)
        wrapped = [self._checked(name, fn) for name, fn in zip(self.NAMES, functions, strict=True)]
        return type(f)(
            (wrapped[0], wrapped[1]), (wrapped[2], wrapped[3]), wrapped[4], (wrapped[5], wrapped[6])
        )

    def force_function(self):
        fn = super().force_function()
        if fn is None:
            return None

        def force(mbs, t, item, q, q_t):
            value = np.array(fn(mbs, t, item, q, q_t))
            q_all, v_all = self._current()
            nodes = [*self.system.wheelset_ode2, self.system.bogie_ode2]
            own = np.concatenate([q_all[k : k + 6] for k in nodes] + [q_all[self.system.roller_ode2]])
            np.testing.assert_array_equal(q, own)  # the object sits on the wheelsets, bogie, rollers
            self.reference._evaluate(q_all, v_all)
            loads, expected = self.reference._loads, np.zeros(20)
            for i, k in enumerate(nodes):
                rotation = rotation_matrix(q_all[k + 3 : k + 6])
                if i < 2:
                    expected[6 * i : 6 * i + 3] = loads[6 * i : 6 * i + 3]
                torque = loads[6 * i + 3 : 6 * i + 6] if i < 2 else loads[12:15]
                expected[6 * i + 3 : 6 * i + 6] = rotation.T @ torque
            expected[18:20] = loads[15:17]
            np.testing.assert_allclose(value, expected, rtol=1e-12, atol=1e-12)
            self.checked.append("object")
            return value

        return force

    def _checked(self, name: str, fn):
        slices = {
            "force0": slice(0, 3), "torque0": slice(3, 6), "force1": slice(6, 9), "torque1": slice(9, 12),
            "bogie": slice(12, 15), "roller0": 15, "roller1": 16,
        }  # fmt: skip

        def load(mbs, t, lv):
            value = fn(mbs, t, lv)
            self.reference._evaluate(*self._current())
            expected = self.reference._loads[slices[name]]
            np.testing.assert_allclose(value, expected, rtol=1e-12, atol=1e-12, err_msg=name)
            self.checked.append(name)
            return value

        return load


@pytest.mark.parametrize(
    ("kind", "step", "rig_loads"),
    [("explicit", 5e-4, "object"), ("explicit", 5e-4, "callbacks"), ("implicit", 2e-4, "object"),
     ("variable", 1e-3, "object")],
)  # fmt: skip
def test_every_load_is_that_of_its_own_state(kind: str, step: float, rig_loads: str) -> None:
    """One computation per solver evaluation serves all seven loads or the one force object (and
    RK44's first stage reuses the tick's evaluation): each equals a fresh evaluation of the
    configuration Exudyn evaluates it in, for every solver, through a hunting start with
    traction. The implicit solver takes the seven loads whatever ``solver.rig_loads`` says."""
    configs = [_config(kind=kind, step=step, bogie_offset_y=6e-4) for _ in range(2)]
    for cfg in configs:
        cfg.solver.rig_loads = rig_loads
        cfg.solver.springs = "connectors"  # the object's springs: tests/test_springs.py
    reference = RigModel(configs[0])
    model = CheckedLoads(configs[1], reference)
    model.apply([0.3, -0.2], [1.0, 1.0])
    reference.apply([0.3, -0.2], [1.0, 1.0])
    model.advance(0.01, lambda t, model=model: model.measure())
    assert model._failure is None, (kind, model._failure)
    if kind != "implicit" and rig_loads == "object":
        assert len(model.checked) >= 20 and set(model.checked) == {"object"}
    else:
        assert len(model.checked) >= 7 * 20, (kind, len(model.checked))
        assert set(model.checked) == set(CheckedLoads.NAMES)


def test_traction_torque_accelerates_wheels_and_rollers_by_total_inertia() -> None:
    """Motor torque C on each wheelset, rollers free. Per wheelset the angular momentum of wheel
    and roller referred to the wheel obeys J_w dw_w/dt - J_r (r/R) dw_r/dt = C exactly; wheel
    and roller (-w_r R/r) each gain C t / J_total, J_total = J_w + J_r (r/R)^2, up to the slip,
    which oscillates with the ~4 Hz fore-aft mode of the bogie (excited by the torque step)."""
    torque = 1.0  # N m scaled (limit 6.4 N m)
    model = RigModel(_config())
    model.apply([0.0, 0.0], [torque, torque])
    rows = rig_probe.run(model, 0.3)
    cfg = model.config
    j_w = cfg.vehicle.wheelset.Iyy / cfg.rig.scale.phi_L**5
    j_r = cfg.rig.roller.spin_inertia
    ratio = -model.equilibrium.roller_speed / cfg.initial_wheel_speed  # r/R at the contacts
    t = rows["time"]
    w_w, w_r = rows["truth.wheel_speed"], rows["truth.roller_speed"]
    for i in range(2):
        j_total = j_w + j_r * ratio[i] ** 2
        gain_wheel = w_w[:, i] - w_w[0, i]
        gain_roller = -(w_r[:, i] - w_r[0, i]) / ratio[i]
        momentum = j_w * gain_wheel + j_r * ratio[i] ** 2 * gain_roller
        assert momentum[-1] == pytest.approx(torque * t[-1], rel=1e-2)
        assert gain_wheel[-1] == pytest.approx(torque * t[-1] / j_total, rel=2e-2)
        assert gain_roller[-1] == pytest.approx(torque * t[-1] / j_total, rel=2e-2)
        late = t > 0.02
        slope = np.polyfit(t[late], 0.5 * (gain_wheel + gain_roller)[late], 1)[0]
        assert slope == pytest.approx(torque / j_total, rel=2e-2)
    # T_mis > 0 in traction
    assert np.all(np.array(model.measure().support_force) > 0.0)


def test_unstable_step_stops_with_clear_error_and_keeps_data() -> None:
    model = RigModel(_config(step=5e-3, bogie_offset_y=6e-4))
    with pytest.raises(RigSimulationError, match=r"stopped at t = .*(diverg|exceeds|not finite)"):
        rig_probe.run(model, 0.5)
    assert 0.0 < model.time < 0.5 and len(rig_probe.run.last["time"]) >= 2  # the state so far kept


def test_newton_failure_stops_with_clear_error() -> None:
    cfg = _config(kind="implicit", step=1e-3)
    cfg.solver.adaptive_step = False
    model = RigModel(cfg)
    model.apply([0.0, 0.0], [1.0, 1.0])
    with pytest.raises(RigSimulationError, match=r"stopped at t = .*solver failed"):
        model.advance(0.05)
    with pytest.raises(RigSimulationError):  # a failed model stays failed
        model.advance(0.1)


def test_wheelset_imbalance_inertia_is_point_mass_closed_form() -> None:
    """COM and products of inertia of two eccentric masses (first order in e)."""
    imb = ImbalanceConfig(unbalance_left=2e-4, phase_left=0.3, unbalance_right=1e-4, phase_right=2.0)
    mass, s = 14.5, 0.15
    com, tensor = wheelset_imbalance_inertia(mass, np.array([0.3, 0.03, 0.3]), imb, s)
    points = [(2e-4, 0.3, s), (1e-4, 2.0, -s)]  # (m e, phase, y)
    ux = sum(u * np.cos(p) for u, p, _ in points)
    uz = sum(u * np.sin(p) for u, p, _ in points)
    np.testing.assert_allclose(com, [ux / mass, 0.0, uz / mass], rtol=1e-12)
    assert tensor[0, 1] == pytest.approx(-sum(u * np.cos(p) * y for u, p, y in points))
    assert tensor[1, 2] == pytest.approx(-sum(u * np.sin(p) * y for u, p, y in points))
    np.testing.assert_allclose(np.diag(tensor), [0.3, 0.03, 0.3])


def test_roller_imbalance_force_is_centripetal() -> None:
    imb = RollerImbalance.from_config(ImbalanceConfig(unbalance_left=3e-4, phase_left=0.5), 0.15)
    theta, omega = 1.1, -150.0
    f = imb.inertial_force(theta, omega, 0.0)
    # eccentric mass at angle phase - theta in the x-z plane (rotation about +y by theta)
    direction = np.array([np.cos(0.5 - theta), 0.0, np.sin(0.5 - theta)])
    np.testing.assert_allclose(f, -3e-4 * omega**2 * direction, rtol=1e-12)
    assert imb.gravity_torque(theta, 9.81) == pytest.approx(3e-4 * 9.81 * direction[0])


def test_parameter_uncertainty_is_seeded_and_scaled() -> None:
    cfg = UncertaintyConfig(seed=7, mass_std=0.05, stiffness_std=0.1)
    bodies, elements = (
        ["half_carbody", "bogie"],
        ["primary_front_left", "primary_front_right", "secondary_left"],
    )
    a = ParameterFactors.draw(cfg, bodies, elements)
    b = ParameterFactors.draw(cfg, bodies, elements)
    assert a == b
    assert a.damping == {name: {"x": 1.0, "y": 1.0, "z": 1.0} for name in elements}
    assert all(0.85 <= v <= 1.15 for v in a.mass.values())
    assert a.inertia == a.mass  # one draw per body: its mass and inertias alike
    assert all(len(set(f.values())) == 1 for f in a.stiffness.values())  # every direction alike
    assert len({f["x"] for f in a.stiffness.values()}) == 3


def test_uncertain_masses_keep_the_static_equilibrium() -> None:
    """Seeded mass/stiffness perturbations: the contact carries the perturbed weights."""
    cfg = _config()
    cfg.disturbances.uncertainty = UncertaintyConfig(seed=3, mass_std=0.05, stiffness_std=0.05)
    model = RigModel(cfg)
    nominal = _vertical_load_from_config(cfg)
    # recomputed from the config masses and the documented draw (rollerrig.rig_model.exudyn_rig.disturbances:
    # factors 1 + std clip(n, -3, 3), n from default_rng(seed), bodies first, in BODY order),
    # not from the model's own loads
    n = np.clip(np.random.default_rng(3).standard_normal(4), -3.0, 3.0)
    factor = 1.0 + 0.05 * n  # half carbody, bogie, wheelset front, wheelset rear
    veh = cfg.vehicle
    masses_full = np.array([0.5 * veh.carbody.mass, veh.bogie.mass, veh.wheelset.mass, veh.wheelset.mass])
    perturbed = nominal * float(masses_full @ factor) / float(masses_full.sum())
    assert abs(perturbed / nominal - 1.0) > 1e-3  # the masses did change
    fz = model.truth().contact_force[:, 2]
    assert fz.sum() == pytest.approx(perturbed, rel=1e-6)
    # split as the geometry says: the half carbody sits on the bogie centre, which lies midway
    # between the axles, so each wheelset carries half of their weight plus its own
    per_mass = masses_full * factor
    shares = 0.5 * (per_mass[0] + per_mass[1]) + per_mass[2:]
    pairs = np.array([fz[0] + fz[1], fz[2] + fz[3]])  # front, rear wheelset
    np.testing.assert_allclose(pairs, perturbed * shares / per_mass.sum(), rtol=1e-3)
    model.advance(0.02)
    assert model.truth().contact_force[:, 2].sum() == pytest.approx(perturbed, rel=5e-3)


def test_advance_hook_runs_once_per_step_at_state_time_and_drives_torques() -> None:
    model = RigModel(_config())
    times = []

    def hook(t: float) -> None:
        times.append(t)
        model.apply([-0.5, 0.0], [0.0, 0.0])  # accelerates the front roller (w < 0)

    w0 = model.measure().roller_speed
    model.advance(0.01, hook)
    np.testing.assert_allclose(times, 5e-4 * np.arange(0, 20), atol=1e-12)
    assert model.time == pytest.approx(0.01)
    w1 = model.measure().roller_speed
    assert w1[0] < w0[0] - 1e-3  # front roller sped up (more negative)
    assert abs(w1[1] - w0[1]) < abs(w1[0] - w0[0])


def test_stop_ends_an_advance_after_the_step_in_progress_and_it_can_go_on() -> None:
    model, uninterrupted = RigModel(_config()), RigModel(_config())

    def hook(t: float) -> None:
        if t >= 0.004:
            model.stop()

    model.advance(0.01, hook)
    assert model.time == pytest.approx(0.004 + 5e-4)  # the step whose hook asked to stop is done
    model.advance(0.01)
    uninterrupted.advance(0.01)
    assert model.measure() == uninterrupted.measure()


def test_measurement_noise_has_the_configured_rms() -> None:
    """One noise sample per sample time (the HIL tick): 4000 samples over 2 s of rolling."""
    cfg = _config()
    cfg.disturbances.noise.enabled = True
    model = RigModel(cfg, sample_time=5e-4)
    rows = rig_probe.run(model, 2.0, period=5e-4)
    speed, force = rows["measured.roller_speed"], rows["measured.support_force"]
    clean_speed, clean_force = rows["truth.roller_speed"], rows["truth.support_force"][:, :, 0]
    assert len(speed) >= 4000
    np.testing.assert_allclose((speed - clean_speed).mean(axis=0), 0.0, atol=5e-4)
    np.testing.assert_allclose((speed - clean_speed).std(axis=0), cfg.disturbances.noise.w_rm_rms, rtol=0.2)
    np.testing.assert_allclose((force - clean_force).std(axis=0), cfg.disturbances.noise.t_mis_rms, rtol=0.2)
    noise = force - clean_force
    assert abs(np.corrcoef(noise[:, 0], noise[:, 1])[0, 1]) < 0.2  # independent rollers


def test_bump_stop_follows_the_vehicle_table_and_builds() -> None:
    cfg = _config()
    cfg.model.nonlinear_suspension = True
    stops = cfg.vehicle.bump_stops
    phi = cfg.rig.scale.phi_L
    gap, force = np.array(stops.displacement) / phi, np.array(stops.force) / phi**4
    # at a table point, between two points (linear), mirrored, inside the clearance
    assert bump_stop_force(gap[4], gap, force) == pytest.approx(force[4])
    mid = 0.5 * (gap[5] + gap[6])
    assert bump_stop_force(-mid, gap, force) == pytest.approx(-0.5 * (force[5] + force[6]))
    assert bump_stop_force(0.5 * gap[1], gap, force) == 0.0
    model = RigModel(cfg)
    model.advance(0.005)
    bump_stop = model.mbs.GetObjectNumber("bump_stop")
    out = model.mbs.GetObjectOutput(bump_stop, exu.OutputVariableType.Force)
    np.testing.assert_allclose(out, 0.0, atol=1e-12)  # centred: inside the clearance
