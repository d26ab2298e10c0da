"""Tabulated contact geometry as compiled (numba) kernels: the roots of eq (12) looked up in a table
instead of scanned on the wheel grid, then refined exactly (issue 21, lever 3); the table is built
by :mod:`rollerrig.rig_model.contact.geometry_table`.

Real-time wheel-rail codes tabulate the contact geometry over the wheelset's lateral shift (and
yaw and roll) and interpolate it. Here the table holds, at each node of a regular grid over the
wheel's lateral offset ``O_y`` from its roller band and the roller-frame components ``a_x, a_z``
of its axle direction (yaw and roll), every root of ``F(y_w)`` (eq (12)) that the exact detection
accepts at the node's pose, with a generous indentation bound: its roller piece, its branch of eq
(9), ``y_w`` and its gap. At run time (:func:`detect_tabulated`) the cell of the pose is found;
when its eight corners hold the same roots (count, pieces and branches: a *regular* cell), each
root's ``y_w`` is interpolated (trilinear), bracketed by two exact evaluations of ``F`` and
refined by the same safeguarded secant, acceptance tests and merging as the exact detection
(:func:`rollerrig.rig_model.contact.kernels.detection._add`). So a contact it returns is the exact
one (the same root to the secant's ``ROOT_XTOL``), found with a few evaluations of ``F`` instead
of the grid scan.

The exact detection (:func:`rollerrig.rig_model.contact.kernels.detection.detect_into`) runs
instead for the whole pair when the pose is outside the table (lateral offset, yaw, roll, or the
longitudinal and vertical offsets farther than their tolerances from the table's), when the cell
is not regular (a root appears or vanishes between its corners: flange contact coming, a root
leaving the roller piece), when a root's bracket is not found, or when the table is empty. What
the table cannot see is a pair of roots that appears and vanishes again inside one cell; the
random-pose comparison of ``tests/test_contact_tabulated.py`` measures how often that happens.

Table layout (flat float64): ``[n_y, n_ax, n_az, y_0, dy, ax_0, dax, az_0, daz, ox, oz, tol_ox,
tol_oz, gap_margin, max_roots, stride]`` (:data:`HEAD`), then per node (index ``(i_y n_ax + i_ax)
n_az + i_az``) ``stride = 2 + 5 max_roots`` values: 1 if the cell whose lowest corner the node is
is regular (else 0), the root count (-1: more than ``max_roots``, or roots that change within the
vertical tolerance) and per root ``piece, branch, y_w, gap, dy_w/dO_z``, sorted by piece, branch
and ``y_w`` (the last, from the vertical range's ends, corrects the interpolated ``y_w`` for the
pose's vertical offset). An empty table: the exact detection only.
"""

from __future__ import annotations

import math
import sys

import numpy as np
from numba import njit

from rollerrig.rig_model import kernel_cache, profiles
from rollerrig.rig_model.contact.kernels import detection
from rollerrig.rig_model.contact.kernels.detection import COL_PIECE, PRUNE_STEPS, detect_into

Arr = np.ndarray

#: Values of the table's header (module docstring) and per stored root.
HEAD = 16
ROOT_VALUES = 5
#: First half width [m] of the bracket around an interpolated root, its growth factor per try,
#: and the largest half width in wheel-grid steps (beyond it: the exact detection).
BRACKET_START = 2e-6
BRACKET_GROWTH = 8.0
BRACKET_MAX_STEPS = 2.0


@njit(cache=True, error_model="numpy", _nrt=False)
def _cell(table: Arr, R: Arr, O: Arr) -> tuple[int, float, float, float]:  # noqa: E741, N803
    """Index of the cell's lowest node and the fractions of the pose in it; ``-1`` when the pose
    is outside the table."""
    n_y, n_ax, n_az = int(table[0]), int(table[1]), int(table[2])
    if abs(O[0] - table[9]) > table[11] or abs(O[2] - table[10]) > table[12]:
        return -1, 0.0, 0.0, 0.0
    u = (O[1] - table[3]) / table[4]
    v = (R[0, 1] - table[5]) / table[6]
    w = (R[2, 1] - table[7]) / table[8]
    if not (u >= 0.0 and v >= 0.0 and w >= 0.0):  # also NaN
        return -1, 0.0, 0.0, 0.0
    iu, iv, iw = int(u), int(v), int(w)
    if iu >= n_y - 1 or iv >= n_ax - 1 or iw >= n_az - 1:
        return -1, 0.0, 0.0, 0.0
    return (iu * n_ax + iv) * n_az + iw, u - iu, v - iv, w - iw


