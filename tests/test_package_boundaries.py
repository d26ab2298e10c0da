"""The layer rules (DESIGN.md, pyproject.toml [tool.importlinter]): the contracts hold, and a
wrong import breaks them; the base layer and the HIL blocks never load Exudyn."""

from __future__ import annotations

import importlib
import pkgutil
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

import rollerrig.hil_blocks
import rollerrig.rig_model.base

ROOT = Path(__file__).resolve().parent.parent


def _lint_imports(cwd: Path) -> subprocess.CompletedProcess[str]:
    exe = shutil.which("lint-imports", path=str(Path(sys.executable).parent)) or "lint-imports"
    return subprocess.run([exe, "--no-cache"], cwd=cwd, capture_output=True, text=True)


def test_layer_contracts_hold() -> None:
    out = _lint_imports(ROOT)
    assert out.returncode == 0, out.stdout + out.stderr
    assert "BROKEN" not in out.stdout and "KEPT" in out.stdout


def test_a_wrong_import_breaks_a_contract(tmp_path: Path) -> None:
    """A copy of the tree where the contact model imports the HIL diagram: lint-imports fails."""
    for name in ("rig_model", "hil_blocks", "rollerrig", "dashboard"):
        shutil.copytree(ROOT / name, tmp_path / name, ignore=shutil.ignore_patterns("__pycache__"))
    shutil.copy(ROOT / "pyproject.toml", tmp_path / "pyproject.toml")
    contact = tmp_path / "rig_model" / "contact" / "detection.py"
    contact.write_text(
        contact.read_text() + "\nfrom rollerrig.hil_blocks.diagram import HilDiagram  # noqa: E402\n"
    )
    out = _lint_imports(tmp_path)
    assert out.returncode != 0 and "BROKEN" in out.stdout, out.stdout


def test_blocks_and_base_do_not_load_exudyn() -> None:
    modules = [f"rollerrig.hil_blocks.{m.name}" for m in pkgutil.iter_modules(rollerrig.hil_blocks.__path__)]
    modules += [
        f"rollerrig.rig_model.base.{m.name}" for m in pkgutil.iter_modules(rollerrig.rig_model.base.__path__)
    ]
    code = (
        "import importlib, sys\n"
        f"for m in {modules!r}: importlib.import_module(m)\n"
        "print('exudyn' in sys.modules, 'numba' in sys.modules)\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True, cwd=ROOT)
    assert out.stdout.strip() == "False False"


@pytest.mark.parametrize(
    "old_path",
    [
        "rollerrig.rig_model.cli",
        "rollerrig.rig_model.hil_loop",
        "rollerrig.rig_model.results",
        "rollerrig.rig_model.scenario",
        "rollerrig.rig_model.scaling",
    ],
)
def test_the_deprecated_re_exports_are_gone(old_path: str) -> None:
    """Each public name has one home (docs/architecture.md); the old shims drew arrows up the layers."""
    with pytest.raises(ModuleNotFoundError):
        importlib.import_module(old_path)


def test_the_rig_config_re_exports_no_base_name() -> None:
    """rollerrig.rig_model.config exports the rig model's options only; the base names live in
    rollerrig.rig_model.base."""
    import rollerrig.rig_model.config as rig_config

    for name in rig_config.__all__:
        assert getattr(rig_config, name).__module__ == "rollerrig.rig_model.config", name
