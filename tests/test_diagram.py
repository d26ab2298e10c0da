"""The HIL diagram (hil_blocks/diagram.py) on 2D virtual rigs (paper section 4 set-up):
w_init = 150 rad/s, mu = 0.05, the paper's torque ramp.

Checks: the rig wheels track the virtual wheelsets, the anti-skid engages when the demand
exceeds the adhesion limit mu N r, and with the 2D rig's stand-in imbalance the multi-state
filter cuts the torque-estimation error by at least 3; a tick reads the rig once and drives it
once, never advances it. Runs are 3 s (ramp from 0.5 s, adhesion limit ~1 s).
"""

from __future__ import annotations

import math
import re

import numpy as np
import pytest

from rollerrig.hil_blocks.block import require_positive
from rollerrig.hil_blocks.diagram import PER_WHEELSET, ROW_LENGTH, TRAIN, HilConfig, HilDiagram
from rollerrig.rig_model.base.rig import load_rig
from rollerrig.rig_model.base.vehicle import load_vehicle
from rollerrig.rig_model.virtual_rig import VirtualRigSet, VirtualRollerRigConfig
from rollerrig.scenario import load_scenario
from rollerrig.simulation import HilSimulation

DURATION = 3.0
WINDOW = (2.0, 3.0)  # steady anti-skid cycling
ME = 3e-4  # kg m at the rig scale: the front wheelsets' unbalance, its 2D stand-in amplitude
IMBALANCE = f"disturbances.wheelset_imbalance=[{{unbalance_left = {ME}}}, {{unbalance_left = {ME}}}]"


@pytest.fixture(scope="module")
def setup():
    return load_vehicle("vehicles/manchester_wagon.toml"), load_rig("rigs/mdm_1to5.toml")


def run_2d(duration: float, *overrides: str) -> dict[str, np.ndarray]:
    """The paper's set-up (Scenario 1 file without its offset) on four 2D rigs."""
    base = [
        "backend=2d",
        f"duration={duration}",
        "metrics.window=[0.0, 1.0]",
        "disturbances.bogie_offset_y=0.0",
    ]
    sim = HilSimulation(load_scenario("scenario1_hunting", [*base, *overrides]))
    sim.advance(duration)
    return sim.record()


@pytest.fixture(scope="module")
def runs():
    return {
        "plain": run_2d(DURATION),
        "imbalance_unfiltered": run_2d(DURATION, IMBALANCE, "hil.filter.enabled=false"),
        "imbalance_filtered": run_2d(DURATION, IMBALANCE, "hil.filter.enabled=true"),
    }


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
    mu_s = HilConfig().adhesion.mu_static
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
    assert demand[w].min() > 3 * real.mean()  # the demand keeps rising, the torque is held
    # what the virtual wheel transmits while the anti-skid cycles: its angular momentum balance
    # over the window against the creep curve typed in (independent of rollerrig.hil_blocks.adhesion)
    mean_torque, adhesion, momentum, bound = _momentum_balance(rec, vehicle, w)
    np.testing.assert_array_less(np.abs(mean_torque - adhesion - momentum), bound)
    # the curve's peak mu_s N r bounds the adhesion torque: the held torque stays at or under it
    np.testing.assert_array_less(mean_torque - momentum, limit[w].mean(axis=0))
    # design requirement of the anti-skid (not physics): it holds at least 60 % of the limit
    # (measured 0.79-0.81 on the four wheelsets)
    assert np.all(real.mean(axis=0) > 0.6 * limit[w].mean(axis=0))


#: The creep curve of the virtual wheel (rollerrig.hil_blocks.adhesion defaults, typed in from its docstring)
MU_STATIC, MU_DYNAMIC, DELTA_PEAK, DELTA_DECAY = 0.05, 0.04, 0.01, 0.1


def _mu_typed(delta: np.ndarray) -> np.ndarray:
    """``mu_s (1 - (1 - u)^3)`` for ``u = |delta| / delta_peak <= 1``, then
    ``mu_d + (mu_s - mu_d) exp(-(|delta| - delta_peak) / delta_decay)``."""
    d = np.abs(delta)
    u = np.minimum(d / DELTA_PEAK, 1.0)
    micro = MU_STATIC * (1.0 - (1.0 - u) ** 3)
    macro = MU_DYNAMIC + (MU_STATIC - MU_DYNAMIC) * np.exp(-(d - DELTA_PEAK) / DELTA_DECAY)
    return np.where(d <= DELTA_PEAK, micro, macro)


