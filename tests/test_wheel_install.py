"""The wheel as a user gets it: built, installed into a fresh venv, used from a folder outside the
repository (issue 14), and installed beside another distribution's ``dashboard`` (issue 18).

``python -m build --wheel`` from a copy of the source tree; the wheel must carry every shipped
data file (``data/`` as the package ``rollerrig.data``) and no test or benchmark. A scratch venv
(``python -m venv``) gets the wheel with ``pip install`` (its dependencies from the package index,
through pip's cache), then, from an empty scratch folder with the repository nowhere on the path:
``rollerrig list``, ``validate``, a short 2D run, ``init`` and a run of the working folder's copy
with ``--set`` (its edited vehicle must be the one used), ``report`` of both runs, and the
dashboard started on a free port, its page fetched and the server stopped. About 1.5 minutes,
mostly the install; the wheel size and install time are printed by ``benchmarks/install.py``.

The names: the wheel's only top-level package is ``rollerrig`` (``rig_model/``, ``hil_blocks/``,
``dashboard/`` and ``data/`` go under it, pyproject ``package-dir``). A tiny foreign wheel that owns
the top-level ``dashboard`` is installed into the same ``pip install --target`` folder; from a scratch
folder, with that folder first on ``PYTHONPATH`` (and the dev venv's Python for the dependencies),
``import dashboard`` is the foreign one, ``rollerrig.dashboard`` ours, every ``rollerrig`` module
comes from the target (not from the checkout through the editable install), and ``rollerrig --help``
and a short 2D run work. About half a minute, mostly the build (shared with the venv test).
"""

from __future__ import annotations

import json
import os
import re
import shutil
import subprocess
import sys
import time
import tomllib
import urllib.request
import zipfile
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
NOT_SHIPPED = shutil.ignore_patterns(
    ".git", ".venv", "build", "dist", "*.egg-info", "__pycache__", "results", ".pytest_cache", ".ruff_cache"
)
SHORT_2D = ["--set", "backend=2d", "--set", "duration=1.2", "--set", "metrics.window=[0.8, 1.2]", "--quiet"]


def _run(cmd: list[str], cwd: Path, env: dict[str, str], timeout: float = 300) -> str:
    proc = subprocess.run(cmd, cwd=cwd, env=env, capture_output=True, text=True, timeout=timeout)
    assert proc.returncode == 0, f"{' '.join(cmd)} -> {proc.returncode}\n{proc.stdout}\n{proc.stderr}"
    return proc.stdout


def _shipped_files() -> set[str]:
    data = ROOT / "data"
    return {
        f"rollerrig/data/{p.relative_to(data).as_posix()}"
        for p in data.rglob("*")
        if p.is_file() and "__pycache__" not in p.parts
    }


def _dashboard_page(rollerrig: Path, cwd: Path, env: dict[str, str]) -> str:
    """Start ``rollerrig dashboard --port 0`` (2D rigs), fetch its page, stop it."""
    log = cwd / "dashboard.log"
    with log.open("w") as fh:
        proc = subprocess.Popen(
            [str(rollerrig), "dashboard", "--port", "0", "--set", 'backend="2d"'],
            cwd=cwd,
            env=env,
            stdout=fh,
            stderr=subprocess.STDOUT,
        )
    try:
        end = time.monotonic() + 120
        url = None
        while url is None and time.monotonic() < end and proc.poll() is None:
            m = re.search(r"rollerrig dashboard: (http://\S+)", log.read_text())
            url = m.group(1) if m else None
            time.sleep(0.2)
        assert url is not None, f"the dashboard printed no address:\n{log.read_text()}"
        with urllib.request.urlopen(url, timeout=30) as response:
            assert response.status == 200
            return response.read().decode()
    finally:
        proc.terminate()
        proc.wait(timeout=30)


@pytest.fixture(scope="module")
def wheel(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """The wheel, built by ``python -m build --wheel`` from a copy of the source tree."""
    tmp = tmp_path_factory.mktemp("wheel")
    src = tmp / "src"
    shutil.copytree(ROOT, src, ignore=NOT_SHIPPED)
    dist = tmp / "dist"
    env = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "VIRTUAL_ENV", "PYTHONHOME")}
    _run([sys.executable, "-m", "build", "--wheel", "--outdir", str(dist), str(src)], tmp, env)
    (built,) = dist.glob("rollerrig-*.whl")
    return built


def _foreign_dashboard_wheel(folder: Path) -> Path:
    """A minimal wheel of a distribution ``dashboard`` 1.0 whose top-level package is ``dashboard``."""
    path = folder / "dashboard-1.0-py3-none-any.whl"
    files = {
        "dashboard/__init__.py": 'OWNER = "the other distribution"\n',
        "dashboard-1.0.dist-info/METADATA": "Metadata-Version: 2.1\nName: dashboard\nVersion: 1.0\n",
        "dashboard-1.0.dist-info/WHEEL": (
            "Wheel-Version: 1.0\nGenerator: test\nRoot-Is-Purelib: true\nTag: py3-none-any\n"
        ),
    }
    record = [f"{name},," for name in files] + ["dashboard-1.0.dist-info/RECORD,,"]
    with zipfile.ZipFile(path, "w") as zf:
        for name, text in files.items():
            zf.writestr(name, text)
        zf.writestr("dashboard-1.0.dist-info/RECORD", "\n".join(record) + "\n")
    return path


