"""Sweep files (rollerrig/sweep.py): expansion into runs, stable run ids, one message per error.

No Dask here (tests/test_campaign.py runs campaigns). Checks: the shipped sweeps load and their
smoke variants are small 2D campaigns over the same axes; grid = full factorial; the Latin
hypercube puts exactly one point in each of ``count`` equal strata of every range (checked by
counting, independently of scipy); scale axes multiply the base scenario's values (compared with
the base scenario loaded on its own); derived keys; Monte Carlo seeds; run ids equal across
processes and blind to ``[output]``; every error path of a bad sweep file names its place.
"""

from __future__ import annotations

import itertools
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from rollerrig.cli import main
from rollerrig.rig_model.base.config import ConfigError
from rollerrig.scenario import load_scenario
from rollerrig.sweep import MAX_RUNS, SWEEP_DIR, load_sweep, resolve_sweep_path, run_id

SHIPPED = (
    "adhesion_speed",
    "imbalance_levels",
    "uncertainty_montecarlo",
    "uncertainty_montecarlo_robust",
    "uncertainty_montecarlo_synchronous",
    "rig_devices",
)
IMBALANCE_KEYS = [
    f"disturbances.{rotor}_imbalance.unbalance_{side}"
    for rotor in ("wheelset", "roller")
    for side in ("left", "right")
]


def _write(tmp_path: Path, text: str, name: str = "sweep.toml") -> Path:
    path = tmp_path / name
    path.write_text(text)
    return path


BASE = 'name = "t"\nscenario = "scenario2_imbalance_filter_smoke"\nset = [\'backend="2d"\']\n'


@pytest.mark.parametrize("name", SHIPPED)
def test_shipped_sweeps_and_their_smoke_variants(name: str) -> None:
    full, smoke = load_sweep(name), load_sweep(f"{name}_smoke")
    assert resolve_sweep_path(name) == SWEEP_DIR / f"{name}.toml"
    # the same axes (the Monte Carlo smoke variant draws the noise seeds too: 2D has no bodies)
    full_axes, smoke_axes = [(a.name, a.kind) for a in full.axes], [(a.name, a.kind) for a in smoke.axes]
    assert smoke_axes[: len(full_axes)] == full_axes
    assert all(r.scenario.config.backend == "2d" for r in smoke.runs)
    assert all(r.scenario.config.duration <= 2.0 for r in smoke.runs)
    assert len(smoke.runs) <= 12 < len(full.runs)
    assert len({r.run_id for r in full.runs}) == len(full.runs)


def test_grid_is_the_full_factorial_with_derived_keys() -> None:
    s = load_sweep("adhesion_speed")
    mu = [0.02, 0.04, 0.06, 0.08, 0.10]
    omega = [80.0, 115.0, 150.0, 190.0]
    methods = [(False, "elliptic_bank"), (True, "elliptic_bank"), (True, "synchronous")]
    expected = [(m, w, *f) for m, w, f in itertools.product(mu, omega, methods)]
    got = [
        (
            r.scenario.config.hil.adhesion.mu_static,
            r.scenario.config.hil.initial_omega,
            r.scenario.config.hil.filter.enabled,
            r.scenario.config.hil.filter.kind,
        )
        for r in s.runs
    ]
    assert got == expected
    assert [r.index for r in s.runs] == list(range(len(expected)))
    for r in s.runs:
        a = r.scenario.config.hil.adhesion
        assert a.mu_dynamic == pytest.approx(0.8 * a.mu_static, rel=1e-12)
        assert r.scenario.config.output.timeseries is False and r.scenario.config.output.plots is False


