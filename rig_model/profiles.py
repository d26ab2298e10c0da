"""Wheel and roller profiles: revolute-surface generating functions (paper section 3.1.2).

A profile is the generating function of a surface of revolution: the radius ``w(y)`` [m] of the
body as a function of the coordinate ``y`` [m] along its rotation axis, with ``w'(y)`` and
``w''(y)``. The wheel surface is ``p_w = [x, y, -sqrt(w(y)^2 - x^2)]`` (paper eq (1)), the roller
surface ``p_r = [x, y, +sqrt(r(y)^2 - x^2)]`` (eq (3)); both use the same profile classes.

Analytic profiles: :class:`Cylinder`, :class:`Cone`, :class:`CircularCrown`. Tabulated profiles
(:class:`TabulatedProfile`) are C2 cubic splines (interpolating, or smoothing when asked) through
points read from SIMPACK ``.prw``/``.prr`` files or plain two-column ``y z`` files. Wrappers
:class:`Mirrored` (``w(-y)``, the opposite wheel of a wheelset) and :class:`Shifted` (lateral
offset). :func:`build_profile` turns a :class:`rollerrig.rig_model.config.ProfileConfig` section into a
profile of the scaled rig (lengths divided by ``phi_L``, DESIGN.md).

Profile-file conventions (SIMPACK / CONTACT, ``data/profiles/README.md``): ``y`` lateral, ``z``
positive downward, lengths in file units with ``units.len.f`` file units per metre. Radius:
wheel ``w = R_nom + z`` (the S1002 flange, z ~ +28 mm, is the largest radius), roller
``r = R_nom - z`` (rail top z = 0, the head sides go down). As read, the S1002 wheel has its
flange at negative ``y``: it is the profile of a wheel whose ``y`` axis points away from the
wheelset centre; use :class:`Mirrored` for a wheel whose ``y`` axis points to the centre.

Every profile evaluates all three derivatives in one pass with :meth:`Profile.eval`
(vectorised over numpy arrays; a few hundred points cost a few tens of microseconds).
:meth:`Profile.kernel_data` exposes the same function as plain arrays (:class:`KernelData`) for
the compiled contact kernels of :mod:`rollerrig.rig_model.contact.kernels`: exact for the classes here; a
user subclass that only defines :meth:`Profile.eval` is tabulated into a cubic Hermite spline
through ``w`` and ``w'`` every :data:`USER_PROFILE_STEP` (interpolation error of order
``h^4 w``).
"""

from __future__ import annotations

import math
from abc import ABC, abstractmethod
from bisect import bisect_right
from dataclasses import dataclass
from pathlib import Path
from typing import Literal, NamedTuple

import numpy as np
from scipy.interpolate import CubicHermiteSpline, CubicSpline, PPoly, make_splrep

from rollerrig.rig_model.base.config import ConfigError, resolve_data_path
from rollerrig.rig_model.base.vehicle import ProfileConfig

Body = Literal["wheel", "roller"]

#: Lateral half width [m] of the analytic profiles when none is given: the S1002 wheel
#: (about 130 mm wide at full scale) at the 1:5 scale of the MDM rig.
DEFAULT_HALF_WIDTH = 0.014

#: Full-scale half width [m] of an analytic profile built from a config without ``y_range``.
DEFAULT_HALF_WIDTH_FULL = 0.07

#: Fewest points a tabulated profile accepts (a cubic spline needs 4).
MIN_POINTS = 4

#: Knot spacing [m] of the spline that stands for a user profile class in the compiled kernels.
USER_PROFILE_STEP = 1e-4


class ProfileError(ConfigError):
    """A profile file or profile definition is invalid; the message names file and line."""


FloatArray = np.ndarray

#: Kind codes of :class:`KernelData` (one compiled evaluator handles all of them).
KIND_CYLINDER, KIND_CONE, KIND_CROWN, KIND_TABULATED = 0, 1, 2, 3


