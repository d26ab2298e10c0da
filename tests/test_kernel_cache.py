"""rollerrig.rig_model.kernel_cache: a cached kernel that calls a kernel of another module is recompiled
when only that other module changes (numba alone would keep the old machine code)."""

from __future__ import annotations

import os
import subprocess
import sys
import textwrap
import time
from pathlib import Path

CALLER = """
import sys
from numba import njit
import callee
from rollerrig.rig_model import kernel_cache

@njit(cache=True)
def twice():
    return 2.0 * callee.value()

if {guard}:
    kernel_cache.flush_stale(sys.modules[__name__], [callee.__file__])
"""


def _result(folder: Path, value: float) -> float:
    (folder / "callee.py").write_text(
        textwrap.dedent(f"""
        from numba import njit

        @njit(cache=True)
        def value():
            return {value}
        """)
    )
    later = time.time() + 2.0  # a new mtime stamp for numba
    os.utime(folder / "callee.py", (later, later))
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(folder), str(Path(__file__).parents[1])])}
    out = subprocess.run(
        [sys.executable, "-c", "import caller; print(caller.twice())"],
        cwd=folder, env=env, capture_output=True, text=True, check=True,
    )  # fmt: skip
    return float(out.stdout.strip())


def test_caller_is_recompiled_when_only_the_callee_changes(tmp_path: Path) -> None:
    stale, guarded = tmp_path / "stale", tmp_path / "guarded"
    for folder, guard in ((stale, False), (guarded, True)):
        folder.mkdir()
        (folder / "caller.py").write_text(CALLER.format(guard=guard))
        assert _result(folder, 1.0) == 2.0
    assert _result(stale, 5.0) == 2.0  # numba's own cache: the old callee's code (the hazard)
    assert _result(guarded, 5.0) == 10.0  # flushed and recompiled
    assert _result(guarded, 5.0) == 10.0  # and cached again
