"""Global sensitivity analysis with SALib: the design of a Morris or Sobol campaign and its indices.

A sweep's ``[morris]`` or ``[sobol]`` section (:mod:`rollerrig.sweep`) names the parameters, each
a dotted scenario key with the range ``[low, high]`` of a factor on the base scenario's value
(the explicit rig factors ``disturbances.uncertainty.factors.<body|element>.<name>`` are 1 in the
base, so there the factor is the value)::

    [morris]
    trajectories = 8          # r: Morris runs r (k + 1) for k parameters
    levels = 4                # p: the grid of each factor's range, Delta = p / (2 (p - 1))
    seed = 1
    [morris.ranges]
    "disturbances.uncertainty.factors.wheelset_front.inertia" = [0.9, 1.1]

    [sobol]
    base_samples = 64         # N (a power of 2): Saltelli's design, N (k + 2) runs (no 2nd order)
    seed = 1
    [sobol.ranges]
    ...

**Morris** (elementary effects; SALib ``sample.morris`` / ``analyze.morris``). Each trajectory
starts at a random point of the ``p``-level grid of the unit cube and moves one factor at a time
by ``Delta = p / (2 (p - 1))``; the elementary effect of factor ``i`` on the output ``y`` is
``EE_i = (y(x + Delta e_i) - y(x)) / Delta`` in the ranges' own units (SALib scales the step by
the range, so ``EE_i`` is ``dy/dx_i`` times ``high_i - low_i`` for a linear ``y``). Over the
``r`` trajectories: ``mu*_i = mean |EE_i|`` (the importance), ``sigma_i = std EE_i`` (non-linearity
or interaction), with a bootstrap confidence interval of ``mu*``. For ``y = sum a_i x_i``:
``mu*_i = |a_i| (high_i - low_i)`` and ``sigma_i = 0``.

**Sobol** (variance decomposition; SALib ``sample.sobol`` / ``analyze.sobol``, Saltelli's scheme
on a scrambled Sobol' sequence). With the factors independent and uniform in their ranges:
``S1_i = V[E(y | x_i)] / V(y)`` (the share of the variance that ``x_i`` alone explains) and
``ST_i = E[V(y | x_~i)] / V(y)`` (its share with all its interactions); for an additive model
``S1_i = ST_i`` and ``sum S1 = 1``.

The ranges: the Monte Carlo campaigns draw ``1 + std n`` with ``n`` standard normal (masses 5 %,
stiffnesses and dampings 10 %), so ``+-2 std`` (``[0.9, 1.1]`` for a mass, ``[0.8, 1.2]`` for a
stiffness or a damping) covers 95 % of what they draw; a uniform range of that width has a std
of ``2 std / sqrt(3) = 1.15 std``, close to the drawn spread, so the indices rank what the
Monte Carlo varies.

The runs of the design are the sweep's runs in order, so the analysis is a function of the
sweep section and the outputs in run order (:func:`analyze`).
"""

from __future__ import annotations

import math
from typing import Annotated, Any, Literal

import numpy as np
from pydantic import Field, model_validator
from SALib.analyze import morris as morris_analyze
from SALib.analyze import sobol as sobol_analyze
from SALib.sample import morris as morris_sample
from SALib.sample import sobol as sobol_sample

from rollerrig.rig_model.base.config import StrictModel

Range = tuple[float, float]
#: Bootstrap resamples of the confidence intervals (SALib's default is 100; 1000 steadies the
#: printed half-widths at no cost next to the runs).
RESAMPLES = 1000

__all__ = [
    "RESAMPLES",
    "MorrisConfig",
    "SobolConfig",
    "analyze",
    "design",
    "problem",
]


