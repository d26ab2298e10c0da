"""Hertz normal contact between wheel and roller (paper section 3.1.2, eq. (13)).

Geometry: near the contact point the undeformed gap is ``h(x, y) = A x^2 + B y^2 - delta`` with
``x`` the rolling and ``y`` the lateral direction. For a wheel on a roller both bodies are curved
in ``x`` (CONTACT's rule, ``shared/reference/hertz.md``)::

    A = 1/2 (k_wheel_long + k_roller_long),   B = 1/2 (k_wheel_lat + k_roller_lat)

with principal curvatures ``k`` [1/m], positive for a convex surface.

Closed form (Kalker 1990 App. E, CONTACT ``hzcalc3d``): with ``g = minor/major`` semi-axis ratio,
``e^2 = 1 - g^2`` and the complete elliptic integrals ``K = K(e), E = E(e)`` (scipy parameter
``m = e^2``)::

    min(A, B) / max(A, B) = (K - E) / (E / g^2 - K)          (fixes g; root-find)
    major = m_h [3 N / (4 E* (A + B))]^(1/3),  minor = n_h [...]^(1/3)
    m_h = (2 E / (pi g^2))^(1/3),  n_h = m_h g
    delta = r_delta [(3 N / (4 E*))^2 (A + B)]^(1/3),  r_delta = (2/pi)^(2/3) g^(2/3) K E^(-1/3)
    N = k_h delta^(3/2),  k_h = kappa E* / sqrt(A + B),  kappa = (4/3) r_delta^(-3/2)

The major axis lies along the direction of the smaller curvature. ``a`` is always the semi-axis
along the rolling direction ``x`` and ``b`` the lateral one, so ``a / b`` may be above or below 1
and enters Kalker's table directly (:mod:`rollerrig.rig_model.contact.kalker`).

Speed: the shape relations ``m_h, n_h, kappa`` of the curvature ratio are root-found once at import
on a uniform grid in ``ln(min(A,B)/max(A,B))`` and stored as a cubic spline (:data:`HERTZ_TABLE`,
evaluated by the compiled kernels of :mod:`rollerrig.rig_model.contact.kernels`). The spline reproduces the
direct root-find to better than 1e-9 relative
(``tests/test_hertz.py`` checks < 1e-8 at random ratios), so no root-finding happens per call.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.interpolate import CubicSpline
from scipy.optimize import brentq
from scipy.special import ellipe, ellipkm1

from rollerrig.rig_model.contact.kernels import forces as force_kernel

#: Smallest accepted curvature ratio min(A,B)/max(A,B); below it the contact is practically a
#: line contact (g = b/a ~ 3e-4) and the Hertz point-contact solution does not apply.
MIN_CURVATURE_RATIO = 1.0e-6

_GRID_POINTS = 1501
_LN_G_RANGE = (math.log(1.0e-5), 0.0)


@dataclass(frozen=True, slots=True)
class HertzShape:
    """Dimensionless Hertz coefficients for one curvature ratio (see module docstring).

    ``g = n/m`` is minor/major semi-axis ratio; ``m, n`` the semi-axis coefficients; ``r_delta``
    the approach coefficient; ``kappa`` the stiffness coefficient.
    """

    ratio: float
    g: float
    m: float
    n: float
    r_delta: float
    kappa: float


def _ratio_of_g(g: np.ndarray | float) -> np.ndarray | float:
    """Curvature ratio min(A,B)/max(A,B) producing the semi-axis ratio ``g`` (Hertz)."""
    g2 = np.asarray(g, dtype=float) ** 2
    k_int = ellipkm1(g2)  # K(e) with e^2 = 1 - g^2, accurate for small g
    e_int = ellipe(1.0 - g2)
    return (k_int - e_int) / (e_int / g2 - k_int)


def _shape_of_g(g: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Closed-form ``m, n, r_delta, kappa`` for the semi-axis ratio ``g``."""
    g2 = g**2
    k_int = ellipkm1(g2)
    e_int = ellipe(1.0 - g2)
    m = (2.0 * e_int / (math.pi * g2)) ** (1.0 / 3.0)
    r_delta = (2.0 / math.pi) ** (2.0 / 3.0) * g ** (2.0 / 3.0) * k_int * e_int ** (-1.0 / 3.0)
    kappa = (4.0 / 3.0) * r_delta**-1.5
    return m, m * g, r_delta, kappa


