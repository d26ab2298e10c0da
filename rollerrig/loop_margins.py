"""Stability margins of the HIL speed loop on a rig, from a linearised loop model (issue 23).

Why here: the margins depend on the scenario's HIL settings (controller, estimator, filter,
adhesion, ``dt``) and on the rig the scenario (or a campaign's draw) builds, so this is
experiment-layer tooling next to :mod:`rollerrig.sweep`; it runs no simulation. Command::

    python -m rollerrig.loop_margins [SWEEP]     # default: uncertainty_montecarlo_robust

prints the gain and phase margins of the nominal rig and of every rig the sweep draws, with
the paper's estimator (``J_w`` nominal) and the robust one (``J_w`` identified).

The model, per wheelset-roller pair, small signals about a steady rolling point (wheel speed
``w0 = hil.initial_omega``, the train at ``V = w0 r``, the motor torque ``C_s`` constant: the
anti-skid's limit is held between its switchings, so ``dC_s = 0``).

Rig (scaled, continuous, states ``w``, ``W`` (roller speed, ``W = -w_rm > 0`` rolling forward),
``x``, ``x'`` (the wheelset fore and aft on its primary suspension, the bogie held by the stiff
traction rod)), the contact force ``T`` linearised with the creep damping ``c = f11 / (r w0)``::

    J_w w'  = -r T                     T = c (r w - R W - x')
    J_R W'  = R T - u                  m x'' = T - k_x x - c_x x'

``J_w``, ``m``, ``k_x``, ``c_x`` of the drawn rig
(:func:`rollerrig.rig_model.exudyn_rig.parameters.rig_parameters`: mass factor on the wheelset's mass and
inertia, stiffness and damping factors of its two primary elements), ``J_R`` the roller's, ``f11`` the 2D
rig's design value (:class:`rollerrig.rig_model.virtual_rig.VirtualRollerRigConfig`, Hertz and Kalker for the
nominal load), scaled as ``N^(2/3)`` with the drawn static load (``f11 ~ G a b``, ``a b ~ N^(2/3)``). The
sensors give ``W`` and ``T_mis = T`` at the sample instants (rigid roller support). Discretised exactly
with the zero-order hold of the drive at ``dt``: ``u`` of tick ``k`` acts from ``t_k`` on and is
seen at ``t_k+1``.

HIL (discrete, the blocks' own transfer functions)::

    w_hat = kappa W,     C~ = phi_T r T + J_hat D(z) w_hat           (estimator, D its differentiator)
    C_hat = F(z) C~                                                   (canceller: uncommanded_transfer)
    w_ws  = G(z) C_hat,  G = (dt / (J g)) / (z - 1 + dt k_a / (J g))  (virtual wheel, implicit Euler)
    u     = kappa (g_C C_hat / phi_T + (J_B / J) k_a w_ws) - (k / eps) (w_ws - w_hat)

``k_a = N r^2 mu'(delta) / V`` the slope of the virtual creep torque (``g = 1 + dt k_a / J`` when
``mu' > 0``, the block's linearly implicit step, else 1), ``g_C = 1 - J_B phi_T / J`` the
controller's gain (:mod:`rollerrig.hil_blocks.controller`), ``k / eps`` the switching term's slope inside
its boundary layer (the largest gain it has: outside the layer the saturated term has a smaller
describing-function gain, so the margins below are the worst case of the sliding term).
``J_hat``: the nominal ``J_w`` (paper) or the rig's true one (the robust estimate, once the
identification has converged; its adaptation is slow, seconds, and is frozen here).

The loop is broken at the roller torque: ``L(z) = -u / u_applied``. The margins are those of
``python-control`` (:func:`control.stability_margins`) on the frequency response of ``L`` up to
the Nyquist frequency, at three points of the micro-slip branch where the anti-skid holds the
wheel (``delta = 0, delta_peak / 2, delta_peak``); the table gives the smallest. ``L`` has no
pole outside the unit circle there (the virtual wheel's pole ``1 - dt k_a / (J g)`` is inside
for ``mu' >= 0``; the rig's rotation is the pole at ``z = 1``), so positive margins mean a
stable loop (Nyquist). In macro-sliding (``mu' < 0``) the virtual wheel itself is unstable
and the anti-skid, not this loop, brings it back: not covered.
"""

from __future__ import annotations

import math
import sys
from dataclasses import dataclass

import control
import numpy as np

from rollerrig.hil_blocks.adhesion import AdhesionLaw
from rollerrig.hil_blocks.controller import Controller
from rollerrig.hil_blocks.estimator import differentiator_coefficients
from rollerrig.hil_blocks.synchronous_canceller import SynchronousCanceller, SynchronousCancellerConfig
from rollerrig.rig_model.config import UncertaintyConfig
from rollerrig.rig_model.exudyn_rig.parameters import RigParameters, rig_parameters
from rollerrig.rig_model.virtual_rig import VirtualRollerRigConfig
from rollerrig.scenario import Scenario, load_scenario
from rollerrig.sweep import load_sweep

