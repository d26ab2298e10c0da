"""The config of a HIL block that is an FMU (``kind = "fmu"``): which file, how its variables
map to the block's ports, the start values of its parameters.

A section such as ``[hil.torque_demand]`` or ``[hil.antiskid]`` is the built-in block's config
when it has no ``kind`` and this one with ``kind = "fmu"``::

    [hil.torque_demand]
    kind = "fmu"
    file = "my_demand.fmu"             # relative to the scenario file
    variables = { torque_full = "y" }  # block port -> FMU variable (where the names differ)
    parameters = { slope = 4000.0 }    # FMU parameter start values

The block itself (fmpy, one FMU instance per block, one ``doStep`` per HIL tick) belongs to the
experiment layer (:mod:`rollerrig.fmu_block`), which also documents the ports of each block.
"""

from __future__ import annotations

from typing import Annotated, Any, Literal

from pydantic import Discriminator, Field, Tag

from rollerrig.rig_model.base.config import StrictModel


class FmuBlockConfig(StrictModel):
    """An FMI 2.0 co-simulation FMU as a HIL block (module docstring)."""

    kind: Literal["fmu"]
    file: Annotated[str, Field(min_length=1)]
    variables: dict[str, str] = {}
    parameters: dict[str, float | int | bool] = {}


def _kind(value: Any) -> str:
    """``"fmu"`` for a section with ``kind = "fmu"``, else ``"builtin"``."""
    kind = value.get("kind") if isinstance(value, dict) else getattr(value, "kind", None)
    return "fmu" if kind == "fmu" else "builtin"


def builtin_or_fmu(config: type) -> Any:
    """The type of a block section: the built-in block's ``config`` or :class:`FmuBlockConfig`."""
    return Annotated[
        Annotated[config, Tag("builtin")] | Annotated[FmuBlockConfig, Tag("fmu")],
        Discriminator(_kind),
    ]
