"""Options of the rig models (hardware layer): the Exudyn model, its solver and the disturbances.

The vehicle (full scale) and the rig (scaled) are base-layer parameter models
(:mod:`rollerrig.rig_model.base.vehicle`, :mod:`rollerrig.rig_model.base.rig`), and the config machinery
(:class:`StrictModel`, :class:`ConfigError`, TOML loading) is :mod:`rollerrig.rig_model.base.config`: import
them from there.
"""

from __future__ import annotations

from pathlib import Path
from typing import Annotated, Any, Literal

from pydantic import Field, model_validator

from rollerrig.rig_model.base.config import (
    NonNegativeFloat,
    PositiveFloat,
    StrictModel,
    read_toml,
    resolve_data_path,
    validate_dict,
)
from rollerrig.rig_model.base.rig import RigConfig, load_rig
from rollerrig.rig_model.base.vehicle import (
    VehicleConfig,
    load_vehicle,
)

__all__ = [
    "BodyFactors",
    "ContactFactors",
    "DevicesConfig",
    "DisturbanceConfig",
    "DriveConfig",
    "ElementFactors",
    "EncoderConfig",
    "ForceSensorConfig",
    "ImbalanceConfig",
    "ModelConfig",
    "OutOfRoundConfig",
    "OutOfRoundSetConfig",
    "ParameterFactorsConfig",
    "RestraintConfig",
    "RollerDriveConfig",
    "RigModelConfig",
    "SensorNoiseConfig",
    "SolverConfig",
    "UncertaintyConfig",
    "load_rig_model",
]


# ---------------------------------------------------------------------------------------------
# Rig model, solver and disturbances (Exudyn model, rig_model/model.py)
# ---------------------------------------------------------------------------------------------


class RestraintConfig(StrictModel):
    """How the rig holds the half carbody (it rests on one bogie only, so the rig must hold it).

    Explicit solvers reject joints, so the restraint is a stiff spring-damper from the half
    carbody's CG to ground in x (reacts the traction force), y (no lateral drift), pitch and yaw
    (the secondary springs of one bogie give no pitch/yaw stiffness). Vertical and roll are left
    to the secondary suspension. Each direction is given as the natural frequency [Hz] of the
    half carbody alone on that spring and a damping ratio; defaults put these modes at 50 Hz,
    above the 10-31.8 Hz band of the imbalance and the < 10 Hz torque content (paper 3.1.3).

    ``traction_rod_stiffness_full`` [N/m, full scale, scaled by phi_L^3]: longitudinal
    bogie-carbody link (traction rod; design value, the Manchester benchmark has none). Without it
    only the soft secondary kx holds the bogie: the traction force would shift the wheels ~25 mm
    (scaled) off the roller tops, where the wheel load's negative geometric stiffness
    (-load / (r_wheel + r_roller)) is of the order of the secondary kx.
    ``traction_rod_damping_full`` [N s/m, full scale]: its bush damping (design value, damping
    ratio ~0.15 of the ~4.5 Hz bogie-on-traction-rod mode; on free rollers the wheelsets can roll
    fore and aft over the rollers, so the creep forces do not damp that mode).
    """

    frequency_x: PositiveFloat = 50.0
    frequency_y: PositiveFloat = 50.0
    frequency_pitch: PositiveFloat = 50.0
    frequency_yaw: PositiveFloat = 50.0
    damping_ratio: NonNegativeFloat = 0.2
    traction_rod_stiffness_full: NonNegativeFloat = 5.0e6
    traction_rod_damping_full: NonNegativeFloat = 5.0e4


