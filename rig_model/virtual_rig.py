"""Virtual roller rig: 2D analytic model of a wheelset on its roller (paper section 3.1.5).

Hardware side of the HIL diagram, like the Exudyn rig: :class:`VirtualRigSet` serves one or more
wheelsets behind the same ports (``measure``, ``apply``, ``advance``). It carries the rear bogie
of the vehicle (the paper's virtual second roller rig), or all four wheelsets with the ``2d``
backend, where it also stands in for the MDM rig's imbalance (:func:`synthetic_imbalance`).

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

Measurements (what the real rig measures, :class:`rollerrig.rig_model.sensors.RigMeasurements`): ``w_rm``
= roller angular speed ``w_R`` [rad/s], the roller angle ``theta_R`` (encoder; forward Euler
of ``w_R`` over each sample) and ``T_mis`` [N, **scaled**] = x component of the force the
support exerts on the roller, which for a roller without imbalance equals the contact force
``T`` on the wheel (the convention of :mod:`rollerrig.rig_model.sensors`): positive in traction,
``J_w dw/dt = C - T_mis r``; then the measurement noise of :class:`rollerrig.rig_model.sensors.Sensors`.

Imbalance (2D stand-in, paper 3.1.3): a rig has no bodies, so the rotating force of the MDM
rig's unbalanced wheelset and roller is added to ``T_mis`` as
``w^2 Im(P_w e^{i theta_w}) + w_R^2 Im(P_R e^{-i theta_R})``, each rotor's share locked to its
own angle (``theta_w`` the wheel's, ``theta_R`` the roller's; with equal radii and no creep
``theta_w = -theta_R`` and the sum is ``U w^2 sin(theta_w + phase)``), the phasors ``(P_w, P_R)``
from :func:`synthetic_imbalance`; its full-scale torque is ``phi_T r`` times that force.

Out-of-round wheel and roller (:mod:`rollerrig.rig_model.out_of_round`, ``docs/disturbances.md``): the
radius deviations ``dr_w(psi_w)`` and ``dr_R(psi_R)`` at the contact (``psi_w = theta_w - pi/2``
the wheel's bottom, ``psi_R = theta_R + pi/2`` the roller's top) act in the contact as in 3D:

* the rolling radii become ``r + dr_w`` and ``R + dr_R`` (the slip velocity, the lever arms of
  ``T`` and ``k``);
* the normal approach (eqs. (D3)-(D5) of ``docs/disturbances.md``)
  ``delta = delta_0 + dr_w + dr_R - z`` of a wheelset that moves vertically
  by ``z`` on its primary suspension (the bogie above held: unsprung mass ``m``, the two
  axleboxes' ``k_p``, ``c_p``, scaled): ``m z'' = N - N_0 - k_p z - c_p z'`` with the Hertz
  force of eq. (13) of both wheels ``N = 2 (K delta^1.5 + c delta')``, ``>= 0`` (a flat can
  lift the wheel). ``K = (N_0/2) / delta_0^1.5`` with ``delta_0`` the Hertz approach of one
  wheel at its static load (``rollerrig.rig_model.contact.hertz.penetration_from_force``, curvature sums
  ``A = (1/r + 1/R)/2``, ``B = 1/(2 R_crown)``); the contact resonance ``sqrt(1.5 N_0 /
  (delta_0 m))`` is near 480 Hz, so the vertical motion takes symplectic-Euler sub-steps of at
  most ``0.1 / omega`` within a sample, the rotor angles advancing with the speeds of the
  sample start;
* the saturation ``mu N`` (``mu`` = ``friction``) and the creep coefficient
  ``f (N / N_0)^(2/3)`` (Hertz-Kalker: ``f`` grows with the patch area ``ab``) follow the
  sample's mean normal force; the radii its mean deviations. Round rotors (None): none of
  this runs (the same bits as without the feature).

Discrete-block order: :meth:`VirtualRigSet.measure` returns the measurements of the current
state; the torques of :meth:`VirtualRigSet.apply` are held over the next sample.

Parameters (scaled rig, be explicit): wheel radius ``r`` = vehicle wheel radius / phi_L,
wheelset spin inertia = vehicle ``Iyy / phi_T`` (unless given), roller radius and spin inertia
from :class:`rollerrig.rig_model.config.RigConfig`, normal load per wheelset = full-scale static axle
load / phi_F (the rig's mass-weight offset restores the inertial scaling phi_L^4), creep
coefficient a design value: ``rollerrig.rig_model.contact.hertz`` + ``rollerrig.rig_model.contact.kalker``
for 87 N per wheel, wheel
and roller radii 0.092 m, wheel laterally flat, roller crown 0.06 m (UIC60 head radius 0.3 m / 5),
E = 210 GPa, nu = 0.28 give a = 0.28 mm, b = 0.34 mm and f11 = 3.2e4 N per wheel, so
6.4e4 N per wheelset.

Example::

    >>> from rollerrig.rig_model.config import SensorNoiseConfig, load_rig, load_vehicle
    >>> rigs = VirtualRigSet(VirtualRollerRigConfig(), load_vehicle("vehicles/manchester_wagon.toml"),
    ...                      load_rig("rigs/mdm_1to5.toml"), dt=1e-3, count=2)
    >>> m = rigs.measure()
    >>> m.roller_speed, m.support_force
    ([-150.0, -150.0], [0.0, 0.0])
"""

