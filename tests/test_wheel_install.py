"""The wheel as a user gets it: built, installed into a fresh venv, used from a folder outside the
repository (issue 14).

``python -m build --wheel`` from a copy of the source tree; the wheel must carry every shipped
data file (``data/`` as the package ``rollerrig.data``) and no test or benchmark. A scratch venv
(``python -m venv``) gets the wheel with ``pip install`` (its dependencies from the package index,
through pip's cache), then, from an empty scratch folder with the repository nowhere on the path:
``rollerrig list``, ``validate``, a short 2D run, ``init`` and a run of the working folder's copy
with ``--set`` (its edited vehicle must be the one used), ``report`` of both runs, and the
dashboard started on a free port, its page fetched and the server stopped. About 1.5 minutes,
mostly the install; the wheel size and install time are printed by ``benchmarks/install.py``.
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
        f"rollerrig_data/{p.relative_to(data).as_posix()}"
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


def test_wheel_in_a_fresh_venv_outside_the_repository(tmp_path: Path) -> None:
    src = tmp_path / "src"
    shutil.copytree(ROOT, src, ignore=NOT_SHIPPED)
    dist = tmp_path / "dist"
    env = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "VIRTUAL_ENV", "PYTHONHOME")}
    _run([sys.executable, "-m", "build", "--wheel", "--outdir", str(dist), str(src)], tmp_path, env)
    (wheel,) = dist.glob("rollerrig-*.whl")
    names = set(zipfile.ZipFile(wheel).namelist())
    assert _shipped_files() <= names, f"missing from the wheel: {sorted(_shipped_files() - names)}"
    assert "rollerrig_data/__init__.py" in names and "rollerrig/cli.py" in names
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
