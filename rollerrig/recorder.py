"""The one recorder of a HIL run: one row of signals per tick, kept in flat blocks of rows.

A row is the diagram's tick row (:data:`rollerrig.hil_blocks.diagram.PER_WHEELSET`, ...) followed by the
rig's ground truth (:data:`TRUTH`); :meth:`Recorder.arrays` turns the rows into named numpy
arrays, ``(n,)`` for scalars and ``(n, 4)`` for per-wheelset signals (:data:`RECORD_UNITS`).

Rows are numbered from 0 (tick ``k`` is row ``k``). By default every row is kept (headless runs).
``Recorder(max_rows=N)`` keeps only the last ``N`` rows or a little more (whole blocks of
:data:`BLOCK_ROWS` are dropped: fewer than ``N + 2 BLOCK_ROWS`` rows are kept), so a long live
session stays bounded in memory; rows before
:attr:`Recorder.first_row` are gone. :meth:`Recorder.rows_since` copies only the rows from a
given index on (a live view polls it after every chunk instead of copying the whole record).
"""

from __future__ import annotations

from collections import deque

import numpy as np

from rollerrig.hil_blocks.diagram import PER_WHEELSET, ROW_LENGTH, SIGNAL_UNITS, TRAIN
from rollerrig.rig_model.base.vehicle import N_WHEELSETS

#: Ground truth recorded per wheelset after the diagram's row (not measurable on the real rig):
#: lateral displacement (NaN on 2D rigs), true wheel speed and the 2D stand-in imbalance as a
#: full-scale torque (NaN on the Exudyn rig, where it is not separable); then the devices
#: (``docs/devices.md``, the rig's ``device_truth``): the roller torque and the bogie motor torque
#: the drives deliver over the coming tick (their commands are ``roller_torque_scaled`` and
#: ``torque_real_full``; equal to them with ideal devices), the true roller speed and the measured
#: one the blocks get (encoder, latency and noise).
TRUTH: tuple[str, ...] = (
    "gy_scaled",
    "wheel_speed_rig",
    "imbalance_torque_full",
    "roller_torque_delivered_scaled",
    "motor_torque_delivered_full",
    "roller_speed_rig",
    "roller_speed_measured",
)
RECORD_UNITS: dict[str, str] = {
    **SIGNAL_UNITS,
    "gy_scaled": "m",
    "wheel_speed_rig": "rad/s",
    "imbalance_torque_full": "N m",
    "roller_torque_delivered_scaled": "N m",
    "motor_torque_delivered_full": "N m",
    "roller_speed_rig": "rad/s",
    "roller_speed_measured": "rad/s",
}
ROW_WIDTH = ROW_LENGTH + len(TRUTH) * N_WHEELSETS
"""Values per recorded row."""

#: The scale of every recorded signal: ``"full"`` (the full-scale vehicle of the HIL blocks and
#: the virtual train), ``"rig"`` (the 1:5 MDM rig, SI), ``"both"`` (the same at both scales:
#: time, angular speeds and angles, Iwnicki's ``phi_t = 1``) or ``"-"`` (dimensionless, flags).
#: The names say it too (``_full``, ``_scaled``/``_rig``); this is the one table of all of them,
#: written beside every timeseries.csv as channels.csv (:func:`rollerrig.results.write_results`).
RECORD_SCALES: dict[str, str] = {
    "time": "both",
    "torque_demand_full": "full",
    "torque_real_full": "full",
    "torque_estimated_full": "full",
    "torque_filtered_full": "full",
    "disturbance_filtered_full": "full",
    "disturbance_amplitude_full": "full",
    "disturbance_phase": "both",
    "omega_ws": "both",
    "omega_hat": "both",
    "speed_error": "both",
    "sliding": "-",
    "band": "-",
    "axle_load_full": "full",
    "roller_torque_scaled": "rig",
    "tangential_force_sim_full": "full",
    "tangential_force_est_full": "full",
    "relative_sliding": "-",
    "mu_available": "-",
    "brake_pressure": "full",
    "brake_torque_full": "full",
    "wsp_state": "-",
    "wsp_reference_speed": "full",
    "train_velocity": "full",
    "train_acceleration": "full",
    "train_position": "full",
    "external_force_full": "full",
    "mass_centre_acceleration": "full",
    "brake_demand": "full",
    "gy_scaled": "rig",
    "wheel_speed_rig": "both",
    "imbalance_torque_full": "full",
    "roller_torque_delivered_scaled": "rig",
    "motor_torque_delivered_full": "full",
    "roller_speed_rig": "both",
    "roller_speed_measured": "both",
}
BLOCK_ROWS = 4096
"""Rows per storage block (4096 rows = 4.1 s at the 1 ms HIL sample time)."""


