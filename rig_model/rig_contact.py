"""The four wheel-roller pairs of the rig, evaluated together (paper section 3.1.2).

Glue between the rig's body states and the contact model: for each wheel it builds the frames of
:func:`rig_model.contact.detect_contacts` and the motions of
:func:`rig_model.contact_forces.pair_wrench`, then sums the wheel wrenches per wheelset (about the
axle centre) and per roller (about its axis). No Exudyn here: plain numpy in, numpy out.

Frames (global: x forward, y left, z up; the roller frames are parallel to it):

* roller band frame: origin on the roller axis at the band centre ``(x_i, +-band, z_axis)``;
  the roller spin does not change the band surface, so this frame does not turn with it.
* wheel frame: origin at the nominal rolling circle centre ``c + A (0, +-s, 0)`` (``c`` axle
  centre, ``A`` wheelset rotation, ``s`` half tape-circle spacing), ``y`` along the axle
  ``A e_y``, ``x`` horizontal (``e_y x e_z`` normalised) so the spin angle is removed: eq. (1)
  parametrises the lower half of the wheel in this frame. ``R`` (eq. 2) has these axes as columns.

The rig is mirror-symmetric about ``y = 0``: the right wheel and the right running band use the
mirror images (``rig_model.profiles.Mirrored``) of the left ones.

Backends: ``"pairs"`` builds the frames here and calls ``detect_contacts`` and ``pair_wrench``
pair by pair (Python objects per contact); ``"fused"`` evaluates all four pairs in one compiled
call (:func:`rig_model.contact_kernel.rig_pairs`: the same frames and the same detection and force
kernels, in the same order, so the same loads; ``tests/test_rig_contact_kernel.py``) into flat
arrays (~80 us per evaluation of the four pairs against ~410 us pair by pair), and builds the
:class:`PairWrench` objects of :attr:`RigContactResult.pairs` only when they are read (truth and
sensor outputs, not the solver's loads); ``"auto"`` (default) is ``"fused"`` when numba is
importable and all four profiles expose ``kernel_data()``. A fused evaluation whose data the
compiled force kernel rejects is repeated by the ``"pairs"`` path, which raises the reference
error. Timings: ``benchmarks/rig.py``.
"""

from __future__ import annotations

import math
import time
from typing import Literal

import numpy as np

from rig_model.config import MaterialConfig
from rig_model.contact import ContactDetector, detect_contacts
from rig_model.contact_forces import (
    DEFAULT_MIN_ROLLING_SPEED,
    BodyMotion,
    ContactWrench,
    PairWrench,
    pair_wrench,
)
from rig_model.hertz import MIN_CURVATURE_RATIO, effective_modulus

#: pair order used everywhere: (wheelset index, side) with side +1 = left (+y)
PAIRS: tuple[tuple[int, int], ...] = ((0, 1), (0, -1), (1, 1), (1, -1))
PAIR_NAMES: tuple[str, ...] = ("front_left", "front_right", "rear_left", "rear_right")

#: Implementation of :meth:`RigContact.evaluate`: see the module docstring.
Backend = Literal["auto", "fused", "pairs"]
BACKENDS = ("auto", "fused", "pairs")

#: Contacts per pair that a fused evaluation holds at first (grown when a pair has more).
INITIAL_CONTACT_CAPACITY = 4

_STATE_NAMES = ("position", "rotation", "velocity", "angular_velocity", "roller_speed")
_STATE_SHAPES = ((2, 3), (2, 3, 3), (2, 3), (2, 3), (2,))


def cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """``a x b`` of two 3-vectors (np.cross costs ~50x more for single vectors)."""
    a0, a1, a2 = a.tolist()
    b0, b1, b2 = b.tolist()
    return np.array((a1 * b2 - a2 * b1, a2 * b0 - a0 * b2, a0 * b1 - a1 * b0))


