"""Virtual roller rig: 2D analytic model of a wheelset on its roller (paper section 3.1.5).

**Scaled** rig quantities (SI). Per wheelset, two rotational coordinates about the +y axis
(parallel to the axles; x = travel direction, z up): wheel ``w`` (``> 0`` rolling forward)
and roller ``w_R`` (``< 0`` then: the roller turns the other way, ``w_R = -w r/R`` in pure
rolling)::

    J_w w'   = C - r T              C: bogie motor torque on the wheelset (scaled)
    J_R w_R' = u - R T              u: roller motor torque about +y (scaled; > 0 brakes)
    T = T(xi),  xi = (w r + w_R R) / v,   v = max((|w r| + |w_R R|) / 2, v_min)

``T`` is the tangential contact force on the wheel (forward positive, so positive in
traction); the roller receives ``-T``. Creep law: linear Kalker coefficient ``f`` (both wheels
of the wheelset together) saturated to ``mu N`` with the Shen-Hedrick-Elkins cubic (paper
eqs. (14)-(15), ``shared/reference/shen_hedrick_elkins.md``); high adhesion as on the real rig.

Integration: the creep dynamics are stiff (time constant ``v / (f (r^2/J_w + R^2/J_R))``,
about 0.6 ms at the defaults and 13.8 m/s = 150 rad/s), so each sample is one backward-Euler
step: the slip velocity ``s = w r + w_R R`` solves the scalar monotone equation
``s + dt k T(s/v) = s_pred`` (``k = r^2/J_w + R^2/J_R``, ``v`` frozen over the sample), solved
in the normalised creep ``x = f s / (v mu N)`` by Newton iterations from the linear solution
(monotone convergence: the residual is increasing and concave in ``|x|``); then both speeds
follow. The combination ``J_w w - (r/R) J_R w_R`` is advanced exactly by ``dt (C - (r/R) u)``,
so in pure rolling ``J_B dw/dt = C - (r/R) u`` (``J_B = J_w + J_R (r/R)^2``). L-stable for any
``dt``.

Measurements (what the real rig measures): ``w_rm`` = roller angular speed ``w_R`` [rad/s]
and ``T_mis`` [N, **scaled**] = x component of the force the support exerts on the roller,
which for a roller without imbalance equals the contact force ``T`` on the wheel (the
convention of :mod:`rig_model.sensors`): positive in traction, ``J_w dw/dt = C - T_mis r``.

Discrete-block order: ``step`` (or ``measurements`` of :class:`VirtualRollerRigSet`) returns
the measurements of the current state; then the torques are held over one sample.

Parameters (scaled rig, be explicit): wheel radius ``r`` = vehicle wheel radius / phi_L,
wheelset spin inertia = vehicle ``Iyy / phi_T`` (unless given), roller radius and spin inertia
from :class:`rig_model.config.RigConfig`, normal load per wheelset = full-scale static axle
load / phi_F (the rig's mass-weight offset restores the inertial scaling phi_L^4), creep
coefficient a design value: ``rig_model.hertz`` + ``rig_model.kalker`` for 87 N per wheel, wheel
and roller radii 0.092 m, wheel laterally flat, roller crown 0.06 m (UIC60 head radius 0.3 m / 5),
E = 210 GPa, nu = 0.28 give a = 0.28 mm, b = 0.34 mm and f11 = 3.2e4 N per wheel, so
6.4e4 N per wheelset.

Example::

    >>> from rig_model.config import load_rig, load_vehicle
    >>> rig = VirtualRollerRig(VirtualRollerRigConfig(), load_vehicle("vehicles/manchester_wagon.toml"),
    ...                        load_rig("rigs/mdm_1to5.toml"), dt=1e-3)
    >>> out = rig.step(0.0, 0.0)
    >>> out.omega_roller, out.tangential_force_scaled
    (-150.0, 0.0)
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Annotated

from pydantic import Field

from rig_model.config import RigConfig, StrictModel, VehicleConfig


class VirtualRollerRigConfig(StrictModel):
    """Parameters of the 2D wheelset-on-roller model (scaled rig, SI).

    ``creep_coefficient_scaled`` f [N per unit creepage, both wheels], ``friction`` mu between
    wheel and roller (high adhesion, dry steel ~0.3), ``axle_load_scaled`` N [N] (None: full
    static axle load / phi_L^4), ``wheelset_inertia_scaled`` J_w [kg m^2] (None: vehicle
    ``Iyy / phi_L^5``), ``initial_omega`` [rad/s] of the wheel (roller ``-initial_omega r/R``),
    ``min_rolling_speed`` v_min [m/s] of the creepage denominator, ``newton_tolerance`` on the
    normalised creep ``f s / (v mu N)`` (dimensionless).
    """

    creep_coefficient_scaled: Annotated[float, Field(gt=0.0)] = 6.4e4
    friction: Annotated[float, Field(gt=0.0, le=1.0)] = 0.3
    axle_load_scaled: Annotated[float, Field(gt=0.0)] | None = None
    wheelset_inertia_scaled: Annotated[float, Field(gt=0.0)] | None = None
    initial_omega: float = 150.0
    min_rolling_speed: Annotated[float, Field(gt=0.0)] = 0.1
    newton_tolerance: Annotated[float, Field(gt=0.0)] = 1e-12


@dataclass(frozen=True, slots=True)
class RollerRigOutput:
    omega_roller: float  # w_rm, measured roller speed about +y [rad/s] (< 0 rolling forward)
    tangential_force_scaled: float  # T_mis [N], scaled, positive in traction
    omega_wheel: float  # ground truth wheel speed about +y [rad/s] (not measured on the rig)


class VirtualRollerRig:
    """One scaled wheelset on one roller, coupled by a saturated linear creep force."""

    def __init__(
        self, config: VirtualRollerRigConfig, vehicle: VehicleConfig, rig: RigConfig, dt: float
    ) -> None:
        if not dt > 0.0:
            raise ValueError(f"VirtualRollerRig: dt must be > 0, got {dt!r}")
        self.config = config
        self.dt = dt
        s = rig.scaling
        self.wheel_radius = vehicle.wheelset.nominal_wheel_radius / s.length
        self.roller_radius = rig.roller.radius
        self.wheel_inertia = config.wheelset_inertia_scaled or vehicle.wheelset.Iyy / s.inertia
        self.roller_inertia = rig.roller.spin_inertia
        if config.axle_load_scaled is None:
            self.normal_load = vehicle.total_mass * 9.81 / 4.0 / s.force
        else:
            self.normal_load = config.axle_load_scaled
        self.combined_inertia = (
            self.wheel_inertia + self.roller_inertia * (self.wheel_radius / self.roller_radius) ** 2
        )
        self._f = config.creep_coefficient_scaled
        self._t_sat = config.friction * self.normal_load
        self._tol = config.newton_tolerance
        self._k = self.wheel_radius**2 / self.wheel_inertia + self.roller_radius**2 / self.roller_inertia
        self.reset()

    def reset(self) -> None:
        w0 = self.config.initial_omega
        self._w = w0
        self._w_roller = -w0 * self.wheel_radius / self.roller_radius
        self._force = 0.0

    def _rolling_speed(self) -> float:
        v = 0.5 * (abs(self._w * self.wheel_radius) + abs(self._w_roller * self.roller_radius))
        return max(v, self.config.min_rolling_speed)

    def measurements(self) -> RollerRigOutput:
        """Measured roller speed and support force (and ground-truth wheel speed) now."""
        return RollerRigOutput(self._w_roller, self._force, self._w)

    def advance(self, motor_torque_scaled: float, roller_torque_scaled: float) -> None:
        """One backward-Euler sample with both torques held constant."""
        dt, r, R = self.dt, self.wheel_radius, self.roller_radius
        J_w, J_R = self.wheel_inertia, self.roller_inertia
        v = self._rolling_speed()
        s_pred = (
            self._w * r
            + self._w_roller * R
            + dt * (r * motor_torque_scaled / J_w + R * roller_torque_scaled / J_R)
        )
        # normalised creep x = f s / (v mu N): solve x + c g(x) = x_pred, c = dt k f / v, with
        # the SHE cubic g(x) = x - x|x|/3 + x^3/27 (|x| < 3), sign(x) beyond (inlined for speed)
        t_sat = self._t_sat
        scale = self._f / (v * t_sat)
        c = dt * self._k * self._f / v
        x_pred = s_pred * scale
        x = x_pred / (1.0 + c)  # linear (unsaturated) solution; Newton increases |x| from here
        g = x
        for _ in range(50):
            ax = abs(x)
            if ax >= 3.0:
                g, gp = (1.0 if x > 0.0 else -1.0), 0.0
            else:
                g = x * (1.0 - ax / 3.0 + x * x / 27.0)
                gp = (1.0 - ax / 3.0) ** 2
            step = (x + c * g - x_pred) / (1.0 + c * gp)
            x -= step
            if abs(step) <= self._tol:
                break
        ax = abs(x)
        g = (1.0 if x > 0.0 else -1.0) if ax >= 3.0 else x * (1.0 - ax / 3.0 + x * x / 27.0)
        force = t_sat * g
        self._w += dt * (motor_torque_scaled - r * force) / J_w
        self._w_roller += dt * (roller_torque_scaled - R * force) / J_R
        self._force = force

    def step(self, motor_torque_scaled: float, roller_torque_scaled: float) -> RollerRigOutput:
        """Measurements of the current state, then one sample with the given torques [N m]."""
        out = self.measurements()
        self.advance(motor_torque_scaled, roller_torque_scaled)
        return out


class VirtualRollerRigSet:
    """The rig interface of :class:`hil_blocks.loop.HilLoop2D` over several 2D roller rigs.

    ``apply(roller_torques_scaled, motor_torques_scaled)`` stores the torques (held, ZOH),
    ``advance(dt)`` integrates one sample (``dt`` must equal the rigs' sample time),
    ``measurements()`` returns ``(w_rm, t_mis_scaled)`` lists, one entry per wheelset.
    """

    def __init__(self, rigs: list[VirtualRollerRig]) -> None:
        if not rigs:
            raise ValueError("VirtualRollerRigSet: needs at least one rig")
        self.rigs = rigs
        self.reset()

    def reset(self) -> None:
        for rig in self.rigs:
            rig.reset()
        self._roller = [0.0] * len(self.rigs)
        self._motor = [0.0] * len(self.rigs)

    def apply(self, roller_torques_scaled: Sequence[float], motor_torques_scaled: Sequence[float]) -> None:
        if len(roller_torques_scaled) != len(self.rigs) or len(motor_torques_scaled) != len(self.rigs):
            raise ValueError(
                f"VirtualRollerRigSet.apply: expected {len(self.rigs)} roller and motor torques, got "
                f"{len(roller_torques_scaled)} and {len(motor_torques_scaled)}"
            )
        self._roller = [float(u) for u in roller_torques_scaled]
        self._motor = [float(c) for c in motor_torques_scaled]

    def advance(self, dt: float) -> None:
        if abs(dt - self.rigs[0].dt) > 1e-12:
            raise ValueError(
                f"VirtualRollerRigSet.advance: dt = {dt} differs from the rigs' {self.rigs[0].dt}"
            )
        for rig, c, u in zip(self.rigs, self._motor, self._roller, strict=True):
            rig.advance(c, u)

    def measurements(self) -> tuple[list[float], list[float]]:
        return [rig._w_roller for rig in self.rigs], [rig._force for rig in self.rigs]

    def wheel_speeds(self) -> list[float]:
        """Ground-truth wheel speeds [rad/s] (evaluation only; the real rig cannot measure them)."""
        return [rig._w for rig in self.rigs]
