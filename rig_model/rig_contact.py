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
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass

import numpy as np

from rig_model.config import MaterialConfig
from rig_model.contact import detect_contacts
from rig_model.contact_forces import BodyMotion, PairWrench, pair_wrench

#: pair order used everywhere: (wheelset index, side) with side +1 = left (+y)
PAIRS: tuple[tuple[int, int], ...] = ((0, 1), (0, -1), (1, 1), (1, -1))
PAIR_NAMES: tuple[str, ...] = ("front_left", "front_right", "rear_left", "rear_right")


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


@dataclass(frozen=True)
class RigContactResult:
    """All contact loads of one evaluation (global frame).

    ``wheelset_force`` (2, 3) [N] and ``wheelset_torque`` (2, 3) [N m] about the axle centre;
    ``roller_torque`` (2,) [N m] about +y; ``roller_force`` (2, 3) [N] contact force on each roller;
    ``pairs``: the four :class:`PairWrench` in :data:`PAIRS` order (empty contact list = lifted).
    """

    wheelset_force: np.ndarray
    wheelset_torque: np.ndarray
    roller_torque: np.ndarray
    roller_force: np.ndarray
    pairs: tuple[PairWrench, ...]


class RigContact:
    """Evaluates the four wheel-roller pairs for given body states.

    Parameters: the left and right wheel profiles and the left and right roller band profiles
    (objects of :mod:`rig_model.profiles`), the material, friction ``mu``, contact damping [N s/m],
    ``wheel_half_spacing`` s [m], ``band_half_spacing`` [m] and ``roller_axes`` (2, 3): the point of
    each roller axis at y = 0 [m]. ``calls`` and ``seconds`` accumulate the number of evaluations
    and the wall time spent in the contact model (for benchmarks).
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
    ) -> None:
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
        self.calls += 1
        self.seconds += time.perf_counter() - start
        return RigContactResult(ws_force, ws_torque, roller_torque, roller_force, tuple(pairs))