class ModelConfig(StrictModel):
    """Options of the scaled-rig multibody model.

    ``weight_offset_factor`` f: every vehicle body gets a constant vertical offset force
    f x (its weight), so the static contact load is (1 + f) x weight. Iwnicki scaling (paper
    3.1.1) scales weight with phi_L^3 but inertial forces with phi_L^4; the scaled weight is
    phi_L times too large compared with the dynamics, so the load similar to the full-scale
    vehicle is weight / phi_L, i.e. f = 1/phi_L - 1 (an upward offset of 0.8 x weight at 1:5).
    ``None`` (default) selects that similar value; 0 keeps the plain scaled weight.
    ``mu``: wheel-roller friction coefficient of the rig (dry steel; degraded adhesion is
    simulated by the HIL wheelset block, not by the rig).
    ``nonlinear_suspension``: add the vehicle's lateral bogie-carbody bump stops (force table)
    as a nonlinear force element. ``contact_damping`` k_v [N s/m] of eq. (13); ``None`` uses
    ``rollerrig.rig_model.contact.DEFAULT_CONTACT_DAMPING``. ``min_rolling_speed`` V_min [m/s, scaled]: the
    floor of the rolling speed in the creepages (low-speed creep regularisation); ``None`` uses
    ``rollerrig.rig_model.contact.DEFAULT_MIN_ROLLING_SPEED`` (4 m/s, argued there).
    ``contact_geometry``: ``"exact"`` scans the wheel grid for the roots of eq (12) at every
    evaluation; ``"tabulated"`` looks them up in a table built at start over the reachable lateral
    offset, yaw and roll and refines them exactly, falling back to the scan outside the table or
    where its roots change (:mod:`rollerrig.rig_model.contact.kernels.tabulated`;
    docs/scenarios.md, "Tabulated contact geometry").
    """

    weight_offset_factor: Annotated[float, Field(gt=-1.0, le=10.0)] | None = None
    mu: Annotated[float, Field(gt=0.0, le=1.0)] = 0.3
    gravity: PositiveFloat = 9.81
    nonlinear_suspension: bool = False
    contact_damping: NonNegativeFloat | None = None
    min_rolling_speed: PositiveFloat | None = None
    contact_geometry: Literal["exact", "tabulated"] = "exact"
    restraint: RestraintConfig = RestraintConfig()


class SolverConfig(StrictModel):
    """Exudyn time integration.

    ``kind``: ``implicit`` generalized-alpha at fixed step (default), ``explicit`` RK44 at fixed
    step, ``variable`` DOPRI5 with step control. ``step`` [s] is the fixed step (the initial and
    maximum step for ``variable``); the stable steps (``docs/architecture.md``): implicit 2e-4, RK44 5e-4,
    DOPRI5 maximum 1e-3. ``spectral_radius`` is generalized-alpha's rho_inf.
    ``loads_jacobian`` adds numerical load Jacobians to Newton (slower; it did not converge
    better here). ``adaptive_step`` (implicit): when Newton fails (e.g. as a contact point jumps
    or a wheel unloads for an instant), Exudyn retries the step with a smaller one, down to
    ``minimum_step``; ``False`` turns such a failure into an error at once.
    ``max_lateral_displacement`` [m] and ``max_speed`` [rad/s] bound the state: crossing them
    stops the run with :class:`rollerrig.rig_model.exudyn_rig.model.RigSimulationError` (divergence guard).
    ``rig_loads``: how the contact and motor loads enter Exudyn with the explicit solvers:
    ``"object"`` one ``ObjectGenericODE2`` whose force user function gives the generalized forces
    of the wheelsets, the bogie and the rollers (one Python call per evaluation), ``"callbacks"``
    seven load user functions. The implicit solver always takes the callbacks: its Newton
    Jacobian would differentiate an object's user function numerically, coordinate by coordinate.
    ``springs``: with that one force object, ``"object"`` computes the linear Cartesian
    spring-dampers (primary, secondary, traction rod) in its compiled kernel as well, by the
    formula of Exudyn's connector (:mod:`rollerrig.rig_model.exudyn_rig.spring_kernel`), which
    saves Exudyn's evaluation of seven connectors; ``"connectors"`` leaves them to Exudyn. The
    rotational spring-dampers and the nonlinear bump stop are always Exudyn's connectors, and so
    are all springs with the implicit solver or ``rig_loads = "callbacks"``.
    """

    kind: Literal["implicit", "explicit", "variable"] = "implicit"
    step: Annotated[float, Field(gt=0.0, le=0.01)] = 2.0e-4
    spectral_radius: Annotated[float, Field(ge=0.0, le=1.0)] = 0.8
    newton_relative_tolerance: PositiveFloat = 1.0e-6
    newton_absolute_tolerance: PositiveFloat = 1.0e-8
    newton_max_iterations: Annotated[int, Field(ge=1, le=100)] = 25
    loads_jacobian: bool = False
    adaptive_step: bool = True
    relative_tolerance: PositiveFloat = 1.0e-6
    absolute_tolerance: PositiveFloat = 1.0e-8
    minimum_step: PositiveFloat = 1.0e-7
    max_lateral_displacement: PositiveFloat = 0.02
    max_speed: PositiveFloat = 400.0
    rig_loads: Literal["object", "callbacks"] = "object"
    springs: Literal["object", "connectors"] = "object"