#: The uncertainty stds a nominal rig sets to zero
NOMINAL = ("mass", "stiffness", "damping")
#: Frequencies of the loop's response (geometric grid, 0.05 Hz to just below the Nyquist frequency)
N_FREQUENCIES = 1500


@dataclass(frozen=True)
class RigLoop:
    """The rig side of one wheelset-roller pair (scaled): spin inertias [kg m^2], radii [m],
    the wheelset's mass [kg], its primary stiffness and damping fore and aft [N/m, N s/m] and the
    creep coefficient f11 of both wheels [N]."""

    wheel_inertia: float
    roller_inertia: float
    wheel_radius: float
    roller_radius: float
    wheelset_mass: float
    stiffness_x: float
    damping_x: float
    creep_coefficient: float


@dataclass(frozen=True)
class Margins:
    """Gain margin [dB] at the phase crossover [Hz], phase margin [deg] at the gain crossover [Hz]
    (NaN: the smallest of several responses, taken margin by margin)."""

    gain_db: float
    phase_deg: float
    phase_crossover_hz: float
    gain_crossover_hz: float


def _wheelset_load(params: RigParameters, name: str) -> float:
    """Static vertical load of one wheelset on its roller [N]: half of the half carbody and of
    the bogie, plus the wheelset, each with the rig's weight offset (``m g (1 + f)``)."""
    share = 0.5 * (params.bodies["half_carbody"].mass + params.bodies["bogie"].mass)
    return (share + params.bodies[name].mass) * params.gravity * (1.0 + params.weight_offset_factor)


def rig_loop(scenario: Scenario, wheelset: str = "wheelset_front") -> RigLoop:
    """The :class:`RigLoop` of ``wheelset`` on the rig ``scenario`` builds (its drawn factors)."""
    config = scenario.rig_model_config()
    params = rig_parameters(config)
    nominal_config = config.model_copy(deep=True)
    nominal_config.disturbances.uncertainty = UncertaintyConfig()
    nominal = rig_parameters(nominal_config)
    springs = [s for s in params.springs if s.body1 == wheelset]
    load = _wheelset_load(params, wheelset)
    f11 = VirtualRollerRigConfig().creep_coefficient_scaled * (load / _wheelset_load(nominal, wheelset)) ** (
        2.0 / 3.0
    )
    body = params.bodies[wheelset]
    return RigLoop(
        wheel_inertia=float(body.inertia[1]),
        roller_inertia=params.roller_inertia,
        wheel_radius=params.wheel_radius,
        roller_radius=params.roller_radius,
        wheelset_mass=body.mass,
        stiffness_x=float(sum(s.stiffness[0] for s in springs)),
        damping_x=float(sum(s.damping[0] for s in springs)),
        creep_coefficient=f11,
    )


def rig_plant(rig: RigLoop, omega: float, dt: float) -> control.StateSpace:
    """The rig's small-signal model (module docstring), ZOH-discretised at ``dt``: input the
    roller torque ``u`` [N m], outputs the roller speed ``W = -w_rm`` [rad/s] and ``T`` [N]."""
    r, radius = rig.wheel_radius, rig.roller_radius
    c = rig.creep_coefficient / (r * omega)
    jw, jr, m = rig.wheel_inertia, rig.roller_inertia, rig.wheelset_mass
    # states: w, W, x, x'; T = c (r w - R W - x')
    t_row = np.array([c * r, -c * radius, 0.0, -c])
    a = np.vstack(
        [
            -r * t_row / jw,
            radius * t_row / jr,
            [0.0, 0.0, 0.0, 1.0],
            (t_row + np.array([0.0, 0.0, -rig.stiffness_x, -rig.damping_x])) / m,
        ]
    )
    b = np.array([[0.0], [-1.0 / jr], [0.0], [0.0]])
    cm = np.vstack([[0.0, 1.0, 0.0, 0.0], t_row])
    return control.c2d(control.ss(a, b, cm, np.zeros((2, 1))), dt, method="zoh")


