"""Wheel-roller contact forces (paper section 3.1.2, eqs. (13)-(15)).

For one contact point found by :func:`rollerrig.rig_model.contact.detect_contacts`:

1. Normal problem, Hertz (eq. (13)): ``N = k_h |p_n|^(3/2) - k_v v_n``, ``N >= 0``, with ``k_h`` and
   the semi-axes ``a`` (rolling) and ``b`` (lateral) from :mod:`rollerrig.rig_model.contact.hertz`.
2. Creepages from the rigid-body velocities of wheel and roller at the contact point ``P`` (mid
   point of ``p_wheel`` and ``p_roller``)::

       dv = v_wheel(P) - v_roller(P),   V = max((|v_wheel(P).t_long| + |v_roller(P).t_long|) / 2, V_min)
       xi = dv.t_long / V,   eta = dv.t_lat / V,   phi = (omega_wheel - omega_roller).n / V  [1/m]

3. Kalker's linear theory (eq. (14), coefficients from :mod:`rollerrig.rig_model.contact.kalker`)::

       Tx* = -f11 xi,   Ty* = -f22 eta - s f23 phi,   M_sp* = s f23 eta - f33 phi

   (the paper prints ``M_sp = f23 - f33 eps_sp``; the factor ``eta`` on ``f23`` is missing there,
   see ``data/contact/kalker_coefficients.csv``). ``s = +1`` when ``(x, t_lat, n)`` is a
   right-handed frame with ``x`` the rolling direction, i.e. the direction in which the contact
   moves over the surfaces (opposite to the surface velocity at ``P``); ``s = -1`` otherwise.
   Kalker's signs hold in that right-handed rolling frame: the adhesion zone sits at the leading
   edge, so the sign of the spin/lateral coupling follows the rolling direction, while ``-f11 xi``
   and ``-f22 eta`` simply oppose the sliding of the wheel relative to the roller.
4. Shen-Hedrick-Elkins saturation (eq. (15)) of the resultant to ``T_s = mu N``: with
   ``u = |T*| / T_s``, ``eps = 1 - u/3 + u^2/27`` for ``u <= 3`` and ``eps = 1/u`` beyond;
   ``Tx = eps Tx*``, ``Ty = eps Ty*``; the same factor is applied to ``M_sp`` (implementation
   choice, the paper saturates only the forces; see ``shared/reference/shen_hedrick_elkins.md``).

The force on the wheel is ``F = N n + Tx t_long + Ty t_lat`` (roller frame), applied at ``P`` with
the spin moment ``M_sp n``; the roller receives ``-F`` and ``-M_sp n`` at the same point.

The maths is the compiled :func:`rollerrig.rig_model.contact.kernels.forces.wrench_into` (the one
implementation); this module checks the parameters, turns a kernel status into a ValueError
naming the bad input and builds the :class:`ContactWrench`. Timings: ``benchmarks/contact.py``.
"""

from __future__ import annotations

import math
from collections.abc import Iterable
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from rollerrig.rig_model.base.rig import MaterialConfig
from rollerrig.rig_model.contact.hertz import (
    HERTZ_TABLE,
    MIN_CURVATURE_RATIO,
    check_curvature_sums,
    curvature_sums,
    effective_modulus,
)
from rollerrig.rig_model.contact.kalker import KALKER_TABLE
from rollerrig.rig_model.contact.kernels import forces as force_kernel

if TYPE_CHECKING:
    from rollerrig.rig_model.contact import ContactPoint

#: Default contact damping k_v [N s/m] of eq. (13) for the 1:5 rig. The paper gives no value.
#: Derivation: at the scaled static wheel load (~90-450 N) the linearised Hertz stiffness
#: 1.5 N / delta is ~0.7-1.2e8 N/m; with ~7 kg of wheel mass (half a scaled wheelset) critical
#: damping 2 sqrt(k m) is ~4.5-6e4 N s/m, and 5e3 N s/m is ~10 % of it: it damps the contact
#: vibration without dominating the elastic force (at 1 mm/s approach it adds 5 N).
DEFAULT_CONTACT_DAMPING = 5.0e3

