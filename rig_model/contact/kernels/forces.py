"""Contact forces as compiled (numba) kernels, paper eqs (13)-(15); the checked public faces are
:mod:`rollerrig.rig_model.contact.forces`, :mod:`rollerrig.rig_model.contact.hertz` and
:mod:`rollerrig.rig_model.contact.kalker`.

:func:`wrench_into`: creepages from the rigid-body velocities at the contact point, the Hertz patch
(:func:`hertz_patch`, the spline of :mod:`rollerrig.rig_model.contact.hertz`), Kalker's linear
coefficients (:func:`creep_coefficients`, the table of :mod:`rollerrig.rig_model.contact.kalker`) and the
Shen-Hedrick-Elkins saturation (:func:`she_saturation`).

Tables (flat float64 arrays):

* Hertz (``rollerrig.rig_model.contact.hertz.HERTZ_TABLE``): ``[t0, 1/h, h, n, 12 n spline coefficients]``;
* Kalker (``rollerrig.rig_model.contact.kalker.KALKER_TABLE``): two halves (a <= b, a >= b) of 10 rows of
  12 values ``C(nu_j, coef_k)`` at ``4 j + k``.

Interpreted with ``NUMBA_DISABLE_JIT=1`` like the detection kernels
(:mod:`rollerrig.rig_model.contact.kernels.detection`).
"""

from __future__ import annotations

import math

import numpy as np
from numba import float64, literal_unroll, njit, void

Arr = np.ndarray

# ---------------------------------------------------------------------------------------------
# Contact forces (paper eqs (13)-(15))
# ---------------------------------------------------------------------------------------------

#: Output of :func:`wrench_into`: ``force_on_wheel (3), moment_on_wheel (3), moment_on_roller (3),
#: N, Tx, Ty, M_sp, xi, eta, phi, a, b, point (3)``, then a status: 0 ok, 1 non-finite input,
#: 2 Hertz or Kalker input out of range, 3 a vector not of size 3 (the caller raises the error).
N_WRENCH_OUT = 22
WRENCH_OK, WRENCH_NOT_FINITE, WRENCH_OUT_OF_RANGE, WRENCH_BAD_SHAPE = 0, 1, 2, 3

#: Offset of the second Kalker table half (a >= b) in the Kalker table.
KALKER_HALF = 120


@njit(cache=True, error_model="numpy", _nrt=False)
def curvature_sums(kw_long: float, kw_lat: float, kr_long: float, kr_lat: float) -> tuple[float, float]:
    """Relative curvature sums ``(A, B)`` [1/m]: ``A = (k_wl + k_rl)/2`` (both rolling radii
    count on a roller), ``B = (k_wt + k_rt)/2``."""
    return 0.5 * (kw_long + kr_long), 0.5 * (kw_lat + kr_lat)


@njit(cache=True, error_model="numpy", _nrt=False)
def hertz_in_range(A: float, B: float, min_curvature_ratio: float) -> bool:  # noqa: N803
    """Both curvature sums positive and finite, ratio ``min/max`` in ``[min_ratio, 1]``."""
    if not (A > 0.0 and B > 0.0 and math.isfinite(A) and math.isfinite(B)):
        return False
    ratio = A / B if A <= B else B / A
    return min_curvature_ratio <= ratio and ratio <= 1.0


@njit(cache=True, error_model="numpy", _nrt=False)
def hertz_log_shape(table: Arr, ratio: float) -> tuple[float, float, float]:
    """Spline values ``ln m, ln n, ln kappa`` of the Hertz shape at the curvature ratio."""
    t0, inv_h, h, last = table[0], table[1], table[2], int(table[3]) - 1
    s_t = (math.log(ratio) - t0) * inv_h
    i = min(int(s_t), last)
    d = (s_t - i) * h
    c = 4 + 12 * i
    ln_m = ((table[c] * d + table[c + 1]) * d + table[c + 2]) * d + table[c + 3]
    ln_n = ((table[c + 4] * d + table[c + 5]) * d + table[c + 6]) * d + table[c + 7]
    ln_kappa = ((table[c + 8] * d + table[c + 9]) * d + table[c + 10]) * d + table[c + 11]
    return ln_m, ln_n, ln_kappa


