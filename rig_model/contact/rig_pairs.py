"""The four wheel-roller pairs of the rig, evaluated together (paper section 3.1.2).

Glue between the rig's body states and the contact model: for each wheel the frames of the
detection (eqs (1)-(2)) and the motions of the force model, the contacts and their wrenches,
summed per wheelset (about the axle centre) and per roller (about its axis). All of it runs in
one compiled call, :func:`rollerrig.rig_model.contact.kernels.pairs.rig_pairs`; this module packs its constant
data once and gives the result a Python face. No Exudyn here: plain numpy in, numpy out.

Frames (global: x forward, y left, z up; the roller frames are parallel to it):

* roller band frame: origin on the roller axis at the band centre ``(x_i, +-band, z_axis)``;
  the roller spin does not change the band surface, so this frame does not turn with it.
* wheel frame: origin at the nominal rolling circle centre ``c + A (0, +-s, 0)`` (``c`` axle
  centre, ``A`` wheelset rotation, ``s`` half tape-circle spacing), ``y`` along the axle
  ``A e_y``, ``x`` horizontal (``e_y x e_z`` normalised) so the spin angle is removed: eq. (1)
  parametrises the lower half of the wheel in this frame (:func:`wheel_frame_rotation`).

The rig is mirror-symmetric about ``y = 0``: the right wheel and the right running band use the
mirror images (``rollerrig.rig_model.profiles.Mirrored``) of the left ones. Timings: ``benchmarks/rig.py``.
"""

from __future__ import annotations

import time
from collections.abc import Sequence

import numpy as np

from rollerrig.rig_model.base.rig import MaterialConfig
from rollerrig.rig_model.contact import ContactDetector
from rollerrig.rig_model.contact.forces import (
    DEFAULT_MIN_ROLLING_SPEED,
    ContactWrench,
    PairWrench,
    check_min_rolling_speed,
)
from rollerrig.rig_model.contact.geometry_table import TableRange, build_geometry_table
from rollerrig.rig_model.contact.hertz import HERTZ_TABLE, MIN_CURVATURE_RATIO, effective_modulus
from rollerrig.rig_model.contact.kalker import KALKER_TABLE
from rollerrig.rig_model.contact.kernels import detection as detection_kernel
from rollerrig.rig_model.contact.kernels import forces as force_kernel
from rollerrig.rig_model.contact.kernels import pairs as pairs_kernel
from rollerrig.rig_model.out_of_round import N_GEOMETRY, max_deviation_sum
from rollerrig.rig_model.profiles import Profile

#: pair order used everywhere: (wheelset index, side) with side +1 = left (+y)
PAIRS: tuple[tuple[int, int], ...] = ((0, 1), (0, -1), (1, 1), (1, -1))
PAIR_NAMES: tuple[str, ...] = ("front_left", "front_right", "rear_left", "rear_right")

#: Contacts per pair that an evaluation holds at first (grown when a pair has more).
INITIAL_CONTACT_CAPACITY = 4

_STATE_NAMES = ("position", "rotation", "velocity", "angular_velocity", "roller_speed", "roller_angle")
_STATE_SHAPES = ((2, 3), (2, 3, 3), (2, 3), (2, 3), (2,), (2,))


def wheel_frame_rotation(rotation: np.ndarray) -> np.ndarray:
    """Rotation wheel frame -> roller frame without the spin: columns ``(e_x, e_y, e_z)`` with
    ``e_y`` the axle direction (column 1 of the wheelset ``rotation``) and ``e_x = e_y x e_z``
    (global) normalised (horizontal)."""
    out = np.empty((3, 3))
    pairs_kernel.wheel_frame(np.ascontiguousarray(rotation, dtype=float), out)
    return out


