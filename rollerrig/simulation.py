"""The HIL simulation of one scenario: the rig side, the diagram of blocks and the one clock.

:class:`HilSimulation` builds the hardware of the scenario (:mod:`rollerrig.hardware`: the
Exudyn MDM rig as the front bogie and the 2D virtual rig as the rear one, or 2D rigs only) and
the HIL diagram (:class:`rollerrig.hil_blocks.diagram.HilDiagram`, paper Fig. 2) and owns time. Its clock
is the tick counter ``k``: the sample times are ``t_k = k dt`` (``hil.dt``, default 1 ms).

One loop for both backends: :meth:`HilSimulation.advance` asks the rig to integrate to
``t_end`` and the rig calls the simulation's step hook with its state time before each of its
integration steps (Exudyn's preStep for the MDM rig, every sample for 2D rigs). Whenever the
state time has reached ``t_k`` the hook ticks the diagram once (sensors of the state at
``t_k``, blocks, torques held by the rig until the next tick) and records the tick. Exudyn
calls preStep with the END time of the step about to be taken while the state is still at its
start (ENGINE_NOTES); :class:`rollerrig.rig_model.exudyn_rig.model.RigModel` hands the start time on.
Fixed-step solvers need ``dt`` to be a multiple of the step (the scenario checks it), so ticks fall exactly
on step boundaries; with the variable-step solver (DOPRI5, maximum step ``solver.step <= dt``)
a tick happens at the first step start at or after ``t_k`` (sampling jitter below one step) and
a rejected, repeated step does not tick twice.

Public API (the dashboard codes against these names)::

    sim = HilSimulation(scenario)        # rollerrig.scenario.Scenario
    sim.t                                # simulated time [s] of the rig state
    sim.advance(t_end)                   # simulate to t_end (chunks, e.g. per dashboard frame)
    sim.run(progress=True)               # to scenario.duration; tqdm bar (sim time, RTF);
                                         #   stops cleanly on solver failure or Ctrl-C
    sim.failure                          # None or the message of the failure / interruption
    sim.stopped_at_standstill            # a braking run ended at standstill (not a failure)
    sim.request_stop()                   # end a running advance()/run() for good (thread-safe)
    sim.record()                         # dict of numpy arrays (RECORD_UNITS), one row per tick
    sim.record_since(k)                  # (first, dict): copies of the rows from tick k on
    sim.latest()                         # dict of the last tick's values (floats / lists)
    sim.body_poses()                     # {name: (position (3,), rotation (3, 3))}, 3D only
    sim.contacts()                       # [{"pair", "point", "force"}] global frame, 3D only
    sim.set_mu(mu)                       # adhesion of the virtual wheelsets (mu_static)
    sim.set_filter_enabled(on)           # the disturbance filter on/off, every wheelset
    sim.set_torque_demand(scale=None, cap=None)   # scale the demand ramp / cap it [N m full]
    sim.set_brake_demand(scale)          # scale the brake demand, [0, 1]
    sim.wall_time, sim.realtime_factor   # wall seconds spent simulating, wall / simulated
    HilSimulation(scenario, on_tick=f)   # f(sim) after every HIL tick (probes, live plots)
    HilSimulation(scenario, pacing="realtime")   # held to the wall clock (rollerrig.pacing);
    sim.pacing_report()                  #   overruns and worst lateness (None when "fast")
    sim.set_pacing("realtime" | "fast")  #   switch it while running (the dashboard)
    sim.defer(work)                      #   work (an iterator of slices) run in the paced waits'
                                         #   slack; at once when "fast" (the dashboard's snapshots)
    HilSimulation(scenario, record_rows=n)   # keep only the last n ticks (long live sessions)
    HilSimulation(scenario, demand=block)    # this torque-demand block instead of the scenario's
                                             #   (an exported FMU's held input, rollerrig.fmu_slave)
    sim.model, sim.diagram               # the RigModel (None with "2d") and the HilDiagram
    sim.tick_path, sim.tick_fallback     # "compiled" or "interpreted", and why not compiled
    sim.diagram_tick(t)                  # the tick the clock calls (compiled or diagram.tick)
    HilSimulation(scenario, compiled_tick=False)  # tick the interpreted diagram (the reference)

The tick: compiled (:class:`rollerrig.compiled_tick.CompiledTick`, the blocks' plain step
functions in one numba kernel) when every block of the diagram has a compiled form, else the
interpreted :meth:`rollerrig.hil_blocks.diagram.HilDiagram.tick`; both give the same rows
(``tests/test_compiled_tick.py``). :attr:`HilSimulation.tick_fallback` names the reason of an
interpreted tick (:func:`rollerrig.compiled_tick.compiled_tick_for`).

The garbage collector is paused while the rig integrates (:func:`collector_paused`, inside
:meth:`HilSimulation.advance`): a collection inside a chunk is a late period; the collection
the paused allocations owe runs when the chunk ends (chunks of 0.05 s in :meth:`run`, a frame's
worth in the dashboard). Reference counting frees all but cyclic garbage meanwhile.

Recorded signals (:data:`rollerrig.recorder.RECORD_UNITS`): the diagram's
(:data:`rollerrig.hil_blocks.diagram.SIGNAL_UNITS`) plus the rig's truth ``gy_scaled``,
``wheel_speed_rig`` and ``imbalance_torque_full`` and its devices' (``device_truth``): the
delivered torques ``roller_torque_delivered_scaled`` and ``motor_torque_delivered_full``, the true
and the measured roller speeds ``roller_speed_rig`` and ``roller_speed_measured``. Every tick is
kept unless ``record_rows`` bounds the record (:class:`rollerrig.recorder.Recorder`): then
:meth:`HilSimulation.record` returns the last ``record_rows`` ticks or a few more.
"""