@njit(cache=True, error_model="numpy", _nrt=False)
def hertz_patch(table: Arr, A: float, B: float, depth: float, e_star: float) -> tuple[float, float, float]:  # noqa: N803
    """``(k_h, a, b)``: Hertz stiffness [N/m^1.5] and semi-axes [m] (``a`` along rolling x) for
    the approach ``depth`` [m], ``major = m_h sqrt(depth / (r_delta (A + B)))`` with
    ``r_delta^(-1/2) = (3 kappa / 4)^(1/3)``; the curvature sums must be in range."""
    ratio = A / B if A <= B else B / A
    ln_m, ln_n, ln_kappa = hertz_log_shape(table, ratio)
    kappa = math.exp(ln_kappa)
    apb = A + B
    scale = (0.75 * kappa) ** (1.0 / 3.0) * math.sqrt(depth / apb)
    major = math.exp(ln_m) * scale
    minor = math.exp(ln_n) * scale
    a, b = (major, minor) if A <= B else (minor, major)
    return kappa * e_star / math.sqrt(apb), a, b


@njit(cache=True, error_model="numpy", _nrt=False)
def normal_force(penetration: float, normal_velocity: float, stiffness: float, damping: float) -> float:
    """Eq. (13): ``N = k_h |p_n|^(3/2) - k_v v_n``, clipped to ``N >= 0`` (never pulling); zero
    without overlap (``p_n >= 0``)."""
    if penetration >= 0.0:
        return 0.0
    force = stiffness * (-penetration) ** 1.5 - damping * normal_velocity
    return force if force > 0.0 else 0.0


@njit(cache=True, error_model="numpy", _nrt=False)
def _kalker_interpolate(table: Arr, base: int, g: float, w0: float, w1: float, w2: float, k: int) -> float:
    """Coefficient ``k`` (C11, C22, C23, C33) of one table half at ``g``: linear in ``g`` at each
    ``nu`` node, then the parabola in ``nu`` through the three nodes fitted to ``1/C``."""
    s = g * 10.0 - 1.0
    i = min(max(int(s), 0), 8)
    f = s - i
    e = 1.0 - f
    lo = base + 12 * i
    hi = lo + 12
    return 1.0 / (
        w0 / (e * table[lo + k] + f * table[hi + k])
        + w1 / (e * table[lo + 4 + k] + f * table[hi + 4 + k])
        + w2 / (e * table[lo + 8 + k] + f * table[hi + 8 + k])
    )


@njit(cache=True, error_model="numpy", _nrt=False)
def kalker_coefficients(table: Arr, a_over_b: float, nu: float) -> tuple[float, float, float, float]:
    """Kalker's ``(C11, C22, C23, C33)`` for ``a/b > 0`` and ``0 <= nu <= 0.5`` (see
    :mod:`rollerrig.rig_model.contact.kalker`): table interpolation for ``g = min(a/b, b/a) >= 0.1``,
    CONTACT's asymptotes below (C33 clamped to its ``g = 0.1`` value)."""
    a_lt_b = a_over_b <= 1.0
    g = a_over_b if a_lt_b else 1.0 / a_over_b
    base = 0 if a_lt_b else KALKER_HALF
    w0 = (nu - 0.25) * (nu - 0.5) * 8.0
    w1 = -(nu - 0.5) * nu * 16.0
    w2 = nu * (nu - 0.25) * 8.0
    if g >= 0.1:
        return (
            _kalker_interpolate(table, base, g, w0, w1, w2, 0),
            _kalker_interpolate(table, base, g, w0, w1, w2, 1),
            _kalker_interpolate(table, base, g, w0, w1, w2, 2),
            _kalker_interpolate(table, base, g, w0, w1, w2, 3),
        )
    c33 = _kalker_interpolate(table, base, 0.1, w0, w1, w2, 3)
    if a_lt_b:
        c11 = math.pi**2 / (4.0 * (1.0 - nu))
        c22 = math.pi**2 / 4.0
        c23 = math.pi * math.sqrt(g) / (3.0 * (1.0 - nu)) * (1.0 + nu * (math.log(16.0 / g) - 5.0))
    else:
        el = math.log(16.0 / g**2)
        c11 = 2.0 * math.pi / ((el - 2.0 * nu) * g) * (1.0 + (3.0 - math.log(4.0)) / (el - 2.0 * nu))
        d = (1.0 - nu) * el + 2.0 * nu
        c22 = 2.0 * math.pi / g * (1.0 + (1.0 - nu) * (3.0 - math.log(4.0)) / d) / d
        c23 = 2.0 * math.pi / (3.0 * g**1.5 * ((1.0 - nu) * el - 2.0 + 4.0 * nu))
    return c11, c22, c23, c33