def check_curvature_sums(A: float, B: float) -> float:
    """The ratio ``min(A, B) / max(A, B)``; raises ValueError unless both curvature sums are
    positive and finite and the ratio is at least :data:`MIN_CURVATURE_RATIO` (point contact)."""
    if not (A > 0.0 and B > 0.0 and math.isfinite(A) and math.isfinite(B)):
        raise ValueError(
            f"hertz: curvature sums must be positive and finite (convex contact), got A={A!r}, B={B!r}"
        )
    ratio = A / B if A <= B else B / A
    if not (MIN_CURVATURE_RATIO <= ratio <= 1.0):
        raise ValueError(
            f"hertz: curvature ratio min(A,B)/max(A,B) = {ratio!r} outside "
            f"[{MIN_CURVATURE_RATIO}, 1] (near line contact)"
        )
    return ratio


def ellipse_shape_exact(A: float, B: float) -> HertzShape:
    """Hertz coefficients for curvature sums ``A, B`` [1/m] by direct root-finding (Brent).

    Reference implementation of the closed form; the solver uses :func:`ellipse_shape`.
    """
    ratio = check_curvature_sums(A, B)
    if ratio >= 1.0 - 1e-10:  # circle; the closed form is 0/0 at g = 1
        g = 1.0
    else:
        ln_g = brentq(
            lambda u: float(_ratio_of_g(math.exp(u))) - ratio,
            _LN_G_RANGE[0],
            -1e-12,
            xtol=1e-15,
            rtol=4 * np.finfo(float).eps,
        )
        g = math.exp(ln_g)
    if g == 1.0:
        return HertzShape(ratio, 1.0, 1.0, 1.0, 1.0, 4.0 / 3.0)
    m, n, r_delta, kappa = (float(v) for v in _shape_of_g(np.array(g)))
    return HertzShape(ratio, g, m, n, r_delta, kappa)


def _build_spline() -> tuple[float, float, list[tuple[float, ...]]]:
    """Root-find g on a uniform grid in t = ln(ratio) and fit cubic splines of ln m, ln n, ln kappa.

    Returns ``(t0, 1/h, coefficients)`` with one 12-tuple of Horner coefficients per interval.
    """
    t = np.linspace(math.log(MIN_CURVATURE_RATIO), 0.0, _GRID_POINTS)
    target = np.exp(t[:-1])
    # vectorised bisection on u = ln g; ratio(g) increases monotonically with g
    lo = np.full(target.shape, _LN_G_RANGE[0])
    hi = np.full(target.shape, -1e-14)
    for _ in range(64):
        mid = 0.5 * (lo + hi)
        above = _ratio_of_g(np.exp(mid)) > target
        hi = np.where(above, mid, hi)
        lo = np.where(above, lo, mid)
    g = np.exp(0.5 * (lo + hi))
    m, n, _, kappa = _shape_of_g(g)
    values = np.column_stack([np.log(m), np.log(n), np.log(kappa)])
    values = np.vstack([values, [0.0, 0.0, math.log(4.0 / 3.0)]])  # ratio = 1: circle
    spline = CubicSpline(t, values, axis=0)
    c = spline.c  # shape (4, intervals, 3), highest power first
    coeffs = [tuple(float(c[p, i, q]) for q in range(3) for p in range(4)) for i in range(c.shape[1])]
    return float(t[0]), 1.0 / float(t[1] - t[0]), coeffs


_T0, _INV_H, _COEFFS = _build_spline()

