"""The two disturbance filters side by side: the paper's multi-state bank and the synchronous canceller.

    .venv/bin/python benchmarks/filters.py [transfer] [tracking] [cost] [scenarios]
        [--speeds 150 80 120 165] [--workers 2] [--out docs/figures]

With no section named, runs ``transfer tracking cost``; ``scenarios`` (full 3D runs, minutes)
only when asked. Prints every figure and writes the plots to ``--out``:

* ``transfer``: what each method does to true-torque content from 0.5 to 20 Hz at 150 rad/s
  (``C_hat / C`` for content at that frequency): the bank ``1 - H_band`` (the band selected at
  that speed), the canceller 1 for commanded torque and its exact transfer
  (:meth:`SynchronousCanceller.uncommanded_transfer`) for content the command does not explain.
  Plot ``filters_transfer.png``.
* ``tracking``: synthetic disturbances on 2 kN m of commanded torque, error ``C_hat - C`` of
  each method: (a) the beating of the 3D rig (roller share 180 N m locked to the roller angle,
  wheelset share 200 N m turning 0.2 % faster) at 150 rad/s; (b) a speed ramp over the whole
  range 62.8 -> 200 rad/s in 4 s with an unbalance ``A ~ w^2`` (300 N m at 150 rad/s).
  Plot ``filters_tracking.png``.
* ``cost``: wall time of one ``step_values`` of 4 channels (one HIL tick) of each method.
* ``scenarios``: full 3D runs as shipped (8 s, window [3, 8] s, noise and uncertainty on) at each
  of ``--speeds`` (``hil.initial_omega``): Scenario 1 off / bank / canceller; Scenario 2 without
  imbalance, without filter, bank, canceller; the regulation-limit imbalance with bank and
  canceller. Prints the bands (paper's and aligned) and the issue's relations per speed.
"""

from __future__ import annotations

import argparse
import dataclasses
import math
import tempfile
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import numpy as np
from quick import add_quick_flag, apply_quick

from rollerrig.hil_blocks.multistate_filter import FilterInput, MultiStateFilter, MultiStateFilterConfig
from rollerrig.hil_blocks.synchronous_canceller import SynchronousCanceller, SynchronousCancellerConfig

DT = 1e-3
COMMANDED = 2000.0  # N m, full scale
SYNC = 'hil.filter.kind="synchronous"'
NO_IMBALANCE = ["disturbances.wheelset_imbalance=[{},{}]", "disturbances.roller_imbalance=[{},{}]"]
#: (label, scenario, overrides) of the scenario table, at every speed.
RUNS = (
    ("S1 off", "scenario1_hunting", []),
    ("S1 bank", "scenario1_hunting", ["hil.filter.enabled=true"]),
    ("S1 canceller", "scenario1_hunting", ["hil.filter.enabled=true", SYNC]),
    ("S2 no imbalance", "scenario2_imbalance_nofilter", NO_IMBALANCE),
    ("S2 no filter", "scenario2_imbalance_nofilter", []),
    ("S2 bank", "scenario2_imbalance_filter", []),
    ("S2 canceller", "scenario2_imbalance_synchronous", []),
    ("regulation bank", "scenario2_regulation_filter", []),
    ("regulation canceller", "scenario2_regulation_synchronous", []),
)


# ----------------------------------------------------------------------------- transfer
def transfer(out: Path) -> None:
    omega = 150.0
    f = np.linspace(0.5, 20.0, 400)
    bank = MultiStateFilter(MultiStateFilterConfig(), DT)
    band = bank.select_band(omega)
    h_bank = 1.0 - bank.frequency_response(f)[band]
    canceller = SynchronousCanceller(SynchronousCancellerConfig(), DT)
    t_unc = canceller.uncommanded_transfer(f, omega)
    f_wide = np.linspace(0.5, 60.0, 2000)
    t_wide = np.abs(canceller.uncommanded_transfer(f_wide, omega))
    f_rot = omega / (2 * math.pi)
    print(f"Transfer of true-torque content, 0.5-20 Hz, at {omega:g} rad/s (rotation {f_rot:.2f} Hz):")
    print(f"  bank (band {band}): |1 - H| from {np.abs(h_bank).min():.3f} to {np.abs(h_bank).max():.3f}")
    print("  canceller, commanded content: 1 (exactly: the command is subtracted before the regression)")
    print(
        f"  canceller, uncommanded content: |T| from {np.abs(t_unc).min():.4f} to {np.abs(t_unc).max():.4f};"
        f" over 0.5-60 Hz max {t_wide.max():.4f} at {f_wide[np.argmax(t_wide)]:.1f} Hz,"
        f" -3 dB notch {notch_width(f_wide, t_wide):.2f} Hz wide"
    )
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(7.5, 4.2))
    ax.plot(f, np.abs(h_bank), label=f"multi-state bank, band {band}: $|1 - H|$")
    ax.plot(f, np.ones_like(f), label="canceller, commanded torque: 1")
    ax.plot(f_wide, t_wide, label="canceller, uncommanded content: $|T|$ (exact)")
    ax.axvline(f_rot, color="k", ls="--", lw=0.8, label=f"rotation {f_rot:.1f} Hz")
    ax.axvspan(0.5, 20.0, color="0.93", zorder=0, label="true-torque range 0.5-20 Hz")
    ax.set_xlim(0.0, 40.0)
    ax.set_xlabel("frequency of the torque content [Hz]")
    ax.set_ylabel("gain on $\\hat C$")
    ax.set_title(f"What each method does to true torque, {omega:g} rad/s")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    save(fig, out / "filters_transfer.png")


