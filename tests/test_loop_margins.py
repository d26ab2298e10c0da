"""The HIL speed loop's stability margins (rollerrig/loop_margins.py, issue 23): the margin
computation against closed forms, the rig loop in its rigid limit against the integrator it
reduces to, and every rig drawn by ``uncertainty_montecarlo_robust`` against a stated minimum."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from rollerrig.loop_margins import N_FREQUENCIES, loop_response, margins_of, margins_table, rig_loop
from rollerrig.scenario import load_scenario

DT = 1e-3
FREQUENCY = np.geomspace(0.05, 0.4999 / DT, N_FREQUENCIES)
NOMINAL = [f"disturbances.uncertainty.{k}_std=0" for k in ("mass", "stiffness", "damping")]
#: The design's minimum on every drawn rig: the usual 6 dB and 30 deg (measured: at least 11.4 dB
#: and 41.2 deg with the paper's estimator, 13.0 dB and 44.0 deg with the robust one)
GAIN_MARGIN_MIN_DB, PHASE_MARGIN_MIN_DEG = 6.0, 30.0


@pytest.mark.parametrize("gain", [10.0, 100.0, 400.0])
def test_sampled_integrator_with_proportional_gain(gain: float) -> None:
    """``L(z) = K dt / (z - 1)``, an integrator behind a zero-order hold with a proportional gain
    ``K`` [1/s]. ``|L| = K dt / (2 sin(theta / 2))``, ``arg L = -(90 deg + theta / 2)``
    (``theta = w dt``): the gain crossover at ``theta_c = 2 asin(K dt / 2)``, phase margin
    ``90 deg - theta_c / 2`` (90 deg for the continuous integrator as ``K dt -> 0``). The phase
    reaches -180 deg only at the Nyquist frequency, which the grid stops short of: no phase
    crossover, an infinite gain margin."""
    z = np.exp(2j * np.pi * FREQUENCY * DT)
    m = margins_of(gain * DT / (z - 1.0), FREQUENCY, DT)
    theta_c = 2.0 * math.asin(gain * DT / 2.0)
    assert m.phase_deg == pytest.approx(90.0 - math.degrees(theta_c) / 2.0, abs=0.05)
    assert m.gain_crossover_hz == pytest.approx(theta_c / (2 * math.pi * DT), rel=2e-3)
    assert math.isinf(m.gain_db)


@pytest.mark.parametrize("gain", [10.0, 100.0, 400.0])
def test_sampled_integrator_with_one_more_tick_of_delay(gain: float) -> None:
    """``L(z) = K dt / (z (z - 1))``: ``arg L = -(90 deg + 3 theta / 2)``, so the phase crossover
    is at ``theta = pi / 3`` (``1 / (6 dt)`` = 166.7 Hz) where ``|L| = K dt``: gain margin
    ``1 / (K dt)``; phase margin ``90 deg - 3 theta_c / 2``, ``theta_c = 2 asin(K dt / 2)``."""
    z = np.exp(2j * np.pi * FREQUENCY * DT)
    m = margins_of(gain * DT / (z * (z - 1.0)), FREQUENCY, DT)
    theta_c = 2.0 * math.asin(gain * DT / 2.0)
    assert m.phase_deg == pytest.approx(90.0 - 1.5 * math.degrees(theta_c), abs=0.05)
    assert m.gain_db == pytest.approx(-20.0 * math.log10(gain * DT), abs=0.01)
    assert m.phase_crossover_hz == pytest.approx(1.0 / (6.0 * DT), rel=2e-3)


def test_rigid_rig_is_the_sampled_integrator_of_the_sliding_gain() -> None:
    """Rigid contact (creep coefficient x 1e6), no fore-and-aft mode (wheelset clamped), the
    robust estimate (``J_hat`` = the rig's ``J_w``), no filter: the roller and wheel turn as one
    inertia ``J_B = J_w + J_R (r / R)^2`` and the loop is the sliding term's ``K = k / eps`` on it,
    ``L = (K / J_B) dt / (z - 1)``: crossover ``K / (2 pi J_B)`` = 13.75 Hz, phase margin
    ``90 - theta_c / 2`` = 87.5 deg. What the model adds: the estimate's residual
    ``J (D(z) - s) w`` (the differentiator's lag, ``sqrt(2) f / 250 Hz`` = 8 % of ``J s w`` at the
    crossover) fed back by the controller's ``|1 - J_B phi_T / J|`` = 2.23: 2.23 J_w 8 % w_c / K
    = 5 % of the loop gain, i.e. within 5 % on the crossover and 3 deg on the margin."""
    scenario = load_scenario("scenario2_imbalance_robust", [*NOMINAL, "hil.filter.enabled=false"])
    rig = dataclasses.replace(
        rig_loop(scenario),
        creep_coefficient=1e6 * rig_loop(scenario).creep_coefficient,
        wheelset_mass=1e9,
        stiffness_x=1e15,
    )
    j_b = rig.wheel_inertia + rig.roller_inertia * (rig.wheel_radius / rig.roller_radius) ** 2
    cfg = scenario.config.hil.controller
    k = cfg.sliding_gain_scaled / cfg.boundary_layer
    theta_c = 2.0 * math.asin(k * DT / j_b / 2.0)
    j_hat = rig.wheel_inertia * scenario.rig.scaling.inertia
    m = margins_of(loop_response(scenario, rig, j_hat, 0.005, FREQUENCY), FREQUENCY, DT)
    assert m.gain_crossover_hz == pytest.approx(theta_c / (2 * math.pi * DT), rel=0.05)
    assert m.phase_deg == pytest.approx(90.0 - math.degrees(theta_c) / 2.0, abs=3.0)


@pytest.fixture(scope="module")
def table() -> list:
    return margins_table("uncertainty_montecarlo_robust")


def test_every_drawn_rig_keeps_the_margins(table) -> None:
    """The nominal rig and the 32 rigs of the Monte Carlo campaign (the sweep's own seeds), with
    the paper's estimator and the robust one: gain margin >= 6 dB, phase margin >= 30 deg."""
    assert len(table) == 33 and table[0][0] == "nominal"
    for label, paper, robust in table:
        for m in (paper, robust):
            assert m.gain_db >= GAIN_MARGIN_MIN_DB, (label, m)
            assert m.phase_deg >= PHASE_MARGIN_MIN_DEG, (label, m)