from __future__ import annotations

import gc
import math
import signal
import threading
import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from typing import Any, Literal

import numpy as np

from rollerrig.compiled_tick import CompiledTick, compiled_tick_for
from rollerrig.fmu_block import fmu_blocks
from rollerrig.hardware import build_hardware
from rollerrig.hil_blocks.diagram import HilDiagram, TorqueDemandBlock
from rollerrig.native_threads import pin_native_threads
from rollerrig.pacing import Pacer, run_to_end
from rollerrig.recorder import RECORD_UNITS, Recorder
from rollerrig.rig_model.base.config import ConfigError
from rollerrig.scenario import Scenario

__all__ = ["RECORD_UNITS", "HilSimulation"]


class HilSimulation:
    """One scenario in the HIL loop (see the module docstring for the API)."""

    def __init__(
        self,
        scenario: Scenario,
        on_tick: Callable[[HilSimulation], None] | None = None,
        pacing: Literal["fast", "realtime"] | None = None,
        record_rows: int | None = None,
        demand: TorqueDemandBlock | None = None,
        compiled_tick: bool = True,
    ) -> None:
        pin_native_threads()  # before the rig is built: its bits must not depend on the pools
        self.scenario = scenario
        cfg = scenario.config
        self.dt = cfg.hil.dt
        self.backend = cfg.backend
        self.on_tick = on_tick
        self.rig, self.model = build_hardware(scenario)
        fmu = fmu_blocks(scenario)  # the blocks of kind = "fmu" (fmpy)
        try:  # the blocks check what their configs cannot (e.g. the filter bank's design)
            self.diagram = HilDiagram(
                cfg.hil,
                scenario.vehicle,
                scenario.rig,
                self.rig,
                demand or fmu.demand,
                fmu.antiskids,
                fmu.controllers,
                fmu.wsps,
            )
        except ValueError as exc:
            raise ConfigError(f"{scenario.source}: [hil] {exc}") from None
        self.tick_fallback = compiled_tick_for(self.diagram) if compiled_tick else "compiled_tick=False"
        """Why the tick is interpreted (None: it is compiled)."""
        self.diagram_tick = self.diagram.tick if self.tick_fallback else CompiledTick(self.diagram)
        self.recorder = Recorder(max_rows=record_rows)
        self.ticks = 0  # the clock: the next sample time is ticks * dt
        self.failure: str | None = None
        self.stopped_at_standstill = False
        self.wall_time = 0.0
        self._stop = False
        self.pacer = Pacer(self.dt) if (pacing or cfg.pacing) == "realtime" else None
        self._preparing = False  # the rig's work ahead of need is in the pacer's deferred work
        # imbalance force [N, scaled] -> its torque at the wheel [N m, full scale] (the record)
        self._torque_per_force = scenario.vehicle.wheelset.nominal_wheel_radius * scenario.rig.scaling.force
        self._phi_T = scenario.rig.scaling.torque  # delivered motor torque [N m]: scaled -> full scale

    # ------------------------------------------------------------------ time
    @property
    def tick_path(self) -> str:
        """``"compiled"`` or ``"interpreted"`` (:attr:`tick_fallback` says why)."""
        return "interpreted" if self.tick_fallback else "compiled"

    @property
    def t(self) -> float:
        """Simulated time [s] of the rig state."""
        return self.rig.time

    @property
    def realtime_factor(self) -> float:
        """Wall time per simulated time so far (NaN before the first step)."""
        return self.wall_time / self.t if self.t > 0.0 else math.nan

    def _on_step(self, t_state: float) -> None:
        """The rig's step hook: tick every sample time the state time has reached."""
        eps = 1e-9 * self.dt
        while t_state >= self.ticks * self.dt - eps:
            self._tick(self.ticks * self.dt)

    def _tick(self, t_sample: float) -> None:
        """One HIL tick at ``t_sample``: the diagram, then the record of the tick."""
        if self.pacer is not None:
            self.pacer.wait(t_sample)
        row = self.diagram_tick(t_sample)
        wheel, gy, imbalance = self.rig.wheelset_truth()
        row += gy
        row += wheel
        row += [f * self._torque_per_force for f in imbalance]
        roller, motor, roller_speed, measured = self.rig.device_truth()
        row += roller
        row += [c * self._phi_T for c in motor]
        row += roller_speed
        row += measured
        self.recorder.append(row)
        self.ticks += 1
        if self.pacer is not None and not self._preparing and not self.rig.prepared():
            # paced: the rig's work ahead of need (noise blocks) in the slack of the next waits
            self._preparing = True
            self.pacer.defer(self._prepare_work())
        if self.diagram.at_standstill and not self.stopped_at_standstill:
            self.stopped_at_standstill = True  # a braking run ends here (hil.standstill_speed)
            self.request_stop()
        if self.on_tick is not None:
            self.on_tick(self)

    def request_stop(self) -> None:
        """End a running :meth:`advance` before the rig's next step, for good (thread-safe;
        Ctrl-C in :meth:`run` does this)."""
        self._stop = True
        self.rig.stop()

    def advance(self, t_end: float) -> None:
        """Simulate from :attr:`t` to ``t_end`` [s]; raises ``RigSimulationError`` (3D) or a
        block's error; the data up to the failure stays recorded."""
        if self._stop:
            return
        if self.pacer is not None:
            self.pacer.resume_after_pause()
        start = time.perf_counter()
        try:
            with collector_paused():
                self.rig.advance(t_end, self._on_step)
        finally:
            self.wall_time += time.perf_counter() - start

    @contextmanager
    def _ctrl_c_stops(self) -> Iterator[None]:
        """In the main thread, turn SIGINT into :meth:`request_stop` (Exudyn would otherwise
        report the KeyboardInterrupt as a user-function failure)."""
        if threading.current_thread() is not threading.main_thread():
            yield
            return
        previous = signal.signal(signal.SIGINT, lambda signum, frame: self.request_stop())
        try:
            yield
        finally:
            signal.signal(signal.SIGINT, previous)

    def run(self, progress: bool = True, chunk: float = 0.05) -> dict[str, np.ndarray]:
        """Simulate to the scenario's duration in chunks of ``chunk`` seconds with a tqdm bar
        (simulated time, real-time factor). A solver failure or Ctrl-C stops the run: the reason
        goes to :attr:`failure`, the data so far stays in :meth:`record`. Returns the record."""
        from tqdm import tqdm

        duration = self.scenario.config.duration
        bar = tqdm(
            total=round(duration, 6),
            unit="s",
            disable=not progress,
            desc=self.scenario.config.name,
            bar_format="{desc}: {percentage:3.0f}%|{bar}| {n:.2f}/{total:.2f} s sim "
            "[{elapsed}<{remaining}{postfix}]",
        )
        try:
            with self._ctrl_c_stops():
                while self.t < duration - 1e-9 and not self._stop:
                    before = self.t
                    self.advance(min(duration, self.t + chunk))
                    bar.update(self.t - before)
                    bar.set_postfix_str(f"RTF {self.realtime_factor:.2f}")
        except Exception as exc:  # noqa: BLE001 - any failure ends the run, the data is kept
            if not self._stop:
                self.failure = f"{type(exc).__name__}: {exc}"
        finally:
            bar.close()
        if self._stop and self.failure is None and not self.stopped_at_standstill:
            self.failure = f"interrupted (Ctrl-C or stop request) at t = {self.t:.3f} s"
        return self.record()

    def set_pacing(self, pacing: Literal["fast", "realtime"]) -> None:
        """Hold the ticks to the wall clock (``"realtime"``, a new :class:`rollerrig.pacing.Pacer`
        anchored at the next tick) or run as fast as possible (``"fast"``)."""
        if pacing not in ("fast", "realtime"):
            raise ValueError(f"pacing must be 'fast' or 'realtime', got {pacing!r}")
        if pacing == "fast":
            if self.pacer is not None:
                self.pacer.finish_deferred()
            self.pacer = None
        elif self.pacer is None:
            self.pacer = Pacer(self.dt)

    def _prepare_work(self) -> Iterator[None]:
        """The rig's work ahead of need, one piece (a noise block) per slice."""
        while self.rig.prepare():
            if self.rig.prepared():
                break
            yield
        self._preparing = False

    def defer(self, work: Iterator[None]) -> None:
        """Run ``work``, an iterator whose every ``next`` is one slice of work outside the HIL loop,
        in the slack of the coming paced waits (:meth:`rollerrig.pacing.Pacer.defer`: no tick waits
        for it while the model leaves slack); without pacing, to its end now."""
        if self.pacer is not None:
            self.pacer.defer(work)
        else:
            run_to_end(work)

    def finish_deferred(self) -> None:
        """Run the deferred work left to its end now (the run stopped)."""
        if self.pacer is not None:
            self.pacer.finish_deferred()

    def pacing_report(self) -> dict[str, Any] | None:
        """Overruns and worst lateness of the real-time pacing (:meth:`rollerrig.pacing.Pacer.report`),
        None when the simulation runs as fast as it can."""
        return self.pacer.report() if self.pacer is not None else None

    # ------------------------------------------------------------------ live changes
    def set_mu(self, mu: float) -> None:
        """Adhesion coefficient of the virtual wheelsets (``mu_static``; ``mu_dynamic`` keeps its
        ratio to it)."""
        self.diagram.set_mu(mu)

    def set_filter_enabled(self, enabled: bool) -> None:
        """The disturbance filter on/off for every wheelset."""
        self.diagram.set_filter_enabled(enabled)

    def set_torque_demand(self, scale: float | None = None, cap: float | None = None) -> None:
        """Scale the demanded torque ramp (1 = the scenario's) and/or cap it [N m, full scale,
        magnitude; ``math.inf`` removes the cap]."""
        self.diagram.set_torque_demand(scale, cap)

    def set_brake_demand(self, scale: float) -> None:
        """Scale the brake demand of ``[hil.brake]`` by ``scale`` in [0, 1] (1 = the scenario's)."""
        self.diagram.set_brake_demand(scale)

    # ------------------------------------------------------------------ outputs
    def record(self) -> dict[str, np.ndarray]:
        """All signals so far (:data:`RECORD_UNITS`; the kept ones with ``record_rows``), one row
        per tick, copies."""
        return self.recorder.arrays()

    def record_since(self, tick: int) -> tuple[int, dict[str, np.ndarray]]:
        """``(first, signals)``: copies of the recorded rows from tick ``tick`` on (from the
        oldest kept one if that is later); ``first`` is the tick of the first row returned."""
        return self.recorder.rows_since(tick)

    def latest(self) -> dict[str, float | list[float]]:
        """The last tick's value of every signal (floats, or lists of 4); {} before the first."""
        return self.recorder.last()

    def body_poses(self) -> dict[str, tuple[np.ndarray, np.ndarray]]:
        """Position [m] and rotation matrix of every rig body (3D backend; {} with 2D rigs)."""
        return self.model.body_poses() if self.model is not None else {}

    def contacts(self) -> list[dict[str, object]]:
        """Contact points [m] and the contact force on each wheel [N, scaled], global frame, with
        the pair name and the normal force (3D only; [] on 2D rigs)."""
        return self.model.contact_points() if self.model is not None else []


@contextmanager
def collector_paused() -> Iterator[None]:
    """Python's cyclic garbage collector off for the block, back on (if it was on) after it."""
    was_enabled = gc.isenabled()
    gc.disable()
    try:
        yield
    finally:
        if was_enabled:
            gc.enable()
