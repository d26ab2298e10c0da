"""``rollerrig init DIR`` (rollerrig/workdir.py) and ``rollerrig list`` (rollerrig/catalog.py).

Checks: the working folder holds every shipped vehicle, rig, profile (licence notes included)
and scenario; each copied TOML parses to the shipped content except its references, which now
name the copies relative to the copy (independently resolved here with os.path); comments are
kept; edits of the copies (vehicle, profile file) are what a run uses and what its results
folder records; the folder still works after being moved; an existing folder is refused
without --force (nothing changes) and --force keeps the user's other files; a sweep's
references to shipped scenarios are rewritten and a missing sweeps folder is fine; ``list``
shows shipped and local scenarios and flags a broken local one.
"""

from __future__ import annotations

import json
import os
import shutil
import tomllib
from pathlib import Path

import pytest

from rollerrig.cli import main
from rollerrig.rig_model.base.config import DATA_DIR
from rollerrig.scenario import load_scenario
from rollerrig.workdir import COPIED_FOLDERS, init_working_folder

SHORT_2D = ["backend=2d", "duration=1.2", "metrics.window=[0.8, 1.2]"]
REFERENCES = {  # folder -> dotted keys that name other files
    "vehicles": ["wheel_profile.file"],
    "rigs": ["roller.profile.file"],
    "scenarios": ["vehicle", "rig"],
}


def _sets(items: list[str]) -> list[str]:
    return [a for s in items for a in ("--set", s)]


def _get(data: dict, dotted: str):
    for part in dotted.split("."):
        data = data.get(part, {}) if isinstance(data, dict) else {}
    return data or None


def _pop(data: dict, dotted: str) -> None:
    *tables, key = dotted.split(".")
    for part in tables:
        data = data[part]
    data.pop(key, None)


@pytest.fixture()
def work(tmp_path: Path) -> Path:
    code = main(["init", str(tmp_path / "work")])
    assert code == 0
    return tmp_path / "work"


def test_init_copies_every_shipped_file(work: Path) -> None:
    shipped = {
        p.relative_to(DATA_DIR)
        for folder in COPIED_FOLDERS
        if (DATA_DIR / folder).is_dir()
        for p in (DATA_DIR / folder).rglob("*")
        if p.is_file()
    }
    assert shipped >= {Path("profiles/README.md"), Path("profiles/LICENSE-CONTACT-Apache-2.0.md")}
    written = {p.relative_to(work) for p in work.rglob("*") if p.is_file()}
    assert written == shipped | {Path("README.md")}
    assert not (work / "contact").exists()
    for rel in shipped:
        if rel.suffix != ".toml":
            assert (work / rel).read_bytes() == (DATA_DIR / rel).read_bytes(), rel


def test_copies_refer_to_each_other_and_keep_their_comments(work: Path) -> None:
    for folder, keys in REFERENCES.items():
        for src in sorted((DATA_DIR / folder).glob("*.toml")):
            copy = work / folder / src.name
            original, copied = tomllib.loads(src.read_text()), tomllib.loads(copy.read_text())
            for key in keys:
                ref = _get(copied, key)
                assert ref is not None and not os.path.isabs(ref), (copy, key)
                target = Path(os.path.normpath(copy.parent / ref))
                assert target.is_relative_to(work) and target.is_file(), (copy, key, ref)
                shipped_ref = _get(original, key)
                if shipped_ref is not None:  # the same file, copied
                    assert target.name == Path(shipped_ref).name
                _pop(original, key)
                _pop(copied, key)
            assert copied == original, copy
            comments = [ln.strip() for ln in src.read_text().splitlines() if ln.strip().startswith("#")]
            assert all(c in copy.read_text() for c in comments), copy


