"""The indices of a finished sensitivity campaign: a table and the mu*-sigma (or S1-ST) figure.

``python -m rollerrig.sensitivity_report OUT [--top N] [--plot FILE]`` reads a campaign folder of
a ``[morris]`` or ``[sobol]`` sweep (its ``sweep.toml`` and ``campaign.parquet``,
:mod:`rollerrig.campaign_store`) and prints, for each output of :data:`OUTPUTS`, the SALib indices
of every parameter (:func:`rollerrig.sensitivity.analyze`), the largest first, as a Markdown table.
The design is taken from the table's axis columns (the factors each run had), in run order, not
sampled again. ``rollerrig sweep`` prints the same tables and writes the figure into
``OUT/plots/`` (:mod:`rollerrig.campaign_report`).
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import Any

import numpy as np

from rollerrig.campaign_store import read_table
from rollerrig.rig_model.base.config import ConfigError, read_toml, validate_dict
from rollerrig.sensitivity import MorrisConfig, SobolConfig, analyze
from rollerrig.sweep import SweepConfig

#: The outputs analysed (table columns) and their labels.
OUTPUTS = {
    "metrics.torque_error_band_full": "torque-error band [N m]",
    "metrics.torque_error_band_relative": "band / mean torque [-]",
    "metrics.speed_error_steady.front": "speed error, front [rad/s]",
}
#: The common prefix of the explicit rig factors, left out of the printed names.
FACTOR_PREFIX = "disturbances.uncertainty.factors."

__all__ = ["FACTOR_PREFIX", "OUTPUTS", "campaign_indices", "format_indices", "main", "plot_indices"]


def short_name(key: str) -> str:
    """A parameter's name without :data:`FACTOR_PREFIX`."""
    return key.removeprefix(FACTOR_PREFIX)


def campaign_indices(
    config: MorrisConfig | SobolConfig, rows: list[dict[str, Any]]
) -> dict[str, list[dict[str, Any]]]:
    """The indices of each output of :data:`OUTPUTS` in the ``rows`` (the campaign table, every
    run of the design): ``{column: analyze(...)}``; an output no run has is left out, one that
    some runs lack is a ``ValueError`` (:func:`rollerrig.sensitivity.analyze`)."""
    names = list(config.ranges)
    rows = sorted(rows, key=lambda r: r["index"])
    x = np.array([[float(r[n]) for n in names] for r in rows])
    out = {}
    for column in OUTPUTS:
        values = [r.get(column) for r in rows]
        if all(v is None for v in values):  # e.g. the relative band of runs before any torque
            continue
        out[column] = analyze(config, x, np.array([np.nan if v is None else float(v) for v in values]))
    return out


def format_indices(
    config: MorrisConfig | SobolConfig, indices: dict[str, list[dict[str, Any]]], top: int
) -> str:
    """Markdown tables of the ``top`` parameters of each output (all: ``top = 0``); ``+-`` is the
    half-width of the 95 % bootstrap interval (SALib's ``*_conf``)."""
    morris = isinstance(config, MorrisConfig)
    head = (
        ["parameter", "mu*", "mu* +- (95 %)", "sigma", "mu"]
        if morris
        else ["parameter", "S1", "S1 +- (95 %)", "ST", "ST +- (95 %)"]
    )
    keys = ("mu_star", "mu_star_conf", "sigma", "mu") if morris else ("S1", "S1_conf", "ST", "ST_conf")
    lines = []
    for column, rows in indices.items():
        lines += [
            "",
            f"{OUTPUTS[column]} ({column}):",
            "",
            "| " + " | ".join(head) + " |",
            "|" + "---|" * len(head),
        ]
        for r in rows[: top or None]:
            lines.append(f"| {short_name(r['name'])} | " + " | ".join(f"{r[k]:.3g}" for k in keys) + " |")
    return "\n".join(lines)


def plot_indices(
    config: MorrisConfig | SobolConfig, indices: dict[str, list[dict[str, Any]]], path: Path, labels: int = 4
) -> Path:
    """One panel per output, log-log: mu* against sigma (Morris; a parameter near or above the
    dashed diagonal sigma = mu* acts non-linearly or with others) or ST against S1 (Sobol), the
    ``labels`` largest named."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    morris = isinstance(config, MorrisConfig)
    xk, yk = ("mu_star", "sigma") if morris else ("S1", "ST")
    fig, axes = plt.subplots(1, len(indices), figsize=(5.2 * len(indices), 4.6), squeeze=False)
    for ax, (column, rows) in zip(axes[0], indices.items(), strict=True):
        xs, ys = np.array([r[xk] for r in rows]), np.array([r[yk] for r in rows])
        # log axes: the indices span decades; a zero (or a negative Sobol estimate) sits at the floor
        floor = 0.3 * min([v for v in (*xs, *ys) if v > 0.0], default=1.0)
        xs, ys = np.maximum(xs, floor), np.maximum(ys, floor)
        ax.scatter(xs, ys, s=18, color="tab:blue")
        for k, r in enumerate(rows[:labels]):
            ax.annotate(
                short_name(r["name"]),
                (xs[k], ys[k]),
                fontsize=7,
                xytext=(4, -10 * (k % 2) + 2),
                textcoords="offset points",
            )
        top = max(float(xs.max()), float(ys.max()))
        ax.plot([floor, top], [floor, top], color="0.7", lw=0.8, ls="--")
        ax.set_xscale("log")
        ax.set_yscale("log")
        ax.set_xlabel("mu*" if morris else "S1")
        ax.set_ylabel("sigma" if morris else "ST")
        ax.set_title(OUTPUTS[column], fontsize=9)
        ax.grid(alpha=0.3, which="both")
    fig.suptitle(f"{'Morris' if morris else 'Sobol'} indices, {len(config.ranges)} parameters", fontsize=10)
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def read_design(out_dir: Path) -> MorrisConfig | SobolConfig:
    """The ``[morris]`` or ``[sobol]`` section of the campaign's ``sweep.toml``."""
    file = out_dir / "sweep.toml"
    config = validate_dict(read_toml(file), SweepConfig, str(file)).sensitivity
    if config is None:
        raise ConfigError(f"{file}: not a sensitivity sweep (no [morris] or [sobol] section)")
    return config


def main(argv: list[str] | None = None) -> int:
    """The command line of the module docstring."""
    parser = argparse.ArgumentParser(
        prog="python -m rollerrig.sensitivity_report", description=__doc__.split("\n")[0]
    )
    parser.add_argument("out", type=Path, help="the campaign folder (rollerrig sweep ... --out OUT)")
    parser.add_argument("--top", type=int, default=0, help="print only the N largest per output")
    parser.add_argument("--plot", type=Path, help="also write the figure there (PNG)")
    args = parser.parse_args(argv)
    try:
        config = read_design(args.out)
        indices = campaign_indices(config, read_table(args.out))
    except (ConfigError, ValueError) as exc:
        print(f"sensitivity_report: {exc}", file=sys.stderr)
        return 1
    print(format_indices(config, indices, args.top).lstrip("\n"))
    if args.plot:
        print(f"figure: {plot_indices(config, indices, args.plot)}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
