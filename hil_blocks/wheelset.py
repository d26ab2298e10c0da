"""Wheelset block of the virtual train: reference wheel speed and tangential force (section 3.2).

Full scale, one wheelset, spin dynamics only::

    J dw/dt = C_hat - T_sim r,     T_sim = mu(delta) N,     delta = eq. (16) from (w, x')

``J`` is the wheelset spin inertia (vehicle ``wheelset.Iyy``); the motor rotor and the
transmission are not modelled (add their inertia reduced to the axle to ``extra_inertia``).
``C_hat`` is the (estimated, filtered) motor torque, ``N`` the axle load from the virtual train,
``x'`` the train speed. The speed is bounded to ``[0, omega_max]`` (200 rad/s, paper 3.2).

Integration: linearly implicit (Rosenbrock-)Euler at ``dt`` with ``f(w) = (C - T(w) r) / J``::

    w_next = w + dt f(w) / (1 - dt f'(w))     if f'(w) < 0  (micro-slip: stiff at low speed)
    w_next = w + dt f(w)                      otherwise     (macro-sliding, physically unstable)

``f'(w) = -r N mu'(delta) d delta/dw / J`` with ``d delta/dw = r / x'`` when ``x' >= r w`` and
``x' r / (r w)^2`` otherwise. The micro-slip branch is stiff: its time constant
``J x' / (r^2 N mu')`` is 22 ms at 69 m/s but 1.7 ms at 5 m/s (Manchester values,
``mu' = 15``), where explicit Euler at 1 ms would be unstable; the implicit correction keeps it
stable at any speed and reduces to explicit Euler for slow dynamics.

Discrete-block order: ``step`` returns ``w_ws`` and ``T_sim`` of the current state (and the
acceleration ``dw/dt`` the inputs produce now), then updates ``w`` -- the reference speed
reacts to ``C_hat`` one tick later. The friction levels come from the virtual rail
(:meth:`WheelsetBlock.set_adhesion`, every tick from :mod:`rollerrig.hil_blocks.rail_adhesion`).

Example::

    >>> from rollerrig.rig_model.base.vehicle import load_vehicle
    >>> from rollerrig.hil_blocks.adhesion import AdhesionConfig
    >>> vehicle = load_vehicle("vehicles/manchester_wagon.toml")
    >>> ws = WheelsetBlock(WheelsetBlockConfig(), AdhesionConfig(), vehicle, 1e-3)
    >>> out = ws.step(WheelsetInput(motor_torque_full=0.0, velocity=69.0, axle_load_full=110e3))
    >>> out.omega, out.tangential_force_full
    (150.0, 0.0)
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Annotated

from pydantic import Field

from rollerrig.hil_blocks.adhesion import AdhesionConfig, AdhesionLaw, adhesion_mu_and_slope
from rollerrig.hil_blocks.block import Floats, MutableFloats, require_positive
from rollerrig.rig_model.base.config import StrictModel
from rollerrig.rig_model.base.vehicle import VehicleConfig


class WheelsetBlockConfig(StrictModel):
    """Wheelset block parameters (full scale, SI).

    ``initial_omega`` [rad/s] (paper: 150), ``omega_max`` [rad/s] (paper: 200),
    ``extra_inertia`` [kg m^2] added to the wheelset spin inertia (motor/transmission, 0 = not
    modelled).
    """

    initial_omega: Annotated[float, Field(ge=0.0)] = 150.0
    omega_max: Annotated[float, Field(gt=0.0)] = 200.0
    extra_inertia: Annotated[float, Field(ge=0.0)] = 0.0


@dataclass(slots=True)
class WheelsetInput:
    motor_torque_full: float  # C_hat [N m], full scale
    velocity: float  # train speed x' [m/s]
    axle_load_full: float  # N [N], full scale


@dataclass(slots=True)
class WheelsetOutput:
    omega: float  # w_ws reference wheel angular speed [rad/s]
    tangential_force_full: float  # T_sim [N], full scale
    omega_dot: float  # dw_ws/dt [rad/s^2] with the current inputs
    relative_sliding: float  # delta, eq. (16)
    mu: float  # adhesion coefficient mu(delta)


def wheelset_step(
    params: Floats,
    law: MutableFloats,
    state: MutableFloats,
    motor_torque_full: float,
    velocity: float,
    axle_load_full: float,
) -> tuple[float, float, float, float, float]:
    """One step of the wheelset block (module docstring) on plain floats and sequences of floats:
    ``params = [r, J, dt, omega_max]`` (:attr:`WheelsetBlock.params`), ``law`` the adhesion
    law's :attr:`rollerrig.hil_blocks.adhesion.AdhesionLaw.params`, ``state = [w]`` (updated in
    place). Returns ``(omega, tangential_force_full, omega_dot, relative_sliding, mu)``. The one
    copy of the maths: :meth:`WheelsetBlock.step_values` and the compiled tick
    (:mod:`rollerrig.compiled_tick`) call it."""
    omega, r, inertia, dt = state[0], params[0], params[1], params[2]
    # eq. (16) as rollerrig.hil_blocks.adhesion.relative_sliding, written out: rolling and ref serve below
    rolling = r * omega
    speed = abs(velocity)
    ref = max(abs(rolling), speed)
    delta = 0.0 if ref == 0.0 else (rolling - velocity) / ref
    mu, mu_slope = adhesion_mu_and_slope(law, delta)
    force = mu * axle_load_full
    omega_dot = (motor_torque_full - force * r) / inertia
    step = dt * omega_dot
    if ref > 0.0 and mu_slope > 0.0:
        ddelta_domega = r / ref if speed >= abs(rolling) else speed * r / (ref * ref)
        jac = -r * axle_load_full * mu_slope * ddelta_domega / inertia  # f'(w) < 0
        step /= 1.0 - dt * jac
    state[0] = min(params[3], max(0.0, omega + step))
    return omega, force, omega_dot, delta, mu


class WheelsetBlock:
    """One wheelset of the virtual train: spin dynamics with the simplified adhesion law."""

    def __init__(
        self,
        config: WheelsetBlockConfig,
        adhesion: AdhesionConfig,
        vehicle: VehicleConfig,
        dt: float,
    ) -> None:
        require_positive("WheelsetBlock", dt=dt)
        self.config = config
        self.dt = dt
        self.law = AdhesionLaw(adhesion)
        self.radius = vehicle.wheelset.nominal_wheel_radius
        self.inertia = vehicle.wheelset.Iyy + config.extra_inertia
        self.params = (self.radius, self.inertia, dt, config.omega_max)
        """``[r, J, dt, omega_max]`` (:func:`wheelset_step`)."""
        self.state = [0.0]
        """``[w]``: the wheel speed [rad/s] of the next step."""
        self.reset()

    def reset(self) -> None:
        self.state[0] = self.config.initial_omega

    def set_adhesion(self, mu_static: float, mu_dynamic: float) -> None:
        """Friction levels of the rail under the wheelset from now on (the virtual rail's
        :class:`rollerrig.hil_blocks.rail_adhesion.RailAdhesion` gives them every tick)."""
        self.law.set_levels(mu_static, mu_dynamic)

    def step(self, u: WheelsetInput) -> WheelsetOutput:
        """Outputs at the current ``w``; then one linearly implicit Euler step, bounded to
        ``[0, w_max]``."""
        return WheelsetOutput(*self.step_values(u.motor_torque_full, u.velocity, u.axle_load_full))

    def step_values(
        self, motor_torque_full: float, velocity: float, axle_load_full: float
    ) -> tuple[float, float, float, float, float]:
        """:meth:`step` on plain floats: the fields of :class:`WheelsetOutput` in order,
        ``(omega, tangential_force_full, omega_dot, relative_sliding, mu)``."""
        return wheelset_step(
            self.params, self.law.params, self.state, motor_torque_full, velocity, axle_load_full
        )