#: Floor V_min [m/s] of the rolling speed in the creepage denominators (``xi = dv / max(V,
#: V_min)``), the low-speed creep regularisation of multibody wheel-rail codes (their "minimum
#: velocity" of the creepage computation). Below V_min the creep force acts as a viscous friction
#: f11 / V_min that saturates at mu N, instead of f11 / V, which grows without bound as the
#: rig slows down. Why 4 m/s (scaled): the solver treats the contact loads as known loads of the
#: Newton iterate (``rollerrig.rig_model.exudyn_rig.model``), a fixed point that converges only while
#: f11 dt / (V m) stays small. Measured at the implicit step 2e-4 s (free rolling, 0.2 s,
#: docs/braking.md): 3.2 / 4.5 / 8.6 evaluations per step and 1001 / 1001 / 1013 steps at 150 /
#: 50 / 30 rad/s (13.8 / 4.6 / 2.8 m/s), 29386 steps (adaptive step cuts, RTF 66) at 1 rad/s with
#: a floor of 0.01 m/s, 1001 steps and 2.1 evaluations per step there with 4-5 m/s. The traction
#: scenarios roll at 7-18 m/s, above the floor; braking reaches it at 29 % of 150 rad/s. What
#: the floor changes there: the wheel-roller slip needed for a force F is F V_min / f11 instead
#: of F V / f11, about 1e-4 m/s for the braking forces of the degraded-adhesion tests.
DEFAULT_MIN_ROLLING_SPEED = 4.0

#: Shen-Hedrick-Elkins factor ``eps`` of eq. (15): ``she_saturation(|T*|, T_s = mu N)``.
she_saturation = force_kernel.she_saturation


@dataclass(frozen=True, slots=True)
class BodyMotion:
    """Rigid-body velocity state, all in the roller frame.

    ``origin`` [m]: position of the body's reference point (wheel: wheel-frame origin O; roller:
    its origin); ``velocity`` [m/s] of that point; ``angular_velocity`` [rad/s].
    """

    origin: np.ndarray
    velocity: np.ndarray
    angular_velocity: np.ndarray


@dataclass(frozen=True, slots=True)
class ContactWrench:
    """Contact forces of one contact point, roller frame.

    ``force_on_wheel`` [N] acts at ``point``; ``moment_on_wheel`` [N m] is about the wheel reference
    point and includes the spin moment; ``moment_on_roller`` [N m] is about the roller reference
    point, of the opposite force and spin moment. Scalars: ``normal_force`` N [N],
    ``tangential_long`` Tx and ``tangential_lat`` Ty [N] along ``t_long``/``t_lat`` of the contact,
    ``spin_moment`` [N m] about the normal (on the wheel), creepages ``creepage_long`` xi [-],
    ``creepage_lat`` eta [-], ``spin`` phi [1/m], Hertz semi-axes ``semi_axis_a`` (rolling) and
    ``semi_axis_b`` (lateral) [m].
    """

    force_on_wheel: np.ndarray
    moment_on_wheel: np.ndarray
    moment_on_roller: np.ndarray
    normal_force: float
    tangential_long: float
    tangential_lat: float
    spin_moment: float
    creepage_long: float
    creepage_lat: float
    spin: float
    semi_axis_a: float
    semi_axis_b: float
    point: np.ndarray

    @classmethod
    def from_row(cls, row: np.ndarray) -> ContactWrench:
        """The wrench of one :func:`rollerrig.rig_model.contact.kernels.forces.wrench_into` output row."""
        v = row.tolist()
        return cls(row[0:3], row[3:6], row[6:9], *v[9:18], row[18:21])


@dataclass(frozen=True, slots=True)
class PairWrench:
    """Sum over the contacts of one wheel-roller pair (roller frame, same reference points)."""

    force_on_wheel: np.ndarray
    moment_on_wheel: np.ndarray
    moment_on_roller: np.ndarray
    contacts: tuple[ContactWrench, ...]


def _vector(name: str, value: object) -> np.ndarray:
    """``value`` as a C-contiguous float64 3-vector, or a ValueError naming ``name``."""
    try:
        arr = np.ascontiguousarray(value, dtype=float)
    except (TypeError, ValueError) as exc:
        raise ValueError(f"contact_wrench: {name} must be 3 finite values, got {value!r}") from exc
    if arr.shape != (3,) or not np.all(np.isfinite(arr)):
        raise ValueError(f"contact_wrench: {name} must be 3 finite values, got {value!r}")
    return arr


def _raise_out_of_range(contact: ContactPoint, a: float, b: float) -> None:
    """The ValueError of the Hertz or Kalker input the kernel found out of range."""
    check_curvature_sums(*curvature_sums(contact.curvature_wheel, contact.curvature_roller))
    raise ValueError(f"kalker: semi-axes must be positive, got a={a!r}, b={b!r}")


def check_min_rolling_speed(owner: str, min_rolling_speed: float) -> None:
    """ValueError naming ``owner`` unless the floor V_min [m/s] of the creepages is finite and > 0."""
    if not (0.0 < min_rolling_speed < math.inf):
        raise ValueError(f"{owner}: min_rolling_speed must be finite and > 0 m/s, got {min_rolling_speed!r}")


