"""Dashboard at the Python level: server, scene and GUI handles, the session (its simulation in a
thread or a process), parameters.

The 3D tests use the Scenario 2 smoke file for a few milliseconds (the Exudyn model is far slower
than real time); the others use its 2D backend (``backend = "2d"``), which runs faster than real
time. Every check compares against an independent quantity: closed-form volumes, the spin angle
``integral w dt``, the recorded signals themselves, a TOML re-read through the scenario loader.
"""

from __future__ import annotations

import csv
import io
import math
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from scipy.spatial.transform import Rotation
from terminal_signals import ctrl_c_as_in_a_terminal

from rollerrig.dashboard.app import serve
from rollerrig.dashboard.filter_band import FilterBankView
from rollerrig.dashboard.history import SignalHistory, minmax_decimate
from rollerrig.dashboard.scenario_state import imbalance_of, imbalance_overrides
from rollerrig.dashboard.scene import (
    RigGeometry,
    exaggerate_rotations,
    minimal_rotations,
    revolve,
    roller_normal,
    split_contact_forces,
    split_spin,
)
from rollerrig.dashboard.session import SimulationSession
from rollerrig.dashboard.traces import TRACE_PLOTS, to_csv
from rollerrig.hil_blocks.multistate_filter import NO_BAND, MultiStateFilter
from rollerrig.rig_model.profiles import Cylinder
from rollerrig.rig_model.virtual_rig import synthetic_imbalance
from rollerrig.scenario import SCENARIO_DIR, load_scenario
from rollerrig.simulation import HilSimulation

SMOKE = SCENARIO_DIR / "scenario2_imbalance_filter_smoke.toml"
TWO_D = ['backend="2d"']


def wait_for(predicate, timeout: float = 30.0, period: float = 0.02):
    """Poll ``predicate()`` until it returns a truthy value; fail after ``timeout`` seconds."""
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        value = predicate()
        if value:
            return value
        time.sleep(period)
    raise AssertionError(f"condition not met within {timeout} s")


@pytest.fixture
def dashboard_2d():
    server, dash = serve(SMOKE, port=0, block=False, overrides=TWO_D)
    yield server, dash
    dash.close()
    server.stop()


@pytest.fixture(scope="module")
def dashboard_3d():
    server, dash = serve(SMOKE, port=0, block=False)
    yield server, dash
    dash.close()
    server.stop()


# ------------------------------------------------------------------------------------ geometry


def test_revolved_mesh_encloses_the_solid_of_revolution() -> None:
    """Signed mesh volume (divergence theorem) = pi int r^2 dy, up to the polygon factor
    sin(2 pi / n) n / (2 pi) of an inscribed n-gon; consistent outward faces give the sign."""
    y = np.linspace(-0.02, 0.03, 60)
    r = 0.09 + 0.01 * np.sin(40.0 * y)
    n = 64
    v, f = revolve(y, r, n_segments=n)
    a, b, c = (v[f[:, k]].astype(float) for k in range(3))
    volume = np.einsum("ij,ij->i", a, np.cross(b, c)).sum() / 6.0
    polygon = n * math.sin(2.0 * math.pi / n) / (2.0 * math.pi)
    # frustum volumes of the piecewise-linear profile, exactly what the mesh interpolates
    r0, r1, dy = r[:-1], r[1:], np.diff(y)
    exact = polygon * math.pi * np.sum(dy * (r0 * r0 + r0 * r1 + r1 * r1) / 3.0)
    assert abs(volume) == pytest.approx(exact, rel=1e-6)


def test_real_profiles_give_wheel_and_roller_radii() -> None:
    scenario = load_scenario(SMOKE)
    g = RigGeometry.from_configs(scenario.vehicle, scenario.rig)
    phi = scenario.rig.scaling.phi_L
    assert g.wheel_radius == pytest.approx(scenario.vehicle.wheelset.nominal_wheel_radius / phi)
    # the tread radius at the tape circle (y = 0) is the nominal radius; the flange is larger
    assert float(g.wheel_left.w(0.0)) == pytest.approx(g.wheel_radius, abs=2e-4)
    ys = np.linspace(g.wheel_left.y_min, g.wheel_left.y_max, 400)
    assert float(np.max(g.wheel_left.w(ys))) > g.wheel_radius + 0.004  # flange ~ 28 mm / 5
    assert float(g.roller.w(0.0)) == pytest.approx(g.roller_radius, abs=2e-4)