def wheel_frame_rotation(rotation: np.ndarray) -> np.ndarray:
    """Rotation wheel frame -> roller frame without the spin: columns ``(e_x, e_y, e_z)`` with
    ``e_y`` the axle direction and ``e_x = e_y x e_z(global)`` normalised (horizontal)."""
    yx, yy, yz = rotation[:, 1].tolist()
    norm = math.hypot(yy, yx)
    xx, xy = yy / norm, -yx / norm  # e_x = (yy, -yx, 0) / norm
    # e_z = e_x x e_y
    return np.array(
        (
            (xx, yx, xy * yz),
            (xy, yy, -xx * yz),
            (0.0, yz, xx * yy - xy * yx),
        )
    )


class RigContactResult:
    """All contact loads of one evaluation (global frame).

    ``wheelset_force`` (2, 3) [N] and ``wheelset_torque`` (2, 3) [N m] about the axle centre;
    ``roller_torque`` (2,) [N m] about +y; ``roller_force`` (2, 3) [N] contact force on each roller;
    ``pairs``: the four :class:`PairWrench` in :data:`PAIRS` order (empty contact list = lifted).

    A fused evaluation gives instead of ``pairs`` its flat arrays (:meth:`from_arrays`):
    ``pair_loads`` (4, 9) the force on the wheel, the moment on the wheel and the moment on the
    roller of each pair (columns ``contact_kernel.PAIR_*``), ``contact_count`` (4,) and
    ``contact_values`` (4, capacity, ``contact_kernel.N_WRENCH_OUT``) the rows of
    ``contact_kernel.wrench`` by ``y_w`` (normal and tangential forces, creepages, point, ...);
    ``pairs`` is then built from them on first access. The arrays are None for a result made
    from ``pairs``. Read-only by convention (as the frozen dataclass it replaces).
    """

    __slots__ = (
        "wheelset_force",
        "wheelset_torque",
        "roller_torque",
        "roller_force",
        "pair_loads",
        "contact_count",
        "contact_values",
        "_pairs",
    )

    def __init__(
        self,
        wheelset_force: np.ndarray,
        wheelset_torque: np.ndarray,
        roller_torque: np.ndarray,
        roller_force: np.ndarray,
        pairs: tuple[PairWrench, ...],
    ) -> None:
        self.wheelset_force = wheelset_force
        self.wheelset_torque = wheelset_torque
        self.roller_torque = roller_torque
        self.roller_force = roller_force
        self.pair_loads: np.ndarray | None = None
        self.contact_count: np.ndarray | None = None
        self.contact_values: np.ndarray | None = None
        self._pairs: tuple[PairWrench, ...] | None = pairs

    @classmethod
    def from_arrays(
        cls,
        body: np.ndarray,
        pair_loads: np.ndarray,
        contact_count: np.ndarray,
        contact_values: np.ndarray,
    ) -> RigContactResult:
        """Result of a fused evaluation: ``body`` (2, 10) as ``contact_kernel.rig_pairs`` fills it
        (per row the wheelset force and moment, the roller force and torque) and the per-pair
        and per-contact arrays (class docstring)."""
        result = cls(body[:, 0:3], body[:, 3:6], body[:, 9], body[:, 6:9], ())
        result.pair_loads = pair_loads
        result.contact_count = contact_count
        result.contact_values = contact_values
        result._pairs = None
        return result

    @property
    def pairs(self) -> tuple[PairWrench, ...]:
        """The four :class:`PairWrench` in :data:`PAIRS` order (see the class docstring)."""
        if self._pairs is None:
            self._pairs = tuple(self._pair(k) for k in range(len(PAIRS)))
        return self._pairs

    def _pair(self, k: int) -> PairWrench:
        """:class:`PairWrench` ``k`` from the flat arrays (the objects ``pair_wrench`` makes,
        as ``contact_forces._kernel_wrench`` fills them from a kernel row)."""
        loads, rows = self.pair_loads[k], self.contact_values[k, : self.contact_count[k]]
        contacts = tuple(
            ContactWrench(row[0:3], row[3:6], row[6:9], *v[9:18], row[18:21])
            for row, v in zip(rows, rows.tolist(), strict=True)
        )
        return PairWrench(loads[0:3], loads[3:6], loads[6:9], contacts)


