"""The tabulated contact geometry of one wheel-roller profile pair (issue 21, lever 3): the table of
:mod:`rollerrig.rig_model.contact.kernels.tabulated`, built once from the exact detection.

:func:`build_geometry_table` runs the exact detection (generous indentation bound
:attr:`TableRange.keep_gap`) at every node of a regular grid over the wheel's lateral offset
``O_y`` from its band, the roller-frame ``x`` (yaw) and ``z`` (roll) components of its axle
direction, with the longitudinal offset 0 and the vertical offset at which the upright wheel
touches the roller (:func:`touching_height`). A table belongs to its profiles: the rig model
builds it with its :class:`rollerrig.rig_model.contact.rig_pairs.RigContact`, so any profile
change builds a new one. Cost: about 0.3 s per profile pair for the default range; a process
keeps the tables of its last profile pairs (:data:`KEPT_TABLES`), so the models it builds again
on the same profiles (a campaign's runs, a test session) build none.
"""

from __future__ import annotations

import hashlib
import math
from dataclasses import dataclass

import numpy as np

from rollerrig.rig_model.contact.kernels import detection as detection_kernel
from rollerrig.rig_model.contact.kernels import pairs as pairs_kernel
from rollerrig.rig_model.contact.kernels import tabulated as tabulated_kernel


@dataclass(frozen=True)
class TableRange:
    """Range and resolution of a geometry table (lengths [m], axle components [-]).

    The defaults hold the scaled MDM rig's reachable range with margin: the wheel's lateral
    offset from its band within ``lateral_half_range`` (the S1002 wheel on the 1:5 band rests
    near -1.9 mm on the left, +1.9 mm on the right; flange contact comes within about 2 mm of
    that), yaw and roll of the axle within 10 and 2 mrad (the scenarios: under 2 and 0.2 mrad).

    ``longitudinal_tolerance`` and ``vertical_tolerance``: how far the wheel's origin may be
    from the table's (0, and the touching height lowered by ``vertical_offset``, about the
    static indentation) before the exact detection runs; a node whose roots differ at the ends
    of that vertical range makes its cells irregular. ``gap_margin``: what a root's gap may
    change within a cell besides the vertical offset (roots farther than that from contact are
    not refined). ``max_roots``: more roots at a node make its cells irregular; so does a root
    whose ``y_w`` moves by more than ``root_jump`` between two corners (a contact jumping)."""

    lateral_half_range: float = 8e-3
    lateral_step: float = 1e-4
    yaw_half_range: float = 0.01
    yaw_step: float = 0.0025
    roll_half_range: float = 0.002
    roll_step: float = 0.0005
    longitudinal_tolerance: float = 5e-3
    vertical_offset: float = 5e-5
    vertical_tolerance: float = 1.5e-4
    keep_gap: float = 1e-2
    gap_margin: float = 5e-4
    max_roots: int = 4
    root_jump: float = 3e-4


def _frame(ax: float, az: float) -> np.ndarray:
    """The wheel frame (:func:`rollerrig.rig_model.contact.kernels.pairs.wheel_frame`) of an axle
    with roller-frame components ``(ax, ., az)``."""
    rotation = np.zeros((3, 3))
    rotation[:, 1] = ax, math.sqrt(1.0 - ax * ax - az * az), az
    frame = np.empty((3, 3))
    pairs_kernel.wheel_frame(rotation, frame)
    return frame


def touching_height(args: tuple, lateral_half_range: float, keep_gap: float) -> float:
    """Vertical offset [m] of the wheel origin at which the upright wheel touches the roller: at
    the radii of both profiles at ``y = 0``, the lateral offset (1 mm steps within the range)
    whose nearest contact is nearest to touching, then its gap driven to zero. ``args`` are the
    detector's kernel arrays ``(wheel, roller, grid, pieces, bounds)``. Raises ValueError when
    the wheel reaches the roller nowhere."""
    wheel, roller, grid, pieces, bounds = args
    centre = int(np.argmin(np.abs(grid[0])))
    height = float(grid[1, centre] + detection_kernel.profile_eval(roller, 0.0)[0])
    frame = _frame(0.0, 0.0)
    work = detection_kernel.workspace(grid.shape[1])

    def gap_at(lateral: float, z: float) -> float:
        rows, n = detection_kernel.detect_into(frame, np.array([0.0, lateral, z]), *args, keep_gap, work)
        gaps = rows[:n, detection_kernel.COL_PENETRATION]
        return float(gaps[np.argmin(np.abs(gaps))]) if n else math.inf

    offsets = np.arange(-lateral_half_range, lateral_half_range + 1e-12, 1e-3)
    gaps = [abs(gap_at(y, height)) for y in offsets]
    if not np.isfinite(min(gaps)):
        raise ValueError("geometry table: the wheel reaches its roller at no lateral offset of the range")
    lateral = float(offsets[int(np.argmin(gaps))])
    for _ in range(8):
        gap = gap_at(lateral, height)
        if not math.isfinite(gap) or abs(gap) < 1e-10:
            break
        height -= gap
    return height


