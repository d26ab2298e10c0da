"""``rollerrig validate`` refuses what ``rollerrig run`` would refuse before its first tick.

Each test fails without its fix: ``validate`` loaded the files but neither read the profile files
they name nor built the model, so a damaged profile, an initial speed above the rig's limits or a
line shorter than the train passed as valid; an initial speed above the 3D model's range was a raw
pydantic dump naming an internal class; a patch beyond the line's end was accepted.
"""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import pytest

from rollerrig.cli import main
from rollerrig.rig_model.base.config import DATA_DIR, ConfigError
from rollerrig.scenario import load_scenario

SMOKE = "scenario1_hunting_smoke"


@pytest.fixture(scope="module")
def short_run(tmp_path_factory) -> Path:
    """A finished 0.2 s run of the smoke scenario on the 2D backend (read only: copy to change)."""
    out = tmp_path_factory.mktemp("validate") / "run"
    sets = ["backend=2d", "duration=0.2", "metrics.window=[0.1, 0.2]"]
    args = [
        "run",
        SMOKE,
        "--out",
        str(out),
        "--quiet",
        "--no-plots",
        *(a for v in sets for a in ("--set", v)),
    ]
    assert main(args) == 0
    return out


def _rig_with_profile(tmp_path: Path, profile_text: str) -> Path:
    """A copy of the shipped rig whose roller profile is ``profile_text``."""
    (tmp_path / "roller.prr").write_text(profile_text)
    rig = (
        (DATA_DIR / "rigs" / "mdm_1to5.toml").read_text().replace('"profiles/uic60_true.prr"', '"roller.prr"')
    )
    assert '"roller.prr"' in rig
    (tmp_path / "rig.toml").write_text(rig)
    return tmp_path / "rig.toml"


