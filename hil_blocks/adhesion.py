"""Simplified wheel/rail adhesion law of the virtual train (paper section 3.2, eq. (16)).

Relative sliding, eq. (16)::

    delta = (r w - x') / max(|r w|, |x'|)     if max(|r w|, |x'|) != 0
    delta = 0                                 if r w = x' = 0

Adhesion coefficient ``mu(delta)`` (odd in ``delta``: positive in traction, negative in braking).
Model: a *piecewise creep curve* -- the Johnson-Vermeulen cubic saturation that
Shen-Hedrick-Elkins apply to Kalker's linear law (``shared/reference/shen_hedrick_elkins.md``
section 1) for micro-slip, followed by a Polach-type exponential fall from the static (peak)
to the dynamic friction (Polach, Wear 258 (2005) 992-1000, ``mu = mu0 [(1 - A) e^(-B w) + A]``;
reference section 2), written here in the relative sliding ``delta`` instead of the slip
velocity, as the paper's adhesion function is defined on ``0 <= delta <= 1`` (its [1],
Malvezzi et al., uses static and dynamic friction coefficients the same way)::

    u = |delta| / delta_peak
    mu = mu_static * (1 - (1 - u)^3)                                         u <= 1 (micro-slip)
    mu = mu_dynamic + (mu_static - mu_dynamic) exp(-(|delta| - delta_peak) / delta_decay)
                                                                              u > 1 (macro-sliding)

``mu(0) = 0``, initial slope ``3 mu_static / delta_peak``, peak ``mu_static`` at
``delta_peak`` (continuous, zero slope from the left), ``mu -> mu_dynamic`` for large sliding.

Example::

    >>> law = AdhesionLaw(AdhesionConfig())
    >>> round(law.mu(law.relative_sliding(70.0, 0.46, 150.0)), 4)   # r w = 69 m/s, x' = 70 m/s
    -0.0496
"""

from __future__ import annotations

import math
from typing import Annotated

from pydantic import Field, model_validator

from rollerrig.hil_blocks.block import MutableFloats
from rollerrig.rig_model.base.config import StrictModel


class AdhesionConfig(StrictModel):
    """Parameters of the creep curve (dimensionless).

    Defaults: the paper's degraded-adhesion scenario ``mu = 0.05`` as the static (peak)
    friction, dynamic friction 20 % lower (Polach's A = 0.8 -- wet rail values are around
    A = 0.4 at large slip velocity; a moderate fall keeps the sliding wheel controllable),
    peak at 1 % relative sliding, decay length 10 % relative sliding (design values).
    """

    mu_static: Annotated[float, Field(gt=0.0, le=1.0)] = 0.05
    mu_dynamic: Annotated[float, Field(gt=0.0, le=1.0)] = 0.04
    delta_peak: Annotated[float, Field(gt=0.0, lt=1.0)] = 0.01
    delta_decay: Annotated[float, Field(gt=0.0)] = 0.1

    @model_validator(mode="after")
    def _dynamic_not_above_static(self) -> AdhesionConfig:
        if self.mu_dynamic > self.mu_static:
            raise ValueError(f"mu_dynamic ({self.mu_dynamic}) must not exceed mu_static ({self.mu_static})")
        return self

    def with_mu_static(self, mu_static: float) -> AdhesionConfig:
        """This curve at another adhesion level: ``mu_static`` set, ``mu_dynamic`` keeping its
        ratio to it (``mu_d' = mu_s' mu_d / mu_s``), the rest unchanged. The one rule for a new
        mu: the dashboard's live mu (``RailAdhesion.set_mu``) and a scenario's
        ``--set hil.adhesion.mu_static=...`` without ``mu_dynamic``
        (:func:`rollerrig.scenario.load_scenario`)."""
        ratio = self.mu_dynamic / self.mu_static
        return self.model_copy(update={"mu_static": mu_static, "mu_dynamic": ratio * mu_static})


def relative_sliding(velocity: float, wheel_radius: float, omega: float) -> float:
    """Relative sliding ``delta`` of eq. (16): ``(r w - x') / max(|r w|, |x'|)``, 0 at rest.

    ``velocity`` is the train speed ``x'`` [m/s], ``omega`` the wheel angular speed [rad/s],
    ``wheel_radius`` ``r`` [m]. The result lies in ``[-2, 2]`` (``[-1, 1]`` when both speeds
    have the same sign).
    """
    rolling = wheel_radius * omega
    ref = max(abs(rolling), abs(velocity))
    if ref == 0.0:
        return 0.0
    return (rolling - velocity) / ref


