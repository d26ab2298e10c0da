"""Simulated disturbances of the scaled rig (paper section 3.1.3).

* Bogie longitudinal offset and lateral offset ``Gy(t0)``: initial displacement of the bogie
  frame and both wheelsets relative to the rollers (applied by :mod:`rollerrig.rig_model.exudyn_rig.model`).
* Dynamic imbalance of each wheelset and each roller: two eccentric masses, one per wheel
  (running-band) plane, each given as unbalance ``U = m e`` [kg m] and angular position. For a
  wheelset (a free rigid body) they become a centre-of-mass offset and products of inertia of
  the body (:func:`wheelset_imbalance_inertia`); the body then feels the rotating force
  ``U omega^2`` and the rotating couple through Exudyn's rigid-body equations. A roller is one
  rotational coordinate on a fixed axis, so its imbalance only adds a gravity torque to its
  equation and an inertial force to its support reaction (:class:`RollerImbalance`), the term
  ``A(t) ~ m r omega^2`` of the paper's ``C_D(t)``.
* Parameter uncertainty: seeded relative perturbations of masses, stiffnesses and dampings
  (:class:`ParameterFactors`).
* Measurement noise: :mod:`rollerrig.rig_model.sensors` (seeded), applied by
  :class:`rollerrig.rig_model.sensors.Sensors`.
* The 2D virtual rig's stand-in for the imbalance: :mod:`rollerrig.rig_model.virtual_rig`.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from rollerrig.rig_model.config import ImbalanceConfig, UncertaintyConfig


def _unbalance_vectors(imbalance: ImbalanceConfig, half_spacing: float) -> np.ndarray:
    """Rows (U_x, y, U_z) [kg m, m, kg m] of the left (+y) and right (-y) eccentric masses."""
    return np.array(
        [
            [
                imbalance.unbalance_left * np.cos(imbalance.phase_left),
                half_spacing,
                imbalance.unbalance_left * np.sin(imbalance.phase_left),
            ],
            [
                imbalance.unbalance_right * np.cos(imbalance.phase_right),
                -half_spacing,
                imbalance.unbalance_right * np.sin(imbalance.phase_right),
            ],
        ]
    )


def wheelset_imbalance_inertia(
    mass: float, inertia_diag: np.ndarray, imbalance: ImbalanceConfig, half_spacing: float
) -> tuple[np.ndarray, np.ndarray]:
    """Centre of mass [m] and 3x3 inertia tensor about the axle centre [kg m^2] of an unbalanced
    wheelset (body frame: y along the axle).

    Each eccentric mass ``m_i`` at ``(e_i cos phi_i, y_i, e_i sin phi_i)`` contributes, to first
    order in ``e``: the COM shift ``U_i / mass`` and the products of inertia
    ``I_xy = -U_i cos(phi_i) y_i``, ``I_yz = -U_i sin(phi_i) y_i`` (second-order terms
    ``m_i e_i^2`` are dropped; the total mass is unchanged). The rotating force is then
    ``|sum U_i| omega^2`` and the rotating couple ``|I_xy, I_yz| omega^2``.
    """
    u = _unbalance_vectors(imbalance, half_spacing)
    com = np.array([u[:, 0].sum(), 0.0, u[:, 2].sum()]) / mass
    ixy = -float(np.sum(u[:, 0] * u[:, 1]))
    iyz = -float(np.sum(u[:, 2] * u[:, 1]))
    tensor = np.diag(np.asarray(inertia_diag, dtype=float))
    tensor[0, 1] = tensor[1, 0] = ixy
    tensor[1, 2] = tensor[2, 1] = iyz
    return com, tensor


@dataclass(frozen=True)
class RollerImbalance:
    """Imbalance of a roller turning about the global y axis by angle ``theta``.

    The eccentric masses rotate with ``Ry(theta)``; with ``u_i(theta)`` their unbalance vectors:
    gravity torque about +y ``tau = g sum U_i,x`` and inertial force of the eccentric masses
    ``sum U_i (-omega^2 u_i + alpha (u_i,z, 0, -u_i,x))`` that the support must supply.
    """

    unbalance: np.ndarray  # rows (U_x, y, U_z) at theta = 0

    @classmethod
    def from_config(cls, imbalance: ImbalanceConfig, band_half_spacing: float) -> RollerImbalance:
        return cls(_unbalance_vectors(imbalance, band_half_spacing))

    def _rotated(self, theta: float) -> tuple[float, float]:
        """Total unbalance vector (U_x, U_z) [kg m] at roller angle ``theta``."""
        c, s = np.cos(theta), np.sin(theta)
        ux = float(self.unbalance[:, 0].sum())
        uz = float(self.unbalance[:, 2].sum())
        return c * ux + s * uz, -s * ux + c * uz

    def gravity_torque(self, theta: float, gravity: float) -> float:
        """Torque about +y [N m] of the eccentric masses' weight."""
        return self._rotated(theta)[0] * gravity

    def inertial_force(self, theta: float, omega: float, alpha: float) -> np.ndarray:
        """Force [N] the support exerts on the eccentric masses to keep them on their circle
        (mass times acceleration), global frame."""
        ux, uz = self._rotated(theta)
        return np.array([-(omega**2) * ux + alpha * uz, 0.0, -(omega**2) * uz - alpha * ux])