def test_edited_copies_are_used_and_recorded(work: Path, tmp_path: Path, monkeypatch) -> None:
    vehicle = work / "vehicles" / "manchester_wagon.toml"
    text = vehicle.read_text()
    vehicle.write_text(
        text.replace('file = "../profiles/MBench_S1002_v3.prw"', 'file = "../profiles/my_wheel.prw"')
    )
    shutil.copyfile(work / "profiles" / "MBench_S1002_v3.prw", work / "profiles" / "my_wheel.prw")
    scenario = load_scenario(work / "scenarios" / "scenario1_hunting_smoke.toml")
    assert Path(scenario.vehicle.wheel_profile.file) == (work / "profiles" / "my_wheel.prw").resolve()
    assert Path(scenario.rig.roller.profile.file) == (work / "profiles" / "uic60_true.prr").resolve()
    assert scenario.config.vehicle == str((work / "vehicles" / "manchester_wagon.toml").resolve())

    monkeypatch.chdir(tmp_path)
    out = tmp_path / "results" / "edited"
    copy = "work/scenarios/scenario1_hunting_smoke.toml"
    assert (
        main(
            [
                "run",
                copy,
                "--out",
                str(out),
                "--quiet",
                "--set",
                "hil.adhesion.mu_static=0.04",
                *_sets(SHORT_2D),
            ]
        )
        == 0
    )
    assert tomllib.loads((out / "config.toml").read_text())["hil"]["adhesion"]["mu_static"] == 0.04
    recorded = tomllib.loads((out / "vehicle.toml").read_text())["wheel_profile"]["file"]
    assert recorded == "wheel_profile.prw"  # outside the shipped data: copied beside the results
    assert (out / "wheel_profile.prw").read_bytes() == (work / "profiles" / "my_wheel.prw").read_bytes()
    again = load_scenario(out / "config.toml")
    assert Path(again.vehicle.wheel_profile.file) == (out / "wheel_profile.prw").resolve()


def test_rig_profile_outside_the_shipped_data_is_copied(work: Path, tmp_path: Path) -> None:
    out = tmp_path / "r"
    assert (
        main(
            [
                "run",
                str(work / "scenarios" / "scenario1_hunting_smoke.toml"),
                "--out",
                str(out),
                "--quiet",
                *_sets(SHORT_2D),
            ]
        )
        == 0
    )
    rig = tomllib.loads((out / "rig.toml").read_text())
    assert rig["roller"]["profile"]["file"] == "roller_profile.prr"
    assert (out / "roller_profile.prr").read_bytes() == (
        DATA_DIR / "profiles" / "uic60_true.prr"
    ).read_bytes()
    shipped = tmp_path / "s"
    assert main(["run", "scenario1_hunting_smoke", "--out", str(shipped), "--quiet", *_sets(SHORT_2D)]) == 0
    assert (
        tomllib.loads((shipped / "rig.toml").read_text())["roller"]["profile"]["file"]
        == "profiles/uic60_true.prr"
    )
    assert not (shipped / "roller_profile.prr").exists()
    a, b = (json.loads((d / "metrics.json").read_text()) for d in (out, shipped))
    assert a["provenance"]["config_hash"] == b["provenance"]["config_hash"]  # same content, other place


def test_a_moved_working_folder_still_works(work: Path, tmp_path: Path) -> None:
    moved = tmp_path / "elsewhere" / "renamed"
    moved.parent.mkdir()
    work.rename(moved)
    s = load_scenario(moved / "scenarios" / "scenario2_imbalance_filter.toml")
    assert Path(s.config.vehicle).is_relative_to(moved.resolve())
    assert Path(s.rig.roller.profile.file).is_relative_to(moved.resolve())


def test_existing_folder_refused_without_force(work: Path, capsys) -> None:
    scenario = work / "scenarios" / "scenario1_hunting.toml"
    scenario.write_text(scenario.read_text().replace("duration = 8.0", "duration = 3.0"))
    mine = work / "my_notes.txt"
    mine.write_text("keep me")
    assert main(["init", str(work)]) == 2
    err = capsys.readouterr().err
    assert err.count("error:") == 1 and "not empty" in err and "--force" in err
    assert "duration = 3.0" in scenario.read_text()
    assert main(["init", str(work), "--force"]) == 0
    assert "duration = 8.0" in scenario.read_text() and mine.read_text() == "keep me"
    (work.parent / "a_file").write_text("x")
    assert main(["init", str(work.parent / "a_file")]) == 2
    assert "not a folder" in capsys.readouterr().err


def test_empty_existing_folder_is_fine(tmp_path: Path) -> None:
    (tmp_path / "empty").mkdir()
    assert main(["init", str(tmp_path / "empty")]) == 0
    assert (tmp_path / "empty" / "scenarios" / "scenario1_hunting.toml").is_file()


