"""The tabulated contact geometry of one wheel-roller profile pair (issue 21, lever 3): the table of
:mod:`rollerrig.rig_model.contact.kernels.tabulated`, built once from the exact detection.

:func:`build_geometry_table` runs the exact detection (generous indentation bound
:attr:`TableRange.keep_gap`) at every node of a regular grid over the wheel's lateral offset
``O_y`` from its band, the roller-frame ``x`` (yaw) and ``z`` (roll) components of its axle
direction, with the longitudinal offset 0 and the vertical offset at which the upright wheel
touches the roller (:func:`touching_height`). A table belongs to its profiles: the rig model
builds it with its :class:`rollerrig.rig_model.contact.rig_pairs.RigContact`, so any profile
change builds a new one. Cost: about 0.44 s per profile pair for the default range; a process
keeps the tables of its last profile pairs (:data:`KEPT_TABLES`), so the models it builds again
on the same profiles (a campaign's runs, a test session) build none.
"""

from __future__ import annotations

import hashlib
import math
from dataclasses import dataclass

import numpy as np

from rollerrig.rig_model.contact.kernels import detection as detection_kernel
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
    keep_gap: float = 2e-3
    gap_margin: float = 5e-4
    max_roots: int = 4
    root_jump: float = 3e-4


def _frame(ax: float, az: float) -> np.ndarray:
    """The wheel frame of an axle with roller-frame components ``(ax, ., az)``
    (:func:`rollerrig.rig_model.contact.kernels.tabulated.axle_frame`), a new array."""
    frame = np.empty((3, 3))
    tabulated_kernel.axle_frame(ax, az, frame)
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
    shape = (y_nodes.size, ax_nodes.size, az_nodes.size)
    heights = (height, height - span.vertical_tolerance, height + span.vertical_tolerance)
    roots = np.empty((3, *shape, stride - 1))  # per height: each node's count and roots
    tabulated_kernel.table_roots(
        wheel, roller, grid, pieces, bounds, span.keep_gap, y_nodes, ax_nodes, az_nodes, np.array(heights),
        span.max_roots, work, roots,
    )  # fmt: skip
    centre, low, high = roots
    # dy_w / dO_z from the vertical range's ends; the roots must not change within it
    y_w = 3 + tabulated_kernel.ROOT_VALUES * np.arange(span.max_roots)
    centre[..., y_w + 2] = (high[..., y_w] - low[..., y_w]) / (2.0 * span.vertical_tolerance)
    centre[..., 0] = np.where(
        _same_roots(centre, low, span.root_jump) & _same_roots(centre, high, span.root_jump),
        centre[..., 0],
        -1.0,
    )
    regular = np.ones(tuple(n - 1 for n in shape), dtype=bool)  # a cell per lowest corner
    for di, dj, dk in np.ndindex(2, 2, 2):
        corner = centre[di : shape[0] - 1 + di, dj : shape[1] - 1 + dj, dk : shape[2] - 1 + dk]
        regular &= _same_roots(centre[:-1, :-1, :-1], corner, span.root_jump)
    nodes = table[tabulated_kernel.HEAD :].reshape(*shape, stride)
    nodes[..., 0] = 0.0
    nodes[:-1, :-1, :-1, 0] = regular
    nodes[..., 1:] = centre
    return table


def _same_roots(a: np.ndarray, b: np.ndarray, jump: float) -> np.ndarray:
    """Whether the nodes of ``a`` and ``b`` (arrays of node rows from the count on, the same
    shape) hold the same roots: a count >= 0 in both and equal, the same pieces and branches, each
    ``y_w`` within ``jump`` [m] of the other's (unused root slots are NaN in both)."""
    values = tabulated_kernel.ROOT_VALUES
    first = 1 + values * np.arange((a.shape[-1] - 1) // values)

    def same(cols: np.ndarray, within: float) -> np.ndarray:
        x, y = a[..., cols], b[..., cols]
        return np.all((np.abs(x - y) <= within) | (np.isnan(x) & np.isnan(y)), axis=-1)

    counts = (a[..., 0] == b[..., 0]) & (a[..., 0] >= 0.0)
    return counts & same(np.concatenate([first, first + 1]), 0.0) & same(first + 2, jump)
