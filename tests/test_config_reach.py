"""Every key of a scenario takes effect (issue 24): a walk over all config fields.

A results folder must say what ran. Keys once were accepted, written to config.toml and then
replaced before anything read them (``hil.train.initial_velocity`` by ``hil.initial_omega``
through ``model_copy(update=...)``). Here every config model's attribute reads are recorded
(``StrictModel.__getattribute__`` wrapped) while the simulation is built, run for a few ticks and
its results written, on both backends and with each kind of disturbance filter; then every leaf
field of the loaded :class:`rollerrig.scenario.ScenarioConfig` must have been read *from the
loaded instance* (a copy made with ``model_copy(update=...)`` does not count), or be one of
:data:`rollerrig.scenario.DERIVED_KEYS`, which a scenario may not set to another value (checked:
refused), or be listed in :data:`NOT_READ_HERE` with the run that reads it.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import pytest
from pydantic import BaseModel

from rollerrig.metrics import check_acceptance
from rollerrig.results import write_results
from rollerrig.rig_model.base.config import ConfigError, StrictModel
from rollerrig.scenario import DERIVED_KEYS, AcceptanceConfig, load_scenario
from rollerrig.simulation import HilSimulation

TICKS_S = 0.01  # s of a traced 3D run (the build reads the rig's keys)
FULL_2D_S = 2.0  # s of a traced 2D run: through the ramp, the slide and the anti-skid's release
RUNS = (
    ("scenario2_imbalance_filter_smoke", "3d", ()),
    ("scenario2_imbalance_filter_smoke", "2d", ()),
    ("scenario2_imbalance_synchronous_smoke", "3d", ()),
    ("scenario2_imbalance_robust_smoke", "2d", ()),  # the identified inertia's settings
    ("scenario2_imbalance_filter_smoke", "2d", ('devices.kind="realistic"',)),  # the devices
    ("braking_extremely_low_adhesion_smoke", "2d", ()),  # brake, WSP, the rail's recovery
    ("scenario2_polygon_synchronous_smoke", "2d", ()),  # out-of-round rotors, the 2D normal contact
    ("scenario1_hunting_smoke", "3d", ('solver.kind="variable"',)),  # its tolerances
)
#: Fields the traced runs do not read, and what does (each checked to be unread, so the list
#: cannot go stale).
NOT_READ_HERE: dict[str, str] = {
    "description": "text for people: written to config.toml, shown by the report and list",
    "vehicle": "a file name, resolved by load_scenario: its contents are Scenario.vehicle",
    "rig": "a file name, resolved by load_scenario: its contents are Scenario.rig",
    **{
        f"acceptance.{key}": "read by rollerrig check (test_every_acceptance_key_is_checked)"
        for key in AcceptanceConfig.model_fields
    },
}


def _leaves(model: BaseModel, prefix: str = "") -> dict[str, tuple[int, str]]:
    """Dotted path -> (id of the owning model instance, field name) of every leaf field."""
    out: dict[str, tuple[int, str]] = {}
    for name in type(model).model_fields:
        value = model.__dict__[name]
        path = f"{prefix}{name}"
        if isinstance(value, BaseModel):
            out.update(_leaves(value, path + "."))
        elif isinstance(value, list | tuple) and value and all(isinstance(v, BaseModel) for v in value):
            for k, item in enumerate(value):
                out.update(_leaves(item, f"{path}.{k}."))
        else:
            out[path] = (id(model), name)
    return out


def _traced_run(
    name: str, backend: str, extra: tuple[str, ...], out: Path, monkeypatch
) -> tuple[dict[str, tuple[int, str]], set]:
    """Build, run and write one scenario with every config attribute read recorded as
    ``(id of the instance, field)``; a read on a ``model_copy`` counts for the instance it was
    copied from, unless the copy's ``update`` replaced that field."""
    seconds = FULL_2D_S if backend == "2d" else TICKS_S
    short = [f"duration={seconds}", f"metrics.window=[0.0, {seconds}]"]
    scenario = load_scenario(name, [f'backend="{backend}"', *short, *extra])
    leaves = _leaves(scenario.config)
    reads: set[tuple[int, str]] = set()
    copied_from: dict[int, tuple[int, frozenset[str]]] = {}
    copies: list[BaseModel] = []  # alive, so that no id is reused during the run
    get, copy = StrictModel.__getattribute__, BaseModel.model_copy

    def recording(self: Any, attr: str) -> Any:
        if not attr.startswith("_"):
            key = id(self)
            while key in copied_from and attr not in copied_from[key][1]:
                key = copied_from[key][0]
            reads.add((key, attr))
        return get(self, attr)

    def copying(self: BaseModel, *, update: dict[str, Any] | None = None, deep: bool = False) -> BaseModel:
        result = copy(self, update=update, deep=deep)
        copied_from[id(result)] = (id(self), frozenset(update or ()))
        copies.append(result)
        return result

    monkeypatch.setattr(StrictModel, "__getattribute__", recording)
    monkeypatch.setattr(BaseModel, "model_copy", copying)
    try:
        sim = HilSimulation(scenario)
        record = sim.run(progress=False)
        write_results(out, scenario, record, sim.realtime_factor, sim.failure)
    finally:
        monkeypatch.setattr(StrictModel, "__getattribute__", get)
        monkeypatch.setattr(BaseModel, "model_copy", copy)
    return leaves, reads


