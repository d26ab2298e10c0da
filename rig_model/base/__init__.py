"""The base layer: what every other layer may import and which imports nothing of them.

:mod:`rollerrig.rig_model.base.config` (the strict config model, TOML loading and its error messages),
:mod:`rollerrig.rig_model.base.scaling` (Iwnicki similitude factors), :mod:`rollerrig.rig_model.base.vehicle`
(the full-scale vehicle parameters) and :mod:`rollerrig.rig_model.base.rig` (the scaled rig parameters). Only
pydantic and the standard library; the layer contracts in ``pyproject.toml`` keep it that way.
"""
