"""rollerrig's experiment layer: scenarios, the HIL simulation, results, campaigns and the CLI.

It couples the hardware (:mod:`rollerrig.rig_model`: the Exudyn MDM rig and the 2D virtual rigs) with the
HIL blocks (:mod:`rollerrig.hil_blocks`) and owns the one simulation clock (:mod:`rollerrig.simulation`).
"""

from importlib.metadata import version

#: The installed distribution's version (``pyproject.toml`` ``[project] version``).
__version__ = version("rollerrig")
