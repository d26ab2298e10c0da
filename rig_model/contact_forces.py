"""Wheel-roller contact forces (paper section 3.1.2, eqs. (13)-(15)).

For one contact point found by :func:`rig_model.contact.detect_contacts`:

1. Normal problem, Hertz (eq. (13)): ``N = k_h |p_n|^(3/2) - k_v v_n``, ``N >= 0``, with ``k_h`` and
   the semi-axes ``a`` (rolling) and ``b`` (lateral) from :mod:`rig_model.hertz`.
2. Creepages from the rigid-body velocities of wheel and roller at the contact point ``P`` (mid
   point of ``p_wheel`` and ``p_roller``)::

       dv = v_wheel(P) - v_roller(P),   V = max((|v_wheel(P).t_long| + |v_roller(P).t_long|) / 2, V_min)
       xi = dv.t_long / V,   eta = dv.t_lat / V,   phi = (omega_wheel - omega_roller).n / V  [1/m]

3. Kalker's linear theory (eq. (14), coefficients from :mod:`rig_model.kalker`)::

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

Backends: ``"numpy"`` is the reference implementation here, on plain floats (~25 us per call
on an idle 2-core machine); ``"numba"`` computes the same operations in one compiled kernel
(:func:`rig_model.contact_kernel.wrench`) and builds the same :class:`ContactWrench`; ``"auto"``
(the default) uses numba when it is importable. Parameter checks are the same for both; invalid
contact or motion data and out-of-range Hertz/Kalker inputs raise the reference path's errors.
Timings: ``benchmarks/contact.py``.
"""

from __future__ import annotations

import math
from collections.abc import Iterable
from dataclasses import dataclass
from types import ModuleType
from typing import TYPE_CHECKING, Literal

import numpy as np

from rig_model.config import MaterialConfig
from rig_model.hertz import MIN_CURVATURE_RATIO, curvature_sums, effective_modulus, hertz_patch, normal_force
from rig_model.kalker import creep_coefficients

if TYPE_CHECKING:
    from rig_model.contact import ContactPoint

#: Default contact damping k_v [N s/m] of eq. (13) for the 1:5 rig. The paper gives no value.
#: Derivation: at the scaled static wheel load (~90-450 N) the linearised Hertz stiffness
#: 1.5 N / delta is ~0.7-1.2e8 N/m; with ~7 kg of wheel mass (half a scaled wheelset) critical
#: damping 2 sqrt(k m) is ~4.5-6e4 N s/m, and 5e3 N s/m is ~10 % of it: it damps the contact
#: vibration without dominating the elastic force (at 1 mm/s approach it adds 5 N).
DEFAULT_CONTACT_DAMPING = 5.0e3

#: Floor V_min [m/s] of the rolling speed in the creepage denominators. The rig runs at
#: 6-18 m/s (scaled); the floor only matters when starting from rest, where the creep force then
#: behaves like a viscous friction f11 / V_min that saturates at mu N.
DEFAULT_MIN_ROLLING_SPEED = 0.01

#: Implementation of the force evaluation: see the module docstring.
Backend = Literal["auto", "numba", "numpy"]
BACKENDS = ("auto", "numba", "numpy")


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


@dataclass(frozen=True, slots=True)
class PairWrench:
    """Sum over the contacts of one wheel-roller pair (roller frame, same reference points)."""

    force_on_wheel: np.ndarray
    moment_on_wheel: np.ndarray
    moment_on_roller: np.ndarray
    contacts: tuple[ContactWrench, ...]


def she_saturation(linear_resultant: float, saturation_force: float) -> float:
    """Shen-Hedrick-Elkins factor ``eps`` of eq. (15) for ``|T*|`` and ``T_s = mu N`` [N].

    ``eps |T*| = T_s (1 - (1 - u/3)^3)`` for ``u = |T*|/T_s <= 3``, ``= T_s`` beyond.
    """
    if saturation_force <= 0.0:
        return 0.0
    u = linear_resultant / saturation_force
    if u <= 3.0:
        return 1.0 - u / 3.0 + u * u / 27.0
    return 1.0 / u


