"""The dashboard's braking view and brake control (:mod:`rollerrig.dashboard.braking_view`, issue 19).

* the speeds plot is the train speed and the wheels' ``r w`` in km/h, computed here from the
  history rows (x 3.6, the wagon's wheel radius typed from the vehicle file);
* the state line names each wheelset's valve state and adhesion (text written out here);
* the adhesion ahead is the line of ``braking_adhesion_change_smoke`` as its file states it
  (mu 0.08, a patch of mu 0.03 on [15, 40) m), seen from the leading wheelset, on the live
  base level when the adhesion slider moves it;
* the folder shows in a braking scenario only, also after a scenario change;
* the brake control scales the running simulation's brake demand, and the saved TOML carries
  the scaled level.
"""

from __future__ import annotations

import tomllib
from pathlib import Path

import numpy as np
import pytest
import viser

from rollerrig.dashboard.app import serve
from rollerrig.dashboard.braking_view import AHEAD_M, CHANNELS, BrakingView, state_text
from rollerrig.dashboard.history import SignalHistory
from rollerrig.hil_blocks.rail_adhesion import wheelset_offsets
from rollerrig.scenario import SCENARIO_DIR, load_scenario

DT = 1e-3
BRAKING = SCENARIO_DIR / "braking_adhesion_change_smoke.toml"
TRACTION = SCENARIO_DIR / "scenario2_imbalance_filter_smoke.toml"
WHEEL_RADIUS_M = 0.46  # the Manchester wagon's nominal wheel radius (data/vehicles/manchester_wagon.toml)


@pytest.fixture(scope="module")
def server():
    s = viser.ViserServer(host="127.0.0.1", port=0, verbose=False)
    yield s
    s.stop()


def synthetic(n: int = 400) -> dict[str, np.ndarray]:
    """A braking-like history: the train slowing from 6.9 m/s, wheel 2 sliding, WSP states."""
    t = np.arange(n) * DT
    v = 6.9 - 0.5 * t
    omega = np.repeat((v / WHEEL_RADIUS_M)[:, None], 4, axis=1)
    omega[:, 1] *= 0.9
    states = np.zeros((n, 4))
    states[-1] = (0, 1, 2, 3)
    mu = np.full((n, 4), 0.08)
    mu[-1] = (0.08, 0.03, 0.05, 0.08)
    return {
        "time": t,
        "train_velocity": v,
        "train_position": 6.9 * t - 0.25 * t**2 + 20.0,
        "omega_ws": omega,
        "wsp_state": states,
        "mu_available": mu,
    }


def test_the_speeds_plot_is_in_km_per_h(server) -> None:
    scenario = load_scenario(BRAKING)
    assert scenario.vehicle.wheelset.nominal_wheel_radius == WHEEL_RADIUS_M
    signals = synthetic()
    history = SignalHistory(CHANNELS, seconds=10.0, dt=DT)
    history.extend(0, signals)
    view = BrakingView(server.gui, scenario, 5.0, 2.0)
    view.update(history, 5.0, 0.08)
    t, train, *wheels = view.speeds.data
    assert len(t) == len(signals["time"])  # 400 rows: below the decimation limit (MAX_POINTS)
    assert train == pytest.approx(3.6 * signals["train_velocity"], rel=1e-12)
    for i, wheel in enumerate(wheels):
        assert wheel == pytest.approx(3.6 * WHEEL_RADIUS_M * signals["omega_ws"][:, i], rel=1e-12)
    assert view.state.content == (
        "WSP per wheelset: 1: **apply**, mu 0.080 · 2: **hold**, mu 0.030 · 3: **dump**, mu 0.050 · "
        "4: **refill**, mu 0.080"
    )


def test_state_text_of_an_unknown_valve() -> None:
    assert state_text(np.array([7.0]), np.array([0.1])) == "WSP per wheelset: 1: **?**, mu 0.100"


def test_the_adhesion_ahead_is_the_line_of_the_file(server) -> None:
    scenario = load_scenario(BRAKING)
    data = tomllib.loads(BRAKING.read_text())
    (patch,) = data["hil"]["line"]["patches"]
    assert (patch["start"], patch["end"], patch["mu_static"]) == (15.0, 40.0, 0.03)
    base = data["hil"]["adhesion"]["mu_static"]
    view = BrakingView(server.gui, scenario, 5.0, 2.0)
    lead = max(wheelset_offsets(scenario.vehicle))
    x = 5.0  # the train's position [m]: the leading wheelset at x + lead
    ahead, mu = view.adhesion_ahead(x, base)
    assert ahead[0] == 0.0 and ahead[-1] == AHEAD_M
    s = x + lead + ahead
    expected = np.where((s >= patch["start"]) & (s < patch["end"]), patch["mu_static"], base)
    assert np.array_equal(mu, expected) and (mu == 0.03).any() and (mu == base).any()
    _, mu_live = view.adhesion_ahead(x, 0.12)  # the adhesion slider: the base level, not the patch
    assert np.array_equal(mu_live, np.where(expected == base, 0.12, 0.03))
    near_end = scenario.config.hil.line.length - lead - 100.0
    ahead_end, _ = view.adhesion_ahead(near_end, base)
    assert ahead_end[-1] == pytest.approx(100.0)  # the line ends 100 m ahead


def test_the_braking_folder_shows_in_braking_scenarios_only(tmp_path: Path) -> None:
    for source in (BRAKING, TRACTION):
        (tmp_path / source.name).write_text(source.read_text())
    server, dash = serve(tmp_path / BRAKING.name, port=0, block=False, overrides=['backend="2d"'])
    try:
        assert dash.glance.braking.folder.visible
        assert not dash.controls.brake.disabled
        dash.controls.load_scenario(TRACTION.name)
        assert not dash.glance.braking.folder.visible
        assert dash.controls.brake.disabled
        dash.controls.load_scenario(BRAKING.name)
        assert dash.glance.braking.folder.visible
    finally:
        dash.close()
        server.stop()


def test_the_brake_control_scales_the_running_demand_and_the_saved_level(tmp_path: Path) -> None:
    (tmp_path / BRAKING.name).write_text(BRAKING.read_text())
    server, dash = serve(tmp_path / BRAKING.name, port=0, block=False, overrides=['backend="2d"'])
    try:
        dash.controls.brake.value = 0.4  # runs the slider's callback, as a page's move does
        scale = dash.session.call(lambda sim: sim.diagram.brake_demand.scale).result(timeout=60.0)
        assert scale == 0.4
        saved = tomllib.loads(dash.state.scenario_toml(dash.session.snapshot().live).decode())
        assert saved["hil"]["brake"]["level"] == pytest.approx(0.4 * 1.0)
    finally:
        dash.close()
        server.stop()
