"""Contact detection between two surfaces of revolution as compiled (numba) kernels, paper eqs
(1)-(12); the checked public face is :mod:`rollerrig.rig_model.contact.detection`.

``F(y_w)`` of eq (12) is sampled on a fixed wheel grid for both branches of eq (9) and every
roller piece (:func:`scan`: the roller tables interpolated and clamped at the piece ends), sign
changes are bracketed (cut at a piece end), near-double roots are searched by successive
parabolic interpolation, brackets are refined by a safeguarded secant on the exact ``F``
(pruned when the gap is far above ``max_penetration``), the roller is inverted by Newton, the
acceptance tests (``|F|``, inside the piece, parallelism of the normals and of the distance
vector, indentation, convexity) are applied and duplicate roots merged (:func:`detect`).

Data layout (flat float64 arrays, so that a call passes few arguments):

* profile (:func:`pack_profile` of a :class:`rollerrig.rig_model.profiles.KernelData`):
  ``[kind, scale, offset, p0, p1, n, x0 (n), breaks (n - 1), coef (7 n, row-major)]``, then for
  a spline with interior breakpoints the interval lookup ``[u_low, buckets / width, buckets,
  start (buckets)]`` (:func:`_bucket_starts`);
* roller pieces (:func:`pack_pieces`): ``[count, then per piece: curved, m, key (m), y (m),
  g (m), start (m)]`` (the tables of ``rollerrig.rig_model.contact.detection.RollerPiece`` and a bucket
  lookup);
* wheel grid: ``(4, n)`` rows ``y_w, w, w w', y_w + w w'``;
* pose inside the kernels: ``R`` row-major then ``O`` (12 values).

The contact kernels (this module, :mod:`.forces`, :mod:`.pairs`) are the only implementation of
the contact geometry and creep maths. They run as plain Python with ``NUMBA_DISABLE_JIT=1``
(the interpreted reference of ``tests/test_contact_interpreted.py``): they therefore never rely
on NaN or infinity coming out of a division by zero or a square root of a negative number, but
test for those cases. All are ``@njit(cache=True)``: the first call in a fresh environment
compiles them (tens of seconds; ``tests/warm_kernels.py``), later processes load the cache from
``__pycache__``.
"""

from __future__ import annotations

import math
import sys

import numpy as np
from numba import njit

from rollerrig.rig_model import kernel_cache, profiles
from rollerrig.rig_model.profiles import KIND_CONE, KIND_CROWN, KIND_CYLINDER, KernelData, Profile

# ---------------------------------------------------------------------------------------------
# Tolerances of the detection (they belong to the algorithm, so they live with it)
# ---------------------------------------------------------------------------------------------

#: Secant tolerance on y_w [m] and maximum iterations.
ROOT_XTOL = 1e-14
ROOT_MAXITER = 40
#: Newton on y_r stops after a step below this [m] (the remaining error is O(step^2)).
NEWTON_YR_TOL = 1e-9
#: Acceptance tolerances: |F| at a root ([m] for curved roller pieces, [-] for straight ones),
#: parallelism of the normals [-] and distance vector off the normal [m].
F_TOL = 1e-9
NORMAL_TOL = 1e-8
DISTANCE_TOL = 1e-9
#: Brackets whose estimated gap exceeds max_penetration by more than this many grid steps are
#: skipped (the gap changes by far less than that across one grid step).
PRUNE_STEPS = 20
#: A grid minimum of |F| smaller than this fraction of the neighbouring variation of F is
#: searched for a pair of roots between grid points (near-tangent F), with at most this many
#: exact evaluations.
TANGENCY_RATIO = 0.25
TANGENCY_MAXITER = 6
#: Roots whose wheel points are closer than this [m] are one contact.
MERGE_DISTANCE = 1e-6
#: Gap-bounded window (:func:`_gap_window`): grid points kept on both sides of the blocks that
#: can hold a contact, grid intervals per block; lateral allowance
#: for ``|y_r - y(p_w)| <= |penetration|`` [m] (penetrations of the rig are ~30 um; 0.2 mm would
#: take 17 times the static wheel load); slack of the gap test [m].
GAP_WINDOW_MARGIN = 3
GAP_BLOCK = 4
GAP_PENETRATION_LATERAL = 2e-4
GAP_TOL = 1e-7
#: Sub-samples per interval when the pose-independent profile maxima are tabulated.
BOUND_SUBSAMPLES = 16

#: Contacts per pair that the scratch of :func:`workspace` keeps (more: rows of their own).
CAPACITY = 4
#: Columns of a contact row returned by :func:`detect` (roller frame, see ContactPoint).
COL_P_WHEEL, COL_P_ROLLER, COL_NORMAL, COL_TANGENT_LONG, COL_TANGENT_LAT = 0, 3, 6, 9, 12
COL_PENETRATION, COL_X_W, COL_Y_W, COL_X_R, COL_Y_R = 15, 16, 17, 18, 19
COL_CURVATURE_WHEEL, COL_CURVATURE_ROLLER = 20, 22
#: Where the root came from: the branch of eq (9) (+1 or -1) and the roller piece's index.
COL_BRANCH, COL_PIECE = 24, 25
N_COLS = 26

_HEAD = 6  # kind, scale, offset, p0, p1, n
Arr = np.ndarray


def _bucket_starts(sorted_values: np.ndarray, buckets: int) -> np.ndarray:
    """For ``buckets`` equal buckets of ``[v[0], v[-1]]``: the number of values at or below each
    bucket's lower end minus one, clipped to ``[0, size - 2]`` (where a lookup starts its walk)."""
    v = sorted_values
    lower = v[0] + (v[-1] - v[0]) * np.arange(buckets) / buckets
    return np.clip(np.searchsorted(v, lower, side="right") - 1, 0, max(v.size - 2, 0)).astype(float)


def pack_profile(data: KernelData) -> np.ndarray:
    """Flat array of a profile for :func:`profile_eval` (layout in the module docstring)."""
    params = np.zeros(2)
    params[: data.params.size] = data.params
    n = data.x0.size
    head = [float(data.kind), float(data.scale), float(data.offset), params[0], params[1], float(n)]
    parts = [np.asarray(head), data.x0, data.breaks, np.asarray(data.coef).ravel()]
    breaks = np.asarray(data.breaks, dtype=float)
    if breaks.size >= 2:
        if not np.all(np.diff(breaks) > 0.0):
            raise ValueError("pack_profile: the spline's breakpoints must increase strictly")
        buckets = breaks.size
        parts += [np.array([breaks[0], buckets / (breaks[-1] - breaks[0]), float(buckets)])]
        parts += [_bucket_starts(breaks, buckets)]
    return np.ascontiguousarray(np.concatenate(parts))


def pack_pieces(pieces: list[tuple[bool, np.ndarray, np.ndarray, np.ndarray]]) -> np.ndarray:
    """Flat array of the roller pieces ``(curved, key, y_tab, g_tab)`` for :func:`detect`, each
    with its interval lookup for :func:`_interp` (``m`` buckets)."""
    parts: list[np.ndarray] = [np.array([float(len(pieces))])]
    for curved, key, y_tab, g_tab in pieces:
        m = key.size
        start = _bucket_starts(key, m)
        parts += [np.array([1.0 if curved else 0.0, float(m)]), key, y_tab, g_tab, start]
    return np.ascontiguousarray(np.concatenate(parts))