def contact_wrench(
    contact: ContactPoint,
    wheel_motion: BodyMotion,
    roller_motion: BodyMotion,
    material: MaterialConfig,
    mu: float,
    damping: float = DEFAULT_CONTACT_DAMPING,
    min_rolling_speed: float = DEFAULT_MIN_ROLLING_SPEED,
) -> ContactWrench:
    """Force and moments of one wheel-roller contact, eqs. (13)-(15) (see module docstring).

    ``mu`` [-] is the friction coefficient (saturation ``T_s = mu N``), ``damping`` k_v [N s/m]
    of eq. (13), ``min_rolling_speed`` V_min [m/s] the floor of the creepage denominator.
    A contact without overlap (``penetration >= 0``) gives a zero wrench. Raises ValueError for
    negative/non-finite ``mu``, ``damping``, ``min_rolling_speed``, for non-finite or mis-shaped
    motion or contact data and for curvatures outside Hertz's point contact.
    """
    if not (0.0 <= mu < math.inf):
        raise ValueError(f"contact_wrench: friction coefficient mu must be finite and >= 0, got {mu!r}")
    if not (0.0 <= damping < math.inf):
        raise ValueError(f"contact_wrench: damping must be finite and >= 0 N s/m, got {damping!r}")
    check_min_rolling_speed("contact_wrench", min_rolling_speed)
    nu = material.poisson_ratio
    e_star = effective_modulus(material.youngs_modulus, nu)
    params = (
        mu, damping, min_rolling_speed, e_star, material.shear_modulus, nu,
        HERTZ_TABLE, KALKER_TABLE, MIN_CURVATURE_RATIO,
    )  # fmt: skip
    try:  # the kernel checks shapes and finiteness itself (status); types it cannot take raise
        kw, kr = contact.curvature_wheel, contact.curvature_roller
        out = np.empty(force_kernel.N_WRENCH_OUT)
        force_kernel.wrench_into(
            out, contact.p_wheel, contact.p_roller, contact.normal, contact.tangent_long, contact.tangent_lat,
            wheel_motion.origin, wheel_motion.velocity, wheel_motion.angular_velocity,
            roller_motion.origin, roller_motion.velocity, roller_motion.angular_velocity,
            contact.penetration, kw[0], kw[1], kr[0], kr[1], *params,
        )  # fmt: skip
        status = out[force_kernel.N_WRENCH_OUT - 1]
    except (TypeError, ValueError, IndexError, AttributeError):
        status = force_kernel.WRENCH_BAD_SHAPE
    if status == force_kernel.WRENCH_OK:
        return ContactWrench.from_row(out)
    if status == force_kernel.WRENCH_OUT_OF_RANGE:
        _raise_out_of_range(contact, float(out[16]), float(out[17]))
    _raise_bad_input(contact, wheel_motion, roller_motion)
    raise ValueError(f"contact_wrench: the force kernel rejected the data (status {int(status)})")


def _raise_bad_input(contact: ContactPoint, wheel_motion: BodyMotion, roller_motion: BodyMotion) -> None:
    """The ValueError naming the first input that is not finite or not of the right shape."""
    for name in ("p_wheel", "p_roller", "normal", "tangent_long", "tangent_lat"):
        _vector(f"contact.{name}", getattr(contact, name))
    for prefix, motion in (("wheel_motion", wheel_motion), ("roller_motion", roller_motion)):
        for name in ("origin", "velocity", "angular_velocity"):
            _vector(f"{prefix}.{name}", getattr(motion, name))
    try:
        scalars = [float(contact.penetration), *map(float, contact.curvature_wheel)]
        scalars += list(map(float, contact.curvature_roller))
    except (TypeError, ValueError) as exc:
        raise ValueError(f"contact_wrench: contact.penetration/curvatures must be numbers: {exc}") from exc
    if len(scalars) != 5 or not all(math.isfinite(v) for v in scalars):
        raise ValueError(
            f"contact_wrench: contact.penetration/curvatures must be finite, got "
            f"penetration={contact.penetration!r}, curvature_wheel={contact.curvature_wheel!r}, "
            f"curvature_roller={contact.curvature_roller!r}"
        )
    raise ValueError("contact_wrench: vectors must be float64 numpy arrays of shape (3,)")


def pair_wrench(
    contacts: Iterable[ContactPoint],
    wheel_motion: BodyMotion,
    roller_motion: BodyMotion,
    material: MaterialConfig,
    mu: float,
    damping: float = DEFAULT_CONTACT_DAMPING,
    min_rolling_speed: float = DEFAULT_MIN_ROLLING_SPEED,
) -> PairWrench:
    """:func:`contact_wrench` of every contact of one wheel-roller pair and their sum."""
    wrenches = tuple(
        contact_wrench(c, wheel_motion, roller_motion, material, mu, damping, min_rolling_speed)
        for c in contacts
    )
    force = np.zeros(3)
    moment_wheel = np.zeros(3)
    moment_roller = np.zeros(3)
    for w in wrenches:
        force += w.force_on_wheel
        moment_wheel += w.moment_on_wheel
        moment_roller += w.moment_on_roller
    return PairWrench(force, moment_wheel, moment_roller, wrenches)
