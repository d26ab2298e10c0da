"""The full HIL loop: the Exudyn MDM rig as the front bogie, the HIL blocks around it (paper Fig. 2).

Wheelsets 1-2 (front bogie of the virtual train) run on the MDM rig: with the ``"3d"`` backend
that is :class:`rig_model.model.RigModel`; wheelsets 3-4 (rear bogie) always run on the 2D
virtual roller rig (:mod:`hil_blocks.virtual_roller_rig`, paper 3.1.5). The ``"2d"`` backend puts
all four on 2D virtual rigs (fast; no lateral dynamics, synthetic imbalance).

Data flow of one HIL tick (:meth:`hil_blocks.loop.HilLoop2D.tick`): rig sensors ``w_rm``,
``T_mis`` -> estimator (paper 3.4) -> multi-state filter -> virtual train and wheelset blocks ->
controller -> roller torques; torque demand -> anti-skid -> bogie motor torques.

Coupling (3D): the blocks run in the model's Exudyn preStep hook at the HIL sample time
``hil.dt`` (default 1 ms), independent of the solver step. Exudyn calls preStep with the END time
``t`` of the step about to be taken while the state is still at its start ``t - h`` (``h`` the
current step size, read from the solver; ENGINE_NOTES). Whenever that state time reaches the next
sample time ``t_k = k dt`` the hook ticks the blocks once (sensors of the state at ``t_k``), sets
the torques of the rig (zero-order hold until the next tick) and advances the rear 2D rigs by
``dt``. Fixed-step solvers need ``dt`` to be a multiple of the step (the scenario checks it), so
ticks fall exactly on step boundaries; with the variable-step solver (DOPRI5, maximum step
``solver.step <= dt``) a tick happens at the first step start at or after ``t_k`` (sampling
jitter below one step) and a rejected, repeated step does not tick twice.

Public API (the dashboard codes against these names)::

    sim = HilSimulation(scenario)        # rig_model.scenario.Scenario
    sim.t                                # simulated time [s] of the rig state
    sim.advance(t_end)                   # simulate to t_end (chunks, e.g. per dashboard frame)
    sim.run(progress=True)               # to scenario.duration; tqdm bar (sim time, RTF);
                                         #   stops cleanly on solver failure or Ctrl-C
    sim.failure                          # None or the message of the failure / interruption
    sim.request_stop()                   # end a running advance()/run() (thread-safe)
    sim.record()                         # dict of numpy arrays (RECORD_UNITS), one row per tick
    sim.latest()                         # dict of the last tick's values (floats / lists)
    sim.body_poses()                     # {name: (position (3,), rotation (3, 3))}, 3D only
    sim.contacts()                       # [{"pair", "point", "force"}] global frame, 3D only
    sim.set_mu(mu)                       # adhesion of the virtual wheelsets (mu_static; the
                                         #   dynamic value keeps its ratio)
    sim.set_filter_enabled(on)           # multi-state filter on/off, every wheelset
    sim.set_torque_demand(scale=None, cap=None)   # scale the demand ramp / cap it [N m full]
    sim.wall_time, sim.realtime_factor   # wall seconds spent simulating, wall / simulated
    HilSimulation(scenario, on_tick=f)   # f(sim) after every HIL tick (e.g. probes, live plots)
    sim.model, sim.loop                  # the RigModel (None with "2d") and the HilLoop2D

``request_stop`` ends the simulation: with the 3D backend the model keeps the stop as its failure
and cannot continue; to pause, simply stop calling ``advance``.

Recorded signals (:data:`RECORD_UNITS`): those of :data:`hil_blocks.loop.SIGNAL_UNITS` plus
``gy_scaled`` (lateral displacement of each wheelset [m, scaled]; NaN on 2D rigs, which have no
lateral motion) and ``wheel_speed_rig`` (true wheel speed on the rig [rad/s], not measurable on the real rig);
``torque_real_full`` is the motor torque ``C_s`` applied from that tick on,
``torque_estimated_full`` the estimator's ``C~``, ``torque_filtered_full`` the ``C_hat`` the
loop uses (``= C~`` with the filter off).
"""

from __future__ import annotations

import math
import signal
import threading
import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager

import numpy as np

from hil_blocks.adhesion import AdhesionLaw
from hil_blocks.loop import SIGNAL_UNITS, CombinedRig, HilLoop2D
from hil_blocks.torque_demand import TorqueDemandOutput, TorqueRamp
from hil_blocks.virtual_roller_rig import VirtualRollerRig, VirtualRollerRigSet
from rig_model.scenario import Scenario

N_WHEELSETS = 4
RECORD_UNITS: dict[str, str] = {**SIGNAL_UNITS, "gy_scaled": "m", "wheel_speed_rig": "rad/s"}


