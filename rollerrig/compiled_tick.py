"""The HIL tick compiled: the blocks' plain step functions in one numba kernel per period.

The maths of every block is written once, in :mod:`rollerrig.hil_blocks`, as module-level
plain functions on floats and float64 arrays (``wheelset_step``, ``estimator_measure``,
``antiskid_step``, ``controller_step``, ``train_step``, ``sos_bank_tick``,
``canceller_channel`` ...); the block classes own the arrays and call them (the interpreted
face, :meth:`rollerrig.hil_blocks.diagram.HilDiagram.tick`). This module registers those same
function objects with numba (``numba.extending.register_jitable``: nopython code that calls
one compiles its source) and wires them in :func:`_tick`, the diagram's data flow of
:mod:`rollerrig.hil_blocks.diagram` in one ``@njit`` function on the blocks' arrays. The blocks
keep owning their state: :class:`CompiledTick` stacks the state of the four wheelsets into one
array per block and gives each block a row of it (a view), so ``reset``, the live changes and
the classes' accessors act on the state the kernel advances.

What runs outside the kernel, in Python, each tick: ``rig.measure`` and ``rig.apply`` (the rig
side), the virtual rail (:class:`rollerrig.hil_blocks.rail_adhesion.RailAdhesion`: patches,
gradient and the recovery cells are configuration lookups; it takes the carbody position and
the powers of the previous tick only, so it may run before the kernel), the torque demand and
the brake demand (any demand block, an FMU's too, are functions of ``t``).

:func:`compiled_tick_for` tells why a diagram cannot be compiled (``None`` when it can):
anti-skids, controllers or WSPs that are not the built-in blocks (FMU blocks, user blocks). The simulation
(:mod:`rollerrig.simulation`) then ticks the interpreted diagram and records the reason
(:attr:`rollerrig.simulation.HilSimulation.tick_fallback`).

Agreement: the kernel computes the same IEEE operations in the same order as the classes
(no ``fastmath``); ``tests/test_compiled_tick.py`` compares every recorded signal of whole runs
bit for bit. Errors: a non-finite measurement makes the kernel return a non-zero status before
it changes any state, and the interpreted estimator then raises
its own error.

Numba caches the kernel under a stamp of this file only (:mod:`rollerrig.rig_model.kernel_cache`):
:func:`flush_stale` fingerprints the modules of its plain functions and of the constants it
compiles in (:data:`BLOCK_MODULES`), so an edit of a block's maths recompiles it.
"""

from __future__ import annotations

import bisect
import math
import sys
from collections.abc import Sequence
from pathlib import Path

import numpy as np
from numba import njit
from numba.extending import overload, register_jitable

from rollerrig.hil_blocks import diagram as diagram_module
from rollerrig.hil_blocks.adhesion import adhesion_envelope, adhesion_mu_and_slope
from rollerrig.hil_blocks.antiskid import AntiSkid, antiskid_step
from rollerrig.hil_blocks.brake import APPLY, cylinder_step, cylinder_torque
from rollerrig.hil_blocks.controller import Controller, controller_linear_term, controller_step
from rollerrig.hil_blocks.diagram import OMEGA_STICK, PER_WHEELSET, ROW_LENGTH, HilDiagram, at_standstill
from rollerrig.hil_blocks.estimator import estimator_measure, estimator_torque
from rollerrig.hil_blocks.inertia_identifier import identifier_bandpass, identifier_step
from rollerrig.hil_blocks.multistate_filter import (
    MultiStateFilter,
    bank_channel,
    select_band,
    sos_bank_tick,
)
from rollerrig.hil_blocks.synchronous_canceller import SynchronousCanceller, canceller_channel
from rollerrig.hil_blocks.virtual_train import davis_force, train_step
from rollerrig.hil_blocks.wheelset import wheelset_step
from rollerrig.hil_blocks.wsp import Wsp, wsp_probe_step, wsp_reset_probe, wsp_step
from rollerrig.rig_model.base import vehicle as vehicle_module
from rollerrig.rig_model.base.vehicle import N_WHEELSETS
from rollerrig.rig_model.kernel_cache import entry_point, flush_stale