#: Tables a process keeps, by profile pair and range (the kernels only read a table).
KEPT_TABLES = 8
_kept: dict[tuple, np.ndarray] = {}


def build_geometry_table(args: tuple, span: TableRange | None = None) -> np.ndarray:
    """The table (layout: :mod:`rollerrig.rig_model.contact.kernels.tabulated`) of the pair whose
    detector kernel arrays are ``args = (wheel, roller, grid, pieces, bounds)``; the same array
    again for the same arrays and range (the last :data:`KEPT_TABLES`)."""
    span = span or TableRange()
    key = (span, *(hashlib.sha1(np.ascontiguousarray(a).tobytes()).hexdigest() for a in args))
    if key not in _kept:
        if len(_kept) >= KEPT_TABLES:
            _kept.pop(next(iter(_kept)))
        _kept[key] = _build(args, span)
    return _kept[key]


def _build(args: tuple, span: TableRange) -> np.ndarray:
    """The table of :func:`build_geometry_table`, computed."""
    wheel, roller, grid, pieces, bounds = args
    height = touching_height(args, span.lateral_half_range, span.keep_gap) - span.vertical_offset
    axes = []
    for half, step in (
        (span.lateral_half_range, span.lateral_step),
        (span.yaw_half_range, span.yaw_step),
        (span.roll_half_range, span.roll_step),
    ):
        count = 2 * math.ceil(half / step) + 1
        axes.append(np.linspace(-half, half, count))
    y_nodes, ax_nodes, az_nodes = axes
    stride = 2 + tabulated_kernel.ROOT_VALUES * span.max_roots
    head = [
        y_nodes.size, ax_nodes.size, az_nodes.size,
        y_nodes[0], y_nodes[1] - y_nodes[0], ax_nodes[0], ax_nodes[1] - ax_nodes[0],
        az_nodes[0], az_nodes[1] - az_nodes[0],
        0.0, height, span.longitudinal_tolerance, span.vertical_tolerance, span.gap_margin,
        span.max_roots, stride,
    ]  # fmt: skip
    assert len(head) == tabulated_kernel.HEAD
    table = np.empty(tabulated_kernel.HEAD + y_nodes.size * ax_nodes.size * az_nodes.size * stride)
    table[: tabulated_kernel.HEAD] = head
    work = detection_kernel.workspace(grid.shape[1])
    ends = np.empty((2, stride - 1))
    node = 0
    for y in y_nodes:
        for ax in ax_nodes:
            for az in az_nodes:
                frame = _frame(ax, az)
                base = tabulated_kernel.HEAD + node * stride
                row = table[base + 1 : base + stride]
                for out, z in ((row, height), (ends[0], height - span.vertical_tolerance),
                               (ends[1], height + span.vertical_tolerance)):  # fmt: skip
                    tabulated_kernel.node_roots(
                        frame, np.array([0.0, y, z]), wheel, roller, grid, pieces, bounds, span.keep_gap,
                        work, span.max_roots, out,
                    )  # fmt: skip
                if all(_same_roots(row, end, span.root_jump) for end in ends):
                    for q in range(int(row[0])):  # dy_w / dO_z from the range's ends
                        o = 1 + tabulated_kernel.ROOT_VALUES * q
                        row[o + 4] = (ends[1, o + 2] - ends[0, o + 2]) / (2.0 * span.vertical_tolerance)
                else:
                    row[0] = -1.0  # the roots change within the vertical tolerance: exact there
                node += 1
    _mark_regular_cells(table, (y_nodes.size, ax_nodes.size, az_nodes.size), span.root_jump)
    return table


def _same_roots(a: np.ndarray, b: np.ndarray, jump: float) -> bool:
    """Whether two nodes (from their count on) hold the same roots: count, pieces, branches, and
    each ``y_w`` within ``jump`` [m] of the other's."""
    count = int(a[0])
    if count != int(b[0]) or count < 0:
        return False
    first = [1 + tabulated_kernel.ROOT_VALUES * q for q in range(count)]
    pieces_and_branches = all(a[o : o + 2].tolist() == b[o : o + 2].tolist() for o in first)
    return pieces_and_branches and all(abs(a[o + 2] - b[o + 2]) <= jump for o in first)


def _mark_regular_cells(table: np.ndarray, shape: tuple[int, int, int], jump: float) -> None:
    """Set each node's cell flag: 1 when the cell whose lowest corner it is has the same roots at
    its eight corners (:func:`_same_roots`), else 0 (the last node of each axis has no cell)."""
    stride = int(table[15])
    nodes = table[tabulated_kernel.HEAD :].reshape(-1, stride)
    index = np.arange(nodes.shape[0]).reshape(shape)
    for iy in range(shape[0]):
        for ia in range(shape[1]):
            for iz in range(shape[2]):
                base = index[iy, ia, iz]
                ok = iy < shape[0] - 1 and ia < shape[1] - 1 and iz < shape[2] - 1
                if ok:
                    corners = index[iy : iy + 2, ia : ia + 2, iz : iz + 2].ravel()
                    ok = all(_same_roots(nodes[base, 1:], nodes[c, 1:], jump) for c in corners)
                nodes[base, 0] = 1.0 if ok else 0.0