@pytest.fixture(scope="module")
def unread(tmp_path_factory) -> dict[str, set[str]]:
    mp = pytest.MonkeyPatch()
    missing: dict[str, set[str]] = {}
    try:
        for name, backend, extra in RUNS:
            out = tmp_path_factory.mktemp(f"{name}_{backend}")
            leaves, reads = _traced_run(name, backend, extra, out, mp)
            for path, owner in leaves.items():
                missing.setdefault(path, set())
                if owner not in reads:
                    missing[path].add(f"{name}/{backend}/{' '.join(extra)}")
    finally:
        mp.undo()
    return {path: runs for path, runs in missing.items() if len(runs) == len(RUNS)}


def test_every_config_field_is_read_by_the_simulation(unread) -> None:
    unexplained = sorted(set(unread) - set(DERIVED_KEYS) - set(NOT_READ_HERE))
    assert not unexplained, "\n".join(unexplained)


def test_the_exemptions_are_needed(unread) -> None:
    for path in (*DERIVED_KEYS, *NOT_READ_HERE):
        assert path in unread, f"{path} is read now: drop it from the exemptions"


@pytest.mark.parametrize("key", DERIVED_KEYS)
def test_the_fields_set_from_another_are_refused(key: str) -> None:
    with pytest.raises(ConfigError, match=key):
        load_scenario("scenario1_hunting_smoke", [f"{key}=12.5"])


def test_every_acceptance_key_is_checked() -> None:
    """Each ``[acceptance]`` key set gives its row in ``rollerrig check``, and moving its limit
    past the metric's value turns the row from ok to FAIL."""
    metrics = {
        "torque_error_band_full": 10.0,
        "torque_error_band_unfiltered_full": 50.0,
        "torque_error_band_relative": 0.01,
        "speed_error_steady": {"front": 0.01, "rear": 0.02},
        "gy_final_over_initial": 0.1,
        "antiskid_activations": 3,
        "error_harmonic_share": 0.5,
        "pacing": {"overrun_share": 0.02},
        "braking": {
            "wheel_lock_time": 0.5,
            "distance_extension": 0.1,
            "stopping_distance": 110.0,
            "stopping_distance_ideal": 100.0,
            "deceleration_bound_ratio": 0.9,
            "adhesion_recovery": 1.5,
            "wsp_activations": 4,
        },
    }
    for key in AcceptanceConfig.model_fields:
        (row,) = check_acceptance(metrics, {key: 1.0})
        value = row["value"]
        rows = {}
        for scale in (0.5, 2.0):
            limit = value * scale if not isinstance(value, int) else value + (1 if scale > 1 else -1)
            (rows[scale],) = check_acceptance(metrics, {key: limit})
        assert rows[0.5]["ok"] != rows[2.0]["ok"], key
