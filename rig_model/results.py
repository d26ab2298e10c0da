"""Results of a scenario run: metrics (paper section 4's figures of merit) and the files in DIR.

``write_results(out_dir, scenario, record, ...)`` writes:

* ``timeseries.csv``: time and every recorded signal, one column per wheelset (``_1`` .. ``_4``,
  1-2 = MDM rig front bogie), the unit in each header cell (``torque_real_full_1 [N m]``);
* ``metrics.json``: :func:`compute_metrics` plus ``status`` (``"complete"`` or the failure);
* ``config.toml`` (+ ``vehicle.toml``, ``rig.toml``): the resolved scenario, every default
  filled in, runnable again with ``rollerrig run DIR/config.toml``;
* PNG plots in the paper's form (Figs 11-17): torque real vs estimated of the front wheelset,
  speed errors front/rear, lateral displacements;
* ``timeseries.mat`` (MATLAB, ``scipy.io.savemat``) when ``output.mat`` is set.

Metrics (window ``[t0, t1]`` of the scenario, evaluated wheelset ``i`` = ``metrics.wheelset``):

* ``torque_error_band_full`` [N m]: the half-width holding 95 % of the torque-estimation
  error ``e_c = C_hat - C_s`` (paper 4: "real torque vs estimated torque", full scale), i.e.
  the 0.95 quantile of ``|e_c|`` in the window; ``torque_error_band_unfiltered_full`` the same
  for ``C~ - C_s`` (the estimate before the multi-state filter);
* ``torque_mean_full`` [N m]: mean of ``C_s`` in the window;
* ``speed_error_steady`` [rad/s]: mean ``|w_ws - w_hat|`` in the window, ``{"front", "rear"}``
  wheelsets of the MDM rig;
* ``gy_final_over_initial``: max ``|Gy|`` of the rig wheelsets over the last
  ``metrics.gy_final_span`` seconds over ``|Gy(t0)|`` (None without an initial offset or on
  2D rigs);
* ``window`` [s], ``realtime_factor`` (wall / simulated time);
* ``antiskid_activations``: entries of the evaluated wheelset's anti-skid into sliding (whole
  run); ``error_harmonic_share``: share of the window's error variance explained, segment by
  segment (0.2 s), by a sinusoid at the wheel rotation angle ``int w_hat dt``;
  ``wheel_rotation_frequency_hz``: mean ``w_hat / 2 pi`` in the window.
"""

from __future__ import annotations

import csv
import json
import math
from pathlib import Path
from typing import Any

import numpy as np

from rig_model.hil_loop import RECORD_UNITS
from rig_model.scenario import Scenario

HARMONIC_SEGMENT = 0.2  # s, segment length of the harmonic-share fit


def _window_mask(time: np.ndarray, window: tuple[float, float]) -> np.ndarray:
    return (time >= window[0] - 1e-12) & (time <= window[1] + 1e-12)


def error_band(error: np.ndarray) -> float:
    """Half-width of the band around 0 that holds 95 % of the samples: quantile 0.95 of |e|."""
    return float(np.quantile(np.abs(error), 0.95))


def harmonic_share(error: np.ndarray, angle: np.ndarray, samples_per_segment: int) -> float:
    """Share of the variance of ``error`` explained by ``a + b sin(angle) + c cos(angle)`` fitted
    per segment of ``samples_per_segment`` samples (least squares): 1 = a pure sinusoid at the
    rotation frequency, 0 = nothing at that frequency."""
    res_total = 0.0
    var_total = 0.0
    for s in range(0, len(error) - samples_per_segment + 1, samples_per_segment):
        e = error[s : s + samples_per_segment]
        th = angle[s : s + samples_per_segment]
        basis = np.column_stack([np.ones_like(th), np.sin(th), np.cos(th)])
        coef, *_ = np.linalg.lstsq(basis, e, rcond=None)
        res_total += float(np.sum((e - basis @ coef) ** 2))
        var_total += float(np.sum((e - e.mean()) ** 2))
    return 1.0 - res_total / var_total if var_total > 0.0 else 0.0