class ImbalanceConfig(StrictModel):
    """Dynamic imbalance of one rotor (wheelset or roller), paper 3.1.3.

    Two eccentric masses, one in each wheel (or running-band) plane: unbalance U = m e [kg m]
    and angular position ``phase`` [rad] in the rotor frame (0 = +x, pi/2 = +z). Equal phases
    give a static imbalance, opposite phases a couple (products of inertia); the rotating force is
    U omega^2.
    """

    unbalance_left: NonNegativeFloat = 0.0
    phase_left: float = 0.0
    unbalance_right: NonNegativeFloat = 0.0
    phase_right: float = 0.0


class OutOfRoundConfig(StrictModel):
    """Out-of-roundness of one rotor (wheelset: both wheels; roller: both running bands), locked
    to its angle: the radius deviation [m, scaled] of the surface at the angle ``psi`` [rad] of
    the rotor frame (0 = +x, pi/2 = +z, as :class:`ImbalanceConfig`'s phases)::

        dr(psi) = polygon_amplitude cos(polygon_order (psi - polygon_phase))
                + eccentricity cos(psi - eccentricity_phase)
                - flat_depth / 2 (1 - cos(2 pi s / flat_length)),   0 <= s <= flat_length

    ``s`` the arc length [m] from the start of the flat, centred on ``flat_phase`` (zero outside
    the flat): the haversine ("rounded") flat of depth ``flat_depth`` at its centre (Newton &
    Clark 1979; Nielsen & Igeland, J. Sound Vib. 187 (1995) 825-839). The eccentricity is the
    first-order radius of a circle whose centre is ``eccentricity`` [m] off the axis (a polygon
    of order 1); all lengths are scaled rig lengths. The deviation acts in the contact
    (:mod:`rollerrig.rig_model.out_of_round`): it adds to the normal approach and to the rolling radius.
    All zero (default): the rotor is round.
    """

    polygon_order: Annotated[int, Field(ge=1, le=100)] = 1
    polygon_amplitude: Annotated[float, Field(ge=0.0, le=1.0e-3)] = 0.0
    polygon_phase: float = 0.0
    eccentricity: Annotated[float, Field(ge=0.0, le=1.0e-3)] = 0.0
    eccentricity_phase: float = 0.0
    flat_depth: Annotated[float, Field(ge=0.0, le=1.0e-3)] = 0.0
    flat_length: Annotated[float, Field(ge=0.0, le=0.05)] = 0.0
    flat_phase: float = 0.0

    @model_validator(mode="after")
    def _flat_has_a_length(self) -> OutOfRoundConfig:
        if self.flat_depth > 0.0 and self.flat_length <= 0.0:
            raise ValueError(f"flat_depth = {self.flat_depth} m needs a flat_length > 0")
        return self

    @property
    def active(self) -> bool:
        """Any deviation set."""
        return self.polygon_amplitude > 0.0 or self.eccentricity > 0.0 or self.flat_depth > 0.0


class OutOfRoundSetConfig(StrictModel):
    """``[disturbances.out_of_round]``: the :class:`OutOfRoundConfig` of the MDM rig's front and
    rear wheelset (``wheelset``) and roller (``roller``); see ``docs/disturbances.md``."""

    wheelset: tuple[OutOfRoundConfig, OutOfRoundConfig] = (OutOfRoundConfig(), OutOfRoundConfig())
    roller: tuple[OutOfRoundConfig, OutOfRoundConfig] = (OutOfRoundConfig(), OutOfRoundConfig())

    @property
    def active(self) -> bool:
        """Any rotor out of round (else the contact computations skip the feature entirely)."""
        return any(r.active for r in (*self.wheelset, *self.roller))