from __future__ import annotations

import cmath
import math
from collections.abc import Callable, Sequence
from typing import Annotated

from pydantic import Field

from rollerrig.rig_model.base.config import StrictModel
from rollerrig.rig_model.base.rig import RigConfig
from rollerrig.rig_model.base.vehicle import VehicleConfig
from rollerrig.rig_model.config import DevicesConfig, DisturbanceConfig, ImbalanceConfig, SensorNoiseConfig
from rollerrig.rig_model.devices import RigDrives
from rollerrig.rig_model.out_of_round import radius_deviation, roller_contact_angle, wheel_contact_angle
from rollerrig.rig_model.sensors import RigMeasurements, Sensors


class VirtualRollerRigConfig(StrictModel):
    """Parameters of the 2D wheelset-on-roller model (scaled rig, SI).

    ``creep_coefficient_scaled`` f [N per unit creepage, both wheels], ``friction`` mu between
    wheel and roller (high adhesion, dry steel ~0.3), ``axle_load_scaled`` N [N] (None: full
    static axle load / phi_L^4), ``wheelset_inertia_scaled`` J_w [kg m^2] (None: vehicle
    ``Iyy / phi_L^5``), ``initial_omega`` [rad/s] of the wheel (roller ``-initial_omega r/R``),
    ``min_rolling_speed`` v_min [m/s] of the creepage denominator, ``newton_tolerance`` on the
    normalised creep ``f s / (v mu N)`` (dimensionless). Used by out-of-round rotors only (the
    normal contact, module docstring): ``roller_crown_radius_scaled`` [m], the lateral radius of
    the roller band in the Hertz contact (the design value above), and
    ``contact_damping_scaled`` [N s/m] per wheel (``rollerrig.rig_model.contact.DEFAULT_CONTACT_DAMPING``,
    as the 3D contact).
    """

    creep_coefficient_scaled: Annotated[float, Field(gt=0.0)] = 6.4e4
    friction: Annotated[float, Field(gt=0.0, le=1.0)] = 0.3
    axle_load_scaled: Annotated[float, Field(gt=0.0)] | None = None
    wheelset_inertia_scaled: Annotated[float, Field(gt=0.0)] | None = None
    initial_omega: float = 150.0
    min_rolling_speed: Annotated[float, Field(gt=0.0)] = 0.1
    newton_tolerance: Annotated[float, Field(gt=0.0)] = 1e-12
    roller_crown_radius_scaled: Annotated[float, Field(gt=0.0)] = 0.06
    contact_damping_scaled: Annotated[float, Field(ge=0.0)] = 5.0e3


def _static_phasor(imb: ImbalanceConfig) -> complex:
    """Total (static) unbalance ``U_x + i U_z`` [kg m] of one rotor at angle 0."""
    return imb.unbalance_left * cmath.exp(1j * imb.phase_left) + imb.unbalance_right * cmath.exp(
        1j * imb.phase_right
    )


