"""Where the shipped data is, what the wheel is made of (pyproject.toml) and under which names.

Checks: ``DATA_DIR`` is the folder of the package ``rollerrig.data`` as importlib.resources
finds it (here: the repository's data/, through the editable install), and everything else
reads the shipped data through it (the Kalker table, the scenarios); the ``packages`` list of
pyproject.toml is exactly the code packages on disk, each under its installed name (``rig_model/``
is ``rollerrig.rig_model`` by ``package-dir``), so a new subpackage cannot be left out of the
wheel; the package-data patterns cover every data file. The names (issue 18): the editable install
resolves ``rollerrig.rig_model``, ``.hil_blocks``, ``.dashboard``, ``.data`` to the repository's
folders, the bare names import nothing from outside the checkout, and no file of the project
imports or names a module by its bare name. The wheel itself is built and installed (beside a
foreign ``dashboard``) in tests/test_wheel_install.py.
"""

from __future__ import annotations

import ast
import fnmatch
import re
import subprocess
import sys
import tomllib
from importlib.resources import files
from pathlib import Path

from rollerrig.rig_model.base.config import DATA_DIR
from rollerrig.rig_model.contact.kalker import KALKER_TABLE_FILE
from rollerrig.scenario import SCENARIO_DIR

ROOT = Path(__file__).resolve().parent.parent
PYPROJECT = tomllib.loads((ROOT / "pyproject.toml").read_text())
#: installed name -> the repository's folder (pyproject.toml [tool.setuptools.package-dir])
INSTALLED = {
    "rollerrig.rig_model": "rig_model",
    "rollerrig.hil_blocks": "hil_blocks",
    "rollerrig.dashboard": "dashboard",
    "rollerrig.data": "data",
}
BARE = ("rig_model", "hil_blocks", "dashboard", "rollerrig_data")  # rename_namespace: keep
#: the project's Python files: the packages, the tests (not the vendored third-party sources), the benchmarks
PROJECT_FILES = sorted(
    p
    for folder in ("rig_model", "hil_blocks", "dashboard", "data", "rollerrig", "tests", "benchmarks")
    for p in (ROOT / folder).rglob("*.py")
    if "__pycache__" not in p.parts and "third_party" not in p.parts
)


def test_data_dir_is_the_installed_data_package() -> None:
    assert Path(str(files("rollerrig.data"))).resolve() == DATA_DIR
    assert (ROOT / "data").resolve() == DATA_DIR
    assert KALKER_TABLE_FILE.is_relative_to(DATA_DIR) and KALKER_TABLE_FILE.is_file()
    assert SCENARIO_DIR == DATA_DIR / "scenarios"


def test_every_code_package_is_in_the_wheel() -> None:
    setuptools = PYPROJECT["tool"]["setuptools"]
    assert setuptools["package-dir"] == INSTALLED
    folders = {"rollerrig": "rollerrig", **INSTALLED}
    on_disk = {
        ".".join((name, *p.parent.relative_to(ROOT / folder).parts))
        for name, folder in folders.items()
        for p in (ROOT / folder).rglob("__init__.py")
        if "__pycache__" not in p.parts
    }
    assert set(setuptools["packages"]) == on_disk
    assert len(setuptools["packages"]) == len(on_disk)


def test_package_data_covers_every_data_file() -> None:
    patterns = PYPROJECT["tool"]["setuptools"]["package-data"]["rollerrig.data"]
    data = ROOT / "data"
    for path in data.rglob("*"):
        if path.is_file() and "__pycache__" not in path.parts and path.suffix != ".py":
            rel = path.relative_to(data).as_posix()
            assert any(fnmatch.fnmatch(rel, p) for p in patterns), f"data/{rel} is not in the wheel"


def test_the_editable_install_maps_the_installed_names_to_the_folders(tmp_path: Path) -> None:
    """From a folder outside the checkout (``-I``: no PYTHONPATH, no current folder on sys.path), the
    installed names are the repository's folders and every bare name fails to import."""
    code = (
        "import importlib, sys\n"
        f"for name in {sorted(INSTALLED)!r}: print(importlib.import_module(name).__file__)\n"
        f"for name in {BARE!r}:\n"
        "    try: importlib.import_module(name)\n"
        "    except ModuleNotFoundError: print('missing', name)\n"
        "    else: print('found', name)\n"
    )
    out = subprocess.run([sys.executable, "-I", "-c", code], cwd=tmp_path, capture_output=True, text=True)
    assert out.returncode == 0, out.stderr
    lines = out.stdout.splitlines()
    assert lines[: len(INSTALLED)] == [str(ROOT / INSTALLED[n] / "__init__.py") for n in sorted(INSTALLED)]
    assert lines[len(INSTALLED) :] == [f"missing {name}" for name in BARE]


def _bare_names(path: Path) -> list[str]:
    """``line: text`` of each import of a bare name in ``path``, and of each string that names a
    module by a bare dotted name (the contact package or the dashboard's app under their folders'
    names; not a file name ``"dashboard.log"``, not the folder ``"rig_model"``)."""
    dotted = re.compile(rf"^({'|'.join(BARE)})\.[a-z_]\w*(\.\w+)*$")
    files = re.compile(r"\.(py|log|md|toml|csv|txt|json|html|png|npz)$")
    found = []
    for node in ast.walk(ast.parse(path.read_text(), filename=str(path))):
        if isinstance(node, ast.Import):
            names = [alias.name for alias in node.names]
        elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
            names = [node.module]
        elif isinstance(node, ast.Constant) and isinstance(node.value, str):
            value = node.value
            names = [value] if dotted.match(value) and not files.search(value) else []
        else:
            continue
        found += [f"{node.lineno}: {n}" for n in names if n.split(".")[0] in BARE]
    return found


def test_no_file_of_the_project_uses_a_bare_module_name() -> None:
    assert len(PROJECT_FILES) > 150
    found = {str(p.relative_to(ROOT)): _bare_names(p) for p in PROJECT_FILES}
    assert {path: names for path, names in found.items() if names} == {}


def test_the_bare_name_check_finds_a_bare_name(tmp_path: Path) -> None:
    sample = tmp_path / "sample.py"
    lines = [
        "import rig_model.contact",  # rename_namespace: keep
        "from hil_blocks import wsp",  # rename_namespace: keep
        "import importlib",
        "importlib.import_module('dashboard.app')",  # rename_namespace: keep
        "LOG = 'dashboard.log'",
        "FOLDER = 'rig_model'",
        "from rollerrig.dashboard import app",
    ]
    sample.write_text("\n".join(lines) + "\n")
    found = [
        "1: rig_model.contact",  # rename_namespace: keep
        "2: hil_blocks",
        "4: dashboard.app",  # rename_namespace: keep
    ]
    assert _bare_names(sample) == found
