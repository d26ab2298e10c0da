"""Exudyn rig model: free rolling and the lateral offset Gy(t0) (paper 3.1.3, scenario 1)."""

from __future__ import annotations

import math

import numpy as np
import pytest
import rig_probe

from rollerrig.rig_model.config import load_rig_model
from rollerrig.rig_model.contact import PAIRS
from rollerrig.rig_model.exudyn_rig.equilibrium import offset_pose, wheelset_contact
from rollerrig.rig_model.exudyn_rig.model import RigModel


def test_free_rolling_keeps_speeds_and_stays_centred() -> None:
    """150 rad/s, no torques, no disturbances, 1 s simulated (RK44 at 1 ms: the centred case
    excites none of the contact modes that need 0.5 ms, see test_lateral_offset_decays)."""
    cfg = load_rig_model()
    cfg.solver.kind = "explicit"
    cfg.solver.step = 1e-3
    model = RigModel(cfg)
    rows = rig_probe.run(model, 1.0, period=5e-3)
    assert rows["time"][-1] == pytest.approx(1.0)
    w_w, w_r = rows["truth.wheel_speed"], rows["truth.roller_speed"]
    assert np.abs(w_w - 150.0).max() < 0.1
    assert np.abs(w_r - model.equilibrium.roller_speed).max() < 0.1
    # what the HIL reads as w_hat = -kappa w_rm = 150 rad/s (kappa = R_c / r_c, the rig's radius ratio)
    np.testing.assert_allclose(
        -model.equilibrium.roller_speed * model.equilibrium.radius_ratio, 150.0, rtol=1e-12
    )
    assert np.abs(rows["truth.lateral_displacement"]).max() < 1e-6
    assert np.all(rows["truth.contact_count"] >= 1)  # no wheel lifts


@pytest.fixture(scope="module")
def hunting_run() -> tuple[RigModel, dict[str, np.ndarray]]:
    """Gy(t0) = 0.6 mm (scaled) at 150 rad/s, free rolling, RK44 at 0.5 ms, 0.8 s simulated."""
    cfg = load_rig_model()
    cfg.solver.kind = "explicit"
    cfg.solver.step = 5e-4
    cfg.disturbances.bogie_offset_y = 6e-4
    model = RigModel(cfg)
    return model, rig_probe.run(model, 0.8)


def test_lateral_offset_decays_at_150_rad_s(hunting_run: tuple[RigModel, dict[str, np.ndarray]]) -> None:
    """Gy(t0) = 0.6 mm (scaled) at 150 rad/s: the wheelsets hunt at a few Hz and the motion
    decays (measured: first peak ~0.66 mm, ~0.37 mm after 0.26 s at RK44 0.5 ms, the same at
    0.1 ms; at 1 ms the contact modes are not resolved and the run diverges)."""
    _, rows = hunting_run
    t, gy = rows["time"], rows["truth.lateral_displacement"]
    assert gy[0] == pytest.approx([6e-4, 6e-4], abs=1e-12)
    # the static wheel approach is ~2 um: a wheel may unload for an instant while the contact
    # jumps between tread points (seen once, 0.5 um gap, at t = 55 ms), but it keeps rolling
    lifted = np.any(rows["truth.contact_count"] == 0, axis=1)
    assert np.count_nonzero(lifted) <= 0.02 * len(t)
    early = np.abs(gy[t < 0.15]).max(axis=0)
    late = np.abs(gy[(t > 0.2) & (t < 0.3)]).max(axis=0)
    print(f"Gy peak [mm] t<0.15 s: {early * 1e3}, 0.2 s<t<0.3 s: {late * 1e3}")
    assert np.all(late < 0.8 * early)
    # it oscillates (hunting), rather than creeping back monotonically
    crossings = np.count_nonzero(np.diff(np.sign(gy[:, 0])) != 0)
    assert crossings >= 2