def synthetic_imbalance(d: DisturbanceConfig, wheelset: int = 0) -> tuple[complex, complex]:
    """``(P_w, P_R)`` [kg m]: the phasors of the 2D stand-in for the rig imbalance of MDM
    ``wheelset`` (0 front, 1 rear) and of its roller.

    The 2D rig adds ``w^2 Im(P_w e^{i theta}) + w_R^2 Im(P_R e^{-i theta_R})`` to ``T_mis``
    (``theta`` the wheel angle, ``theta_R`` the roller's; equal radii: ``|P_w + P_R| w^2
    sin(theta + phase)``). The static part ``U = U_x + i U_z`` of a rotor needs the centripetal
    force ``-w^2 U_x(theta)``:
    for the roller (turning by ``-theta``) it is in the support reaction directly
    (``-w^2 (U_x cos theta - U_z sin theta)``, :mod:`rollerrig.rig_model.sensors`); for the wheelset
    (``-w^2 (U_x cos theta + U_z sin theta)``) it is assumed to pass through the contact in
    full. Writing each as ``w^2 Im(P e^{i theta})``: ``P_w = -U_z - i U_x``,
    ``P_R = U_z - i U_x`` (the roller's with ``theta = -theta_R``). Couple parts (opposite
    phases) give no net longitudinal force and are ignored.
    """
    u_w = _static_phasor(d.wheelset_imbalance[wheelset])
    u_r = _static_phasor(d.roller_imbalance[wheelset])
    return complex(-u_w.imag, -u_w.real), complex(u_r.imag, -u_r.real)