#: The spline as the flat table of the compiled kernels: ``[t0, 1/h, h, n, 12 n coefficients]``
#: (``rollerrig.rig_model.force_kernel.hertz_log_shape``).
HERTZ_TABLE = np.ascontiguousarray(
    np.concatenate([[_T0, _INV_H, 1.0 / _INV_H, float(len(_COEFFS))], np.asarray(_COEFFS).ravel()])
)


def ellipse_shape(A: float, B: float) -> HertzShape:
    """Hertz coefficients for curvature sums ``A, B`` [1/m] from the precomputed spline."""
    ratio = check_curvature_sums(A, B)
    ln_m, ln_n, ln_kappa = force_kernel.hertz_log_shape(HERTZ_TABLE, ratio)
    kappa = math.exp(ln_kappa)
    m = math.exp(ln_m)
    n = math.exp(ln_n)
    return HertzShape(ratio, n / m, m, n, (0.75 * kappa) ** (-2.0 / 3.0), kappa)


def effective_modulus(youngs_modulus: float, poisson_ratio: float) -> float:
    """E* [Pa] for two bodies of the same steel: ``1/E* = 2 (1 - nu^2) / E``."""
    return youngs_modulus / (2.0 * (1.0 - poisson_ratio**2))


def curvature_sums(
    curvature_wheel: tuple[float, float], curvature_roller: tuple[float, float]
) -> tuple[float, float]:
    """Relative curvature sums ``(A, B)`` [1/m] from principal curvatures (rolling, lateral).

    ``A = (k_wl + k_rl)/2`` (both rolling radii count on a roller), ``B = (k_wt + k_rt)/2``.
    """
    return force_kernel.curvature_sums(*curvature_wheel, *curvature_roller)


def _axes_along_xy(A: float, B: float, major: float, minor: float) -> tuple[float, float]:
    """(a along x, b along y): the major axis lies along the smaller curvature."""
    return (major, minor) if A <= B else (minor, major)


def hertz_stiffness(A: float, B: float, e_star: float) -> float:
    """``k_h`` [N/m^1.5] of ``N = k_h delta^(3/2)`` (eq. (13))."""
    return ellipse_shape(A, B).kappa * e_star / math.sqrt(A + B)


def semi_axes_from_force(A: float, B: float, normal_force: float, e_star: float) -> tuple[float, float]:
    """Semi-axes ``(a, b)`` [m] (a along rolling x) for the normal force ``N`` [N]."""
    shape = ellipse_shape(A, B)
    scale = (3.0 * max(normal_force, 0.0) / (4.0 * e_star * (A + B))) ** (1.0 / 3.0)
    return _axes_along_xy(A, B, shape.m * scale, shape.n * scale)


def penetration_from_force(A: float, B: float, normal_force: float, e_star: float) -> float:
    """Normal approach ``delta`` [m] (positive) for the normal force ``N`` [N]."""
    shape = ellipse_shape(A, B)
    f = 3.0 * max(normal_force, 0.0) / (4.0 * e_star)
    return shape.r_delta * (f * f * (A + B)) ** (1.0 / 3.0)


def hertz_patch(A: float, B: float, depth: float, e_star: float) -> tuple[float, float, float]:
    """Stiffness and contact ellipse for the approach ``depth`` = |p_n| [m] (hot path).

    Returns ``(k_h, a, b)``: ``k_h`` [N/m^1.5] and semi-axes [m] with ``a`` along rolling x,
    from ``major = m_h sqrt(depth / (r_delta (A + B)))`` (the semi-axes of the elastic force
    ``k_h depth^1.5``, i.e. without the damping term of eq. (13)).
    """
    check_curvature_sums(A, B)
    return force_kernel.hertz_patch(HERTZ_TABLE, A, B, depth, e_star)


#: Eq. (13), ``N = k_h |p_n|^(3/2) - k_v v_n`` clipped to ``N >= 0``:
#: ``normal_force(penetration p_n [m] (negative in overlap), normal_velocity v_n [m/s]
#: (positive when the bodies separate), stiffness k_h [N/m^1.5], damping k_v [N s/m])``.
normal_force = force_kernel.normal_force