def test_wheel_beside_a_foreign_dashboard(wheel: Path, tmp_path: Path) -> None:
    tops = {name.split("/")[0] for name in zipfile.ZipFile(wheel).namelist()}
    assert tops == {"rollerrig", "rollerrig-0.1.0.dist-info"}
    target = tmp_path / "site"
    env = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "VIRTUAL_ENV", "PYTHONHOME")}
    pip = [
        sys.executable,
        "-m",
        "pip",
        "install",
        "--quiet",
        "--no-deps",
        "--no-index",
        "--target",
        str(target),
    ]
    _run([*pip, str(wheel), str(_foreign_dashboard_wheel(tmp_path))], tmp_path, env)
    assert (target / "dashboard" / "__init__.py").is_file() and (target / "rollerrig" / "dashboard").is_dir()

    env["PYTHONPATH"] = str(target)
    here = tmp_path / "scratch"
    here.mkdir()
    code = (
        "import sys, dashboard, rollerrig.dashboard.app, rollerrig.cli, rollerrig.rig_model.contact\n"
        "print(dashboard.OWNER)\n"
        "ours = sorted({m.__file__ for n, m in sys.modules.items() if n.startswith('rollerrig')"
        " and getattr(m, '__file__', None)})\n"
        "print(len(ours), ours[0], ours[-1])\n"
        "print(*sorted(n for n in sys.modules if n.split('.')[0] in ('rig_model', 'hil_blocks')))\n"
    )
    owner, ours, bare = _run([sys.executable, "-c", code], here, env).splitlines()
    assert owner == "the other distribution"
    count, first, last = ours.split()
    assert int(count) > 20 and Path(first).is_relative_to(target) and Path(last).is_relative_to(target)
    assert bare == ""

    rollerrig = target / "bin" / "rollerrig"
    assert "usage: rollerrig" in _run([str(rollerrig), "--help"], here, env)
    _run([str(rollerrig), "run", "scenario1_hunting_smoke", "--out", "run", *SHORT_2D], here, env)
    metrics = json.loads((here / "run" / "metrics.json").read_text())
    assert metrics["status"] == "complete" and metrics["provenance"]["git_commit"] is None


def test_wheel_in_a_fresh_venv_outside_the_repository(wheel: Path, tmp_path: Path) -> None:
    env = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "VIRTUAL_ENV", "PYTHONHOME")}
    names = set(zipfile.ZipFile(wheel).namelist())
    assert _shipped_files() <= names, f"missing from the wheel: {sorted(_shipped_files() - names)}"
    assert "rollerrig/data/__init__.py" in names and "rollerrig/cli.py" in names
    assert "rollerrig/rig_model/contact/__init__.py" in names and "rollerrig/dashboard/app.py" in names
    assert not any(n.startswith(("tests/", "benchmarks/")) for n in names)

    venv = tmp_path / "venv"
    _run([sys.executable, "-m", "venv", str(venv)], tmp_path, env)
    _run([str(venv / "bin" / "pip"), "install", "--quiet", str(wheel)], tmp_path, env, timeout=900)
    env["PATH"] = f"{venv / 'bin'}{os.pathsep}{env['PATH']}"
    rollerrig = venv / "bin" / "rollerrig"
    here = tmp_path / "scratch"
    here.mkdir()

    where = _run(
        [str(venv / "bin" / "python"), "-c", "import rollerrig, rollerrig.data as d; print(d.__file__)"],
        here,
        env,
    )
    assert Path(where.strip()).is_relative_to(venv) and not Path(where.strip()).is_relative_to(ROOT)

    listing = _run([str(rollerrig), "list"], here, env)
    assert "scenario1_hunting_smoke" in listing and "scenario2_imbalance_filter" in listing
    assert "valid scenario 'scenario1_hunting_smoke'" in _run(
        [str(rollerrig), "validate", "scenario1_hunting_smoke"], here, env
    )
    _run([str(rollerrig), "run", "scenario1_hunting_smoke", "--out", "shipped", *SHORT_2D], here, env)
    shipped = json.loads((here / "shipped" / "metrics.json").read_text())
    assert shipped["status"] == "complete" and shipped["provenance"]["git_commit"] is None

    _run([str(rollerrig), "init", "work"], here, env)
    vehicle = here / "work" / "vehicles" / "manchester_wagon.toml"
    vehicle.write_text(vehicle.read_text().replace('name = "', 'name = "edited copy of ', 1))
    copy = "work/scenarios/scenario1_hunting_smoke.toml"
    _run(
        [str(rollerrig), "run", copy, "--set", "hil.adhesion.mu_static=0.04", "--out", "edited", *SHORT_2D],
        here,
        env,
    )
    config = tomllib.loads((here / "edited" / "config.toml").read_text())
    assert config["hil"]["adhesion"]["mu_static"] == 0.04
    assert tomllib.loads((here / "edited" / "vehicle.toml").read_text())["name"].startswith("edited copy of ")
    edited = json.loads((here / "edited" / "metrics.json").read_text())
    assert edited["provenance"]["config_hash"] != shipped["provenance"]["config_hash"]
    assert "work/scenarios/scenario1_hunting_smoke.toml" in _run([str(rollerrig), "list"], here, env)

    _run([str(rollerrig), "report", "shipped", "edited", "--out", "report.html"], here, env)
    page = (here / "report.html").read_text()
    assert page.count('<section class="run"') == 2 and "data:image/png;base64," in page

    assert "<html" in _dashboard_page(rollerrig, here, env).lower()