class KernelData(NamedTuple):
    """A profile as plain arrays: ``w(y) = f(u)``, ``w'(y) = scale f'(u)``, ``w''(y) = f''(u)``
    with ``u = scale * y + offset`` (``scale = -1`` for :class:`Mirrored`, ``offset`` from
    :class:`Shifted`) and ``f`` of kind ``kind``:

    * ``KIND_CYLINDER``: ``params = (radius,)``; ``KIND_CONE``: ``(radius, conicity)``;
      ``KIND_CROWN``: ``(radius, crown_radius)``; ``x0``, ``breaks``, ``coef`` empty.
    * ``KIND_TABULATED``: the spline's piecewise polynomial: interval starts ``x0`` (n,), interior
      breakpoints ``breaks`` (n-1,), Horner rows ``coef`` (7, n) = ``c3 c2 c1 c0 3c3 2c2 6c3``
      (scipy ``PPoly.c`` plus the derivative factors); interval of ``u`` by ``bisect_right``.
    """

    kind: int
    params: FloatArray
    x0: FloatArray
    breaks: FloatArray
    coef: FloatArray
    scale: float
    offset: float


def _analytic_kernel_data(kind: int, *params: float) -> KernelData:
    empty = np.zeros(0)
    return KernelData(kind, np.array(params, dtype=float), empty, empty, np.zeros((7, 0)), 1.0, 0.0)


