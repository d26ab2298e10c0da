"""Wheel-roller contact detection between two surfaces of revolution (paper 3.1.2, eqs (1)-(12)).

Frames (paper Fig. 5). Roller frame: origin on the roller axis, ``y`` along the axis; the roller
surface is ``p_r = [x_r, y_r, +sqrt(r(y_r)^2 - x_r^2)]`` (eq (3), the roller top is at ``+z``).
Wheel frame: ``y`` along the wheelset axis, origin at the nominal rolling plane on the axis;
``p_w^w = [x_w, y_w, -sqrt(w(y_w)^2 - x_w^2)]`` (eq (1), bottom of the wheel) and
``p_w^r = O + R p_w^w`` (eq (2)) with ``R`` the rotation wheel -> roller frame and ``O`` (the
paper's ``G``) the wheel-frame origin in the roller frame. A wheel resting on a roller has
``O ~ [0, 0, r + w]``.

Contact points are the stationary points of the distance: roller normal parallel to the wheel
normal (1st condition) and to the distance vector (2nd condition). Derivation used here (the
paper's printed eqs (6)-(9), (12) contain typos; this is re-derived and equivalent):

* Outward normals (not normalised) of a surface of revolution pass through its axis:
  wheel ``m_w = [x_w, -w w', -s]`` with ``s = sqrt(w^2 - x_w^2)``, so
  ``p_w^w = e + m_w`` with ``e = [0, y_w + w w', 0]`` on the wheel axis; roller
  ``m_r = [x_r, -r r', z_r]``, which meets the roller axis at ``y = y_r + r r'``.
  Conditions 1 and 2 together say: the wheel normal line at ``p_w`` *is* the roller normal line
  at ``p_r``. In the roller frame the wheel normal line is ``Q + t N`` with
  ``Q = O + (y_w + w w') R[:, 1]`` and ``N = R m_w``.
* It must meet the roller axis (every roller normal does): ``Q_x N_z - Q_z N_x = 0``, which is
  linear in ``x_w`` and ``s`` (paper eq (4)): ``B s = C x_w - D`` with
  ``B = Q_x r33 - Q_z r13``, ``C = Q_x r31 - Q_z r11``, ``D = w w' (Q_x r32 - Q_z r12)``
  (the paper's (6)-(8) up to an overall sign, except that its ``C`` lacks ``Q_x r31``).
  With ``x_w = w sin(t)``, ``s = w cos(t)`` and ``B = rho cos(phi)``, ``C = rho sin(phi)``:
  ``cos(t + phi) = -D / (w rho)``, two branches ``sin(t + phi) = +-sqrt(1 - c0^2)`` (eq (9),
  whose denominator should read ``B^2 + C^2``); only ``s > 0`` is the wheel's lower half.
* The roller normal must have the direction of ``-N`` (outward normals opposite): its axial
  slope gives ``r'(y_r) = S(y_w) := N_y / sqrt(N_x^2 + N_z^2)`` (eq (10)); its radial direction
  gives ``x_r = -r N_x / h``, ``z_r = -r N_z / h > 0`` (eq (11)), so ``N_z < 0`` is required.
* The two normal lines then are parallel and both meet the roller axis; they coincide iff
  they meet it at the same point. With ``Y(y_w) = Q_y - Q_z N_y / N_z`` (wheel line) and
  ``g(y_r) = y_r + r r'`` (roller line) the scalar equation is

      F(y_w) = Y(y_w) - g(y_r(S(y_w))) = 0,                                (eq (12))

  equivalent to the paper's first component of the 2nd condition up to the nonzero factor
  ``-N_z`` (the printed (12) mixes x and y components).
* ``y_r(S)`` inverts ``r'`` on each piece of the roller where ``r''`` has one sign and
  ``r |r''| >= (1 + r'^2) / 2`` (monotonic, well-conditioned ``r'``). On nearly straight pieces
  (cylinder, cone, flat stretches, wide crowns; ``r'`` constant or almost) the roles swap:
  ``y_r = g^{-1}(Y)`` (``g`` is monotonic there, ``g' = 1 + r'^2 + r r'' > (1 + r'^2) / 2``) and
  ``F = S - r'(y_r)``, the same condition written the other way round.

Root finding: ``F`` is sampled on a fixed grid of ``y_w`` (``grid_step``) for both branches and
every roller piece (vectorised numpy, precomputed wheel values, the roller inverse from
precomputed tables). Beyond a piece end the roller point is clamped to the end, which continues
``F`` continuously, so that roots next to a piece end or the roller edge are still bracketed.
Sign changes are bracketed and refined by a safeguarded secant method on the exact ``F`` (scalar
Python on the spline coefficients, Newton for ``y_r``); brackets whose estimated gap is far
above ``max_penetration_check`` are skipped. Where ``|F|`` has a grid minimum that is small
against the neighbouring variation (a pair of roots may lie between two grid points: a
near-double root, a contact appearing), the extremum of the exact ``F`` is located by parabolic
interpolation and, if ``F`` changes sign there, both roots are bracketed. Roots closer than
``grid_step`` with a sampled sign change between them (three roots in one cell, as in nearly
conformal contact) can still be missed. Acceptance (paper): indentation ``p_n <
max_penetration_check`` (0: the paper's ``p_n < 0``), convexity ``k_long_w + k_long_r > 0`` and
``k_lat_w + k_lat_r > 0``, analytic conditions (real square roots, ``y_r`` inside the roller
piece, ``|F|`` small at the refined point) and the true parallelism residuals of the original
conditions; roots closer than ``MERGE_DISTANCE`` are one contact (multiplicity > 1). In this
form ``F`` has no poles where it is valid (``N_z < 0``; the paper's ratios of eqs (10)-(12) are
gone); a sampled sign change without a root (a jump) converges to a point with ``|F|`` large and
is rejected.

Backends: ``"numpy"`` is the reference implementation above (vectorised scan, scalar Python
refinement); ``"numba"`` runs the same algorithm with the same acceptance tests and tolerances
as one compiled kernel (:mod:`rig_model.contact_kernel`) on the profiles'
:meth:`~rig_model.profiles.Profile.kernel_data` (exact evaluations operation for operation; the
grid values, which only bracket roots, in an equivalent cheaper form), and returns the same
contacts to rounding (``tests/test_contact_kernel.py``); ``"auto"`` picks numba when it is
importable and both profiles expose kernel data (user-defined profile classes do not).
:func:`detect_contacts` uses ``"auto"``; :class:`ContactDetector` defaults to ``"numpy"`` (its
:meth:`~ContactDetector.scan` and :meth:`~ContactDetector.f_exact` expose the reference grid).

Curvature sign convention: positive = convex (a cylinder of radius ``R`` has ``1/R`` in the
rolling direction); ``curvature_*`` = (rolling-direction curvature ``1/(w sqrt(1+w'^2))``,
lateral curvature ``-w''/(1+w'^2)^{3/2}``) of each body in its own principal directions (the
angle between wheel and roller principal directions, the yaw, is not applied).
"""

