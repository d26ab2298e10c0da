"""rollerrig hardware part: the scaled MDM roller rig (config, profiles, contact, Exudyn model).

Importing this package does not import Exudyn; only ``rollerrig.rig_model.exudyn_rig.model`` does.
"""