# ---------------------------------------------------------------------------------------------
# Detection (paper eqs (1)-(12); rollerrig.rig_model.contact)
# ---------------------------------------------------------------------------------------------


@njit(cache=True, error_model="numpy", _nrt=False)
def profile_eval(prof: np.ndarray, y: float) -> tuple[float, float, float]:
    """``(w, w', w'')`` at ``y`` of a packed profile (what ``Profile.eval`` gives)."""
    kind = int(prof[0])
    scale = prof[1]
    u = scale * y + prof[2]
    if kind == KIND_CYLINDER:
        return prof[3], 0.0, 0.0
    if kind == KIND_CONE:
        return prof[3] - prof[4] * u, -prof[4] * scale, 0.0
    if kind == KIND_CROWN:
        rho = prof[4]
        root = math.sqrt(rho * rho - u * u)
        return prof[3] - rho + root, (-u / root) * scale, -(rho * rho) / (root * root * root)
    n = int(prof[5])
    i_br = _HEAD + n
    lo = _spline_interval(prof, i_br, n - 1, u)
    i_c = i_br + n - 1 + lo
    t = u - prof[_HEAD + lo]
    c3, c2, c1, c0 = prof[i_c], prof[i_c + n], prof[i_c + 2 * n], prof[i_c + 3 * n]
    c3x3, c2x2, c3x6 = prof[i_c + 4 * n], prof[i_c + 5 * n], prof[i_c + 6 * n]
    return ((c3 * t + c2) * t + c1) * t + c0, ((c3x3 * t + c2x2) * t + c1) * scale, c3x6 * t + c2x2


@njit(cache=True, error_model="numpy", _nrt=False)
def _spline_interval(prof: np.ndarray, i_br: int, n_br: int, u: float) -> int:
    """``bisect_right`` of ``u`` on the ``n_br`` interior breakpoints at ``prof[i_br:]``: the
    number of them at or below ``u`` (``n_br`` for NaN), found from the bucket table after the
    coefficients (:func:`pack_profile`) and a short walk."""
    if n_br < 2 or u != u:
        return n_br if (u != u or (n_br == 1 and prof[i_br] <= u)) else 0
    i_bk = i_br + 8 * n_br + 7  # after breaks (n_br) and coef (7 (n_br + 1))
    b = (u - prof[i_bk]) * prof[i_bk + 1]
    buckets = int(prof[i_bk + 2])
    k = buckets - 1 if b >= buckets else (int(b) if b > 0.0 else 0)
    j = int(prof[i_bk + 3 + k]) + 1  # a count at or below the bucket's lower end
    while j > 0 and u < prof[i_br + j - 1]:
        j -= 1
    while j < n_br and prof[i_br + j] <= u:
        j += 1
    return j


@njit(cache=True, error_model="numpy", _nrt=False)
def _bucket_interval(keys: np.ndarray, start: np.ndarray, inv_dk: float, x: float) -> int:
    """The ``j`` with ``keys[j] <= x < keys[j + 1]`` for ``keys[0] <= x < keys[-1]``: from the
    bucket table ``start`` of :func:`pack_pieces` (``inv_dk = start.size / (keys[-1] - keys[0])``)
    and a short walk."""
    j = int(start[min(int((x - keys[0]) * inv_dk), start.size - 1)])
    while j > 0 and keys[j] > x:  # rounding of the bucket index
        j -= 1
    while keys[j + 1] <= x:
        j += 1
    return j


@njit(cache=True, error_model="numpy", _nrt=False)
def _count_at_or_below(keys: np.ndarray, start: np.ndarray, x: float) -> int:
    """``bisect_right(keys, x)`` (``keys.size`` for NaN) from the bucket table ``start`` of
    :func:`pack_pieces` (:func:`_bucket_interval`)."""
    m = keys.size
    if not x >= keys[0]:
        return m if x != x else 0
    if x >= keys[m - 1]:
        return m
    return _bucket_interval(keys, start, start.size / (keys[m - 1] - keys[0]), x) + 1


@njit(cache=True, error_model="numpy", _nrt=False)
def _interp(x: np.ndarray, xp: np.ndarray, fp: np.ndarray, start: np.ndarray, out: np.ndarray) -> None:
    """``out = np.interp(x, xp, fp)`` (same formula and end clamping; NaN stays NaN). The
    interval is found from ``start`` (:func:`pack_pieces`: for ``nb`` equal buckets of
    ``[xp[0], xp[-1]]``, the last table index at or below each bucket's lower end;
    :func:`_bucket_interval`)."""
    m = xp.size
    inv_dk = start.size / (xp[m - 1] - xp[0])
    for i in range(x.size):
        v = x[i]
        if v != v:  # NaN
            out[i] = v
            continue
        if v < xp[0]:
            out[i] = fp[0]
            continue
        if v >= xp[m - 1]:
            out[i] = fp[m - 1]
            continue
        j = _bucket_interval(xp, start, inv_dk, v)  # xp[j] <= v < xp[j + 1]
        if xp[j] == v:
            out[i] = fp[j]
            continue
        slope = (fp[j + 1] - fp[j]) / (xp[j + 1] - xp[j])
        res = slope * (v - xp[j]) + fp[j]
        if res != res:  # NaN, as numpy: try from the other end
            res = slope * (v - xp[j + 1]) + fp[j + 1]
            if res != res and fp[j] == fp[j + 1]:
                res = fp[j]
        out[i] = res


@njit(cache=True, error_model="numpy", _nrt=False)
def _line(wheel: np.ndarray, yw: float, sg: float, pose: np.ndarray) -> tuple[bool | float, ...]:
    """Wheel normal line at ``y_w`` on branch ``sg`` of eq (9); ``ok`` False where the branch is
    not real or not a lower-half contact (``s > 0`` and ``N_z < 0`` are required).

    Returns ``(ok, xw, s, nx, ny, nz, h, slope, y_axis, qx, qz, w, wp, wpp)``."""
    nan = math.nan
    r11, r12, r13, r21, r22, r23 = pose[0], pose[1], pose[2], pose[3], pose[4], pose[5]
    r31, r32, r33, gx, gy, gz = pose[6], pose[7], pose[8], pose[9], pose[10], pose[11]
    w, wp, wpp = profile_eval(wheel, yw)
    ww = w * wp
    a = yw + ww
    qx, qy, qz = gx + r12 * a, gy + r22 * a, gz + r32 * a
    b = qx * r33 - qz * r13
    c = qx * r31 - qz * r11
    rho = math.hypot(b, c)
    if rho == 0.0:
        return False, nan, nan, nan, nan, nan, nan, nan, nan, nan, nan, nan, nan, nan
    c0 = -ww * (qx * r32 - qz * r12) / (w * rho)
    if not (c0 >= -1.0 and c0 <= 1.0):  # also NaN
        return False, nan, nan, nan, nan, nan, nan, nan, nan, nan, nan, nan, nan, nan
    sa = sg * math.sqrt(1.0 - c0 * c0)
    xw = w * (sa * b - c0 * c) / rho
    s = w * (c0 * b + sa * c) / rho
    nx = r11 * xw - r12 * ww - r13 * s
    ny = r21 * xw - r22 * ww - r23 * s
    nz = r31 * xw - r32 * ww - r33 * s
    if s <= 0.0 or nz >= 0.0:
        return False, nan, nan, nan, nan, nan, nan, nan, nan, nan, nan, nan, nan, nan
    h = math.sqrt(nx * nx + nz * nz)
    return True, xw, s, nx, ny, nz, h, ny / h, qy - qz * ny / nz, qx, qz, w, wp, wpp