def test_sweeps_refer_to_the_copied_scenarios(tmp_path: Path) -> None:
    data = tmp_path / "data"
    shutil.copytree(DATA_DIR / "scenarios", data / "scenarios")
    shutil.copytree(DATA_DIR / "vehicles", data / "vehicles")
    (data / "sweeps").mkdir()
    (data / "sweeps" / "mu.toml").write_text(
        "# a campaign\n"
        'name = "mu"\n'
        'scenario = "scenario1_hunting_smoke"  # the base scenario\n'
        "[axes]\n"
        'other = "scenarios/scenario2_imbalance_filter.toml"\n'
        'label = "not a file"\n'
        '"hil.adhesion.mu_static" = [0.02, 0.05]\n'
    )
    written = init_working_folder(tmp_path / "w", data_dir=data)
    assert tmp_path / "w" / "sweeps" / "mu.toml" in written
    text = (tmp_path / "w" / "sweeps" / "mu.toml").read_text()
    sweep = tomllib.loads(text)
    assert sweep["scenario"] == "../scenarios/scenario1_hunting_smoke.toml" and "# the base scenario" in text
    assert sweep["axes"]["other"] == "../scenarios/scenario2_imbalance_filter.toml"
    assert sweep["axes"]["label"] == "not a file" and sweep["name"] == "mu"
    assert (tmp_path / "w" / "sweeps" / sweep["scenario"]).resolve().is_file()
    assert not (tmp_path / "w" / "rigs").exists()  # a folder the data does not have is skipped


def test_list_shows_shipped_and_local(work: Path, tmp_path: Path, monkeypatch, capsys) -> None:
    loose = tmp_path / "mine.toml"
    loose.write_text(
        'name = "mine"\ndescription = "my loose scenario"\nduration = 1.0\nvehicle = "vehicles/none.toml"\n'
    )
    (tmp_path / "notes.toml").write_text('title = "not a scenario"\n')
    monkeypatch.chdir(tmp_path)
    assert main(["list"]) == 0
    out = capsys.readouterr().out
    shipped, local = out.split("Local scenarios")
    for p in sorted((DATA_DIR / "scenarios").glob("*.toml")):
        assert f"  {p.stem} " in shipped
    assert "Shipped sweeps" in shipped
    for p in sorted((work / "scenarios").glob("*.toml")):
        assert f"work/scenarios/{p.name}" in local
    assert "mine.toml" in local and "INVALID" in local and "vehicles/none.toml" in local
    assert "notes.toml" not in out
    assert main(["list", str(tmp_path / "missing")]) == 2


def test_dashboard_picker_offers_the_working_folder(work: Path, tmp_path: Path) -> None:
    from rollerrig.dashboard.scenario_state import scenario_files

    assert [p.name for p in scenario_files(work / "scenarios")] == sorted(
        p.name for p in (DATA_DIR / "scenarios").glob("*.toml")
    )
    out = tmp_path / "r"
    copy = str(work / "scenarios" / "scenario1_hunting_smoke.toml")
    assert main(["run", copy, "--out", str(out), "--quiet", "--no-plots", *_sets(SHORT_2D)]) == 0
    assert [p.name for p in scenario_files(out)] == ["config.toml"]  # not vehicle.toml, rig.toml


def test_broken_reference_names_the_file_and_key(work: Path, capsys) -> None:
    rig = work / "rigs" / "mdm_1to5.toml"
    rig.write_text(rig.read_text().replace("../profiles/uic60_true.prr", "../profiles/typo.prr"))
    assert main(["validate", str(rig)]) == 2
    err = capsys.readouterr().err
    assert (
        err.count("error:") == 1 and f"{rig.resolve()}: [roller.profile.file] '../profiles/typo.prr'" in err
    )
    assert "file not found" in err
    scenario = work / "scenarios" / "scenario1_hunting_smoke.toml"
    assert main(["validate", str(scenario)]) == 2
    assert "[roller.profile.file]" in capsys.readouterr().err


def test_scenario_names_relative_to_a_naming_file(work: Path, tmp_path: Path, monkeypatch) -> None:
    from rollerrig.scenario import resolve_scenario_path

    sweeps = work / "sweeps"
    sweeps.mkdir(exist_ok=True)
    monkeypatch.chdir(tmp_path)
    local = resolve_scenario_path("../scenarios/scenario1_hunting.toml", base=sweeps)
    assert local == sweeps / "../scenarios/scenario1_hunting.toml" and local.is_file()
    assert (
        resolve_scenario_path("scenario1_hunting", base=sweeps)
        == DATA_DIR / "scenarios" / "scenario1_hunting.toml"
    )
    assert resolve_scenario_path("work/scenarios/scenario1_hunting.toml", base=sweeps).is_file()  # cwd