def test_latin_hypercube_one_point_per_stratum(tmp_path: Path) -> None:
    count = 7
    text = BASE + (
        f"[sample]\ncount = {count}\nseed = 3\n[sample.ranges]\n"
        '"hil.initial_omega" = [80.0, 190.0]\n"hil.adhesion.mu_static" = [0.05, 0.1]\n'
    )
    s = load_sweep(_write(tmp_path, text))
    assert len(s.runs) == count
    for key, (low, high) in (("hil.initial_omega", (80.0, 190.0)), ("hil.adhesion.mu_static", (0.05, 0.1))):
        x = np.array([r.axes[key] for r in s.runs])
        assert np.all((x >= low) & (x <= high))
        strata = np.floor((x - low) / (high - low) * count).astype(int)
        assert sorted(strata.tolist()) == list(range(count)), key
    omegas = [r.scenario.config.hil.initial_omega for r in s.runs]
    assert omegas == [r.axes["hil.initial_omega"] for r in s.runs]
    again = load_sweep(_write(tmp_path, text, "again.toml"))
    assert [r.axes for r in again.runs] == [r.axes for r in s.runs]
    other = load_sweep(_write(tmp_path, text.replace("seed = 3", "seed = 4"), "other.toml"))
    assert [r.axes for r in other.runs] != [r.axes for r in s.runs]


def test_scale_axis_multiplies_the_base_values() -> None:
    s = load_sweep("imbalance_levels")
    base = load_scenario("scenario2_imbalance_filter").config.disturbances
    factors = [0.0, 0.5, 1.0, 1.5, 2.0, 3.0, 4.0]
    assert [r.axes["imbalance_factor"] for r in s.runs] == [f for _ in (False, True) for f in factors]
    for r in s.runs:
        f = r.axes["imbalance_factor"]
        d = r.scenario.config.disturbances
        for got, ref in zip(
            (*d.wheelset_imbalance, *d.roller_imbalance),
            (*base.wheelset_imbalance, *base.roller_imbalance),
            strict=True,
        ):
            assert got.unbalance_left == pytest.approx(f * ref.unbalance_left, rel=1e-12)
            assert got.unbalance_right == pytest.approx(f * ref.unbalance_right, rel=1e-12)
            assert (got.phase_left, got.phase_right) == (ref.phase_left, ref.phase_right)


def test_montecarlo_draws_distinct_seeds_with_the_given_stds() -> None:
    s = load_sweep("uncertainty_montecarlo")
    seeds = [r.scenario.config.disturbances.uncertainty.seed for r in s.runs]
    assert len(seeds) == 24 and len(set(seeds)) == 24
    assert seeds == [r.axes["disturbances.uncertainty.seed"] for r in s.runs]
    u = s.runs[0].scenario.config.disturbances.uncertainty
    assert (u.mass_std, u.stiffness_std, u.damping_std) == (0.05, 0.10, 0.10)
    smoke = load_sweep("uncertainty_montecarlo_smoke")
    noise = [r.scenario.config.disturbances.noise for r in smoke.runs]
    assert all(n.enabled for n in noise) and len({n.seed for n in noise}) == len(noise)


def test_base_scenario_beside_the_sweep_file(tmp_path: Path) -> None:
    source = load_scenario("scenario1_hunting_smoke").source.split(" ")[0]
    text = Path(source).read_text().replace('name = "scenario1_hunting_smoke"', 'name = "mine"')
    (tmp_path / "mine.toml").write_text(text)
    s = load_sweep(_write(tmp_path, 'name = "t"\nscenario = "mine.toml"\n[grid]\nduration = [2.0, 2.5]\n'))
    assert s.base == tmp_path / "mine.toml"
    assert [r.scenario.config.name for r in s.runs] == ["mine", "mine"]
    assert [r.scenario.config.duration for r in s.runs] == [2.0, 2.5]


def test_run_id_is_stable_across_processes_and_ignores_output() -> None:
    s = load_sweep("adhesion_speed_smoke")
    code = (
        "from rollerrig.sweep import load_sweep; "
        "print(' '.join(r.run_id for r in load_sweep('adhesion_speed_smoke').runs))"
    )
    other = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, check=True
    ).stdout.split()
    assert other == [r.run_id for r in s.runs]
    run = s.runs[0]
    plain = load_scenario(s.base, list(run.overrides))
    assert run_id(plain) == run.run_id
    assert (
        run_id(load_scenario(s.base, [*run.overrides, "output.plots=true", "output.mat=true"])) == run.run_id
    )
    assert run_id(load_scenario(s.base, [*run.overrides, "hil.adhesion.mu_static=0.031"])) != run.run_id