@njit(cache=True, error_model="numpy", _nrt=False)
def _roller_at(
    roller: np.ndarray,
    curved: bool,
    keys: np.ndarray,
    ys: np.ndarray,
    start: np.ndarray,
    slope: float,
    y_axis: float,
) -> tuple[float, float, bool]:
    """Exact ``(y_r, F, inside)`` on a roller piece for a wheel normal line of slope ``S`` meeting
    the roller axis at ``Y``; outside the piece ``y_r`` is clamped to its end (see :func:`scan`)."""
    key = slope if curved else y_axis
    j = _count_at_or_below(keys, start, key)
    inside = 0 < j < keys.size
    if not inside:
        yr = ys[0] if j == 0 else ys[ys.size - 1]
        r, rp, _ = profile_eval(roller, yr)
        return yr, (y_axis - (yr + r * rp) if curved else slope - rp), False
    k0, k1 = keys[j - 1], keys[j]
    yr = ys[j - 1] + (key - k0) * (ys[j] - ys[j - 1]) / (k1 - k0)
    g = dg = rp = rpp = step = 0.0
    for _ in range(8):  # Newton: r'(y_r) = S (curved) or g(y_r) = y_r + r r' = Y (straight)
        r, rp, rpp = profile_eval(roller, yr)
        g, dg = yr + r * rp, 1.0 + rp * rp + r * rpp
        step = (rp - slope) / rpp if curved else (g - y_axis) / dg
        yr -= step
        if abs(step) < NEWTON_YR_TOL:
            break
    f = y_axis - (g - dg * step) if curved else slope - (rp - rpp * step)
    return yr, f, inside


@njit(cache=True, error_model="numpy", _nrt=False)
def _eval(
    wheel: Arr, roller: Arr, curved: bool, keys: Arr, ys: Arr, start: Arr, yw: float, sg: float, pose: Arr
) -> tuple[bool | float, ...]:
    """Exact evaluation at ``y_w``: the line of :func:`_line` followed by ``(y_r, F, inside)``;
    ``ok`` False where there is no line."""
    ok, xw, s, nx, ny, nz, h, slope, y_axis, qx, qz, w, wp, wpp = _line(wheel, yw, sg, pose)
    if not ok:
        return ok, xw, s, nx, ny, nz, h, slope, y_axis, qx, qz, w, wp, wpp, math.nan, math.nan, False
    yr, f, inside = _roller_at(roller, curved, keys, ys, start, slope, y_axis)
    return ok, xw, s, nx, ny, nz, h, slope, y_axis, qx, qz, w, wp, wpp, yr, f, inside


@njit(cache=True, error_model="numpy", _nrt=False)
def _f(
    wheel: Arr, roller: Arr, curved: bool, keys: Arr, ys: Arr, start: Arr, yw: float, sg: float, pose: Arr
) -> tuple[bool, float]:
    st = _eval(wheel, roller, curved, keys, ys, start, yw, sg, pose)
    return st[0], st[15]


@njit(cache=True, error_model="numpy", _nrt=False)
def _refine(
    wheel: Arr, roller: Arr, curved: bool, keys: Arr, ys: Arr, start: Arr,
    lo: float, hi: float, flo: float, fhi: float, sg: float, pose: Arr, prune_gap: float,
) -> tuple[bool, float, tuple[bool | float, ...]]:  # fmt: skip
    """Safeguarded secant on ``[lo, hi]`` (grid values ``flo``, ``fhi`` of opposite sign); returns
    ``(ok, y_w, state of _eval)`` with the last exact evaluation, whose step was below
    ``ROOT_XTOL``; not ok if the first (interpolated) point is farther from contact than
    ``prune_gap`` [m] (along the normal line to the roller surface) or the line stops being real."""
    x0, f0 = (lo, flo) if abs(flo) < abs(fhi) else (hi, fhi)
    x1 = lo - flo * (hi - lo) / (fhi - flo) if fhi != flo else lo
    st = _eval(wheel, roller, curved, keys, ys, start, x1, sg, pose)
    if not st[0]:
        return False, x1, st
    nx, ny, nz, h, qx, qz, yr, f1 = st[3], st[4], st[5], st[6], st[9], st[10], st[14], st[15]
    gap = (math.hypot(qx + nx, qz + nz) - profile_eval(roller, yr)[0]) * math.sqrt(h * h + ny * ny) / h
    if gap > prune_gap:
        return False, x1, st
    for _ in range(ROOT_MAXITER):
        if f1 == 0.0:
            return True, x1, st
        if (f1 < 0.0) == (flo < 0.0):
            lo, flo = x1, f1
        else:
            hi, fhi = x1, f1
        x2 = x1 - f1 * (x1 - x0) / (f1 - f0) if f1 != f0 else 0.5 * (lo + hi)
        if not (lo < x2 and x2 < hi):
            x2 = lo - flo * (hi - lo) / (fhi - flo) if fhi != flo else lo  # regula falsi
            if not (lo < x2 and x2 < hi):
                x2 = 0.5 * (lo + hi)
        if abs(x2 - x1) < ROOT_XTOL or hi - lo < ROOT_XTOL:
            return True, x1, st
        x0, f0, x1 = x1, f1, x2
        st = _eval(wheel, roller, curved, keys, ys, start, x1, sg, pose)
        if not st[0]:
            return False, x1, st
        f1 = st[15]
    return False, x1, st