class ExudynBogieRig:
    """:class:`hil_blocks.loop.Rig` view of the Exudyn model (the front bogie's two wheelsets).

    ``apply`` sets the held roller and motor torques; ``measurements`` reads the sensors of the
    current state. The Exudyn solver advances it, so ``advance`` is not part of this view."""

    def __init__(self, model) -> None:
        self.model = model

    def apply(self, roller_torques_scaled: np.ndarray, motor_torques_scaled: np.ndarray) -> None:
        self.model.set_roller_torques(float(roller_torques_scaled[0]), float(roller_torques_scaled[1]))
        self.model.set_motor_torques(float(motor_torques_scaled[0]), float(motor_torques_scaled[1]))

    def measurements(self) -> tuple[np.ndarray, np.ndarray]:
        m = self.model.measurements()
        return np.asarray(m.roller_speed, dtype=float), np.asarray(m.tangential_force, dtype=float)


class _StopRequestedError(Exception):
    """Raised in the preStep hook to end the Exudyn solve after :meth:`HilSimulation.request_stop`."""


class _ScaledDemand:
    """The torque demand ramp with a live scale factor and cap (``set_torque_demand``)."""

    def __init__(self, ramp: TorqueRamp) -> None:
        self.ramp = ramp
        self.scale = 1.0
        self.cap = math.inf

    def reset(self) -> None:
        self.ramp.reset()

    def step(self, t: float) -> TorqueDemandOutput:
        c = self.scale * self.ramp.step(t).torque_full
        return TorqueDemandOutput(max(-self.cap, min(self.cap, c)))