from __future__ import annotations

import math
from bisect import bisect_right
from dataclasses import dataclass
from functools import lru_cache
from typing import Literal

import numpy as np

from rig_model.profiles import Profile

#: Default spacing [m] of the wheel grid on which F is sampled (scaled rig: 260 points on S1002).
DEFAULT_GRID_STEP = 1e-4
#: Points of the roller tables used to invert r' (and g) on the grid.
ROLLER_TABLE_POINTS = 8001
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
#: Brackets whose estimated gap exceeds max_penetration_check by more than this many grid steps
#: are skipped (the gap changes by far less than that across one grid step).
PRUNE_STEPS = 20
#: A grid minimum of |F| smaller than this fraction of the neighbouring variation of F is
#: searched for a pair of roots between grid points (near-tangent F), with at most this many
#: exact evaluations.
TANGENCY_RATIO = 0.25
TANGENCY_MAXITER = 6
#: Roots whose wheel points are closer than this [m] are one contact.
MERGE_DISTANCE = 1e-6

#: Implementation of the detection: see the module docstring.
Backend = Literal["auto", "numba", "numpy"]
BACKENDS = ("auto", "numba", "numpy")


@dataclass(frozen=True)
class ContactPoint:
    """One contact between a wheel and a roller; vectors in the roller frame [m].

    ``normal`` is the roller's unit outward normal at ``p_roller`` (from roller to wheel),
    ``tangent_long`` the roller's circumferential unit tangent ``[z_r, 0, -x_r]/|.|`` (``+x`` at
    the roller top), ``tangent_lat = normal x tangent_long`` (``+y`` at the top), so that
    ``(tangent_long, tangent_lat, normal)`` is right-handed. ``penetration`` is
    ``(p_wheel - p_roller) . normal``, negative when the surfaces overlap. Curvatures: see the
    module docstring (positive = convex; (rolling direction, lateral)).
    """

    p_wheel: np.ndarray
    p_roller: np.ndarray
    normal: np.ndarray
    tangent_long: np.ndarray
    tangent_lat: np.ndarray
    penetration: float
    x_w: float
    y_w: float
    x_r: float
    y_r: float
    curvature_wheel: tuple[float, float]
    curvature_roller: tuple[float, float]