class BodyFactors(StrictModel):
    """Explicit factors on one body's mass and on its three principal inertias."""

    mass: PositiveFloat = 1.0
    inertia: PositiveFloat = 1.0


class ElementFactors(StrictModel):
    """Explicit factors on one suspension element's stiffness (``kx``, ``ky``, ``kz``) and damping
    (``cx``, ``cy``, ``cz``) per direction; a secondary element's ``kz`` also scales its share of
    the anti-roll stiffness and its ``kx`` its share of the yaw stiffness."""

    kx: PositiveFloat = 1.0
    ky: PositiveFloat = 1.0
    kz: PositiveFloat = 1.0
    cx: PositiveFloat = 1.0
    cy: PositiveFloat = 1.0
    cz: PositiveFloat = 1.0


class ContactFactors(StrictModel):
    """Explicit factors on the wheel-roller contact: the rig material's Young's modulus (the
    Hertz ellipse, hence the Kalker creep coefficients ``G a b C_ij``, and the normal stiffness)
    and the contact's normal damping."""

    youngs_modulus: PositiveFloat = 1.0
    damping: PositiveFloat = 1.0


class ParameterFactorsConfig(StrictModel):
    """Explicit multiplicative factors of the 3D rig's parameters, one by one (a sensitivity
    analysis sets them, :mod:`rollerrig.sensitivity`): per body (the names of
    :data:`rollerrig.rig_model.exudyn_rig.parameters.BODY_NAMES`), per suspension element
    (:data:`~rollerrig.rig_model.exudyn_rig.parameters.ELEMENT_NAMES`) and for the contact. They multiply
    the factors drawn from the seed (all 1: the drawn rig)."""

    half_carbody: BodyFactors = BodyFactors()
    bogie: BodyFactors = BodyFactors()
    wheelset_front: BodyFactors = BodyFactors()
    wheelset_rear: BodyFactors = BodyFactors()
    primary_front_left: ElementFactors = ElementFactors()
    primary_front_right: ElementFactors = ElementFactors()
    primary_rear_left: ElementFactors = ElementFactors()
    primary_rear_right: ElementFactors = ElementFactors()
    secondary_left: ElementFactors = ElementFactors()
    secondary_right: ElementFactors = ElementFactors()
    contact: ContactFactors = ContactFactors()


class UncertaintyConfig(StrictModel):
    """Seeded parameter uncertainty: relative standard deviations of masses, stiffnesses, dampings.

    Each body mass (and its inertias by the same factor), each suspension stiffness and damping
    is multiplied by ``1 + std * n`` with ``n`` standard normal (clipped to +-3) drawn from
    ``numpy.random.default_rng(seed)``, and by the explicit ``factors``
    (:class:`ParameterFactorsConfig`, all 1 by default).
    """

    seed: int = 0
    mass_std: Annotated[float, Field(ge=0.0, le=0.3)] = 0.0
    stiffness_std: Annotated[float, Field(ge=0.0, le=0.3)] = 0.0
    damping_std: Annotated[float, Field(ge=0.0, le=0.3)] = 0.0
    factors: ParameterFactorsConfig = ParameterFactorsConfig()


class SensorNoiseConfig(StrictModel):
    """Measurement noise on the rig sensors (:class:`rollerrig.rig_model.sensors.SensorNoise`, the one
    noise generator of both rigs): seeded band-limited white noise on the roller speed ``w_rm``
    [rad/s] and the support force ``T_mis`` [N, scaled], one independent generator per
    wheelset (seeds ``seed + i``), one sample per HIL sample time. Off unless ``enabled``.

    Default levels (the paper gives none; ``docs/scenarios.md``, "Noise and uncertainty"):
    ``w_rm_rms = 1e-4`` rad/s is the quantisation noise of a roller encoder of 2^24-2^25
    counts per revolution (a sin/cos encoder with interpolation) differenced at 1 kHz,
    ``(2 pi / N) / 1 ms / sqrt(6)`` = 1.5e-4-7.6e-5 rad/s; ``t_mis_rms = 0.01`` N (scaled)
    that of a piezoelectric force sensor in the roller support (threshold of the order of
    0.01 N, 0.1 % of the ~9 N of tangential force at ``mu = 0.05``); ``cutoff_hz = 100`` the
    acquisition's anti-alias filter.
    Together they add about 7 N m rms to the full-scale estimated torque (Scenario 1, 3D)."""

    enabled: bool = False
    w_rm_rms: NonNegativeFloat = 1.0e-4
    t_mis_rms: NonNegativeFloat = 0.01
    cutoff_hz: PositiveFloat = 100.0
    order: Annotated[int, Field(ge=1, le=8)] = 2
    seed: int = 0