#: The plain functions of the tick's blocks (and the helpers they call), made callable from
#: nopython code: ``register_jitable`` registers an overload of the function object itself.
PLAIN_FUNCTIONS = (
    adhesion_mu_and_slope,
    adhesion_envelope,
    wheelset_step,
    estimator_measure,
    estimator_torque,
    identifier_bandpass,
    identifier_step,
    sos_bank_tick,
    select_band,
    bank_channel,
    canceller_channel,
    davis_force,
    train_step,
    antiskid_step,
    controller_linear_term,
    controller_step,
    wsp_reset_probe,
    wsp_probe_step,
    wsp_step,
    cylinder_torque,
    cylinder_step,
)
for _fn in PLAIN_FUNCTIONS:
    register_jitable(_fn)

#: The modules whose sources stamp the kernel's cache: those of its plain functions, and those of
#: the constants it compiles in (the diagram's ``OMEGA_STICK`` and signal list, the vehicle's
#: ``N_WHEELSETS``).
BLOCK_MODULES = tuple(
    dict.fromkeys([*(sys.modules[fn.__module__] for fn in PLAIN_FUNCTIONS), diagram_module, vehicle_module])
)


@overload(bisect.bisect_right)
def _bisect_right(a, x):  # noqa: ANN001, ANN202 (numba's overload protocol)
    """``bisect.bisect_right`` for nopython code (numba has none): the insertion point after any
    entries equal to ``x`` of the sorted ``a``, the same binary search as CPython's."""

    def impl(a, x):  # noqa: ANN001, ANN202
        lo, hi = 0, len(a)
        while lo < hi:
            mid = (lo + hi) // 2
            if x < a[mid]:
                hi = mid
            else:
                lo = mid + 1
        return lo

    return impl


# the kernel writes each wheelset's signals in the order of PER_WHEELSET (tests/test_compiled_tick.py
# compares every recorded column with the interpreted tick's)
_N_SIGNALS = len(PER_WHEELSET)
_TRAIN_AT = 2 + _N_SIGNALS * N_WHEELSETS
BANK, CANCELLER = 0, 1
"""The kernel's filter kinds."""
OK, BAD_MEASUREMENT = 0, 1
"""The kernel's statuses."""