@njit(cache=True, error_model="numpy", _nrt=False)
def _regular(table: Arr, node: int) -> int:
    """The root count of the cell at ``node`` when it is regular (its eight corners hold the same
    roots, :func:`rollerrig.rig_model.contact.geometry_table.build_geometry_table`), else -1."""
    base = HEAD + node * int(table[15])
    return int(table[base + 1]) if table[base] == 1.0 else -1


@njit(cache=True, error_model="numpy", _nrt=False)
def _interpolated(table: Arr, node: int, fu: float, fv: float, fw: float, col: int) -> float:
    """Trilinear interpolation of value ``col`` (offset in a node) over the cell at ``node``."""
    n_ax, n_az = int(table[1]), int(table[2])
    stride = int(table[15])
    total = 0.0
    for c in range(8):
        corner = node + (c >> 2) * n_ax * n_az + ((c >> 1) & 1) * n_az + (c & 1)
        weight = fu if c >> 2 else 1.0 - fu
        weight *= fv if (c >> 1) & 1 else 1.0 - fv
        weight *= fw if c & 1 else 1.0 - fw
        total += weight * table[HEAD + corner * stride + col]
    return total


@njit(cache=True, error_model="numpy", _nrt=False)
def tabulated_count(
    R: Arr, O: Arr, wheel: Arr, roller: Arr, grid: Arr, pieces: Arr, bounds: Arr,  # noqa: E741, N803
    max_penetration: float, work: tuple, table: Arr,
) -> int:  # fmt: skip
    """The number of accepted contacts of the pose ``R``, ``O``, their rows in the contact rows of
    ``work`` as :func:`rollerrig.rig_model.contact.kernels.detection.detect_count` leaves them (the
    same rows, in table order: the caller sorts them by ``y_w``; a count above the rows'
    capacity: not all kept), from the table where it holds the pose, else from the exact
    detection (module docstring). Compiled without reference counting: it returns no array."""
    if table.size == 0:
        return detection.detect_count(R, O, wheel, roller, grid, pieces, bounds, max_penetration, work)
    counters = work[10]
    node, fu, fv, fw = _cell(table, R, O)
    count = _regular(table, node) if node >= 0 else -1
    if count < 0:
        counters[1] += 1.0
        return detection.detect_count(R, O, wheel, roller, grid, pieces, bounds, max_penetration, work)
    found, pose = work[7], work[8]
    detection._pose_into(R, O, pose)
    step = grid[0, 1] - grid[0, 0]
    prune_gap = max_penetration + PRUNE_STEPS * step
    reach = max(max_penetration, 0.0) + abs(O[2] - table[10]) + table[13]
    n_found = 0
    base = HEAD + node * int(table[15])
    for q in range(count):
        col = 2 + ROOT_VALUES * q
        if _interpolated(table, node, fu, fv, fw, col + 3) > reach:
            continue  # too far from the roller to be accepted (the gap moves by at most |dO_z|)
        y_p = _interpolated(table, node, fu, fv, fw, col + 2)
        y_p += (O[2] - table[10]) * _interpolated(table, node, fu, fv, fw, col + 4)
        piece, sg = int(table[base + col]), table[base + col + 1]
        curved, keys, ys, _, start, _ = detection.piece_at(pieces, piece)
        half = BRACKET_START
        while True:  # a bracket about y_p, widened until F changes sign
            ok_lo, f_lo = detection._f(wheel, roller, curved, keys, ys, start, y_p - half, sg, pose)
            ok_hi, f_hi = detection._f(wheel, roller, curved, keys, ys, start, y_p + half, sg, pose)
            if not (ok_lo and ok_hi and f_lo * f_hi > 0.0 and half < BRACKET_MAX_STEPS * step):
                break
            half *= BRACKET_GROWTH
        if not (ok_lo and ok_hi and f_lo * f_hi <= 0.0):
            counters[1] += 1.0
            return detection.detect_count(R, O, wheel, roller, grid, pieces, bounds, max_penetration, work)
        n_before = n_found
        n_found = detection._add(
            wheel, roller, curved, keys, ys, start, y_p - half, y_p + half, f_lo, f_hi, sg, pose,
            prune_gap, max_penetration, found, n_found,
        )  # fmt: skip
        detection._mark_piece(found, n_before, n_found, piece)
    counters[0] += 1.0
    return n_found


