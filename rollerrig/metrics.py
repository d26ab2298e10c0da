"""The figures of merit of a HIL run (paper section 4) and the scenario's acceptance relations.

Metrics (window ``[t0, t1]`` of the scenario, evaluated wheelset ``i`` = ``metrics.wheelset``):

* ``torque_error_band_full`` [N m]: the half-width holding 95 % of the torque-estimation
  error ``e_c = C_hat - C_s`` (paper 4: "real torque vs estimated torque", full scale), i.e.
  the 0.95 quantile of ``|e_c|`` in the window; ``torque_error_band_unfiltered_full`` the same
  for ``C~ - C_s`` (the estimate before the disturbance filter);
* ``torque_error_band_aligned_full`` [N m]: the same band for ``C_hat(t_k) - C_s(t_{k-1})``.
  The estimate at tick ``k`` is computed from sensors that reflect the torque applied from
  tick ``k-1`` on (the actuator holds ``C_s(t_{k-1})`` until the tick), so the paper's metric
  carries a one-tick bookkeeping error ``C_s(t_{k-1}) - C_s(t_k)`` wherever ``C_s`` moves fast
  (the anti-skid's drops); the aligned band is the estimation error proper;
* ``torque_mean_full`` [N m]: mean of ``C_s`` in the window;
* ``speed_error_steady`` [rad/s]: mean ``|w_ws - w_hat|`` in the window, ``{"front", "rear"}``
  wheelsets of the MDM rig;
* ``gy_final_over_initial``: max ``|Gy|`` of the rig wheelsets over the last
  ``metrics.gy_final_span`` seconds over ``|Gy(t0)|`` (None without an initial offset or on
  2D rigs);
* ``window`` [s], ``realtime_factor`` (wall / simulated time);
* ``antiskid_activations``: entries of the evaluated wheelset's anti-skid into sliding from
  the start of the torque demand (``hil.torque_demand.delay``) on: the start-up before it is
  not counted (sliding with nothing demanded is no traction event: a released ``Gy(t0)``
  offset makes the torque estimate swing by kN m in the first 0.2 s of Scenario 1 on the 3D
  rig, and the anti-skid answers the swing); ``error_harmonic_share``: share of the window's
  error variance explained, segment by segment (0.2 s), by a sinusoid at the wheel rotation
  angle ``int w_hat dt``;
  ``wheel_rotation_frequency_hz``: mean ``w_hat / 2 pi`` in the window; ``train_speed_kmh``:
  mean speed of the virtual train ``x'`` in the window [km/h] (the speed an engineer reads).

* ``braking`` (runs with ``[hil.brake] enabled``): the stopping metrics of
  :mod:`rollerrig.braking_metrics`.

Their units, in one place: :data:`METRIC_UNITS` (the report, the campaign plots).
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from rollerrig.braking_metrics import braking_metrics
from rollerrig.hil_blocks.torque_demand import TorqueRampConfig
from rollerrig.scenario import Scenario, ScenarioConfig, has_rig_imbalance

#: The figures of merit every metrics.json holds and ``rollerrig run`` prints (paper section 4).
SUMMARY_KEYS = (
    "torque_error_band_full",
    "torque_error_band_aligned_full",
    "torque_mean_full",
    "speed_error_steady",
    "gy_final_over_initial",
    "window",
    "realtime_factor",
)

HARMONIC_SEGMENT = 0.2  # s, segment length of the harmonic-share fit
KMH_PER_MS = 3.6

#: Units of the metrics of metrics.json, by flattened key ("-": dimensionless).
METRIC_UNITS = {
    "torque_error_band_full": "N m",
    "torque_error_band_unfiltered_full": "N m",
    "torque_error_band_aligned_full": "N m",
    "torque_mean_full": "N m",
    "torque_error_band_relative": "-",
    "speed_error_steady.front": "rad/s",
    "speed_error_steady.rear": "rad/s",
    "gy_final_over_initial": "-",
    "window": "s",
    "realtime_factor": "wall s / simulated s",
    "antiskid_activations": "-",
    "error_harmonic_share": "-",
    "wheel_rotation_frequency_hz": "Hz",
    "train_speed_kmh": "km/h",
    "simulated_time": "s",
}


def demand_start(config: ScenarioConfig) -> float:
    """When the torque demand starts [s]: the ramp's ``delay``; 0 for a demand from an FMU (its
    start is the FMU's own, unknown here)."""
    demand = config.hil.torque_demand
    return demand.delay if isinstance(demand, TorqueRampConfig) else 0.0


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
    err_aligned = record["torque_filtered_full"][1:, i] - real[:-1]  # C_hat(t_k) - C_s(t_{k-1})
    aligned = err_aligned[mask[1:]]
    mean = float(np.mean(real[mask]))
    speed = np.mean(np.abs(record["speed_error"][mask][:, :2]), axis=0)
    gy0 = abs(cfg.disturbances.bogie_offset_y)
    gy = record["gy_scaled"][:, :2]
    gy_ratio = None
    if gy0 > 0.0 and np.all(np.isfinite(gy)) and len(time):
        last = time >= time[-1] - cfg.metrics.gy_final_span
        gy_ratio = float(np.max(np.abs(gy[last])) / gy0)
    # rows where sliding starts (sliding at the first tick is an entry too), from the demand's start
    entries = np.flatnonzero(np.diff(record["sliding"][:, i], prepend=0.0) > 0.5)
    activations = int(np.sum(time[entries] >= demand_start(cfg) - 1e-12))
    w_hat = record["omega_hat"][:, i]
    dt = scenario.config.hil.dt
    angle = np.cumsum(w_hat) * dt
    seg = max(3, round(HARMONIC_SEGMENT / dt))
    metrics = {
        "torque_error_band_full": band,
        "torque_error_band_unfiltered_full": error_band(err_unf[mask]),
        "torque_error_band_aligned_full": error_band(aligned) if len(aligned) else None,
        "torque_mean_full": mean,
        "torque_error_band_relative": band / abs(mean) if mean != 0.0 else None,
        "speed_error_steady": {"front": float(speed[0]), "rear": float(speed[1])},
        "gy_final_over_initial": gy_ratio,
        "window": [float(t0), float(t1)],
        "realtime_factor": float(realtime_factor) if math.isfinite(realtime_factor) else None,
        "antiskid_activations": activations,
        "error_harmonic_share": harmonic_share(err[mask], angle[mask], seg),
        "wheel_rotation_frequency_hz": float(np.mean(w_hat[mask]) / (2.0 * math.pi)),
        "train_speed_kmh": float(np.mean(record["train_velocity"][mask]) * KMH_PER_MS),
        "simulated_time": float(time[-1] + dt) if len(time) else 0.0,
        "backend": cfg.backend,
    }
    if cfg.hil.brake.enabled:
        metrics["braking"] = braking_metrics(record, scenario)
    return metrics


