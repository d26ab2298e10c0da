"""Architecture rule (DESIGN.md): hil_blocks and the light parts of rig_model never import Exudyn."""

from __future__ import annotations

import pkgutil
import subprocess
import sys

import hil_blocks

LIGHT_RIG_MODULES = ["rig_model", "rig_model.config", "rig_model.scaling"]


def test_hil_blocks_do_not_import_exudyn() -> None:
    modules = [f"hil_blocks.{m.name}" for m in pkgutil.iter_modules(hil_blocks.__path__)]
    code = (
        "import importlib, sys\n"
        f"for m in {modules + LIGHT_RIG_MODULES!r}: importlib.import_module(m)\n"
        "print('exudyn' in sys.modules)\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "False"