@dataclass(frozen=True)
class _RollerPiece:
    """A stretch of the roller with one way of finding ``y_r`` (tables ascending in ``key``).

    ``curved`` (``r |r''| >= (1 + r'^2) / 2``, one sign of ``r''``): ``r'`` is strictly monotonic
    and steep enough to invert, ``key = r'`` -> ``y_tab``, ``g_tab = g = y + r r'``, and
    ``F = Y - g``. Otherwise (nearly straight: cylinder, cone, flat stretches, wide crowns)
    ``g`` is strictly increasing (``g' = 1 + r'^2 + r r'' > (1 + r'^2) / 2``),
    ``key = g`` -> ``y_tab``, ``g_tab = r'``, and ``F = S - r'``.
    """

    curved: bool
    key: np.ndarray
    y_tab: np.ndarray
    g_tab: np.ndarray
    key_list: list[float]
    y_list: list[float]


def _roller_pieces(roller: Profile, n_table: int) -> list[_RollerPiece]:
    """Split the roller domain into stretches of one kind (see :class:`_RollerPiece`)."""
    y = np.linspace(roller.y_min, roller.y_max, n_table)
    r, rp, rpp = roller.eval(y)
    curved = r * np.abs(rpp) >= 0.5 * (1.0 + rp * rp)
    kind = np.where(curved, np.sign(rpp), 0.0)
    pieces = []
    cuts = np.flatnonzero(np.diff(kind)) + 1
    for lo, hi in zip(np.r_[0, cuts], np.r_[cuts, y.size], strict=True):
        if hi - lo < 2:
            continue  # an isolated table sample between two pieces: left uncovered (one table step)
        sl = slice(lo, hi)
        g = y[sl] + r[sl] * rp[sl]
        key, gtab = (rp[sl], g) if kind[lo] != 0 else (g, rp[sl])
        ytab = y[sl]
        if key[-1] < key[0]:
            key, ytab, gtab = key[::-1], ytab[::-1], gtab[::-1]
        if np.any(np.diff(key) <= 0.0):  # excluded by the classification above
            raise ValueError(f"roller profile not invertible on [{y[lo]}, {y[hi - 1]}] (table resolution)")
        pieces.append(
            _RollerPiece(
                curved=bool(kind[lo] != 0),
                key=np.ascontiguousarray(key),
                y_tab=np.ascontiguousarray(ytab),
                g_tab=np.ascontiguousarray(gtab),
                key_list=key.tolist(),
                y_list=ytab.tolist(),
            )
        )
    return pieces


#: An exact evaluation at y_w: (y_w, wheel normal line, (y_r, F, inside)); see ContactDetector._eval.
_State = tuple[float, tuple[float, ...], tuple[float, float, bool]]