#: Criteria a backend cannot compute (their metric is None by construction there): no lateral
#: motion on the 2D virtual rigs, so no ``Gy`` ratio.
NOT_ON_BACKEND = {"2d": ("gy_final_over_initial_max",), "3d": ()}
#: The real-time criterion of a paced run whose table sets none: at most 1 % of the ticks late.
#: A HIL run that misses its deadlines is not a real-time result, whatever its torques.
PACED_OVERRUN_SHARE_MAX = 0.01


#: Criteria about the filtered estimate: a table written for a run with the filter on says
#: nothing about the same run with it off (a campaign's no-filter runs over a filter scenario).
FILTERED_ESTIMATE = (
    "torque_error_band_rel_max",
    "torque_error_band_rel_min",
    "band_reduction_min",
    "error_harmonic_share_min",
)


def run_criteria(
    acceptance: dict[str, Any],
    metrics: dict[str, Any],
    config: ScenarioConfig | None = None,
    written_for: ScenarioConfig | None = None,
) -> tuple[dict[str, Any], list[str]]:
    """The acceptance table a run is checked against, and notes saying what was changed:

    * criteria its backend cannot compute (:data:`NOT_ON_BACKEND`, ``metrics["backend"]``) are
      left out;
    * with the run's ``config``: ``band_reduction_min`` (the filter's gain) is left out of a run
      whose disturbance filter is off (the gain is 1 by construction) or that has no rig
      imbalance (nothing for the filter to remove); with ``written_for``, the scenario the table
      was written for (a campaign's base), the criteria of :data:`FILTERED_ESTIMATE` are left out
      of a run whose filter is off when the table's scenario had it on;
    * a run paced in real time (``"pacing"`` in its metrics) is held to
      ``pacing_overrun_share_max`` (:data:`PACED_OVERRUN_SHARE_MAX` if its table sets none); an
      unpaced run is not (it has no deadlines).

    The one rule of ``rollerrig check``, the HTML report and the campaign table."""
    table = dict(acceptance)
    notes = []

    def leave_out(key: str, why: str) -> None:
        if table.get(key) is not None:
            table[key] = None
            notes.append(f"{key} left out: {why}")

    if config is not None:
        if not config.hil.filter.enabled:
            leave_out("band_reduction_min", "the run's disturbance filter is off")
            if written_for is not None and written_for.hil.filter.enabled:
                for key in FILTERED_ESTIMATE:
                    leave_out(key, "the table is of the filtered estimate, the run's filter is off")
        if not has_rig_imbalance(config.disturbances):
            leave_out("band_reduction_min", "the run has no imbalance for the filter to remove")
    backend = metrics.get("backend")
    for key in NOT_ON_BACKEND.get(backend, ()):
        if table.get(key) is not None:
            table[key] = None
            notes.append(f"{key} left out: the {backend} backend does not compute it")
    if "pacing" in metrics:
        if table.get("pacing_overrun_share_max") is None:
            table["pacing_overrun_share_max"] = PACED_OVERRUN_SHARE_MAX
            notes.append(f"paced run: pacing_overrun_share_max = {PACED_OVERRUN_SHARE_MAX:g} added")
    elif table.get("pacing_overrun_share_max") is not None:
        table["pacing_overrun_share_max"] = None
        notes.append("pacing_overrun_share_max left out: the run was not paced in real time")
    return table, notes


