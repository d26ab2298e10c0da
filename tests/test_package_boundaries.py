"""The layer rules (DESIGN.md, pyproject.toml [tool.importlinter]): the contracts hold, and a
wrong import breaks them; the base layer and the HIL blocks never load Exudyn. lint-imports runs on
the installed layout through tests/lint_imports.py (rig_model/ etc. are rollerrig.rig_model etc.)."""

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


def _lint_imports(root: Path) -> subprocess.CompletedProcess[str]:
    script = ROOT / "tests" / "lint_imports.py"
    return subprocess.run([sys.executable, str(script), "--root", str(root)], capture_output=True, text=True)


def test_layer_contracts_hold() -> None:
    out = _lint_imports(ROOT)
    assert out.returncode == 0, out.stdout + out.stderr
    assert "BROKEN" not in out.stdout and "KEPT" in out.stdout


@pytest.mark.parametrize(
    ("module", "line"),
    [
        # the hardware imports a HIL block (the two are independent)
        ("rig_model/contact/detection.py", "from rollerrig.hil_blocks.diagram import HilDiagram"),
        # the experiment layer imports the dashboard (the layer above it)
        ("rollerrig/simulation.py", "from rollerrig.dashboard.history import SignalHistory"),
        # a new module of rollerrig/ that the layers contract does not list (exhaustive)
        ("rollerrig/unlisted.py", "import math"),
    ],
)
def test_a_wrong_import_breaks_a_contract(tmp_path: Path, module: str, line: str) -> None:
    """A copy of the tree with one wrong import, or one module without a layer: lint-imports fails."""
    for name in ("rig_model", "hil_blocks", "rollerrig", "dashboard", "data"):
        shutil.copytree(ROOT / name, tmp_path / name, ignore=shutil.ignore_patterns("__pycache__"))
    shutil.copy(ROOT / "pyproject.toml", tmp_path / "pyproject.toml")
    path = tmp_path / module
    path.write_text((path.read_text() if path.exists() else "") + f"\n{line}  # noqa: E402\n")
    out = _lint_imports(tmp_path)
    assert out.returncode != 0 and "BROKEN" in out.stdout, out.stdout + out.stderr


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