def _check_motion(name: str, motion: BodyMotion) -> None:
    """Raise a ValueError naming the first non-finite or mis-shaped field of ``motion``."""
    for field in ("origin", "velocity", "angular_velocity"):
        value = np.asarray(getattr(motion, field), dtype=float)
        if value.shape != (3,) or not np.all(np.isfinite(value)):
            raise ValueError(f"contact_wrench: {name}.{field} must be 3 finite values, got {value!r}")


def _check_inputs(contact: ContactPoint, wheel: BodyMotion, roller: BodyMotion) -> None:
    """Raise a ValueError naming the first bad field (slow path, only after a failure)."""
    _check_motion("wheel_motion", wheel)
    _check_motion("roller_motion", roller)
    for field in ("p_wheel", "p_roller", "normal", "tangent_long", "tangent_lat"):
        value = np.asarray(getattr(contact, field), dtype=float)
        if value.shape != (3,) or not np.all(np.isfinite(value)):
            raise ValueError(f"contact_wrench: contact.{field} must be 3 finite values, got {value!r}")
    scalars = (contact.penetration, *contact.curvature_wheel, *contact.curvature_roller)
    if not all(math.isfinite(v) for v in scalars):
        raise ValueError(
            f"contact_wrench: contact.penetration/curvatures must be finite, got "
            f"penetration={contact.penetration!r}, curvature_wheel={contact.curvature_wheel!r}, "
            f"curvature_roller={contact.curvature_roller!r}"
        )


_kernel_state: dict[str, tuple[ModuleType, np.ndarray] | None] = {}


def _force_kernel(required: bool) -> tuple[ModuleType, np.ndarray] | None:
    """The compiled kernel module and its constant tables (imported once), or None without numba
    (a ValueError if ``required``)."""
    if "kernel" not in _kernel_state:
        try:
            from rig_model import contact_kernel
        except ImportError:
            _kernel_state["kernel"] = None
        else:
            _kernel_state["kernel"] = (contact_kernel, contact_kernel.force_tables())
    kernel = _kernel_state["kernel"]
    if kernel is None and required:
        raise ValueError("contact_wrench: backend 'numba' needs numba, which is not importable")
    return kernel


def _kernel_wrench(
    kernel: tuple[ModuleType, np.ndarray],
    contact: ContactPoint,
    wheel: BodyMotion,
    roller: BodyMotion,
    material: MaterialConfig,
    mu: float,
    damping: float,
    min_rolling_speed: float,
) -> ContactWrench | None:
    """:func:`contact_wrench` by the compiled kernel; None when the data need the reference path
    (not float arrays of size 3, non-finite values, Hertz/Kalker out of range: it raises the
    error)."""
    k, tables = kernel
    nu = material.poisson_ratio
    try:
        kw, kr = contact.curvature_wheel, contact.curvature_roller
        out = k.wrench(
            contact.p_wheel, contact.p_roller, contact.normal, contact.tangent_long, contact.tangent_lat,
            wheel.origin, wheel.velocity, wheel.angular_velocity,
            roller.origin, roller.velocity, roller.angular_velocity,
            contact.penetration, kw[0], kw[1], kr[0], kr[1], mu, damping, min_rolling_speed,
            effective_modulus(material.youngs_modulus, nu), material.shear_modulus, nu,
            tables, MIN_CURVATURE_RATIO,
        )  # fmt: skip
    except (AttributeError, TypeError, IndexError):  # not float64 arrays / 2-tuples
        return None
    v = out.tolist()
    if v[21] != k.WRENCH_OK:
        return None
    return ContactWrench(out[0:3], out[3:6], out[6:9], *v[9:18], out[18:21])


