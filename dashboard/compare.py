"""Compare: the current run's torque-estimation error against a saved run, aligned in time.

The error is the metric's ``e_c = C_hat - C_s`` of the front wheelset [N m, full scale]
(:mod:`rollerrig.metrics`). A reference is a results folder written by ``rollerrig run``
(:func:`load_results` reads its ``timeseries.csv``) or the previous dashboard run (the last
seconds it kept, :func:`reference_from_history`). :func:`overlay` puts both on the current run's
samples of the window: the reference is interpolated linearly at the same simulated times (NaN
outside its span), then both are min/max-decimated together, and the 95 % error band
(:func:`rollerrig.metrics.error_band`) of each over the common samples says which is better,
e.g. filter off against filter on. The reference is NaN where it has no samples, so the plot's
y range is set here (:func:`symmetric_range`), not by uPlot.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import viser
import viser.uplot as uplot

from rollerrig.dashboard.history import MAX_POINTS, Channel, SignalHistory, minmax_decimate
from rollerrig.metrics import error_band
from rollerrig.results import read_csv
from rollerrig.rig_model.base.config import ConfigError

CHANNELS: tuple[Channel, ...] = (("torque_filtered_full", 0), ("torque_real_full", 0))
"""``C_hat`` and ``C_s`` of the front wheelset."""
CSV_COLUMNS = ("time [s]", "torque_filtered_full_1 [N m]", "torque_real_full_1 [N m]")
"""The ``timeseries.csv`` columns a reference needs."""
PREVIOUS_RUN = "previous dashboard run"
RESULTS_ROOT = Path("results")
"""Where ``rollerrig run`` writes by default (relative to the working directory): its folders
are offered as references."""


@dataclass(frozen=True)
class ReferenceRun:
    """Front-wheelset torque error ``error_full`` [N m] of a saved run at ``time`` [s]."""

    label: str
    time: np.ndarray
    error_full: np.ndarray


def load_results(folder: str | Path) -> ReferenceRun:
    """The reference of a ``rollerrig run`` results folder (its ``timeseries.csv``); ConfigError
    naming the folder when it, the file or a needed column is missing or the file is malformed."""
    path = Path(folder).expanduser()
    csv_path = path / "timeseries.csv"
    if not csv_path.is_file():
        raise ConfigError(f"{path}: no timeseries.csv (a results folder of `rollerrig run`)")
    try:
        header, data = read_csv(csv_path)
    except (ValueError, StopIteration) as exc:
        raise ConfigError(f"{csv_path}: not a readable timeseries.csv ({exc})") from None
    missing = [c for c in CSV_COLUMNS if c not in header]
    if missing:
        raise ConfigError(f"{csv_path}: lacks the column(s) {', '.join(missing)}")
    t, c_hat, c_s = (data[:, header.index(c)] for c in CSV_COLUMNS)
    if len(t) < 2 or np.any(np.diff(t) <= 0.0):
        raise ConfigError(f"{csv_path}: the time column must increase over at least two rows")
    return ReferenceRun(str(path), t, c_hat - c_s)


def reference_from_history(history: SignalHistory, label: str = PREVIOUS_RUN) -> ReferenceRun | None:
    """The error of the run kept in ``history`` (None if it holds fewer than two rows)."""
    time, values = history.window(math.inf, CHANNELS)
    if len(time) < 2:
        return None
    return ReferenceRun(label, time, values[:, 0] - values[:, 1])


def results_folders(root: Path) -> list[Path]:
    """Folders under ``root`` (one level, or ``root`` itself) holding a ``timeseries.csv``."""
    if not root.is_dir():
        return []
    found = [root] if (root / "timeseries.csv").is_file() else []
    return found + sorted(p for p in root.iterdir() if (p / "timeseries.csv").is_file())


@dataclass(frozen=True)
class Overlay:
    """Decimated ``time`` [s] with the current and the reference error [N m]; the 95 % bands
    over the samples both runs have (NaN when they share none)."""

    time: np.ndarray
    current: np.ndarray
    reference: np.ndarray
    band_current: float
    band_reference: float


def overlay(
    time: np.ndarray, current: np.ndarray, reference: ReferenceRun | None, max_points: int = MAX_POINTS
) -> Overlay:
    """The reference at the current samples ``time``, both decimated (module docstring)."""
    ref = np.full_like(current, np.nan)
    if reference is not None and len(time):
        inside = (time >= reference.time[0]) & (time <= reference.time[-1])
        ref[inside] = np.interp(time[inside], reference.time, reference.error_full)
    both = np.isfinite(ref) & np.isfinite(current)
    bands = (error_band(current[both]), error_band(ref[both])) if both.any() else (math.nan, math.nan)
    t, v = minmax_decimate(time, np.stack([current, ref], axis=1), max_points)
    return Overlay(t, v[:, 0], v[:, 1], *bands)


def symmetric_range(*values: np.ndarray) -> tuple[float, float]:
    """``(-b, b)`` with ``b`` the largest finite ``|value|`` rounded up to 1, 2 or 5 times a power
    of ten (100 N m when there is none): it changes only in those steps."""
    v = np.concatenate([np.ravel(x) for x in values]) if values else np.zeros(0)
    v = np.abs(v[np.isfinite(v)])
    top = float(v.max()) if len(v) else 0.0
    if not top > 0.0:
        return -100.0, 100.0
    decade = 10.0 ** math.floor(math.log10(top))
    bound = next(k * decade for k in (1.0, 2.0, 5.0, 10.0) if top <= k * decade)
    return -bound, bound


class CompareView:
    """The reference picker, the overlay plot and its line of bands (the Compare tab).

    ``previous()`` gives the history of the run before the last reset (None before the first);
    ``notify(title, body)`` tells the page that a reference did not load. :meth:`update` draws the
    last ``window`` seconds."""

    def __init__(
        self,
        gui: viser.GuiApi,
        previous: Callable[[], SignalHistory | None],
        notify: Callable[[str, str], None],
        results_root: Path = RESULTS_ROOT,
    ) -> None:
        self.reference: ReferenceRun | None = None
        self._previous, self._notify, self._root = previous, notify, results_root
        self._y_range = symmetric_range()
        self.pick = gui.add_dropdown("Reference", self._choices(), initial_value=PREVIOUS_RUN)
        self.folder = gui.add_text("or results folder", initial_value="")
        gui.add_button("Load reference").on_click(lambda _: self.load(self.folder.value or self.pick.value))
        self.text = gui.add_markdown("No reference loaded.")
        self.plot = gui.add_uplot(
            data=(np.array([0.0, 1.0]), np.full(2, np.nan), np.full(2, np.nan)),
            series=(  # the reference first: the current run is drawn on top of it
                uplot.Series(label="t [s]"),
                uplot.Series(label="reference", stroke="#ff7f0e", width=1.5, points={"show": False}),
                uplot.Series(label="current", stroke="#1f77b4", width=1.5, points={"show": False}),
            ),
            title="Torque error C_hat - C_s, front wheelset [N m, full scale]",
            scales=self._scales(self._y_range),
            legend=uplot.Legend(show=True, live=False),
            aspect=1.6,
        )

    @staticmethod
    def _scales(y_range: tuple[float, float]) -> dict[str, uplot.Scale]:
        return {"x": uplot.Scale(time=False), "y": uplot.Scale(range=y_range)}

    def _choices(self) -> tuple[str, ...]:
        return (PREVIOUS_RUN, *(str(p) for p in results_folders(self._root)))

    def load(self, choice: str) -> ReferenceRun | None:
        """Use the previous run (``PREVIOUS_RUN``) or the results folder ``choice`` as reference;
        a failure is notified and keeps the reference shown so far."""
        self.pick.options = self._choices()
        try:
            if choice == PREVIOUS_RUN:
                history = self._previous()
                ref = reference_from_history(history) if history is not None else None
                if ref is None:
                    raise ConfigError("no previous run yet: Reset keeps the run so far as the previous one")
            else:
                ref = load_results(choice)
        except ConfigError as exc:
            self._notify("Reference not loaded", str(exc))
            return None
        self.reference = ref
        return ref

    def update(self, history: SignalHistory, window: float) -> Overlay:
        time, values = history.window(window, CHANNELS)
        result = overlay(time, values[:, 0] - values[:, 1], self.reference)
        if len(result.time) >= 2:
            y_range = symmetric_range(result.current, result.reference)
            if y_range != self._y_range:
                self._y_range = y_range
                self.plot.scales = self._scales(y_range)
            self.plot.data = (result.time, result.reference, result.current)
        name = Path(self.reference.label).name if self.reference is not None else None
        if name is None:
            text = "No reference loaded: pick a results folder or the previous run."
        elif math.isnan(result.band_reference):
            text = f"Reference **{name}** has no samples in this window."
        else:
            text = (
                f"95 % error band over the common samples: current **{result.band_current:.0f} N m**,"
                f" reference ({name}) **{result.band_reference:.0f} N m**"
            )
        if text != self.text.content:
            self.text.content = text
        return result
