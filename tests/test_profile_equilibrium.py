"""The 3D rig builds on every analytic wheel profile over its realistic range (issue 24).

A fixed root bracket of the static equilibrium once stopped cones of conicity 0.1 and above
("f(a) and f(b) must have different signs"): such a cone touches the roller band away from its
nominal rolling circle and presses it with more than its load at the nominal height, so its
approach is negative. Now the brackets are searched
(rollerrig.rig_model.exudyn_rig.equilibrium.bracketed_root).

Checks, against references independent of the root-finding: the contact force at t = 0 sums to
the weight plus the offset force computed from the config's masses alone (closed form) with the
left and right wheels equal, and 10 ms of Exudyn dynamics leave the wheelsets where the
equilibrium put them (a pose that is not an equilibrium drops or launches within 1 ms). A profile
that truly cannot stand gets a message naming it.
"""

from __future__ import annotations

import numpy as np
import pytest
import rig_probe

from rollerrig.rig_model.base.vehicle import ProfileConfig
from rollerrig.rig_model.config import load_rig_model
from rollerrig.rig_model.exudyn_rig.equilibrium import NoStaticPoseError, bracketed_root
from rollerrig.rig_model.exudyn_rig.model import RigModel

CONES = (0.02, 0.05, 0.1, 0.15, 0.2, 0.3, 0.4)  # conicity of wheel treads in service
CROWNS = (0.15, 0.3, 0.6, 1.0, 3.0)  # crown radius [m, full scale]: a worn hollow tread to near-flat


def _config(profile: ProfileConfig):
    cfg = load_rig_model()
    cfg.solver.kind, cfg.solver.step = "explicit", 5e-4
    cfg.disturbances.bogie_offset_y = 6e-4  # Scenario 1's Gy(t0): the offset pose is searched too
    cfg.vehicle = cfg.vehicle.model_copy(update={"wheel_profile": profile})
    return cfg


def _load_from_masses(cfg) -> float:
    """Weight + offset of half carbody, bogie and two wheelsets [N], from the config alone."""
    veh, phi = cfg.vehicle, cfg.rig.scale.phi_L
    mass_full = 0.5 * veh.carbody.mass + veh.bogie.mass + 2 * veh.wheelset.mass
    offset = cfg.model.weight_offset_factor
    factor = 1.0 / phi if offset is None else 1.0 + offset
    return mass_full / phi**3 * cfg.model.gravity * factor


PROFILES = [ProfileConfig(kind="cone", conicity=c) for c in CONES] + [
    ProfileConfig(kind="crown", crown_radius=r) for r in CROWNS
]


@pytest.mark.parametrize("profile", PROFILES, ids=lambda p: f"{p.kind}-{p.conicity or p.crown_radius}")
def test_rig_builds_and_rests_on_the_profile(profile: ProfileConfig) -> None:
    cfg = _config(profile)
    model = RigModel(cfg)
    start = model.body_poses()
    rows = rig_probe.run(model, 0.01)
    fz = rows["truth.contact_force"][0][:, 2]  # front-left, front-right, rear-left, rear-right
    assert fz.sum() == pytest.approx(_load_from_masses(cfg), rel=5e-3)
    assert fz[0] == pytest.approx(fz[1], rel=5e-3)
    assert fz[2] == pytest.approx(fz[3], rel=5e-3)
    poses = model.body_poses()
    for name in ("wheelset_front", "wheelset_rear"):
        # a pose out of equilibrium falls ~ g t^2 / 2 = 0.5 mm in 10 ms (or is thrown up)
        assert abs(poses[name][0][2] - start[name][0][2]) < 1e-6, name


def test_a_profile_that_cannot_stand_is_named() -> None:
    with pytest.raises(NoStaticPoseError, match=r'kind = "cone", conicity = 3\.0.*approach'):
        RigModel(_config(ProfileConfig(kind="cone", conicity=3.0)))


def test_bracketed_root_searches_beyond_the_start_and_reports_no_root() -> None:
    assert bracketed_root(lambda x: x - 0.7, 0.0, (-1.0, 1.0), "x", xtol=1e-14) == pytest.approx(0.7)
    with pytest.raises(NoStaticPoseError, match="y: no root in"):
        bracketed_root(lambda x: np.exp(x), 0.0, (-1.0, 1.0), "y")