def check_acceptance(metrics: dict[str, Any], acceptance: dict[str, Any]) -> list[dict[str, Any]]:
    """Rows ``{"criterion", "value", "limit", "ok"}`` for every set key of the ``[acceptance]``
    table (:class:`rollerrig.scenario.AcceptanceConfig`); a metric that is missing or None fails."""
    rel = metrics.get("torque_error_band_relative")
    speed = metrics.get("speed_error_steady") or {}
    speed_max = max(speed.values()) if speed else None
    band = metrics.get("torque_error_band_full")
    band_unf = metrics.get("torque_error_band_unfiltered_full")
    reduction = band_unf / band if band and band_unf is not None else None
    braking = metrics.get("braking") or {}
    stopping, ideal = braking.get("stopping_distance"), braking.get("stopping_distance_ideal")
    rules = {
        "torque_error_band_rel_max": ("torque_error_band_full / torque_mean_full", rel, "<="),
        "torque_error_band_rel_min": ("torque_error_band_full / torque_mean_full", rel, ">="),
        "speed_error_steady_max": ("speed_error_steady (max of front, rear) [rad/s]", speed_max, "<="),
        "gy_final_over_initial_max": ("gy_final_over_initial", metrics.get("gy_final_over_initial"), "<="),
        "band_reduction_min": ("unfiltered / filtered torque error band", reduction, ">="),
        "antiskid_activations_min": ("antiskid_activations", metrics.get("antiskid_activations"), ">="),
        "error_harmonic_share_min": ("error_harmonic_share", metrics.get("error_harmonic_share"), ">="),
        "pacing_overrun_share_max": (
            "pacing.overrun_share (ticks late)",
            (metrics.get("pacing") or {}).get("overrun_share"),
            "<=",
        ),
        "wheel_lock_time_max": ("braking.wheel_lock_time [s]", braking.get("wheel_lock_time"), "<="),
        "distance_extension_max": ("braking.distance_extension", braking.get("distance_extension"), "<="),
        "stopping_over_ideal_min": (
            "braking.stopping_distance / stopping_distance_ideal",
            stopping / ideal if stopping is not None and ideal else None,
            ">=",
        ),
        "deceleration_bound_ratio_max": (
            "braking.deceleration_bound_ratio",
            braking.get("deceleration_bound_ratio"),
            "<=",
        ),
        "adhesion_recovery_min": ("braking.adhesion_recovery", braking.get("adhesion_recovery"), ">="),
        "wsp_activations_min": ("braking.wsp_activations", braking.get("wsp_activations"), ">="),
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


def acceptance_verdict(
    metrics: dict[str, Any], config: ScenarioConfig, written_for: ScenarioConfig | None = None
) -> tuple[str | None, list[str]]:
    """``("pass" | "fail" | None, failing keys)`` of a run against its own table as it fits the
    run (:func:`run_criteria`); None when it has no criteria; an incomplete run fails."""
    table, _ = run_criteria(config.acceptance.model_dump(), metrics, config, written_for)
    rows = check_acceptance(metrics, table)
    failed = [r["key"] for r in rows if not r["ok"]]
    complete = metrics.get("status", "complete") == "complete"
    if not rows:
        return (None if complete else "fail"), failed
    return ("pass" if complete and not failed else "fail"), failed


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
