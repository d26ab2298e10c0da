"""2D HIL loop (paper section 4 set-up): w_init = 150 rad/s, mu = 0.05, the paper's torque ramp.

Checks: the rig wheels track the virtual wheelsets, the anti-skid engages when the demand
exceeds the adhesion limit mu N r, and with a synthetic imbalance the multi-state filter cuts the
torque-estimation error by at least 3. Runs are 3 s (ramp from 0.5 s, adhesion limit ~1 s).
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from hil_blocks.loop import CombinedRig, HilLoop2D, HilLoopConfig
from hil_blocks.virtual_roller_rig import VirtualRollerRig, VirtualRollerRigSet
from rig_model.config import load_rig, load_vehicle

DURATION = 3.0
WINDOW = (2.0, 3.0)  # steady anti-skid cycling
ME = 3e-4  # kg m at the rig scale


@pytest.fixture(scope="module")
def setup():
    return load_vehicle("vehicles/manchester_wagon.toml"), load_rig("rigs/mdm_1to5.toml")


@pytest.fixture(scope="module")
def runs(setup):
    vehicle, rig = setup
    cfgs = {
        "plain": HilLoopConfig(),
        "imbalance_unfiltered": HilLoopConfig(
            imbalance={"mass_eccentricity_scaled": ME}, filter={"enabled": False}
        ),
        "imbalance_filtered": HilLoopConfig(imbalance={"mass_eccentricity_scaled": ME}),
    }
    return {k: HilLoop2D(c, vehicle, rig).run(DURATION) for k, c in cfgs.items()}


def _window(rec):
    t = rec["time"]
    return (t >= WINDOW[0]) & (t < WINDOW[1])


def test_rig_wheels_track_the_virtual_wheelsets(runs) -> None:
    rec = runs["plain"]
    w = _window(rec)
    assert np.abs(rec["speed_error"][w]).max() < 0.05
    assert np.abs(rec["omega_ws"] - rec["omega_hat"]).max() < 0.05  # also through the transients
    # the wheels did accelerate (the train is pulled), so tracking is not trivial
    assert rec["omega_ws"][-1].min() > 150.5


def test_antiskid_engages_when_demand_exceeds_adhesion(runs, setup) -> None:
    vehicle, _ = setup
    rec = runs["plain"]
    r = vehicle.wheelset.nominal_wheel_radius
    mu_s = HilLoopConfig().adhesion.mu_static
    limit = mu_s * rec["axle_load_full"] * r  # mu N r per wheelset [N m]
    demand = rec["torque_demand_full"]
    for i in range(4):
        k = int(np.argmax(rec["sliding"][:, i] > 0))
        assert k > 0, f"wheelset {i + 1}: anti-skid never engaged"
        assert demand[k] > limit[k, i]  # not before the demand passes the adhesion limit
        assert demand[k] < 1.5 * limit[k, i]  # and promptly after
        assert np.all(rec["torque_real_full"][:k, i] == demand[:k])  # untouched before
    w = _window(rec)
    real = rec["torque_real_full"][w]
    assert np.all(real <= demand[w][:, None])
    mean_ratio = real.mean(axis=0) / limit[w].mean(axis=0)
    assert np.all((mean_ratio > 0.6) & (mean_ratio < 1.05)), mean_ratio
    assert demand[w].min() > 3 * real.mean()  # the demand keeps rising, the torque is held


def test_no_antiskid_action_with_high_adhesion(setup) -> None:
    vehicle, rig = setup
    cfg = HilLoopConfig(adhesion={"mu_static": 0.3, "mu_dynamic": 0.25})
    rec = HilLoop2D(cfg, vehicle, rig).run(2.0)
    assert rec["sliding"].max() == 0
    assert np.array_equal(rec["torque_real_full"], np.repeat(rec["torque_demand_full"][:, None], 4, 1))
    assert np.abs(rec["speed_error"]).max() < 0.05


def test_multistate_filter_cuts_imbalance_error(runs, setup) -> None:
    vehicle, rig = setup
    errs = {}
    for key in ("imbalance_unfiltered", "imbalance_filtered"):
        rec = runs[key]
        w = _window(rec)
        real = rec["torque_real_full"][w]
        errs[key, "estimated"] = np.sqrt(np.mean((rec["torque_estimated_full"][w] - real) ** 2, 0))
        errs[key, "filtered"] = np.sqrt(np.mean((rec["torque_filtered_full"][w] - real) ** 2, 0))
        # the synthetic disturbance has the hand-computed amplitude phi_T m e r_s w^2
        w_hat = rec["omega_hat"][w]
        amp = rig.scaling.torque * ME * vehicle.wheelset.nominal_wheel_radius / 5 * w_hat**2
        assert np.abs(rec["imbalance_torque_full"][w]).max() == pytest.approx(amp.max(), rel=0.01)
    unfiltered = errs["imbalance_unfiltered", "filtered"]  # filter off: C_hat = C~
    assert np.allclose(unfiltered, errs["imbalance_unfiltered", "estimated"])
    assert np.all(unfiltered > 1000.0)  # about amp / sqrt(2)
    filtered = errs["imbalance_filtered", "filtered"]
    assert np.all(filtered * 3 <= unfiltered)
    assert np.all(filtered * 3 <= errs["imbalance_filtered", "estimated"])
    assert np.abs(runs["imbalance_filtered"]["speed_error"][_window(runs["imbalance_filtered"])]).max() < 0.05
    assert math.isfinite(float(filtered.max()))


class _SpyRig(VirtualRollerRigSet):
    def __init__(self, rigs):
        super().__init__(rigs)
        self.calls: list[str] = []

    def apply(self, roller, motor):
        self.calls.append("apply")
        super().apply(roller, motor)

    def advance(self, dt):
        self.calls.append("advance")
        super().advance(dt)

    def measurements(self):
        self.calls.append("measurements")
        return super().measurements()


def test_rig_is_pluggable_and_tick_does_not_advance(setup) -> None:
    vehicle, rig = setup
    cfg = HilLoopConfig(torque_demand={"delay": 0.0, "slope": 20000.0})

    def rigs(n):
        return [VirtualRollerRig(cfg.virtual_rig, vehicle, rig, cfg.dt) for _ in range(n)]

    spy = _SpyRig(rigs(4))
    loop = HilLoop2D(cfg, vehicle, rig, rig=spy)
    spy.calls.clear()  # the constructor checks the number of measured wheelsets
    loop.tick(0.0)
    assert spy.calls == ["measurements", "apply"]
    combined = CombinedRig([VirtualRollerRigSet(rigs(2)), VirtualRollerRigSet(rigs(2))], [2, 2])
    ref = HilLoop2D(cfg, vehicle, rig).run(0.3)
    rec = HilLoop2D(cfg, vehicle, rig, rig=combined).run(0.3)
    for name, values in ref.items():
        assert np.array_equal(values, rec[name]), name
    assert ref["sliding"].max() == 1  # the run exercised the anti-skid path too
    # recording continues across run() calls (tick-driven use, e.g. from an Exudyn hook)
    loop = HilLoop2D(cfg, vehicle, rig)
    first = loop.run(0.15)
    both = loop.run(0.15, t0=0.15)
    assert len(first["time"]) == 150 and len(both["time"]) == 300
    assert np.array_equal(both["omega_hat"], ref["omega_hat"])
    with pytest.raises(ValueError, match="4 wheelsets"):
        HilLoop2D(cfg, vehicle, rig, rig=VirtualRollerRigSet(rigs(2)))
