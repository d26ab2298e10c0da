"""Virtual train: 2D longitudinal dynamics and axle-load distribution (paper section 3.2, Fig. 8).

Full scale. Seven longitudinal coordinates ``q = [x_c, x_b1, x_b2, x_w1, x_w2, x_w3, x_w4]``
(carbody, front/rear bogie, wheelsets 1-2 under the front bogie, 3-4 under the rear one;
wheelset 1 leads, travel in +x). Primary suspension: per wheelset two axleboxes in parallel
(``2 kx``, ``2 cx``); secondary: per bogie two sides (``2 kx``, ``2 cx``)::

    M q'' + C q' + K q = B T + m a_ext,     T = [T_1 .. T_4] tangential (traction) forces at the rails

with the running resistance and the gradient as one acceleration ``a_ext`` of every body
(a force proportional to each mass: the gravity component is, and the resistance of the
vehicle is shared the same way so that it loads no suspension)::

    a_ext = -R(x_c') / m_total - g grade / sqrt(1 + grade^2)
    R(v)  = (A + B v + C v^2) min(1, v / v_stop)         (v >= 0; Davis law)

The Davis coefficients (``[hil.train.resistance]``) default to W. J. Davis, "The tractive
resistance of electric locomotives and cars", General Electric Review 29 (1926), for a trailing
passenger car, ``R [lbf/ton] = 1.3 + 29/w + 0.045 V + 0.00034 A_f V^2 / (w n)`` (short tons,
mph, ft^2), evaluated for this 44.5 t vehicle (49.0 short tons, n = 4 axles, w = 12.3 t per
axle, frontal area A_f = 10 m^2): A = 799 N, B = 22.0 N s/m, C = 0.81 N s^2/m^2 (6.2 kN at
69 m/s: 0.14 m/s^2). Davis fitted speeds below about 120 km/h; above it is an extrapolation.
The factor ``min(1, v / v_stop)`` (``v_stop`` 0.01 m/s) lets the resistance vanish at
standstill instead of pushing the train backwards. ``grade`` is the line's
(:mod:`rollerrig.hil_blocks.rail_adhesion`, > 0 uphill).

The linear system is discretised exactly at construction (zero-order hold on ``T``, matrix
exponential of the augmented matrix): stable for any ``dt`` although the wheelset-bogie modes
are stiff (186 and 287 rad/s, 30 and 46 Hz, at Manchester values; the secondary modes are at
7-8 rad/s). Zero-order hold means ``T`` is held constant over one sample.

Axle loads (quasi-static pitch equilibrium, d'Alembert inertia forces at the CG heights, no
pitch/bounce dynamics, wheelset spin inertia neglected in the pitch balance):

* carbody on its two secondary suspensions (height ``h_s``, bogie centres ``+-L/2``)::

      Z_1 + Z_2 = m_c g,   Z_1 - Z_2 = -2 (h_c - h_s) m_c x_c'' / L

* bogie ``j`` with its two wheelsets (half wheelbase ``a``), ``S_j`` the secondary longitudinal
  force it exerts on the carbody::

      N_f + N_r = Z_j + (m_b + 2 m_w) g
      N_f - N_r = -(h_s S_j + h_b m_b x_bj'' + h_w m_w (x_wf'' + x_wr'')) / a

Summed over the vehicle this gives ``sum N_i = m_total g`` and
``sum x_i N_i = -sum_k m_k h_k x_k''`` (the pitch moment of the inertia forces at the CG
heights, which the tractive forces at rail level produce). Under traction the front axles of
each bogie and the front bogie unload.

Discrete-block order: ``step(T)`` returns the outputs at the current state with the input ``T``
(the wheelset accelerations, hence the axle loads, have direct feedthrough from ``T``), then
advances the state by one sample. Positions and velocities returned are those *before* the
update: the state reacts to ``T`` one tick later.

Example::

    >>> from rollerrig.rig_model.base.vehicle import load_vehicle
    >>> train = VirtualTrain(VirtualTrainConfig(), load_vehicle("vehicles/manchester_wagon.toml"), 1e-3)
    >>> out = train.step(TrainInput(tangential_forces_full=(0.0, 0.0, 0.0, 0.0)))
    >>> round(out.velocity, 2), round(sum(out.axle_loads) / 9.81)
    (69.0, 44482)
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Annotated

import numpy as np
from pydantic import Field
from scipy.linalg import expm

from rollerrig.hil_blocks.block import Floats, require_positive
from rollerrig.rig_model.base.config import StrictModel
from rollerrig.rig_model.base.vehicle import N_WHEELSETS, VehicleConfig

_CARBODY, _BOGIE1, _BOGIE2 = 0, 1, 2
_WHEELSETS = (3, 4, 5, 6)
_BOGIE_OF_WHEELSET = (_BOGIE1, _BOGIE1, _BOGIE2, _BOGIE2)


def davis_force(resistance: Floats, velocity: float) -> float:
    """``R(v) = (A + B v + C v^2) min(1, v / v_stop)`` [N] (>= 0, opposing the motion; 0 at
    standstill and when disabled); ``resistance = [enabled, A, B, C, v_stop]``
    (:meth:`DavisConfig.params`)."""
    if resistance[0] == 0.0 or velocity <= 0.0:
        return 0.0
    a, b, c, v_stop = float(resistance[1]), float(resistance[2]), float(resistance[3]), float(resistance[4])
    return (a + velocity * (b + c * velocity)) * min(1.0, velocity / v_stop)


class DavisConfig(StrictModel):
    """Running resistance ``A + B v + C v^2`` of the vehicle [N, N s/m, N s^2/m^2] (module
    docstring for the source); ``enabled = false`` removes it."""

    enabled: bool = True
    a: Annotated[float, Field(ge=0.0)] = 799.0
    b: Annotated[float, Field(ge=0.0)] = 22.0
    c: Annotated[float, Field(ge=0.0)] = 0.81
    v_stop: Annotated[float, Field(gt=0.0)] = 0.01

    def params(self) -> tuple[float, float, float, float, float]:
        """``(enabled, A, B, C, v_stop)``, the parameters :func:`davis_force` takes."""
        return float(self.enabled), self.a, self.b, self.c, self.v_stop

    def force(self, velocity: float) -> float:
        """``R(v)`` [N] (>= 0, opposing the motion; 0 at standstill and when disabled)."""
        return davis_force(self.params(), velocity)


class VirtualTrainConfig(StrictModel):
    """Initial condition and gravity of the virtual train (full scale, SI).

    ``initial_velocity``: common initial speed of all bodies [m/s]; default
    ``150 rad/s * 0.46 m = 69 m/s`` (the paper's ``w_init = 150 rad/s``).
    """

    initial_velocity: Annotated[float, Field(ge=0.0)] = 69.0
    gravity: Annotated[float, Field(gt=0.0)] = 9.81
    resistance: DavisConfig = DavisConfig()


@dataclass(slots=True)
class TrainInput:
    tangential_forces_full: Sequence[float]  # T_hat_1..4 at the rails [N], full scale
    grade: float = 0.0  # gradient of the line at the train [-] (> 0 uphill)


@dataclass(slots=True)
class VirtualTrainOutput:
    position: float  # carbody x [m]
    velocity: float  # carbody x' [m/s]
    acceleration: float  # carbody x'' [m/s^2]
    axle_loads: tuple[float, float, float, float]  # N_1..N_4 [N], full scale
    wheelset_velocities: tuple[float, float, float, float]  # x_wi' [m/s]
    wheelset_accelerations: tuple[float, float, float, float]  # x_wi'' [m/s^2]
    external_force: float  # -R(x_c') - m g grade / sqrt(1 + grade^2) [N], full scale


def train_step(
    tick_matrix: np.ndarray,
    zf: np.ndarray,
    outputs: np.ndarray,
    params: Floats,
    tangential_forces_full: Floats,
    grade: float,
) -> float:
    """One step of the train (module docstring) on arrays: ``zf = [z; T; a_ext; 1]`` (the state
    ``z = [q, q']``, updated in place), ``outputs`` receives ``[y; z_next]`` of
    ``tick_matrix @ zf`` (``y``: ``x_c, x_c', x_c'', N_1..4, x_w'_1..4, x_w''_1..4``), ``params =
    [n, m_total, g, enabled, A, B, C, v_stop]`` (:attr:`VirtualTrain.params`, the last five the
    running resistance, :func:`davis_force`). Returns the external force [N]. The one copy of
    the maths: :meth:`VirtualTrain.step_values` and the compiled tick
    (:mod:`rollerrig.compiled_tick`) call it."""
    n = int(params[0])
    mass, g = float(params[1]), float(params[2])
    zf[2 * n : 2 * n + N_WHEELSETS] = tangential_forces_full
    speed = float(zf[n + _CARBODY])
    external = -davis_force(params[3:], speed) - mass * g * grade / math.sqrt(1.0 + grade * grade)
    zf[2 * n + N_WHEELSETS] = external / mass
    np.dot(tick_matrix, zf, outputs)
    zf[: 2 * n] = outputs[outputs.shape[0] - 2 * n :]
    return external


def total_mass(vehicle: VehicleConfig) -> float:
    """Translating mass of the vehicle [kg]: carbody, two bogies, four wheelsets."""
    return vehicle.carbody.mass + 2.0 * vehicle.bogie.mass + N_WHEELSETS * vehicle.wheelset.mass


class VirtualTrain:
    """2D longitudinal train (carbody, 2 bogies, 4 wheelsets) driven by 4 tangential forces."""

    def __init__(self, config: VirtualTrainConfig, vehicle: VehicleConfig, dt: float) -> None:
        require_positive("VirtualTrain", dt=dt)
        self.config = config
        self.vehicle = vehicle
        self.dt = dt
        m_c, m_b, m_w = vehicle.carbody.mass, vehicle.bogie.mass, vehicle.wheelset.mass
        self.masses = np.array([m_c, m_b, m_b, m_w, m_w, m_w, m_w])
        self.total_mass = float(self.masses.sum())
        k_p = 2.0 * vehicle.primary_suspension.kx
        c_p = 2.0 * vehicle.primary_suspension.cx
        k_s = 2.0 * vehicle.secondary_suspension.kx
        c_s = 2.0 * vehicle.secondary_suspension.cx
        links = [(_BOGIE1, _CARBODY, k_s, c_s), (_BOGIE2, _CARBODY, k_s, c_s)]
        links += [(w, b, k_p, c_p) for w, b in zip(_WHEELSETS, _BOGIE_OF_WHEELSET, strict=True)]
        n = len(self.masses)
        K = np.zeros((n, n))
        C = np.zeros((n, n))
        for i, j, k, c in links:
            for mat, val in ((K, k), (C, c)):
                mat[i, i] += val
                mat[j, j] += val
                mat[i, j] -= val
                mat[j, i] -= val
        n_in = N_WHEELSETS + 1  # T_1..T_4 and a_ext
        B = np.zeros((n, n_in))
        for col, row in enumerate(_WHEELSETS):
            B[row, col] = 1.0
        B[:, N_WHEELSETS] = self.masses  # m a_ext on every body
        m_inv = np.diag(1.0 / self.masses)
        # continuous state z = [q, q'], z' = A z + Bz T; accelerations q'' = A_acc z + B_acc T
        A_acc = np.hstack([-m_inv @ K, -m_inv @ C])
        B_acc = m_inv @ B
        A = np.block([[np.zeros((n, n)), np.eye(n)], [A_acc]])
        Bz = np.vstack([np.zeros((n, n_in)), B_acc])
        aug = np.zeros((2 * n + n_in, 2 * n + n_in))
        aug[: 2 * n, : 2 * n] = A * dt
        aug[: 2 * n, 2 * n :] = Bz * dt
        phi = expm(aug)
        self._Ad = phi[: 2 * n, : 2 * n]
        self._Bd = phi[: 2 * n, 2 * n :]
        self._A_acc = A_acc
        self._B_acc = B_acc
        # secondary longitudinal force on the carbody from bogie j: S_j = k_s dx + c_s dv
        S_rows = np.zeros((2, 2 * n))
        for row, b in enumerate((_BOGIE1, _BOGIE2)):
            S_rows[row, [b, _CARBODY, n + b, n + _CARBODY]] = [k_s, -k_s, c_s, -c_s]
        # axle loads N = N_static + G_acc q'' + G_S S (linear): build G from the docstring formulas
        geo = vehicle.geometry
        h_c, h_b = vehicle.carbody.cg_height, vehicle.bogie.cg_height
        h_w, h_s = vehicle.wheelset.cg_height, geo.secondary_attachment_height
        L, a = geo.bogie_centre_distance, 0.5 * geo.bogie_wheelbase
        g = config.gravity
        G_acc = np.zeros((N_WHEELSETS, n))
        G_S = np.zeros((N_WHEELSETS, 2))
        n_static = np.full(N_WHEELSETS, 0.25 * self.total_mass * g)
        for j, b in enumerate((_BOGIE1, _BOGIE2)):
            z_sign = 1.0 if j == 0 else -1.0  # Z_1 = m_c g/2 - ..., Z_2 = m_c g/2 + ...
            front, rear = 2 * j, 2 * j + 1
            for ws, sign in ((front, 1.0), (rear, -1.0)):
                # half of Z_j (shared by both axles of the bogie)
                G_acc[ws, _CARBODY] += -z_sign * 0.5 * (h_c - h_s) * m_c / L
                # +- half of (N_f - N_r)
                G_S[ws, j] += -sign * 0.5 * h_s / a
                G_acc[ws, b] += -sign * 0.5 * h_b * m_b / a
                G_acc[ws, _WHEELSETS[front]] += -sign * 0.5 * h_w * m_w / a
                G_acc[ws, _WHEELSETS[rear]] += -sign * 0.5 * h_w * m_w / a
        # outputs y = Cy z + Dy T (+ offsets), rows: x_c, x_c', x_c'', N_1..4, x_w', x_w''
        ws_idx = list(_WHEELSETS)
        self._Cy = np.vstack(
            [
                np.eye(2 * n)[[_CARBODY, n + _CARBODY]],
                A_acc[[_CARBODY]],
                G_acc @ A_acc + G_S @ S_rows,
                np.eye(2 * n)[[n + i for i in ws_idx]],
                A_acc[ws_idx],
            ]
        )
        self._Dy = np.vstack(
            [np.zeros((2, n_in)), B_acc[[_CARBODY]], G_acc @ B_acc]
            + [np.zeros((N_WHEELSETS, n_in)), B_acc[ws_idx]]
        )
        y0 = np.zeros(self._Cy.shape[0])
        y0[3:7] = n_static
        # one matrix for the whole tick, with a constant 1 appended to the input:
        # [y; z_next] = [[Cy, Dy, y0], [Ad, Bd, 0]] @ [z; T; a_ext; 1]
        n_out = self._Cy.shape[0]
        self._tick_matrix = np.block(
            [[self._Cy, self._Dy, y0[:, None]], [self._Ad, self._Bd, np.zeros((2 * n, 1))]]
        )
        self._n = n
        self._n_out = n_out
        self.params = (n, self.total_mass, g, *config.resistance.params())
        """The parameters of :func:`train_step`."""
        self._zf = np.zeros(2 * n + n_in + 1)
        self._buf = np.zeros(n_out + 2 * n)
        # views of the state z in [z; T; a_ext; 1] and of the outputs y in [y; z_next], made once
        self._z, self._outputs = self._zf[: 2 * n], self._buf[:n_out]
        self.reset()

    def reset(self) -> None:
        """All bodies at their nominal positions, common speed ``initial_velocity``."""
        self._zf[:] = 0.0
        self._zf[self._n : 2 * self._n] = self.config.initial_velocity
        self._zf[-1] = 1.0

    @property
    def position(self) -> float:
        """Carbody position of the current state [m] (the line coordinate)."""
        return float(self._z[_CARBODY])

    @property
    def state(self) -> np.ndarray:
        """Copy of ``[q, q']`` (positions from the initial nominal ones [m], velocities [m/s])."""
        return self._z.copy()

    def step(self, u: TrainInput) -> VirtualTrainOutput:
        """Outputs at the current state with forces ``T_1..T_4`` [N], then advance by ``dt``."""
        position, velocity, acceleration, loads, ws_velocities, ws_accelerations, external = self.step_values(
            u.tangential_forces_full, u.grade
        )
        return VirtualTrainOutput(
            position=position,
            velocity=velocity,
            acceleration=acceleration,
            axle_loads=tuple(loads),
            wheelset_velocities=tuple(ws_velocities),
            wheelset_accelerations=tuple(ws_accelerations),
            external_force=external,
        )

    def step_values(
        self, tangential_forces_full: Sequence[float], grade: float = 0.0
    ) -> tuple[float, float, float, list[float], list[float], list[float], float]:
        """:meth:`step` on plain floats: the fields of :class:`VirtualTrainOutput` in order,
        ``(position, velocity, acceleration, axle_loads, wheelset_velocities,
        wheelset_accelerations, external_force)``, the loads and wheelset values as lists of 4.
        The running resistance is taken at the carbody speed of the current state (held over
        the sample like ``T``)."""
        forces = tangential_forces_full
        if len(forces) != N_WHEELSETS:
            raise ValueError(f"VirtualTrain.step: expected 4 tangential forces, got {len(forces)}")
        external = train_step(self._tick_matrix, self._zf, self._buf, self.params, forces, grade)
        y = self._outputs.tolist()
        return y[0], y[1], y[2], y[3:7], y[7:11], y[11:15], external