def loop_response(
    scenario: Scenario, rig: RigLoop, estimated_inertia_full: float, delta: float, frequency_hz: np.ndarray
) -> np.ndarray:
    """``L(exp(i 2 pi f dt))`` of the loop broken at the roller torque (module docstring)."""
    hil, vehicle = scenario.config.hil, scenario.vehicle
    dt, omega = hil.dt, hil.initial_omega
    z = np.exp(2j * np.pi * frequency_hz * dt)
    plant = rig_plant(rig, omega, dt)
    response = plant(z)  # (2, 1, n)
    roller, force = response[0, 0], response[1, 0]
    controller = Controller(hil.controller, vehicle, scenario.rig, dt)
    kappa, phi_t = controller.radius_ratio, controller.phi_T
    r_full, j_full = controller.wheel_radius_full, controller.J_full
    b, a = differentiator_coefficients(hil.estimator, dt)
    derivative = np.polyval(b, z) / np.polyval(a, z)
    w_hat = kappa * roller
    torque_estimate = phi_t * rig.wheel_radius * force + estimated_inertia_full * derivative * w_hat
    if hil.filter.enabled and isinstance(hil.filter, SynchronousCancellerConfig):
        canceller = SynchronousCanceller(hil.filter, dt, radius_ratios=[kappa])
        torque_estimate = torque_estimate * canceller.uncommanded_transfer(frequency_hz, omega)
    elif hil.filter.enabled:
        raise ValueError("loop_margins: only the synchronous canceller (or no filter) is modelled")
    # virtual wheel: creep torque slope k_a = N r^2 mu' / V at the axle load of the virtual train
    axle_load = vehicle.total_mass * scenario.config.model.gravity / 4.0
    _, slope = AdhesionLaw(hil.adhesion).mu_and_slope(delta)
    k_a = axle_load * r_full * slope / omega
    g = 1.0 + dt * k_a / j_full if slope > 0.0 else 1.0
    wheel = (dt / (j_full * g)) / (z - 1.0 + dt * k_a / (j_full * g))
    omega_ws = wheel * torque_estimate
    cfg = hil.controller
    sliding = cfg.sliding_gain_scaled / cfg.boundary_layer if cfg.boundary_layer > 0.0 else math.inf
    ratio = controller.J_B_scaled / j_full  # J_B / J
    u = kappa * ((1.0 - ratio * phi_t) * torque_estimate / phi_t + ratio * k_a * omega_ws)
    u = u - sliding * (omega_ws - w_hat)
    return -u


def margins_of(response: np.ndarray, frequency_hz: np.ndarray, dt: float) -> Margins:
    """:func:`control.stability_margins` of a sampled loop response (``control.frd``)."""
    frd = control.frd(response, 2 * np.pi * frequency_hz, dt=dt)
    gm, pm, _, wpc, wgc, _ = control.stability_margins(frd)
    gain_db = 20.0 * math.log10(gm) if np.isfinite(gm) and gm > 0 else math.inf
    return Margins(gain_db, float(pm), float(wpc) / (2 * np.pi), float(wgc) / (2 * np.pi))


def rig_margins(scenario: Scenario, estimator: str) -> Margins:
    """The smallest margins over the micro-slip points (module docstring) for ``estimator``
    ``"nominal"`` (J_hat = the vehicle's J_w) or ``"identified"`` (J_hat = the rig's true J_w)."""
    rig = rig_loop(scenario)
    hil = scenario.config.hil
    nominal_inertia = scenario.vehicle.wheelset.Iyy
    j_hat = nominal_inertia if estimator == "nominal" else rig.wheel_inertia * scenario.rig.scaling.inertia
    frequency = np.geomspace(0.05, 0.4999 / hil.dt, N_FREQUENCIES)
    peak = hil.adhesion.delta_peak
    found = [
        margins_of(loop_response(scenario, rig, j_hat, d, frequency), frequency, hil.dt)
        for d in (0.0, 0.5 * peak, peak)
    ]
    worst = min(found, key=lambda m: m.phase_deg)
    return Margins(min(m.gain_db for m in found), worst.phase_deg, math.nan, worst.gain_crossover_hz)


def margins_table(sweep_name: str = "uncertainty_montecarlo_robust") -> list[tuple[str, Margins, Margins]]:
    """Rows ``(label, margins with the paper's estimator, with the robust one)``: the nominal rig
    of the sweep's base scenario, then every drawn rig of the sweep."""
    sweep = load_sweep(sweep_name)
    nominal = load_scenario(sweep.base, [f"disturbances.uncertainty.{k}_std=0" for k in NOMINAL])
    rows = [("nominal", rig_margins(nominal, "nominal"), rig_margins(nominal, "identified"))]
    for run in sweep.runs:
        seed = run.scenario.config.disturbances.uncertainty.seed
        rows.append(
            (f"seed {seed}", rig_margins(run.scenario, "nominal"), rig_margins(run.scenario, "identified"))
        )
    return rows


def main(argv: list[str] | None = None) -> int:
    """Print the margins table of a sweep (module docstring)."""
    args = sys.argv[1:] if argv is None else argv
    name = args[0] if args else "uncertainty_montecarlo_robust"
    rows = margins_table(name)
    print(f"{name}: gain margin [dB] / phase margin [deg] (crossover [Hz]), paper's and robust estimator")
    for label, *pair in rows:
        cells = [
            f"{m.gain_db:5.1f} dB / {m.phase_deg:5.1f} deg ({m.gain_crossover_hz:4.1f} Hz)" for m in pair
        ]
        print(f"  {label:>16}  paper {cells[0]}  robust {cells[1]}")
    drawn = rows[1:]
    for i, which in ((1, "paper"), (2, "robust")):
        gm = min(r[i].gain_db for r in drawn)
        pm = min(r[i].phase_deg for r in drawn)
        print(f"  smallest over the {len(drawn)} drawn rigs, {which}: {gm:.1f} dB, {pm:.1f} deg")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