def adhesion_mu_and_slope(law: MutableFloats, delta: float) -> tuple[float, float]:
    """``mu(delta)`` and ``d mu / d delta`` of the creep curve (module docstring; the slope is even
    in ``delta``); ``law = [mu_static, mu_dynamic, delta_peak, delta_decay]``
    (:attr:`AdhesionLaw.params`). A plain function: :class:`AdhesionLaw` and the compiled tick
    (:mod:`rollerrig.compiled_tick`) both call it."""
    mu_s, d_peak = law[0], law[2]
    d = abs(delta)
    if d <= d_peak:
        v = 1.0 - d / d_peak
        m = mu_s * (1.0 - v * v * v)
        slope = 3.0 * mu_s * v * v / d_peak
    else:
        mu_d, d_decay = law[1], law[3]
        e = (mu_s - mu_d) * math.exp(-(d - d_peak) / d_decay)
        m = mu_d + e
        slope = -e / d_decay
    return (m if delta >= 0.0 else -m), slope


def adhesion_envelope(law: MutableFloats, delta: float) -> float:
    """The largest ``|mu|`` the contact can carry at relative sliding ``delta`` (``law`` as in
    :func:`adhesion_mu_and_slope`): ``mu_static`` for ``|delta| <= delta_peak``, ``|mu(delta)|``
    beyond."""
    if abs(delta) <= law[2]:
        return law[0]
    return abs(adhesion_mu_and_slope(law, delta)[0])


class AdhesionLaw:
    """``mu(delta)``: Johnson-Vermeulen micro-slip + Polach-type fall to dynamic friction.

    The class holds the validated parameters in :attr:`params` (``[mu_static, mu_dynamic,
    delta_peak, delta_decay]``, the list :func:`adhesion_mu_and_slope` takes);
    :meth:`set_levels` moves the friction levels (the virtual rail's available adhesion,
    :mod:`rollerrig.hil_blocks.rail_adhesion`), the shape (``delta_peak``, ``delta_decay``) stays.
    """

    def __init__(self, config: AdhesionConfig) -> None:
        self.config = config
        self.params = [config.mu_static, config.mu_dynamic, config.delta_peak, config.delta_decay]

    relative_sliding = staticmethod(relative_sliding)

    @property
    def levels(self) -> tuple[float, float]:
        """The current ``(mu_static, mu_dynamic)``."""
        return float(self.params[0]), float(self.params[1])

    def set_levels(self, mu_static: float, mu_dynamic: float) -> None:
        """Static (peak) and dynamic friction from now on (``0 < mu_dynamic <= mu_static``)."""
        if not 0.0 < mu_dynamic <= mu_static:
            raise ValueError(
                f"AdhesionLaw.set_levels: need 0 < mu_dynamic <= mu_static, got {mu_dynamic!r}, {mu_static!r}"
            )
        self.params[0] = mu_static
        self.params[1] = mu_dynamic

    def envelope(self, delta: float) -> float:
        """The largest ``|mu|`` the contact can carry at relative sliding ``delta``: the peak
        ``mu_static`` in micro-slip (``|delta| <= delta_peak``), ``|mu(delta)|`` beyond (the
        falling branch); continuous and non-increasing in ``|delta|``."""
        return adhesion_envelope(self.params, delta)

    def mu(self, delta: float) -> float:
        """Adhesion coefficient at relative sliding ``delta`` (odd function of ``delta``)."""
        return self.mu_and_slope(delta)[0]

    def mu_and_slope(self, delta: float) -> tuple[float, float]:
        """``mu(delta)`` and ``d mu / d delta`` (the slope is even in ``delta``)."""
        return adhesion_mu_and_slope(self.params, delta)

    def slope_at_zero(self) -> float:
        """``d mu / d delta`` at ``delta = 0``: ``3 mu_static / delta_peak`` (micro-slip stiffness)."""
        return 3.0 * float(self.params[0]) / float(self.params[2])
