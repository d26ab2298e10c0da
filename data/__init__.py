"""The shipped data of rollerrig, installed as the package ``rollerrig.data``.

``contact/`` (Hertz and Kalker coefficient tables), ``profiles/`` (wheel and roller profiles with
their licence notes), ``rigs/``, ``vehicles/``, ``scenarios/`` and ``sweeps/`` (TOML). Code finds
them through :data:`rollerrig.rig_model.base.config.DATA_DIR`; ``rollerrig init DIR`` copies the
editable ones into a working folder.
"""