@njit(cache=True, error_model="numpy", _nrt=False)
def creep_coefficients(
    table: Arr, a: float, b: float, shear_modulus: float, nu: float
) -> tuple[float, float, float, float]:
    """``(f11 [N], f22 [N], f23 [N m], f33 [N m^2])`` for semi-axes ``a`` (rolling), ``b`` > 0:
    ``f11 = G c^2 C11, f22 = G c^2 C22, f23 = G c^3 C23, f33 = G c^4 C33``, ``c = sqrt(a b)``."""
    c11, c22, c23, c33 = kalker_coefficients(table, a / b, nu)
    c2 = a * b
    gc2 = shear_modulus * c2
    cc = math.sqrt(c2)
    return gc2 * c11, gc2 * c22, gc2 * cc * c23, gc2 * c2 * c33


@njit(cache=True, error_model="numpy", _nrt=False)
def she_saturation(linear_resultant: float, saturation_force: float) -> float:
    """Shen-Hedrick-Elkins factor ``eps`` of eq. (15) for ``|T*|`` and ``T_s = mu N`` [N]:
    ``eps |T*| = T_s (1 - (1 - u/3)^3)`` for ``u = |T*|/T_s <= 3``, ``= T_s`` beyond."""
    if saturation_force <= 0.0:
        return 0.0
    u = linear_resultant / saturation_force
    return 1.0 - u / 3.0 + u * u / 27.0 if u <= 3.0 else 1.0 / u


_VEC = float64[:]
#: the one signature (the Python face's type gate: what it cannot take raises TypeError)
_WRENCH_SIGNATURE = void(float64[::1], *(_VEC,) * 11, *(float64,) * 11, float64[::1], float64[::1], float64)


