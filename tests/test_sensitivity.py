"""Sensitivity campaigns (rollerrig/sensitivity.py, the [morris] / [sobol] sweep kind).

Checks against what does not come from the code: the Morris design is Morris's (every point on
the p-level grid of its range, each trajectory moving every factor once by Delta = p / (2 (p - 1))
of its range, counted here); the Morris indices of a linear function are |a_i| (high_i - low_i)
with sigma 0 (the elementary effect of a linear function is its slope times the range); the
Sobol indices of the Ishigami function are its closed form (Sobol' and Levitan 1999, computed
here from a and b); the explicit rig factors of a run are the ratios of its built parameters to
the nominal ones; the smoke sweep runs on a real Dask local cluster and its table records every
factor of every run.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from rollerrig.campaign_store import RUNS_DIR, read_table
from rollerrig.cli import main
from rollerrig.rig_model.base.config import ConfigError
from rollerrig.rig_model.config import ParameterFactorsConfig
from rollerrig.rig_model.exudyn_rig.parameters import BODY_NAMES, ELEMENT_NAMES, rig_contact, rig_parameters
from rollerrig.scenario import load_scenario
from rollerrig.sensitivity import MorrisConfig, SobolConfig, analyze, design
from rollerrig.sensitivity_report import campaign_indices
from rollerrig.sensitivity_report import main as report_main
from rollerrig.sweep import load_sweep

RANGES = {"a": (0.9, 1.1), "b": (0.8, 1.2), "c": (2.0, 5.0)}
NO_DRAW = [
    "disturbances.uncertainty.mass_std=0.0",
    "disturbances.uncertainty.stiffness_std=0.0",
    "disturbances.uncertainty.damping_std=0.0",
]
FACTORS = "disturbances.uncertainty.factors"


def test_morris_design_is_one_factor_at_a_time_on_the_grid() -> None:
    r, p = 5, 4
    config = MorrisConfig(trajectories=r, levels=p, seed=3, ranges=RANGES)
    x = design(config)
    k = len(RANGES)
    assert x.shape == (r * (k + 1), k)
    low = np.array([v[0] for v in RANGES.values()])
    width = np.array([v[1] - v[0] for v in RANGES.values()])
    levels = (x - low) / width * (p - 1)  # grid index 0 .. p - 1
    np.testing.assert_allclose(levels, np.round(levels), atol=1e-9)
    assert levels.min() > -1e-9 and levels.max() < p - 1 + 1e-9
    delta = p / (2 * (p - 1))
    for t in range(r):
        steps = np.diff(x[t * (k + 1) : (t + 1) * (k + 1)], axis=0) / width
        moved = np.abs(steps) > 1e-12
        assert (moved.sum(axis=1) == 1).all()  # one factor per step
        assert (moved.sum(axis=0) == 1).all()  # every factor once per trajectory
        np.testing.assert_allclose(np.abs(steps[moved]), delta, rtol=1e-12)


def test_sobol_design_shape_and_bounds() -> None:
    n = 16
    x = design(SobolConfig(base_samples=n, seed=1, ranges=RANGES))
    assert x.shape == (n * (len(RANGES) + 2), len(RANGES))  # A, B and one A_B^i per factor
    for j, (low, high) in enumerate(RANGES.values()):
        assert low <= x[:, j].min() and x[:, j].max() <= high


def test_morris_indices_of_a_linear_function() -> None:
    """y = sum a_i x_i: each elementary effect is a_i (high_i - low_i), so mu* = |a_i| times the
    range and sigma = 0; a factor y does not depend on has mu* = 0."""
    a = {"a": 3.0, "b": -20.0, "c": 0.0}
    config = MorrisConfig(trajectories=10, levels=4, seed=5, ranges=RANGES)
    x = design(config)
    y = x @ np.array(list(a.values())) + 7.0
    rows = {r["name"]: r for r in analyze(config, x, y)}
    for name, coefficient in a.items():
        low, high = RANGES[name]
        assert rows[name]["mu_star"] == pytest.approx(abs(coefficient) * (high - low), rel=1e-9, abs=1e-12)
        assert rows[name]["mu"] == pytest.approx(coefficient * (high - low), rel=1e-9, abs=1e-12)
        assert rows[name]["sigma"] == pytest.approx(0.0, abs=1e-9)
    assert [r["name"] for r in analyze(config, x, y)] == ["b", "a", "c"]  # the largest first


def test_sobol_indices_of_the_ishigami_function() -> None:
    """Ishigami, y = sin x1 + a sin^2 x2 + b x3^4 sin x1 on [-pi, pi]^3: closed-form variances
    V1 = (1 + b pi^4 / 5)^2 / 2, V2 = a^2 / 8, V13 = b^2 pi^8 (1/18 - 1/50) (V3 = 0);
    S1 = (V1, V2, 0) / V, ST = (V1 + V13, V2, V13) / V. Tolerance 0.03: Saltelli's estimator on
    N = 4096 points, its bootstrap half-widths are about 0.01-0.02."""
    a, b = 7.0, 0.1
    v1 = 0.5 * (1.0 + b * math.pi**4 / 5.0) ** 2
    v2 = a**2 / 8.0
    v13 = b**2 * math.pi**8 * (1.0 / 18.0 - 1.0 / 50.0)
    v = v1 + v2 + v13
    # the total variance in closed form: a^2 / 8 + b pi^4 / 5 + b^2 pi^8 / 18 + 1 / 2
    assert v == pytest.approx(a**2 / 8 + b * math.pi**4 / 5 + b**2 * math.pi**8 / 18 + 0.5, rel=1e-12)
    ranges = {f"x{i}": (-math.pi, math.pi) for i in (1, 2, 3)}
    # the ranges of a factor config are positive factors: shift each by 4 (a constant offset
    # changes no variance) and undo it in the function
    config = SobolConfig(
        base_samples=4096, seed=2, ranges={k: (lo + 4.0, hi + 4.0) for k, (lo, hi) in ranges.items()}
    )
    x = design(config) - 4.0
    y = np.sin(x[:, 0]) + a * np.sin(x[:, 1]) ** 2 + b * x[:, 2] ** 4 * np.sin(x[:, 0])
    rows = {r["name"]: r for r in analyze(config, design(config), y)}
    for name, s1, st in (("x1", v1 / v, (v1 + v13) / v), ("x2", v2 / v, v2 / v), ("x3", 0.0, v13 / v)):
        assert rows[name]["S1"] == pytest.approx(s1, abs=0.03), name
        assert rows[name]["ST"] == pytest.approx(st, abs=0.03), name


def test_analysis_needs_every_run() -> None:
    config = MorrisConfig(trajectories=2, ranges=RANGES)
    x = design(config)
    y = np.ones(len(x))
    y[3] = np.nan
    with pytest.raises(ValueError, match=r"missing runs \[3\]"):
        analyze(config, x, y)


def test_explicit_factors_name_every_body_and_element_of_the_model() -> None:
    assert set(ParameterFactorsConfig.model_fields) == {*BODY_NAMES, *ELEMENT_NAMES, "contact"}


def test_explicit_factors_reach_the_built_rig() -> None:
    """Each explicit factor is the ratio of the built parameter to the nominal one, and only it."""
    nominal = load_scenario("scenario2_imbalance_synchronous", NO_DRAW).rig_model_config()
    given = {
        "wheelset_front.inertia": 1.07,
        "bogie.mass": 0.93,
        "primary_rear_left.ky": 1.15,
        "secondary_right.cz": 0.85,
        "secondary_left.kz": 1.2,
        "secondary_left.kx": 0.9,
        "contact.youngs_modulus": 0.95,
    }
    config = load_scenario(
        "scenario2_imbalance_synchronous", [*NO_DRAW, *(f"{FACTORS}.{k}={v}" for k, v in given.items())]
    ).rig_model_config()
    p0, p1 = rig_parameters(nominal), rig_parameters(config)
    for name, body in p1.bodies.items():
        m = 0.93 if name == "bogie" else 1.0
        i = 1.07 if name == "wheelset_front" else 1.0
        assert body.mass / p0.bodies[name].mass == pytest.approx(m, rel=1e-12)
        np.testing.assert_allclose(body.inertia / p0.bodies[name].inertia, i, rtol=1e-12)
    springs0 = {s.name: s for s in p0.springs}
    want_k = {"primary_rear_left": [1.0, 1.15, 1.0], "secondary_left": [0.9, 1.0, 1.2]}
    want_c = {"secondary_right": [1.0, 1.0, 0.85]}
    for s in p1.springs:
        np.testing.assert_allclose(
            s.stiffness / springs0[s.name].stiffness, want_k.get(s.name, 1.0), rtol=1e-12
        )
        np.testing.assert_allclose(s.damping / springs0[s.name].damping, want_c.get(s.name, 1.0), rtol=1e-12)
    # roll by the mean of the sides' kz, yaw by the mean of their kx
    ratio = (
        np.diag(p1.secondary_rotational_stiffness)[[3, 5]]
        / np.diag(p0.secondary_rotational_stiffness)[[3, 5]]
    )
    np.testing.assert_allclose(ratio, [(1.2 + 1.0) / 2, (0.9 + 1.0) / 2], rtol=1e-12)
    e0 = rig_contact(nominal, p0).material.youngs_modulus
    assert rig_contact(config, p1).material.youngs_modulus == pytest.approx(0.95 * e0, rel=1e-12)


@pytest.mark.parametrize(
    ("extra", "message"),
    [
        ('[grid]\n"hil.adhesion.mu_static" = [0.05, 0.06]\n', "is the whole campaign"),
        (
            "[sobol]\nbase_samples = 4\n[sobol.ranges]\n"
            "'model.mu' = [0.9, 1.1]\n'model.gravity' = [0.9, 1.1]\n",
            "one of",
        ),
    ],
)
def test_a_design_is_the_whole_campaign(tmp_path: Path, extra: str, message: str) -> None:
    text = (
        'name = "t"\nscenario = "scenario2_imbalance_synchronous_smoke"\n[morris]\ntrajectories = 2\n'
        f'[morris.ranges]\n"{FACTORS}.bogie.mass" = [0.9, 1.1]\n'
        f'"{FACTORS}.bogie.inertia" = [0.9, 1.1]\n{extra}'
    )
    (tmp_path / "t.toml").write_text(text)
    with pytest.raises(ConfigError, match=message):
        load_sweep(tmp_path / "t.toml")


@pytest.mark.parametrize(
    ("section", "message"),
    [
        ("[morris]\ntrajectories = 2\nlevels = 3\n", "levels must be even"),
        ("[sobol]\nbase_samples = 12\n", "power of 2"),
    ],
)
def test_bad_design_settings(tmp_path: Path, section: str, message: str) -> None:
    kind = section.split("]")[0][1:]
    text = (
        f'name = "t"\nscenario = "scenario2_imbalance_synchronous_smoke"\n{section}[{kind}.ranges]\n'
        f'"{FACTORS}.bogie.mass" = [0.9, 1.1]\n"{FACTORS}.bogie.inertia" = [0.9, 1.1]\n'
    )
    (tmp_path / "t.toml").write_text(text)
    with pytest.raises(ConfigError, match=message):
        load_sweep(tmp_path / "t.toml")


def test_shipped_morris_sweep_is_the_design() -> None:
    """The full sweep: every run's factors are a row of SALib's design, a factor on a value of
    the base scenario multiplies it, and no drawn uncertainty is left."""
    sweep = load_sweep("sensitivity_morris")
    config = sweep.config.morris
    assert config is not None
    x = design(config)
    assert len(sweep.runs) == len(x) == config.trajectories * (len(config.ranges) + 1)
    base = load_scenario(sweep.base).config.model.restraint.traction_rod_stiffness_full
    for run, row in zip(sweep.runs, x, strict=True):
        assert list(run.axes.values()) == pytest.approx(list(row), rel=1e-15)
        u = run.scenario.config.disturbances.uncertainty
        assert u.mass_std == u.stiffness_std == u.damping_std == 0.0
        rod = run.scenario.config.model.restraint.traction_rod_stiffness_full
        assert rod == pytest.approx(base * run.axes["model.restraint.traction_rod_stiffness_full"], rel=1e-12)


def test_smoke_sweep_on_a_local_dask_cluster(tmp_path: Path, capsys) -> None:
    """``rollerrig sweep sensitivity_morris_smoke`` on a local cluster of 2 workers: every run of
    the design complete, each row's factor columns the design's row and the rig factors the run
    recorded equal to them, the indices printed and plotted."""
    out = tmp_path / "morris"
    assert main(["sweep", "sensitivity_morris_smoke", "--out", str(out), "--workers", "2", "--quiet"]) == 0
    text = capsys.readouterr().out
    assert "campaign sensitivity_morris_smoke: 8 runs, 8 complete, 0 failed" in text
    assert "morris indices" in text and "| wheelset_front.inertia |" in text
    assert (out / "plots" / "morris_indices.png").is_file()
    sweep = load_sweep("sensitivity_morris_smoke")
    config = sweep.config.morris
    assert config is not None
    rows = read_table(out)
    x = design(config)
    assert [r["run_id"] for r in rows] == [r.run_id for r in sweep.runs]
    recorded = "metrics.provenance.uncertainty_factors"
    base = load_scenario(sweep.base).config.model.restraint.traction_rod_stiffness_full
    for row, want in zip(rows, x, strict=True):
        assert [row[k] for k in config.ranges] == pytest.approx(list(want), rel=1e-15)
        assert row[f"{recorded}.inertia.wheelset_front"] == pytest.approx(want[0], rel=1e-12)
        assert row[f"{recorded}.stiffness.primary_front_left.z"] == pytest.approx(want[1], rel=1e-12)
        assert row[f"{recorded}.stiffness.primary_front_left.x"] == 1.0
        run_config = load_scenario(out / RUNS_DIR / row["run_id"] / "config.toml").config
        assert run_config.model.restraint.traction_rod_stiffness_full == pytest.approx(
            base * want[2], rel=1e-12
        )
    indices = campaign_indices(config, rows)
    assert "metrics.torque_error_band_full" in indices
    assert all(math.isfinite(r["mu_star"]) for rs in indices.values() for r in rs)
    assert report_main([str(out), "--top", "2"]) == 0
    assert "| parameter | mu* |" in capsys.readouterr().out


def test_a_factor_needs_a_number_in_the_base(tmp_path: Path) -> None:
    """``model.contact_damping`` is None in the base (the default is the model's): no factor on it."""
    text = (
        'name = "t"\nscenario = "scenario2_imbalance_synchronous_smoke"\n[morris]\ntrajectories = 2\n'
        '[morris.ranges]\n"model.contact_damping" = [0.8, 1.2]\n"model.mu" = [0.9, 1.1]\n'
    )
    (tmp_path / "t.toml").write_text(text)
    with pytest.raises(
        ConfigError, match=r"\[morris.ranges\] 'model.contact_damping': the base value is None"
    ):
        load_sweep(tmp_path / "t.toml")


def test_shipped_sobol_sweep_is_saltellis_design() -> None:
    sweep = load_sweep("sensitivity_sobol")
    config = sweep.config.sobol
    assert config is not None
    x = design(config)
    assert len(sweep.runs) == len(x) == config.base_samples * (len(config.ranges) + 2)
    for run, row in zip(sweep.runs, x, strict=True):
        assert list(run.axes.values()) == pytest.approx(list(row), rel=1e-15)