def test_roller_normal_and_force_split() -> None:
    cyl = Cylinder(0.092, -0.01, 0.01)
    n = roller_normal(cyl, np.array([0.01, 0.0, math.sqrt(0.092**2 - 0.01**2)]))
    assert n == pytest.approx(np.array([0.01, 0.0, math.sqrt(0.092**2 - 0.01**2)]) / 0.092)
    scenario = load_scenario(SMOKE)
    g = RigGeometry.from_configs(scenario.vehicle, scenario.rig)
    force = np.array([3.0, -2.0, 90.0])
    point = np.array([g.half_wheelbase, g.band_half_spacing + 0.002, -1e-4])
    (c,) = split_contact_forces([{"pair": "front_left", "point": point, "force": force}], g)
    assert c.wheelset == 0
    assert c.normal_force + c.tangential_force == pytest.approx(force)
    assert float(c.normal_force @ c.tangential_force) == pytest.approx(0.0, abs=1e-9)
    band = point - np.array([g.half_wheelbase, g.band_half_spacing, -g.roller_radius])
    expected_n = roller_normal(g.roller, band)
    assert np.cross(c.normal_force, expected_n) == pytest.approx(np.zeros(3), abs=1e-9)


def test_exaggeration_scales_yaw_and_keeps_spin() -> None:
    spin = Rotation.from_rotvec([0.0, 1.3, 0.0]).as_matrix()
    yaw = Rotation.from_rotvec([0.0, 0.0, 0.002]).as_matrix()
    roll = Rotation.from_rotvec([0.001, 0.0, 0.0]).as_matrix()
    att, found_spin = split_spin(np.array([yaw @ spin, roll @ spin]))
    assert att == pytest.approx(np.array([yaw, roll]), abs=1e-12)
    assert found_spin == pytest.approx(np.array([spin, spin]), abs=1e-12)
    shown = exaggerate_rotations(att, np.array([np.eye(3), np.eye(3)]), 50.0)
    assert Rotation.from_matrix(shown).as_rotvec() == pytest.approx(
        np.array([[0.0, 0.0, 0.1], [0.05, 0.0, 0.0]]), abs=1e-12
    )


def test_minimal_rotation_takes_a_to_b() -> None:
    rng = np.random.default_rng(1)
    a = np.array([0.0, 1.0, 0.0])
    b = rng.normal(size=(20, 3))
    b /= np.linalg.norm(b, axis=1)[:, None]
    b = b[b @ a > -0.9]
    r = minimal_rotations(a, b)
    assert r @ a == pytest.approx(b, abs=1e-12)
    assert np.transpose(r, (0, 2, 1)) @ r == pytest.approx(np.broadcast_to(np.eye(3), r.shape), abs=1e-12)
    # smallest: the rotation angle is the angle between a and b
    assert Rotation.from_matrix(r).magnitude() == pytest.approx(np.arccos(b @ a), abs=1e-9)


# ------------------------------------------------------------------------------------ traces


