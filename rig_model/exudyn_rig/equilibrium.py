"""Static equilibrium of the rig at t = 0 (no drop transient), as plain functions of the contact.

A consistent rolling start: the rollers at ``-w0`` (``w0`` = the initial wheel speed, what the HIL
estimator reads as ``w_hat = -w_rm`` and the wheelset blocks start from), each wheelset at the
speed that rolls on them without slip, ``w_wheel = w0 R_c / r_c`` (contact rolling radii), every
body in static equilibrium (a start at ``w_wheel = w0`` with the rollers at ``-w0 r_c / R_c``
showed the HIL loop a speed error ``w0 (1 - r_c / R_c)`` at t = 0, -0.31 rad/s for S1002 on
UIC60 at 150 rad/s, and its controller answered it with a 0.2 s torque transient):

1. the contact approach of each wheelset is root-found (Brent) so that the vertical contact
   force carries the wheelset's load (its share of half carbody and bogie plus its own
   weight and offset force, :meth:`rollerrig.rig_model.exudyn_rig.parameters.RigParameters.vertical_load`);
   the roller speed is matched to the contact radii (three fixed-point passes);
2. the bodies sit at their nominal heights minus the approach (wheelsets) or the mean approach
   (bogie, half carbody); every suspension spring carries its static load in that
   configuration (:class:`SpringState`);
3. the disturbances' initial offsets (bogie longitudinal offset, ``Gy(t0)``) move the bogie and
   both wheelsets; each displaced wheelset gets the approach and roll at which both its wheels
   still carry half its load (nested root-finds), otherwise the conicity would lift one wheel
   and sink the other by far more than the ~2-8 um static approach.

Every root is bracketed by a search outwards from the nominal pose (:func:`bracketed_root`:
``scipy.optimize.elementwise.bracket_root``, then Brent), not by a fixed interval: where a profile
touches the roller depends on its shape (a cone of conicity 0.1 already presses the roller with
more than its load at the nominal height, its approach is negative). A pose that no bracket
within the geometry's bounds holds raises :class:`NoStaticPoseError`, saying which search failed.

Everything here needs the contact model only (:class:`rollerrig.rig_model.contact.RigContact`), not
Exudyn, so it is testable on its own.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from scipy.optimize import brentq
from scipy.optimize.elementwise import bracket_root

from rollerrig.rig_model.config import DisturbanceConfig
from rollerrig.rig_model.contact import PAIRS, RigContact, RigContactResult
from rollerrig.rig_model.exudyn_rig.kinematics import rotation_matrix
from rollerrig.rig_model.exudyn_rig.parameters import WHEELSET_NAMES, RigParameters


class NoStaticPoseError(ValueError):
    """The rig has no static pose for these profiles and loads (no bracket of the root)."""


def bracketed_root(
    f: Callable[[float], float], start: float, bounds: tuple[float, float], what: str, **brent: float
) -> float:
    """The root of the (monotonic near it) scalar ``f``: a bracket searched outwards from
    ``start +- 1e-3 (upper - lower)`` within ``bounds`` (``bracket_root``, the interval grown
    geometrically), refined by ``brentq(**brent)``. :class:`NoStaticPoseError` naming ``what`` and the
    bounds when ``f`` keeps its sign over them."""
    lower, upper = bounds
    half = 1e-3 * (upper - lower)
    found = bracket_root(np.vectorize(f, otypes=[float]), start - half, start + half, xmin=lower, xmax=upper)
    if not bool(found.success):
        raise NoStaticPoseError(
            f"{what}: no root in [{lower:.3g}, {upper:.3g}] (the residual keeps its sign, "
            f"{float(found.f_bracket[0]):.3g} .. {float(found.f_bracket[1]):.3g})"
        )
    a, b = (float(x) for x in found.bracket)
    return brentq(f, min(a, b), max(a, b), **brent)


#: Bounds of the searches: approach within +- this share of the wheel radius (a static approach
#: is microns; a profile that needs millimetres does not stand on the roller), roll within
#: +- this angle [rad] (a wheelset rolled by more is not resting on both wheels).
APPROACH_REACH = 0.05
ROLL_REACH = 0.05


@dataclass(frozen=True)
class SpringState:
    """A suspension element in static equilibrium: global attachment point [m] and the force it
    exerts on ``body1`` [N]."""

    attachment: np.ndarray
    static_force: np.ndarray


@dataclass(frozen=True)
class Equilibrium:
    """The rig at rest in its static equilibrium (module docstring).

    ``approach`` (2,) [m] static contact approach of each wheelset (centred); ``roller_speed``
    (2,) [rad/s] the matched initial roller speeds; ``radius_ratio`` (2,) the roller-to-wheel
    rolling-radius ratio ``R_c / r_c`` at the centred contacts (``w_roller = -w / (R_c / r_c)``
    in pure rolling: the rig's calibration constant that the HIL's wheel-speed estimate uses);
    ``wheelset_load`` (2,) [N]; ``initial_pose``
    per wheelset ``(approach [m], roll [rad])`` with the bogie offsets applied; ``positions`` of
    every body's CG [m] (centred); ``springs`` by element name.
    """

    approach: np.ndarray
    roller_speed: np.ndarray
    radius_ratio: np.ndarray
    wheelset_load: np.ndarray
    initial_pose: tuple[tuple[float, float], tuple[float, float]]
    positions: dict[str, np.ndarray]
    springs: dict[str, SpringState]

    @property
    def sink(self) -> float:
        """Mean static approach [m]: how far the bogie and the half carbody sit below nominal."""
        return float(np.mean(self.approach))


def wheelset_contact(
    contact: RigContact,
    params: RigParameters,
    wheel_speed: float,
    i: int,
    approach: float,
    roller_speed: float,
    lateral: float = 0.0,
    roll: float = 0.0,
    longitudinal: float = 0.0,
) -> RigContactResult:
    """Contact of wheelset ``i`` spinning at ``wheel_speed`` [rad/s], sunk by ``approach`` [m]
    below its nominal height, moved by ``longitudinal``/``lateral`` [m] and rolled by ``roll``
    [rad], on rollers at ``roller_speed``; the other wheelset lifted clear."""
    pos = np.array([[params.half_wheelbase, 0.0, 0.0], [-params.half_wheelbase, 0.0, 0.0]])
    pos[:, 2] = params.wheel_radius + 10.0 * params.wheel_radius
    pos[i] += [longitudinal, lateral, 0.0]
    pos[i, 2] = params.wheel_radius - approach
    rot = np.stack([np.eye(3), np.eye(3)])
    rot[i] = rotation_matrix(np.array([roll, 0.0, 0.0]))
    omega = np.array([rot[0][:, 1] * wheel_speed, rot[1][:, 1] * wheel_speed])
    speeds = np.array([roller_speed, roller_speed])
    return contact.evaluate(pos, rot, np.zeros((2, 3)), omega, speeds)


def centred_approach(
    contact: RigContact, params: RigParameters, wheel_speed: float, i: int, load: float
) -> tuple[float, float, float]:
    """Approach [m] of centred wheelset ``i`` under ``load`` [N], the roller-to-wheel rolling
    radius ratio ``R_c / r_c`` at its contact points (``1 / mean(r_c / R_c)``; roller band frame, origin
    on the roller axis: ``r_c = O_z - P_z``, ``R_c = P_z``) and the roller speed [rad/s] that
    rolls without slip there (``w r_c = -w_r R_c``)."""
    ratio = params.roller_radius / params.wheel_radius
    roller_speed = -wheel_speed / ratio
    approach = 0.0
    reach = APPROACH_REACH * params.wheel_radius
    for _ in range(3):

        def residual(d: float, rs: float = roller_speed) -> float:
            return wheelset_contact(contact, params, wheel_speed, i, d, rs).wheelset_force[i][2] - load

        approach = bracketed_root(
            residual, approach, (-reach, reach), f"approach of centred wheelset {i} under {load:.4g} N",
            xtol=1e-13, rtol=1e-12,
        )  # fmt: skip
        res = wheelset_contact(contact, params, wheel_speed, i, approach, roller_speed)
        axle_z = params.wheel_radius - approach - params.roller_axes[i][2]
        wheel_over_roller = [
            (axle_z - c.point[2]) / c.point[2]
            for k, (ws, _side) in enumerate(PAIRS)
            if ws == i
            for c in res.pairs[k].contacts
        ]
        ratio = 1.0 / float(np.mean(wheel_over_roller))
        roller_speed = -wheel_speed / ratio
    return approach, ratio, roller_speed


def offset_pose(
    contact: RigContact,
    params: RigParameters,
    wheel_speed: float,
    i: int,
    load: float,
    roller_speed: float,
    offset_x: float,
    offset_y: float,
) -> tuple[float, float]:
    """Approach [m] and roll [rad] of wheelset ``i`` displaced by the bogie offsets such that it
    carries ``load`` [N] with equal left and right vertical wheel forces (no drop or launch at
    t = 0; the lateral and yaw forces of the offset are the disturbance). Nested root-finds
    (``scipy.optimize.brentq``): the approach for a given roll, then the roll."""

    def forces(approach: float, roll: float) -> tuple[float, float]:
        res = wheelset_contact(
            contact, params, wheel_speed, i, approach, roller_speed, offset_y, roll, offset_x
        )
        return res.pairs[2 * i].force_on_wheel[2], res.pairs[2 * i + 1].force_on_wheel[2]

    reach = APPROACH_REACH * params.wheel_radius
    where = f"wheelset {i} at the bogie offsets ({offset_x}, {offset_y}) m"

    def approach_for(roll: float) -> float:
        return bracketed_root(
            lambda d: sum(forces(d, roll)) - load, 0.0, (-reach, reach), f"approach of {where}", xtol=1e-13
        )

    def imbalance(roll: float) -> float:
        left, right = forces(approach_for(roll), roll)
        return (left - right) / load

    roll = bracketed_root(imbalance, 0.0, (-ROLL_REACH, ROLL_REACH), f"roll of {where}", xtol=1e-12)
    return approach_for(roll), roll


def static_equilibrium(
    params: RigParameters, contact: RigContact, disturbances: DisturbanceConfig, wheel_speed: float
) -> Equilibrium:
    """The rig's static equilibrium rolling with the rollers at ``-wheel_speed`` [rad/s] (module
    docstring)."""
    q_cb, q_b = params.vertical_load("half_carbody"), params.vertical_load("bogie")
    approach, ratio, roller_speed, loads = np.zeros(2), np.zeros(2), np.zeros(2), np.zeros(2)
    for i, name in enumerate(WHEELSET_NAMES):
        loads[i] = 0.5 * (q_cb + q_b) + params.vertical_load(name)
        approach[i], ratio[i], roller_speed[i] = centred_approach(contact, params, wheel_speed, i, loads[i])
    dx, dy = disturbances.bogie_offset_x, disturbances.bogie_offset_y
    pose = tuple((float(d), 0.0) for d in approach)
    if dx or dy:
        pose = tuple(
            offset_pose(contact, params, wheel_speed, i, loads[i], roller_speed[i], dx, dy) for i in range(2)
        )
    sink = float(np.mean(approach))
    x = {"wheelset_front": params.half_wheelbase, "wheelset_rear": -params.half_wheelbase}
    dz = {"wheelset_front": approach[0], "wheelset_rear": approach[1]}
    positions = {
        name: np.array([x.get(name, 0.0), 0.0, body.height - dz.get(name, sink)])
        for name, body in params.bodies.items()
    }
    primary_load = np.array([0.0, 0.0, -0.25 * (q_cb + q_b)])  # on each wheelset box
    secondary_load = np.array([0.0, 0.0, 0.5 * q_cb])  # on the carbody, per side
    springs = {
        s.name: SpringState(
            np.array([s.x, s.y, s.height - sink]),
            primary_load if s.body1.startswith("wheelset") else secondary_load,
        )
        for s in params.springs
    }
    return Equilibrium(approach, roller_speed, ratio, loads, pose, positions, springs)
