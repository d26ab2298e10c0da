"""The scaled MDM roller rig in Exudyn behind the rig ports of the HIL diagram (paper 3.1.1).

:class:`RigModel` builds the rig from its config (:mod:`rollerrig.rig_model.exudyn_rig.parameters`,
:mod:`rollerrig.rig_model.exudyn_rig.equilibrium`, :mod:`rollerrig.rig_model.exudyn_rig.builder`) and owns
it: the contact loads, the
motor torques, the sensors and the time integration. Ports (the hardware side of the diagram,
:class:`rollerrig.hil_blocks.diagram.RigPorts`): ``measure()`` (roller speeds and angles, support forces:
what the real rig's encoders and load cells give), ``apply(roller torques, motor torques)``
(held until changed) and ``advance(t_end, pre_step)``. Ground truth for evaluation:
:meth:`RigModel.truth`, :meth:`RigModel.wheelset_truth`, :meth:`RigModel.body_poses`,
:meth:`RigModel.contact_points`.

One Python callback per solver evaluation: the first load of the system (the front wheelset's
contact force) reads the ODE2 coordinates and velocities of the current configuration (the
current Newton iterate in the implicit solver, the current stage in RK44/DOPRI5) and computes
every load of that evaluation in one compiled call
(:func:`rollerrig.rig_model.exudyn_rig.kernel.rig_evaluate`: rotations, the four wheel-roller pairs, the load
vectors, the support reactions); the six other loads return its results. This relies on Exudyn evaluating the
loads in the order of their indices (true in every solver; ``tests/test_model.py`` checks every load against
a fresh evaluation of its state). With numerical load Jacobians (``SolverConfig.loads_jacobian``) Exudyn
perturbs the state load by load, so then every load checks its state and evaluates when it
changed. With RK44 the first stage of a step is at the step's start state, which the HIL tick
has just measured: that stage reuses the tick's contact evaluation (the loads are recomposed
with the torques the tick set). The loads' Jacobian: by default none
(``computeLoadsJacobian = 0``): Newton sees the contact forces as known loads of the iterate (a
fixed-point iteration on them), which converges only if the creep damping f11/V per reduced
mass times the step stays small.

Which solver steps are stable: ``docs/architecture.md`` ("Solver steps"), ``benchmarks/rig.py``.

Torques [N m, scaled]: motor torques about each wheelset axle (positive accelerates forward
rolling, ``w_wheel > 0``, reacted on the bogie frame), roller torques about +y (the rollers turn
with ``w < 0``, so a positive torque brakes them).
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Sequence
from types import SimpleNamespace

import exudyn as exu
import numpy as np

from rollerrig.rig_model.base.vehicle import ProfileConfig
from rollerrig.rig_model.config import RigModelConfig, SolverConfig
from rollerrig.rig_model.contact import INITIAL_CONTACT_CAPACITY, PAIRS, RigContact
from rollerrig.rig_model.contact.kernels import forces as force_kernel
from rollerrig.rig_model.contact.kernels import pairs as pairs_kernel
from rollerrig.rig_model.devices import RigDrives
from rollerrig.rig_model.exudyn_rig import kernel as rig_kernel
from rollerrig.rig_model.exudyn_rig.builder import (
    SOLVERS,
    RigLoadFunctions,
    build_system,
    solver_settings,
    view_load_functions,
)
from rollerrig.rig_model.exudyn_rig.equilibrium import Equilibrium, NoStaticPoseError, static_equilibrium
from rollerrig.rig_model.exudyn_rig.evaluation_buffers import EvaluationBuffers, evaluation_buffers
from rollerrig.rig_model.exudyn_rig.force_object import ForceObject, object_arguments
from rollerrig.rig_model.exudyn_rig.parameters import (
    WHEELSET_NAMES,
    RigParameters,
    rig_contact,
    rig_parameters,
)
from rollerrig.rig_model.exudyn_rig.views import RigViews
from rollerrig.rig_model.kernel_cache import entry_point
from rollerrig.rig_model.sensors import RigMeasurements, RigTruth, Sensors


def state_views(mbs: exu.MainSystem) -> tuple[np.ndarray, np.ndarray]:
    """Views of Exudyn's current ODE2 coordinates and velocities of ``mbs`` (``copy=False``: two
    copies per evaluation cost 1.75 us of each, 14 us per simulated ms, engine_floor.py). Exudyn
    keeps these vectors where they are as long as the system is not assembled again (the model
    assembles it once); the model takes them again before every solve all the same."""
    sd, current = mbs.systemData, exu.ConfigurationType.Current
    return sd.GetODE2Coordinates(current, copy=False), sd.GetODE2Coordinates_t(current, copy=False)


class RigSimulationError(RuntimeError):
    """The simulation stopped: ``time`` [s] reached and ``cause``; the state so far is kept."""

    def __init__(self, time: float, cause: str) -> None:
        super().__init__(f"rig simulation stopped at t = {time:.6f} s: {cause}")
        self.time = time
        self.cause = cause


def _profile_label(profile: ProfileConfig) -> str:
    """``kind = "cone", conicity = 0.1``: the keys of a profile that shape it (for messages)."""
    shape = {"tabulated": "file", "cone": "conicity", "crown": "crown_radius"}.get(profile.kind)
    return f'kind = "{profile.kind}"' + (f", {shape} = {getattr(profile, shape)!r}" if shape else "")


def _standing_equilibrium(config: RigModelConfig, params: RigParameters, contact: RigContact) -> Equilibrium:
    """The static equilibrium of the rig (:func:`static_equilibrium`); a profile pair that cannot
    stand at the rig's loads raises :class:`NoStaticPoseError` naming both profiles."""
    try:
        return static_equilibrium(params, contact, config.disturbances, config.initial_wheel_speed)
    except NoStaticPoseError as exc:
        wheel, roller = config.vehicle.wheel_profile, config.rig.roller.profile
        raise NoStaticPoseError(
            f"the wheel profile ({_profile_label(wheel)}) does not stand on the roller profile "
            f"({_profile_label(roller)}) at the rig's loads: {exc}"
        ) from None


