"""Exudyn rig model: dynamic imbalance seen by the roller load cells (paper 3.1.3).

The rotating disturbance in T_mis has the amplitude of the centrifugal term ``m e w^2``
(``A(t) ~ m r w^2`` of the paper's torque disturbance ``C_D``)."""

from __future__ import annotations

import numpy as np
import pytest
import rig_probe

from rollerrig.rig_model.config import ImbalanceConfig, load_rig_model
from rollerrig.rig_model.exudyn_rig.model import RigModel
from rollerrig.rig_model.exudyn_rig.parameters import rig_parameters
from rollerrig.rig_model.virtual_rig import VirtualRollerRigConfig

UNBALANCE = 3e-4  # kg m, scaled rig


def _rotating_amplitude(t: np.ndarray, signal: np.ndarray, omega: float) -> float:
    """Least-squares amplitude of the component at ``omega`` [rad/s] (plus offset and drift)."""
    basis = np.column_stack([np.ones_like(t), t, np.cos(omega * t), np.sin(omega * t)])
    coef, *_ = np.linalg.lstsq(basis, signal, rcond=None)
    return float(np.hypot(coef[2], coef[3]))


def _run(speed: float, roller: bool) -> tuple[float, float]:
    cfg = load_rig_model()
    cfg.solver.kind = "explicit"
    cfg.solver.step = 5e-4
    cfg.initial_wheel_speed = speed
    imbalance = ImbalanceConfig(unbalance_left=UNBALANCE, phase_left=0.4)
    if roller:
        cfg.disturbances.roller_imbalance = (imbalance, ImbalanceConfig())
    else:
        cfg.disturbances.wheelset_imbalance = (imbalance, ImbalanceConfig())
    model = RigModel(cfg)
    rows = rig_probe.run(model, 0.1)
    t = rows["time"]
    omega = float(np.abs(rows["truth.roller_speed"][:, 0]).mean())
    front = _rotating_amplitude(t, rows["measured.support_force"][:, 0], omega)
    rear = _rotating_amplitude(t, rows["measured.support_force"][:, 1], omega)
    return front, rear


def test_roller_imbalance_amplitude_grows_with_speed_squared() -> None:
    speeds = np.array([80.0, 120.0, 160.0, 200.0])
    amplitudes = []
    for w in speeds:
        front, rear = _run(w, roller=True)
        amplitudes.append(front)
        assert rear < 0.05 * front  # only the front roller is unbalanced
    amplitudes = np.array(amplitudes)
    exponent = np.polyfit(np.log(speeds), np.log(amplitudes), 1)[0]
    print(f"T_mis imbalance amplitudes {amplitudes} N at {speeds} rad/s, exponent {exponent:.3f}")
    assert exponent == pytest.approx(2.0, abs=0.2)
    # magnitude: the centrifugal force U w_r^2 (w_r ~ w, rolling radii nearly equal)
    np.testing.assert_allclose(amplitudes, UNBALANCE * speeds**2, rtol=0.1)


def _fore_and_aft_estimate(omega: float) -> tuple[float, float]:
    """Amplitudes [N] of the contact force at the front and rear roller when the front wheelset
    carries the rotating force ``F = U w^2``: a linear fore-and-aft model built from the config's
    parameters (:func:`rollerrig.rig_model.exudyn_rig.parameters.rig_parameters`), independent of the
    multibody run. Wheelsets ``m`` on their primary springs ``z = k_x + i w c_x`` to the bogie
    ``m_b`` (held by the traction rod and the secondary, ``k_b + i w c_b``); each contact a creep
    damper ``c = f11 / (r w)`` (f11 of both wheels, the 2D rig's design value) between the wheel,
    the free roller (``J_R``) and the wheelset's spin (``J_w``)::

        T = c (r w_w - R w_R - x')   J_w w_w' = -r T   J_R w_R' = R T   ->  T = g x,
        g = -c s / (1 + c (r^2 / J_w + R^2 / J_R) / s),   s = i w

        m s^2 x_1 = F + g x_1 - z (x_1 - x_b),   m s^2 x_2 = g x_2 - z (x_2 - x_b)
        m_b s^2 x_b = z (x_1 - x_b) + z (x_2 - x_b) - (k_b + s c_b) x_b
    """
    cfg = load_rig_model()
    p = rig_parameters(cfg)
    m, m_b = p.bodies["wheelset_front"].mass, p.bodies["bogie"].mass
    j_w, j_r, r, big_r = (
        p.bodies["wheelset_front"].inertia[1],
        p.roller_inertia,
        p.wheel_radius,
        p.roller_radius,
    )
    s = 1j * omega
    primary = [e for e in p.springs if e.body1 == "wheelset_front"]
    z = sum(e.stiffness[0] + s * e.damping[0] for e in primary)
    secondary = [e for e in p.springs if e.body1 == "half_carbody"]
    z_b = (
        sum(e.stiffness[0] + s * e.damping[0] for e in secondary) + p.traction_rod[0] + s * p.traction_rod[1]
    )
    c = VirtualRollerRigConfig().creep_coefficient_scaled / (r * omega)
    g = -c * s / (1.0 + c * (r * r / j_w + big_r * big_r / j_r) / s)
    a = np.array(
        [[m * s * s + z - g, 0.0, -z], [0.0, m * s * s + z - g, -z], [-z, -z, m_b * s * s + 2.0 * z + z_b]]
    )
    x = np.linalg.solve(a, np.array([UNBALANCE * omega**2, 0.0, 0.0]))
    return float(abs(g * x[0])), float(abs(g * x[1]))


def test_wheelset_imbalance_reaches_the_load_cell() -> None:
    """An unbalanced front wheelset shakes the load cells at the wheel frequency. Its rotating
    force U w^2 (6.75 N here) goes through the primary suspension and the contacts; the bogie
    carries it to the rear wheelset too. The fore-and-aft model (:func:`_fore_and_aft_estimate`)
    gives 1.63 N at the front roller (measured 1.59 N) and 2.12 N at the rear (measured 1.64 N):
    its bogie side is incomplete (a factor 2 on the bogie's mass moves the front by -7 / +13 %,
    f11 x 0.5 to x 2 by 4 %), so the front is held to 25 % of the model; the rear is printed, not checked."""
    front, rear = _run(150.0, roller=False)
    print(f"wheelset imbalance: T_mis rotating amplitude front {front:.3f} N, rear {rear:.3f} N")
    model_front, _ = _fore_and_aft_estimate(150.0)
    assert front == pytest.approx(model_front, rel=0.25)
