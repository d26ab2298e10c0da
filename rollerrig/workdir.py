"""A working folder of editable parameter files: ``rollerrig init DIR``.

``init_working_folder(DIR)`` writes copies of the shipped vehicles, rigs, profiles (with their
licence notes), scenarios and sweeps (:data:`COPIED_FOLDERS`) and a README::

    DIR/README.md                     what to edit and how to run it
    DIR/vehicles/manchester_wagon.toml     [wheel_profile] file = "../profiles/MBench_S1002_v3.prw"
    DIR/rigs/mdm_1to5.toml                 [roller.profile] file = "../profiles/uic60_true.prr"
    DIR/profiles/...
    DIR/scenarios/scenario1_hunting.toml   vehicle = "../vehicles/manchester_wagon.toml"
                                           rig = "../rigs/mdm_1to5.toml"
    DIR/sweeps/...                         base scenarios -> "../scenarios/<name>.toml"

Every reference between the copies is rewritten relative to the file that holds it (the files
resolve references relative to themselves first, :func:`rollerrig.rig_model.base.config.resolve_reference`),
so ``rollerrig run DIR/scenarios/<name>.toml`` uses the edited copies and the folder can be moved
as a whole. Comments and layout of the files are kept (``tomlkit``). A scenario that relies on
the default vehicle or rig gets the key written out. In a sweep, every string value of its
tables (not inside arrays) that names a shipped scenario (``scenario1_hunting``) or a copied file
(``scenarios/x.toml``) is rewritten; a sweep loader resolves it with
:func:`rollerrig.scenario.resolve_scenario_path` and ``base`` = the sweep's folder.

An existing non-empty DIR is refused unless ``force``; then the files written here replace their
namesakes and every other file in DIR stays. Everything is prepared before the first file is
written, so a failure writes nothing.
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any

import tomlkit
from tomlkit.items import Table

from rollerrig import __version__
from rollerrig.rig_model.base.config import DATA_DIR, ConfigError
from rollerrig.scenario import ScenarioConfig

#: The shipped folders copied into a working folder (``contact/`` holds model tables, not
#: parameters, and is not copied). A folder missing from the shipped data is skipped.
COPIED_FOLDERS = ("vehicles", "rigs", "profiles", "scenarios", "sweeps")

#: The references of each kind of file: (table path, key) pairs; None: scan every string (sweeps).
REFERENCE_KEYS: dict[str, tuple[tuple[tuple[str, ...], str], ...] | None] = {
    "vehicles": ((("wheel_profile",), "file"),),
    "rigs": ((("roller", "profile"), "file"),),
    "scenarios": (((), "vehicle"), ((), "rig")),
    "sweeps": None,
}

README = """\
# rollerrig working folder

Copies of the parameter files shipped with rollerrig {version}, yours to edit. Each file
refers to the others relative to its own location, so edits here take effect and the folder
can be moved as a whole:

- `scenarios/*.toml`: the experiments (duration, HIL loop `[hil]`, solver, disturbances,
  metrics window, `[acceptance]`); `vehicle = "../vehicles/..."` and `rig = "../rigs/..."` name
  the files below.
- `vehicles/*.toml`: the full-scale vehicle (masses, inertias, suspensions); its
  `[wheel_profile] file` names a file in `profiles/`.
- `rigs/*.toml`: the scaled rig (scale factor, rollers, material, actuator limits); its
  `[roller.profile] file` names a file in `profiles/`.
- `profiles/`: wheel and roller profiles (see `profiles/README.md` for their source and licence).
- `sweeps/*.toml`: campaigns over a base scenario in `scenarios/` (when rollerrig ships any).

Run and inspect, from this folder:

    rollerrig validate scenarios/scenario1_hunting_smoke.toml
    rollerrig run scenarios/scenario1_hunting_smoke.toml --set hil.adhesion.mu_static=0.04
    rollerrig report results/scenario1_hunting_smoke --out report.html
    rollerrig list

