"""Two versions of the code, the same scenarios, run alternately: how much faster, the same physics?

    .venv/bin/python benchmarks/compare_versions.py [--against COMMIT] [--scenarios NAME ...]
        [--repeats N] [--set KEY=VALUE ...] [--old-set KEY=VALUE ...] [--new-set KEY=VALUE ...]

Checks out ``COMMIT`` into a temporary git worktree and compares it with the working tree; without
``--against``, the working tree with itself, which compares two settings: ``--old-set`` and
``--new-set`` apply to one side only (e.g. ``--new-set model.contact_geometry='"tabulated"'``).

* **Imports.** Each version runs from an import view of its own tree (:func:`import_path`: the
  ``[tool.setuptools.package-dir]`` mappings of its ``pyproject.toml`` linked under their installed
  names, the tree itself behind them on ``PYTHONPATH``), Python started with ``-P`` (the current
  folder not first on ``sys.path``), checked before any run (:func:`check_imports`). Without the
  view, or without ``-P``, the working tree's editable install would supply ``rollerrig.rig_model``
  and the rest to the other version (runs before 2026-12-25 02:55 had that defect: their "old"
  was the old ``rollerrig/`` package on the working tree's rig model, blocks and dashboard).
* **Kernels.** Each version's numba kernels are loaded or compiled once before any timing (its
  ``tests/warm_kernels.py``).
* **Runs.** Per scenario (default: every full 3D scenario but the braking ones, as
  ``benchmarks/realtime.py``), the versions run alternately, ``--repeats`` times each (old, new,
  old, new, ...), each run in its own process. Both use the working tree's scenario file; when the
  other version refuses it (a key it does not know), each uses its own shipped file of that name,
  and the output says so.
* **Output.** The wall time per simulated second (RTF, best of the repeats) of each and their
  ratio; the figures of merit of both and the largest relative difference over every numeric
  metric (the real-time factor aside). Use ``--set`` for settings whose defaults changed between
  the versions (e.g. the noise levels).
"""

from __future__ import annotations

import argparse
import json
import math
import os
import subprocess
import sys
import tempfile
import tomllib
from pathlib import Path

from quick import add_quick_flag, apply_quick
from realtime import full_3d_scenarios

ROOT = Path(__file__).resolve().parents[1]
RUNNER = """
import json, sys
from rollerrig.metrics import compute_metrics
from rollerrig.scenario import load_scenario
from rollerrig.simulation import HilSimulation
scenario = load_scenario(sys.argv[1], sys.argv[2:])
sim = HilSimulation(scenario)
record = sim.run(progress=False)
print(json.dumps(compute_metrics(record, scenario, sim.realtime_factor)))
"""
KEYS = ("torque_error_band_full", "torque_error_band_aligned_full", "torque_mean_full")


def import_path(tree: Path, view: Path) -> str:
    """``PYTHONPATH`` for the code of ``tree``: ``view`` with a link for each package-dir mapping
    of ``tree/pyproject.toml`` (``rollerrig.rig_model = "rig_model"``: ``view/rollerrig/rig_model``
    -> ``tree/rig_model``; ``rollerrig_data = "data"``: ``view/rollerrig_data`` -> ``tree/data``),
    the parent packages of nested names linked entry by entry, then ``tree``."""
    pyproject = tomllib.loads((tree / "pyproject.toml").read_text())
    mapping = pyproject.get("tool", {}).get("setuptools", {}).get("package-dir", {})
    view.mkdir(parents=True)
    for name, folder in mapping.items():
        parts = name.split(".")
        for depth in range(1, len(parts)):  # a parent package: a folder of links to its entries
            parent = view.joinpath(*parts[:depth])
            if not parent.exists():
                parent.mkdir()
                for entry in tree.joinpath(*parts[:depth]).iterdir():
                    if entry.name != "__pycache__":
                        (parent / entry.name).symlink_to(entry)
        view.joinpath(*parts).symlink_to(tree / folder, target_is_directory=True)
    return os.pathsep.join([str(view), str(tree)])


def environment(path: str) -> dict[str, str]:
    env = {k: v for k, v in os.environ.items() if k != "PYTHONPATH"}
    env["PYTHONPATH"] = path
    return env