class RigModel(RigViews):
    """The scaled rig as an Exudyn system behind the rig ports (see the module docstring).

    ``RigModel(config, sample_time)`` builds and assembles the system in static equilibrium;
    ``sample_time`` [s] is the HIL sample time, at which the sensors draw their noise.
    """

    def __init__(self, config: RigModelConfig, sample_time: float = 1.0e-3) -> None:
        self.config = config
        self.parameters = p = rig_parameters(config)
        self.contact = rig_contact(config, p)
        self.equilibrium = _standing_equilibrium(config, p, self.contact)
        # the fused evaluation's outputs (:mod:`.kernel`, imported as rig_kernel), which the loads view
        self._torques = np.zeros(4)  # motor front, rear; roller front, rear [N m]
        self._state = np.zeros((2, rig_kernel.N_STATE_COLS))
        self._rotation = np.zeros((2, 3, 3))
        self._body = np.zeros((2, pairs_kernel.N_BODY_COLS))
        self._pairs = np.zeros((len(PAIRS), pairs_kernel.N_PAIR_COLS))
        self._count = np.zeros(len(PAIRS), dtype=np.int64)
        self._values = np.zeros((len(PAIRS), INITIAL_CONTACT_CAPACITY, force_kernel.N_WRENCH_OUT))
        self._loads = np.zeros(rig_kernel.N_LOADS)
        self._support = np.zeros((2, 3))
        self._health = np.array([1.0, 0.0, 0.0])  # finite, max |v|, max |Gy| of the last evaluation
        self._fused_loads = not config.solver.loads_jacobian
        one_object = config.solver.kind != "implicit" and config.solver.rig_loads == "object"
        self._force_object = ForceObject(self._evaluate_loads) if one_object else None
        self._kernel = rig_kernel.rig_evaluate
        self.system = build_system(config, p, self.equilibrium, self)
        self.mbs = self.system.mbs
        self.sensors = Sensors(config.disturbances.noise, sample_time, 2, devices=config.devices)
        self.drives = RigDrives.of(config.devices, config.rig, sample_time, 2)  # None: ideal
        self._settings = solver_settings(config.solver)
        self._ws_ref = np.array([self.equilibrium.positions[n] for n in WHEELSET_NAMES])
        # its constant inputs
        self._index = np.array([*self.system.wheelset_ode2, *self.system.roller_ode2], dtype=np.int64)
        self._object = object_arguments(self.system, self.equilibrium, self._force_object is not None)
        if self._force_object is not None:
            self._force_object.bind(self._object[-1])
        unbalance = [float(imb.unbalance[:, c].sum()) for imb in p.roller_imbalance for c in (0, 2)]
        self._rig = np.array(
            [*self._ws_ref.ravel(), p.roller_inertia, p.gravity, p.roller_weight[2], *unbalance]
        )
        self._buffers = self._pack_buffers()
        self._state_views = state_views(self.mbs)
        self._outputs_of: int | None = None  # the step count of the state an outside evaluation holds
        self._reuse_contact = False
        self._last_state: tuple[np.ndarray, np.ndarray] | None = None
        self._pre_step_hook: Callable[[float], None] | None = None
        self._step: float | None = None  # the fixed step of the running advance [s]
        self._failure: tuple[float, str] | None = None
        self._stop = False
        self.steps = 0
        self.time = 0.0
        # the outputs of the initial state now: the first measure() finds them, and the compiled
        # kernels' first calls (numba loading them from its cache, ~20 ms) are paid by the build,
        # not by the first HIL period; from then on they are called without type dispatch
        self._evaluate_current()
        self._kernel = entry_point(rig_kernel.rig_evaluate)
        self.contact.calls, self.contact.seconds = 0, 0.0  # contact_share counts from here

    # ---------------------------------------------------------------------------------- ports
    @property
    def radius_ratios(self) -> list[float]:
        """Roller-to-wheel rolling-radius ratio ``R_c / r_c`` of each wheelset-roller pair at the
        centred static contact (:class:`rollerrig.rig_model.exudyn_rig.equilibrium.Equilibrium`): the rig's
        calibration, ``w_wheel = -R_c / r_c w_roller`` in pure rolling."""
        return [float(k) for k in self.equilibrium.radius_ratio]

    def measure(self) -> RigMeasurements:
        """What the rig's sensors give now: roller speeds w_rm [rad/s], roller angles [rad] and
        the support forces T_mis [N] of the current state, with the measurement noise."""
        self._evaluate_current()
        st = self._state
        return self.sensors.read(
            self.time,
            st[:, rig_kernel.STATE_ROLLER_SPEED],
            st[:, rig_kernel.STATE_ROLLER_ANGLE],
            self._support[:, 0],
        )

    def prepared(self) -> bool:
        """Nothing to do ahead of need (:meth:`prepare`)."""
        return self.sensors.prepared

    def prepare(self) -> bool:
        """Work done ahead of need, when the caller has time (:meth:`.Sensors.prepare`: a noise
        block); True if something was done."""
        return self.sensors.prepare()

    def apply(self, roller_torques_scaled: Sequence[float], motor_torques_scaled: Sequence[float]) -> None:
        """Hold these roller torques (about +y) and bogie motor torques (about each axle) [N m], once
        a HIL period (realistic devices: what the drives of :attr:`drives` deliver)."""
        t = self._torques
        t[0], t[1] = float(motor_torques_scaled[0]), float(motor_torques_scaled[1])
        t[2], t[3] = float(roller_torques_scaled[0]), float(roller_torques_scaled[1])
        if self.drives is not None:  # the torques the drives deliver over the coming HIL period
            self._evaluate_current()
            angle, spin = self._state[:, rig_kernel.STATE_ROLLER_ANGLE], self._state[:, rig_kernel.STATE_SPIN]
            t[2:], t[:2] = self.drives.step(t[2:], t[:2], angle, spin)

    def advance(self, t_end: float, pre_step: Callable[[float], None] | None = None) -> None:
        """Integrate from :attr:`time` to ``t_end`` [s], calling ``pre_step(t)`` once before each
        solver step with the state time ``t`` (Exudyn's preStep; torques set there act during
        that step). Raises :class:`RigSimulationError`; :meth:`stop` ends it early."""
        if self._failure is not None:
            raise RigSimulationError(*self._failure)
        span = t_end - self.time
        if span <= 1e-12:
            return
        self._pre_step_hook = pre_step
        self._stop = False
        self._state_views = state_views(self.mbs)
        ti = self._settings.timeIntegration
        ti.startTime = self.time
        ti.endTime = t_end
        ti.numberOfSteps = max(1, round(span / self.config.solver.step))
        self._step = None if self.config.solver.kind == "variable" else span / ti.numberOfSteps
        if self._force_object is not None:
            self._force_object.expect_allocations(ti.numberOfSteps)
        try:
            ok = self.mbs.SolveDynamic(
                self._settings, solverType=SOLVERS[self.config.solver.kind], updateInitialValues=True
            )
        except Exception as exc:  # noqa: BLE001 - Exudyn raises on Newton/step failure
            self.time = self.mbs.systemData.GetTime()
            self._fail(f"Exudyn solver failed ({exc}); step {self.config.solver.step} s too large?")
            raise RigSimulationError(*self._failure) from exc
        finally:
            self._pre_step_hook = None
            self.steps += 1  # the end state is a new state
            self._outputs_of = self._last_state = None
        self.time = self.mbs.systemData.GetTime()
        self._check_health()
        if self._failure is not None:
            raise RigSimulationError(*self._failure)
        if not ok and not self._stop:
            self._fail(f"Exudyn solver did not reach t = {t_end} (step {self.config.solver.step} s)")
            raise RigSimulationError(*self._failure)

    def stop(self) -> None:
        """End a running :meth:`advance` after the solver step in progress (thread-safe); a
        later :meth:`advance` goes on from there."""
        self._stop = True

    # ------------------------------------------------------------- evaluation of the state
    def _evaluate(self, q: np.ndarray, v: np.ndarray, compute_contact: bool = True) -> None:
        """Everything of state ``(q, v)`` into the output buffers (:mod:`.kernel`, this package's)."""
        start = time.perf_counter()
        status = self._kernel(q, v, compute_contact, self._buffers)
        if status == pairs_kernel.RIG_CAPACITY:  # more contacts in a pair than the rows hold: grow
            self._values = np.zeros((len(PAIRS), 2 * int(self._count.max()), force_kernel.N_WRENCH_OUT))
            self._buffers = self._pack_buffers()
            status = self._kernel(q, v, compute_contact, self._buffers)  # rows for all of them now
        if compute_contact:
            self.contact.calls += 1
            self.contact.seconds += time.perf_counter() - start
        if self._health[0] == 0.0:
            self._fail("state is not finite (diverged); reduce the step size")
        elif status != pairs_kernel.RIG_OK:
            self._fail(
                "contact model: a contact lies outside the force model (curvature sums of a line contact)"
            )
        if self._failure is not None:
            self._loads[:] = 0.0
            self._object[-1][:] = 0.0  # the force object's generalized forces

    def _pack_buffers(self) -> EvaluationBuffers | SimpleNamespace:
        """The evaluation's arrays but the state, as one object (:mod:`.evaluation_buffers`)."""
        return evaluation_buffers(
            index=self._index, rig=self._rig, torques=self._torques, contact=self.contact.kernel_args,
            state=self._state, rotation=self._rotation, body=self._body, pairs=self._pairs, count=self._count,
            values=self._values, loads=self._loads, support=self._support, health=self._health,
            force_object=self._object,
        )  # fmt: skip

    def _current(self) -> tuple[np.ndarray, np.ndarray]:
        """The current ODE2 coordinates and velocities (:func:`state_views`: copy what is kept)."""
        return self._state_views

    def _evaluate_current(self) -> None:
        """The outputs of the current state outside the solver's load evaluations (sensors,
        truth), computed once per state."""
        if self._outputs_of != self.steps:
            self._evaluate(*self._current())
            self._outputs_of = self.steps
            self._last_state = None

    # ------------------------------------------------------------- Exudyn loads and hooks
    def load_functions(self) -> RigLoadFunctions:
        """The seven load user functions (:func:`.builder.view_load_functions`, this package's): the
        first evaluates every load of the state, all return views of :attr:`_loads`."""
        return view_load_functions(self._evaluate_loads, self._loads, self._fused_loads)

    def force_function(self) -> ForceObject | None:
        """The force user function of the one force object (``solver.rig_loads = "object"`` with
        an explicit solver, :mod:`.force_object`), else None (the seven load functions)."""
        return self._force_object

    def _evaluate_loads(self) -> None:
        """Every load of the configuration Exudyn evaluates now (see :meth:`load_functions`), and
        the force object's generalized forces."""
        q, v = self._current()
        if not self._fused_loads:  # loads evaluated one by one (numerical load Jacobians)
            last = self._last_state
            if last is not None and np.array_equal(q, last[0]) and np.array_equal(v, last[1]):
                return
            self._last_state = (q.copy(), v.copy())
        self._evaluate(q, v, compute_contact=not self._reuse_contact)
        self._reuse_contact = False
        self._outputs_of = None

    def _fail(self, cause: str) -> None:
        if self._failure is None:
            self._failure = (self.mbs.systemData.GetTime(), cause)

    def pre_step(self, mbs: exu.MainSystem, t_end: float) -> bool:
        """Exudyn preStep, the one step hook: ``t_end`` is the end time of the step about to be
        taken, the state is at its start ``t_end - h``. A new state: the divergence guard on the
        previous step's last evaluation (:meth:`_check_health`), then the advance's hook with the
        state time. (No postStep hook: each Python hook costs Exudyn about 5 us per call.)"""
        self.steps += 1
        self._outputs_of = self._last_state = None
        if self._stop or not self._check_health():
            return False
        h = self._step if self._step is not None else mbs.sys["dynamicSolver"].it.currentStepSize
        self.time = t_end - h
        if self._pre_step_hook is not None:
            try:
                self._pre_step_hook(self.time)
            except Exception as exc:  # noqa: BLE001 - reported as RigSimulationError
                self._fail(f"pre-step hook raised {type(exc).__name__}: {exc}")
        # RK44's first stage is this start state: reuse the contact the hook's sensors evaluated
        self._reuse_contact = (
            self._fused_loads and self.config.solver.kind == "explicit" and self._outputs_of is not None
        )
        return self._failure is None and not self._stop

    def _check_health(self) -> bool:
        """The divergence guard (:func:`divergence`) on the state of the last evaluation (a
        non-finite state fails in :meth:`_evaluate` already); False once failed."""
        cause = divergence(self.config.solver, self._health)
        if cause is not None:
            self._fail(cause)
        return self._failure is None

    # ---------------------------------------------------------------------------- truth
    def support_forces(self) -> np.ndarray:
        """Reaction (2, 3) [N] of each roller support on its roller, current state."""
        self._evaluate_current()
        return self._support.copy()

    def wheelset_truth(self) -> tuple[list[float], list[float], list[float]]:
        """Ground truth per wheelset: spin speeds [rad/s], lateral displacements ``Gy`` [m,
        scaled] and the imbalance force (NaN: in 3D it is not separable from the rest)."""
        self._evaluate_current()
        st = self._state
        spin = st[:, rig_kernel.STATE_SPIN].tolist()
        return spin, st[:, rig_kernel.STATE_POSITION + 1].tolist(), [math.nan, math.nan]

    def device_truth(self) -> tuple[list[float], list[float], list[float], list[float]]:
        """:meth:`rollerrig.hardware.Hardware.device_truth` (after the tick's ``measure`` and ``apply``):
        the torques the drives hold over the coming period [N m, scaled], true and measured roller speeds."""
        measured, t = self.measure().roller_speed, self._torques  # measure: the state evaluated
        speed = self._state[:, rig_kernel.STATE_ROLLER_SPEED].tolist()
        return t[2:].tolist(), t[:2].tolist(), speed, list(measured)

    def wheelset_kinematics(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """Axle centre positions (2, 3) [m], rotations (2, 3, 3), velocities (2, 3) [m/s] and
        global angular velocities (2, 3) [rad/s] of both wheelsets, as the loads see them."""
        self._evaluate_current()
        st = self._state
        k = rig_kernel
        return (
            st[:, k.STATE_POSITION : k.STATE_POSITION + 3].copy(),
            self._rotation.copy(),
            st[:, k.STATE_VELOCITY : k.STATE_VELOCITY + 3].copy(),
            st[:, k.STATE_OMEGA : k.STATE_OMEGA + 3].copy(),
        )

    def truth(self) -> RigTruth:
        """Ground truth of the current state (see :class:`rollerrig.rig_model.sensors.RigTruth`)."""
        wheel_speed, gy, _ = self.wheelset_truth()
        return RigTruth(
            time=self.time,
            wheel_speed=np.array(wheel_speed),
            roller_speed=self._state[:, rig_kernel.STATE_ROLLER_SPEED].copy(),
            motor_torque=self._torques[:2].copy(),
            roller_torque=self._torques[2:].copy(),
            lateral_displacement=np.array(gy),
            yaw=np.array([math.atan2(-r[0, 1], r[1, 1]) for r in self._rotation]),  # of the axle
            support_force=self._support.copy(),
            **self.contact_result().per_wheel(),
        )

    @property
    def contact_share(self) -> tuple[int, float]:
        """(number of contact evaluations, seconds spent in them) since the model was built
        (the build's evaluation of the initial state not included)."""
        return self.contact.calls, self.contact.seconds


def divergence(limits: SolverConfig, health: np.ndarray) -> str | None:
    """Why the state of an evaluation with this ``health``
    (:func:`rollerrig.rig_model.exudyn_rig.kernel.rig_evaluate`'s: finite, max |v|, max |Gy|) diverges: a
    lateral displacement or a velocity beyond the solver config's limits; None if it does not."""
    _, speed, gy = health.tolist()  # floats: cheaper to compare than numpy scalars
    if gy > limits.max_lateral_displacement:
        return (
            f"wheelset lateral displacement {gy:.4g} m exceeds "
            f"{limits.max_lateral_displacement} m (diverging run?)"
        )
    if speed > limits.max_speed:
        return (
            f"a velocity coordinate reached {speed:.4g} (limit {limits.max_speed}); "
            "diverging, reduce the step size"
        )
    return None