def _momentum_balance(rec, vehicle, window: np.ndarray) -> tuple[np.ndarray, ...]:
    """Per wheelset over ``window`` (``T`` long): the mean torque driving the virtual wheel
    (``C_hat``), the mean adhesion torque ``mu(delta) N r`` from the recorded sliding and the
    typed-in curve, the momentum change ``J (w_end - w_start) / T`` and the bound of their
    mismatch. ``J dw/dt = C_hat - mu N r`` integrates to ``mean C_hat = mean mu N r + J Dw / T``
    exactly for explicit Euler; the block's linearly implicit step divides each micro-slip
    increment by ``1 - dt f'`` with ``f' = -r N mu' (r / V) / J``, ``mu' <= 3 mu_s / delta_peak``,
    so the sum of increments is off by at most ``dt |f'|_max`` times the total variation of
    ``w``: ``bound = dt |f'|_max J TV(w) / T`` (0.6 % of the torque here)."""
    r, inertia = vehicle.wheelset.nominal_wheel_radius, vehicle.wheelset.Iyy
    index = np.nonzero(window)[0][:-1]  # steps k -> k + 1 inside the window
    dt = float(rec["time"][1] - rec["time"][0])
    span = len(index) * dt
    load = rec["axle_load_full"][index]
    omega = rec["omega_ws"]
    mean_torque = rec["torque_filtered_full"][index].mean(axis=0)
    adhesion = (_mu_typed(rec["relative_sliding"][index]) * load * r).mean(axis=0)
    momentum = inertia * (omega[index[-1] + 1] - omega[index[0]]) / span
    slope = r * load * (3.0 * MU_STATIC / DELTA_PEAK) * r / rec["train_velocity"][index][:, None] / inertia
    variation = np.abs(np.diff(omega[index[0] : index[-1] + 2], axis=0)).sum(axis=0)
    bound = dt * slope.max(axis=0) * inertia * variation / span
    return mean_torque, adhesion, momentum, bound


def test_no_antiskid_action_with_high_adhesion() -> None:
    rec = run_2d(2.0, "hil.adhesion.mu_static=0.3", "hil.adhesion.mu_dynamic=0.25")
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
        # the stand-in disturbance has the hand-computed amplitude phi_T m e r_s w^2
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


class _SpyRig(VirtualRigSet):
    def __init__(self, *args, **kwargs):
        super().__init__(*args, **kwargs)
        self.calls: list[str] = []

    def apply(self, roller, motor):
        self.calls.append("apply")
        super().apply(roller, motor)

    def advance(self, t_end, pre_step=None):
        self.calls.append("advance")
        super().advance(t_end, pre_step)

    def measure(self):
        self.calls.append("measure")
        return super().measure()


def test_a_tick_reads_and_drives_the_rig_once_and_never_advances_it(setup) -> None:
    vehicle, rig = setup
    cfg = HilConfig(torque_demand={"delay": 0.0, "slope": 20000.0})
    spy = _SpyRig(VirtualRollerRigConfig(), vehicle, rig, cfg.dt, count=4)
    diagram = HilDiagram(cfg, vehicle, rig, spy)
    row = diagram.tick(0.0)
    assert spy.calls == ["measure", "apply"]
    assert row[:2] == [0.0, 0.0] and len(row) == ROW_LENGTH == 2 + len(PER_WHEELSET) * 4 + len(TRAIN)
    diagram.tick(1e-3)
    assert spy.calls == ["measure", "apply"] * 2


@pytest.mark.parametrize("bad", [0.0, -1e-3, float("nan")])
def test_require_positive_names_the_first_bad_argument(bad: float) -> None:
    """The blocks' constructor check: ``dt`` and ``wheel_radius`` in the order given, NaN refused."""
    require_positive("Block", dt=1e-3, wheel_radius=0.4)  # all > 0: no error
    with pytest.raises(ValueError, match=re.escape(f"Block: wheel_radius must be > 0, got {bad!r}")):
        require_positive("Block", dt=1e-3, wheel_radius=bad, scale=bad)
