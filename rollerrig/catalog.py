"""Which scenarios and sweeps are available: ``rollerrig list``.

Shipped: ``DATA_DIR/scenarios/*.toml`` (run them by name) and ``DATA_DIR/sweeps/*.toml``.
Local, below a folder (the current one): scenario files in the folder itself (a TOML file with
``name`` and ``duration``), in its ``scenarios/`` and ``sweeps/`` folders, and in those of its
subfolders (a working folder written by ``rollerrig init``). Local scenarios are validated
(vehicle, rig and profile files included), so an edit that broke one shows in the list.
"""

from __future__ import annotations

import tomllib
from dataclasses import dataclass
from pathlib import Path
from typing import Literal

from rollerrig.rig_model.base.config import DATA_DIR, ConfigError
from rollerrig.scenario import SCENARIO_DIR, load_scenario

#: The shipped campaign files (``rollerrig sweep``).
SWEEP_DIR = DATA_DIR / "sweeps"

__all__ = [
    "SWEEP_DIR",
    "CatalogEntry",
    "format_catalog",
    "is_scenario_file",
    "local_entries",
    "shipped_entries",
]


@dataclass(frozen=True)
class CatalogEntry:
    """One scenario or sweep file: ``problem`` is the first line of its validation error (local
    scenarios) or of its TOML error, None when it loads."""

    kind: Literal["scenario", "sweep"]
    path: Path
    description: str
    shipped: bool
    problem: str | None = None


def _entry(kind: Literal["scenario", "sweep"], path: Path, shipped: bool) -> CatalogEntry:
    try:
        with path.open("rb") as fh:
            data = tomllib.load(fh)
    except (OSError, tomllib.TOMLDecodeError) as exc:
        return CatalogEntry(kind, path, "", shipped, f"unreadable: {exc}")
    description = str(data.get("description", ""))
    if kind == "scenario" and "duration" in data:  # what tells a smoke variant from its full run
        description = f"[{data.get('backend', '3d')}, {data['duration']:g} s] {description}"
    problem = None
    if kind == "scenario" and not shipped:
        try:
            load_scenario(path)
        except ConfigError as exc:
            problem = str(exc).splitlines()[0]
    return CatalogEntry(kind, path, description, shipped, problem)


def _tomls(folder: Path) -> list[Path]:
    return sorted(folder.glob("*.toml")) if folder.is_dir() else []


def shipped_entries() -> list[CatalogEntry]:
    """The shipped scenarios and sweeps (a missing sweeps folder gives none)."""
    return [_entry("scenario", p, True) for p in _tomls(SCENARIO_DIR)] + [
        _entry("sweep", p, True) for p in _tomls(SWEEP_DIR)
    ]


def is_scenario_file(path: Path) -> bool:
    """A readable TOML file with a ``name`` and a ``duration`` (a scenario, not the vehicle.toml
    or rig.toml beside a results folder's config.toml)."""
    try:
        with path.open("rb") as fh:
            data = tomllib.load(fh)
    except (OSError, tomllib.TOMLDecodeError):
        return False
    return "name" in data and "duration" in data


_LOCAL_FOLDERS: tuple[tuple[str, Literal["scenario", "sweep"]], ...] = (
    ("scenarios", "scenario"),
    ("sweeps", "sweep"),
)


def local_entries(folder: Path) -> list[CatalogEntry]:
    """The scenarios and sweeps below ``folder`` (module docstring), shipped files excluded."""
    folder = Path(folder)
    roots = [folder, *sorted(p for p in folder.iterdir() if p.is_dir() and not p.name.startswith("."))]
    entries = [_entry("scenario", p, False) for p in _tomls(folder) if is_scenario_file(p)]
    shipped = {SCENARIO_DIR.resolve(), SWEEP_DIR.resolve()}
    for root in roots:
        for sub, kind in _LOCAL_FOLDERS:
            if (root / sub).resolve() not in shipped:
                entries += [_entry(kind, p, False) for p in _tomls(root / sub)]
    return entries


def _display_path(path: Path, cwd: Path) -> str:
    return str(path.relative_to(cwd)) if path.is_relative_to(cwd) else str(path)


def format_catalog(entries: list[CatalogEntry], cwd: Path) -> str:
    """The text of ``rollerrig list``: shipped scenarios by name, local ones by path, sweeps."""
    lines: list[str] = []
    groups = (
        ("scenario", True, f"Shipped scenarios ({SCENARIO_DIR}; rollerrig run NAME):"),
        ("sweep", True, f"Shipped sweeps ({SWEEP_DIR}):"),
        ("scenario", False, f"Local scenarios (below {cwd}; rollerrig run PATH):"),
        ("sweep", False, f"Local sweeps (below {cwd}):"),
    )
    for kind, shipped, title in groups:
        group = [e for e in entries if e.kind == kind and e.shipped == shipped]
        lines.append(title)
        if not group:
            lines.append("  (none)")
        labels = [e.path.stem if shipped else _display_path(e.path, cwd) for e in group]
        width = max((len(s) for s in labels), default=0)
        for label, e in zip(labels, group, strict=True):
            text = f"INVALID: {e.problem}" if e.problem else e.description
            lines.append(f"  {label.ljust(width)}  {text}".rstrip())
        lines.append("")
    return "\n".join(lines).rstrip() + "\n"