def contact_wrench(
    contact: ContactPoint,
    wheel_motion: BodyMotion,
    roller_motion: BodyMotion,
    material: MaterialConfig,
    mu: float,
    damping: float = DEFAULT_CONTACT_DAMPING,
    min_rolling_speed: float = DEFAULT_MIN_ROLLING_SPEED,
    backend: Backend = "auto",
) -> ContactWrench:
    """Force and moments of one wheel-roller contact, eqs. (13)-(15) (see module docstring).

    ``mu`` [-] is the friction coefficient (saturation ``T_s = mu N``), ``damping`` k_v [N s/m]
    of eq. (13), ``min_rolling_speed`` V_min [m/s] the floor of the creepage denominator.
    A contact without overlap (``penetration >= 0``) gives a zero wrench. ``backend``:
    ``"auto"`` (compiled kernel when numba is importable), ``"numba"`` or ``"numpy"``.
    Raises ValueError for negative/non-finite ``mu``, ``damping``, ``min_rolling_speed`` and for
    non-finite motion or contact data.
    """
    if not (0.0 <= mu < math.inf):
        raise ValueError(f"contact_wrench: friction coefficient mu must be finite and >= 0, got {mu!r}")
    if not (0.0 <= damping < math.inf):
        raise ValueError(f"contact_wrench: damping must be finite and >= 0 N s/m, got {damping!r}")
    if not (0.0 < min_rolling_speed < math.inf):
        raise ValueError(
            f"contact_wrench: min_rolling_speed must be finite and > 0 m/s, got {min_rolling_speed!r}"
        )
    if backend != "numpy":
        if backend not in BACKENDS:
            raise ValueError(f"contact_wrench: backend must be one of {BACKENDS}, got {backend!r}")
        kernel = _force_kernel(backend == "numba")
        if kernel is not None:
            result = _kernel_wrench(
                kernel, contact, wheel_motion, roller_motion, material, mu, damping, min_rolling_speed
            )
            if result is not None:
                return result
    try:
        pwx, pwy, pwz = contact.p_wheel.tolist()
        prx, pry, prz = contact.p_roller.tolist()
        nx, ny, nz = contact.normal.tolist()
        lx, ly, lz = contact.tangent_long.tolist()
        tx, ty, tz = contact.tangent_lat.tolist()
        owx, owy, owz = wheel_motion.origin.tolist()
        vwx, vwy, vwz = wheel_motion.velocity.tolist()
        wwx, wwy, wwz = wheel_motion.angular_velocity.tolist()
        orx, ory, orz = roller_motion.origin.tolist()
        vrx, vry, vrz = roller_motion.velocity.tolist()
        wrx, wry, wrz = roller_motion.angular_velocity.tolist()
        # plain floats: numpy scalars would make every operation below several times slower
        penetration = float(contact.penetration)
        kw = (float(contact.curvature_wheel[0]), float(contact.curvature_wheel[1]))
        kr = (float(contact.curvature_roller[0]), float(contact.curvature_roller[1]))
    except (AttributeError, TypeError, ValueError, IndexError) as exc:  # not (3,) arrays / 2-tuples
        _check_inputs(contact, wheel_motion, roller_motion)
        raise ValueError(f"contact_wrench: vectors must be numpy arrays of shape (3,): {exc}") from exc

    checksum = (
        pwx + pwy + pwz + prx + pry + prz + nx + ny + nz + lx + ly + lz + tx + ty + tz
        + owx + owy + owz + vwx + vwy + vwz + wwx + wwy + wwz
        + orx + ory + orz + vrx + vry + vrz + wrx + wry + wrz
        + penetration + kw[0] + kw[1] + kr[0] + kr[1]
    )  # fmt: skip
    if not math.isfinite(checksum):
        _check_inputs(contact, wheel_motion, roller_motion)
        raise ValueError("contact_wrench: input magnitudes overflow (sum of inputs is not finite)")

    px, py, pz = 0.5 * (pwx + prx), 0.5 * (pwy + pry), 0.5 * (pwz + prz)
    point = np.array((px, py, pz))
    if penetration >= 0.0:
        zero = np.zeros(3)
        return ContactWrench(zero, zero, zero, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, point)

    # lever arms from the reference points and point velocities v = v_o + omega x r
    rwx, rwy, rwz = px - owx, py - owy, pz - owz
    rrx, rry, rrz = px - orx, py - ory, pz - orz
    uwx = vwx + wwy * rwz - wwz * rwy
    uwy = vwy + wwz * rwx - wwx * rwz
    uwz = vwz + wwx * rwy - wwy * rwx
    urx = vrx + wry * rrz - wrz * rry
    ury = vry + wrz * rrx - wrx * rrz
    urz = vrz + wrx * rry - wry * rrx
    dvx, dvy, dvz = uwx - urx, uwy - ury, uwz - urz

    wheel_long = uwx * lx + uwy * ly + uwz * lz
    roller_long = urx * lx + ury * ly + urz * lz
    speed = 0.5 * (abs(wheel_long) + abs(roller_long))
    if speed < min_rolling_speed:
        speed = min_rolling_speed
    xi = (dvx * lx + dvy * ly + dvz * lz) / speed
    eta = (dvx * tx + dvy * ty + dvz * tz) / speed
    phi = ((wwx - wrx) * nx + (wwy - wry) * ny + (wwz - wrz) * nz) / speed
    normal_velocity = dvx * nx + dvy * ny + dvz * nz

    # normal problem, eq. (13)
    A, B = curvature_sums(kw, kr)
    e_star = effective_modulus(material.youngs_modulus, material.poisson_ratio)
    k_h, a, b = hertz_patch(A, B, -penetration, e_star)
    n_force = normal_force(penetration, normal_velocity, k_h, damping)

    # tangential problem, eqs. (14)-(15)
    f11, f22, f23, f33 = creep_coefficients(a, b, material.shear_modulus, material.poisson_ratio)
    # s = +1 if (rolling direction, t_lat, n) is right-handed; rolling direction = -surface flow
    lat_dot_n_x_long = tx * (ny * lz - nz * ly) + ty * (nz * lx - nx * lz) + tz * (nx * ly - ny * lx)
    s = -1.0 if (wheel_long + roller_long > 0.0) == (lat_dot_n_x_long > 0.0) else 1.0
    t_long = -f11 * xi
    t_lat = -f22 * eta - s * f23 * phi
    m_spin = s * f23 * eta - f33 * phi
    eps = she_saturation(math.hypot(t_long, t_lat), mu * n_force)
    t_long *= eps
    t_lat *= eps
    m_spin *= eps

    fx = n_force * nx + t_long * lx + t_lat * tx
    fy = n_force * ny + t_long * ly + t_lat * ty
    fz = n_force * nz + t_long * lz + t_lat * tz
    msx, msy, msz = m_spin * nx, m_spin * ny, m_spin * nz
    return ContactWrench(
        np.array((fx, fy, fz)),
        np.array(
            (
                rwy * fz - rwz * fy + msx,
                rwz * fx - rwx * fz + msy,
                rwx * fy - rwy * fx + msz,
            )
        ),
        np.array(
            (
                -(rry * fz - rrz * fy) - msx,
                -(rrz * fx - rrx * fz) - msy,
                -(rrx * fy - rry * fx) - msz,
            )
        ),
        n_force,
        t_long,
        t_lat,
        m_spin,
        xi,
        eta,
        phi,
        a,
        b,
        point,
    )


def pair_wrench(
    contacts: Iterable[ContactPoint],
    wheel_motion: BodyMotion,
    roller_motion: BodyMotion,
    material: MaterialConfig,
    mu: float,
    damping: float = DEFAULT_CONTACT_DAMPING,
    min_rolling_speed: float = DEFAULT_MIN_ROLLING_SPEED,
    backend: Backend = "auto",
) -> PairWrench:
    """:func:`contact_wrench` of every contact of one wheel-roller pair and their sum."""
    wrenches = tuple(
        contact_wrench(c, wheel_motion, roller_motion, material, mu, damping, min_rolling_speed, backend)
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