class RigContact:
    """Evaluates the four wheel-roller pairs for given body states.

    Parameters: the left and right wheel profiles and the left and right roller band profiles
    (objects of :mod:`rig_model.profiles`), the material, friction ``mu``, contact damping [N s/m],
    ``wheel_half_spacing`` s [m], ``band_half_spacing`` [m] and ``roller_axes`` (2, 3): the point of
    each roller axis at y = 0 [m]; ``backend`` (module docstring; :attr:`backend` is the one in
    use, and may be set to ``"pairs"`` later, e.g. by a benchmark). ``calls`` and ``seconds``
    accumulate the number of evaluations and the wall time spent in the contact model (for
    benchmarks).
    """

    def __init__(
        self,
        wheel_left: object,
        wheel_right: object,
        roller_left: object,
        roller_right: object,
        material: MaterialConfig,
        mu: float,
        damping: float,
        wheel_half_spacing: float,
        band_half_spacing: float,
        roller_axes: np.ndarray,
        backend: Backend = "auto",
    ) -> None:
        if backend not in BACKENDS:
            raise ValueError(f"RigContact: backend must be one of {BACKENDS}, got {backend!r}")
        self.wheel = {1: wheel_left, -1: wheel_right}
        self.roller = {1: roller_left, -1: roller_right}
        self.material = material
        self.mu = mu
        self.damping = damping
        self.wheel_offset = {side: np.array([0.0, side * wheel_half_spacing, 0.0]) for side in (1, -1)}
        self.band_origin = {
            (i, side): np.asarray(roller_axes[i], dtype=float)
            + np.array([0.0, side * band_half_spacing, 0.0])
            for i in (0, 1)
            for side in (1, -1)
        }
        self.calls = 0
        self.seconds = 0.0
        self.backend: Literal["fused", "pairs"] = "pairs"
        if backend != "pairs":
            self._setup_fused(wheel_half_spacing, backend == "fused")

    def _setup_fused(self, wheel_half_spacing: float, required: bool) -> None:
        """Pack the profiles, grids, roller tables and parameters for ``rig_pairs``; without numba
        or kernel data: a ValueError if ``required``, else the ``"pairs"`` path stays."""
        try:
            from rig_model import contact_kernel
        except ImportError as exc:
            if required:
                raise ValueError(f"RigContact: backend 'fused' needs numba ({exc})") from exc
            return
        detectors = []
        for side in (1, -1):
            detector = ContactDetector(self.wheel[side], self.roller[side], backend="auto")
            if detector.backend != "numba":
                if required:
                    raise ValueError(
                        "RigContact: backend 'fused' needs kernel_data() of the wheel and roller "
                        f"profiles ({type(self.wheel[side]).__name__}, {type(self.roller[side]).__name__})"
                    )
                return
            detectors.append(detector._kernel_args)  # (wheel, roller, grid, pieces), same defaults
        nu = self.material.poisson_ratio
        params = (
            wheel_half_spacing, self.mu, self.damping, DEFAULT_MIN_ROLLING_SPEED,
            effective_modulus(self.material.youngs_modulus, nu), self.material.shear_modulus, nu,
            MIN_CURVATURE_RATIO, 0.0,
        )  # fmt: skip
        self._kernel = contact_kernel
        self._fused_args = (
            *(tuple(d[j] for d in detectors) for j in range(4)),
            np.ascontiguousarray([self.band_origin[pair] for pair in PAIRS], dtype=float),
            np.array(params, dtype=float),
            contact_kernel.force_tables(),
        )
        self._capacity = INITIAL_CONTACT_CAPACITY
        self.backend = "fused"

    def evaluate(
        self,
        position: np.ndarray,
        rotation: np.ndarray,
        velocity: np.ndarray,
        angular_velocity: np.ndarray,
        roller_speed: np.ndarray,
    ) -> RigContactResult:
        """Contact loads for wheelset axle centres ``position`` (2, 3), rotations ``rotation``
        (2, 3, 3), velocities (2, 3), global angular velocities (2, 3) and roller spin speeds
        ``roller_speed`` (2,) [rad/s about +y]."""
        start = time.perf_counter()
        result = None
        if self.backend == "fused":
            result = self._evaluate_fused(position, rotation, velocity, angular_velocity, roller_speed)
        if result is None:
            result = self._evaluate_pairs(position, rotation, velocity, angular_velocity, roller_speed)
        self.calls += 1
        self.seconds += time.perf_counter() - start
        return result

    def _evaluate_fused(
        self,
        position: np.ndarray,
        rotation: np.ndarray,
        velocity: np.ndarray,
        angular_velocity: np.ndarray,
        roller_speed: np.ndarray,
    ) -> RigContactResult | None:
        """:meth:`evaluate` by ``contact_kernel.rig_pairs``; None when its force kernel rejects
        the data (the ``"pairs"`` path then raises the reference error)."""
        k = self._kernel
        states = (
            np.asarray(position, dtype=float),
            np.asarray(rotation, dtype=float),
            np.asarray(velocity, dtype=float),
            np.asarray(angular_velocity, dtype=float),
            np.asarray(roller_speed, dtype=float),
        )
        if tuple(a.shape for a in states) != _STATE_SHAPES:
            for name, a, shape in zip(_STATE_NAMES, states, _STATE_SHAPES, strict=True):
                if a.shape != shape:
                    raise ValueError(f"RigContact.evaluate: {name} must have shape {shape}, got {a.shape}")
        while True:
            body = np.empty((2, k.N_BODY_COLS))
            pair_loads = np.empty((len(PAIRS), k.N_PAIR_COLS))
            count = np.empty(len(PAIRS), dtype=np.int64)
            values = np.empty((len(PAIRS), self._capacity, k.N_WRENCH_OUT))
            status = k.rig_pairs(*states, *self._fused_args, body, pair_loads, count, values)
            if status != k.RIG_CAPACITY:
                break
            self._capacity = 2 * int(count.max())
        if status != k.RIG_OK:
            return None
        return RigContactResult.from_arrays(body, pair_loads, count, values)

    def _evaluate_pairs(
        self,
        position: np.ndarray,
        rotation: np.ndarray,
        velocity: np.ndarray,
        angular_velocity: np.ndarray,
        roller_speed: np.ndarray,
    ) -> RigContactResult:
        """:meth:`evaluate` pair by pair with ``detect_contacts`` and ``pair_wrench``."""
        ws_force = np.zeros((2, 3))
        ws_torque = np.zeros((2, 3))
        roller_torque = np.zeros(2)
        roller_force = np.zeros((2, 3))
        pairs = []
        for i, side in PAIRS:
            rot = rotation[i]
            r_wheel = wheel_frame_rotation(rot)
            lever = rot @ self.wheel_offset[side]
            band = self.band_origin[(i, side)]
            origin = position[i] + lever - band
            omega = angular_velocity[i]
            wheel_motion = BodyMotion(origin, velocity[i] + cross(omega, lever), omega)
            roller_motion = BodyMotion(np.zeros(3), np.zeros(3), np.array([0.0, roller_speed[i], 0.0]))
            contacts = detect_contacts(self.wheel[side], self.roller[side], r_wheel, origin)
            pair = pair_wrench(contacts, wheel_motion, roller_motion, self.material, self.mu, self.damping)
            pairs.append(pair)
            ws_force[i] += pair.force_on_wheel
            ws_torque[i] += pair.moment_on_wheel + cross(lever, pair.force_on_wheel)
            roller_torque[i] += pair.moment_on_roller[1]
            roller_force[i] -= pair.force_on_wheel
        return RigContactResult(ws_force, ws_torque, roller_torque, roller_force, tuple(pairs))