class _SensitivityConfig(StrictModel):
    """What both methods share: the ``ranges`` (dotted key -> factor ``[low, high]``, at least
    two) and the ``seed`` of the design (and of the bootstrap)."""

    seed: int = 0
    ranges: Annotated[dict[str, Range], Field(min_length=2)]

    @model_validator(mode="after")
    def _ranges(self) -> _SensitivityConfig:
        for key, (low, high) in self.ranges.items():
            if not (math.isfinite(low) and math.isfinite(high) and 0.0 < low < high):
                raise ValueError(
                    f"'{key}': a factor range is [low, high] with 0 < low < high, got {[low, high]}"
                )
        return self


class MorrisConfig(_SensitivityConfig):
    """Morris screening: ``trajectories`` (r) one-at-a-time paths on a ``levels`` (p, even) grid."""

    method: Literal["morris"] = "morris"
    trajectories: Annotated[int, Field(ge=2, le=1000)]
    levels: Annotated[int, Field(ge=2, le=20)] = 4

    @model_validator(mode="after")
    def _even(self) -> MorrisConfig:
        if self.levels % 2:
            raise ValueError(f"levels must be even (Delta = p / (2 (p - 1)) on the grid), got {self.levels}")
        return self


class SobolConfig(_SensitivityConfig):
    """Sobol indices: Saltelli's design on ``base_samples`` (N, a power of 2) points."""

    method: Literal["sobol"] = "sobol"
    base_samples: Annotated[int, Field(ge=2, le=2**14)]

    @model_validator(mode="after")
    def _power_of_two(self) -> SobolConfig:
        if self.base_samples & (self.base_samples - 1):
            raise ValueError(f"base_samples must be a power of 2 (Sobol' sequence), got {self.base_samples}")
        return self


def problem(config: MorrisConfig | SobolConfig) -> dict[str, Any]:
    """SALib's problem: the parameter names (the dotted keys) and their factor ranges."""
    return {
        "num_vars": len(config.ranges),
        "names": list(config.ranges),
        "bounds": [list(r) for r in config.ranges.values()],
    }


def design(config: MorrisConfig | SobolConfig) -> np.ndarray:
    """The factors of every run (rows, in run order; columns in the order of ``ranges``):
    ``r (k + 1)`` rows for Morris, ``N (k + 2)`` for Sobol (first-order and total indices)."""
    p = problem(config)
    if isinstance(config, MorrisConfig):
        return morris_sample.sample(p, N=config.trajectories, num_levels=config.levels, seed=config.seed)
    return sobol_sample.sample(p, config.base_samples, calc_second_order=False, seed=config.seed)


def analyze(config: MorrisConfig | SobolConfig, x: np.ndarray, y: np.ndarray) -> list[dict[str, Any]]:
    """The indices of output ``y`` (one value per run of :func:`design` ``x``), one dict per
    parameter: ``name`` and ``mu_star``, ``mu_star_conf``, ``sigma``, ``mu`` (Morris, in the
    output's unit) or ``S1``, ``S1_conf``, ``ST``, ``ST_conf`` (Sobol); sorted by ``mu_star`` or
    ``ST``, the largest first. A missing output (NaN, a failed run) is a ``ValueError``: both
    designs need every run."""
    y = np.asarray(y, dtype=float)
    if y.shape != (len(x),) or not np.all(np.isfinite(y)):
        missing = [i for i, v in enumerate(y.ravel()) if not np.isfinite(v)]
        raise ValueError(f"need one finite output per run of the design ({len(x)}); missing runs {missing}")
    p = problem(config)
    if isinstance(config, MorrisConfig):
        res = morris_analyze.analyze(
            p, x, y, num_resamples=RESAMPLES, num_levels=config.levels, seed=config.seed
        )
        keys, order = ("mu_star", "mu_star_conf", "sigma", "mu"), "mu_star"
    else:
        res = sobol_analyze.analyze(p, y, calc_second_order=False, num_resamples=RESAMPLES, seed=config.seed)
        keys, order = ("S1", "S1_conf", "ST", "ST_conf"), "ST"
    rows = [{"name": name, **{k: float(res[k][i]) for k in keys}} for i, name in enumerate(p["names"])]
    return sorted(rows, key=lambda r: -r[order])