@njit(cache=True)
def _tick(  # noqa: PLR0913, PLR0915 (the diagram's wiring, one argument per array)
    t,
    demand,
    pressure_demand,
    grade,
    meas,
    mu,
    consts,
    delays,
    est_params,
    est_state,
    id_params,
    id_state,
    filter_kind,
    bank_enabled,
    bank,
    edges,
    canc_params,
    rotors,
    n_rotors,
    canc_x,
    canc_rate,
    ws_params,
    laws,
    ws_state,
    train_matrix,
    train_zf,
    train_out,
    train_params,
    as_params,
    as_state,
    ctl_params,
    wsp_params,
    wsp_state,
    cyl_params,
    cyl_state,
    row,
    torques,
):
    """One tick of :meth:`rollerrig.hil_blocks.diagram.HilDiagram.tick` on the blocks' arrays
    (module docstring); ``torques`` receives the roller torques (row 0) and the motor torques
    (row 1) [N m, scaled]. Returns the status (``OK``, ``BAD_MEASUREMENT``)."""
    n = meas.shape[1]
    for i in range(n):
        if not (math.isfinite(meas[0, i]) and math.isfinite(meas[2, i]) and math.isfinite(meas[1, i])):
            return BAD_MEASUREMENT
    r, phi_t, use_estimate, idle_brake_torque = consts[0], consts[1], consts[2] != 0.0, consts[3]
    braking_system, braking, identified = consts[4] != 0.0, pressure_demand > 0.0, consts[5] != 0.0
    w_hat = np.empty(n)
    torque_estimate = np.empty(n)
    t_hat = np.empty(n)
    for i in range(n):
        w, dw, t_hat[i], tangential_torque = estimator_measure(
            est_params[i], est_state[i], meas[0, i], meas[2, i]
        )
        w_hat[i] = w
        if identified:
            inertia = identifier_step(id_params[i], id_state[i], delays[0, i], tangential_torque, dw)
        else:
            inertia = est_params[i, 10]
        torque_estimate[i] = estimator_torque(tangential_torque, inertia, dw)
    filtered = np.empty((n, 5))
    if filter_kind == BANK:
        b0, b1, b2, a1, a2, z1, z2, v, tmp = bank
        n_bands = v.shape[1] // n
        for i in range(n):
            v[0, i * n_bands : (i + 1) * n_bands] = torque_estimate[i]
        sos_bank_tick(b0, b1, b2, a1, a2, z1, z2, v, tmp)
        outputs = v[v.shape[0] - 1]
        for i in range(n):
            c_hat, dist, band = bank_channel(
                edges, outputs, i * n_bands, bank_enabled, torque_estimate[i], w_hat[i]
            )
            filtered[i, 0], filtered[i, 1], filtered[i, 2] = c_hat, dist, band
            filtered[i, 3], filtered[i, 4] = np.nan, np.nan
    else:
        for i in range(n):
            c_hat, dist, amplitude, phase = canceller_channel(
                canc_params,
                rotors[i, : n_rotors[i]],
                canc_x[i],
                canc_rate[i],
                torque_estimate[i],
                w_hat[i],
                meas[1, i],
                delays[0, i],
            )
            filtered[i, 0], filtered[i, 1], filtered[i, 2] = c_hat, dist, -1.0
            filtered[i, 3], filtered[i, 4] = amplitude, phase
    position = train_zf[0]
    forces = np.empty(n)
    for i in range(n):
        laws[i, 0], laws[i, 1] = mu[0, i], mu[1, i]
        limit = adhesion_envelope(laws[i], delays[2, i]) * delays[3, i]
        forces[i] = max(-limit, min(limit, t_hat[i]))
    external = train_step(train_matrix, train_zf, train_out, train_params, forces, grade)
    velocity, acceleration = train_out[1], train_out[2]
    row[0], row[1] = t, demand
    for i in range(n):
        c_hat = filtered[i, 0]
        load = train_out[3 + i]
        omega_ws, t_sim, omega_dot, relative_sliding, _ = wheelset_step(
            ws_params[i], laws[i], ws_state[i], c_hat, velocity, load
        )
        delays[2, i] = relative_sliding
        delays[1, i] = abs(t_sim * (r * omega_ws - velocity))
        c_s, sliding, _, _, _ = antiskid_step(
            as_params[i], as_state[i], demand, omega_ws, omega_dot, velocity, acceleration
        )
        if braking_system:
            valve, v_ref, _, _ = wsp_step(wsp_params[i], wsp_state[i], braking, w_hat)
            pressure, c_brake = cylinder_step(cyl_params[i], cyl_state[i], pressure_demand, valve)
        else:  # what an empty cylinder in apply gives, without the blocks' cost
            valve, v_ref, pressure, c_brake = APPLY, np.nan, 0.0, idle_brake_torque
        if omega_ws < OMEGA_STICK:  # a locked wheel: the friction brake only holds it
            c_brake = max(c_brake, t_sim * r)
        c_motor = c_s + c_brake
        u_roller, _, _, speed_error, _ = controller_step(
            ctl_params[i], c_hat if use_estimate else c_motor, t_sim, omega_ws, w_hat[i], meas[0, i]
        )
        torques[1, i] = c_motor / phi_t
        torques[0, i] = u_roller
        delays[0, i] = c_motor
        delays[3, i] = load
        values = (
            c_motor,
            torque_estimate[i],
            c_hat,
            filtered[i, 1],
            filtered[i, 3],
            filtered[i, 4],
            omega_ws,
            w_hat[i],
            speed_error,
            float(sliding),
            filtered[i, 2],
            load,
            u_roller,
            t_sim,
            t_hat[i],
            relative_sliding,
            mu[0, i],
            pressure,
            c_brake,
            float(valve),
            v_ref,
        )
        k = 2 + i * _N_SIGNALS
        for j in range(_N_SIGNALS):
            row[k + j] = values[j]
    total = 0.0
    for i in range(n):
        total += forces[i]
    mass = train_params[1]
    row[_TRAIN_AT], row[_TRAIN_AT + 1], row[_TRAIN_AT + 2] = velocity, acceleration, position
    row[_TRAIN_AT + 3], row[_TRAIN_AT + 4] = external, (total + external) / mass
    row[_TRAIN_AT + 5] = pressure_demand
    return OK