#: Directions of a suspension element's stiffness and damping factors.
DIRECTIONS = ("x", "y", "z")


@dataclass(frozen=True)
class ParameterFactors:
    """Multiplicative factors of the parameter uncertainty: drawn from the seed, times the
    explicit factors of the config (:class:`rollerrig.rig_model.config.ParameterFactorsConfig`).

    ``mass`` / ``inertia``: per body name (half_carbody, bogie, wheelset_front, wheelset_rear),
    on the mass and on the three principal inertias; ``stiffness`` / ``damping``: per suspension
    element name and direction (``{"x": fx, "y": fy, "z": fz}``); ``contact``: on the material's
    Young's modulus and on the contact damping.
    """

    mass: dict[str, float]
    inertia: dict[str, float]
    stiffness: dict[str, dict[str, float]]
    damping: dict[str, dict[str, float]]
    contact: dict[str, float]

    @classmethod
    def draw(cls, cfg: UncertaintyConfig, bodies: list[str], elements: list[str]) -> ParameterFactors:
        """Draw the factors ``1 + std * clip(n, -3, 3)`` in a fixed order (bodies, then
        stiffnesses, then dampings), so a seed always gives the same rig: one draw per body (its
        mass and inertias alike) and one per element (every direction alike). Each is then
        multiplied by its explicit factor ``cfg.factors.<name>.<mass|inertia|kx..cz>``."""
        rng = np.random.default_rng(cfg.seed)

        def factors(names: list[str], std: float) -> dict[str, float]:
            n = np.clip(rng.standard_normal(len(names)), -3.0, 3.0)
            return {name: float(1.0 + std * x) for name, x in zip(names, n, strict=True)}

        mass = factors(bodies, cfg.mass_std)
        stiffness = factors(elements, cfg.stiffness_std)
        damping = factors(elements, cfg.damping_std)
        given = cfg.factors

        def body(name: str, what: str) -> float:
            return mass[name] * getattr(getattr(given, name), what)

        def element(drawn: dict[str, float], name: str, letter: str) -> dict[str, float]:
            return {d: drawn[name] * getattr(getattr(given, name), f"{letter}{d}") for d in DIRECTIONS}

        return cls(
            mass={name: body(name, "mass") for name in bodies},
            inertia={name: body(name, "inertia") for name in bodies},
            stiffness={name: element(stiffness, name, "k") for name in elements},
            damping={name: element(damping, name, "c") for name in elements},
            contact={name: getattr(given.contact, name) for name in type(given.contact).model_fields},
        )