class HilSimulation:
    """One scenario in the HIL loop (see the module docstring for the API)."""

    def __init__(self, scenario: Scenario, on_tick: Callable[[HilSimulation], None] | None = None) -> None:
        self.scenario = scenario
        cfg = scenario.config
        hil = scenario.hil_config()
        self.dt = hil.dt
        self.backend = cfg.backend
        self.on_tick = on_tick
        rig_cfg = hil.virtual_rig.model_copy(update={"initial_omega": hil.initial_omega})
        n_virtual = N_WHEELSETS if self.backend == "2d" else 2
        self.virtual_rigs = VirtualRollerRigSet(
            [VirtualRollerRig(rig_cfg, scenario.vehicle, scenario.rig, self.dt) for _ in range(n_virtual)]
        )
        if self.backend == "3d":
            from rig_model.model import RigModel  # exudyn only when the 3D backend is used

            self.model = RigModel(scenario.rig_model_config(), record_period=None)
            self.front = ExudynBogieRig(self.model)
            rig = CombinedRig([self.front, self.virtual_rigs], [2, 2])
            self.model.set_pre_step_hook(self._pre_step)
        else:
            self.model = None
            rig = self.virtual_rigs
        self.loop = HilLoop2D(hil, scenario.vehicle, scenario.rig, rig=rig)
        self.demand = _ScaledDemand(self.loop.demand)
        self.loop.demand = self.demand
        self._n_ticks = 0
        self._t_state = 0.0
        self._extra = np.empty((1024, 2 * N_WHEELSETS))
        self.failure: str | None = None
        self.wall_time = 0.0
        self._stop = False

    # ------------------------------------------------------------------ time
    @property
    def t(self) -> float:
        """Simulated time [s] of the rig state."""
        return self._t_state

    @property
    def realtime_factor(self) -> float:
        """Wall time per simulated time so far (NaN before the first step)."""
        return self.wall_time / self.t if self.t > 0.0 else math.nan

    def _next_sample(self) -> float:
        return self._n_ticks * self.dt

    def _tick(self, t_sample: float) -> None:
        """One HIL tick at ``t_sample``: blocks, rig torques, rear 2D rigs advanced by dt."""
        self.loop.tick(t_sample)
        gy = np.full(N_WHEELSETS, np.nan)
        wheel = np.empty(N_WHEELSETS)
        if self.model is not None:
            wheel[:2], gy[:2] = self.model.wheelset_states()
            wheel[2:] = self.virtual_rigs.wheel_speeds()
        else:
            wheel[:] = self.virtual_rigs.wheel_speeds()
        self.virtual_rigs.advance(self.dt)
        if self._n_ticks == self._extra.shape[0]:
            self._extra = np.concatenate([self._extra, np.empty_like(self._extra)])
        self._extra[self._n_ticks, :N_WHEELSETS] = gy
        self._extra[self._n_ticks, N_WHEELSETS:] = wheel
        self._n_ticks += 1
        if self.on_tick is not None:
            self.on_tick(self)

    def request_stop(self) -> None:
        """Ask a running :meth:`advance` to stop at the next solver step (thread-safe; Ctrl-C in
        :meth:`run` does this)."""
        self._stop = True

    def _pre_step(self, model, t_end: float) -> None:
        """Exudyn preStep: tick every sample time the state time ``t_end - h`` has reached."""
        if self._stop:
            raise _StopRequestedError("stop requested")
        h = model.mbs.sys["dynamicSolver"].it.currentStepSize
        t_state = t_end - h
        eps = 1e-9 * self.dt
        while t_state >= self._next_sample() - eps:
            self._tick(self._next_sample())
        self._t_state = t_state

    def advance(self, t_end: float) -> None:
        """Simulate from :attr:`t` to ``t_end`` [s]; raises ``RigSimulationError`` (3D) or the
        block's error; the data up to the failure stays recorded."""
        start = time.perf_counter()
        try:
            if self.model is not None:
                try:
                    self.model.step_to(t_end)
                finally:
                    self._t_state = self.model.time
            else:
                eps = 1e-9 * self.dt
                while self._next_sample() < t_end - eps and not self._stop:
                    self._tick(self._next_sample())
                    self._t_state = self._n_ticks * self.dt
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
        if self._stop and self.failure is None:
            self.failure = f"interrupted (Ctrl-C or stop request) at t = {self.t:.3f} s"
        return self.record()

    # ------------------------------------------------------------------ outputs
    def record(self) -> dict[str, np.ndarray]:
        """All signals so far (:data:`RECORD_UNITS`), one row per tick, copies."""
        out = self.loop.record()
        n = min(len(out["time"]), self._n_ticks)
        out = {k: v[:n] for k, v in out.items()}
        out["gy_scaled"] = self._extra[:n, :N_WHEELSETS].copy()
        out["wheel_speed_rig"] = self._extra[:n, N_WHEELSETS:].copy()
        return out

    def latest(self) -> dict[str, float | list[float]]:
        """The last tick's value of every signal (floats, or lists of 4); {} before the first."""
        if self._n_ticks == 0:
            return {}
        rec = self.loop.record()
        out: dict[str, float | list[float]] = {}
        for name, arr in rec.items():
            v = arr[-1]
            out[name] = v.tolist() if np.ndim(v) else float(v)
        row = self._extra[self._n_ticks - 1]
        out["gy_scaled"] = row[:N_WHEELSETS].tolist()
        out["wheel_speed_rig"] = row[N_WHEELSETS:].tolist()
        return out

    def body_poses(self) -> dict[str, tuple[np.ndarray, np.ndarray]]:
        """Position [m] and rotation matrix of every rig body (3D backend; {} with 2D rigs)."""
        return self.model.body_poses() if self.model is not None else {}

    def contacts(self) -> list[dict[str, object]]:
        """Contact points [m] and the contact force on each wheel [N, scaled], global frame, with
        the pair name and the normal force (3D only; [] on 2D rigs).

        From the model's contact evaluation of the current state; the model gives each point in
        its roller's band frame (parallel to the global frame, origin on the roller axis at the
        band centre), shifted here by that origin."""
        if self.model is None:
            return []
        m = self.model
        result = m.contact_result()
        from rig_model.rig_contact import PAIR_NAMES, PAIRS

        out = []
        for k, (pair, (ws, side)) in enumerate(zip(result.pairs, PAIRS, strict=True)):
            origin = m.roller_axes[ws] + np.array([0.0, side * m.band_half_spacing, 0.0])
            for c in pair.contacts:
                out.append(
                    {
                        "pair": PAIR_NAMES[k],
                        "point": origin + np.asarray(c.point),
                        "force": np.asarray(c.force_on_wheel).copy(),
                        "normal_force": float(c.normal_force),
                    }
                )
        return out

    # ------------------------------------------------------------------ live setters
    def set_mu(self, mu: float) -> None:
        """Adhesion coefficient of the virtual wheelsets (``mu_static``; ``mu_dynamic`` keeps its
        ratio to it). Raises ``pydantic.ValidationError`` outside (0, 1]."""
        base = self.loop.config.adhesion
        adhesion = base.model_copy(
            update={"mu_static": mu, "mu_dynamic": mu * base.mu_dynamic / base.mu_static}
        )
        adhesion = type(base).model_validate(adhesion.model_dump())
        for ws in self.loop.wheelsets:
            ws.law = AdhesionLaw(adhesion)

    def set_filter_enabled(self, enabled: bool) -> None:
        """Multi-state filter on/off for every wheelset (the bank is paused while off)."""
        for f in self.loop.filters:
            f.config = f.config.model_copy(update={"enabled": bool(enabled)})

    def set_torque_demand(self, scale: float | None = None, cap: float | None = None) -> None:
        """Scale the demanded torque ramp (1 = the scenario's) and/or cap it [N m, full scale,
        magnitude; ``math.inf`` removes the cap]."""
        if scale is not None:
            if not math.isfinite(scale):
                raise ValueError(f"set_torque_demand: scale must be finite, got {scale!r}")
            self.demand.scale = float(scale)
        if cap is not None:
            if not cap >= 0.0:
                raise ValueError(f"set_torque_demand: cap must be >= 0, got {cap!r}")
            self.demand.cap = float(cap)