class VirtualRollerRig:
    """One scaled wheelset on one roller, coupled by a saturated linear creep force."""

    def __init__(
        self,
        config: VirtualRollerRigConfig,
        vehicle: VehicleConfig,
        rig: RigConfig,
        dt: float,
        imbalance: tuple[complex, complex] = (0j, 0j),
        motor_inertia: float = 0.0,
        out_of_round: tuple[Sequence[float], Sequence[float]] | None = None,
    ) -> None:
        if not dt > 0.0:
            raise ValueError(f"VirtualRollerRig: dt must be > 0, got {dt!r}")
        self.config = config
        self.dt = dt
        self.imbalance = imbalance  # (P_w, P_R) [kg m], synthetic_imbalance
        s = rig.scaling
        self.wheel_radius = vehicle.wheelset.nominal_wheel_radius / s.length
        self.roller_radius = rig.roller.radius
        self.wheel_inertia = config.wheelset_inertia_scaled or vehicle.wheelset.Iyy / s.inertia
        self.roller_inertia = rig.roller.spin_inertia + motor_inertia  # + 0.0: the same bits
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
        self._v_min = config.min_rolling_speed
        self._k = self.wheel_radius**2 / self.wheel_inertia + self.roller_radius**2 / self.roller_inertia
        #: the packed wheel and roller (``rollerrig.rig_model.out_of_round.geometry``); None: both round
        self.out_of_round = out_of_round
        if out_of_round is not None:
            self._normal_contact(vehicle, rig)
        self.reset()

    def _normal_contact(self, vehicle: VehicleConfig, rig: RigConfig) -> None:
        """The vertical wheelset and Hertz contact of out-of-round rotors (module docstring)."""
        from rollerrig.rig_model.contact.hertz import effective_modulus, penetration_from_force

        s, cfg = rig.scaling, self.config
        e_star = effective_modulus(rig.material.youngs_modulus, rig.material.poisson_ratio)
        curvature_a = 0.5 * (1.0 / self.wheel_radius + 1.0 / self.roller_radius)
        curvature_b = 0.5 / cfg.roller_crown_radius_scaled
        per_wheel = 0.5 * self.normal_load
        self.static_approach = penetration_from_force(curvature_a, curvature_b, per_wheel, e_star)
        self.hertz_stiffness = per_wheel / self.static_approach**1.5  # K [N/m^1.5], one wheel
        self.unsprung_mass = vehicle.wheelset.mass / s.mass
        self.suspension_stiffness = 2.0 * vehicle.primary_suspension.kz / s.stiffness
        self.suspension_damping = 2.0 * vehicle.primary_suspension.cz / s.damping
        linear = 3.0 * self.hertz_stiffness * math.sqrt(self.static_approach) + self.suspension_stiffness
        omega = math.sqrt(linear / self.unsprung_mass)  # the contact resonance [rad/s]
        self._substeps = max(1, math.ceil(self.dt * omega / 0.1))

    def reset(self) -> None:
        w0 = self.config.initial_omega
        self._w = w0
        self._w_roller = -w0 * self.wheel_radius / self.roller_radius
        self._angle = 0.0
        self._wheel_angle = 0.0
        self._force = 0.0
        self._z = 0.0  # vertical wheelset displacement from the static contact [m] (out of round)
        self._vz = 0.0
        self._normal = self.normal_load

    @property
    def normal_force(self) -> float:
        """Normal contact force of both wheels [N, scaled], the last sample's mean (round: the
        static ``normal_load``)."""
        return self._normal

    def _vertical(self) -> tuple[float, float, float]:
        """Advance the vertical wheelset over one sample (module docstring); returns the mean
        normal force [N] and the mean wheel and roller radius deviations [m] of the sample."""
        wheel, roller = self.out_of_round
        n, dt = self._substeps, self.dt
        h = dt / n
        w, w_roller = self._w, self._w_roller
        m, k_p, c_p = self.unsprung_mass, self.suspension_stiffness, self.suspension_damping
        k_h, c_h, d0, n0 = (
            self.hertz_stiffness,
            self.config.contact_damping_scaled,
            self.static_approach,
            self.normal_load,
        )
        psi_w, psi_r = wheel_contact_angle(self._wheel_angle), roller_contact_angle(self._angle)
        z, vz = self._z, self._vz
        sum_n = sum_w = sum_r = 0.0
        for j in range(n):
            tau = j * h
            dr_w, d1_w = radius_deviation(wheel, psi_w + w * tau)
            dr_r, d1_r = radius_deviation(roller, psi_r + w_roller * tau)
            delta = d0 + dr_w + dr_r - z
            normal = 0.0
            if delta > 0.0:
                normal = max(2.0 * (k_h * delta**1.5 + c_h * (d1_w * w + d1_r * w_roller - vz)), 0.0)
            vz += h * (normal - n0 - k_p * z - c_p * vz) / m
            z += h * vz
            sum_n += normal
            sum_w += dr_w
            sum_r += dr_r
        self._z, self._vz = z, vz
        return sum_n / n, sum_w / n, sum_r / n

    @property
    def roller_speed(self) -> float:
        """Roller angular speed about +y [rad/s] (< 0 rolling forward)."""
        return self._w_roller

    @property
    def roller_angle(self) -> float:
        """Roller angle about +y [rad], 0 at the start."""
        return self._angle

    @property
    def wheel_speed(self) -> float:
        """Ground-truth wheel speed [rad/s] (the real rig cannot measure it)."""
        return self._w

    @property
    def imbalance_force(self) -> float:
        """The stand-in imbalance force on the support now [N, scaled] (module docstring)."""
        p_wheel, p_roller = self.imbalance
        if not (p_wheel or p_roller):
            return 0.0
        w, w_r = self._w, self._w_roller
        wheel = w * w * (p_wheel * cmath.exp(1j * self._wheel_angle)).imag
        return wheel + w_r * w_r * (p_roller * cmath.exp(-1j * self._angle)).imag

    @property
    def support_force(self) -> float:
        """True ``T_mis`` [N, scaled]: the contact force plus the stand-in imbalance."""
        return self._force + self.imbalance_force

    def advance(self, motor_torque_scaled: float, roller_torque_scaled: float) -> None:
        """One backward-Euler sample with both torques held constant."""
        dt, r, R = self.dt, self.wheel_radius, self.roller_radius
        J_w, J_R = self.wheel_inertia, self.roller_inertia
        w, w_roller = self._w, self._w_roller
        t_sat, f, tol, k = self._t_sat, self._f, self._tol, self._k
        if self.out_of_round is not None:  # the deviated radii and normal force (module docstring)
            normal, dr_w, dr_r = self._vertical()
            self._normal = normal
            r, R = r + dr_w, R + dr_r
            k = r * r / J_w + R * R / J_R
            if not normal > 0.0:  # the wheel off the roller (a flat): no contact force
                self._free(motor_torque_scaled, roller_torque_scaled)
                return
            t_sat = self.config.friction * normal
            f *= (normal / self.normal_load) ** (2.0 / 3.0)
        v = max(0.5 * (abs(w * r) + abs(w_roller * R)), self._v_min)  # rolling speed, frozen
        s_pred = w * r + w_roller * R + dt * (r * motor_torque_scaled / J_w + R * roller_torque_scaled / J_R)
        # normalised creep x = f s / (v mu N): solve x + c g(x) = x_pred, c = dt k f / v, with
        # the SHE cubic g(x) = x - x|x|/3 + x^3/27 (|x| < 3), sign(x) beyond (inlined for speed)
        scale = f / (v * t_sat)
        c = dt * k * f / v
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
            if abs(step) <= tol:
                break
        ax = abs(x)
        g = (1.0 if x > 0.0 else -1.0) if ax >= 3.0 else x * (1.0 - ax / 3.0 + x * x / 27.0)
        force = t_sat * g
        self._angle += dt * w_roller  # encoder angle, with the speed at the sample start
        self._wheel_angle += dt * w
        self._w = w + dt * (motor_torque_scaled - r * force) / J_w
        self._w_roller = w_roller + dt * (roller_torque_scaled - R * force) / J_R
        self._force = force

    def _free(self, motor_torque_scaled: float, roller_torque_scaled: float) -> None:
        """One sample with the wheel off the roller: each rotor under its own torque only."""
        dt = self.dt
        self._angle += dt * self._w_roller
        self._wheel_angle += dt * self._w
        self._w += dt * motor_torque_scaled / self.wheel_inertia
        self._w_roller += dt * roller_torque_scaled / self.roller_inertia
        self._force = 0.0