def test_run_id_follows_profile_contents_not_names(tmp_path: Path) -> None:
    """A working folder's copy of a scenario keeps the ids of the shipped one; an edited profile
    file gives new ids (a resumed campaign runs them again)."""
    assert main(["init", str(tmp_path / "w")]) == 0
    copy = tmp_path / "w" / "scenarios" / "scenario1_hunting_smoke.toml"
    shipped = run_id(load_scenario("scenario1_hunting_smoke"))
    assert run_id(load_scenario(copy)) == shipped
    profile = tmp_path / "w" / "profiles" / "uic60_true.prr"
    profile.write_text(profile.read_text() + "\n")
    assert run_id(load_scenario(copy)) != shipped


BAD = {
    "unknown sweep key": (BASE + "grids = {}\n", "[grids] unknown key"),
    "missing scenario": ('name = "t"\n', "[scenario] Field required"),
    "unknown scenario key": (
        BASE + '[grid]\n"hil.adhesion.mu" = [0.03]\n',
        "[grid] 'hil.adhesion.mu' = 0.03",
    ),
    "empty axis": (BASE + '[grid]\n"hil.adhesion.mu_static" = []\n', "List should have at least 1 item"),
    "value out of range": (
        BASE + '[grid]\n"hil.adhesion.mu_static" = [0.05, 1.5]\n',
        "[hil.adhesion.mu_static] Input should be less than or equal to 1",
    ),
    "bad combination": (
        'name = "t"\nscenario = "scenario2_imbalance_filter_smoke"\n'
        'set = [\'backend="2d"\', "hil.adhesion.mu_dynamic=0.04"]\n'
        '[grid]\n"hil.adhesion.mu_static" = [0.03]\n',
        "must not exceed mu_static",
    ),
    "repeated value": (BASE + '[grid]\n"duration" = [1.8, 1.8]\n', "repeats a value"),
    "bad range": (
        BASE + '[sample]\ncount = 3\n[sample.ranges]\n"hil.initial_omega" = [190.0, 80.0]\n',
        "range must be [low, high]",
    ),
    "sample without ranges": (BASE + "[sample]\ncount = 3\n", "[sample] has no ranges"),
    "zero count": (
        BASE + "[montecarlo]\ncount = 0\n",
        "[montecarlo.count] Input should be greater than or equal to 1",
    ),
    "scale range without sample": (
        BASE + '[scale.f]\nkeys = ["hil.initial_omega"]\nrange = [0.5, 1.0]\n',
        "a range needs [sample]",
    ),
    "scale values and range": (
        BASE + '[scale.f]\nkeys = ["hil.initial_omega"]\nvalues = [1.0]\nrange = [0.5, 1.0]\n',
        "give exactly one of 'values' (grid) or 'range' (sampled)",
    ),
    "scale key missing": (
        BASE + '[scale.f]\nkeys = ["hil.no_such"]\nvalues = [1.0]\n',
        "[scale.f] key 'hil.no_such': the base scenario has no such key",
    ),
    "scale key not a number": (
        BASE + '[scale.f]\nkeys = ["backend"]\nvalues = [2.0]\n',
        "is '2d', not a number",
    ),
    "bad axis name": (
        BASE + '[scale.Imb]\nkeys = ["hil.initial_omega"]\nvalues = [1.0]\n',
        "[scale.Imb] an axis name",
    ),
    "key set twice": (
        BASE + '[grid]\n"hil.initial_omega" = [100.0]\n[sample]\ncount = 2\n[sample.ranges]\n'
        '"hil.initial_omega" = [80.0, 190.0]\n',
        "both set 'hil.initial_omega'",
    ),
    "set against an axis": (
        'name = "t"\nscenario = "scenario2_imbalance_filter_smoke"\nset = ["hil.initial_omega=120.0"]\n'
        '[grid]\n"hil.initial_omega" = [100.0]\n',
        "[set] 'hil.initial_omega=120.0' sets what [grid] 'hil.initial_omega' varies",
    ),
    "derived from no axis": (
        BASE + '[derived]\n"hil.adhesion.mu_dynamic" = { axis = "hil.adhesion.mu_static", factor = 0.8 }\n',
        "follows 'hil.adhesion.mu_static', which is not an axis of this sweep",
    ),
    "axis name twice": (
        BASE + '[grid]\nduration = [1.9]\n[scale.duration]\nkeys = ["hil.initial_omega"]\nvalues = [1.0]\n',
        "two axes are named 'duration'",
    ),
    "not a dotted key": (BASE + '[grid]\n"hil..x" = [1]\n', "is not a dotted scenario key"),
    "bad override in set": (
        'name = "t"\nscenario = "scenario1_hunting_smoke"\nset = ["duration"]\n',
        "expected key=value",
    ),
    "base scenario missing": (
        'name = "t"\nscenario = "no_such_scenario"\n',
        "no_such_scenario: scenario file not found",
    ),
    "too many runs": (
        BASE
        + "[grid]\n"
        + "".join(
            f'"hil.torque_demand.{k}" = [1.0, 2.0, 3.0, 4.0, 5.0, 6.0, 7.0]\n' for k in ("delay", "slope")
        )
        + "[montecarlo]\ncount = 100000\n",
        f"more than the {MAX_RUNS}",
    ),
    "TOML syntax": ("name = \n", "TOML syntax error"),
}


