"""The braking figure of a braking run (issue 19): ``braking.png``, four panels.

Train speed ``x'`` and the wheels' peripheral speeds ``r w_ws,i`` against time (m/s, and km/h on
the right-hand axis, the unit a railway engineer reads); relative
sliding ``delta_i``; brake-cylinder pressure and torque ``C_brake,i`` (full scale) with the WSP
states; the adhesion ``mu_available,i`` each wheelset found along the line, against its own
position ``x_c + e_i`` (:mod:`rollerrig.hil_blocks.rail_adhesion`).
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from rollerrig.hil_blocks.rail_adhesion import wheelset_offsets
from rollerrig.metrics import KMH_PER_MS
from rollerrig.rig_model.base.vehicle import N_WHEELSETS
from rollerrig.scenario import Scenario

MAX_POINTS = 20_000  # per line: long runs are thinned for the figure (every n-th tick)


def plot_braking(path: Path, scenario: Scenario, record: dict[str, np.ndarray]) -> Path:
    """Write ``braking.png`` (module docstring) to ``path``; returns it."""
    import matplotlib.pyplot as plt

    fig = braking_figure(scenario, record)
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return path


def braking_figure(scenario: Scenario, record: dict[str, np.ndarray]) -> Any:
    """The matplotlib figure of ``braking.png`` (module docstring), open."""
    import matplotlib.pyplot as plt

    step = max(1, len(record["time"]) // MAX_POINTS)
    rec = {k: v[::step] for k, v in record.items()}
    t = rec["time"]
    r = scenario.vehicle.wheelset.nominal_wheel_radius
    offsets = wheelset_offsets(scenario.vehicle)
    fig, axes = plt.subplots(2, 2, figsize=(13, 8))
    ax = axes[0][0]
    ax.plot(t, rec["train_velocity"], color="k", lw=1.5, label="train $\\dot x$")
    for i in range(N_WHEELSETS):
        ax.plot(t, r * rec["omega_ws"][:, i], lw=0.7, label=f"wheel {i + 1} $r\\,\\omega_{{ws}}$")
    ax.set(xlabel="time [s]", ylabel="speed [m/s]", title="train and wheel speeds")
    kmh = ax.secondary_yaxis("right", functions=(lambda v: v * KMH_PER_MS, lambda v: v / KMH_PER_MS))
    kmh.set_ylabel("speed [km/h]")
    ax.legend(fontsize=8)
    ax = axes[0][1]
    for i in range(N_WHEELSETS):
        ax.plot(t, rec["relative_sliding"][:, i], lw=0.6, label=f"wheelset {i + 1}")
    ax.set(xlabel="time [s]", ylabel="relative sliding $\\delta$ [-]", title="sliding (eq. 16)")
    ax.legend(fontsize=8)
    ax = axes[1][0]
    for i in range(N_WHEELSETS):
        ax.plot(t, rec["brake_torque_full"][:, i] / 1e3, lw=0.6, label=f"wheelset {i + 1}")
    ax.set(xlabel="time [s]", ylabel="brake torque [kN m], full scale", title="brake torque (WSP modulated)")
    twin = ax.twinx()
    twin.plot(t, rec["brake_demand"], color="k", lw=1.0, ls="--", label="demanded pressure")
    twin.set_ylabel("pressure [bar]")
    ax.legend(fontsize=8, loc="lower left")
    twin.legend(fontsize=8, loc="lower right")
    ax = axes[1][1]
    for i in range(N_WHEELSETS):
        ax.plot(
            rec["train_position"] + offsets[i], rec["mu_available"][:, i], lw=0.8, label=f"wheelset {i + 1}"
        )
    ax.set(xlabel="line position [m]", ylabel="$\\mu$ available [-]", title="adhesion along the line")
    ax.legend(fontsize=8)
    for a in axes.flat:
        a.grid(alpha=0.3)
    fig.suptitle(f"{scenario.config.name}: braking")
    fig.tight_layout()
    return fig