def compute_metrics(
    record: dict[str, np.ndarray], scenario: Scenario, realtime_factor: float
) -> dict[str, Any]:
    """The figures of merit of a run (module docstring); NaN-free, None where undefined."""
    cfg = scenario.config
    t0, t1 = scenario.window
    time = record["time"]
    i = cfg.metrics.wheelset
    mask = _window_mask(time, (t0, t1))
    if not np.any(mask):
        raise ValueError(
            f"metrics window [{t0}, {t1}] s holds no samples (run ended at {time[-1] if len(time) else 0} s)"
        )
    real = record["torque_real_full"][:, i]
    err = record["torque_filtered_full"][:, i] - real
    err_unf = record["torque_estimated_full"][:, i] - real
    band = error_band(err[mask])
    mean = float(np.mean(real[mask]))
    speed = np.mean(np.abs(record["speed_error"][mask][:, :2]), axis=0)
    gy0 = abs(cfg.disturbances.bogie_offset_y)
    gy = record["gy_scaled"][:, :2]
    gy_ratio = None
    if gy0 > 0.0 and np.all(np.isfinite(gy)) and len(time):
        last = time >= time[-1] - cfg.metrics.gy_final_span
        gy_ratio = float(np.max(np.abs(gy[last])) / gy0)
    sliding = record["sliding"][:, i]
    activations = int(np.sum(np.diff(sliding) > 0.5) + (sliding[0] > 0.5 if len(sliding) else 0))
    w_hat = record["omega_hat"][:, i]
    dt = scenario.config.hil.dt
    angle = np.cumsum(w_hat) * dt
    seg = max(3, round(HARMONIC_SEGMENT / dt))
    return {
        "torque_error_band_full": band,
        "torque_error_band_unfiltered_full": error_band(err_unf[mask]),
        "torque_mean_full": mean,
        "torque_error_band_relative": band / abs(mean) if mean != 0.0 else None,
        "speed_error_steady": {"front": float(speed[0]), "rear": float(speed[1])},
        "gy_final_over_initial": gy_ratio,
        "window": [float(t0), float(t1)],
        "realtime_factor": float(realtime_factor) if math.isfinite(realtime_factor) else None,
        "antiskid_activations": activations,
        "error_harmonic_share": harmonic_share(err[mask], angle[mask], seg),
        "wheel_rotation_frequency_hz": float(np.mean(w_hat[mask]) / (2.0 * math.pi)),
        "simulated_time": float(time[-1] + dt) if len(time) else 0.0,
        "backend": cfg.backend,
    }


# ---------------------------------------------------------------------------------- acceptance


def check_acceptance(metrics: dict[str, Any], acceptance: dict[str, Any]) -> list[dict[str, Any]]:
    """Rows ``{"criterion", "value", "limit", "ok"}`` for every set key of the ``[acceptance]``
    table (:class:`rig_model.scenario.AcceptanceConfig`); a metric that is missing or None fails."""
    rel = metrics.get("torque_error_band_relative")
    speed = metrics.get("speed_error_steady") or {}
    speed_max = max(speed.values()) if speed else None
    band = metrics.get("torque_error_band_full")
    band_unf = metrics.get("torque_error_band_unfiltered_full")
    reduction = band_unf / band if band and band_unf is not None else None
    rules = {
        "torque_error_band_rel_max": ("torque_error_band_full / torque_mean_full", rel, "<="),
        "torque_error_band_rel_min": ("torque_error_band_full / torque_mean_full", rel, ">="),
        "speed_error_steady_max": ("speed_error_steady (max of front, rear) [rad/s]", speed_max, "<="),
        "gy_final_over_initial_max": ("gy_final_over_initial", metrics.get("gy_final_over_initial"), "<="),
        "band_reduction_min": ("unfiltered / filtered torque error band", reduction, ">="),
        "antiskid_activations_min": ("antiskid_activations", metrics.get("antiskid_activations"), ">="),
        "error_harmonic_share_min": ("error_harmonic_share", metrics.get("error_harmonic_share"), ">="),
    }
    rows = []
    for key, limit in acceptance.items():
        if limit is None:
            continue
        label, value, op = rules[key]
        ok = value is not None and (value <= limit if op == "<=" else value >= limit)
        rows.append(
            {"criterion": label, "key": key, "value": value, "op": op, "limit": limit, "ok": bool(ok)}
        )
    return rows


def format_acceptance(rows: list[dict[str, Any]]) -> str:
    """A plain-text table of :func:`check_acceptance` rows."""
    head = ("criterion", "value", "limit", "result")
    body = [
        (
            r["criterion"],
            "n/a" if r["value"] is None else f"{r['value']:.4g}",
            f"{r['op']} {r['limit']:g}",
            "ok" if r["ok"] else "FAIL",
        )
        for r in rows
    ]
    widths = [max(len(x[c]) for x in [head, *body]) for c in range(4)]
    lines = ["  ".join(x.ljust(w) for x, w in zip(row, widths, strict=True)) for row in [head, *body]]
    lines.insert(1, "  ".join("-" * w for w in widths))
    return "\n".join(lines)


