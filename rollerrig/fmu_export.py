"""``rollerrig fmu export SCENARIO --part rig|hil --out FILE.fmu``: a scenario as an FMI 2.0
co-simulation FMU, built with pythonfmu (``docs/fmi.md``).

The FMU holds, in ``resources/``: the scenario as resolved (:func:`rollerrig.results.write_config`:
``config.toml``, ``vehicle.toml``, ``rig.toml``, every default filled in), the spec
(:data:`rollerrig.fmu_slave.SPEC_FILE`) and a script importing the slave class of the part
(:class:`rollerrig.fmu_slave.HilSlave` or :class:`~rollerrig.fmu_slave.RigSlave`). That script
is also the run-time check: when the FMU is instantiated, an importing Python without rollerrig
gets one message saying what the FMU needs. The port tables are :mod:`rollerrig.fmu_ports`.

The default communication step (``DefaultExperiment stepSize``) is ``step`` [s], default
``hil.dt``; it must be a whole number of HIL samples.
"""

from __future__ import annotations

import json
import tempfile
from pathlib import Path
from typing import Literal

from rollerrig import __version__
from rollerrig.results import write_config
from rollerrig.rig_model.base.config import ConfigError
from rollerrig.scenario import Scenario

_CLASSES = {"hil": "HilSlave", "rig": "RigSlave"}
#: The FMU's script (resources/): the import of the slave class, and the run-time check.
#: pythonfmu 0.7.0's loader runs the script again in the module's namespace at every
#: instantiation and releases one reference to that namespace it does not own (``findClass``:
#: ``Py_DECREF`` of the borrowed ``PyModule_GetDict``); without the reference the script keeps
#: (:data:`rollerrig.fmu_slave.NAMESPACES`), a second instance in the same process crashes.
_SCRIPT = '''"""rollerrig FMU ({part}): runs rollerrig {version} in the Python of the importing tool."""
try:
    from rollerrig.fmu_slave import NAMESPACES, {cls}

    NAMESPACES.append(globals())
except ImportError as exc:
    raise ImportError(
        "this FMU (rollerrig --part {part}) runs rollerrig in the Python that loads it: install "
        "rollerrig {version} with its 'fmi' extra (pip install 'rollerrig[fmi]') into that Python "
        f"(docs/fmi.md); import failed: {{exc}}"
    ) from None
'''


def communication_step(scenario: Scenario, step: float | None) -> float:
    """``step`` [s] (default ``hil.dt``) checked to be a whole number ``n >= 1`` of HIL samples."""
    dt = scenario.config.hil.dt
    if step is None:
        return dt
    n = round(step / dt)
    if n < 1 or abs(step - n * dt) > 1e-9 * dt:
        raise ConfigError(
            f"--step {step!r} s: the communication step must be a whole number of HIL samples "
            f"hil.dt = {dt!r} s of {scenario.source} (e.g. {dt!r} or {10 * dt!r})"
        )
    return n * dt


def export_fmu(scenario: Scenario, part: Literal["hil", "rig"], out: Path, step: float | None = None) -> Path:
    """Build the FMU of ``part`` of ``scenario`` into ``out`` (a ``.fmu`` file); returns it."""
    try:
        from pythonfmu import FmuBuilder
    except ImportError:
        raise ConfigError(
            "rollerrig fmu export needs pythonfmu: pip install 'rollerrig[fmi]' (docs/fmi.md)"
        ) from None
    if part not in _CLASSES:
        raise ConfigError(f"--part {part!r}: expected 'hil' or 'rig'")
    if out.suffix != ".fmu":
        raise ConfigError(f"--out {out}: the FMU file name must end in .fmu")
    h = communication_step(scenario, step)
    out.parent.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory(prefix="rollerrig_fmu_build_") as tmp:
        folder = Path(tmp)
        resources = folder / "scenario"
        resources.mkdir()
        write_config(resources, scenario)
        spec = {"part": part, "version": __version__, "communication_step": h, "scenario": "config.toml"}
        (resources / "rollerrig_fmu.json").write_text(json.dumps(spec, indent=1))
        script = folder / f"rollerrig_{part}_fmu.py"  # one module name per part (import caches)
        script.write_text(_SCRIPT.format(part=part, version=__version__, cls=_CLASSES[part]))
        # the project files go to the root of resources/, beside the script
        FmuBuilder.build_FMU(script, dest=out, project_files=sorted(resources.iterdir()))
    return out