def notch_width(f: np.ndarray, gain: np.ndarray) -> float:
    """Width [Hz] of the contiguous region around the minimum where the gain is below 1/sqrt(2)."""
    k = int(np.argmin(gain))
    lo = hi = k
    while lo > 0 and gain[lo - 1] < 1 / math.sqrt(2):
        lo -= 1
    while hi < len(gain) - 1 and gain[hi + 1] < 1 / math.sqrt(2):
        hi += 1
    return float(f[hi] - f[lo])


# ----------------------------------------------------------------------------- tracking
def drive(method, omega: np.ndarray, disturbance: np.ndarray) -> np.ndarray:
    """``C_hat - C`` of one channel of ``method`` fed ``C~ = C + disturbance``."""
    theta = -np.cumsum(omega) * DT
    err = np.empty(len(omega))
    for k in range(len(omega)):
        u = FilterInput(COMMANDED + disturbance[k], omega[k], theta[k], COMMANDED)
        err[k] = method.step(u).torque_filtered - COMMANDED
    return err


def tracking(out: Path) -> None:
    n = 10000
    t = np.arange(n) * DT
    beat_w = np.full(n, 150.0)
    theta = -np.cumsum(beat_w) * DT
    beating = 180.0 * np.sin(theta + 0.3) + 200.0 * np.sin(1.002 * theta + 1.1)
    ramp_w = np.concatenate([np.full(1000, 62.8), np.linspace(62.8, 200.0, 4000), np.full(n - 5000, 200.0)])
    ramp = 300.0 * (ramp_w / 150.0) ** 2 * np.sin(-np.cumsum(ramp_w) * DT + 0.7)
    cases = (("beating, 150 rad/s", beat_w, beating), ("speed ramp 62.8 -> 200 rad/s", ramp_w, ramp))
    methods = (
        ("bank", lambda: MultiStateFilter(MultiStateFilterConfig(), DT)),
        ("canceller", lambda: SynchronousCanceller(SynchronousCancellerConfig(), DT)),
    )
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(2, 1, figsize=(8.0, 6.0), sharex=True)
    print("Tracking (error C_hat - C after the first second, synthetic, noise-free):")
    for ax, (name, omega, dist) in zip(axes, cases, strict=True):
        ax.plot(t, dist, color="0.7", lw=0.5, label="disturbance")
        for label, make in methods:
            err = drive(make(), omega, dist)
            late = t >= 1.0
            rms, peak = float(np.sqrt(np.mean(err[late] ** 2))), float(np.abs(err[late]).max())
            print(f"  {name:30s} {label:10s}: rms {rms:7.2f} N m, max {peak:7.2f} N m")
            ax.plot(t, err, lw=0.6, label=f"{label}: error (rms {rms:.1f} N m)")
        ax.set_title(name, fontsize=9)
        ax.set_ylabel("torque [N m]")
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7, loc="upper right")
    axes[-1].set_xlabel("time [s]")
    save(fig, out / "filters_tracking.png")


# ----------------------------------------------------------------------------- cost
def cost() -> None:
    inputs = [FilterInput(COMMANDED + 100.0 * k, 150.5, 0.1 * k, COMMANDED) for k in range(4)]
    # what HilDiagram.tick calls: step_values, one sequence per FilterInput field
    fields = [[getattr(u, f.name) for u in inputs] for f in dataclasses.fields(FilterInput)]
    print("Cost of one HIL tick (step_values, 4 channels), best of 5 x 5000:")
    for label, method in (
        ("bank", MultiStateFilter(MultiStateFilterConfig(), DT, 4)),
        ("canceller", SynchronousCanceller(SynchronousCancellerConfig(), DT, 4)),
        ("canceller, 2 harmonics", SynchronousCanceller(SynchronousCancellerConfig(harmonics=2), DT, 4)),
    ):
        best = math.inf
        for _ in range(5):
            t0 = time.perf_counter()
            for _ in range(5000):
                method.step_values(*fields)
            best = min(best, (time.perf_counter() - t0) / 5000)
        print(f"  {label:24s}: {best * 1e6:6.2f} us")