def test_minmax_decimation_matches_brute_force() -> None:
    """Bucket by bucket against a plain loop: at most max_points rows, every bucket's min and
    max kept, the last row last, edges at absolute indices (a shifted window gives the same
    points where the two overlap)."""
    rng = np.random.default_rng(3)
    t = np.arange(10_000) * 1e-3
    v = np.stack([np.sin(2 * np.pi * 25.0 * t), rng.normal(size=t.size)], axis=1)
    for first, max_points in ((0, 500), (7, 500), (123, 64), (0, 20_000)):
        td, vd = minmax_decimate(t, v, max_points, first)
        assert len(td) <= max_points
        if max_points >= len(t):
            assert td is t and vd is v
            continue
        m = -(-len(t) // (max_points // 2))
        start = (-first) % m
        expected_t, expected_v = [], []
        for a in range(start, len(t), m):
            b = min(a + m, len(t))
            expected_t += [t[a], t[b - 1]]
            expected_v += [v[a:b].min(axis=0), v[a:b].max(axis=0)]
        assert td == pytest.approx(np.array(expected_t))
        assert vd == pytest.approx(np.array(expected_v))
        assert td[-1] == t[-1]


def test_signal_history_keeps_the_last_seconds_of_every_row() -> None:
    """Fed in uneven chunks (and a repeated chunk), the history holds exactly the last
    ``seconds`` of the rows, in order, and no more rows than its capacity."""
    sim = HilSimulation(load_scenario(SMOKE, TWO_D), record_rows=700)
    history = SignalHistory([("omega_hat", 0), ("torque_demand_full", None)], seconds=0.5, dt=sim.dt)
    for t_end in (0.013, 0.2, 0.21, 0.9, 1.2):
        sim.advance(t_end)
        first, rows = sim.record_since(history.total)
        history.extend(first, rows)
        history.extend(first, rows)  # seen rows are skipped
    rec = sim.record()  # the last >= 700 ticks
    t, values = history.window(np.inf, [("omega_hat", 0), ("torque_demand_full", None)])
    keep = rec["time"] >= rec["time"][-1] - 0.5 - 1e-9
    assert t == pytest.approx(rec["time"][keep])
    assert values[:, 0] == pytest.approx(rec["omega_hat"][keep, 0])
    assert values[:, 1] == pytest.approx(rec["torque_demand_full"][keep])
    assert history.total == sim.ticks and len(t) <= history.capacity


def test_csv_has_every_signal_column() -> None:
    sim = HilSimulation(load_scenario(SMOKE, TWO_D))
    sim.advance(0.01)
    rec = sim.record()
    rows = list(csv.reader(io.StringIO(to_csv(rec, {"time": "s", "omega_ws": "rad/s"}).decode())))
    header, data = rows[0], np.array(rows[1:], dtype=float)
    assert header[0] == "time [s]"
    assert "omega_ws_3 [rad/s]" in header
    assert data.shape == (len(rec["time"]), sum(1 if v.ndim == 1 else v.shape[1] for v in rec.values()))
    assert data[:, header.index("omega_ws_3 [rad/s]")] == pytest.approx(rec["omega_ws"][:, 2])


# ------------------------------------------------------------------------------------ filter view


def test_filter_view_highlights_the_selected_band() -> None:
    bank = MultiStateFilter()
    view = FilterBankView(bank)
    for i, (lo, hi) in enumerate(bank.bands):
        omega = math.sqrt(lo * hi)
        state = view.state(omega, enabled=True)
        assert state.band == i and (state.omega_low, state.omega_high) == (lo, hi)
        data = view.plot_data(state)
        active, marker = data[-2], data[-1]
        k = int(np.nanargmax(marker))
        assert abs(data[0][k] - omega) <= (data[0][1] - data[0][0])
        # unit gain inside the band (the bank's design tolerance 5 %)
        assert marker[k] == pytest.approx(1.0, abs=0.05)
        assert active == pytest.approx(data[1 + i])
        assert f"{lo:.1f}-{hi:.1f} rad/s" in state.describe(bank.n_bands)
        assert f"{lo / (2 * math.pi):.2f}-{hi / (2 * math.pi):.2f} Hz" in state.describe(bank.n_bands)
    assert view.state(300.0, True).band == NO_BAND
    assert "OFF" in view.state(150.0, False).describe(bank.n_bands)


# ------------------------------------------------------------------------------------ server


def test_server_scene_and_gui_handles_3d(dashboard_3d) -> None:
    server, dash = dashboard_3d
    assert server.get_port() > 0
    names = set(server.scene._handle_from_node_name)  # noqa: SLF001 - the scene tree
    for body in ("wheelset_front", "wheelset_rear", "roller_front", "roller_rear", "bogie", "half_carbody"):
        assert f"/rig/{body}" in names
    assert len(dash.rig_scene.springs.batched_positions) == 6
    assert len(dash.glance.traces.handles) + len(dash.details.handles) == len(TRACE_PLOTS)
    assert dash.controls.start_button.label == "Start"
    assert dash.controls.filter_on.value is True  # Scenario 2 with the filter


def test_steps_move_the_bodies_and_fill_the_traces_3d(dashboard_3d) -> None:
    server, dash = dashboard_3d
    session = dash.session
    first = session.snapshot()
    r0 = first.poses["wheelset_front"][1]
    # chunks start at one solver step and grow: step until a few HIL ticks are recorded
    snap = first
    while snap.time < 0.003:
        session.step()
        snap = wait_for(lambda v=snap.version: (s := session.snapshot()).version > v and s)
    assert snap.error is None and snap.state == "paused"
    # spin angle of the front wheelset = integral of its rig wheel speed (trapezoid over ticks)
    rec = session.call(lambda sim: sim.record()).result(30.0)
    assert len(rec["time"]) >= 2
    r1 = snap.poses["wheelset_front"][1]
    angle = Rotation.from_matrix(r0.T @ r1).magnitude()
    t, w = rec["time"], rec["wheel_speed_rig"][:, 0]
    expected = w[0] * (snap.time - t[0]) + np.trapezoid(w - w[0], t)
    assert angle == pytest.approx(expected, rel=0.05)
    # the scene shows the new pose (exaggerated displacement p0 + k (p - p0))
    wait_for(lambda: dash.frames > 0 and np.allclose(
        dash.rig_scene.nodes["wheelset_front"].position,
        first.poses["wheelset_front"][0] + dash.rig_scene.exaggeration
        * (snap.poses["wheelset_front"][0] - first.poses["wheelset_front"][0]),
        atol=1e-6,
    ))  # fmt: skip
    # contact arrows from the simulation's contacts
    assert len(snap.contacts) >= 4
    assert all(c.normal_force[2] > 0.0 for c in snap.contacts)
    # the at-a-glance torque plot holds the recorded torques (kN m)
    plots = dash.glance.traces.handles
    wait_for(lambda: len(plots[0].data[0]) == len(rec["time"]) and plots[0].data[0][-1] == rec["time"][-1])
    plot = plots[0].data
    assert plot[0] == pytest.approx(rec["time"])
    assert plot[1] == pytest.approx(rec["torque_real_full"][:, 0] * 1e-3)


def test_start_pause_and_parameters_reach_the_simulation(dashboard_2d) -> None:
    server, dash = dashboard_2d
    session = dash.session
    session.set_pacing("fast")
    session.set_live("filter", False)
    session.set_live("torque_demand", 0.0)
    session.set_live("mu", 0.12)
    session.start()
    snap = wait_for(lambda: (s := session.snapshot()).time > 0.6 and s)
    session.pause()
    snap = wait_for(lambda: (s := session.snapshot()).state == "paused" and s)
    rec = session.call(lambda sim: sim.record()).result(10.0)
    # filter off: C_hat = C~ and no band; demand scaled to 0 after the 0.5 s delay
    assert rec["torque_filtered_full"] == pytest.approx(rec["torque_estimated_full"])
    assert np.all(rec["band"] == NO_BAND)
    assert np.all(rec["torque_demand_full"] == 0.0)
    mu = session.call(lambda sim: sim.diagram.rail.pattern(0.0)[0]).result(10.0)  # the line's base level
    assert mu == 0.12
    # the page shows it
    wait_for(lambda: "Filter OFF" in dash.glance.filter_state.text.content)
    status = dash.status.status
    wait_for(lambda: "paused" in status.content and f"t = {snap.time:.3f} s" in status.content)
    # paused: time stands still
    time.sleep(0.3)
    assert session.snapshot().time == snap.time


def test_realtime_pacing_does_not_run_ahead_of_the_clock(dashboard_2d) -> None:
    server, dash = dashboard_2d
    session = dash.session
    start = time.perf_counter()
    session.start()
    wait_for(lambda: session.snapshot().time > 0.3)
    for _ in range(10):
        elapsed = time.perf_counter() - start
        assert session.snapshot().time <= elapsed + session.max_chunk + 1e-9
        time.sleep(0.05)


def test_reset_applies_the_imbalance_and_errors_show_in_the_page(dashboard_2d) -> None:
    server, dash = dashboard_2d
    session = dash.session
    base = imbalance_of(dash.state.scenario)
    dash.controls.imbalance.value = 3.0 * base
    wait_for(lambda: dash.state.rebuild.imbalance_scaled == pytest.approx(3.0 * base))
    session.reset()

    def rebuilt_imbalance(sim):
        return any(sim.rig.rigs[0].imbalance) and sim.rig.rigs[0].imbalance

    me = wait_for(lambda: session.call(rebuilt_imbalance).result(10.0))
    ref = synthetic_imbalance(load_scenario(SMOKE, TWO_D).config.disturbances, 0)
    assert me == pytest.approx(tuple(3.0 * p for p in ref))
    # a bad live value: the simulation refuses it, the page says so, a reset recovers
    session.set_live("mu", 5.0)
    wait_for(lambda: session.snapshot().state == "error")
    error = dash.status.error
    wait_for(lambda: error.visible and "Simulation error" in error.content)
    session.set_live("mu", 0.05)
    session.reset()
    wait_for(lambda: session.snapshot().state == "paused" and session.snapshot().error is None)
    wait_for(lambda: not error.visible)


def test_imbalance_overrides_keep_the_pattern() -> None:
    scenario = load_scenario(SMOKE)
    base = imbalance_of(scenario)
    scaled = load_scenario(SMOKE, imbalance_overrides(scenario, 2.5 * base))
    for key in ("wheelset_imbalance", "roller_imbalance"):
        for a, b in zip(
            getattr(scenario.config.disturbances, key), getattr(scaled.config.disturbances, key), strict=True
        ):
            assert b.unbalance_left == pytest.approx(2.5 * a.unbalance_left)
            assert b.unbalance_right == pytest.approx(2.5 * a.unbalance_right)
            assert (b.phase_left, b.phase_right) == (a.phase_left, a.phase_right)


def test_saved_parameters_load_as_a_scenario(dashboard_2d, tmp_path: Path) -> None:
    server, dash = dashboard_2d
    dash.session.set_live("mu", 0.08)
    dash.session.set_live("filter", False)
    dash.session.set_live("torque_demand", 0.5)
    wait_for(lambda: dash.session.snapshot().live.get("torque_demand") == 0.5)
    path = tmp_path / "saved.toml"
    path.write_bytes(dash.state.scenario_toml(dash.session.snapshot().live))
    saved = load_scenario(path).config
    orig = dash.state.scenario.config
    assert saved.hil.adhesion.mu_static == pytest.approx(0.08)
    assert saved.hil.adhesion.mu_dynamic / saved.hil.adhesion.mu_static == pytest.approx(
        orig.hil.adhesion.mu_dynamic / orig.hil.adhesion.mu_static
    )
    assert saved.hil.filter.enabled is False
    assert saved.hil.torque_demand.slope == pytest.approx(0.5 * orig.hil.torque_demand.slope)
    assert saved.backend == "2d" and saved.duration == orig.duration


def smoke_2d() -> HilSimulation:
    """A session factory (module level: it pickles by reference for the simulation process)."""
    return HilSimulation(load_scenario(SMOKE, TWO_D))


def failing_factory() -> HilSimulation:
    raise RuntimeError("model build failed")


@pytest.mark.parametrize("isolation", ["thread", "process"])
def test_session_survives_a_failing_factory(isolation: str) -> None:
    session = SimulationSession(smoke_2d, lambda sim: [], isolation=isolation)
    try:
        session.set_factory(failing_factory, None)
        snap = wait_for(lambda: (s := session.snapshot()).state == "error" and s)
        assert "RuntimeError: model build failed" in snap.error
        assert session.alive
        session.set_factory(smoke_2d, 0.05)  # and recovers with a good one
        wait_for(lambda: (s := session.snapshot()).state == "paused" and s.error is None)
        session.start()
        wait_for(lambda: session.snapshot().state == "finished", timeout=60.0)
        record = session.call(lambda sim: sim.record()).result(30.0)
        assert session.history.total == len(record["time"]) == 50  # ticks at 0, 1, ..., 49 ms
    finally:
        session.close()
    assert not session.alive


@pytest.mark.parametrize("isolation", ["thread", "process"])
def test_a_paced_session_publishes_while_it_runs(isolation: str) -> None:
    """Paced in real time, the snapshots are made in the slack of the ticks' waits
    (``HilSimulation.defer``): they still come while the run goes on, the history ends with the
    whole record, and the pacer counts the slices it ran."""
    session = SimulationSession(
        smoke_2d, lambda sim: [], isolation=isolation, pacing="realtime", duration=1.0
    )
    try:
        session.start()
        seen = set()
        end = time.monotonic() + 30.0
        while (snap := session.snapshot()).state in ("paused", "running") and time.monotonic() < end:
            if snap.state == "running" and snap.time > 0.0:
                seen.add(snap.version)
            time.sleep(0.01)
        assert snap.state == "finished", snap
        assert len(seen) >= 10  # 1 s in real time, about 25 snapshots a second
        report = session.snapshot().pacing_report
        assert report["deferred_slices"] >= 5 * len(seen)  # five slices each
        record = session.call(lambda sim: sim.record()).result(30.0)
        assert session.history.total == len(record["time"])
    finally:
        session.close()


def test_a_failing_first_build_raises_in_the_constructor() -> None:
    with pytest.raises(RuntimeError, match="model build failed"):
        SimulationSession(failing_factory, lambda sim: [], isolation="process")


def test_process_session_runs_elsewhere_and_reports_its_death() -> None:
    """``isolation="process"``: the simulation runs in another process (what a call sees), its
    death (killed) shows in the snapshot, later calls fail, a reset starts it again."""
    session = SimulationSession(smoke_2d, lambda sim: [], isolation="process")
    try:
        assert session.pid is not None and session.pid != os.getpid()
        assert session.call(lambda sim: os.getpid()).result(30.0) == session.pid
        session.set_pacing("fast")
        session.start()
        wait_for(lambda: session.snapshot().time > 0.2)
        os.kill(session.pid, signal.SIGKILL)
        snap = wait_for(lambda: (s := session.snapshot()).state == "error" and s)
        assert "simulation process ended unexpectedly" in snap.error
        assert snap.time > 0.2  # the last state it published
        with pytest.raises(RuntimeError, match="ended unexpectedly"):
            session.call(lambda sim: sim.t).result(10.0)
        # a reset starts a new process with the live parameters and the pacing kept
        session.set_live("mu", 0.07)
        dead = session.pid
        session.reset()
        snap = wait_for(lambda: (s := session.snapshot()).state == "paused" and s.error is None and s, 120.0)
        assert session.pid != dead and session.alive and snap.time == 0.0 and snap.pacing == "fast"
        mu = session.call(lambda sim: sim.diagram.rail.pattern(0.0)[0]).result(30.0)  # the line's base level
        assert mu == 0.07
        session.start()
        wait_for(lambda: session.snapshot().time > 0.1)
        # killed again, and the new process's factory fails: its error is shown, not the exit
        os.kill(session.pid, signal.SIGKILL)
        wait_for(lambda: session.snapshot().state == "error")
        session.set_factory(failing_factory, None)
        wait_for(lambda: "RuntimeError: model build failed" in (session.snapshot().error or ""), 120.0)
        session.set_factory(smoke_2d, None)
        wait_for(lambda: session.snapshot().state == "paused" and session.snapshot().error is None, 120.0)
    finally:
        session.close()
    assert not session.alive


def test_ctrl_c_shuts_down_cleanly() -> None:
    code = (
        "from rollerrig.dashboard.app import main\n"
        f"raise SystemExit(main([{str(SMOKE)!r}, '--port', '0', '--set', 'backend=\"2d\"']))\n"
    )
    proc = subprocess.Popen(
        [sys.executable, "-c", code],
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
        preexec_fn=ctrl_c_as_in_a_terminal,
    )
    try:
        line = ""
        while "rollerrig dashboard: http://" not in line:
            line = proc.stdout.readline()
            assert line, "the dashboard exited before printing its address"
        proc.send_signal(signal.SIGINT)
        out, _ = proc.communicate(timeout=30)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == 0, out
    assert "stopping" in out


WS_CLIENT = """
import asyncio, sys, websockets, viser
async def main(url):
    async with websockets.connect(url, subprotocols=["viser-v" + viser.__version__], max_size=None) as ws:
        print("connected", flush=True)
        async for _ in ws:
            pass
asyncio.run(main(sys.argv[1]))
"""


def test_a_client_that_stops_reading_does_not_stop_the_run(dashboard_2d) -> None:
    """A client whose network is gone (the process frozen: its socket stays open, nothing is
    read) does not stop the simulation nor the updates; killing it is a disconnect."""
    server, dash = dashboard_2d
    url = f"ws://127.0.0.1:{server.get_port()}"
    proc = subprocess.Popen([sys.executable, "-c", WS_CLIENT, url], stdout=subprocess.PIPE, text=True)
    try:
        assert proc.stdout.readline().strip() == "connected"
        time.sleep(0.5)  # the server is sending it the initial state
        proc.send_signal(signal.SIGSTOP)
        session = dash.session
        session.set_pacing("fast")
        session.start()
        wait_for(lambda: session.snapshot().time > 1.5, timeout=60.0)  # the whole smoke run
        assert session.snapshot().error is None
        assert session.history.total > 1500
        wait_for(lambda: dash.glance.traces.handles[0].data[0][-1] > 1.5)
    finally:
        proc.kill()
        proc.wait(10)
    session.reset()  # and goes on after the client is gone
    session.start()
    wait_for(lambda: session.snapshot().time > 0.5, timeout=60.0)


def test_canceller_scenario_shows_its_amplitude_and_the_pacing_report() -> None:
    """A scenario with the synchronous canceller: the at-a-glance panel shows the canceller view
    (the bank view hidden) with the estimated amplitude, the spectrum marks its notch around the
    rotation frequency, and the real-time status line counts the overruns of the ticks."""
    scenario = SCENARIO_DIR / "scenario2_imbalance_synchronous_smoke.toml"
    server, dash = serve(scenario, port=0, block=False, overrides=TWO_D)
    try:
        glance, session = dash.glance, dash.session
        assert glance.filter_state is glance.canceller
        assert glance.canceller.text.visible and not glance.bank.text.visible
        session.start()  # real time (the default pacing)
        wait_for(lambda: session.snapshot().time > 0.8, timeout=60.0)
        text = wait_for(lambda: "amplitude" in (c := glance.canceller.text.content) and c)
        amplitude = float(text.split("amplitude **")[1].split(" N m")[0])
        rec = session.call(lambda sim: sim.record()).result(10.0)
        assert amplitude == pytest.approx(rec["disturbance_amplitude_full"][-1, 0], rel=0.05, abs=5.0)
        assert amplitude > 100.0  # the smoke scenario's imbalance, about 290 N m at 150 rad/s
        low, high = glance.filter_state.band_hz()
        f_rot = rec["omega_hat"][-1, 0] / (2 * np.pi)
        assert low < f_rot < high and high - low == pytest.approx(2 / (2 * np.pi * 0.03), rel=1e-6)
        report = wait_for(lambda: session.snapshot().pacing_report)
        assert report["pacing"] == "realtime" and report["ticks"] > 500
        wait_for(lambda: "overrun(s)" in dash.status.status.content)
        session.set_pacing("fast")
        wait_for(lambda: session.snapshot().pacing_report is None)
    finally:
        dash.close()
        server.stop()
