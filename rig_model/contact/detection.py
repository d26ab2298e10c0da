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
every roller piece (precomputed wheel values, the roller inverse from precomputed tables).
Beyond a piece end the roller point is clamped to the end, which continues ``F`` continuously,
so that roots next to a piece end or the roller edge are still bracketed. Sign changes are
bracketed and refined by a safeguarded secant method on the exact ``F`` (Newton for ``y_r``);
brackets whose estimated gap is far above ``max_penetration_check`` are skipped. Where ``|F|``
has a grid minimum that is small against the neighbouring variation (a pair of roots may lie
between two grid points: a near-double root, a contact appearing), the extremum of the exact
``F`` is located by parabolic interpolation and, if ``F`` changes sign there, both roots are
bracketed. Roots closer than ``grid_step`` with a sampled sign change between them (three roots
in one cell, as in nearly conformal contact) can still be missed. Acceptance (paper):
indentation ``p_n < max_penetration_check`` (0: the paper's ``p_n < 0``), convexity ``k_long_w +
k_long_r > 0`` and ``k_lat_w + k_lat_r > 0``, analytic conditions (real square roots, ``y_r``
inside the roller piece, ``|F|`` small at the refined point) and the true parallelism residuals
of the original conditions; roots closer than ``kernels.detection.MERGE_DISTANCE`` are one contact
(multiplicity > 1). In this form ``F`` has no poles where it is valid (``N_z < 0``; the paper's
ratios of eqs (10)-(12) are gone); a sampled sign change without a root (a jump) converges to a
point with ``|F|`` large and is rejected.

Implementation: the detection runs in the compiled kernels of :mod:`rollerrig.rig_model.contact.kernels`
(the one implementation of these maths, tolerances included); this module prepares what does
not depend on the pose (the wheel grid, the roller pieces and their inverse tables, the packed
profiles) once per profile pair and turns the kernel's rows into :class:`ContactPoint` objects.
Any :class:`rollerrig.rig_model.profiles.Profile` works: analytic and tabulated profiles give their exact
data to the kernels, other subclasses are tabulated into a fine spline
(:meth:`rollerrig.rig_model.profiles.Profile.kernel_data`).

Curvature sign convention: positive = convex (a cylinder of radius ``R`` has ``1/R`` in the
rolling direction); ``curvature_*`` = (rolling-direction curvature ``1/(w sqrt(1+w'^2))``,
lateral curvature ``-w''/(1+w'^2)^{3/2}``) of each body in its own principal directions (the
angle between wheel and roller principal directions, the yaw, is not applied).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import lru_cache
from typing import NamedTuple

import numpy as np

from rollerrig.rig_model.contact.kernels import detection as detection_kernel
from rollerrig.rig_model.profiles import Profile

#: Default spacing [m] of the wheel grid on which F is sampled (scaled rig: 260 points on S1002).
DEFAULT_GRID_STEP = 1e-4
#: Points of the roller tables used to invert r' (and g) on the grid.
ROLLER_TABLE_POINTS = 8001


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
class RollerPiece:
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


def _roller_pieces(roller: Profile, n_table: int) -> list[RollerPiece]:
    """Split the roller domain into stretches of one kind (see :class:`RollerPiece`)."""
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
            RollerPiece(
                curved=bool(kind[lo] != 0),
                key=np.ascontiguousarray(key),
                y_tab=np.ascontiguousarray(ytab),
                g_tab=np.ascontiguousarray(gtab),
            )
        )
    return pieces


class KernelArgs(NamedTuple):
    """What the compiled detection needs of one profile pair (:func:`.kernels.detection.detect`)."""

    wheel: np.ndarray
    roller: np.ndarray
    grid: np.ndarray
    pieces: np.ndarray
    bounds: np.ndarray


class ContactDetector:
    """Semi-analytic contact detection for one wheel profile and one roller profile.

    The pose-independent parts (wheel grid values, roller inverse tables, packed profiles:
    :attr:`kernel_args`) are computed once here; :meth:`detect` is then one call of the compiled
    kernel. ``grid_step`` [m] is the sampling of ``F(y_w)``: two roots closer than it can be
    missed.
    """

    def __init__(self, wheel: Profile, roller: Profile, grid_step: float = DEFAULT_GRID_STEP) -> None:
        if not grid_step > 0.0:
            raise ValueError(f"ContactDetector: grid_step must be > 0, got {grid_step!r}")
        self.wheel, self.roller = wheel, roller
        n = max(8, math.ceil((wheel.y_max - wheel.y_min) / grid_step) + 1)
        self.y_grid = np.linspace(wheel.y_min, wheel.y_max, n)
        w, wp, _ = wheel.eval(self.y_grid)
        ww = w * wp  # w w'
        self.pieces = _roller_pieces(roller, ROLLER_TABLE_POINTS)
        self.kernel_args = KernelArgs(
            detection_kernel.pack_profile(wheel.kernel_data()),
            detection_kernel.pack_profile(roller.kernel_data()),
            # wheel-axis point of the normal line y_w + w w', eq (1)
            np.ascontiguousarray(np.stack([self.y_grid, w, ww, self.y_grid + ww])),
            detection_kernel.pack_pieces([(p.curved, p.key, p.y_tab, p.g_tab) for p in self.pieces]),
            detection_kernel.pack_bounds(wheel, self.y_grid, roller, grid_step),
        )

    @staticmethod
    def _pose(R: np.ndarray, O: np.ndarray) -> tuple[np.ndarray, np.ndarray]:  # noqa: E741, N803
        R = np.ascontiguousarray(R, dtype=float)
        O = np.ascontiguousarray(O, dtype=float)  # noqa: E741 (the paper's O)
        if R.shape != (3, 3) or O.shape != (3,):
            raise ValueError(f"detect_contacts: R must be 3x3 and O a 3-vector, got {R.shape}, {O.shape}")
        return R, O

    def scan(self, R: np.ndarray, O: np.ndarray) -> list[tuple[int, np.ndarray, np.ndarray, np.ndarray]]:  # noqa: E741, N803
        """``F`` on the grid: for each roller piece ``(index, F, inside, key)``, arrays of shape
        (2, n) (branch, grid point); ``key`` is the table variable (``S`` on curved pieces, ``Y``
        on nearly straight ones). ``F`` is NaN where the branch is not real or not a lower-half
        contact. Outside the piece (``inside`` False) the roller point is clamped to the piece
        end, which continues ``F`` continuously, so that a root close to a piece end or to the
        roller edge is still bracketed; such a root is kept only if it lies inside. Grid values
        use the roller tables (interpolated), which is enough for bracketing."""
        R, O = self._pose(R, O)  # noqa: E741
        f, inside, key = detection_kernel.scan(R, O, self.kernel_args.grid, self.kernel_args.pieces)
        return [(i, f[i], inside[i], key[i]) for i in range(len(self.pieces))]

    def f_exact(self, y_w: float, branch: int, piece: int, R: np.ndarray, O: np.ndarray) -> float | None:  # noqa: E741, N803
        """Exact ``F(y_w)`` of eq (12) on ``branch`` (0: + root, 1: - root of eq (9)) and roller
        piece ``piece`` (index in :attr:`pieces`), or None where the branch is not real or not a
        lower-half contact; the value the grid of :meth:`scan` approximates."""
        if not 0 <= piece < len(self.pieces):
            raise ValueError(f"f_exact: piece must be in [0, {len(self.pieces)}), got {piece!r}")
        R, O = self._pose(R, O)  # noqa: E741
        a = self.kernel_args
        ok, f = detection_kernel.f_exact(
            float(y_w), int(branch), int(piece), R, O, a.wheel, a.roller, a.pieces
        )
        return f if ok else None

    def detect(self, R: np.ndarray, O: np.ndarray, max_penetration_check: float = 0.0) -> list[ContactPoint]:  # noqa: E741, N803
        """All contacts for the pose ``(R, O)``, sorted by ``y_w``; see :func:`detect_contacts`."""
        R, O = self._pose(R, O)  # noqa: E741
        return _sorted_points(detection_kernel.detect(R, O, *self.kernel_args, float(max_penetration_check)))

    def detect_on_grid(
        self,
        R: np.ndarray,  # noqa: N803
        O: np.ndarray,  # noqa: E741, N803
        grid_values: list[tuple[int, np.ndarray, np.ndarray, np.ndarray]],
        max_penetration_check: float = 0.0,
    ) -> list[ContactPoint]:
        """The contacts :meth:`detect` finds when the grid values of ``F`` are ``grid_values``
        (the list :meth:`scan` returns, possibly altered): probes the bracketing, refinement and
        acceptance on their own."""
        R, O = self._pose(R, O)  # noqa: E741
        f, inside, key = (np.ascontiguousarray([v[j] for v in grid_values]) for j in (1, 2, 3))
        a = self.kernel_args
        rows = detection_kernel.detect_on_grid(
            R, O, f.astype(float), inside.astype(bool), key.astype(float), a.wheel, a.roller, a.grid,
            a.pieces, float(max_penetration_check),
        )  # fmt: skip
        return _sorted_points(rows)


def _sorted_points(rows: np.ndarray) -> list[ContactPoint]:
    """The :class:`ContactPoint` objects of kernel rows, sorted by ``y_w`` (stable)."""
    if rows.shape[0] > 1:
        rows = rows[np.argsort(rows[:, detection_kernel.COL_Y_W], kind="stable")]
    return [_contact_point(row) for row in rows]


def _contact_point(row: np.ndarray) -> ContactPoint:
    """The :class:`ContactPoint` of one row of
    :func:`rollerrig.rig_model.contact.kernels.detection.detect`."""
    k = detection_kernel
    v = row.tolist()
    # the object ContactPoint(...) makes (a frozen dataclass without __post_init__), filled in
    # one step instead of its twelve object.__setattr__ calls (~3 us)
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
    return cp


@lru_cache(maxsize=64)
def contact_detector(wheel: Profile, roller: Profile) -> ContactDetector:
    """The :class:`ContactDetector` of a profile pair, built on first use and cached (profiles
    compare by identity)."""
    return ContactDetector(wheel, roller)


def detect_contacts(
    wheel: Profile,
    roller: Profile,
    R: np.ndarray,  # noqa: N803
    O: np.ndarray,  # noqa: E741, N803 (the paper's O, fixed API name)
    max_penetration_check: float = 0.0,
) -> list[ContactPoint]:
    """All contact points between ``wheel`` and ``roller`` for the pose ``(R, O)``.

    ``R`` (3x3) rotates wheel-frame vectors into the roller frame, ``O`` (3,) is the wheel-frame
    origin in the roller frame [m]. A stationary point of the distance is returned when it
    passes the paper's acceptance tests, with the indentation test ``penetration <
    max_penetration_check`` [m] (0: overlapping surfaces only; a positive value also returns
    near-contacts with a gap below it). No limit on the number of contacts.
    """
    return contact_detector(wheel, roller).detect(R, O, max_penetration_check)