@pytest.mark.parametrize("case", sorted(BAD))
def test_bad_sweep_file_one_message(case: str, tmp_path: Path, capsys) -> None:
    text, expected = BAD[case]
    path = _write(tmp_path, text)
    with pytest.raises(ConfigError) as err:
        load_sweep(path)
    assert expected in str(err.value)
    assert str(path) in str(err.value)
    out = tmp_path / "out"
    assert main(["sweep", str(path), "--out", str(out)]) == 2
    stderr = capsys.readouterr().err
    assert stderr.count("rollerrig sweep: error:") == 1 and expected in stderr
    assert not out.exists()


def test_cli_sweep_argument_errors(tmp_path: Path, capsys) -> None:
    assert main(["sweep", str(tmp_path / "none.toml")]) == 2
    assert "sweep file not found" in capsys.readouterr().err
    assert main(["sweep", "adhesion_speed_smoke", "--workers", "0"]) == 2
    assert "--workers 0: must be at least 1" in capsys.readouterr().err
    assert main(["sweep", "adhesion_speed_smoke", "--workers", "2", "--scheduler", "tcp://127.0.0.1:1"]) == 2
    assert "with --scheduler the cluster has its own" in capsys.readouterr().err


def test_cli_sweep_unreachable_scheduler(tmp_path: Path, capsys, monkeypatch) -> None:
    import socket

    import rollerrig.campaign

    monkeypatch.setattr(rollerrig.campaign, "CONNECT_TIMEOUT", 1.0)
    with socket.socket() as sock:  # a port nothing listens on
        sock.bind(("127.0.0.1", 0))
        port = sock.getsockname()[1]
    out = tmp_path / "out"
    args = [
        "sweep",
        "imbalance_levels_smoke",
        "--scheduler",
        f"tcp://127.0.0.1:{port}",
        "--out",
        str(out),
        "--quiet",
    ]
    assert main(args) == 2
    assert f"--scheduler tcp://127.0.0.1:{port}: cannot connect" in capsys.readouterr().err
    assert not out.exists()


def test_dry_run_lists_every_run(tmp_path: Path, capsys) -> None:
    out = tmp_path / "out"
    assert main(["sweep", "imbalance_levels_smoke", "--dry-run", "--out", str(out)]) == 0
    text = capsys.readouterr().out
    s = load_sweep("imbalance_levels_smoke")
    assert f"{len(s.runs)} runs, 0 complete, 0 failed, {len(s.runs)} to run" in text
    for r in s.runs:
        assert r.run_id in text
    assert not out.exists()
