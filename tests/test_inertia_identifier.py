"""The wheelset-inertia identification of the robust torque estimate (hil_blocks/inertia_identifier.py).

References: a synthetic wheel whose inertia is chosen here (``C - T r = J dw/dt`` exactly), and
2D virtual rigs whose wheelset inertia differs from the vehicle data the HIL assumes: the
identified inertia must be the rig's, and the torque error the one of the paper's estimator
with the true inertia."""

from __future__ import annotations

import math

import numpy as np
import pytest
from pydantic import ValidationError

from rollerrig.hil_blocks.diagram import HilConfig, HilDiagram
from rollerrig.hil_blocks.estimator import EstimatorConfig
from rollerrig.hil_blocks.inertia_identifier import InertiaIdentifier, InertiaIdentifierConfig
from rollerrig.rig_model.base.rig import load_rig
from rollerrig.rig_model.base.vehicle import load_vehicle
from rollerrig.rig_model.virtual_rig import VirtualRigSet, VirtualRollerRigConfig

DT = 1e-3


def test_identifies_the_inertia_of_a_synthetic_wheel_under_steady_torque_and_imbalance() -> None:
    """``y = J x`` plus a steady 2 kN m and a 25 Hz imbalance line that the band keeps out:
    the estimate ends within 0.5 % of ``J`` (the prior is 7 % off)."""
    ident = InertiaIdentifier(InertiaIdentifierConfig(), DT, nominal_inertia_full=112.0)
    j_true = 120.0
    for k in range(20000):
        t = k * DT
        dw = 8.0 * math.sin(2 * math.pi * 1.5 * t) + 3.0 * math.sin(2 * math.pi * 4.0 * t)
        tangential = 2000.0 + 300.0 * math.sin(2 * math.pi * 25.0 * t)  # T r: offset + imbalance
        ident.step_values(
            j_true * dw + tangential, tangential + 300.0 * math.sin(2 * math.pi * 25.0 * t + 1.0), dw
        )
    assert ident.inertia_full == pytest.approx(j_true, rel=0.005)


def test_without_excitation_the_prior_stays() -> None:
    """Constant speed: nothing to learn, ``J`` stays the nominal (never worse than the paper's)."""
    ident = InertiaIdentifier(InertiaIdentifierConfig(), DT, nominal_inertia_full=112.0)
    rng = np.random.default_rng(3)
    for _ in range(5000):
        ident.step_values(2000.0 + rng.normal(0.0, 50.0), 2000.0, 0.0)
    assert ident.inertia_full == pytest.approx(112.0, rel=1e-12)


def test_bad_settings_are_rejected() -> None:
    with pytest.raises(ValidationError, match="low edge"):
        InertiaIdentifierConfig(band_hz=(8.0, 0.5))
    with pytest.raises(ValueError, match="Nyquist"):
        InertiaIdentifier(InertiaIdentifierConfig(band_hz=(0.5, 600.0)), 1e-3, 112.0)
    with pytest.raises(ValidationError):
        EstimatorConfig(inertia="learned")


def _run_2d(inertia: str, j_rig_scaled: float, j_hil_scaled: float | None = None, seconds: float = 6.0):
    """Four 2D rigs with wheelset inertia ``j_rig_scaled`` [kg m^2] under Scenario 2's traction
    (mu = 0.05: the anti-skid cycles); the HIL assumes ``j_hil_scaled`` (None: the vehicle's
    nominal ``Iyy / phi_T``)."""
    vehicle, rig = load_vehicle("vehicles/manchester_wagon.toml"), load_rig("rigs/mdm_1to5.toml")
    cfg = HilConfig(
        torque_demand={"delay": 0.5, "slope": 5000.0, "limit": 20000.0},
        adhesion={"mu_static": 0.05},
        filter={"kind": "synchronous"},
        estimator={"inertia": inertia},
        controller={"rig_wheelset_inertia_scaled": j_hil_scaled},
    )
    rigs = VirtualRigSet(
        VirtualRollerRigConfig(wheelset_inertia_scaled=j_rig_scaled), vehicle, rig, cfg.dt, 4
    )
    diagram = HilDiagram(cfg, vehicle, rig, rigs)
    rows = []
    for k in range(round(seconds / cfg.dt)):
        rows.append(diagram.tick(k * cfg.dt))
        rigs.advance((k + 1) * cfg.dt)
    rows = np.array(rows)
    real, filtered = rows[:, 2], rows[:, 4]  # wheelset 1: torque_real_full, torque_filtered_full
    steady = rows[:, 0] >= 3.0
    band = float(np.quantile(np.abs(filtered - real)[steady], 0.95) / np.mean(real[steady]))
    return diagram, band


def test_on_a_rig_with_a_heavier_wheelset_the_identified_inertia_is_the_rigs() -> None:
    vehicle = load_vehicle("vehicles/manchester_wagon.toml")
    phi_t = 5.0**5
    j_nominal = vehicle.wheelset.Iyy / phi_t
    j_rig = 1.08 * j_nominal  # an 8 % heavier wheelset (mass factor 1 + 1.6 std of the campaign)
    robust, band_robust = _run_2d("identified", j_rig)
    assert robust.estimators[0].inertia_full == pytest.approx(j_rig * phi_t, rel=0.01)
    _, band_paper = _run_2d("nominal", j_rig)
    _, band_true_inertia = _run_2d("nominal", j_rig, j_hil_scaled=j_rig)  # the paper's, told the truth
    assert band_robust == pytest.approx(band_true_inertia, rel=0.15), (band_robust, band_true_inertia)
    assert band_robust < 0.5 * band_paper, (band_robust, band_paper)
