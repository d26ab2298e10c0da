"""The virtual rail: adhesion and gradient along the line, seen by each wheelset at its position.

One block owns the adhesion state of the line (``DESIGN.md``, "Where the next parts go"): the
wheelset blocks read their available adhesion from it, and it takes back the energy their
contacts dissipate. Full scale, SI; the line coordinate ``s`` [m] is the carbody's position
``x_c`` of :class:`rollerrig.hil_blocks.virtual_train.VirtualTrain` (0 at the start of the run, travel
in +s).

**Wheelset positions.** Wheelset ``i`` (1 leads) runs at ``s_i = x_c + e_i`` with the offsets
of the vehicle geometry (bogie centre distance ``L``, bogie wheelbase ``2a``)::

    e = (L/2 + a, L/2 - a, -L/2 + a, -L/2 - a)

so a patch that starts at ``s_p`` reaches wheelset ``i`` when the carbody is at ``s_p - e_i``.

**Pattern** (EN 15595's test conditions: low adhesion, extremely low adhesion, a sudden change).
The base level of the whole line is ``[hil.adhesion]`` (``mu_static``, ``mu_dynamic``); each
``[[hil.line.patches]]`` entry replaces it on ``[start, end)`` (``end`` omitted: to the end of
the line; a later patch wins where patches overlap). The shape of the creep curve
(``delta_peak``, ``delta_decay``, :mod:`rollerrig.hil_blocks.adhesion`) is the same everywhere.

**Recovery by the dissipated energy** (the cleaning effect of large sliding, Allotta, Meli,
Ridolfi, Rindi, Tribology International 69 (2014) 128-140: the energy dissipated in the contact
removes the contaminant, so trailing wheelsets find a better rail). A documented equivalent of
that model, written on the line instead of in time: the line is cut in cells of length
``cell_length``; every wheelset adds the power its contact dissipates, ``P_i = |T_i (r w_i -
x')|`` [W], to the cell under it. Wheelset ``i`` reads the specific energy ``E`` [J/m] that
the wheelsets ahead of it (``j < i``) left on its cell: the rail ahead of the leading
wheelset is the pattern's, each trailing one finds the rail its predecessors cleaned (the
train runs forward; a wheelset's own energy acts behind it). The contaminant left on a cell
is ``c = exp(-E / E_0)`` (first-order removal, ``dc/dE = -c / E_0``) and its friction levels
move from the pattern's (``mu_p``) towards the clean rail's (``mu_clean``)::

    mu(E) = mu_clean - c (mu_clean - mu_p)       (where mu_p < mu_clean; else mu_p, no change)

for ``mu_static`` and ``mu_dynamic`` alike: monotone non-decreasing in ``E``, ``mu(0) = mu_p``,
``mu(inf) = mu_clean``. ``E_0`` (``energy_scale``) and ``mu_clean`` are design values, not the
paper's fit (docs/braking.md): per unit length a wheelset leaves ``E = |T| |delta|`` (force
times relative sliding), e.g. 3.3 kN x 5 % = 165 J/m at mu 0.03.

**Gradient.** ``[[hil.line.gradient]]`` sections ``[start, end)`` with ``grade`` [-] (rise over
run, > 0 uphill), 0 elsewhere; the train's gravity component is taken at the carbody.

Discrete-block order: :meth:`RailAdhesion.step_values` returns the available adhesion at the
wheelsets' positions of this tick from the energy deposited up to the previous tick, then adds
the powers it is given (those of the previous tick's contacts: a unit delay).

Example::

    >>> from rollerrig.rig_model.base.vehicle import load_vehicle
    >>> rail = RailAdhesion(LineConfig(patches=[AdhesionPatch(start=20.0, mu_static=0.02,
    ...     mu_dynamic=0.016)]), AdhesionConfig(), load_vehicle("vehicles/manchester_wagon.toml"), 1e-3)
    >>> mu_s, mu_d, grade = rail.step_values(10.0, (0.0, 0.0, 0.0, 0.0))
    >>> mu_s   # wheelset 1 at 10 + 10.78 m is on the patch, the others not yet
    [0.02, 0.05, 0.05, 0.05]
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Annotated

import numpy as np
from pydantic import Field, model_validator

from rollerrig.hil_blocks.adhesion import AdhesionConfig
from rollerrig.hil_blocks.block import require_positive
from rollerrig.rig_model.base.config import StrictModel
from rollerrig.rig_model.base.vehicle import N_WHEELSETS, VehicleConfig


class AdhesionPatch(StrictModel):
    """A stretch of line ``[start, end)`` [m] with its own friction levels (``end`` None: to the
    end of the line)."""

    start: float
    end: float | None = None
    mu_static: Annotated[float, Field(gt=0.0, le=1.0)]
    mu_dynamic: Annotated[float, Field(gt=0.0, le=1.0)]

    @model_validator(mode="after")
    def _consistent(self) -> AdhesionPatch:
        if self.end is not None and not self.end > self.start:
            raise ValueError(f"patch end ({self.end}) must be above its start ({self.start})")
        if self.mu_dynamic > self.mu_static:
            raise ValueError(
                f"patch mu_dynamic ({self.mu_dynamic}) must not exceed mu_static ({self.mu_static})"
            )
        return self


class GradientSection(StrictModel):
    """A stretch of line ``[start, end)`` [m] with gradient ``grade`` [-] (> 0 uphill)."""

    start: float
    end: float | None = None
    grade: Annotated[float, Field(ge=-0.1, le=0.1)]

    @model_validator(mode="after")
    def _ordered(self) -> GradientSection:
        if self.end is not None and not self.end > self.start:
            raise ValueError(f"gradient end ({self.end}) must be above its start ({self.start})")
        return self


class RecoveryConfig(StrictModel):
    """Adhesion recovery by the dissipated energy (module docstring).

    Design values: ``energy_scale`` E_0 = 2000 J/m (a wheelset sliding at 10 % on mu 0.02,
    2.2 kN, leaves 220 J/m: the fourth wheelset finds about 30 % of the contaminant gone),
    clean rail ``mu_static_clean`` 0.15 / ``mu_dynamic_clean`` 0.12 (a wet but clean rail, the
    upper end of the "low adhesion" range in docs/braking.md), ``cell_length`` 0.5 m.
    """

    enabled: bool = False
    energy_scale: Annotated[float, Field(gt=0.0)] = 2000.0
    mu_static_clean: Annotated[float, Field(gt=0.0, le=1.0)] = 0.15
    mu_dynamic_clean: Annotated[float, Field(gt=0.0, le=1.0)] = 0.12
    cell_length: Annotated[float, Field(gt=0.0, le=10.0)] = 0.5

    @model_validator(mode="after")
    def _dynamic_not_above_static(self) -> RecoveryConfig:
        if self.mu_dynamic_clean > self.mu_static_clean:
            raise ValueError("mu_dynamic_clean must not exceed mu_static_clean")
        return self


class LineConfig(StrictModel):
    """The line (scenario section ``[hil.line]``): adhesion patches, recovery, gradient and the
    length [m] the recovery cells cover (a train that runs past it stops the run)."""

    patches: list[AdhesionPatch] = []
    recovery: RecoveryConfig = RecoveryConfig()
    gradient: list[GradientSection] = []
    length: Annotated[float, Field(gt=0.0, le=100_000.0)] = 10_000.0

    @model_validator(mode="after")
    def _on_the_line(self) -> LineConfig:
        for kind, sections in (("patches", self.patches), ("gradient", self.gradient)):
            for sec in sections:
                if sec.start >= self.length or (sec.end is not None and sec.end > self.length):
                    raise ValueError(
                        f"{kind} [{sec.start:g}, {sec.end}] m reaches beyond the line's end, "
                        f"length = {self.length:g} m"
                    )
        return self


def wheelset_offsets(vehicle: VehicleConfig) -> tuple[float, float, float, float]:
    """Positions of wheelsets 1..4 relative to the carbody centre [m], ``(L/2 + a, L/2 - a,
    -L/2 + a, -L/2 - a)``."""
    half_l = 0.5 * vehicle.geometry.bogie_centre_distance
    a = 0.5 * vehicle.geometry.bogie_wheelbase
    return (half_l + a, half_l - a, -half_l + a, -half_l - a)


def _section_value(sections: Sequence[GradientSection | AdhesionPatch], s: float) -> int:
    """Index of the last section holding ``s`` (-1: none)."""
    found = -1
    for k, sec in enumerate(sections):
        if s >= sec.start and (sec.end is None or s < sec.end):
            found = k
    return found


def recovered_mu(mu_pattern: float, mu_clean: float, energy_per_length: float, energy_scale: float) -> float:
    """``mu_clean - exp(-E / E_0) (mu_clean - mu_p)`` where ``mu_p < mu_clean``, else ``mu_p``."""
    if mu_pattern >= mu_clean:
        return mu_pattern
    return mu_clean - math.exp(-energy_per_length / energy_scale) * (mu_clean - mu_pattern)


class RailAdhesion:
    """The adhesion state of the line and the gradient (module docstring)."""

    def __init__(
        self, config: LineConfig, adhesion: AdhesionConfig, vehicle: VehicleConfig, dt: float
    ) -> None:
        require_positive("RailAdhesion", dt=dt)
        self.config = config
        self.dt = dt
        self.offsets = wheelset_offsets(vehicle)
        if max(self.offsets) >= config.length:
            raise ValueError(
                f"hil.line.length = {config.length:g} m is shorter than the train: its front wheelset "
                f"starts at s = {max(self.offsets):.1f} m"
            )
        self._adhesion = adhesion
        self._base = (adhesion.mu_static, adhesion.mu_dynamic)
        rec = config.recovery
        self._recovery = rec.enabled
        self._cell = rec.cell_length
        self._origin = min(self.offsets) - 1.0  # the rear wheelset starts behind s = 0
        self._cells = int(math.ceil((config.length - self._origin) / rec.cell_length)) + 1
        self._uniform = not (config.patches or config.gradient or rec.enabled)
        self._offset_range = (min(self.offsets), max(self.offsets))
        self.reset()

    def reset(self) -> None:
        """A fresh line: no energy dissipated anywhere (the base level stays as set)."""
        self._energy = np.zeros((N_WHEELSETS, self._cells))  # J per cell, per wheelset that left it

    def set_mu(self, mu_static: float) -> None:
        """Base level of the line from now on (the dashboard's adhesion control); the dynamic
        friction keeps its ratio to the static one (the one rule,
        :meth:`rollerrig.hil_blocks.adhesion.AdhesionConfig.with_mu_static`). Patches keep their own
        levels."""
        if not 0.0 < mu_static <= 1.0:
            raise ValueError(f"RailAdhesion.set_mu: mu must be in (0, 1], got {mu_static!r}")
        base = self._adhesion.model_copy(update={"mu_static": self._base[0], "mu_dynamic": self._base[1]})
        new = base.with_mu_static(mu_static)
        self._base = (new.mu_static, new.mu_dynamic)

    def _cell_index(self, s: float) -> int:
        k = int((s - self._origin) / self._cell)
        if not 0 <= k < self._cells:
            raise ValueError(
                f"RailAdhesion: a wheelset at s = {s:.1f} m is off the line [0, {self.config.length:g}] m "
                "(hil.line.length)"
            )
        return k

    def pattern(self, s: float) -> tuple[float, float]:
        """``(mu_static, mu_dynamic)`` of the pattern at ``s`` [m] before any recovery."""
        k = _section_value(self.config.patches, s)
        if k < 0:
            return self._base
        p = self.config.patches[k]
        return p.mu_static, p.mu_dynamic

    def grade(self, s: float) -> float:
        """Gradient [-] at ``s`` [m] (0 outside the sections)."""
        k = _section_value(self.config.gradient, s)
        return 0.0 if k < 0 else self.config.gradient[k].grade

    def energy_per_length(self, s: float, wheelsets: int = N_WHEELSETS) -> float:
        """Specific energy [J/m] the first ``wheelsets`` wheelsets dissipated so far on the cell
        at ``s``."""
        return float(self._energy[:wheelsets, self._cell_index(s)].sum()) / self._cell

    def available(self, s: float, wheelset: int = 0) -> tuple[float, float]:
        """``(mu_static, mu_dynamic)`` available at ``s`` [m] now to wheelset ``wheelset``
        (0-based): the pattern, recovered by the energy of the wheelsets ahead of it."""
        mu_s, mu_d = self.pattern(s)
        if not self._recovery or wheelset == 0:
            return mu_s, mu_d
        rec = self.config.recovery
        e = self.energy_per_length(s, wheelset)
        return (
            recovered_mu(mu_s, rec.mu_static_clean, e, rec.energy_scale),
            recovered_mu(mu_d, rec.mu_dynamic_clean, e, rec.energy_scale),
        )

    def step_values(
        self, position: float, dissipated_powers: Sequence[float]
    ) -> tuple[list[float], list[float], float]:
        """``(mu_static_i, mu_dynamic_i, grade)`` at the carbody position ``position`` [m] for
        wheelsets 1..4, then the powers ``P_i`` [W] (>= 0) of the last tick go to their cells."""
        if self._uniform:  # the base level everywhere: the line's ends are the one check
            self._cell_index(position + self._offset_range[0])
            self._cell_index(position + self._offset_range[1])
            return [self._base[0]] * N_WHEELSETS, [self._base[1]] * N_WHEELSETS, 0.0
        mu_s, mu_d = [0.0] * N_WHEELSETS, [0.0] * N_WHEELSETS
        for i, e in enumerate(self.offsets):
            self._cell_index(position + e)  # on the line, or one clear error
            mu_s[i], mu_d[i] = self.available(position + e, i)
        if self._recovery:
            for i, (e, power) in enumerate(zip(self.offsets, dissipated_powers, strict=True)):
                self._energy[i, self._cell_index(position + e)] += abs(power) * self.dt
        return mu_s, mu_d, self.grade(position)