class DriveConfig(StrictModel):
    """One motor with its servo drive (:class:`rollerrig.rig_model.devices.Drive`), scaled rig, SI.

    ``bandwidth_hz``: closed-loop bandwidth of the current (torque) loop, a first-order lag
    ``1 / (1 + s / (2 pi f_bw))`` (None: instantaneous). Default 1 kHz: the low end of the
    1-3 kHz current-loop bandwidth of industrial servo drives (a design value, the paper gives
    none). ``dead_time_ticks``: whole HIL periods between the command and the start of its
    response (a delay line); default 1: the setpoint written in a fieldbus cycle takes effect at
    the next cycle's sync (cyclic synchronous torque mode), the sub-period PWM and computation
    delays (~60-100 us) being of the order of the loop's own lag. ``torque_limit_scaled`` [N m]
    (None: unlimited, for the roller drives the rig's ``limits.roller_torque_full / phi_T``),
    ``torque_rate_limit_scaled`` [N m/s] on the setpoint (None: unlimited).
    ``ripple_order`` harmonics per motor revolution and ``ripple_relative`` amplitude (fraction of
    the delivered torque) of the torque ripple locked to the motor angle (commutation harmonics of a
    direct drive, the motor on the roller or wheelset axis); default 6 and 1 % (design values:
    servo-motor datasheets give 1-2 %).
    """

    bandwidth_hz: PositiveFloat | None = 1000.0
    dead_time_ticks: Annotated[int, Field(ge=0, le=100)] = 1
    torque_limit_scaled: PositiveFloat | None = None
    torque_rate_limit_scaled: PositiveFloat | None = None
    ripple_order: Annotated[int, Field(ge=1, le=1000)] = 6
    ripple_relative: Annotated[float, Field(ge=0.0, le=0.5)] = 0.01


class RollerDriveConfig(DriveConfig):
    """A roller drive: a :class:`DriveConfig` and ``motor_inertia`` [kg m^2] of its rotor on the
    roller axis (added to the roller spin inertia). Default 3e-4 kg m^2: the rotor of a servo
    motor of ~3 N m rated torque (the scaled roller torque limit is 20 kN m / 5^5 = 6.4 N m
    peak), a design value; rate limit default 6.4e3 N m/s (the whole scaled range in 1 ms)."""

    motor_inertia: NonNegativeFloat = 3.0e-4
    torque_rate_limit_scaled: PositiveFloat | None = 6.4e3


class EncoderConfig(StrictModel):
    """A roller encoder (:class:`rollerrig.rig_model.sensors.devices.Encoder`): ``counts_per_rev`` N (the
    angle is quantised to ``2 pi / N``; the speed is the difference of two counts over one HIL
    period). Default 2^24: a sin/cos encoder with interpolation, the resolution the default
    speed noise of :class:`SensorNoiseConfig` was argued from. None: an exact encoder (the true
    angle and speed), the neutral device of ``tests/test_devices.py``."""

    counts_per_rev: Annotated[int, Field(ge=4, le=2**32)] | None = 2**24


class ForceSensorConfig(StrictModel):
    """The support load cell and its amplifier (:class:`rollerrig.rig_model.sensors.devices.ForceSensor`):
    ``bandwidth_hz`` of a first-order low-pass (None: infinite) and ``resolution_scaled`` [N] the
    quantisation step (None: none). Defaults 1 kHz (strain-gauge amplifiers: 1-3 kHz) and
    3e-3 N (16 bits over +-100 N, the tangential range of the scaled support), design values."""

    bandwidth_hz: PositiveFloat | None = 1000.0
    resolution_scaled: PositiveFloat | None = 3.0e-3


