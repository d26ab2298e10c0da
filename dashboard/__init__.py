"""rollerrig web dashboard (viser): live 3D rig, traces, filter state, spectrum, compare, controls.

Start it with ``rollerrig dashboard [SCENARIO.toml]`` or :func:`rollerrig.dashboard.app.main`; see
``docs/dashboard.md``.
"""