@njit(cache=True, error_model="numpy", _nrt=False)
def _contact(
    roller: Arr, yw: float, st: tuple, pose: Arr, max_penetration: float, sg: float, out_row: Arr
) -> bool:
    """Recover all coordinates at a refined root (of branch ``sg``) and apply the acceptance
    conditions (paper: indentation, convexity, analytic conditions); fills ``out_row`` (columns
    ``COL_*`` but ``COL_PIECE``, which the caller knows) and returns True if accepted."""
    xw, nx, ny, nz, h = st[1], st[3], st[4], st[5], st[6]
    qx, qz, w, wp, wpp, yr, f, inside = st[9], st[10], st[11], st[12], st[13], st[14], st[15], st[16]
    if abs(f) > F_TOL or not inside:
        return False
    r, rp, rpp = profile_eval(roller, yr)
    gy, r22 = pose[10], pose[4]
    pwx = qx + nx
    pwy = gy + r22 * (yw + w * wp) + ny
    pwz = qz + nz
    xr, zr = -r * nx / h, -r * nz / h
    nr_norm = r * math.sqrt(1.0 + rp * rp)
    nrx, nry, nrz = xr / nr_norm, -r * rp / nr_norm, zr / nr_norm
    n_len = math.sqrt(h * h + ny * ny)
    dx, dy, dz = pwx - xr, pwy - yr, pwz - zr
    pen = dx * nrx + dy * nry + dz * nrz
    normal_err = math.sqrt((nrx + nx / n_len) ** 2 + (nry + ny / n_len) ** 2 + (nrz + nz / n_len) ** 2)
    dist_err = math.sqrt((dx - pen * nrx) ** 2 + (dy - pen * nry) ** 2 + (dz - pen * nrz) ** 2)
    if normal_err > NORMAL_TOL or dist_err > DISTANCE_TOL:
        return False  # analytic condition 3: not a true solution of the parallelism conditions
    if not pen < max_penetration:
        return False  # indentation condition
    kw0, kw1 = 1.0 / (w * math.sqrt(1.0 + wp * wp)), -wpp / (1.0 + wp * wp) ** 1.5
    kr0, kr1 = 1.0 / (r * math.sqrt(1.0 + rp * rp)), -rpp / (1.0 + rp * rp) ** 1.5
    if not (kw0 + kr0 > 0.0 and kw1 + kr1 > 0.0):
        return False  # convexity condition
    t_len = math.hypot(xr, zr)
    tl0, tl1, tl2 = zr / t_len, 0.0, -xr / t_len
    out_row[0], out_row[1], out_row[2] = pwx, pwy, pwz
    out_row[3], out_row[4], out_row[5] = xr, yr, zr
    out_row[6], out_row[7], out_row[8] = nrx, nry, nrz
    out_row[9], out_row[10], out_row[11] = tl0, tl1, tl2
    out_row[12] = nry * tl2 - nrz * tl1
    out_row[13] = nrz * tl0 - nrx * tl2
    out_row[14] = nrx * tl1 - nry * tl0
    out_row[15], out_row[16], out_row[17], out_row[18], out_row[19] = pen, xw, yw, xr, yr
    out_row[20], out_row[21], out_row[22], out_row[23] = kw0, kw1, kr0, kr1
    out_row[COL_BRANCH] = sg
    return True


@njit(cache=True, error_model="numpy", _nrt=False)
def _split_tangency(
    wheel: Arr, roller: Arr, curved: bool, keys: Arr, ys: Arr, start: Arr,
    a: float, b: float, c: float, fa: float, fb: float, fc: float, sg: float, pose: Arr,
) -> tuple[bool, float, float]:  # fmt: skip
    """Extremum of ``F`` near grid point ``b`` (successive parabolic interpolation on the exact
    ``F``); returns ``(found, x, f(x))``: if ``F`` changes sign there, the brackets are ``[a, x]``
    and ``[x, c]``."""
    a0, c0 = a, c
    for _ in range(TANGENCY_MAXITER):
        den = (b - a) * (fb - fc) - (b - c) * (fb - fa)
        if den == 0.0:
            return False, 0.0, 0.0
        x = b - 0.5 * ((b - a) ** 2 * (fb - fc) - (b - c) ** 2 * (fb - fa)) / den
        if not (a0 < x and x < c0):
            return False, 0.0, 0.0
        ok, fx = _f(wheel, roller, curved, keys, ys, start, x, sg, pose)
        if not ok:
            return False, 0.0, 0.0
        if (fx < 0.0) != (fb < 0.0) or fx == 0.0:
            return True, x, fx
        if abs(x - b) < 1e-12:
            return False, 0.0, 0.0
        if abs(fx) < abs(fb):  # x is nearer the extremum: keep the three best points
            if x < b:
                c, fc = b, fb
            else:
                a, fa = b, fb
            b, fb = x, fx
        elif x < b:
            a, fa = x, fx
        else:
            c, fc = x, fx
    return False, 0.0, 0.0


@njit(cache=True, error_model="numpy", _nrt=False)
def _add(
    wheel: Arr, roller: Arr, curved: bool, keys: Arr, ys: Arr, start: Arr,
    lo: float, hi: float, flo: float, fhi: float, sg: float, pose: Arr, prune_gap: float,
    max_pen: float, found: Arr, n_found: int,
) -> int:  # fmt: skip
    """Refine one bracket, test the contact and append it to the rows ``found`` unless a duplicate
    (``MERGE_DISTANCE``); returns the new count. ``found`` holds ``capacity(found)`` rows and a
    last one of scratch: a contact beyond the capacity is tested there and counted, not kept (the
    count then exceeds the capacity, and :func:`detect_into` runs again on more rows)."""
    ok, yw, st = _refine(wheel, roller, curved, keys, ys, start, lo, hi, flo, fhi, sg, pose, prune_gap)
    if not ok:
        return n_found
    kept = min(n_found, capacity(found))
    row = found[kept]
    if not _contact(roller, yw, st, pose, max_pen, sg, row):
        return n_found
    for q in range(kept):
        d = math.sqrt((row[0] - found[q, 0]) ** 2 + (row[1] - found[q, 1]) ** 2 + (row[2] - found[q, 2]) ** 2)
        if d < MERGE_DISTANCE:
            return n_found  # multiplicity > 1: one contact
    return n_found + 1


@njit(cache=True, error_model="numpy", _nrt=False)
def capacity(found: Arr) -> int:
    """The contact rows ``found`` can keep: all but its last, the scratch of :func:`_add`."""
    return found.shape[0] - 1


@njit(cache=True, error_model="numpy", _nrt=False)
def _mark_piece(found: Arr, n_before: int, n_found: int, piece: int) -> None:
    """``COL_PIECE`` of the kept rows ``n_before <= q < n_found``."""
    for q in range(n_before, min(n_found, capacity(found))):
        found[q, COL_PIECE] = piece


@njit(cache=True, error_model="numpy")
def workspace(n: int) -> tuple:
    """Scratch arrays of one detection on a wheel grid of ``n`` points: ``(slope, y_axis, f,
    inside, key)`` (2, n), ``g`` (n,), candidates (2 n,) int64, the contact rows
    (``CAPACITY + 1``, N_COLS: :func:`capacity` of them kept, :func:`detect_into` runs again on more
    rows when a pose has more contacts), the 12 pose values
    (:func:`_pose_into`) and (3, 3) plus six 3-vectors for the caller's wheel frame and motions
    (:func:`rollerrig.rig_model.contact.kernels.pairs.rig_pairs`), and two counters: detections
    served by a geometry table, detections that ran the scan
    (:func:`rollerrig.rig_model.contact.kernels.tabulated.detect_tabulated`). Values outside the
    window of a detection are left as they were."""
    return (
        np.empty((2, n)), np.empty((2, n)), np.empty((2, n)), np.empty((2, n), dtype=np.bool_),
        np.empty((2, n)), np.empty(n), np.empty(2 * n, dtype=np.int64), np.empty((CAPACITY + 1, N_COLS)),
        np.empty(12), np.zeros((9, 3)), np.zeros(2),
    )  # fmt: skip