def _columns() -> dict[str, int | list[int]]:
    """Column (scalar signals) or columns (per wheelset) of every signal in a row."""
    n_ws = len(PER_WHEELSET)
    cols: dict[str, int | list[int]] = {"time": 0, "torque_demand_full": 1}
    for j, name in enumerate(PER_WHEELSET):
        cols[name] = [2 + j + n_ws * i for i in range(N_WHEELSETS)]
    for j, name in enumerate(TRAIN):
        cols[name] = 2 + n_ws * N_WHEELSETS + j
    for j, name in enumerate(TRUTH):
        cols[name] = [ROW_LENGTH + N_WHEELSETS * j + i for i in range(N_WHEELSETS)]
    return cols


COLUMNS = _columns()


def _named(data: np.ndarray) -> dict[str, np.ndarray]:
    """Named column copies of ``data`` (rows x :data:`ROW_WIDTH`)."""
    return {name: data[:, col].copy() for name, col in COLUMNS.items()}


class Recorder:
    """Rows of :data:`RECORD_UNITS` signals, one per HIL tick (see the module docstring).

    ``max_rows``: None keeps every row; a number keeps at least the last ``max_rows`` rows and
    fewer than ``max_rows + 2 BLOCK_ROWS``.
    """

    def __init__(self, max_rows: int | None = None) -> None:
        if max_rows is not None and max_rows < 1:
            raise ValueError(f"Recorder: max_rows must be >= 1 or None, got {max_rows!r}")
        self.max_rows = max_rows
        # blocks of BLOCK_ROWS rows allocated whole (a row is one copy into the last block, no
        # growing buffer to reallocate), the last one filled up to _fill rows
        self._blocks: deque[np.ndarray] = deque([np.empty((BLOCK_ROWS, ROW_WIDTH))])
        self._fill = 0  # rows in the last block
        self._first = 0  # absolute index of the first kept row
        self._count = 0  # rows appended so far

    def __len__(self) -> int:
        """Rows appended so far (kept or not): the index of the next row."""
        return self._count

    @property
    def first_row(self) -> int:
        """Index of the oldest row still kept (0 unless ``max_rows`` dropped older ones)."""
        return self._first

    def append(self, row: list[float]) -> None:
        """One tick: the diagram's row followed by the truth (:data:`TRUTH`, four values each)."""
        if len(row) != ROW_WIDTH:
            raise ValueError(f"Recorder.append: a row has {ROW_WIDTH} values, got {len(row)}")
        if self._fill == BLOCK_ROWS:
            self._blocks.append(np.empty((BLOCK_ROWS, ROW_WIDTH)))
            self._fill = 0
            if self.max_rows is not None:
                while (len(self._blocks) - 2) * BLOCK_ROWS >= self.max_rows:
                    self._blocks.popleft()
                    self._first += BLOCK_ROWS
        self._blocks[-1][self._fill] = row
        self._fill += 1
        self._count += 1

    def _data(self, start: int) -> np.ndarray:
        """Kept rows from absolute index ``start`` (>= :attr:`first_row`) on, one array."""
        skip_blocks, skip_rows = divmod(start - self._first, BLOCK_ROWS)
        parts = list(self._blocks)
        parts[-1] = parts[-1][: self._fill]
        parts = parts[skip_blocks:]
        if not parts:
            return np.empty((0, ROW_WIDTH))
        parts[0] = parts[0][skip_rows:]
        return parts[0] if len(parts) == 1 else np.concatenate(parts)

    def arrays(self) -> dict[str, np.ndarray]:
        """Every kept signal (copies): ``(n,)`` or ``(n, 4)`` arrays."""
        return _named(self._data(self._first))

    def rows_since(self, start: int) -> tuple[int, dict[str, np.ndarray]]:
        """``(first, signals)``: copies of the rows from index ``max(start, first_row)`` to the
        last, ``first`` being the index of the first row returned (``len(self)`` when none)."""
        first = min(max(start, self._first), self._count)
        return first, _named(self._data(first))

    def last(self) -> dict[str, float | list[float]]:
        """The last tick's value of every signal (floats, or lists of 4); {} before the first."""
        if self._count == 0:
            return {}
        row = self._blocks[-1][self._fill - 1].tolist()
        return {
            name: ([row[c] for c in col] if isinstance(col, list) else row[col])
            for name, col in COLUMNS.items()
        }