class RigContactResult:
    """All contact loads of one evaluation (global frame).

    ``wheelset_force`` (2, 3) [N] and ``wheelset_torque`` (2, 3) [N m] about the axle centre;
    ``roller_torque`` (2,) [N m] about +y; ``roller_force`` (2, 3) [N] contact force on each roller;
    ``pairs``: the four :class:`PairWrench` in :data:`PAIRS` order (empty contact list = lifted).

    An evaluation gives instead of ``pairs`` its flat arrays (:meth:`from_arrays`):
    ``pair_loads`` (4, 9) the force on the wheel, the moment on the wheel and the moment on the
    roller of each pair (columns ``contact_kernel.PAIR_*``), ``contact_count`` (4,) and
    ``contact_values`` (4, capacity, ``rollerrig.rig_model.contact.kernels.forces.N_WRENCH_OUT``) the rows of
    ``kernels.forces.wrench_into`` by ``y_w`` (normal and tangential forces, creepages, point, ...);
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
        """Result of an evaluation: ``body`` (2, 10) as
        ``rollerrig.rig_model.contact.kernels.pairs.rig_pairs`` fills it (per row the wheelset force and
        moment, the roller force and torque) and the per-pair and per-contact arrays (class docstring)."""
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

    def per_wheel(self) -> dict[str, np.ndarray]:
        """Sums per pair (wheel): ``normal_force``, ``longitudinal_force``, ``lateral_force`` [N]
        over its contacts, ``contact_force`` (4, 3) the total force on the wheel [N],
        ``creepage_long`` of its first contact (0 if lifted) and ``contact_count``."""
        sums = {name: np.zeros(4) for name in ("normal_force", "longitudinal_force", "lateral_force")}
        creep, count, force = np.zeros(4), np.zeros(4, dtype=int), np.zeros((4, 3))
        for k, pair in enumerate(self.pairs):
            force[k], count[k] = pair.force_on_wheel, len(pair.contacts)
            for c in pair.contacts:
                sums["normal_force"][k] += c.normal_force
                sums["longitudinal_force"][k] += c.tangential_long
                sums["lateral_force"][k] += c.tangential_lat
            if pair.contacts:
                creep[k] = pair.contacts[0].creepage_long
        return {**sums, "contact_force": force, "creepage_long": creep, "contact_count": count}

    def points(self, band_origins: Sequence[np.ndarray]) -> list[dict[str, object]]:
        """Every contact point [m] shifted from its roller's band frame (parallel to the global
        frame) by ``band_origins[k]`` of its pair, with the pair name, the contact force on the
        wheel [N] and the normal force."""
        out = []
        for k, pair in enumerate(self.pairs):
            for c in pair.contacts:
                out.append(
                    {
                        "pair": PAIR_NAMES[k],
                        "point": band_origins[k] + np.asarray(c.point),
                        "force": np.asarray(c.force_on_wheel).copy(),
                        "normal_force": float(c.normal_force),
                    }
                )
        return out

    def _pair(self, k: int) -> PairWrench:
        """:class:`PairWrench` ``k`` from the flat arrays (the objects ``pair_wrench`` makes)."""
        loads, rows = self.pair_loads[k], self.contact_values[k, : self.contact_count[k]]
        contacts = tuple(ContactWrench.from_row(row) for row in rows)
        return PairWrench(loads[0:3], loads[3:6], loads[6:9], contacts)


class RigContact:
    """Evaluates the four wheel-roller pairs for given body states.

    Parameters: the left and right wheel profiles and the left and right roller band profiles
    (:mod:`rollerrig.rig_model.profiles`), the material, friction ``mu``, contact damping [N s/m],
    ``wheel_half_spacing`` s [m], ``band_half_spacing`` [m] and ``roller_axes`` (2, 3): the point
    of each roller axis at y = 0 [m], ``out_of_round`` (4, ``rollerrig.rig_model.out_of_round.N_GEOMETRY``)
    the packed out-of-round front and rear wheelset and roller
    (:func:`rollerrig.rig_model.out_of_round.pack_rotors`; None or no rows: all round, the contact as
    without the feature, bit for bit). Out of round, the detection also returns the points whose
    nominal gap is below the largest positive deviation sum of a pair (the deviated surfaces may
    touch there; a gap after the deviation gives no force, but counts in ``contact_count``).
    ``min_rolling_speed`` V_min [m/s] floors the rolling speed of the creepages
    (:data:`rollerrig.rig_model.contact.forces.DEFAULT_MIN_ROLLING_SPEED`). ``geometry_table``: the
    range of the tabulated contact geometry (:mod:`rollerrig.rig_model.contact.geometry_table`, one
    table per side, built here), None for the exact detection alone. ``calls`` and ``seconds``
    accumulate the number of evaluations and the wall time spent in the contact model (for
    benchmarks).
    """

    def __init__(
        self,
        wheel_left: Profile,
        wheel_right: Profile,
        roller_left: Profile,
        roller_right: Profile,
        material: MaterialConfig,
        mu: float,
        damping: float,
        wheel_half_spacing: float,
        band_half_spacing: float,
        roller_axes: np.ndarray,
        out_of_round: np.ndarray | None = None,
        min_rolling_speed: float = DEFAULT_MIN_ROLLING_SPEED,
        geometry_table: TableRange | None = None,
    ) -> None:
        check_min_rolling_speed("RigContact", min_rolling_speed)
        self.wheel = {1: wheel_left, -1: wheel_right}
        self.roller = {1: roller_left, -1: roller_right}
        self.material = material
        self.mu = mu
        self.damping = damping
        self.band_origin = {
            (i, side): np.asarray(roller_axes[i], dtype=float)
            + np.array([0.0, side * band_half_spacing, 0.0])
            for i in (0, 1)
            for side in (1, -1)
        }
        self.calls = 0
        self.seconds = 0.0
        detectors = [ContactDetector(self.wheel[side], self.roller[side]).kernel_args for side in (1, -1)]
        nu = material.poisson_ratio
        geometry = np.zeros((0, N_GEOMETRY))
        if out_of_round is not None:
            geometry = np.asarray(out_of_round, dtype=float)
        if geometry.shape not in ((0, N_GEOMETRY), (4, N_GEOMETRY)):
            raise ValueError(
                f"RigContact: out_of_round must have shape (4, {N_GEOMETRY}) or (0, {N_GEOMETRY}), "
                f"got {geometry.shape}"
            )
        params = (
            wheel_half_spacing, mu, damping, min_rolling_speed,
            effective_modulus(material.youngs_modulus, nu), material.shear_modulus, nu,
            MIN_CURVATURE_RATIO, max_deviation_sum(geometry) if geometry.shape[0] else 0.0,
        )  # fmt: skip
        #: the constant arguments of ``kernels.pairs.rig_pairs`` (also used by ``exudyn_rig.kernel``)
        self.kernel_args = (
            *(tuple(d[j] for d in detectors) for j in range(5)),  # (left, right) per kernel array
            np.ascontiguousarray([self.band_origin[pair] for pair in PAIRS], dtype=float),
            np.array(params, dtype=float),
            HERTZ_TABLE,
            KALKER_TABLE,
            tuple(detection_kernel.workspace(d.grid.shape[1]) for d in detectors),  # scratch, one per side
            tuple(
                np.zeros(0) if geometry_table is None else build_geometry_table(d, geometry_table)
                for d in detectors
            ),  # the geometry tables, one per side (empty: the exact detection)
            np.ascontiguousarray(geometry),
        )
        self._capacity = INITIAL_CONTACT_CAPACITY

    @property
    def table_detections(self) -> tuple[int, int]:
        """Pair detections since the build that the geometry tables served and that fell back to
        the scan (``geometry_table``; ``(0, 0)`` without tables)."""
        served = sum(int(work[10][0]) for work in self.kernel_args[9])
        scanned = sum(int(work[10][1]) for work in self.kernel_args[9])
        return served, scanned

    def evaluate(
        self,
        position: np.ndarray,
        rotation: np.ndarray,
        velocity: np.ndarray,
        angular_velocity: np.ndarray,
        roller_speed: np.ndarray,
        roller_angle: np.ndarray | None = None,
    ) -> RigContactResult:
        """Contact loads for wheelset axle centres ``position`` (2, 3), rotations ``rotation``
        (2, 3, 3; the spin angle included), velocities (2, 3), global angular velocities (2, 3),
        roller spin speeds ``roller_speed`` (2,) [rad/s about +y] and roller angles
        ``roller_angle`` (2,) [rad about +y; None: zero; used by out-of-round rollers only].
        Raises ValueError for mis-shaped states and for contact data outside the force model
        (curvatures of a line contact)."""
        start = time.perf_counter()
        angle = np.zeros(2) if roller_angle is None else roller_angle
        states = tuple(
            np.asarray(a, dtype=float)
            for a in (position, rotation, velocity, angular_velocity, roller_speed, angle)
        )
        if tuple(a.shape for a in states) != _STATE_SHAPES:
            for name, a, shape in zip(_STATE_NAMES, states, _STATE_SHAPES, strict=True):
                if a.shape != shape:
                    raise ValueError(f"RigContact.evaluate: {name} must have shape {shape}, got {a.shape}")
        while True:
            body = np.empty((2, pairs_kernel.N_BODY_COLS))
            pair_loads = np.empty((len(PAIRS), pairs_kernel.N_PAIR_COLS))
            count = np.empty(len(PAIRS), dtype=np.int64)
            values = np.empty((len(PAIRS), self._capacity, force_kernel.N_WRENCH_OUT))
            status = pairs_kernel.rig_pairs(*states, *self.kernel_args, body, pair_loads, count, values)
            if status != pairs_kernel.RIG_CAPACITY:
                break
            self._capacity = 2 * int(count.max())
        self.calls += 1
        self.seconds += time.perf_counter() - start
        if status != pairs_kernel.RIG_OK:
            for name, a in zip(_STATE_NAMES, states, strict=True):
                if not np.all(np.isfinite(a)):
                    raise ValueError(f"RigContact.evaluate: {name} must be finite, got {a.tolist()}")
            raise ValueError(
                "RigContact.evaluate: a contact lies outside the force model (curvature sums not "
                "positive or a near line contact, rollerrig.rig_model.contact.hertz.check_curvature_sums)"
            )
        return RigContactResult.from_arrays(body, pair_loads, count, values)
