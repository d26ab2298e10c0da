"""Provenance of a run: which code, which library versions, which config and which machine.

:func:`run_provenance` gives the dict that :func:`rollerrig.results.write_results` puts into
``metrics.json`` under ``"provenance"``::

    {
      "rollerrig_version": "0.1.0",
      "git_commit": "368987d...",        # None unless the code runs from a git checkout
      "git_dirty": false,                # tracked files modified (None without git)
      "python": "3.11.2", "exudyn": "1.13.6", "numpy": "2.4.0", "scipy": "1.17.0", "numba": "0.68.0",
      "config_hash": "sha256:9f2c...",   # config_hash(): the resolved scenario, vehicle, rig, profiles
      "seeds": {"noise": 0, "uncertainty": 0},
      "uncertainty_factors": {"mass": {"half_carbody": 1.01, ...}, "inertia": {...}, "contact": {...},
                              "stiffness": {"primary_front_left": {"x": 0.97, ...}}, "damping": {...}},
      "start_time": "2026-12-16T13:40:05+00:00", "wall_time_s": 3.2,
      "machine": {"cpu": "AMD EPYC ...", "cores": 2, "platform": "Linux-6.1-x86_64-with-glibc2.36",
                  "native_threads": {"libscipy_openblas64_-32a4b2a6.so": 1, ...}}
    }

``uncertainty_factors`` are the multiplicative factors of the 3D rig model's parameters, the
draw from the uncertainty seed and stds times the explicit ``disturbances.uncertainty.factors``
(:func:`rollerrig.rig_model.exudyn_rig.parameters.parameter_factors`): per body (``mass``, ``inertia``),
per suspension element and direction (``stiffness``, ``damping``: ``.<element>.<x|y|z>``) and
of the contact (``youngs_modulus``, ``damping``); the campaign table gets them as columns
``metrics.provenance.uncertainty_factors.<group>.<name>[.<direction>]``, so every run of a
Monte Carlo or sensitivity campaign records the value of every parameter it had. None on the 2D
backend, whose virtual rigs have no bodies or suspensions to perturb.

``native_threads`` are the native pools and their threads during the run
(:mod:`rollerrig.native_threads`: one each, whatever the environment asks for).

``start_time`` (UTC, ISO 8601) and ``wall_time_s`` (building the model and simulating, not
writing the results) are given by the caller; None when not measured.
"""

from __future__ import annotations

import hashlib
import json
import os
import platform
import subprocess
from dataclasses import asdict
from datetime import UTC, datetime
from importlib.metadata import PackageNotFoundError, version
from pathlib import Path
from typing import Any

from rollerrig import __version__
from rollerrig.native_threads import native_thread_counts
from rollerrig.rig_model.base.config import resolve_data_path
from rollerrig.rig_model.exudyn_rig.parameters import parameter_factors
from rollerrig.scenario import Scenario

#: The libraries whose versions a result records (distribution names).
LIBRARIES = ("exudyn", "numpy", "scipy", "numba")

#: The folder above the ``rollerrig`` package: a git checkout when the code runs from one (an
#: editable install), ``site-packages`` for a wheel install.
SOURCE_ROOT = Path(__file__).resolve().parent.parent

__all__ = ["LIBRARIES", "config_hash", "git_state", "machine", "run_provenance"]


def _version(distribution: str) -> str | None:
    try:
        return version(distribution)
    except PackageNotFoundError:
        return None


def git_state(root: Path = SOURCE_ROOT) -> tuple[str | None, bool | None]:
    """(commit, dirty) of the checkout at ``root``, or (None, None) when ``root`` is not the top of
    a git checkout (``root/.git`` absent: a wheel install) or git is not available. ``dirty``:
    tracked files differ from the commit (untracked files do not count)."""
    if not (root / ".git").exists():
        return None, None
    try:
        commit = subprocess.run(
            ["git", "-C", str(root), "rev-parse", "HEAD"], capture_output=True, text=True, check=True
        ).stdout.strip()
        status = subprocess.run(
            ["git", "-C", str(root), "status", "--porcelain", "--untracked-files=no"],
            capture_output=True,
            text=True,
            check=True,
        ).stdout
    except (OSError, subprocess.CalledProcessError):
        return None, None
    return commit, bool(status.strip())


def machine() -> dict[str, Any]:
    """CPU model (``/proc/cpuinfo`` "model name", else :func:`platform.processor` or the
    architecture), logical cores (:func:`os.cpu_count`), the platform string and the threads of
    each native pool loaded now."""
    cpu = ""
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                cpu = line.partition(":")[2].strip()
                break
    except OSError:
        pass
    return {
        "cpu": cpu or platform.processor() or platform.machine(),
        "cores": os.cpu_count(),
        "platform": platform.platform(),
        "native_threads": native_thread_counts(),
    }


def _file_digest(name: str | None) -> str | None:
    if name is None:
        return None
    return "sha256:" + hashlib.sha256(resolve_data_path(name).read_bytes()).hexdigest()


def decisive_config(scenario: Scenario) -> dict[str, Any]:
    """What decides a run, as plain data: the resolved scenario (every default filled in, the
    ``--set`` overrides applied), the vehicle and the rig parameters, with each profile file
    given by the SHA-256 of its contents instead of its name (:func:`config_hash`,
    ``rollerrig.sweep.run_id``)."""
    cfg = scenario.config.model_dump(mode="json")
    del cfg["vehicle"], cfg["rig"]
    vehicle = scenario.vehicle.model_dump(mode="json")
    vehicle["wheel_profile"]["file"] = _file_digest(scenario.vehicle.wheel_profile.file)
    rig = scenario.rig.model_dump(mode="json")
    rig["roller"]["profile"]["file"] = _file_digest(scenario.rig.roller.profile.file)
    return {"scenario": cfg, "vehicle": vehicle, "rig": rig}


def config_hash(scenario: Scenario) -> str:
    """``sha256:<hex>`` of :func:`decisive_config` as canonical JSON (sorted keys). File names
    and locations do not enter: a results folder's ``config.toml`` run again gives the same
    hash, an edited profile file another."""
    text = json.dumps(decisive_config(scenario), sort_keys=True)
    return "sha256:" + hashlib.sha256(text.encode()).hexdigest()


def run_provenance(
    scenario: Scenario, start_time: datetime | None = None, wall_time_s: float | None = None
) -> dict[str, Any]:
    """The provenance dict of a run of ``scenario`` (module docstring); ``start_time`` must be
    timezone-aware (it is written in UTC)."""
    commit, dirty = git_state()
    d = scenario.config.disturbances
    start = None if start_time is None else start_time.astimezone(UTC).isoformat(timespec="seconds")
    return {
        "rollerrig_version": __version__,
        "git_commit": commit,
        "git_dirty": dirty,
        "python": platform.python_version(),
        **{name: _version(name) for name in LIBRARIES},
        "config_hash": config_hash(scenario),
        "seeds": {"noise": d.noise.seed, "uncertainty": d.uncertainty.seed},
        "uncertainty_factors": (
            asdict(parameter_factors(d.uncertainty)) if scenario.config.backend == "3d" else None
        ),
        "start_time": start,
        "wall_time_s": wall_time_s,
        "machine": machine(),
    }