def kinematic_hunting_frequency(model: RigModel, wheel_speed: float, shift: float) -> float:
    """Kinematic (Klingel) hunting frequency [Hz] of a wheelset on two rollers, from the rig's
    contact geometry alone (no multibody run).

    Derivation (pure rolling, no inertia, no suspension). A wheelset on a track: lateral
    ``y' = V psi`` and, from the rolling-radius difference, yaw ``psi' = -V lambda y / (r0 b0)``,
    so ``y'' = -(V^2 lambda / (r0 b0)) y``: Klingel's wavelength ``L = 2 pi sqrt(r0 b0 / lambda)``,
    ``f = V / L`` (Klingel 1883; e.g. Wickens, Fundamentals of Rail Vehicle Dynamics, 2003,
    sec. 2.2). On rollers the running surface has a radius too: the no-slip condition at the
    left/right contact is ``Omega r_j + psi' b0 = w_r R_j`` (wheel rolling radius ``r_j``, roller
    radius at the contact ``R_j``, both rollers of an axle at one speed ``w_r = Omega r0 / R0``),
    so the yaw equation becomes ``psi' = -(V / b0) Lambda y`` with

        Lambda = d/dy [ (r_L - r_R) / (2 r0) - (R_L - R_R) / (2 R0) ].

    The lateral creepage of the yawed wheel on the roller is still ``y'/V - psi`` (the roller
    surface moves along x only), so ``f = V / (2 pi) sqrt(Lambda / b0)``. The contact angle is
    common to wheel and roller, and the contact moves across both profiles: when it moves by as
    much on the roller as on the wheel, ``R_L - R_R = -(r_L - r_R)`` and ``Lambda = (lambda /
    r0) (1 + r0 / R0)``, the roller-rig correction of the kinematic frequency ``f = V / (2 pi)
    sqrt(lambda (1 + r0 / R0) / (r0 b0))`` (Jaschinski, Chollet, Iwnicki, Wickens, von Wuerzen,
    The application of roller rigs to railway vehicle dynamics, Vehicle System Dynamics 31,
    1999; the derivation above is ours, that paper was not re-read for it). Here ``r_j``,
    ``R_j`` are measured: the front wheelset's contacts by
    :func:`rollerrig.rig_model.exudyn_rig.equilibrium.wheelset_contact` (contact detection of the
    profiles) at lateral shifts ``+-shift`` in the loaded static pose of
    :func:`~rollerrig.rig_model.exudyn_rig.equilibrium.offset_pose`; ``b0`` is the half lateral distance
    of the centred contacts, ``V = Omega r0``.
    """
    params, contact, eq = model.parameters, model.contact, model.equilibrium
    load = eq.wheelset_load[0]
    roller_speed = eq.roller_speed[0]
    axis_z = params.roller_axes[0][2]

    def radii(y: float) -> dict[int, tuple[float, float, float]]:
        """side -> (wheel rolling radius, roller radius, contact y) at lateral shift y."""
        if y == 0.0:
            approach, roll = eq.approach[0], 0.0
        else:
            approach, roll = offset_pose(contact, params, wheel_speed, 0, load, roller_speed, 0.0, y)
        res = wheelset_contact(contact, params, wheel_speed, 0, approach, roller_speed, y, roll)
        out = {}
        for k, (ws, side) in enumerate(PAIRS):
            if ws == 0:
                (c,) = res.pairs[k].contacts
                out[side] = (params.wheel_radius - approach - axis_z - c.point[2], c.point[2], c.point[1])
        return out

    centre, plus, minus = radii(0.0), radii(shift), radii(-shift)
    r0, big_r0 = centre[1][0], centre[1][1]
    b0 = params.band_half_spacing - centre[1][2]  # left contact at band centre + its y (roller band frame)

    def mismatch(rad: dict[int, tuple[float, float, float]]) -> float:
        return (rad[1][0] - rad[-1][0]) / (2.0 * r0) - (rad[1][1] - rad[-1][1]) / (2.0 * big_r0)

    big_lambda = (mismatch(plus) - mismatch(minus)) / (2.0 * shift)
    speed = wheel_speed * r0
    return speed / (2.0 * math.pi) * math.sqrt(big_lambda / b0)


def test_hunting_frequency_is_the_kinematic_one_on_rollers(
    hunting_run: tuple[RigModel, dict[str, np.ndarray]],
) -> None:
    """The front wheelset's lateral motion Gy after the first 0.38 s (amplitude below 0.2 mm,
    where the measured rolling-radius difference is linear in y: Lambda at 50 um and 200 um
    shift agree within 3 %) oscillates at the kinematic frequency of a wheelset on rollers
    (:func:`kinematic_hunting_frequency`: 4.73 Hz here; measured in the run 4.92 Hz from its
    zero crossings: 4.898 Hz against 4.645 Hz, 5.4 % above). Window: 0 to 10 % above the
    kinematic value. The kinematic formula is the limit of rigid creep and no suspension: the
    primary suspension's lateral and yaw stiffness add to the creep forces' restoring terms and
    raise a suspended wheelset's frequency above it (the sign of the window); 10 % bounds that
    shift for this rig without a dynamic reference of its own (none is built here). Without the
    roller correction (the wheel term of Lambda alone: the track formula) the reference is
    3.28 Hz and the run 49 % above it; with a 10 % lower conicity the run is 11 % above: the
    test fails on both (tried once each). The decay has no kinematic closed form
    (the kinematic oscillation is neutrally stable); it is checked above as a decrease."""
    model, rows = hunting_run
    t, gy = rows["time"], rows["truth.lateral_displacement"][:, 0]
    wheel_speed = float(np.mean(rows["truth.wheel_speed"][t > 0.38, 0]))
    window = t > 0.38
    assert np.abs(gy[window]).max() < 0.2e-3  # inside the linear range of the contact geometry
    f_small = kinematic_hunting_frequency(model, wheel_speed, 5e-5)
    f_kin = kinematic_hunting_frequency(model, wheel_speed, 2e-4)
    assert f_small == pytest.approx(f_kin, rel=0.015)  # f ~ sqrt(Lambda): Lambda within 3 %
    tw, g = t[window], gy[window]
    k = np.nonzero(np.diff(np.sign(g)) != 0)[0]
    crossings = tw[k] - g[k] * (tw[k + 1] - tw[k]) / (g[k + 1] - g[k])
    assert len(crossings) >= 3
    f_run = 0.5 / float(np.mean(np.diff(crossings)))
    print(f"hunting frequency: run {f_run:.3f} Hz, kinematic on rollers {f_kin:.3f} Hz")
    assert 1.0 <= f_run / f_kin <= 1.10
