"""Compile (or load from numba's cache) every contact kernel and the HIL tick's once, before the
tests run.

``make test`` runs ``python tests/warm_kernels.py`` before pytest, so that with a cold cache the
compilation (~25 s on 2 cores) happens once instead of in whichever test, or pytest-xdist
worker, calls a kernel first; ``tests/conftest.py`` calls :func:`warm` per test session too
(quick when the cache is warm).
"""

from __future__ import annotations

import time

import numpy as np


def warm() -> float:
    """Call each kernel once with the argument types the code uses; returns the seconds taken."""
    start = time.perf_counter()
    from contact_cases import CENTRED_Y, R_ROLLER, R_WHEEL, RIG, ROLLER, WHEEL

    from rollerrig.rig_model.contact import BodyMotion, ContactDetector, RigContact, contact_wrench
    from rollerrig.rig_model.contact.hertz import hertz_patch
    from rollerrig.rig_model.contact.kalker import creep_coefficients
    from rollerrig.rig_model.profiles import Mirrored

    det = ContactDetector(WHEEL, ROLLER)
    origin = np.array([0.0, CENTRED_Y, R_WHEEL + R_ROLLER - 2e-6])
    (contact, *_) = det.detect(np.eye(3), origin, max_penetration_check=1e-3)
    det.detect_on_grid(np.eye(3), origin, det.scan(np.eye(3), origin))
    det.f_exact(contact.y_w, 0, 0, np.eye(3), origin)
    motion = BodyMotion(origin, np.zeros(3), np.array([0.0, 150.0, 0.0]))
    contact_wrench(contact, motion, BodyMotion(np.zeros(3), np.zeros(3), np.zeros(3)), RIG.material, 0.3)
    hertz_patch(10.0, 20.0, 1e-6, 1e11)
    creep_coefficients(1e-4, 2e-4, 8e10, 0.28)
    axes = np.array([[0.26, 0.0, -R_ROLLER], [-0.26, 0.0, -R_ROLLER]])
    material = RIG.material
    rig = RigContact(WHEEL, Mirrored(WHEEL), ROLLER, Mirrored(ROLLER), material, 0.3, 5e3, 0.15, 0.15, axes)
    state = (np.array([[0.26, 0.0, R_WHEEL], [-0.26, 0.0, R_WHEEL]]), np.stack([np.eye(3)] * 2))
    rig.evaluate(*state, np.zeros((2, 3)), np.array([[0.0, 150.0, 0.0]] * 2), np.array([-150.0, -150.0]))
    _warm_compiled_tick()
    return time.perf_counter() - start


def _warm_compiled_tick() -> None:
    """The HIL tick's kernel (rollerrig.compiled_tick): a CompiledTick loads or compiles it when built."""
    from contact_cases import RIG

    from rollerrig.compiled_tick import CompiledTick
    from rollerrig.hil_blocks.diagram import HilConfig, HilDiagram
    from rollerrig.rig_model.base.vehicle import load_vehicle
    from rollerrig.rig_model.virtual_rig import VirtualRigSet, VirtualRollerRigConfig

    vehicle = load_vehicle("vehicles/manchester_wagon.toml")
    rigs = VirtualRigSet(VirtualRollerRigConfig(), vehicle, RIG, 1e-3, count=4)
    CompiledTick(HilDiagram(HilConfig(), vehicle, RIG, rigs))


if __name__ == "__main__":
    print(f"contact kernels and the HIL tick's kernel ready in {warm():.1f} s")