def _damaged_profile() -> str:
    lines = (DATA_DIR / "profiles" / "uic60_true.prr").read_text().splitlines()
    lines[len(lines) // 2] = "hello world"
    return "\n".join(lines) + "\n"


def test_a_damaged_profile_is_refused_by_validate_as_by_run(tmp_path: Path, capsys) -> None:
    rig = _rig_with_profile(tmp_path, _damaged_profile())
    assert main(["validate", str(rig)]) == 2
    assert "roller.prr" in capsys.readouterr().err
    scenario = (
        (DATA_DIR / "scenarios" / f"{SMOKE}.toml").read_text().replace('"rigs/mdm_1to5.toml"', f'"{rig}"')
    )
    (tmp_path / "scenario.toml").write_text(scenario)
    assert main(["validate", str(tmp_path / "scenario.toml")]) == 2
    err = capsys.readouterr().err
    assert "roller.prr" in err and "hello world" in err and "Traceback" not in err


def test_the_shipped_files_are_valid(capsys) -> None:
    assert main(["validate", str(DATA_DIR / "rigs" / "mdm_1to5.toml")]) == 0
    assert main(["validate", str(DATA_DIR / "vehicles" / "manchester_wagon.toml")]) == 0
    assert main(["validate", SMOKE]) == 0
    out = capsys.readouterr().out
    assert "roller profile read" in out and "wheel profile read" in out and "model built" in out


@pytest.mark.parametrize(
    ("setting", "message"),
    [
        ("hil.initial_omega=300", "limits.roller_speed"),  # the rig's roller speed limit
        ("hil.initial_omega=1e6", "largest initial wheel speed of the 3D rig model"),
    ],
)
def test_a_speed_the_rig_cannot_start_from_is_refused_by_validate(setting: str, message: str, capsys) -> None:
    assert main(["validate", SMOKE, "--set", setting]) == 2
    err = capsys.readouterr().err
    assert message in err and "initial_omega" in err and "pydantic" not in err and "RigModelConfig" not in err


def test_a_line_shorter_than_the_train_is_refused_by_validate(capsys) -> None:
    assert main(["validate", "braking_low_adhesion_smoke", "--set", "hil.line.length=10"]) == 2
    assert "shorter than the train" in capsys.readouterr().err


def test_a_patch_beyond_the_lines_end_is_refused() -> None:
    patch = "hil.line.patches=[{start = 100.0, end = 30000.0, mu_static = 0.05, mu_dynamic = 0.04}]"
    with pytest.raises(ConfigError, match="beyond the line's end"):
        load_scenario("braking_low_adhesion_smoke", [patch, "hil.line.length=20000"])
    load_scenario("braking_low_adhesion_smoke", [patch, "hil.line.length=30000"])


@pytest.mark.parametrize(
    ("command", "file", "message"),
    [
        ("run", "rigs/mdm_1to5.toml", "a rig file, not a scenario"),
        ("run", "vehicles/manchester_wagon.toml", "a vehicle file, not a scenario"),
        (
            "run",
            "sweeps/adhesion_speed_smoke.toml",
            "a sweep file, not a scenario: run it with 'rollerrig sweep",
        ),
        (
            "sweep",
            "scenarios/scenario1_hunting_smoke.toml",
            "a scenario file, not a sweep: run it with 'rollerrig run",
        ),
    ],
)
def test_a_file_of_another_kind_is_one_message_naming_its_kind(
    command: str, file: str, message: str, capsys
) -> None:
    assert main([command, str(DATA_DIR / file)]) == 2
    err = capsys.readouterr().err
    assert message in err and err.count("\n") == 1, err


def test_a_file_with_a_byte_order_mark_is_read(tmp_path: Path) -> None:
    """Windows editors start UTF-8 files with a BOM, which tomllib refuses as a syntax error."""
    text = (DATA_DIR / "scenarios" / f"{SMOKE}.toml").read_text()
    (tmp_path / "bom.toml").write_bytes(
        b"\xef\xbb\xbf"
        + text.replace('"vehicles/', f'"{DATA_DIR}/vehicles/')
        .replace('"rigs/', f'"{DATA_DIR}/rigs/')
        .encode()
    )
    assert load_scenario(tmp_path / "bom.toml").config.name == SMOKE


def test_check_shows_why_a_run_has_no_metrics(short_run: Path, tmp_path: Path, capsys) -> None:
    out = tmp_path / "run"
    shutil.copytree(short_run, out)
    metrics = json.loads((out / "metrics.json").read_text())
    metrics["note"] = "braking metrics: the run has no brake command"
    (out / "metrics.json").write_text(json.dumps(metrics))
    main(["check", str(out)])
    assert "notes: braking metrics: the run has no brake command" in capsys.readouterr().out


def test_check_says_how_many_late_ticks_were_off_the_cpu(short_run: Path, tmp_path: Path, capsys) -> None:
    """A paced run's late ticks, split as the pacer counted them (``rollerrig.pacing``)."""
    out = tmp_path / "run"
    shutil.copytree(short_run, out)
    metrics = json.loads((out / "metrics.json").read_text())
    ticks, late, off_cpu = 2000, 7, 5
    metrics["pacing"] = {
        "pacing": "realtime", "ticks": ticks, "overruns": late, "overrun_share": late / ticks,
        "overruns_off_cpu": off_cpu, "own_overruns": late - off_cpu,
        "own_overrun_share": (late - off_cpu) / ticks,
        "worst_lateness_ms": 3.0, "idle_share": 0.5, "deferred_slices": 0, "forced_slices": 0,
    }  # fmt: skip
    (out / "metrics.json").write_text(json.dumps(metrics))
    main(["check", str(out)])
    printed = capsys.readouterr().out
    assert "of the 7 late ticks, 5 were late because the simulation thread was off its CPU" in printed
    assert "2 on the model's account" in printed


def test_fmu_export_refuses_a_scenario_whose_model_cannot_be_built(tmp_path: Path, capsys) -> None:
    """Before: the FMU was written and failed in the importer's initialisation, the reason only in
    its debug log."""
    out = tmp_path / "s.fmu"
    assert (
        main(["fmu", "export", SMOKE, "--part", "hil", "--out", str(out), "--set", "hil.initial_omega=300"])
        == 2
    )
    assert "limits.roller_speed" in capsys.readouterr().err and not out.exists()


@pytest.mark.parametrize(
    ("setting", "message"),
    [
        ('hil.adhesion.mu_static="0.05"', r"\[hil\.adhesion\.mu_static\] .*a number, got text.*'0\.05'"),
        ("hil.initial_omega=true", r"\[hil\.initial_omega\] .*expected a number, got a boolean \(got True\)"),
        ('output.plots="no"', r"\[output\.plots\] .*expected true or false, got text \(got 'no'\)"),
        ("output.plots=1", r"\[output\.plots\] .*expected true or false, got a number \(got 1\)"),
    ],
)
def test_a_value_of_the_wrong_kind_is_refused_not_converted(setting: str, message: str) -> None:
    """Before: pydantic converted them without a word (``initial_omega = true`` ran at 1 rad/s)."""
    with pytest.raises(ConfigError, match=message):
        load_scenario(SMOKE, [setting])


def test_a_whole_number_is_a_number() -> None:
    scenario = load_scenario(SMOKE, ["duration=2", "hil.initial_omega=150", "output.plots=false"])
    assert scenario.config.hil.initial_omega == 150.0 and scenario.config.output.plots is False


def test_check_says_which_criteria_ask_for_what_the_run_did_not_compute(short_run: Path, capsys) -> None:
    """Before: only rows of ``n/a FAIL`` (here the braking criteria of another scenario)."""
    assert main(["check", str(short_run), "--scenario", "braking_low_adhesion_smoke"]) == 1
    printed = capsys.readouterr().out
    assert "criteria (n/a) ask for what the run did not compute: braking.wheel_lock_time" in printed
    assert "the criteria of --scenario, not of the run" in printed