class ContactDetector:
    """Semi-analytic contact detection for one wheel profile and one roller profile.

    The pose-independent parts (wheel grid values, roller inverse tables) are computed once
    here; :meth:`detect` then costs one vectorised scan plus a few scalar refinements
    (``backend="numpy"``) or one call of the compiled kernel (``"numba"``; ``"auto"``: numba when
    possible, see the module docstring); :attr:`backend` is the one in use.
    ``grid_step`` [m] is the sampling of ``F(y_w)``: two roots closer than it can be missed.
    """

    def __init__(
        self,
        wheel: Profile,
        roller: Profile,
        grid_step: float = DEFAULT_GRID_STEP,
        backend: Backend = "numpy",
    ) -> None:
        if not grid_step > 0.0:
            raise ValueError(f"ContactDetector: grid_step must be > 0, got {grid_step!r}")
        if backend not in BACKENDS:
            raise ValueError(f"ContactDetector: backend must be one of {BACKENDS}, got {backend!r}")
        self.wheel, self.roller = wheel, roller
        n = max(8, math.ceil((wheel.y_max - wheel.y_min) / grid_step) + 1)
        self.y_grid = np.linspace(wheel.y_min, wheel.y_max, n)
        self._y_list: list[float] = self.y_grid.tolist()  # Python floats for the scalar refinement
        w, wp, _ = wheel.eval(self.y_grid)
        self._w = w
        self._ww = w * wp  # w w'
        self._a = self.y_grid + self._ww  # wheel-axis point of the normal line, eq (1)
        self._sg = np.array([[1.0], [-1.0]])  # the two branches of eq (9)
        self.pieces = _roller_pieces(roller, ROLLER_TABLE_POINTS)
        self.backend: Literal["numba", "numpy"] = "numpy"
        if backend != "numpy":
            self._setup_kernel(backend == "numba")

    def _setup_kernel(self, required: bool) -> None:
        """Pack the grid, the roller tables and both profiles for the compiled kernel; without
        numba or kernel data: an error if ``required``, else the numpy path stays."""
        missing = [
            name for name, p in (("wheel", self.wheel), ("roller", self.roller)) if p.kernel_data() is None
        ]
        try:
            from rig_model import contact_kernel
        except ImportError as exc:
            if required:
                raise ValueError(f"ContactDetector: backend 'numba' needs numba ({exc})") from exc
            return
        if missing:
            if required:
                raise ValueError(
                    f"ContactDetector: backend 'numba' needs kernel_data() of the {' and '.join(missing)} "
                    f"profile ({', '.join(type(getattr(self, m)).__name__ for m in missing)} has none)"
                )
            return
        self._kernel = contact_kernel
        self._kernel_args = (
            contact_kernel.pack_profile(self.wheel.kernel_data()),
            contact_kernel.pack_profile(self.roller.kernel_data()),
            np.ascontiguousarray(np.stack([self.y_grid, self._w, self._ww, self._a])),
            contact_kernel.pack_pieces([(p.curved, p.key, p.y_tab, p.g_tab) for p in self.pieces]),
        )
        self.backend = "numba"

    # -- grid scan -------------------------------------------------------------------------

    def scan(self, R: np.ndarray, O: np.ndarray) -> list[tuple[int, np.ndarray, np.ndarray, np.ndarray]]:  # noqa: E741
        """``F`` on the grid: for each roller piece ``(index, F, inside, key)``, arrays of shape
        (2, n) (branch, grid point); ``key`` is the table variable (``S`` on curved pieces, ``Y``
        on nearly straight ones). ``F`` is NaN where the branch is not real or not a lower-half
        contact. Outside the piece (``inside`` False) the roller point is clamped to the piece
        end, which continues ``F`` continuously, so that a root close to a piece end or to the
        roller edge is still bracketed; such a root is kept only if it lies inside. Grid values
        use the roller tables (interpolated), which is enough for bracketing."""
        (r11, r12, r13), (r21, r22, r23), (r31, r32, r33) = R.tolist()
        gx, gy, gz = O.tolist()
        a, ww, w = self._a, self._ww, self._w
        qy = gy + r22 * a
        qz = gz + r32 * a
        # eq (4): B s = C x_w - D, B and C linear in a (Q = O + a R[:, 1])
        b = (gx * r33 - gz * r13) + (r12 * r33 - r32 * r13) * a
        c = (gx * r31 - gz * r11) + (r12 * r31 - r32 * r11) * a
        with np.errstate(invalid="ignore", divide="ignore"):
            rho = np.hypot(b, c)
            c0 = ((gz * r12 - gx * r32) * ww) / (w * rho)  # cos(t + phi) = -D / (w rho)
            k = w / rho
            sa = np.sqrt(1.0 - c0 * c0)  # NaN: no real x_w (analytic condition)
            sg_sa = self._sg * sa
            xw = k * (sg_sa * b - c0 * c)  # eq (9), both branches (2, n)
            s = k * (c0 * b + sg_sa * c)
            m = np.empty((3, 2, a.size))
            m[0] = xw
            m[1] = -ww
            m[2] = -s
            nx, ny, nz = (R @ m.reshape(3, -1)).reshape(3, 2, a.size)
            slope = ny / np.sqrt(nx * nx + nz * nz)  # eq (10): r'(y_r) = S
            yw_axis = qy - qz * ny / nz  # wheel normal line meets the roller axis here
            bad = (s <= 0.0) | (nz >= 0.0)
            slope[bad] = np.nan
        out = []
        for i, p in enumerate(self.pieces):
            key = slope if p.curved else yw_axis
            g = np.interp(key, p.key, p.g_tab)  # clamped at the piece ends: F continues continuously
            f = yw_axis - g if p.curved else slope - g
            out.append((i, f, (key >= p.key[0]) & (key <= p.key[-1]), key))
        return out

    # -- exact scalar evaluation -----------------------------------------------------------

    def _line(self, yw: float, sg: float, pose: tuple[float, ...]) -> tuple[float, ...] | None:
        """Wheel normal line at ``y_w`` on branch ``sg``; None if not real / not lower half."""
        r11, r12, r13, r21, r22, r23, r31, r32, r33, gx, gy, gz = pose
        w, wp, wpp = self.wheel.eval_scalar(yw)
        ww = w * wp
        a = yw + ww
        qx, qy, qz = gx + r12 * a, gy + r22 * a, gz + r32 * a
        b = qx * r33 - qz * r13
        c = qx * r31 - qz * r11
        rho = math.hypot(b, c)
        if rho == 0.0:
            return None
        c0 = -ww * (qx * r32 - qz * r12) / (w * rho)
        if not -1.0 <= c0 <= 1.0:
            return None
        sa = sg * math.sqrt(1.0 - c0 * c0)
        xw = w * (sa * b - c0 * c) / rho
        s = w * (c0 * b + sa * c) / rho
        nx = r11 * xw - r12 * ww - r13 * s
        ny = r21 * xw - r22 * ww - r23 * s
        nz = r31 * xw - r32 * ww - r33 * s
        if s <= 0.0 or nz >= 0.0:
            return None
        h = math.sqrt(nx * nx + nz * nz)
        return xw, s, nx, ny, nz, h, ny / h, qy - qz * ny / nz, qx, qz, w, wp, wpp

    def _roller_at(self, p: _RollerPiece, slope: float, y_axis: float) -> tuple[float, float, bool]:
        """Exact ``(y_r, F, inside)`` on piece ``p`` for a wheel line of slope ``S`` meeting the
        roller axis at ``Y``; outside the piece ``y_r`` is clamped to its end (see :meth:`scan`)."""
        key = slope if p.curved else y_axis
        keys, ys = p.key_list, p.y_list
        j = bisect_right(keys, key)
        inside = 0 < j < len(keys)
        ev = self.roller.eval_scalar
        if not inside:
            yr = ys[0] if j == 0 else ys[-1]
            r, rp, _ = ev(yr)
            return yr, (y_axis - (yr + r * rp) if p.curved else slope - rp), False
        k0, k1 = keys[j - 1], keys[j]
        yr = ys[j - 1] + (key - k0) * (ys[j] - ys[j - 1]) / (k1 - k0)
        for _ in range(8):  # Newton: r'(y_r) = S (curved) or g(y_r) = y_r + r r' = Y (straight)
            r, rp, rpp = ev(yr)
            g, dg = yr + r * rp, 1.0 + rp * rp + r * rpp
            step = (rp - slope) / rpp if p.curved else (g - y_axis) / dg
            yr -= step
            if abs(step) < NEWTON_YR_TOL:
                break
        # F at the updated y_r, to first order in the last step (its error is O(step^2))
        f = y_axis - (g - dg * step) if p.curved else slope - (rp - rpp * step)
        return yr, f, inside

    def _eval(self, yw: float, sg: float, p: _RollerPiece, pose: tuple[float, ...]) -> _State | None:
        """Exact evaluation at ``y_w``: wheel normal line and roller solution (None: no line)."""
        line = self._line(yw, sg, pose)
        if line is None:
            return None
        return yw, line, self._roller_at(p, line[6], line[7])

    def _f(self, yw: float, sg: float, p: _RollerPiece, pose: tuple[float, ...]) -> float | None:
        st = self._eval(yw, sg, p, pose)
        return None if st is None else st[2][1]

    def f_exact(self, y_w: float, branch: int, piece: int, R: np.ndarray, O: np.ndarray) -> float | None:  # noqa: E741
        """Exact ``F(y_w)`` of eq (12) on ``branch`` (0: + root, 1: - root of eq (9)) and roller
        piece ``piece`` (index in :attr:`pieces`), or None where the branch is not real or not a
        lower-half contact; the value the grid of :meth:`scan` approximates."""
        pose = (*np.asarray(R, dtype=float).ravel().tolist(), *np.asarray(O, dtype=float).tolist())
        return self._f(float(y_w), 1.0 if branch == 0 else -1.0, self.pieces[piece], pose)

    def _refine(
        self,
        lo: float,
        hi: float,
        flo: float,
        fhi: float,
        sg: float,
        p: _RollerPiece,
        pose: tuple[float, ...],
        prune_gap: float,
    ) -> _State | None:
        """Safeguarded secant on ``[lo, hi]`` (grid values ``flo``, ``fhi`` of opposite sign);
        returns the last exact evaluation, whose step was below ``ROOT_XTOL``. None if the
        first (interpolated) point is farther from contact than ``prune_gap`` [m] (distance
        along the normal line to the roller surface), or the line stops being real."""
        x0, f0 = (lo, flo) if abs(flo) < abs(fhi) else (hi, fhi)
        x1 = lo - flo * (hi - lo) / (fhi - flo) if fhi != flo else lo
        st = self._eval(x1, sg, p, pose)
        if st is None:
            return None
        line, (yr, f1, _) = st[1], st[2]
        nx, ny, nz, h, qx, qz = line[2], line[3], line[4], line[5], line[8], line[9]
        gap = (math.hypot(qx + nx, qz + nz) - self.roller.eval_scalar(yr)[0]) * math.sqrt(h * h + ny * ny) / h
        if gap > prune_gap:
            return None
        for _ in range(ROOT_MAXITER):
            if f1 == 0.0:
                return st
            if (f1 < 0.0) == (flo < 0.0):
                lo, flo = x1, f1
            else:
                hi, fhi = x1, f1
            x2 = x1 - f1 * (x1 - x0) / (f1 - f0) if f1 != f0 else 0.5 * (lo + hi)
            if not lo < x2 < hi:
                x2 = lo - flo * (hi - lo) / (fhi - flo)  # regula falsi inside the bracket
                if not lo < x2 < hi:
                    x2 = 0.5 * (lo + hi)
            if abs(x2 - x1) < ROOT_XTOL or hi - lo < ROOT_XTOL:
                return st  # x1 is within |x2 - x1| of the root (superlinear convergence)
            x0, f0, x1 = x1, f1, x2
            st = self._eval(x1, sg, p, pose)
            if st is None:
                return None
            f1 = st[2][1]
        return None

    def _split_tangency(
        self,
        a: float,
        b: float,
        c: float,
        vals: tuple[float, float, float],
        sg: float,
        p: _RollerPiece,
        pose: tuple[float, ...],
    ) -> list[tuple[float, float, float, float, float]]:
        """Locate the extremum of ``F`` near grid point ``b`` (successive parabolic interpolation
        on the exact ``F``); if ``F`` changes sign there, the two brackets around it."""
        fa, fb, fc = vals
        a0, c0, fa0, fc0 = a, c, fa, fc
        for _ in range(TANGENCY_MAXITER):
            den = (b - a) * (fb - fc) - (b - c) * (fb - fa)
            if den == 0.0:
                return []
            x = b - 0.5 * ((b - a) ** 2 * (fb - fc) - (b - c) ** 2 * (fb - fa)) / den
            if not a0 < x < c0:
                return []
            fx = self._f(x, sg, p, pose)
            if fx is None:
                return []
            if (fx < 0.0) != (fb < 0.0) or fx == 0.0:
                return [(sg, a0, x, fa0, fx), (sg, x, c0, fx, fc0)]
            if abs(x - b) < 1e-12:
                return []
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
        return []

    def _inside_part(
        self,
        p: _RollerPiece,
        lo: float,
        hi: float,
        flo: float,
        fhi: float,
        key_lo: float,
        key_hi: float,
        sg: float,
        pose: tuple[float, ...],
    ) -> tuple[float, float, float, float] | tuple[None, None, None, None]:
        """The part of a bracket with one end outside piece ``p`` up to the piece end (located by
        linear interpolation of the table key), if ``F`` changes sign on it."""
        inside_lo = p.key[0] <= key_lo <= p.key[-1]
        key_in, key_out = (key_lo, key_hi) if inside_lo else (key_hi, key_lo)
        key_end = p.key_list[0] if key_out < p.key_list[0] else p.key_list[-1]
        y_in, y_out, f_in = (lo, hi, flo) if inside_lo else (hi, lo, fhi)
        y_end = y_in + (key_end - key_in) / (key_out - key_in) * (y_out - y_in)
        f_end = self._f(y_end, sg, p, pose)
        if f_end is None:
            return lo, hi, flo, fhi
        if f_end != 0.0 and (f_end < 0.0) == (f_in < 0.0):
            return None, None, None, None
        return (y_in, y_end, f_in, f_end) if inside_lo else (y_end, y_in, f_end, f_in)

    # -- contact recovery ------------------------------------------------------------------

    def _contact(self, st: _State, pose: tuple[float, ...], max_penetration: float) -> ContactPoint | None:
        """Recover all coordinates at a refined root and apply the acceptance conditions."""
        yw, line, (yr, f, inside) = st
        xw, s, nx, ny, nz, h, slope, y_axis, qx, qz, w, wp, wpp = line
        if abs(f) > F_TOL or not inside:
            return None  # not a solution (e.g. a sign change through a pole), or off the roller piece
        r, rp, rpp = self.roller.eval_scalar(yr)
        r11, r12, r13, r21, r22, r23, r31, r32, r33, gx, gy, gz = pose
        # wheel point p_w^r = Q + N (eq (2)); roller point from eq (11) and eq (3)
        pwx = qx + nx
        pwy = gy + r22 * (yw + w * wp) + ny
        pwz = qz + nz
        xr, zr = -r * nx / h, -r * nz / h
        # normals: roller from its own parametrisation, wheel from N; distance vector
        nr_norm = r * math.sqrt(1.0 + rp * rp)
        nrx, nry, nrz = xr / nr_norm, -r * rp / nr_norm, zr / nr_norm
        n_len = math.sqrt(h * h + ny * ny)
        dx, dy, dz = pwx - xr, pwy - yr, pwz - zr
        pen = dx * nrx + dy * nry + dz * nrz
        normal_err = math.sqrt((nrx + nx / n_len) ** 2 + (nry + ny / n_len) ** 2 + (nrz + nz / n_len) ** 2)
        dist_err = math.sqrt((dx - pen * nrx) ** 2 + (dy - pen * nry) ** 2 + (dz - pen * nrz) ** 2)
        if normal_err > NORMAL_TOL or dist_err > DISTANCE_TOL:
            return None  # analytic condition 3: not a true solution of the parallelism conditions
        if not pen < max_penetration:
            return None  # indentation condition
        kw = (1.0 / (w * math.sqrt(1.0 + wp * wp)), -wpp / (1.0 + wp * wp) ** 1.5)
        kr = (1.0 / (r * math.sqrt(1.0 + rp * rp)), -rpp / (1.0 + rp * rp) ** 1.5)
        if not (kw[0] + kr[0] > 0.0 and kw[1] + kr[1] > 0.0):
            return None  # convexity condition
        t_len = math.hypot(xr, zr)
        tl = (zr / t_len, 0.0, -xr / t_len)
        lat = (nry * tl[2] - nrz * tl[1], nrz * tl[0] - nrx * tl[2], nrx * tl[1] - nry * tl[0])
        return ContactPoint(
            p_wheel=np.array((pwx, pwy, pwz)),
            p_roller=np.array((xr, yr, zr)),
            normal=np.array((nrx, nry, nrz)),
            tangent_long=np.array(tl),
            tangent_lat=np.array(lat),
            penetration=pen,
            x_w=xw,
            y_w=yw,
            x_r=xr,
            y_r=yr,
            curvature_wheel=kw,
            curvature_roller=kr,
        )

    def detect(self, R: np.ndarray, O: np.ndarray, max_penetration_check: float = 0.0) -> list[ContactPoint]:  # noqa: E741
        """All contacts for the pose ``(R, O)``, sorted by ``y_w``; see :func:`detect_contacts`."""
        R = np.asarray(R, dtype=float)
        O = np.asarray(O, dtype=float)  # noqa: E741 (the paper's O)
        if R.shape != (3, 3) or O.shape != (3,):
            raise ValueError(f"detect_contacts: R must be 3x3 and O a 3-vector, got {R.shape}, {O.shape}")
        if self.backend == "numba":
            return self._detect_kernel(R, O, float(max_penetration_check))
        pose = (*R.ravel().tolist(), *O.tolist())
        y = self._y_list
        prune_gap = max_penetration_check + PRUNE_STEPS * (y[1] - y[0])
        found: list[ContactPoint] = []
        for i, f, inside, key in self.scan(R, O):
            p = self.pieces[i]
            brackets = []
            change = (f[:, :-1] * f[:, 1:] <= 0.0) & (inside[:, :-1] | inside[:, 1:])  # NaN: False
            for bi, ki in zip(*(v.tolist() for v in np.nonzero(change)), strict=True):
                sg = 1.0 if bi == 0 else -1.0
                lo, hi, flo, fhi = y[ki], y[ki + 1], float(f[bi, ki]), float(f[bi, ki + 1])
                if inside[bi, ki] != inside[bi, ki + 1]:  # across a piece end: only the inside part counts
                    key_lo, key_hi = float(key[bi, ki]), float(key[bi, ki + 1])
                    lo, hi, flo, fhi = self._inside_part(p, lo, hi, flo, fhi, key_lo, key_hi, sg, pose)
                    if lo is None:
                        continue
                brackets.append((sg, lo, hi, flo, fhi))
            # near-tangent roots: |F| has a grid minimum far smaller than its variation there, so
            # a pair of roots may sit between two grid points (double root, contact appearing)
            d = f[:, 1:] - f[:, :-1]
            fm = f[:, 1:-1]
            near = (fm * d[:, :-1] < 0.0) & (fm * d[:, 1:] >= 0.0) & inside[:, 1:-1]
            near &= np.abs(fm) < TANGENCY_RATIO * (np.abs(d[:, :-1]) + np.abs(d[:, 1:]))
            for bi, ki in zip(*(v.tolist() for v in np.nonzero(near)), strict=True):
                sg = 1.0 if bi == 0 else -1.0
                vals = (float(f[bi, ki]), float(f[bi, ki + 1]), float(f[bi, ki + 2]))
                brackets += self._split_tangency(y[ki], y[ki + 1], y[ki + 2], vals, sg, p, pose)
            for sg, lo, hi, flo, fhi in brackets:
                root = self._refine(lo, hi, flo, fhi, sg, p, pose, prune_gap)
                if root is None:
                    continue
                cp = self._contact(root, pose, max_penetration_check)
                if cp is None:
                    continue
                if any(math.dist(cp.p_wheel, q.p_wheel) < MERGE_DISTANCE for q in found):
                    continue  # multiplicity > 1: one contact
                found.append(cp)
        found.sort(key=lambda c: c.y_w)
        return found

    def _detect_kernel(
        self,
        R: np.ndarray,
        O: np.ndarray,  # noqa: E741 (the paper's O)
        max_penetration_check: float,
    ) -> list[ContactPoint]:
        """:meth:`detect` by the compiled kernel (same contacts, same order)."""
        k = self._kernel
        # C-contiguous float64: the one specialisation of the kernel (no recompilation)
        rows = k.detect(
            np.ascontiguousarray(R), np.ascontiguousarray(O), *self._kernel_args, max_penetration_check
        )
        if rows.shape[0] > 1:
            rows = rows[np.argsort(rows[:, k.COL_Y_W], kind="stable")]
        out = []
        for row, v in zip(rows, rows.tolist(), strict=True):
            # the object ContactPoint(...) makes (a frozen dataclass without __post_init__),
            # filled in one step instead of its twelve object.__setattr__ calls (~3 us)
            cp = object.__new__(ContactPoint)
            cp.__dict__.update(
                p_wheel=row[k.COL_P_WHEEL : k.COL_P_WHEEL + 3],
                p_roller=row[k.COL_P_ROLLER : k.COL_P_ROLLER + 3],
                normal=row[k.COL_NORMAL : k.COL_NORMAL + 3],
                tangent_long=row[k.COL_TANGENT_LONG : k.COL_TANGENT_LONG + 3],
                tangent_lat=row[k.COL_TANGENT_LAT : k.COL_TANGENT_LAT + 3],
                penetration=v[k.COL_PENETRATION],
                x_w=v[k.COL_X_W],
                y_w=v[k.COL_Y_W],
                x_r=v[k.COL_X_R],
                y_r=v[k.COL_Y_R],
                curvature_wheel=(v[k.COL_CURVATURE_WHEEL], v[k.COL_CURVATURE_WHEEL + 1]),
                curvature_roller=(v[k.COL_CURVATURE_ROLLER], v[k.COL_CURVATURE_ROLLER + 1]),
            )
            out.append(cp)
        return out


