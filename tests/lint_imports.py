"""lint-imports on the installed layout: ``python tests/lint_imports.py [--root DIR] [OPTIONS]``.

The contracts of pyproject.toml ``[tool.importlinter]`` name the installed modules
(``rollerrig.rig_model``, ``rollerrig.hil_blocks``, ``rollerrig.dashboard``, ``rollerrig.data``), but on
disk ``rig_model/``, ``hil_blocks/``, ``dashboard/`` and ``data/`` sit beside ``rollerrig/`` and are
mapped under it by ``[tool.setuptools.package-dir]``. Grimp, import-linter's graph builder, finds the
modules of the root package by walking its folder (following symbolic links), so run in the
repository it would see none of them. This script builds the installed layout as a view in a
temporary folder: ``rollerrig/`` holding a link to each entry of the repository's ``rollerrig/`` and,
for each ``rollerrig.NAME = "FOLDER"`` of package-dir, a link ``NAME -> FOLDER``; then it runs
``lint-imports`` there (import-linter puts its working folder first on ``sys.path``, so the view is
the ``rollerrig`` it imports), with the contracts of ``DIR/pyproject.toml``. Its exit status is
lint-imports'. ``--root`` (default: this repository) lets a test check a modified copy of the tree.
"""

from __future__ import annotations

import argparse
import os
import shutil
import subprocess
import sys
import tempfile
import tomllib
from pathlib import Path

REPO = Path(__file__).resolve().parent.parent


def build_view(root: Path, view: Path) -> Path:
    """Link the installed layout of ``root`` into ``view``; return ``view / "rollerrig"``."""
    package_dir = tomllib.loads((root / "pyproject.toml").read_text())["tool"]["setuptools"]["package-dir"]
    package = view / "rollerrig"
    package.mkdir(parents=True)
    for entry in (root / "rollerrig").iterdir():
        if entry.name != "__pycache__":
            (package / entry.name).symlink_to(entry)
    for name, folder in package_dir.items():
        parent, _, child = name.partition(".")
        if parent != "rollerrig" or not child or "." in child:
            raise ValueError(f"package-dir {name!r}: expected rollerrig.NAME, one level below rollerrig")
        (package / child).symlink_to(root / folder, target_is_directory=True)
    return package


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--root", type=Path, default=REPO, help="the source tree (default: this repository)")
    args, lint_args = parser.parse_known_args(argv)
    root = args.root.resolve()
    exe = shutil.which("lint-imports", path=str(Path(sys.executable).parent)) or "lint-imports"
    with tempfile.TemporaryDirectory(prefix="lint-imports-") as tmp:
        build_view(root, Path(tmp))
        env = {k: v for k, v in os.environ.items() if k != "PYTHONPATH"}
        cmd = [exe, "--config", str(root / "pyproject.toml"), "--no-cache", *lint_args]
        return subprocess.run(cmd, cwd=tmp, env=env).returncode


if __name__ == "__main__":
    raise SystemExit(main())