class DevicesConfig(StrictModel):
    """The rig's drives and sensors as devices (``[devices]``; ``docs/devices.md``).

    ``kind = "ideal"``: a commanded torque acts at once and exactly, the sensors read the exact
    state (plus the noise of :class:`SensorNoiseConfig`): bit for bit the rig without devices.
    ``kind = "realistic"``: the roller and bogie-motor drives (``roller``, ``bogie``), the
    encoders, the load cells and the acquisition latency ``latency_ticks`` (HIL periods between
    the sensor latch and the blocks' read, a delay line; default 0: latched at the cycle start).
    Used by the MDM rig of both backends (not by the 3D backend's virtual rear rig, software).
    """

    kind: Literal["ideal", "realistic"] = "ideal"
    roller: RollerDriveConfig = RollerDriveConfig()
    bogie: DriveConfig = DriveConfig()
    encoder: EncoderConfig = EncoderConfig()
    force_sensor: ForceSensorConfig = ForceSensorConfig()
    latency_ticks: Annotated[int, Field(ge=0, le=100)] = 0

    @property
    def ideal(self) -> bool:
        return self.kind == "ideal"


class DisturbanceConfig(StrictModel):
    """Simulated disturbances of the rig, paper 3.1.3 (all off by default).

    ``bogie_offset_x`` / ``bogie_offset_y`` [m, scaled]: initial longitudinal / lateral offset of
    the bogie with its wheelsets relative to the rollers (``bogie_offset_y`` is ``Gy(t0)``).
    ``out_of_round``: wheel and roller out-of-roundness (polygons, flats, eccentricity) acting in
    the contact (:class:`OutOfRoundSetConfig`).
    """

    bogie_offset_x: Annotated[float, Field(ge=-0.01, le=0.01)] = 0.0
    bogie_offset_y: Annotated[float, Field(ge=-0.01, le=0.01)] = 0.0
    wheelset_imbalance: tuple[ImbalanceConfig, ImbalanceConfig] = (
        ImbalanceConfig(),
        ImbalanceConfig(),
    )
    roller_imbalance: tuple[ImbalanceConfig, ImbalanceConfig] = (
        ImbalanceConfig(),
        ImbalanceConfig(),
    )
    out_of_round: OutOfRoundSetConfig = OutOfRoundSetConfig()
    uncertainty: UncertaintyConfig = UncertaintyConfig()
    noise: SensorNoiseConfig = SensorNoiseConfig()


#: Largest initial wheel spin speed [rad/s] the 3D rig model starts from (scaled rig).
MAX_INITIAL_WHEEL_SPEED = 400.0


class RigModelConfig(StrictModel):
    """Everything :class:`rollerrig.rig_model.exudyn_rig.model.RigModel` needs: vehicle (full scale), rig
    (scaled), model options, solver, disturbances, devices and the initial wheel speed [rad/s] (paper:
    150)."""

    vehicle: VehicleConfig
    rig: RigConfig
    model: ModelConfig = ModelConfig()
    solver: SolverConfig = SolverConfig()
    disturbances: DisturbanceConfig = DisturbanceConfig()
    devices: DevicesConfig = DevicesConfig()
    initial_wheel_speed: Annotated[float, Field(ge=0.0, le=MAX_INITIAL_WHEEL_SPEED)] = 150.0


def load_rig_model(
    vehicle: str | Path = "vehicles/manchester_wagon.toml",
    rig: str | Path = "rigs/mdm_1to5.toml",
    model: str | Path | None = None,
) -> RigModelConfig:
    """Combine the vehicle and rig files; ``model`` optionally names a TOML with the
    ``[model]``, ``[solver]``, ``[disturbances]`` sections and ``initial_wheel_speed``."""
    data: dict[str, Any] = {
        "vehicle": load_vehicle(vehicle).model_dump(),
        "rig": load_rig(rig).model_dump(),
    }
    source = f"{vehicle} + {rig}"
    if model is not None:
        path = resolve_data_path(model)
        data.update(read_toml(path))
        source = str(path)
    return validate_dict(data, RigModelConfig, source)