@lru_cache(maxsize=64)
def _detector(wheel: Profile, roller: Profile, backend: Backend) -> ContactDetector:
    return ContactDetector(wheel, roller, backend=backend)


def detect_contacts(
    wheel: Profile,
    roller: Profile,
    R: np.ndarray,
    O: np.ndarray,  # noqa: E741 (the paper's O, fixed API name)
    max_penetration_check: float = 0.0,
    backend: Backend = "auto",
) -> list[ContactPoint]:
    """All contact points between ``wheel`` and ``roller`` for the pose ``(R, O)``.

    ``R`` (3x3) rotates wheel-frame vectors into the roller frame, ``O`` (3,) is the wheel-frame
    origin in the roller frame [m]. A stationary point of the distance is returned when it
    passes the paper's acceptance tests, with the indentation test ``penetration <
    max_penetration_check`` [m] (0: overlapping surfaces only; a positive value also returns
    near-contacts with a gap below it). No limit on the number of contacts. The detector of a
    profile pair (grid, tables) is built on first use and cached (profiles compare by identity).
    ``backend``: ``"auto"`` (compiled kernel when numba and the profiles' kernel data are
    available), ``"numba"`` (that kernel or a ValueError) or ``"numpy"`` (reference path); all
    give the same contacts (see the module docstring).
    """
    return _detector(wheel, roller, backend).detect(R, O, max_penetration_check)
