"""The commands the README and ``docs/`` show work as shown (``make doc-check``; issue 24).

Every ``rollerrig`` command of a fenced code block in ``README.md`` and ``docs/*.md`` is either
run, in the order of its file, in a fresh working folder outside the checkout (one folder per
file, so that a file's ``check results/X`` reads the run its ``run`` made), with the installed
``rollerrig`` and a two-minute limit (:data:`LIMIT_S`), and must exit 0; or it matches one of
:data:`NOT_RUN`, each with the reason it cannot run here. A documented command that fails, that
takes longer than the limit, or that is new and neither runs nor is declared fails the check, so
the docs cannot drift from the code again.

``test_every_documented_command_is_run_or_declared`` (default suite, no run: a second) checks
the classification; ``test_documented_commands_run`` (``make doc-check``, marked ``long`` and
``doc_check``, a few minutes: six full 3D scenarios among them) runs them.
"""

from __future__ import annotations

import re
import shlex
import subprocess
import sys
import time
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
DOCS = (ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md")))
ROLLERRIG = Path(sys.executable).parent / "rollerrig"
#: Each command's limit: the documented commands take under a minute on the 2-core machine alone
#: (the smoke campaign 23 s, a full 3D scenario 10-35 s); twice that for a machine shared with
#: other work (load 11: the smoke campaign took over 60 s).
LIMIT_S = 120.0
#: How a documented command names the program (the checkout's venv, a wheel's venv, the PATH).
PROGRAM = re.compile(r"^(?:\.venv/bin/|~/rig/bin/)?rollerrig\s")
#: Documented ``rollerrig`` commands that are not run, by a pattern of the command, and why.
NOT_RUN: dict[str, str] = {
    r"\[-|\[[A-Z]": "a synopsis with optional parts ([--port P], [SCENARIO]), not a command",
    r"--scheduler": "needs a running Dask scheduler (tests/test_campaign.py starts one)",
    r"^rollerrig dashboard\b": (
        "serves until Ctrl-C (tests/test_dashboard.py and tests/test_cpu_affinity.py start it)"
    ),
    r"my_sweep\.toml": "an example of the user's own sweep file",
    r"^rollerrig sweep (adhesion_speed|imbalance_levels|uncertainty_montecarlo|sensitivity_(morris|sobol))\b"
    r"(?!_smoke)(?!.*--dry-run)": (
        "a full 3D campaign: minutes to hours (its _smoke variant and --dry-run are run)"
    ),
}


def documented_commands() -> list[tuple[Path, int, str]]:
    """``(file, line, command)`` of every ``rollerrig`` command line in a fenced code block
    (a shell prompt such as ``laptop$`` marks a line of another machine: not ours to run),
    its trailing comment removed."""
    out = []
    for doc in DOCS:
        fenced = False
        for n, line in enumerate(doc.read_text().splitlines(), 1):
            if line.lstrip().startswith("```"):
                fenced = not fenced
                continue
            command = re.split(r"\s{2,}#|\s#\s", line.strip())[0].strip() if fenced else ""
            if PROGRAM.match(command):
                out.append((doc, n, command))
    return out


def reason_not_run(command: str) -> str | None:
    for pattern, reason in NOT_RUN.items():
        if re.search(pattern, command):
            return reason
    return None


def test_every_documented_command_is_run_or_declared() -> None:
    commands = documented_commands()
    run = [c for c in commands if reason_not_run(c[2]) is None]
    assert len(run) >= 15, [c[2] for c in run]  # README, campaigns and scenarios blocks
    names = {c[0].name for c in run}
    assert {"README.md", "scenarios.md", "campaigns.md"} <= names
    # every pattern of NOT_RUN is still needed (a stale exemption would hide nothing, but lies)
    for pattern in NOT_RUN:
        assert any(re.search(pattern, c[2]) for c in commands), pattern
    assert reason_not_run("rollerrig sweep adhesion_speed_smoke") is None
    assert reason_not_run("rollerrig sweep adhesion_speed --dry-run") is None
    assert reason_not_run("rollerrig sweep adhesion_speed --retry-failed") is not None


@pytest.mark.long
@pytest.mark.doc_check
@pytest.mark.parametrize(
    "doc", [d for d in DOCS if any(c[0] == d for c in documented_commands())], ids=lambda d: d.name
)
def test_documented_commands_run(doc: Path, tmp_path: Path) -> None:
    for _, line, command in documented_commands():
        if _ != doc or reason_not_run(command) is not None:
            continue
        argv = [str(ROLLERRIG), *shlex.split(command)[1:]]
        start = time.perf_counter()
        try:
            done = subprocess.run(argv, cwd=tmp_path, capture_output=True, text=True, timeout=LIMIT_S)
        except subprocess.TimeoutExpired:
            pytest.fail(f"{doc.name}:{line}: `{command}` takes longer than {LIMIT_S:g} s")
        wall = time.perf_counter() - start
        assert done.returncode == 0, (
            f"{doc.name}:{line}: `{command}` exited {done.returncode} after {wall:.1f} s\n"
            f"{done.stdout[-2000:]}\n{done.stderr[-2000:]}"
        )