@njit(cache=True, error_model="numpy", inline="always")
def _piece(pieces: Arr, o: int) -> tuple:
    """The roller piece stored at offset ``o`` of packed ``pieces``: ``(curved, keys, ys, g_tab,
    start, offset of the next piece)``. Inlined where it is used: it returns views, which may not
    cross a call into or out of the uncounted kernels (``tests/test_kernel_reference_counting.py``)."""
    curved = pieces[o] != 0.0
    m = int(pieces[o + 1])
    keys = pieces[o + 2 : o + 2 + m]
    ys = pieces[o + 2 + m : o + 2 + 2 * m]
    gtab = pieces[o + 2 + 2 * m : o + 2 + 3 * m]
    start = pieces[o + 2 + 3 * m : o + 2 + 4 * m]
    return curved, keys, ys, gtab, start, o + 2 + 4 * m


@njit(cache=True, error_model="numpy", _nrt=False)
def wheel_frame(rotation: Arr, out: Arr) -> None:
    """Rotation wheel frame -> roller frame without the spin (fills ``out`` (3, 3)): columns
    ``(e_x, e_y, e_z)`` with ``e_y`` the axle direction (column 1 of the wheelset ``rotation``),
    ``e_x = e_y x e_z(global)`` normalised (horizontal) and ``e_z = e_x x e_y``: eq (1)
    parametrises the lower half of the wheel in this frame (the pose ``R`` of the detection)."""
    yx, yy, yz = rotation[0, 1], rotation[1, 1], rotation[2, 1]
    norm = math.hypot(yy, yx)
    xx, xy = yy / norm, -yx / norm
    out[0, 0], out[0, 1], out[0, 2] = xx, yx, xy * yz
    out[1, 0], out[1, 1], out[1, 2] = xy, yy, -xx * yz
    out[2, 0], out[2, 1], out[2, 2] = 0.0, yz, xx * yy - xy * yx


@njit(cache=True, error_model="numpy", inline="always")
def piece_at(pieces: Arr, index: int) -> tuple:
    """The roller piece ``index`` of packed ``pieces`` (:func:`_piece`'s tuple; inlined, as it)."""
    o = 1
    for _ in range(index):
        o = _piece(pieces, o)[5]
    return _piece(pieces, o)


@njit(cache=True, error_model="numpy", _nrt=False)
def _pose_into(R: Arr, O: Arr, pose: Arr) -> None:  # noqa: E741, N803 (the paper's R and O)
    """The 12 pose values into ``pose``: ``R`` row-major, then ``O``."""
    for i in range(3):
        for j in range(3):
            pose[3 * i + j] = R[i, j]
        pose[9 + i] = O[i]


@njit(cache=True, error_model="numpy")
def _pose(R: Arr, O: Arr) -> Arr:  # noqa: E741, N803 (the paper's R and O)
    """The 12 pose values (:func:`_pose_into`) in a new array."""
    pose = np.empty(12)
    _pose_into(R, O, pose)
    return pose


def _interval_max(values: np.ndarray, second: np.ndarray, sub_step: float) -> np.ndarray:
    """Upper bounds of a profile on each interval between ``BOUND_SUBSAMPLES + 1`` dense samples
    per interval (rows): the sampled maximum plus the largest excess a smooth function can have
    between two samples ``sub_step`` apart, ``max |r''| sub_step^2 / 8``."""
    curvature = np.abs(second).max(axis=1)
    return values.max(axis=1) + curvature * sub_step**2 / 8.0


def pack_bounds(wheel: Profile, wheel_y: np.ndarray, roller: Profile, bin_width: float) -> np.ndarray:
    """Pose-independent data of :func:`_gap_window`, packed: ``[n, blocks, w_max (blocks), y0,
    width, levels, bins, sparse table (levels x bins), r_top]``. The wheel grid of ``n`` points is cut
    into blocks of ``GAP_BLOCK`` intervals; ``w_max[b]`` bounds the wheel radius on block ``b``.
    The sparse table holds, per level ``l``, the maximum roller radius over the bins
    ``[j, j + 2^l)`` of ``width`` from ``y0`` across the roller's domain (a range maximum in two
    look-ups); ``r_top`` bounds the roller radius on its whole domain (the first test of a
    block)."""
    t = np.linspace(0.0, 1.0, BOUND_SUBSAMPLES + 1)
    ya, yb = wheel_y[:-1, None], wheel_y[1:, None]
    w, _, wpp = wheel.eval(ya + (yb - ya) * t)
    interval_max = _interval_max(w, wpp, float(np.max(np.diff(wheel_y))) / BOUND_SUBSAMPLES)
    blocks = math.ceil(interval_max.size / GAP_BLOCK)
    w_max = np.array([interval_max[b * GAP_BLOCK : (b + 1) * GAP_BLOCK].max() for b in range(blocks)])
    bins = max(1, math.ceil((roller.y_max - roller.y_min) / bin_width))
    edges = roller.y_min + bin_width * np.arange(bins + 1)
    r, _, rpp = roller.eval(np.minimum(edges[:-1, None] + bin_width * t, roller.y_max))
    levels = max(1, int(math.floor(math.log2(bins))) + 1)
    table = np.full((levels, bins), -np.inf)
    table[0] = _interval_max(r, rpp, bin_width / BOUND_SUBSAMPLES)
    for level in range(1, levels):
        half = 1 << (level - 1)
        table[level, : bins - half] = np.maximum(table[level - 1, : bins - half], table[level - 1, half:])
    head = [wheel_y.size, blocks, *w_max, roller.y_min, bin_width, levels, bins]
    return np.concatenate([head, table.ravel(), [table[0].max()]])


@njit(cache=True, error_model="numpy", _nrt=False)
def _roller_max(bounds: Arr, base: int, lo: float, hi: float) -> float:
    """Upper bound of the roller radius over the lateral range ``[lo, hi]`` [m] (roller frame)
    from the sparse table at ``bounds[base:]``; ``-inf`` when the range misses the roller."""
    y0, width, levels, bins = bounds[base], bounds[base + 1], int(bounds[base + 2]), int(bounds[base + 3])
    j0 = int(math.floor((lo - y0) / width))
    j1 = int(math.floor((hi - y0) / width))
    if j1 < 0 or j0 >= bins or hi < lo:
        return -math.inf
    j0, j1 = max(j0, 0), min(j1, bins - 1)
    span = j1 - j0 + 1
    level = 0
    while (2 << level) <= span and level + 1 < levels:
        level += 1
    table = base + 4
    a = bounds[table + level * bins + j0]
    b = bounds[table + level * bins + j1 - (1 << level) + 1]
    return max(a, b)


