"""Where the shipped data is and what the wheel is made of (pyproject.toml).

Checks: ``DATA_DIR`` is the folder of the package ``rollerrig.data`` as importlib.resources
finds it (here: the repository's data/, through the editable install), and everything else
reads the shipped data through it (the Kalker table, the scenarios); the ``packages`` list of
pyproject.toml is exactly the code packages on disk plus ``rollerrig.data``, so a new
subpackage cannot be left out of the wheel; the package-data patterns cover every data file.
The wheel itself is built and installed in tests/test_wheel_install.py.
"""

from __future__ import annotations

import fnmatch
import tomllib
from importlib.resources import files
from pathlib import Path

from rollerrig.rig_model.base.config import DATA_DIR
from rollerrig.rig_model.contact.kalker import KALKER_TABLE_FILE
from rollerrig.scenario import SCENARIO_DIR

ROOT = Path(__file__).resolve().parent.parent
PYPROJECT = tomllib.loads((ROOT / "pyproject.toml").read_text())
CODE_ROOTS = ("rig_model", "hil_blocks", "rollerrig", "dashboard")


def test_data_dir_is_the_installed_data_package() -> None:
    assert Path(str(files("rollerrig.data"))).resolve() == DATA_DIR
    assert (ROOT / "data").resolve() == DATA_DIR
    assert KALKER_TABLE_FILE.is_relative_to(DATA_DIR) and KALKER_TABLE_FILE.is_file()
    assert SCENARIO_DIR == DATA_DIR / "scenarios"


def test_every_code_package_is_in_the_wheel() -> None:
    on_disk = {
        ".".join(p.parent.relative_to(ROOT).parts)
        for root in CODE_ROOTS
        for p in (ROOT / root).rglob("__init__.py")
        if "__pycache__" not in p.parts
    }
    setuptools = PYPROJECT["tool"]["setuptools"]
    assert set(setuptools["packages"]) == on_disk | {"rollerrig.data"}
    assert setuptools["package-dir"] == {"rollerrig.data": "data"}


def test_package_data_covers_every_data_file() -> None:
    patterns = PYPROJECT["tool"]["setuptools"]["package-data"]["rollerrig.data"]
    data = ROOT / "data"
    for path in data.rglob("*"):
        if path.is_file() and "__pycache__" not in path.parts and path.suffix != ".py":
            rel = path.relative_to(data).as_posix()
            assert any(fnmatch.fnmatch(rel, p) for p in patterns), f"data/{rel} is not in the wheel"