# ----------------------------------------------------------------------------- scenarios
def run_one(job: tuple[str, str, list[str], float]) -> tuple[str, float, dict]:
    from rollerrig.metrics import compute_metrics
    from rollerrig.scenario import load_scenario
    from rollerrig.simulation import HilSimulation

    label, name, overrides, speed = job
    scenario = load_scenario(name, [*overrides, f"hil.initial_omega={speed}"])
    sim = HilSimulation(scenario)
    record = sim.run(progress=False)
    if sim.failure is not None:
        return label, speed, {"failure": str(sim.failure)}
    return label, speed, compute_metrics(record, scenario, sim.realtime_factor)


def scenarios(speeds: list[float], workers: int) -> None:
    jobs = [(label, name, overrides, speed) for speed in speeds for label, name, overrides in RUNS]
    results: dict[tuple[str, float], dict] = {}
    with ProcessPoolExecutor(workers) as pool:
        for label, speed, metrics in pool.map(run_one, jobs):
            results[label, speed] = metrics
    print("Full 3D runs (8 s, window [3, 8] s), band = paper's metric, aligned = C_hat(t_k) - C_s(t_k-1):")
    print(
        f"  {'run':22s} {'speed':>6s} "
        + " ".join(f"{h:>9s}" for h in ("band", "aligned", "unfilt.", "mean", "band/mean"))
    )
    for speed in speeds:
        for label, *_ in RUNS:
            m = results[label, speed]
            if "failure" in m:
                print(f"  {label:22s} {speed:6g} FAILED: {m['failure']}")
                continue
            print(
                f"  {label:22s} {speed:6g} {m['torque_error_band_full']:9.1f} "
                f"{m['torque_error_band_aligned_full']:9.1f} {m['torque_error_band_unfiltered_full']:9.1f} "
                f"{m['torque_mean_full']:9.0f} {100 * m['torque_error_band_relative']:8.2f}%"
            )
    print("Relations of issue 10 (canceller):")
    for speed in speeds:
        band = {label: results[label, speed].get("torque_error_band_full", math.nan) for label, *_ in RUNS}
        mean = {label: results[label, speed].get("torque_mean_full", math.nan) for label, *_ in RUNS}
        rel = band["S2 canceller"] / mean["S2 canceller"]
        print(
            f"  {speed:6g} rad/s: S2 {100 * rel:.2f} % of mean (<= 1.5 %: {rel <= 0.015}), "
            f"{band['S2 canceller'] / band['S2 no imbalance']:.3f} x no imbalance (<= 1.25), "
            f"S1 on/off {band['S1 canceller'] / band['S1 off']:.3f} (<= 1.1), "
            f"regulation {100 * band['regulation canceller'] / mean['regulation canceller']:.2f} % (<= 3 %); "
            f"bank: S2 {100 * band['S2 bank'] / mean['S2 bank']:.2f} %, "
            f"S1 on/off {band['S1 bank'] / band['S1 off']:.2f}, "
            f"regulation {100 * band['regulation bank'] / mean['regulation bank']:.2f} %"
        )


def save(fig, path: Path) -> None:
    import matplotlib.pyplot as plt

    path.parent.mkdir(parents=True, exist_ok=True)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    print(f"  -> {path}")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("sections", nargs="*", help="transfer, tracking, cost, scenarios")
    parser.add_argument("--speeds", type=float, nargs="+", default=[150.0, 80.0, 120.0, 165.0])
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--out", type=Path, default=Path("docs/figures"))
    add_quick_flag(parser)
    args = parser.parse_args()
    if args.quick:  # the default sections, their plots into a scratch folder (not docs/figures)
        args = apply_quick(args, out=Path(tempfile.mkdtemp(prefix="bench_filters_")))
    sections = args.sections or ["transfer", "tracking", "cost"]
    unknown = set(sections) - {"transfer", "tracking", "cost", "scenarios"}
    if unknown:
        parser.error(f"unknown section(s) {sorted(unknown)}: choose from transfer, tracking, cost, scenarios")
    if "transfer" in sections:
        transfer(args.out)
    if "tracking" in sections:
        tracking(args.out)
    if "cost" in sections:
        cost()
    if "scenarios" in sections:
        scenarios(args.speeds, args.workers)


if __name__ == "__main__":
    main()