def _spline_rows(spline: PPoly) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Interval starts, interior breakpoints and Horner rows ``c3 c2 c1 c0 3c3 2c2 6c3`` (7, n)
    of a cubic piecewise polynomial."""
    c = spline.c
    coef = np.ascontiguousarray(np.stack([c[0], c[1], c[2], c[3], 3.0 * c[0], 2.0 * c[1], 6.0 * c[0]]))
    return spline.x[:-1].copy(), spline.x[1:-1].copy(), coef


class Profile(ABC):
    """Generating function ``w(y)`` of a surface of revolution on ``[y_min, y_max]`` [m]."""

    y_min: float
    y_max: float

    @abstractmethod
    def eval(self, y: FloatArray | float) -> tuple[FloatArray, FloatArray, FloatArray]:
        """``(w, w', w'')`` at ``y`` in one pass; arrays of the shape of ``y``."""

    def eval_scalar(self, y: float) -> tuple[float, float, float]:
        """``(w, w', w'')`` at one point as Python floats (fast path for scalar root refinement)."""
        w, dw, d2w = self.eval(np.array(float(y)))
        return float(w), float(dw), float(d2w)

    def kernel_data(self) -> KernelData:
        """The profile as arrays for the compiled kernels. This default (for subclasses that only
        define :meth:`eval`) tabulates ``w`` and ``w'`` every :data:`USER_PROFILE_STEP` into a
        cubic Hermite spline, once."""
        cached = getattr(self, "_kernel_data", None)
        if cached is None:
            n = max(MIN_POINTS, math.ceil((self.y_max - self.y_min) / USER_PROFILE_STEP) + 1)
            y = np.linspace(self.y_min, self.y_max, n)
            w, dw, _ = self.eval(y)
            x0, breaks, coef = _spline_rows(CubicHermiteSpline(y, w, dw))
            cached = KernelData(KIND_TABULATED, np.zeros(0), x0, breaks, coef, 1.0, 0.0)
            self._kernel_data = cached
        return cached

    def w(self, y: FloatArray | float) -> FloatArray:
        """Radius [m]."""
        return self.eval(y)[0]

    def dw(self, y: FloatArray | float) -> FloatArray:
        """Slope dw/dy [-]."""
        return self.eval(y)[1]

    def d2w(self, y: FloatArray | float) -> FloatArray:
        """Second derivative d2w/dy2 [1/m]."""
        return self.eval(y)[2]

    def _check_domain(self, name: str) -> None:
        if not (math.isfinite(self.y_min) and math.isfinite(self.y_max) and self.y_min < self.y_max):
            raise ProfileError(f"{name}: need finite y_min < y_max, got [{self.y_min}, {self.y_max}]")


class Cylinder(Profile):
    """``w(y) = radius``."""

    def __init__(
        self, radius: float, y_min: float = -DEFAULT_HALF_WIDTH, y_max: float = DEFAULT_HALF_WIDTH
    ) -> None:
        if not radius > 0.0:
            raise ProfileError(f"Cylinder: radius must be > 0, got {radius!r}")
        self.radius = float(radius)
        self.y_min, self.y_max = float(y_min), float(y_max)
        self._check_domain("Cylinder")

    def eval(self, y: FloatArray | float) -> tuple[FloatArray, FloatArray, FloatArray]:
        y = np.asarray(y, dtype=float)
        zero = np.zeros_like(y)
        return zero + self.radius, zero, zero.copy()

    def eval_scalar(self, y: float) -> tuple[float, float, float]:
        return self.radius, 0.0, 0.0

    def kernel_data(self) -> KernelData:
        return _analytic_kernel_data(KIND_CYLINDER, self.radius)


class Cone(Profile):
    """``w(y) = radius - conicity * y``.

    A positive ``conicity`` makes the radius decrease towards positive ``y``: with ``y`` pointing
    away from the wheelset centre (the orientation of the S1002 file, flange at ``y < 0``) that
    is the usual coned wheel tread.
    """

    def __init__(
        self,
        radius: float,
        conicity: float,
        y_min: float = -DEFAULT_HALF_WIDTH,
        y_max: float = DEFAULT_HALF_WIDTH,
    ) -> None:
        self.radius, self.conicity = float(radius), float(conicity)
        self.y_min, self.y_max = float(y_min), float(y_max)
        self._check_domain("Cone")
        if min(self.radius - self.conicity * self.y_min, self.radius - self.conicity * self.y_max) <= 0:
            raise ProfileError(f"Cone: radius {radius} with conicity {conicity} is <= 0 on the domain")

    def eval(self, y: FloatArray | float) -> tuple[FloatArray, FloatArray, FloatArray]:
        y = np.asarray(y, dtype=float)
        zero = np.zeros_like(y)
        return self.radius - self.conicity * y, zero - self.conicity, zero

    def eval_scalar(self, y: float) -> tuple[float, float, float]:
        return self.radius - self.conicity * y, -self.conicity, 0.0

    def kernel_data(self) -> KernelData:
        return _analytic_kernel_data(KIND_CONE, self.radius, self.conicity)


class CircularCrown(Profile):
    """Crowned (torus-like) roller: ``w(y) = radius - crown_radius + sqrt(crown_radius^2 - y^2)``.

    The meridian is a circular arc of radius ``crown_radius`` through ``(0, radius)``; its
    lateral curvature is ``1/crown_radius`` (convex). The domain must lie inside
    ``|y| < crown_radius``.
    """

    def __init__(
        self,
        radius: float,
        crown_radius: float,
        y_min: float = -DEFAULT_HALF_WIDTH,
        y_max: float = DEFAULT_HALF_WIDTH,
    ) -> None:
        if not (radius > 0.0 and crown_radius > 0.0):
            raise ProfileError(
                f"CircularCrown: radius and crown_radius must be > 0, got {radius}, {crown_radius}"
            )
        self.radius, self.crown_radius = float(radius), float(crown_radius)
        self.y_min, self.y_max = float(y_min), float(y_max)
        self._check_domain("CircularCrown")
        if max(abs(self.y_min), abs(self.y_max)) >= self.crown_radius:
            raise ProfileError(
                f"CircularCrown: domain [{y_min}, {y_max}] must lie inside |y| < crown_radius "
                f"= {crown_radius}"
            )

    def eval(self, y: FloatArray | float) -> tuple[FloatArray, FloatArray, FloatArray]:
        y = np.asarray(y, dtype=float)
        rho = self.crown_radius
        root = np.sqrt(rho * rho - y * y)
        return self.radius - rho + root, -y / root, -(rho * rho) / (root * root * root)

    def eval_scalar(self, y: float) -> tuple[float, float, float]:
        rho = self.crown_radius
        root = math.sqrt(rho * rho - y * y)
        return self.radius - rho + root, -y / root, -(rho * rho) / (root * root * root)

    def kernel_data(self) -> KernelData:
        return _analytic_kernel_data(KIND_CROWN, self.radius, self.crown_radius)


class TabulatedProfile(Profile):
    """C2 cubic spline through tabulated radii ``w_i`` at strictly increasing ``y_i`` [m].

    ``smoothing = 0`` gives the interpolating not-a-knot spline (scipy ``CubicSpline``), which
    reproduces the points. ``smoothing > 0`` is the allowed RMS deviation [m] of a smoothing
    cubic spline (scipy ``make_splrep`` with ``s = n * smoothing**2``), for noisy measured
    profiles. The spline is kept as piecewise-polynomial coefficients so that :meth:`eval`
    returns ``w, w', w''`` with one interval search and one Horner pass.
    """

    def __init__(self, y: FloatArray, w: FloatArray, smoothing: float = 0.0, source: str = "<array>") -> None:
        y = np.asarray(y, dtype=float)
        w = np.asarray(w, dtype=float)
        self.source = source
        if y.ndim != 1 or y.shape != w.shape:
            raise ProfileError(f"{source}: y and w must be 1-D arrays of equal length")
        if y.size < MIN_POINTS:
            raise ProfileError(f"{source}: {y.size} profile points, need at least {MIN_POINTS}")
        if not (np.all(np.isfinite(y)) and np.all(np.isfinite(w))):
            raise ProfileError(f"{source}: profile contains NaN or infinite values")
        if np.any(np.diff(y) <= 0.0):
            i = int(np.argmax(np.diff(y) <= 0.0))
            raise ProfileError(
                f"{source}: y must be strictly increasing (point {i + 1}: {y[i]} -> {y[i + 1]})"
            )
        if np.any(w <= 0.0):
            raise ProfileError(f"{source}: radius must be > 0 everywhere (min {w.min()})")
        if not (smoothing >= 0.0 and math.isfinite(smoothing)):
            raise ProfileError(f"{source}: smoothing must be a finite value >= 0, got {smoothing!r}")
        self.y_points, self.w_points, self.smoothing = y, w, float(smoothing)
        if smoothing == 0.0:
            spline: PPoly = CubicSpline(y, w, bc_type="not-a-knot")
        else:
            spline = PPoly.from_spline(make_splrep(y, w, k=3, s=y.size * smoothing**2))
        keep = np.diff(spline.x) > 0.0  # B-spline conversion leaves zero-length end intervals
        self.spline = PPoly(spline.c[:, keep], np.append(spline.x[:-1][keep], spline.x[-1]))
        # interval starts, interior breakpoints (interval search) and Horner rows
        self._x0, self._breaks, self._coef = _spline_rows(self.spline)
        self._breaks_list: list[float] = self._breaks.tolist()
        self._rows: list[tuple[float, ...]] = [
            (x0, *row) for x0, row in zip(self._x0.tolist(), self._coef.T.tolist(), strict=True)
        ]
        self.y_min, self.y_max = float(y[0]), float(y[-1])

    def eval(self, y: FloatArray | float) -> tuple[FloatArray, FloatArray, FloatArray]:
        y = np.asarray(y, dtype=float)
        i = np.searchsorted(self._breaks, y, side="right")
        t = y - self._x0[i]
        c3, c2, c1, c0, c3x3, c2x2, c3x6 = self._coef[:, i]  # rows: c3 c2 c1 c0 3c3 2c2 6c3
        w = ((c3 * t + c2) * t + c1) * t + c0
        dw = (c3x3 * t + c2x2) * t + c1
        d2w = c3x6 * t + c2x2
        return w, dw, d2w

    def eval_scalar(self, y: float) -> tuple[float, float, float]:
        x0, c3, c2, c1, c0, c3x3, c2x2, c3x6 = self._rows[bisect_right(self._breaks_list, y)]
        t = y - x0
        return ((c3 * t + c2) * t + c1) * t + c0, (c3x3 * t + c2x2) * t + c1, c3x6 * t + c2x2

    def kernel_data(self) -> KernelData:
        return KernelData(KIND_TABULATED, np.zeros(0), self._x0, self._breaks, self._coef, 1.0, 0.0)

    @classmethod
    def from_file(
        cls,
        path: str | Path,
        scale: float = 1.0,
        *,
        nominal_radius: float,
        body: Body,
        y_range: tuple[float, float] | None = None,
        smoothing: float = 0.0,
        two_column_units_per_metre: float = 1000.0,
    ) -> TabulatedProfile:
        """Read a profile file (see :func:`read_profile_points`) into a radius function.

        ``y_range`` [m] restricts the points to ``y_lo <= y <= y_hi`` in the file's (unscaled)
        profile coordinates, after the file's own transformations; ``smoothing`` [m] is given at
        the file's scale too. Then every length is multiplied by ``scale`` (``1/phi_L`` for a
        scaled rig) and the radius is ``nominal_radius + z`` (wheel) or ``nominal_radius - z``
        (roller), with ``nominal_radius`` [m] already at the target scale.
        """
        if body not in ("wheel", "roller"):
            raise ProfileError(f"{path}: body must be 'wheel' or 'roller', got {body!r}")
        if not scale > 0.0:
            raise ProfileError(f"{path}: scale must be > 0, got {scale!r}")
        pts = read_profile_points(path, two_column_units_per_metre, y_range)
        if pts.profile_type is not None and pts.profile_type != ("wheel" if body == "wheel" else "rail"):
            raise ProfileError(
                f"{path}: header says a {pts.profile_type} profile, but it is used for the {body}"
            )
        z = pts.z * scale
        radius = nominal_radius + z if body == "wheel" else nominal_radius - z
        return cls(pts.y * scale, radius, smoothing=smoothing * scale, source=str(path))


class Mirrored(Profile):
    """``w(-y)``: the same body seen with its lateral axis reversed (left vs right wheel)."""

    def __init__(self, profile: Profile) -> None:
        self.profile = profile
        self.y_min, self.y_max = -profile.y_max, -profile.y_min

    def eval(self, y: FloatArray | float) -> tuple[FloatArray, FloatArray, FloatArray]:
        w, dw, d2w = self.profile.eval(-np.asarray(y, dtype=float))
        return w, -dw, d2w

    def eval_scalar(self, y: float) -> tuple[float, float, float]:
        w, dw, d2w = self.profile.eval_scalar(-y)
        return w, -dw, d2w

    def kernel_data(self) -> KernelData:
        inner = self.profile.kernel_data()
        # w(-y): u = scale_in * (-y) + offset_in
        return inner._replace(scale=-inner.scale)


class Shifted(Profile):
    """``w(y - offset)``: the profile moved laterally by ``offset`` [m]."""

    def __init__(self, profile: Profile, offset: float) -> None:
        self.profile, self.offset = profile, float(offset)
        self.y_min, self.y_max = profile.y_min + self.offset, profile.y_max + self.offset

    def eval(self, y: FloatArray | float) -> tuple[FloatArray, FloatArray, FloatArray]:
        return self.profile.eval(np.asarray(y, dtype=float) - self.offset)

    def eval_scalar(self, y: float) -> tuple[float, float, float]:
        return self.profile.eval_scalar(y - self.offset)

    def kernel_data(self) -> KernelData:
        inner = self.profile.kernel_data()
        # w(y - offset): u = scale_in * (y - offset) + offset_in
        return inner._replace(offset=inner.offset - inner.scale * self.offset)


# ---------------------------------------------------------------------------------------------
# Profile files
# ---------------------------------------------------------------------------------------------

SIMPACK_SUFFIXES = (".prw", ".prr")
TWO_COLUMN_SUFFIXES = (".txt", ".dat", ".csv")

_SIMPACK_KEYS = {
    "header": {"version": int, "type": int},
    "spline": {
        "approx.smooth": float,
        "file": str,
        "file.mtime": int,
        "comment": str,
        "type": int,
        "point.dist.min": float,
        "shift.y": float,
        "shift.z": float,
        "rotate": float,
        "bound.y.min": float,
        "bound.y.max": float,
        "bound.z.min": float,
        "bound.z.max": float,
        "mirror.y": int,
        "mirror.z": int,
        "inversion": int,
        "units.len": str,
        "units.ang": str,
        "units.len.f": float,
        "units.ang.f": float,
    },
}


@dataclass(frozen=True)
class ProfilePoints:
    """Profile points in metres, file coordinates (z downward), sorted by increasing ``y``.

    ``lines`` are the 1-based line numbers of the points in the file; ``profile_type`` is
    ``"wheel"``/``"rail"`` from a SIMPACK header, else None.
    """

    y: FloatArray
    z: FloatArray
    lines: np.ndarray
    profile_type: Literal["wheel", "rail"] | None
    source: str


def read_profile_points(
    path: str | Path,
    two_column_units_per_metre: float = 1000.0,
    y_range: tuple[float, float] | None = None,
) -> ProfilePoints:
    """Read a SIMPACK ``.prw``/``.prr`` or a two-column ``y z`` file into :class:`ProfilePoints`.

    SIMPACK: ``header``/``spline``/``point`` blocks, ``key = value`` lines, ``!`` comments; the
    points between ``point.begin`` and ``point.end`` are ``y z [weight]``. The file's own
    modifications are applied in SIMPACK's order (as CONTACT's reader does): minimum point
    distance, shift, rotation, y bounds, z clipping, ``mirror.y``, ``mirror.z``, ``inversion``
    (order only), then ``units.len.f`` (file units per metre, required).
    Two-column (``.txt``/``.dat``/``.csv``): ``y z`` per line (whitespace or comma separated),
    ``!``/``#``/``%`` comment lines, lengths in ``two_column_units_per_metre`` units per metre.
    ``y_range`` [m] then keeps the points with ``y_lo <= y <= y_hi``. The result must be
    strictly monotonic in ``y`` (reversed if decreasing), finite and have at least 4 points.
    """
    path = Path(path)
    if not path.is_file():
        raise ProfileError(f"{path}: profile file not found")
    suffix = path.suffix.lower()
    text = path.read_text(encoding="utf-8", errors="replace").splitlines()
    if suffix in SIMPACK_SUFFIXES:
        y, z, lines, ptype = _parse_simpack(text, str(path))
    elif suffix in TWO_COLUMN_SUFFIXES:
        if not two_column_units_per_metre > 0.0:
            raise ProfileError(f"{path}: two_column_units_per_metre must be > 0")
        y, z, lines = _parse_two_column(text, str(path))
        y, z, ptype = y / two_column_units_per_metre, z / two_column_units_per_metre, None
    else:
        raise ProfileError(
            f"{path}: unknown profile format '{suffix}'; supported: SIMPACK "
            f"{', '.join(SIMPACK_SUFFIXES)} and two-column {', '.join(TWO_COLUMN_SUFFIXES)}"
        )
    bad = ~(np.isfinite(y) & np.isfinite(z))
    if np.any(bad):
        raise ProfileError(f"{path}:{lines[np.argmax(bad)]}: NaN or infinite profile value")
    if y_range is not None:
        lo, hi = y_range
        if not lo < hi:
            raise ProfileError(f"{path}: y_range must be (low, high) with low < high, got {y_range}")
        keep = (y >= lo) & (y <= hi)
        y, z, lines = y[keep], z[keep], lines[keep]
    range_txt = f" within y_range {tuple(y_range)} m" if y_range is not None else ""
    if y.size < MIN_POINTS:
        raise ProfileError(f"{path}: {y.size} profile points{range_txt}, need at least {MIN_POINTS}")
    dy = np.diff(y)
    if np.all(dy < 0.0):
        y, z, lines = y[::-1], z[::-1], lines[::-1]
    elif not np.all(dy > 0.0):
        direction = 1.0 if dy[0] > 0.0 else -1.0
        k = int(np.argmax(direction * dy <= 0.0))
        raise ProfileError(
            f"{path}:{lines[k + 1]}: profile y is not strictly monotonic{range_txt} "
            f"(y = {y[k]:.9g} m at line {lines[k]}, then {y[k + 1]:.9g} m); vertical or overhanging "
            f"parts must be cut off with y_range"
        )
    return ProfilePoints(y=y, z=z, lines=lines, profile_type=ptype, source=str(path))


def _parse_two_column(text: list[str], source: str) -> tuple[FloatArray, FloatArray, np.ndarray]:
    ys: list[float] = []
    zs: list[float] = []
    lines: list[int] = []
    for lineno, raw in enumerate(text, start=1):
        s = raw.strip()
        if not s or s[0] in "!#%":
            continue
        fields = s.replace(",", " ").split()
        if len(fields) != 2:
            raise ProfileError(f"{source}:{lineno}: expected two numbers 'y z', got {raw.strip()!r}")
        try:
            ys.append(float(fields[0]))
            zs.append(float(fields[1]))
        except ValueError:
            raise ProfileError(
                f"{source}:{lineno}: expected two numbers 'y z', got {raw.strip()!r}"
            ) from None
        lines.append(lineno)
    return np.array(ys), np.array(zs), np.array(lines, dtype=int)


def _parse_simpack(
    text: list[str], source: str
) -> tuple[FloatArray, FloatArray, np.ndarray, Literal["wheel", "rail"] | None]:
    """Parse a SIMPACK profile; apply its modifications; lengths to metres."""
    values: dict[str, dict[str, object]] = {"header": {}, "spline": {}}
    section: str | None = None
    in_points = False
    seen_points = False
    rows: list[list[float]] = []
    lines: list[int] = []
    for lineno, raw in enumerate(text, start=1):
        s = raw.split("!", 1)[0].strip()
        if not s:
            continue
        where = f"{source}:{lineno}"
        if s.endswith(".begin") or s.endswith(".end"):
            name, _, tag = s.rpartition(".")
            if tag == "begin":
                if name in ("header", "spline") and section is None and not in_points:
                    section = name
                elif name == "point" and section == "spline" and not in_points and not seen_points:
                    in_points = seen_points = True
                else:
                    raise ProfileError(f"{where}: unexpected '{s}'")
            else:
                if name == "point" and in_points:
                    in_points = False
                elif name == section and not in_points:
                    section = None
                else:
                    raise ProfileError(f"{where}: unexpected '{s}'")
            continue
        if in_points:
            fields = s.replace(",", " ").split()
            try:
                row = [float(f) for f in fields]
            except ValueError:
                row = []
            if len(row) not in (2, 3):
                raise ProfileError(f"{where}: expected a point 'y z [weight]', got {raw.strip()!r}")
            rows.append(row[:2])
            lines.append(lineno)
            continue
        if "=" not in s or section is None:
            raise ProfileError(f"{where}: expected 'key = value' inside a header or spline block, got {s!r}")
        key, _, val = (part.strip() for part in s.partition("="))
        kind = _SIMPACK_KEYS[section].get(key)
        if kind is None:
            raise ProfileError(f"{where}: unknown key '{key}' in {section} block")
        try:
            if kind is str:
                values[section][key] = val.strip("'\"")
            elif kind is int:
                values[section][key] = int(round(float(val)))
            else:
                values[section][key] = float(val)
        except ValueError:
            raise ProfileError(f"{where}: '{key}' needs a number, got {val!r}") from None
    if section is not None or in_points:
        raise ProfileError(f"{source}: block '{'point' if in_points else section}' is not closed")
    if not seen_points:
        raise ProfileError(f"{source}: no point.begin ... point.end block")
    if not rows:
        raise ProfileError(f"{source}: the point block is empty")
    sp = values["spline"]
    if "units.len.f" not in sp:
        raise ProfileError(
            f"{source}: missing 'units.len.f' (file length units per metre) in the spline block"
        )
    units = float(sp["units.len.f"])  # type: ignore[arg-type]
    if not units > 0.0:
        raise ProfileError(f"{source}: 'units.len.f' must be > 0, got {units}")
    pts = np.array(rows, dtype=float)
    line_arr = np.array(lines, dtype=int)

    def num(key: str, default: float = 0.0) -> float:
        return float(sp.get(key, default))  # type: ignore[arg-type]

    if num("point.dist.min") >= 1e-12:  # 1: drop points closer than the minimum distance in y
        keep = [0]
        for i in range(1, len(pts)):
            if abs(pts[keep[-1], 0] - pts[i, 0]) > num("point.dist.min"):
                keep.append(i)
        pts, line_arr = pts[keep], line_arr[keep]
    pts[:, 0] += num("shift.y")  # 2: shift
    pts[:, 1] += num("shift.z")
    angle = num("rotate") / num("units.ang.f", 1.0)  # 3: rotation about x
    if angle != 0.0:
        rot = np.array([[math.cos(angle), -math.sin(angle)], [math.sin(angle), math.cos(angle)]])
        pts = pts @ rot.T
    if num("bound.y.min", 1.0) < num("bound.y.max", 0.0):  # 4: y bounds (active if min < max)
        keep_mask = (pts[:, 0] >= num("bound.y.min")) & (pts[:, 0] <= num("bound.y.max"))
        pts, line_arr = pts[keep_mask], line_arr[keep_mask]
    if num("bound.z.min", 1.0) < num("bound.z.max", 0.0):  # 4: z clipping
        pts[:, 1] = np.clip(pts[:, 1], num("bound.z.min"), num("bound.z.max"))
    if int(num("mirror.y")) == 1:  # 5: mirroring
        pts[:, 0] = -pts[:, 0]
    if int(num("mirror.z")) == 1:
        pts[:, 1] = -pts[:, 1]
    if int(num("inversion")) == 1:  # 6: data order
        pts, line_arr = pts[::-1], line_arr[::-1]
    pts = pts / units  # 7: units
    header_type = values["header"].get("type")
    ptype: Literal["wheel", "rail"] | None = (
        {0: "rail", 1: "wheel"}.get(header_type) if header_type is not None else None
    )  # type: ignore[arg-type]
    if header_type is not None and ptype is None:
        raise ProfileError(f"{source}: header 'type' must be 0 (rail) or 1 (wheel), got {header_type}")
    return pts[:, 0].copy(), pts[:, 1].copy(), line_arr, ptype


# ---------------------------------------------------------------------------------------------
# Config -> profile
# ---------------------------------------------------------------------------------------------


def build_profile(
    cfg: ProfileConfig, nominal_radius_scaled: float, scale_factor: float, body: Body
) -> Profile:
    """The profile of ``cfg`` for the scaled rig.

    ``scale_factor`` is ``phi_L`` (full/scaled, 5 for the 1:5 rig, as in
    :class:`rollerrig.rig_model.base.scaling.Scaling`): every full-scale length of ``cfg`` (``y_range``,
    ``crown_radius``, ``smoothing``, the file's points) is divided by it.
    ``nominal_radius_scaled`` [m] is the body's rolling radius on the scaled rig. Analytic kinds
    use ``y_range`` (full scale) as their domain, default +-``DEFAULT_HALF_WIDTH_FULL``.
    """
    if not scale_factor > 0.0:
        raise ProfileError(f"build_profile: scale_factor (phi_L) must be > 0, got {scale_factor!r}")
    if not nominal_radius_scaled > 0.0:
        raise ProfileError(f"build_profile: nominal_radius_scaled must be > 0, got {nominal_radius_scaled!r}")
    if cfg.kind == "tabulated":
        assert cfg.file is not None  # enforced by ProfileConfig
        return TabulatedProfile.from_file(
            resolve_data_path(cfg.file),
            scale=1.0 / scale_factor,
            nominal_radius=nominal_radius_scaled,
            body=body,
            y_range=cfg.y_range,
            smoothing=cfg.smoothing,
        )
    lo, hi = cfg.y_range if cfg.y_range is not None else (-DEFAULT_HALF_WIDTH_FULL, DEFAULT_HALF_WIDTH_FULL)
    lo, hi = lo / scale_factor, hi / scale_factor
    if cfg.kind == "cylinder":
        return Cylinder(nominal_radius_scaled, lo, hi)
    if cfg.kind == "cone":
        return Cone(nominal_radius_scaled, cfg.conicity, lo, hi)
    assert cfg.crown_radius is not None  # enforced by ProfileConfig
    return CircularCrown(nominal_radius_scaled, cfg.crown_radius / scale_factor, lo, hi)