@njit(cache=True, error_model="numpy", _nrt=False)
def _gap_window(pose: Arr, grid: Arr, bounds: Arr, max_penetration: float) -> tuple[int, int]:
    """The grid points ``k_lo <= k < k_hi`` that can hold an accepted contact, by a lower bound
    of the gap on each block of ``GAP_BLOCK`` intervals of the wheel grid.

    On the block ``[y_a, y_b]`` every wheel point lies on a circle of radius ``w <= w_max``
    about the wheel axis point ``C(y) = O + R e_y y``, so its distance from the roller axis (the
    roller frame's y) is at least ``min |C_xz| - w_max`` (``|C_xz|^2`` is a quadratic in ``y``,
    minimised exactly), at a lateral position within ``w_max |(r21, r23)|`` of ``C_y``; the
    roller radius there is at most the range maximum of the roller. An accepted contact has
    ``p_n < max_penetration`` and its wheel point at the radial distance
    ``r(y_r) + p_n / sqrt(1 + r'^2)`` from the axis, with ``|y_r - p_y| <= |p_n|`` (at most
    ``GAP_PENETRATION_LATERAL`` deep, ``max_penetration`` above). So a block whose bound exceeds
    ``max(max_penetration, 0)`` holds none, nor do the brackets and near-tangent triples outside
    the first and last block that pass: the detection on the returned window
    (``GAP_WINDOW_MARGIN`` points beyond them) finds exactly the contacts of the whole grid.
    ``(0, 0)``: none (the wheel is clear of the roller)."""
    r12, r21, r22, r23, r32 = pose[1], pose[3], pose[4], pose[5], pose[7]
    gx, gy, gz = pose[9], pose[10], pose[11]
    y = grid[0]
    n, blocks = int(bounds[0]), int(bounds[1])
    base = 2 + blocks  # the roller's table
    y0, width, bins = bounds[base], bounds[base + 1], int(bounds[base + 3])
    limit = max(max_penetration, 0.0) + GAP_TOL
    lateral = max(GAP_PENETRATION_LATERAL, max_penetration)
    s_lat = math.hypot(r21, r23)
    den = r12 * r12 + r32 * r32
    y_mid = -(gx * r12 + gz * r32) / den if den > 0.0 else math.nan  # where |C_xz| is least
    r_top = bounds[bounds.size - 1]
    first, last = -1, -1
    for b in range(blocks):
        ya, yb = y[b * GAP_BLOCK], y[min((b + 1) * GAP_BLOCK, n - 1)]
        w_max = bounds[2 + b]
        ax, az = gx + r12 * ya, gz + r32 * ya
        bx, bz = gx + r12 * yb, gz + r32 * yb
        d2 = min(ax * ax + az * az, bx * bx + bz * bz)
        if ya < y_mid and y_mid < yb:
            mx, mz = gx + r12 * y_mid, gz + r32 * y_mid
            d2 = mx * mx + mz * mz
        top_radius = w_max + r_top + limit  # with the roller's largest radius: a quick first test
        if not (top_radius > 0.0 and d2 <= top_radius * top_radius):
            continue
        reach = w_max * s_lat + lateral
        cya, cyb = gy + r22 * ya, gy + r22 * yb
        lo, hi = min(cya, cyb) - reach, max(cya, cyb) + reach
        if hi < y0 or lo >= y0 + bins * width:
            continue  # laterally clear of the roller
        r_max = _roller_max(bounds, base, lo, hi)
        reach_radius = w_max + r_max + limit
        if not reach_radius > 0.0:
            continue
        if d2 <= reach_radius * reach_radius:
            if first < 0:
                first = b
            last = b
    if first < 0:
        return 0, 0
    k_first, k_last = first * GAP_BLOCK, min((last + 1) * GAP_BLOCK, n - 1) - 1
    return max(k_first - GAP_WINDOW_MARGIN, 0), min(k_last + 2 + GAP_WINDOW_MARGIN, n)


@njit(cache=True, error_model="numpy", _nrt=False)
def _grid_lines(
    pose: Arr, grid: Arr, slope: Arr, y_axis: Arr, k_lo: int, k_hi: int
) -> tuple[int, int, int, int]:
    """Slope ``S`` (eq (10)) and roller-axis point ``Y`` of the wheel normal line at the grid
    points ``k_lo <= k < k_hi``, both branches of eq (9), into ``slope`` and ``y_axis`` (2, n):
    NaN where the branch is not real or not a lower-half contact (there ``F`` is NaN for every
    roller piece); outside the window they are not written. Returns the span ``(lo_0, hi_0,
    lo_1, hi_1)`` of each branch: its points outside ``lo_b <= k < hi_b`` are all NaN (so hold
    no bracket of a root), ``lo_b = hi_b`` when it has none. Computed with one division per
    point (1/rho): grid values only bracket the roots, the exact ``F`` refines them."""
    r11, r12, r13, r21, r22, r23 = pose[0], pose[1], pose[2], pose[3], pose[4], pose[5]
    r31, r32, r33, gx, gy, gz = pose[6], pose[7], pose[8], pose[9], pose[10], pose[11]
    w_g, ww_g, a_g = grid[1], grid[2], grid[3]
    b0, b1 = gx * r33 - gz * r13, r12 * r33 - r32 * r13
    c0_, c1 = gx * r31 - gz * r11, r12 * r31 - r32 * r11
    d0 = gz * r12 - gx * r32
    nan = math.nan
    lo_0 = hi_0 = lo_1 = hi_1 = -1
    for k in range(k_lo, k_hi):
        a, ww, w = a_g[k], ww_g[k], w_g[k]
        b = b0 + b1 * a
        c = c0_ + c1 * a
        rho2 = b * b + c * c
        inv_rho = 1.0 / math.sqrt(rho2) if rho2 > 0.0 else nan
        c0 = d0 * (ww / w) * inv_rho  # cos(t + phi) = -D / (w rho), eq (9)
        sa = math.sqrt(1.0 - c0 * c0) if c0 * c0 <= 1.0 else nan  # NaN: no real x_w
        kk = w * inv_rho
        qy = gy + r22 * a
        qz = gz + r32 * a
        for bi in range(2):
            sg_sa = sa if bi == 0 else -sa
            s = kk * (c0 * b + sg_sa * c)
            y_axis[bi, k] = nan
            slope[bi, k] = nan
            if s > 0.0:  # the lower half of the wheel (False for NaN too)
                xw = kk * (sg_sa * b - c0 * c)
                nx = r11 * xw - r12 * ww - r13 * s
                ny = r21 * xw - r22 * ww - r23 * s
                nz = r31 * xw - r32 * ww - r33 * s
                if nz < 0.0:
                    y_axis[bi, k] = qy - qz * ny / nz
                    slope[bi, k] = ny / math.sqrt(nx * nx + nz * nz)
                    if bi == 0:
                        lo_0 = k if lo_0 < 0 else lo_0
                        hi_0 = k + 1
                    else:
                        lo_1 = k if lo_1 < 0 else lo_1
                        hi_1 = k + 1
    if lo_0 < 0:
        lo_0 = hi_0 = k_lo
    if lo_1 < 0:
        lo_1 = hi_1 = k_lo
    return lo_0, hi_0, lo_1, hi_1