class VirtualRigSet:
    """Several 2D roller rigs behind the rig ports of the HIL diagram, sampled at ``dt``.

    ``count`` rigs for wheelsets ``first .. first + count - 1`` of the vehicle (noise seeds follow
    the wheelset index); ``imbalances`` the ``(P_w, P_R)`` stand-in of each rig (default none);
    ``out_of_round`` the packed (wheel, roller) of each rig (None or a None entry: round).
    ``measure()`` reads the sensors now, ``apply(roller_torques, motor_torques)`` holds the
    torques [N m, scaled] (zero-order hold), ``advance(t_end, pre_step)`` integrates sample by
    sample to ``t_end``, calling ``pre_step(t)`` at the start of each sample (the HIL tick's
    hook), ``stop()`` ends it early; :attr:`time` is the state time ``k dt``.
    """

    def __init__(
        self,
        config: VirtualRollerRigConfig,
        vehicle: VehicleConfig,
        rig: RigConfig,
        dt: float,
        count: int,
        noise: SensorNoiseConfig | None = None,
        imbalances: Sequence[tuple[complex, complex]] | None = None,
        first: int = 0,
        devices: DevicesConfig | None = None,
        out_of_round: Sequence[tuple[Sequence[float], Sequence[float]] | None] | None = None,
    ) -> None:
        if count < 1:
            raise ValueError(f"VirtualRigSet: needs at least one rig, got count = {count}")
        imbalances = list(imbalances) if imbalances is not None else [(0j, 0j)] * count
        if len(imbalances) != count:
            raise ValueError(f"VirtualRigSet: {len(imbalances)} imbalances for {count} rigs")
        self.dt = dt
        realistic = devices is not None and not devices.ideal
        motor_inertia = devices.roller.motor_inertia if realistic else 0.0
        shapes = list(out_of_round) if out_of_round is not None else [None] * count
        if len(shapes) != count:
            raise ValueError(f"VirtualRigSet: {len(shapes)} out-of-round rotor pairs for {count} rigs")
        self.rigs = [
            VirtualRollerRig(config, vehicle, rig, dt, imb, motor_inertia, shape)
            for imb, shape in zip(imbalances, shapes, strict=True)
        ]
        self.sensors = Sensors(noise or SensorNoiseConfig(), dt, count, first, devices)
        self.drives = RigDrives.of(devices, rig, dt, count)  # None: ideal
        self._n = count
        self.reset()

    def reset(self) -> None:
        for rig in self.rigs:
            rig.reset()
        if self.drives is not None:
            self.drives.reset()
        self.sensors.reset()
        self._roller = [0.0] * self._n
        self._motor = [0.0] * self._n
        self._k = 0
        self._stop = False

    @property
    def time(self) -> float:
        """State time [s]."""
        return self._k * self.dt

    @property
    def radius_ratios(self) -> list[float]:
        """Roller-to-wheel radius ratio ``R / r`` of each rig (``w_wheel = -R / r w_roller`` in
        pure rolling)."""
        return [r.roller_radius / r.wheel_radius for r in self.rigs]

    def measure(self) -> RigMeasurements:
        """Roller speeds and angles and support forces of every rig now (with noise)."""
        return self.sensors.read(
            self.time,
            [r.roller_speed for r in self.rigs],
            [r.roller_angle for r in self.rigs],
            [r.support_force for r in self.rigs],
        )

    def prepared(self) -> bool:
        """Nothing to do ahead of need (:meth:`prepare`)."""
        return self.sensors.prepared

    def prepare(self) -> bool:
        """Work done ahead of need, when the caller has time (a noise block,
        :meth:`rollerrig.rig_model.sensors.Sensors.prepare`); True if something was done."""
        return self.sensors.prepare()

    def apply(self, roller_torques_scaled: Sequence[float], motor_torques_scaled: Sequence[float]) -> None:
        """Hold these roller torques (about +y) and bogie motor torques [N m, scaled]."""
        if len(roller_torques_scaled) != self._n or len(motor_torques_scaled) != self._n:
            raise ValueError(
                f"VirtualRigSet.apply: expected {self._n} roller and motor torques, got "
                f"{len(roller_torques_scaled)} and {len(motor_torques_scaled)}"
            )
        self._roller = [float(u) for u in roller_torques_scaled]
        self._motor = [float(c) for c in motor_torques_scaled]
        if self.drives is not None:  # the torques the drives deliver over the coming sample
            rigs = self.rigs
            self._roller, self._motor = self.drives.step(
                self._roller, self._motor, [r.roller_angle for r in rigs], [r.wheel_speed for r in rigs]
            )

    def advance(self, t_end: float, pre_step: Callable[[float], None] | None = None) -> None:
        """Integrate sample by sample while a whole sample fits before ``t_end`` (+ 1e-9 dt),
        calling ``pre_step(t)`` with the state time before each sample."""
        eps = 1e-9 * self.dt
        self._stop = False
        while (self._k + 1) * self.dt <= t_end + eps and not self._stop:
            if pre_step is not None:
                pre_step(self.time)
            for rig, c, u in zip(self.rigs, self._motor, self._roller, strict=True):
                rig.advance(c, u)
            self._k += 1

    def stop(self) -> None:
        """End a running :meth:`advance` before its next sample (thread-safe)."""
        self._stop = True

    def wheelset_truth(self) -> tuple[list[float], list[float], list[float]]:
        """Ground truth per rig: wheel speeds [rad/s], lateral displacements (NaN: a 2D rig has
        none) and the stand-in imbalance force [N, scaled]."""
        return (
            [r.wheel_speed for r in self.rigs],
            [math.nan] * self._n,
            [r.imbalance_force for r in self.rigs],
        )

    def device_truth(self) -> tuple[list[float], list[float], list[float], list[float]]:
        """What the devices do, per rig, at the state time (call after the tick's ``measure`` and
        ``apply``): the roller and bogie motor torques held over the coming sample [N m, scaled]
        (the drives' delivered torques; ideal devices: the commanded ones), the true roller
        speeds [rad/s] and the measured ones (the tick's ``measure()``: encoder, latency, noise)."""
        return (
            list(self._roller),
            list(self._motor),
            [r.roller_speed for r in self.rigs],
            list(self.measure().roller_speed),
        )