@njit(cache=True, error_model="numpy")
def detect_tabulated(
    R: Arr, O: Arr, wheel: Arr, roller: Arr, grid: Arr, pieces: Arr, bounds: Arr,  # noqa: E741, N803
    max_penetration: float, work: tuple, table: Arr,
) -> tuple[Arr, int]:  # fmt: skip
    """:func:`tabulated_count` and its rows: ``(rows, count)``, as
    :func:`rollerrig.rig_model.contact.kernels.detection.detect_into` returns them; when the pose
    has more contacts than the scratch keeps, the exact detection's on rows of their own (the same
    contacts)."""
    n_found = tabulated_count(R, O, wheel, roller, grid, pieces, bounds, max_penetration, work, table)
    if n_found <= detection.capacity(work[7]):
        return work[7], n_found
    return detect_into(R, O, wheel, roller, grid, pieces, bounds, max_penetration, work)


@njit(cache=True, error_model="numpy")
def axle_frame(ax: float, az: float, out: Arr) -> None:
    """The wheel frame (:func:`rollerrig.rig_model.contact.kernels.detection.wheel_frame`) of an
    axle with roller-frame components ``(ax, ., az)``, into ``out`` (3, 3)."""
    rotation = np.zeros((3, 3))
    rotation[0, 1], rotation[1, 1], rotation[2, 1] = ax, math.sqrt(1.0 - ax * ax - az * az), az
    detection.wheel_frame(rotation, out)


@njit(cache=True, error_model="numpy")
def table_roots(
    wheel: Arr, roller: Arr, grid: Arr, pieces: Arr, bounds: Arr, keep_gap: float,
    y_nodes: Arr, ax_nodes: Arr, az_nodes: Arr, heights: Arr, max_roots: int, work: tuple, out: Arr,
) -> None:  # fmt: skip
    """:func:`node_roots` of every node and height into ``out`` (heights, n_y, n_ax, n_az,
    ``1 + 5 max_roots``): the wheel frame of each axle direction ``(ax, ., az)``
    (:func:`rollerrig.rig_model.contact.kernels.detection.wheel_frame`) at the lateral offset
    ``y`` and the vertical offset of each height."""
    frame = np.empty((3, 3))
    origin = np.zeros(3)
    for j in range(ax_nodes.size):
        for k in range(az_nodes.size):
            axle_frame(ax_nodes[j], az_nodes[k], frame)
            for i in range(y_nodes.size):
                origin[1] = y_nodes[i]
                for h in range(heights.size):
                    origin[2] = heights[h]
                    node_roots(
                        frame,
                        origin,
                        wheel,
                        roller,
                        grid,
                        pieces,
                        bounds,
                        keep_gap,
                        work,
                        max_roots,
                        out[h, i, j, k],
                    )


@njit(cache=True, error_model="numpy")
def node_roots(
    R: Arr, O: Arr, wheel: Arr, roller: Arr, grid: Arr, pieces: Arr, bounds: Arr,  # noqa: E741, N803
    keep_gap: float, work: tuple, max_roots: int, out: Arr,
) -> None:  # fmt: skip
    """One node of the table from its count on into ``out`` (``1 + 5 max_roots`` values, the
    last of each root NaN: the builder's): the
    exact detection's contacts with the indentation bound ``keep_gap`` [m], sorted by piece,
    branch and ``y_w``; count -1 when there are more than ``max_roots``."""
    rows, n = detect_into(R, O, wheel, roller, grid, pieces, bounds, keep_gap, work)
    out[:] = math.nan
    if n > max_roots:
        out[0] = -1.0
        return
    order = np.argsort(
        rows[:n, COL_PIECE] * 1e6 + rows[:n, detection.COL_BRANCH] * 1e3 + rows[:n, detection.COL_Y_W]
    )
    out[0] = n
    for q in range(n):
        row = rows[order[q]]
        o = 1 + ROOT_VALUES * q
        out[o], out[o + 1] = row[COL_PIECE], row[detection.COL_BRANCH]
        out[o + 2], out[o + 3] = row[detection.COL_Y_W], row[detection.COL_PENETRATION]


# these kernels carry compiled code of the detection kernels (and the profile-kind constants)
kernel_cache.flush_stale(sys.modules[__name__], [detection.__file__, profiles.__file__])