@njit(cache=True, error_model="numpy", _nrt=False)
def _piece_values(
    slope: Arr, y_axis: Arr, curved: bool, keys: Arr, gtab: Arr, start: Arr,
    f: Arr, inside: Arr, key: Arr, g: Arr, span: tuple,
) -> None:  # fmt: skip
    """``F`` on the span ``lo_b <= k < hi_b`` of each branch ``b`` (``span`` of :func:`_grid_lines`)
    for one roller piece (fills ``f``, ``inside``, ``key``, each (2, n), not written outside it;
    ``g`` (n,) is scratch):
    ``key`` is the table variable (``S`` on curved pieces, ``Y`` on nearly straight ones); the
    roller point is clamped to the piece end outside it, which continues ``F`` continuously.
    (Three passes per branch: one fused loop with a scalar interpolation measured five times
    slower, 3.7 against 0.72 us on 2 x 59 points.)"""
    k_first, k_last = keys[0], keys[keys.size - 1]
    for bi in range(2):
        k_lo, k_hi = span[2 * bi], span[2 * bi + 1]
        table_variable = slope if curved else y_axis
        for k in range(k_lo, k_hi):
            key[bi, k] = table_variable[bi, k]
        _interp(key[bi, k_lo:k_hi], keys, gtab, start, g[k_lo:k_hi])  # clamped at the piece ends
        for k in range(k_lo, k_hi):
            f[bi, k] = y_axis[bi, k] - g[k] if curved else slope[bi, k] - g[k]
            inside[bi, k] = key[bi, k] >= k_first and key[bi, k] <= k_last


@njit(cache=True, error_model="numpy")
def scan(R: Arr, O: Arr, grid: Arr, pieces: Arr) -> tuple[Arr, Arr, Arr]:  # noqa: E741, N803
    """``F`` of eq (12) on the wheel grid for every roller piece: ``(f, inside, key)``, each of
    shape (pieces, 2, n) (piece, branch of eq (9), grid point); see :func:`_piece_values`."""
    n = grid.shape[1]
    slope, y_axis = np.empty((2, n)), np.empty((2, n))
    _grid_lines(_pose(R, O), grid, slope, y_axis, 0, n)
    count = int(pieces[0])
    f = np.empty((count, 2, n))
    inside = np.empty((count, 2, n), dtype=np.bool_)
    key = np.empty((count, 2, n))
    g = np.empty(n)
    o = 1
    for p in range(count):
        curved, keys, _, gtab, start, o = _piece(pieces, o)
        _piece_values(slope, y_axis, curved, keys, gtab, start, f[p], inside[p], key[p], g, (0, n, 0, n))
    return f, inside, key


@njit(cache=True, error_model="numpy")
def f_exact(
    y_w: float,
    branch: int,
    piece: int,
    R: Arr,
    O: Arr,  # noqa: E741 (the paper's O)
    wheel: Arr,
    roller: Arr,
    pieces: Arr,  # noqa: E741, N803
) -> tuple[bool, float]:
    """Exact ``F(y_w)`` of eq (12) on ``branch`` (0: + root, 1: - root of eq (9)) and roller
    ``piece``; ``ok`` False where the branch is not real or not a lower-half contact."""
    curved, keys, ys, _, start, _ = piece_at(pieces, piece)
    return _f(wheel, roller, curved, keys, ys, start, y_w, 1.0 if branch == 0 else -1.0, _pose(R, O))


@njit(cache=True, error_model="numpy", _nrt=False)
def _sign_changes(f: Arr, inside: Arr, span: tuple, cand: Arr) -> int:
    """Brackets of sign changes of the grid values ``f`` (2, n) on the span of each branch
    (NaN: none; across a piece end only the inside part counts) into ``cand`` as ``b n + k``
    (the interval ``[k, k + 1]`` of branch ``b``); returns their number."""
    n = f.shape[1]
    n_cand = 0
    for bi in range(2):
        for k in range(span[2 * bi], min(span[2 * bi + 1], n) - 1):
            if f[bi, k] * f[bi, k + 1] <= 0.0 and (inside[bi, k] or inside[bi, k + 1]):
                cand[n_cand] = bi * n + k
                n_cand += 1
    return n_cand


@njit(cache=True, error_model="numpy", _nrt=False)
def _near_tangencies(f: Arr, inside: Arr, span: tuple, cand: Arr) -> int:
    """Near-tangent triples ``k, k + 1, k + 2`` of the grid values ``f`` (2, n): a grid minimum of
    ``|F|`` far below its variation there (``TANGENCY_RATIO``), so a pair of roots may sit between
    two grid points (double root, contact appearing); into ``cand`` as ``b n + k``, returns their
    number."""
    n = f.shape[1]
    n_cand = 0
    for bi in range(2):
        for k in range(span[2 * bi], min(span[2 * bi + 1], n) - 2):
            fa, fm, fc = f[bi, k], f[bi, k + 1], f[bi, k + 2]
            d0, d1 = fm - fa, fc - fm
            near = fm * d0 < 0.0 and fm * d1 >= 0.0 and inside[bi, k + 1]
            if near and abs(fm) < TANGENCY_RATIO * (abs(d0) + abs(d1)):
                cand[n_cand] = bi * n + k
                n_cand += 1
    return n_cand


@njit(cache=True, error_model="numpy", _nrt=False)
def _piece_contacts(
    wheel: Arr, roller: Arr, grid: Arr, curved: bool, keys: Arr, ys: Arr, start: Arr,
    f: Arr, inside: Arr, key: Arr, pose: Arr, max_penetration: float, cand: Arr, found: Arr, n_found: int,
    span: tuple,
) -> int:  # fmt: skip
    """The contacts of one roller piece from its grid values ``f``, ``inside``, ``key`` (2, n) on
    the span ``lo_b <= k < hi_b`` of each branch ``b`` (:func:`_grid_lines`; not read outside
    it): sign-change brackets, then near-tangent ones, each refined, tested and merged into
    ``found`` (:func:`_add`); returns the new count. ``cand`` (2 n,) is scratch."""
    y = grid[0]
    n = y.size
    prune_gap = max_penetration + PRUNE_STEPS * (y[1] - y[0])
    k_first, k_last = keys[0], keys[keys.size - 1]
    # sign changes, then near-tangent triples: candidates are collected by a tight loop first,
    # then processed in order
    n_cand = _sign_changes(f, inside, span, cand)
    for q in range(n_cand):
        bi, k = divmod(cand[q], n)
        sg = 1.0 if bi == 0 else -1.0
        lo, hi, flo, fhi = y[k], y[k + 1], f[bi, k], f[bi, k + 1]
        if inside[bi, k] != inside[bi, k + 1]:  # cut the bracket at the piece end
            key_lo, key_hi = key[bi, k], key[bi, k + 1]
            inside_lo = k_first <= key_lo and key_lo <= k_last
            key_in, key_out = (key_lo, key_hi) if inside_lo else (key_hi, key_lo)
            key_end = k_first if key_out < k_first else k_last
            y_in, y_out, f_in = (lo, hi, flo) if inside_lo else (hi, lo, fhi)
            y_end = y_in + (key_end - key_in) / (key_out - key_in) * (y_out - y_in)
            ok, f_end = _f(wheel, roller, curved, keys, ys, start, y_end, sg, pose)
            if ok:
                if f_end != 0.0 and (f_end < 0.0) == (f_in < 0.0):
                    continue
                if inside_lo:
                    lo, hi, flo, fhi = y_in, y_end, f_in, f_end
                else:
                    lo, hi, flo, fhi = y_end, y_in, f_end, f_in
        n_found = _add(
            wheel, roller, curved, keys, ys, start, lo, hi, flo, fhi, sg, pose, prune_gap,
            max_penetration, found, n_found,
        )  # fmt: skip
    n_cand = _near_tangencies(f, inside, span, cand)
    for q in range(n_cand):
        bi, k = divmod(cand[q], n)
        sg = 1.0 if bi == 0 else -1.0
        fa, fm, fc = f[bi, k], f[bi, k + 1], f[bi, k + 2]
        split, x, fx = _split_tangency(
            wheel, roller, curved, keys, ys, start, y[k], y[k + 1], y[k + 2], fa, fm, fc, sg, pose
        )
        if split:
            n_found = _add(
                wheel, roller, curved, keys, ys, start, y[k], x, fa, fx, sg, pose, prune_gap,
                max_penetration, found, n_found,
            )  # fmt: skip
            n_found = _add(
                wheel, roller, curved, keys, ys, start, x, y[k + 2], fx, fc, sg, pose, prune_gap,
                max_penetration, found, n_found,
            )  # fmt: skip
    return n_found