def warm(tree: Path, path: str) -> None:
    """Load or compile the version's numba kernels once (untimed)."""
    script = tree / "tests" / "warm_kernels.py"
    if script.exists():  # -P: not the script's folder first (below); its helpers come after the view
        env = environment(os.pathsep.join([path, str(script.parent)]))
        subprocess.run([sys.executable, "-P", str(script)], env=env, cwd=script.parent,
                       check=True, capture_output=True)  # fmt: skip


def check_imports(tree: Path, path: str) -> None:
    """Exit with a message unless the view ``path`` serves every code package of ``tree`` (those
    of its ``pyproject.toml``: the ``package-dir`` mappings, or the listed ``packages`` of older
    layouts) from ``tree``. Every run starts Python with ``-P``: without it the current folder (the
    tree) comes first on ``sys.path``, ``rollerrig`` is then imported from ``tree/rollerrig``,
    which holds no ``rig_model``, and the working tree's editable install supplies
    ``rollerrig.rig_model``, ``hil_blocks``, ``dashboard`` and ``data`` to the other version."""
    setuptools = tomllib.loads((tree / "pyproject.toml").read_text()).get("tool", {}).get("setuptools", {})
    names = [
        n for n in setuptools.get("package-dir", {}) if n.startswith("rollerrig.") and n != "rollerrig.data"
    ]
    names += [n for n in setuptools.get("packages", []) if "." not in n and not n.endswith("_data")]
    probe = f"import importlib; print('\\n'.join(importlib.import_module(n).__file__ for n in {names!r}))"
    out = subprocess.run([sys.executable, "-P", "-c", probe], env=environment(path), cwd=tree,
                         capture_output=True, text=True, check=True)  # fmt: skip
    for name, file in zip(names, out.stdout.split(), strict=True):
        if not Path(file).resolve().is_relative_to(tree.resolve()):
            sys.exit(f"compare_versions: the code of {tree} would import {name} from {file}")


def run(tree: Path, path: str, scenario: Path, overrides: list[str]) -> dict | None:
    """The metrics of one run of ``scenario`` with the code of ``tree``; None if it refuses the file."""
    out = subprocess.run(
        [sys.executable, "-P", "-c", RUNNER, str(scenario), *overrides],
        env=environment(path), capture_output=True, text=True, cwd=tree,
    )  # fmt: skip
    if out.returncode != 0:
        if "ConfigError" in out.stderr or "ValidationError" in out.stderr:
            return None
        raise RuntimeError(f"{tree} on {scenario.name} failed:\n{out.stderr[-2000:]}")
    return json.loads(out.stdout.strip().splitlines()[-1])


def numeric_leaves(metrics: object, prefix: str = "") -> dict[str, float]:
    """Every finite number in a metrics dict, by dotted key (the real-time factor aside)."""
    if isinstance(metrics, dict):
        leaves: dict[str, float] = {}
        for key, value in metrics.items():
            if key != "realtime_factor":
                leaves.update(numeric_leaves(value, f"{prefix}{key}."))
        return leaves
    if isinstance(metrics, bool) or not isinstance(metrics, int | float) or not math.isfinite(metrics):
        return {}
    return {prefix.rstrip("."): float(metrics)}


def relative_differences(new: dict, old: dict) -> list[tuple[float, str]]:
    """``(relative difference, key)`` of every numeric metric both report (relative to the larger
    magnitude), largest first (ties in key order)."""
    a, b = numeric_leaves(new), numeric_leaves(old)
    rows = []
    for key in sorted(set(a) & set(b)):
        scale = max(abs(a[key]), abs(b[key]))
        rows.append((abs(a[key] - b[key]) / scale if scale > 0.0 else 0.0, key))
    return sorted(rows, key=lambda row: -row[0])


def largest_difference(new: dict, old: dict) -> tuple[float, str, int]:
    """Largest relative difference over the numeric metrics both versions report, its key and the
    number of metrics compared."""
    rows = relative_differences(new, old)
    worst, worst_key = rows[0] if rows and rows[0][0] > 0.0 else (0.0, "-")
    return worst, worst_key, len(rows)