def compiled_tick_for(diagram: HilDiagram) -> str | None:
    """Why ``diagram`` must tick interpreted, or None when every block has a compiled form."""
    if not all(type(w) is Wsp for w in diagram.wsps):
        return "a WSP is not the built-in block (FMU or user block)"
    if not all(type(a) is AntiSkid for a in diagram.antiskids):
        return "an anti-skid is not the built-in block (FMU or user block)"
    if not all(type(c) is Controller for c in diagram.controllers):
        return "a controller is not the built-in block (FMU or user block)"
    if not isinstance(diagram.filter, (MultiStateFilter, SynchronousCanceller)):
        return f"the filter {type(diagram.filter).__name__} has no compiled form"
    return None


def _share_rows(blocks: Sequence[object], attribute: str) -> np.ndarray:
    """Stack the ``attribute`` arrays of ``blocks`` into one 2-D array and give each block its
    row (a view): the kernel and the block then act on the same state."""
    stacked = np.array([getattr(b, attribute) for b in blocks], dtype=float)
    for b, row in zip(blocks, stacked, strict=True):
        setattr(b, attribute, row)
    return stacked


class CompiledTick:
    """The compiled face of a diagram's tick (module docstring): ``CompiledTick(diagram)(t)``
    does what ``diagram.tick(t)`` does and returns the same row. Raises ``ValueError`` with the
    reason of :func:`compiled_tick_for` when the diagram cannot be compiled."""

    def __init__(self, diagram: HilDiagram) -> None:
        reason = compiled_tick_for(diagram)
        if reason is not None:
            raise ValueError(f"CompiledTick: {reason}")
        flush_stale_kernel()
        d = self.diagram = diagram
        n = N_WHEELSETS
        self._est_params = np.array(
            [np.append(e.params, e.wheelset_inertia_full) for e in d.estimators]
        )  # the nominal inertia appended
        self._est_state = _share_rows(d.estimators, "state")
        identifiers = [e.identifier for e in d.estimators if e.identifier is not None]
        if identifiers:
            self._id_params = np.array([i.params for i in identifiers])
            self._id_state = _share_rows(identifiers, "state")
        else:
            self._id_params = self._id_state = np.zeros((n, 1))
        self._ws_params = np.array([w.params for w in d.wheelsets])
        self._ws_state = _share_rows(d.wheelsets, "state")
        self._laws = _share_rows([w.law for w in d.wheelsets], "params")
        self._as_params = np.array([a.params for a in d.antiskids])
        self._as_state = _share_rows(d.antiskids, "state")
        self._ctl_params = np.array([c.params for c in d.controllers])
        self._wsp_params = np.array([w.params for w in d.wsps])
        self._wsp_state = _share_rows(d.wsps, "state")
        self._cyl_params = np.array([c.params for c in d.cylinders])
        self._cyl_state = _share_rows(d.cylinders, "state")
        flt = d.filter
        empty2 = np.zeros((1, 1))
        if isinstance(flt, MultiStateFilter):
            self._kind = BANK
            b = flt._bank  # noqa: SLF001 (the bank's arrays are the filter's state)
            self._bank = (b.b0, b.b1, b.b2, b.a1, b.a2, b.z1, b.z2, b._v, b._tmp)  # noqa: SLF001
            self._edges = np.array(flt._edges)  # noqa: SLF001
            self._canc = (np.zeros(6), np.zeros((n, 1, 2)), np.zeros(n, dtype=np.int64), empty2, empty2)
        else:
            self._kind = CANCELLER
            self._bank = (empty2,) * 9
            self._edges = np.zeros(2)
            width = max(len(x) for x in flt._x)  # noqa: SLF001
            x = np.zeros((n, width))
            rate = np.zeros((n, width))
            for i in range(n):
                m = len(flt._x[i])  # noqa: SLF001
                x[i, :m], rate[i, :m] = flt._x[i], flt._u[i]  # noqa: SLF001
                flt._x[i], flt._u[i] = x[i, :m], rate[i, :m]  # noqa: SLF001
            rotors = np.zeros((n, 2, 2))
            n_rotors = np.array([len(r) for r in flt._rotors], dtype=np.int64)  # noqa: SLF001
            for i, r in enumerate(flt._rotors):  # noqa: SLF001
                rotors[i, : len(r)] = r
            flt.params = np.array(flt.params)  # shared: set_enabled writes into the kernel's array
            self._canc = (flt.params, rotors, n_rotors, x, rate)
        train = d.train
        self._train = (train._tick_matrix, train._zf, train._buf, np.array(train.params))  # noqa: SLF001
        self._consts = np.array(
            [
                d._radius,  # noqa: SLF001
                d.phi_T,
                float(d._use_estimate),  # noqa: SLF001
                d._idle_brake_torque,  # noqa: SLF001
                float(d._braking_system),  # noqa: SLF001
                float(bool(identifiers)),
            ]
        )
        self._meas = np.zeros((3, n))
        self._mu = np.zeros((2, n))
        self._row = np.zeros(ROW_LENGTH)
        self._torques = np.zeros((2, n))
        # load (or compile) the kernel now, on copies, not in the first period of the run; then
        # call it without numba's type dispatch (the same buffers every tick)
        _tick(0.0, 0.0, 0.0, 0.0, *_copies(self._arguments(d.filter.enabled)))
        self._kernel = entry_point(_tick)

    def _arguments(self, bank_enabled: bool) -> tuple:
        """The kernel's arguments after ``t, demand, pressure_demand, grade``."""
        return (
            self._meas,
            self._mu,
            self._consts,
            self.diagram.delays,
            self._est_params,
            self._est_state,
            self._id_params,
            self._id_state,
            self._kind,
            bank_enabled,
            self._bank,
            self._edges,
            *self._canc,
            self._ws_params,
            self._laws,
            self._ws_state,
            *self._train,
            self._as_params,
            self._as_state,
            self._ctl_params,
            self._wsp_params,
            self._wsp_state,
            self._cyl_params,
            self._cyl_state,
            self._row,
            self._torques,
        )

    def __call__(self, t: float) -> list[float]:
        """One HIL sample at ``t`` [s] (:meth:`rollerrig.hil_blocks.diagram.HilDiagram.tick`)."""
        d = self.diagram
        m = d.rig.measure()
        meas = self._meas
        meas[0], meas[1], meas[2] = m.roller_speed, m.roller_angle, m.support_force
        delays = d.delays
        mu_static, mu_dynamic, grade = d.rail.step_values(d.train.position, delays[1])
        self._mu[0], self._mu[1] = mu_static, mu_dynamic
        demand = d.demand.step_values(t)
        pressure_demand = d.brake_demand.step_values(t)
        status = self._kernel(t, demand, pressure_demand, grade, *self._arguments(d.filter.enabled))
        if status != OK:  # the interpreted blocks raise their own error
            for e, w_rm, force in zip(d.estimators, m.roller_speed, m.support_force, strict=True):
                e.step_values(w_rm, force)
            raise ValueError(f"CompiledTick: status {status} at t = {t}")
        roller, motor = self._torques.tolist()
        d.rig.apply(roller, motor)
        row = self._row.tolist()
        d.at_standstill = at_standstill(d.config, pressure_demand, row[_TRAIN_AT])
        return row


def _copies(arguments: tuple) -> list:
    """``arguments`` with every array (also inside tuples) copied: a call on them changes nothing."""
    return [
        tuple(a.copy() for a in v) if isinstance(v, tuple) else v.copy() if isinstance(v, np.ndarray) else v
        for v in arguments
    ]


def flush_stale_kernel() -> bool:
    """Flush the kernel's numba cache when a block module it compiles changed (module docstring)."""
    return flush_stale(sys.modules[__name__], [Path(m.__file__) for m in BLOCK_MODULES])