@njit(cache=True, error_model="numpy", _nrt=False)
def detect_count(
    R: np.ndarray,  # noqa: N803 (the paper's R)
    O: np.ndarray,  # noqa: E741, N803 (the paper's O)
    wheel: np.ndarray,
    roller: np.ndarray,
    grid: np.ndarray,
    pieces: np.ndarray,
    bounds: np.ndarray,
    max_penetration: float,
    work: tuple,
) -> int:
    """The number of accepted contacts for the pose ``R`` (3, 3), ``O`` (3,), their rows in the
    contact rows of the scratch ``work`` (:func:`workspace`): the first ``count`` rows of
    ``N_COLS`` values (``COL_*``), piece by piece, sign-change brackets before near-tangent ones,
    in grid order (the caller sorts them by ``y_w``); a count above :func:`capacity` of those
    rows: not all kept (:func:`detect_into` then runs it again on more rows). The grid is evaluated
    on the window of the gap bound (:func:`_gap_window`, ``bounds`` of :func:`pack_bounds`).
    Compiled without reference counting, as the kernels it calls: it returns no array."""
    slope, y_axis, f, inside, key, g, cand, found, pose, _, _ = work
    _pose_into(R, O, pose)
    k_lo, k_hi = _gap_window(pose, grid, bounds, max_penetration)
    if k_hi <= k_lo:
        return 0
    span = _grid_lines(pose, grid, slope, y_axis, k_lo, k_hi)
    n_found = 0
    o = 1
    for p in range(int(pieces[0])):
        curved, keys, ys, gtab, start, o = _piece(pieces, o)
        _piece_values(slope, y_axis, curved, keys, gtab, start, f, inside, key, g, span)
        n_before = n_found
        n_found = _piece_contacts(
            wheel, roller, grid, curved, keys, ys, start, f, inside, key, pose, max_penetration, cand, found,
            n_found, span,
        )  # fmt: skip
        _mark_piece(found, n_before, n_found, p)
    return n_found


@njit(cache=True, error_model="numpy")
def with_rows(work: tuple, rows: int) -> tuple:
    """``work`` (:func:`workspace`) with contact rows of its own for ``rows`` contacts (and the
    scratch row)."""
    return (
        work[0], work[1], work[2], work[3], work[4], work[5], work[6], np.empty((rows + 1, N_COLS)),
        work[8], work[9], work[10],
    )  # fmt: skip


@njit(cache=True, error_model="numpy")
def detect_into(
    R: np.ndarray,  # noqa: N803 (the paper's R)
    O: np.ndarray,  # noqa: E741, N803 (the paper's O)
    wheel: np.ndarray,
    roller: np.ndarray,
    grid: np.ndarray,
    pieces: np.ndarray,
    bounds: np.ndarray,
    max_penetration: float,
    work: tuple,
) -> tuple[np.ndarray, int]:
    """:func:`detect_count` and its rows: ``(rows, count)``, the scratch's contact rows, or when the
    pose has more contacts than they keep, rows of their own (the detection run again)."""
    n_found = detect_count(R, O, wheel, roller, grid, pieces, bounds, max_penetration, work)
    found = work[7]
    while n_found > capacity(found):
        bigger = with_rows(work, 2 * n_found)
        n_found = detect_count(R, O, wheel, roller, grid, pieces, bounds, max_penetration, bigger)
        found = bigger[7]
    return found, n_found


@njit(cache=True, error_model="numpy")
def detect(
    R: np.ndarray,  # noqa: N803 (the paper's R)
    O: np.ndarray,  # noqa: E741, N803 (the paper's O)
    wheel: np.ndarray,
    roller: np.ndarray,
    grid: np.ndarray,
    pieces: np.ndarray,
    bounds: np.ndarray,
    max_penetration: float,
) -> np.ndarray:
    """:func:`detect_into` with scratch arrays of its own: a copy of the contact rows."""
    found, n_found = detect_into(
        R, O, wheel, roller, grid, pieces, bounds, max_penetration, workspace(grid.shape[1])
    )
    return found[:n_found].copy()


@njit(cache=True, error_model="numpy")
def detect_on_grid(
    R: np.ndarray,  # noqa: N803 (the paper's R)
    O: np.ndarray,  # noqa: E741, N803 (the paper's O)
    f: np.ndarray,
    inside: np.ndarray,
    key: np.ndarray,
    wheel: np.ndarray,
    roller: np.ndarray,
    grid: np.ndarray,
    pieces: np.ndarray,
    max_penetration: float,
) -> np.ndarray:
    """:func:`detect` on given grid values ``f``, ``inside``, ``key`` (pieces, 2, n), those of
    :func:`scan` or altered ones (to probe the bracketing and refinement alone)."""
    pose = _pose(R, O)
    cand = np.empty(2 * grid.shape[1], dtype=np.int64)
    rows = CAPACITY
    while True:
        found = np.empty((rows + 1, N_COLS))
        n_found = 0
        o = 1
        for p in range(int(pieces[0])):
            curved, keys, ys, _, start, o = _piece(pieces, o)
            n_before = n_found
            n_found = _piece_contacts(
                wheel, roller, grid, curved, keys, ys, start, f[p], inside[p], key[p], pose, max_penetration,
                cand, found, n_found, (0, grid.shape[1], 0, grid.shape[1]),
            )  # fmt: skip
            _mark_piece(found, n_before, n_found, p)
        if n_found <= capacity(found):
            return found[:n_found].copy()
        rows = 2 * n_found


# the profile-kind constants are compiled into these kernels (rollerrig.rig_model.kernel_cache)
kernel_cache.flush_stale(sys.modules[__name__], [profiles.__file__])