@njit(_WRENCH_SIGNATURE, cache=True, error_model="numpy", _nrt=False)
def wrench_into(
    out: np.ndarray,
    p_wheel: np.ndarray,
    p_roller: np.ndarray,
    normal: np.ndarray,
    tangent_long: np.ndarray,
    tangent_lat: np.ndarray,
    wheel_origin: np.ndarray,
    wheel_velocity: np.ndarray,
    wheel_omega: np.ndarray,
    roller_origin: np.ndarray,
    roller_velocity: np.ndarray,
    roller_omega: np.ndarray,
    penetration: float,
    kw0: float,
    kw1: float,
    kr0: float,
    kr1: float,
    mu: float,
    damping: float,
    min_speed: float,
    e_star: float,
    shear: float,
    nu: float,
    hertz_table: np.ndarray,
    kalker_table: np.ndarray,
    min_curvature_ratio: float,
) -> None:
    """Force and moments of one contact into ``out`` (``N_WRENCH_OUT`` values, overwritten), for
    ``rollerrig.rig_model.contact.forces.contact_wrench`` and the rig's pair kernel: the contact's
    vectors and the motions (float64 arrays of size 3, roller frame), penetration and curvatures,
    ``mu, damping, V_min, E*, G, nu``, the Hertz and Kalker tables and ``hertz.MIN_CURVATURE_RATIO``.

    Creepages: ``dv = v_wheel(P) - v_roller(P)`` at the mid point ``P`` of the two contact
    points, ``V = max((|v_wheel.t_long| + |v_roller.t_long|) / 2, V_min)``,
    ``xi = dv.t_long / V``, ``eta = dv.t_lat / V``, ``phi = (omega_w - omega_r).n / V``; Kalker
    (eq. (14)) ``Tx* = -f11 xi``, ``Ty* = -f22 eta - s f23 phi``, ``M_sp* = s f23 eta - f33 phi``
    with ``s = +1`` when (rolling direction, t_lat, n) is right-handed; SHE saturation (eq. (15))
    of the resultant to ``mu N``, the same factor on ``M_sp``."""
    out[:] = 0.0
    vectors = (
        p_wheel, p_roller, normal, tangent_long, tangent_lat, wheel_origin, wheel_velocity, wheel_omega,
        roller_origin, roller_velocity, roller_omega,
    )  # fmt: skip
    total = penetration + kw0 + kw1 + kr0 + kr1
    for v in literal_unroll(vectors):
        if v.size != 3:
            out[21] = WRENCH_BAD_SHAPE
            return
        total += v[0] + v[1] + v[2]
    if not math.isfinite(total):
        out[21] = WRENCH_NOT_FINITE
        return
    pwx, pwy, pwz = p_wheel[0], p_wheel[1], p_wheel[2]
    prx, pry, prz = p_roller[0], p_roller[1], p_roller[2]
    nx, ny, nz = normal[0], normal[1], normal[2]
    lx, ly, lz = tangent_long[0], tangent_long[1], tangent_long[2]
    tx, ty, tz = tangent_lat[0], tangent_lat[1], tangent_lat[2]
    owx, owy, owz = wheel_origin[0], wheel_origin[1], wheel_origin[2]
    vwx, vwy, vwz = wheel_velocity[0], wheel_velocity[1], wheel_velocity[2]
    wwx, wwy, wwz = wheel_omega[0], wheel_omega[1], wheel_omega[2]
    orx, ory, orz = roller_origin[0], roller_origin[1], roller_origin[2]
    vrx, vry, vrz = roller_velocity[0], roller_velocity[1], roller_velocity[2]
    wrx, wry, wrz = roller_omega[0], roller_omega[1], roller_omega[2]
    px, py, pz = 0.5 * (pwx + prx), 0.5 * (pwy + pry), 0.5 * (pwz + prz)
    out[18], out[19], out[20] = px, py, pz
    if penetration >= 0.0:
        return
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
    if speed < min_speed:
        speed = min_speed
    xi = (dvx * lx + dvy * ly + dvz * lz) / speed
    eta = (dvx * tx + dvy * ty + dvz * tz) / speed
    phi = ((wwx - wrx) * nx + (wwy - wry) * ny + (wwz - wrz) * nz) / speed
    normal_velocity = dvx * nx + dvy * ny + dvz * nz
    # normal problem, eq. (13)
    A, B = curvature_sums(kw0, kw1, kr0, kr1)
    if not hertz_in_range(A, B, min_curvature_ratio):
        out[21] = WRENCH_OUT_OF_RANGE
        return
    k_h, a, b = hertz_patch(hertz_table, A, B, -penetration, e_star)
    n_force = normal_force(penetration, normal_velocity, k_h, damping)
    # tangential problem, eqs. (14)-(15)
    if not (a > 0.0 and b > 0.0):
        out[21] = WRENCH_OUT_OF_RANGE
        return
    f11, f22, f23, f33 = creep_coefficients(kalker_table, a, b, shear, nu)
    lat_dot_n_x_long = tx * (ny * lz - nz * ly) + ty * (nz * lx - nx * lz) + tz * (nx * ly - ny * lx)
    sgn = -1.0 if (wheel_long + roller_long > 0.0) == (lat_dot_n_x_long > 0.0) else 1.0
    t_long = -f11 * xi
    t_lat = -f22 * eta - sgn * f23 * phi
    m_spin = sgn * f23 * eta - f33 * phi
    eps = she_saturation(math.hypot(t_long, t_lat), mu * n_force)
    t_long *= eps
    t_lat *= eps
    m_spin *= eps
    fx = n_force * nx + t_long * lx + t_lat * tx
    fy = n_force * ny + t_long * ly + t_lat * ty
    fz = n_force * nz + t_long * lz + t_lat * tz
    msx, msy, msz = m_spin * nx, m_spin * ny, m_spin * nz
    out[0], out[1], out[2] = fx, fy, fz
    out[3] = rwy * fz - rwz * fy + msx
    out[4] = rwz * fx - rwx * fz + msy
    out[5] = rwx * fy - rwy * fx + msz
    out[6] = -(rry * fz - rrz * fy) - msx
    out[7] = -(rrz * fx - rrx * fz) - msy
    out[8] = -(rrx * fy - rry * fx) - msz
    out[9], out[10], out[11], out[12] = n_force, t_long, t_lat, m_spin
    out[13], out[14], out[15], out[16], out[17] = xi, eta, phi, a, b
    return