# ---------------------------------------------------------------------------------- files


def _columns(record: dict[str, np.ndarray]) -> tuple[list[str], np.ndarray]:
    names, cols = [], []
    for name, arr in record.items():
        unit = RECORD_UNITS.get(name, "-")
        if arr.ndim == 1:
            names.append(f"{name} [{unit}]")
            cols.append(arr[:, None])
        else:
            names.extend(f"{name}_{k + 1} [{unit}]" for k in range(arr.shape[1]))
            cols.append(arr)
    return names, np.hstack(cols) if cols else np.empty((0, 0))


def write_csv(path: Path, record: dict[str, np.ndarray], every: int = 1) -> None:
    """timeseries.csv: header ``name[_wheelset] [unit]``, one row per (every-th) tick."""
    names, data = _columns(record)
    with path.open("w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(names)
        for row in data[::every]:
            w.writerow([f"{v:.9g}" for v in row])


def read_csv(path: Path) -> tuple[list[str], np.ndarray]:
    """Header and data of a timeseries.csv."""
    with path.open() as fh:
        header = next(csv.reader(fh))
    data = np.loadtxt(path, delimiter=",", skiprows=1, ndmin=2)
    return header, data


def _toml_value(v: Any) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int | float):
        if isinstance(v, float) and not math.isfinite(v):
            return "inf" if v > 0 else ("-inf" if v < 0 else "nan")
        return repr(v)
    if isinstance(v, str):
        return json.dumps(v)  # a JSON string is a valid TOML basic string
    if isinstance(v, list | tuple):
        return "[" + ", ".join(_toml_value(x) for x in v) + "]"
    raise TypeError(f"cannot write {type(v).__name__} as TOML")


def to_toml(data: dict[str, Any], prefix: str = "") -> str:
    """TOML text of nested dicts/lists of plain values (None entries are omitted: they are the
    defaults); lists of dicts become arrays of tables."""
    scalars, tables, arrays = [], [], []
    for k, v in data.items():
        if v is None:
            continue
        if isinstance(v, dict):
            tables.append((k, v))
        elif isinstance(v, list | tuple) and v and all(isinstance(x, dict) for x in v):
            arrays.append((k, v))
        else:
            scalars.append(f"{k} = {_toml_value(v)}")
    out = "\n".join(scalars) + ("\n" if scalars else "")
    for k, v in tables:
        name = f"{prefix}{k}"
        out += f"\n[{name}]\n" + to_toml(v, name + ".")
    for k, items in arrays:
        name = f"{prefix}{k}"
        for item in items:
            out += f"\n[[{name}]]\n" + to_toml(item, name + ".")
    return out


def write_config(out_dir: Path, scenario: Scenario) -> None:
    """config.toml (the scenario as run, all defaults) with vehicle.toml and rig.toml beside it."""
    cfg = scenario.config.model_dump(mode="json")
    cfg["vehicle"] = "vehicle.toml"
    cfg["rig"] = "rig.toml"
    header = f"# resolved from {scenario.source}\n"
    (out_dir / "config.toml").write_text(header + to_toml(cfg))
    (out_dir / "vehicle.toml").write_text(to_toml(scenario.vehicle.model_dump(mode="json")))
    (out_dir / "rig.toml").write_text(to_toml(scenario.rig.model_dump(mode="json")))


def write_mat(path: Path, record: dict[str, np.ndarray], metrics: dict[str, Any]) -> None:
    """MATLAB file: one variable per signal (MATLAB-safe names), units in ``units``."""
    from scipy.io import savemat

    data: dict[str, Any] = {name: arr for name, arr in record.items()}
    data["units"] = {name: RECORD_UNITS.get(name, "-") for name in record}
    data["metrics"] = {k: (np.nan if v is None else v) for k, v in metrics.items() if not isinstance(v, str)}
    savemat(path, data, do_compression=True, long_field_names=True)