def relative(new: float | None, old: float | None) -> str:
    if new is None or old is None or old == 0.0:
        return "   -   "
    return f"{100.0 * (new - old) / abs(old):+7.3f}%"


def compare(
    name: str, versions: dict[str, tuple[Path, str]], repeats: int, overrides: dict[str, list[str]]
) -> None:
    """Run scenario ``name`` alternately with both versions and print the comparison."""
    shared = ROOT / "data" / "scenarios" / f"{name}.toml"
    files = {label: shared for label in versions}
    results: dict[str, list[dict]] = {label: [] for label in versions}
    note = ""
    for _ in range(repeats):
        for label, (tree, path) in versions.items():
            metrics = run(tree, path, files[label], overrides[label])
            if metrics is None and files[label] == shared:  # the other version's own file
                files[label] = tree / "data" / "scenarios" / f"{name}.toml"
                note = f" ({label} refused the working tree's file: each version its own shipped file)"
                metrics = run(tree, path, files[label], overrides[label])
            if metrics is None:
                print(f"{name}: {label} refuses {files[label].name} (or has no such scenario): not compared")
                return
            results[label].append(metrics)
    new, old = results["new"][-1], results["old"][-1]
    rtf_new = min(r["realtime_factor"] for r in results["new"])
    rtf_old = min(r["realtime_factor"] for r in results["old"])
    print(f"{name}:{note}")
    print(f"  {'RTF (best of ' + str(repeats) + ')':32s} new {rtf_new:22.3f} old {rtf_old:22.3f}   "
          f"old/new {rtf_old / rtf_new:.2f}x")  # fmt: skip
    for key in KEYS:
        n, o = new.get(key), old.get(key)
        print(f"  {key:32s} new {n!s:>22} old {o!s:>22} {relative(n, o)}")
    worst, key, count = largest_difference(new, old)
    print(f"  largest relative difference over {count} numeric metrics: {worst:.3g} ({key})", flush=True)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--against", help="commit (or tag) of the other version (default: the working tree)")
    parser.add_argument("--scenarios", nargs="+", default=None, help="default: every full 3D one")
    parser.add_argument("--repeats", type=int, default=2, help="runs of each version per scenario")
    parser.add_argument("--set", dest="overrides", action="append", default=[], metavar="KEY=VALUE")
    parser.add_argument("--old-set", dest="old_overrides", action="append", default=[], metavar="KEY=VALUE")
    parser.add_argument("--new-set", dest="new_overrides", action="append", default=[], metavar="KEY=VALUE")
    add_quick_flag(parser)
    quick_set = ["backend=2d", "duration=0.2", "metrics.window=[0.1, 0.2]"]
    args = apply_quick(
        parser.parse_args(), against="HEAD", scenarios=["scenario1_hunting_smoke"], overrides=quick_set,
        repeats=1,
    )  # fmt: skip
    if args.repeats < 1:
        parser.error(f"--repeats must be >= 1, got {args.repeats}")
    overrides = {"old": [*args.overrides, *args.old_overrides], "new": [*args.overrides, *args.new_overrides]}
    with tempfile.TemporaryDirectory(prefix="rollerrig-versions-") as tmp:
        old_code = ROOT if args.against is None else Path(tmp) / "old"
        if args.against is not None:
            subprocess.run(
                ["git", "-C", str(ROOT), "worktree", "add", "--detach", str(old_code), args.against],
                check=True, capture_output=True,
            )  # fmt: skip
        try:
            versions = {
                "old": (old_code, import_path(old_code, Path(tmp) / "view-old")),
                "new": (ROOT, import_path(ROOT, Path(tmp) / "view-new")),
            }
            for tree, path in versions.values():
                check_imports(tree, path)
                warm(tree, path)
            print(f"old: {args.against or 'the working tree'}, new: the working tree; overrides {overrides}")
            for name in args.scenarios or full_3d_scenarios():
                compare(name, versions, args.repeats, overrides)
        finally:
            if args.against is not None:
                subprocess.run(
                    ["git", "-C", str(ROOT), "worktree", "remove", "--force", str(old_code)], check=False
                )


if __name__ == "__main__":
    main()