A reference that is not found beside the file falls back to the shipped file of that name
(`vehicles/manchester_wagon.toml`). Every run writes its resolved config and the versions that
produced it (`metrics.json`, "provenance") into its results folder.
"""

__all__ = ["COPIED_FOLDERS", "init_working_folder"]


def _shipped_file(value: str, naming_file: Path, data_dir: Path, scenario_names: bool = False) -> Path | None:
    """The shipped file (relative to ``data_dir``) that the reference ``value`` in the shipped
    file ``naming_file`` resolves to, when it is one of the copied files; None otherwise (the
    value is kept as written). ``scenario_names``: a bare shipped scenario name counts too."""
    p = Path(value)
    if p.is_absolute() or not value:
        return None
    candidates = [naming_file.parent / p, data_dir / p]
    if scenario_names:
        candidates += [data_dir / "scenarios" / p, data_dir / "scenarios" / f"{p}.toml"]
    for candidate in candidates:
        if candidate.is_file():
            rel = candidate.resolve().relative_to(data_dir.resolve())
            return rel if rel.parts[0] in COPIED_FOLDERS else None
    return None


def _relative_copy(rel: Path, copy_file: Path, target: Path) -> str:
    """The reference from ``copy_file`` to the copy of the shipped file ``rel``."""
    return Path(os.path.relpath(target / rel, copy_file.parent)).as_posix()


def _rewrite_strings(table: Any, naming_file: Path, copy_file: Path, target: Path, data_dir: Path) -> None:
    """Rewrite, in every table of a sweep, string values that name a copied shipped file."""
    for key, value in table.items():
        if isinstance(value, Table | dict):
            _rewrite_strings(value, naming_file, copy_file, target, data_dir)
        elif isinstance(value, str):
            rel = _shipped_file(value, naming_file, data_dir, scenario_names=True)
            if rel is not None:
                table[key] = _relative_copy(rel, copy_file, target)


def _rewritten(folder: str, src: Path, copy_file: Path, target: Path, data_dir: Path) -> str:
    """The text of the copy of the shipped TOML file ``src`` with its references rewritten."""
    text = src.read_text()
    try:
        doc = tomlkit.parse(text)
    except tomlkit.exceptions.ParseError as exc:
        raise ConfigError(f"{src}: TOML syntax error: {exc}") from None
    keys = REFERENCE_KEYS[folder]
    if keys is None:
        _rewrite_strings(doc, src, copy_file, target, data_dir)
        return tomlkit.dumps(doc)
    for tables, key in keys:
        node: Any = doc
        for name in tables:
            node = node.get(name)
            if node is None:
                break
        if node is None:
            continue
        value = node.get(key)
        if value is None and folder == "scenarios":
            value = ScenarioConfig.model_fields[key].default  # the default vehicle / rig
        if value is None:
            continue
        rel = _shipped_file(str(value), src, data_dir)
        if rel is not None:
            node[key] = _relative_copy(rel, copy_file, target)
    return tomlkit.dumps(doc)


def init_working_folder(target: str | Path, force: bool = False, data_dir: Path = DATA_DIR) -> list[Path]:
    """Write the working folder ``target`` (module docstring) from the shipped ``data_dir``;
    returns the files written. :class:`ConfigError` (nothing written) when ``target`` is a file,
    or an existing non-empty folder without ``force``."""
    target = Path(target)
    if target.exists() and not target.is_dir():
        raise ConfigError(f"{target}: exists and is not a folder")
    if target.is_dir() and any(target.iterdir()) and not force:
        raise ConfigError(
            f"{target}: folder exists and is not empty; nothing written "
            f"('rollerrig init {target} --force' replaces the files init writes, other files stay)"
        )
    contents: dict[Path, bytes] = {}
    for folder in COPIED_FOLDERS:
        src_dir = data_dir / folder
        if not src_dir.is_dir():
            continue
        for src in sorted(p for p in src_dir.rglob("*") if p.is_file() and "__pycache__" not in p.parts):
            rel = src.relative_to(data_dir)
            copy_file = target / rel
            if src.suffix == ".toml" and folder in REFERENCE_KEYS:
                contents[rel] = _rewritten(folder, src, copy_file, target, data_dir).encode()
            else:
                contents[rel] = src.read_bytes()
    contents[Path("README.md")] = README.format(version=__version__).encode()
    written = []
    for rel, data in contents.items():
        path = target / rel
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_bytes(data)
        written.append(path)
    return written
