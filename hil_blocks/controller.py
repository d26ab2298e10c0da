"""Roller controller: linear (model-matching) term plus sliding mode (paper section 3.3).

Paper::

    u_cont = R/r (C_s (1 - J_B/J phi_T) + J_B/J T_sim r),     u_disc = k sign(w_ws - w_hat)

Derivation and the scale of every symbol (what makes the formula dimensionally right).
On the rig (scaled, no slip between wheel and roller, roller angular speed ``-w r_s/R_s``),
with ``u`` the roller torque that *opposes* the roller's rotation::

    J_B dw/dt = C_s - (r/R) u            J_B = J_w + J_R (r_s/R_s)^2   (scaled, about the wheel axis)

and in the virtual train (full scale) ``J dw_ws/dt = C - T_sim r``. Equal angular accelerations
(time and angular speed are not scaled) with ``C_s = C / phi_T`` give::

    u = R/r (C_s (1 - J_B phi_T / J) + (J_B / J) T_sim r)

so: ``C_s`` = motor torque at the **rig (scaled)** [N m]; ``J_B`` = rig wheelset + roller
inertia reduced to the wheel axis, **scaled** [kg m^2]; ``J`` = virtual wheelset spin inertia,
**full scale** [kg m^2]; ``T_sim`` [N] and ``r`` [m] **full scale** (``T_sim r`` a full-scale
torque, times the dimensionless ``J_B/J`` which carries the ``1/phi_T``); ``R/r`` is the
roller/wheel radius ratio (scale free, 1 on the MDM rig). The result ``u`` is the **scaled**
roller torque [N m]. This class takes the motor torque at full scale and divides by
``phi_T`` itself. ``R/r`` is the rig's rolling-radius ratio ``kappa`` (the one the estimator's
``w_hat = -kappa w_rm`` uses; by default the rig file's roller radius over the scaled wheel
radius).

Sign convention of the output: ``roller_torque_scaled`` is the torque on the roller about the
roller's +y axis (axis parallel to the wheelset axis, y = left, x = travel direction, z up).
A wheel rolling forward spins about +y (``w > 0``) and drives the roller the other way
(``w_roller = -w r/R < 0``), so a positive output *brakes* the roller. Hence the switching term
enters with a minus sign in this convention: if the virtual wheel is faster than the rig wheel
(``w_ws > w_hat``) the roller must brake less::

    u = u_cont - k sat((w_ws - w_hat) / eps)         (eps = 0: k sign(w_ws - w_hat))

Limits: ``|u| <= roller_torque_full / phi_T`` (20 kN m / phi_T, paper 3.1.1), and at roller
speed ``|w_roller| >= omega_max`` (200 rad/s) no accelerating torque (``u`` clipped to
``>= 0``, i.e. only braking, for a forward-rolling roller; ``<= 0`` backwards).

Discrete-block order: pure function of the current inputs (direct feedthrough); the torque is
held by the rig over the next sample (zero-order hold, one-tick delay to the next
measurement).

Example::

    >>> from rollerrig.rig_model.base.rig import load_rig
    >>> from rollerrig.rig_model.base.vehicle import load_vehicle
    >>> ctl = Controller(ControllerConfig(), load_vehicle("vehicles/manchester_wagon.toml"),
    ...                  load_rig("rigs/mdm_1to5.toml"), dt=1e-3)
    >>> u = ControllerInput(motor_torque_full=0.0, tangential_force_full=0.0, omega_ws=150.0,
    ...                     omega_hat=150.0, omega_roller=-150.0)
    >>> round(ctl.step(u).roller_torque_scaled, 6)
    0.0
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Annotated

from pydantic import Field

from rollerrig.hil_blocks.block import Floats, require_positive
from rollerrig.rig_model.base.config import StrictModel
from rollerrig.rig_model.base.rig import RigConfig
from rollerrig.rig_model.base.vehicle import VehicleConfig


class ControllerConfig(StrictModel):
    """Controller parameters.

    ``sliding_gain_scaled`` k [N m, scaled], ``boundary_layer`` eps [rad/s] (0 = pure sign),
    ``rig_wheelset_inertia_scaled`` J_w of the rig wheelset [kg m^2] (None: vehicle
    ``wheelset.Iyy / phi_T``), ``virtual_inertia_full`` J [kg m^2] (None: vehicle
    ``wheelset.Iyy``). Defaults are design values: k = 0.5 N m (about 1.6 kN m full scale,
    ~8 % of the torque limit) with a 0.05 rad/s boundary layer.
    """

    sliding_gain_scaled: Annotated[float, Field(ge=0.0)] = 0.5
    boundary_layer: Annotated[float, Field(ge=0.0)] = 0.05
    rig_wheelset_inertia_scaled: Annotated[float, Field(gt=0.0)] | None = None
    virtual_inertia_full: Annotated[float, Field(gt=0.0)] | None = None


@dataclass(slots=True)
class ControllerInput:
    motor_torque_full: float  # C of the linear term [N m], full scale (C_hat or C_s)
    tangential_force_full: float  # T_sim of the wheelset block [N], full scale
    omega_ws: float  # reference wheel speed w_ws [rad/s]
    omega_hat: float  # estimated wheel speed w_hat [rad/s]
    omega_roller: float  # measured roller speed w_rm [rad/s] (speed limit)


@dataclass(slots=True)
class ControllerOutput:
    roller_torque_scaled: float  # u about the roller +y axis [N m], scaled, after limits
    linear_term_scaled: float  # u_cont [N m], scaled
    switching_term_scaled: float  # -k sat(e / eps) [N m], scaled
    speed_error: float  # w_ws - w_hat [rad/s]
    saturated: bool  # a torque or speed limit was active


def controller_linear_term(params: Floats, motor_torque_full: float, tangential_force_full: float) -> float:
    """``u_cont = R/r (C_s (1 - J_B phi_T / J) + J_B / J T_sim r)`` [N m, scaled] from ``C`` (full
    scale, divided by phi_T here) and ``T_sim``; ``params`` as in :func:`controller_step`."""
    c_scaled = motor_torque_full / params[0]
    return params[1] * (c_scaled * params[2] + params[3] * tangential_force_full * params[4])


def controller_step(
    params: Floats,
    motor_torque_full: float,
    tangential_force_full: float,
    omega_ws: float,
    omega_hat: float,
    omega_roller: float,
) -> tuple[float, float, float, float, bool]:
    """The controller (module docstring) on plain floats: ``params = [phi_T, R/r, 1 - J_B phi_T
    / J, J_B / J, r, k, eps, u_max, omega_max]`` (:attr:`Controller.params`). Returns the fields
    of :class:`ControllerOutput`. The one copy of the maths: the class and the compiled tick
    (:mod:`rollerrig.compiled_tick`) call it."""
    u_cont = controller_linear_term(params, motor_torque_full, tangential_force_full)
    error = omega_ws - omega_hat
    boundary_layer = params[6]
    if boundary_layer > 0.0:
        s = max(-1.0, min(1.0, error / boundary_layer))
    else:
        s = float((error > 0.0) - (error < 0.0))
    u_disc = -params[5] * s
    torque = u_cont + u_disc
    lim = params[7]
    u_lim = max(-lim, min(lim, torque))
    omega_max = params[8]
    if omega_roller <= -omega_max:  # forward, at the limit: no accelerating (u < 0)
        u_lim = max(u_lim, 0.0)
    elif omega_roller >= omega_max:
        u_lim = min(u_lim, 0.0)
    return u_lim, u_cont, u_disc, error, u_lim != torque


class Controller:
    """Sliding-mode roller controller for one wheelset-roller pair."""

    def __init__(
        self,
        config: ControllerConfig,
        vehicle: VehicleConfig,
        rig: RigConfig,
        dt: float,
        radius_ratio: float | None = None,
    ) -> None:
        require_positive("Controller", dt=dt)
        if radius_ratio is not None and not radius_ratio > 0.0:
            raise ValueError(f"Controller: radius_ratio must be > 0, got {radius_ratio!r}")
        self.config = config
        self.dt = dt
        scaling = rig.scaling
        self.phi_T = scaling.torque
        self.wheel_radius_full = vehicle.wheelset.nominal_wheel_radius
        r_scaled = self.wheel_radius_full / scaling.length
        self.radius_ratio = radius_ratio or rig.roller.radius / r_scaled  # R / r
        J_w = config.rig_wheelset_inertia_scaled
        if J_w is None:
            J_w = vehicle.wheelset.Iyy / scaling.inertia
        self.J_w_scaled = J_w
        self.J_B_scaled = J_w + rig.roller.spin_inertia / self.radius_ratio**2
        self.J_full = config.virtual_inertia_full or vehicle.wheelset.Iyy
        self.torque_limit_scaled = rig.limits.roller_torque_full / self.phi_T
        self.omega_max = rig.limits.roller_speed
        self._ratio = self.J_B_scaled / self.J_full
        self._c_gain = 1.0 - self._ratio * self.phi_T  # 1 - J_B phi_T / J
        self.params = (
            self.phi_T,
            self.radius_ratio,
            self._c_gain,
            self._ratio,
            self.wheel_radius_full,
            config.sliding_gain_scaled,
            config.boundary_layer,
            self.torque_limit_scaled,
            self.omega_max,
        )
        """The parameters of :func:`controller_step`."""

    def reset(self) -> None:
        """Stateless."""

    def linear_term(self, motor_torque_full: float, tangential_force_full: float) -> float:
        """``u_cont`` [N m, scaled] from ``C`` (full scale, divided by phi_T here) and ``T_sim``."""
        return controller_linear_term(self.params, motor_torque_full, tangential_force_full)

    def step(self, u: ControllerInput) -> ControllerOutput:
        """Roller torque from the motor torque and ``T_sim`` (full scale), the reference and
        estimated wheel speeds and the measured roller speed."""
        values = self.step_values(
            u.motor_torque_full, u.tangential_force_full, u.omega_ws, u.omega_hat, u.omega_roller
        )
        return ControllerOutput(*values)

    def step_values(
        self,
        motor_torque_full: float,
        tangential_force_full: float,
        omega_ws: float,
        omega_hat: float,
        omega_roller: float,
    ) -> tuple[float, float, float, float, bool]:
        """:meth:`step` on plain floats: the fields of :class:`ControllerOutput` in order,
        ``(roller_torque_scaled, linear_term_scaled, switching_term_scaled, speed_error,
        saturated)``."""
        return controller_step(
            self.params, motor_torque_full, tangential_force_full, omega_ws, omega_hat, omega_roller
        )
