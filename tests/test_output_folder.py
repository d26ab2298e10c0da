"""A run's results folder (``rollerrig run --out``, :func:`rollerrig.results.check_output_folder`):
nothing a user has is written over or removed without ``--overwrite``, a scenario's own files
never, a failed build loses nothing and leaves nothing, and a bad path is one message.

Each test fails without its fix: the folder was claimed (and, with ``--overwrite``, emptied)
before the model was built; only ``config.toml`` and ``metrics.json`` counted as a run, so a
user's ``vehicle.toml`` was rewritten; a path on a file gave a traceback; a scenario name with a
path in it wrote outside ``results/``; a duration that is not a whole number of periods was cut.
"""

from __future__ import annotations

import shutil
from pathlib import Path

import pytest

from rollerrig.cli import main
from rollerrig.rig_model.base.config import DATA_DIR, ConfigError
from rollerrig.scenario import load_scenario

SHORT = ["backend=2d", "duration=0.3", "metrics.window=[0.1, 0.3]"]
#: refused when the HIL diagram is built (the rollers would exceed the rig's speed limit)
FAILS_AT_BUILD = "hil.initial_omega=300"


def _run(scenario: str | Path, out: Path, *sets: str, overwrite: bool = False) -> int:
    args = ["run", str(scenario), "--out", str(out), "--quiet", "--no-plots"]
    args += [a for s in (*SHORT, *sets) for a in ("--set", s)]
    return main(args + (["--overwrite"] if overwrite else []))


@pytest.fixture(scope="module")
def finished_run(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("output_folder") / "baseline"
    assert _run("scenario1_hunting_smoke", out) == 0
    return out


def _copy(run: Path, tmp_path: Path) -> tuple[Path, dict[str, bytes]]:
    out = tmp_path / "run"
    shutil.copytree(run, out)
    return out, {p.name: p.read_bytes() for p in out.iterdir()}


def test_a_build_that_fails_with_overwrite_keeps_the_previous_run(
    finished_run: Path, tmp_path: Path, capsys
) -> None:
    out, before = _copy(finished_run, tmp_path)
    assert _run("scenario1_hunting_smoke", out, FAILS_AT_BUILD, overwrite=True) == 2
    assert "initial_omega" in capsys.readouterr().err
    assert {p.name: p.read_bytes() for p in out.iterdir()} == before  # metrics.json and CSVs still there


def test_a_build_that_fails_leaves_no_folder(tmp_path: Path) -> None:
    out = tmp_path / "new" / "run"
    assert _run("scenario1_hunting_smoke", out, FAILS_AT_BUILD) == 2
    assert not (tmp_path / "new").exists()


def test_a_folder_holding_a_users_file_a_run_writes_is_refused(tmp_path: Path, capsys) -> None:
    out = tmp_path / "mine"
    out.mkdir()
    own = out / "vehicle.toml"
    own.write_text("# my own notes\n")
    assert _run("scenario1_hunting_smoke", out) == 2
    err = capsys.readouterr().err
    assert "vehicle.toml" in err and "--overwrite" in err and "--out" in err
    assert own.read_text() == "# my own notes\n"


def test_a_scenarios_own_files_are_never_written_over(tmp_path: Path, capsys) -> None:
    """A scenario beside its own vehicle.toml and rig.toml, run into its folder: refused, even with
    --overwrite (the run would replace its inputs by their resolved copies)."""
    folder = tmp_path / "mine"
    folder.mkdir()
    for source, name in (
        ("vehicles/manchester_wagon.toml", "vehicle.toml"),
        ("rigs/mdm_1to5.toml", "rig.toml"),
    ):
        (folder / name).write_text(
            (DATA_DIR / source).read_text().replace('"profiles/', f'"{DATA_DIR}/profiles/')
        )
    scenario = (DATA_DIR / "scenarios" / "scenario1_hunting_smoke.toml").read_text()
    scenario = scenario.replace('"vehicles/manchester_wagon.toml"', '"vehicle.toml"').replace(
        '"rigs/mdm_1to5.toml"', '"rig.toml"'
    )
    (folder / "scenario.toml").write_text(scenario)
    before = {p.name: p.read_bytes() for p in folder.iterdir()}
    assert _run(folder / "scenario.toml", folder, overwrite=True) == 2
    assert "which this scenario reads" in capsys.readouterr().err
    assert {p.name: p.read_bytes() for p in folder.iterdir()} == before


def test_a_runs_config_run_again_in_place_with_overwrite(finished_run: Path, tmp_path: Path) -> None:
    """The files it reads are those the run wrote: rewriting them loses nothing."""
    out, _ = _copy(finished_run, tmp_path)
    assert _run(out / "config.toml", out) == 2  # without --overwrite: refused, as any run
    assert _run(out / "config.toml", out, overwrite=True) == 0
    assert (out / "metrics.json").is_file()


@pytest.mark.parametrize("below", ["", "sub"])
def test_an_output_path_on_a_file_is_one_message(tmp_path: Path, below: str, capsys) -> None:
    a_file = tmp_path / "afile"
    a_file.write_text("mine")
    assert _run("scenario1_hunting_smoke", a_file / below if below else a_file) == 2
    err = capsys.readouterr().err
    assert "is a file, not a folder" in err and "Traceback" not in err
    assert a_file.read_text() == "mine"


def test_a_campaign_folder_is_refused_for_a_single_run(tmp_path: Path, capsys) -> None:
    (tmp_path / "sweep.toml").write_text('name = "imbalance_levels_smoke"\n')
    assert _run("scenario1_hunting_smoke", tmp_path, overwrite=True) == 2
    assert "holds a campaign" in capsys.readouterr().err


@pytest.mark.parametrize("name", ['""', '"../../outside"', '"a/b"', '".hidden"'])
def test_a_scenario_name_is_a_plain_folder_name(name: str) -> None:
    with pytest.raises(ConfigError, match="plain folder name"):
        load_scenario("scenario1_hunting_smoke", [f"name={name}"])


@pytest.mark.parametrize("duration", ["0.0004", "0.0015", "1.0005"])
def test_a_duration_is_a_whole_number_of_periods(duration: str) -> None:
    with pytest.raises(ConfigError, match="whole number of HIL periods"):
        load_scenario("scenario1_hunting_smoke", [f"duration={duration}", "metrics.window=[0, 0.0003]"])
    load_scenario("scenario1_hunting_smoke", ["duration=0.003", "metrics.window=[0, 0.003]"])  # three periods


def test_a_sweep_into_a_run_folder_is_refused_before_a_cluster_is_announced(
    finished_run: Path, capsys
) -> None:
    assert (
        main(["sweep", "adhesion_speed_smoke", "--out", str(finished_run), "--workers", "1", "--quiet"]) == 2
    )
    captured = capsys.readouterr()
    assert "something other than a campaign" in captured.err and "cluster" not in captured.out
