"""The ``"braking"`` metrics of a braking run (issue 19; docs/braking.md).

From the brake command ``t_b`` (first tick with a brake demand) to the stop ``t_s`` (first tick
with the train slower than ``hil.standstill_speed``), ``x`` the carbody position, ``v`` its speed:

* ``initial_speed`` [m/s] ``v(t_b)``; ``stopping_distance`` [m] ``x(t_s) - x(t_b)`` (None when
  the run ended before the stop);
* ``stopping_distance_ideal`` [m]: the distance of a train whose wheelsets each brake at the
  peak adhesion available to them from ``t_b`` on (the idea of CEN/TR 17315), with the same
  running resistance and gradient: with ``u = v^2 / 2`` along the line,

      du/dx = -( F_adh(x) + R(v) + m g grade(x) / sqrt(1 + grade^2) ) / m,   u(x_b) = v(t_b)^2 / 2,
      F_adh(x) = sum_i mu_available,i N_i   (recorded at the carbody position x)

  integrated by :func:`scipy.integrate.solve_ivp` (RK45, 1 m maximum step) to ``u = 0``. The
  available adhesion is the one the run's wheelsets found at each place (with the recovery
  their own sliding produced, which only raises it), the loads ``N_i`` the run's;
* ``distance_extension`` [-] ``stopping / ideal - 1``;
* ``adhesion_utilisation`` [-]: ``int sum_i |T_sim,i| dx / int sum_i mu_available,i N_i dx``
  over the stop (the virtual contacts' share of the available adhesion);
* ``wheel_lock_time`` [s]: time during which any wheel rolls slower than 5 % of the train
  speed (``r w_ws,i < 0.05 v``) while ``v > 1 m/s``;
* ``max_relative_sliding`` [-]: largest ``|delta_i|`` while ``v > 1 m/s`` (below, the WSP is
  inactive and the last metre may be locked, :mod:`rollerrig.hil_blocks.wsp`);
* ``wsp_activations``: entries of any wheelset's WSP from apply into hold or dump;
* ``adhesion_recovery`` [-]: mean available adhesion of the trailing wheelset (4) over that of
  the leading one (1), each averaged over the ticks it spends inside the degraded zone (the
  line where the pattern's ``mu_static`` is below the clean rail's,
  ``hil.line.recovery.mu_static_clean``) while ``v > 1 m/s``; None if none;
* ``deceleration_bound_ratio`` [-]: the largest, over the braking ticks, of the deceleration of
  the train's mass centre (``(sum_i T_i + F_ext) / m``, the forces the virtual train is
  driven with) averaged over 100 ms divided by the same average of ``g max_i mu_available,i +
  (R + m g grade) / m`` (the largest adhesion any wheelset has plus the running resistance and
  the gradient): the HIL stays physical where it is <= 1.02 (issue 19);
  ``deceleration_bound_ratio_carbody`` the same for the carbody's deceleration
  (``train_acceleration``), which the suspension's transients lift above the mass centre's
  when the brake force changes quickly (a diagnostic, not a bound).
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from scipy.integrate import solve_ivp
from scipy.ndimage import uniform_filter1d

from rollerrig.hil_blocks.rail_adhesion import RailAdhesion
from rollerrig.hil_blocks.virtual_train import total_mass
from rollerrig.scenario import Scenario

LOCK_FRACTION = 0.05  # a wheel rolling slower than 5 % of the train speed is locked
MOVING_SPEED = 1.0  # m/s: lock time and sliding only count above it
DECELERATION_WINDOW = 0.1  # s, averaging of the deceleration bound


def ideal_stopping_distance(
    position: np.ndarray,
    adhesion_force: np.ndarray,
    initial_speed: float,
    mass: float,
    resistance,
    grade,
    gravity: float,
) -> float:
    """Distance [m] from ``position[0]`` to the stop of the ideal train (module docstring):
    ``adhesion_force`` [N] at the recorded ``position`` [m] (increasing), ``resistance(v)`` [N]
    and ``grade(x)`` [-] callables."""
    x0 = float(position[0])

    def rhs(x: float, u: np.ndarray) -> list[float]:
        v = math.sqrt(max(0.0, 2.0 * u[0]))
        g_x = grade(x)
        force = float(np.interp(x, position, adhesion_force)) + resistance(v)
        return [-(force + mass * gravity * g_x / math.sqrt(1.0 + g_x * g_x)) / mass]

    def stopped(x: float, u: np.ndarray) -> float:
        return u[0]

    stopped.terminal = True
    span = 10.0 * (float(position[-1]) - x0) + 1000.0
    sol = solve_ivp(rhs, (x0, x0 + span), [0.5 * initial_speed**2], events=stopped, max_step=1.0, rtol=1e-8)
    if not sol.t_events[0].size:
        raise ValueError("ideal_stopping_distance: the ideal train did not stop (no braking force?)")
    return float(sol.t_events[0][0] - x0)


def braking_metrics(record: dict[str, np.ndarray], scenario: Scenario) -> dict[str, Any]:
    """The ``"braking"`` metrics of a run (module docstring); raises ValueError if the run has
    no brake command."""
    hil = scenario.config.hil
    dt, g = hil.dt, hil.train.gravity
    vehicle = scenario.vehicle
    radius = vehicle.wheelset.nominal_wheel_radius
    mass = total_mass(vehicle)
    demand = record["brake_demand"]
    on = np.flatnonzero(demand > 0.0)
    if not len(on):
        raise ValueError("braking metrics: the run has no brake command ([hil.brake] enabled, delay)")
    kb = int(on[0])
    v = record["train_velocity"]
    x = record["train_position"]
    below = np.flatnonzero(v[kb:] < hil.standstill_speed)
    stopped = bool(len(below))
    ks = kb + int(below[0]) if stopped else len(v) - 1
    span = slice(kb, ks + 1)
    mu = record["mu_available"][span]
    loads = record["axle_load_full"][span]
    adhesion_force = np.sum(mu * loads, axis=1)
    ds = np.abs(v[span]) * dt
    moving = v[span] > MOVING_SPEED
    omega = record["omega_ws"][span]
    locked = np.any(radius * omega < LOCK_FRACTION * v[span][:, None], axis=1) & moving
    sliding = np.abs(record["relative_sliding"][span])
    state = record["wsp_state"][span]
    activations = int(np.sum((state[1:] > 0.5) & (state[:-1] < 0.5)) + np.sum(state[0] > 0.5))
    utilisation = float(
        np.sum(np.sum(np.abs(record["tangential_force_sim_full"][span]), axis=1) * ds)
    ) / float(np.sum(adhesion_force * ds))
    stopping = float(x[ks] - x[kb]) if stopped else None
    rail = RailAdhesion(hil.line, hil.adhesion, vehicle, dt)
    ideal = ideal_stopping_distance(
        x[span], adhesion_force, float(v[kb]), mass, hil.train.resistance.force, rail.grade, g
    )
    # deceleration bound, 100 ms averages over the braking ticks
    n_avg = max(1, round(DECELERATION_WINDOW / dt))
    bound = uniform_filter1d(
        g * np.max(mu, axis=1) - record["external_force_full"][span] / mass, n_avg, mode="nearest"
    )
    ratios = {}
    for name in ("mass_centre_acceleration", "train_acceleration"):
        decel = uniform_filter1d(-record[name][span], n_avg, mode="nearest")
        ratios[name] = float(np.max(decel / bound))
    # adhesion recovery: trailing over leading wheelset inside the degraded zone
    clean = hil.line.recovery.mu_static_clean
    offsets = rail.offsets
    means = []
    for i in (0, 3):
        zone = np.array([rail.pattern(s + offsets[i])[0] < clean for s in x[span]]) & moving
        means.append(float(np.mean(mu[zone, i])) if np.any(zone) else None)
    recovery = means[1] / means[0] if None not in means else None
    return {
        "initial_speed": float(v[kb]),
        "stopping_distance": stopping,
        "stopping_distance_ideal": ideal,
        "distance_extension": stopping / ideal - 1.0 if stopping is not None else None,
        "adhesion_utilisation": utilisation,
        "wheel_lock_time": float(np.sum(locked) * dt),
        "max_relative_sliding": float(np.max(sliding[moving])) if np.any(moving) else 0.0,
        "wsp_activations": activations,
        "adhesion_recovery": recovery,
        "deceleration_bound_ratio": ratios["mass_centre_acceleration"],
        "deceleration_bound_ratio_carbody": ratios["train_acceleration"],
        "stopped": stopped,
        "brake_time": float(record["time"][kb]),
        "stopping_time": float(record["time"][ks] - record["time"][kb]) if stopped else None,
    }
