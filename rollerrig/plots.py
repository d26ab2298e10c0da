"""Plots of a scenario run in the form of the paper's Figs 11-17 (matplotlib, Agg backend)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from rollerrig.braking_plots import plot_braking
from rollerrig.scenario import Scenario
from rollerrig.spectrum import psd_floor, segment_seconds, welch_psd

FILTER_NAMES = {"elliptic_bank": "multi-state filter", "synchronous": "synchronous canceller"}
IMBALANCE_RANGE_HZ = (10.0, 31.8)  # paper 3.1.3: 62.8-200 rad/s
SPECTRUM_SEGMENT = 2.0  # s, Welch segment (0.5 Hz resolution)


def plot_run(out_dir: Path, scenario: Scenario, record: dict[str, np.ndarray]) -> list[Path]:
    """PNG plots in the form of the paper's Figs 11-17 (matplotlib Agg); returns the paths.

    ``torque.png``: real torque ``C_s`` and estimated ``C_hat`` of the evaluated wheelset (full
    scale); with the filter on, side by side without (``C~``) and with it (``C_hat``).
    ``speed_error.png``: ``e_w`` of the MDM rig's front and rear wheelsets. ``lateral_displacement.png``:
    ``Gy`` of both rig wheelsets (scaled), when the rig has lateral motion (3D backend).
    ``spectrum.png``: the paper's "uncoupled spectrum" check (3.4, Fig. 6), :func:`plot_spectrum`,
    when the metrics window holds enough samples for one (a run that failed before its window has
    none; its metrics.json says so). ``braking.png`` for a braking run
    (:mod:`rollerrig.braking_plots`)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    cfg = scenario.config
    t = record["time"]
    i = cfg.metrics.wheelset
    t0, t1 = scenario.window
    filtered = cfg.hil.filter.enabled
    method = FILTER_NAMES[cfg.hil.filter.kind]
    panels = [
        ("torque_estimated_full", f"without {method}: $\\tilde C$"),
        ("torque_filtered_full", f"with {method}: $\\hat C$"),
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
    spectrum = plot_spectrum(out_dir / "spectrum.png", scenario, record)
    if spectrum is not None:
        paths.append(spectrum)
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
    if cfg.hil.brake.enabled:
        paths.append(plot_braking(out_dir / "braking.png", scenario, record))
    return paths


def plot_spectrum(path: Path, scenario: Scenario, record: dict[str, np.ndarray]) -> Path | None:
    """Power spectral density (:func:`rollerrig.spectrum.welch_psd`, segments of
    ``SPECTRUM_SEGMENT``, shorter windows use one segment, which the title says) of the real
    torque ``C_s``, the
    estimate ``C~`` and the filtered ``C_hat`` of the evaluated wheelset over the metrics window,
    full scale: the paper's "uncoupled spectrum" hypothesis (3.4, Fig. 6) made visible. Marked:
    the wheel rotation frequency ``mean(w_hat) / 2 pi`` and its second harmonic, and the
    imbalance range. The log axis spans :data:`rollerrig.spectrum.DYNAMIC_RANGE` below the
    peak. None (no file) when the window holds too few samples for a spectrum."""
    import matplotlib.pyplot as plt

    cfg = scenario.config
    i, dt = cfg.metrics.wheelset, cfg.hil.dt
    t = record["time"]
    t0, t1 = scenario.window
    mask = (t >= t0 - 1e-12) & (t <= t1 + 1e-12)
    series = [
        ("torque_real_full", "real $C_s$", "tab:blue", 1.4),
        ("torque_estimated_full", "estimated $\\tilde C$", "tab:red", 0.9),
    ]
    if cfg.hil.filter.enabled:
        after = f"after the {FILTER_NAMES[cfg.hil.filter.kind]}: $\\hat C$"
        series.append(("torque_filtered_full", after, "tab:orange", 0.9))
    try:
        f, psd = welch_psd(t[mask], np.stack([record[key][mask, i] for key, *_ in series]), SPECTRUM_SEGMENT)
    except ValueError:  # too few samples in the window
        return None
    segment = segment_seconds(t[mask], SPECTRUM_SEGMENT)
    floor = psd_floor(psd[:, 1:])
    fig, ax = plt.subplots(figsize=(7.5, 4.4))
    ax.axvspan(*IMBALANCE_RANGE_HZ, color="0.92", zorder=0, label="imbalance range (paper 3.1.3)")
    for (_, label, color, lw), psd_one in zip(series, psd, strict=True):
        shown = np.where(psd_one[1:] >= floor, psd_one[1:], np.nan)  # below: numerical zero
        ax.loglog(f[1:], shown, color=color, lw=lw, label=label)
    ax.set_ylim(floor, 10.0 * float(np.max(psd[:, 1:])))
    f_rot = float(np.mean(np.abs(record["omega_hat"][mask, i]))) / (2.0 * np.pi)
    for h, style in ((1, "--"), (2, ":")):
        ax.axvline(h * f_rot, color="k", ls=style, lw=0.8, label=f"{h} x rotation {h * f_rot:.1f} Hz")
    ax.set_xlim(0.5 / segment, 0.5 / dt)
    ax.set_xlabel("frequency [Hz]")
    ax.set_ylabel("PSD [(N m)$^2$/Hz], full scale")
    shorter = f" (the window: {SPECTRUM_SEGMENT:g} s asked)" if segment < SPECTRUM_SEGMENT - 1e-9 else ""
    title = (
        f"{cfg.name}: spectrum of the torque estimate, window [{t0:g}, {t1:g}] s (paper Fig. 6)\n"
        f"Welch, Hann segments of {segment:g} s{shorter}, resolution {1.0 / segment:g} Hz"
    )
    ax.set_title(title, fontsize=9)
    ax.grid(alpha=0.3, which="both")
    ax.legend(fontsize=8, loc="lower left")
    return _save(fig, path)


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