def write_results(
    out_dir: str | Path,
    scenario: Scenario,
    record: dict[str, np.ndarray],
    realtime_factor: float,
    failure: str | None = None,
) -> dict[str, Any]:
    """Write every output of a run into ``out_dir`` (created); returns the metrics written.

    Metrics whose window the (failed) run did not reach are written as None with the reason."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    write_config(out, scenario)
    write_csv(out / "timeseries.csv", record, scenario.config.output.csv_every)
    try:
        metrics = compute_metrics(record, scenario, realtime_factor)
        note = None
    except ValueError as exc:
        metrics = dict.fromkeys(
            ["torque_error_band_full", "torque_mean_full", "speed_error_steady", "gy_final_over_initial"]
        )
        rtf = realtime_factor if math.isfinite(realtime_factor) else None
        metrics.update(window=list(scenario.window), realtime_factor=rtf)
        note = str(exc)
    metrics["status"] = "complete" if failure is None else f"failed: {failure}"
    if note:
        metrics["note"] = note
    (out / "metrics.json").write_text(json.dumps(metrics, indent=2) + "\n")
    if scenario.config.output.mat:
        write_mat(out / "timeseries.mat", record, metrics)
    if scenario.config.output.plots and len(record["time"]) > 1:
        plot_run(out, scenario, record)
    return metrics


# ---------------------------------------------------------------------------------- plots


def plot_run(out_dir: Path, scenario: Scenario, record: dict[str, np.ndarray]) -> list[Path]:
    """PNG plots in the form of the paper's Figs 11-17 (matplotlib Agg); returns the paths.

    ``torque.png``: real torque ``C_s`` and estimated ``C_hat`` of the evaluated wheelset (full
    scale); with the filter on, side by side without (``C~``) and with it (``C_hat``).
    ``speed_error.png``: ``e_w`` of the MDM rig's front and rear wheelsets. ``lateral_displacement.png``:
    ``Gy`` of both rig wheelsets (scaled), when the rig has lateral motion (3D backend)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    cfg = scenario.config
    t = record["time"]
    i = cfg.metrics.wheelset
    t0, t1 = scenario.window
    filtered = cfg.hil.filter.enabled
    panels = [
        ("torque_estimated_full", "without filter: $\\tilde C$"),
        ("torque_filtered_full", "with filter: $\\hat C$"),
    ]
    if not filtered:
        panels = [("torque_filtered_full", "estimated $\\hat C$")]
    fig, axes = plt.subplots(1, len(panels), figsize=(6.5 * len(panels), 4.2), sharey=True, squeeze=False)
    for ax, (key, label) in zip(axes[0], panels, strict=True):
        ax.plot(t, record[key][:, i], lw=0.6, color="tab:orange", label=label)
        ax.plot(t, record["torque_real_full"][:, i], lw=1.2, color="tab:blue", label="real $C_s$")
        ax.axvspan(t0, t1, color="0.9", zorder=0, label="metrics window")
        ax.set_xlabel("time [s]")
        ax.set_title(f"wheelset {i + 1}, full scale")
        ax.grid(alpha=0.3)
        ax.legend(loc="lower right", fontsize=8)
    axes[0][0].set_ylabel("torque [N m]")
    fig.suptitle(f"{cfg.name}: real vs estimated torque (paper Figs 11, 14, 16)")
    paths = [_save(fig, out_dir / "torque.png")]
    paths.append(
        _rig_wheelset_plot(
            out_dir / "speed_error.png",
            t,
            record["speed_error"][:, :2],
            ("front", "rear"),
            0.7,
            "speed error $e_\\omega$ [rad/s]",
            f"{cfg.name}: MDM rig speed error (paper Figs 12, 15, 17)",
        )
    )
    gy = record["gy_scaled"][:, :2]
    if np.all(np.isfinite(gy)):
        paths.append(
            _rig_wheelset_plot(
                out_dir / "lateral_displacement.png",
                t,
                1e3 * gy,
                ("front (anterior)", "rear (posterior)"),
                0.8,
                "lateral displacement $G_y$ [mm], scaled",
                f"{cfg.name}: wheelset lateral displacements (paper Fig. 13)",
            )
        )
    return paths


def _rig_wheelset_plot(
    path: Path,
    t: np.ndarray,
    values: np.ndarray,
    names: tuple[str, str],
    linewidth: float,
    ylabel: str,
    title: str,
) -> Path:
    """One signal of the MDM rig's two wheelsets (``values`` (n, 2)) against time, saved to ``path``."""
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(6.5, 4.2))
    for k, name in enumerate(names):
        ax.plot(t, values[:, k], lw=linewidth, label=f"{name} wheelset")
    ax.set_xlabel("time [s]")
    ax.set_ylabel(ylabel)
    ax.set_title(title, fontsize=9)
    ax.grid(alpha=0.3)
    ax.legend()
    return _save(fig, path)


def _save(fig, path: Path) -> Path:
    """Lay out, write at 120 dpi and close ``fig``; returns ``path``."""
    import matplotlib.pyplot as plt

    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return path
