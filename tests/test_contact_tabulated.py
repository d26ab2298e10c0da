"""The tabulated contact geometry (``kernels.tabulated``, ``contact.geometry_table``) against the
exact detection it stands for (issue 21, lever 3).

The reference is the exact detection (``kernels.detection.detect_into``, the grid scan checked
against a brute-force solver in ``test_contact_detection.py``) on the same poses: seeded random
poses over the table's range (lateral offset, yaw, roll) and beyond its tolerances (longitudinal
and vertical offsets), for the rig's profiles and for an analytic pair, which gets its own table.
The issue's bounds: contact positions within 1 um, normal forces within 0.5 %; every pose must
have the same number of contacts.
"""

from __future__ import annotations

import numpy as np
import pytest
from contact_cases import ANALYTIC_PAIRS, ROLLER, WHEEL
from scipy.spatial.transform import Rotation

from rollerrig.rig_model.config import load_rig_model
from rollerrig.rig_model.contact import ContactDetector
from rollerrig.rig_model.contact.geometry_table import TableRange, _frame, build_geometry_table
from rollerrig.rig_model.contact.kernels import detection, tabulated
from rollerrig.rig_model.exudyn_rig.parameters import rig_contact, rig_parameters
from rollerrig.rig_model.profiles import Mirrored

POSITION_TOL = 1e-6  # [m], the bound
NORMAL_FORCE_REL = 5e-3  # the bound


def pair_args(wheel: object, roller: object) -> tuple:
    return tuple(ContactDetector(wheel, roller).kernel_args)


def random_pose(rng: np.random.Generator, table: np.ndarray, centre: float) -> tuple[np.ndarray, np.ndarray]:
    """A pose over the table's range: lateral offset within 4 mm of ``centre``, yaw within
    +-10 mrad, roll within +-2 mrad, longitudinal offset within +-3 mm, vertical offset within
    +-0.14 mm of the table's (its tolerance is 0.15 mm)."""
    frame = _frame(rng.uniform(-0.01, 0.01), rng.uniform(-0.002, 0.002))
    origin = np.array(
        [
            rng.uniform(-3e-3, 3e-3),
            centre + rng.uniform(-4e-3, 4e-3),
            table[10] + rng.uniform(-1.4e-4, 1.4e-4),
        ]
    )
    return frame, origin


CASES = {
    "S1002 on UIC60 band, left": (WHEEL, ROLLER, -1.9e-3),
    "S1002 on UIC60 band, right": (Mirrored(WHEEL), Mirrored(ROLLER), 1.9e-3),
    "cone on crown": (*ANALYTIC_PAIRS["cone-on-crown"], 0.0),
    "crown on flat-top spline": (*ANALYTIC_PAIRS["crown-on-flat-top-spline"], 0.0),
}


@pytest.mark.parametrize("case", list(CASES))
def test_tabulated_detection_finds_the_exact_contacts_on_random_poses(case: str) -> None:
    """Every pose: the same contacts as the exact detection (count), positions and penetrations
    to the bounds; the table serves a good share of the poses (else this would test the
    fallback only)."""
    wheel, roller, centre = CASES[case]
    args = pair_args(wheel, roller)
    table = build_geometry_table(args)
    work = detection.workspace(args[2].shape[1])
    rng = np.random.default_rng(21)
    worst_position = worst_penetration = 0.0
    touching = 0
    for _ in range(1500):
        frame, origin = random_pose(rng, table, centre)
        exact_rows, n = detection.detect_into(frame, origin, *args, 0.0, work)
        exact = exact_rows[:n].copy()
        rows, k = tabulated.detect_tabulated(frame, origin, *args, 0.0, work, table)
        assert k == n, (frame[:, 1], origin)
        got = rows[:k][np.argsort(rows[:k, detection.COL_Y_W])]
        exact = exact[np.argsort(exact[:, detection.COL_Y_W])]
        for col in (detection.COL_P_WHEEL, detection.COL_P_ROLLER):
            error = np.abs(got[:, col : col + 3] - exact[:, col : col + 3]).max(initial=0)
            worst_position = max(worst_position, float(error))
        worst_penetration = max(
            worst_penetration,
            float(
                np.abs(got[:, detection.COL_PENETRATION] - exact[:, detection.COL_PENETRATION]).max(initial=0)
            ),
        )
        touching += n > 0
    served, scanned = work[10]
    print(f"{case}: {served / (served + scanned):.1%} served by the table, {touching} poses in contact, "
          f"worst position {worst_position:.2e} m, penetration {worst_penetration:.2e} m")  # fmt: skip
    assert worst_position < POSITION_TOL
    assert worst_penetration < 1e-9  # the normal force goes with penetration^1.5
    assert served / (served + scanned) > 0.15
    assert touching > 300


def test_outside_the_table_the_exact_detection_runs_bit_for_bit() -> None:
    """A lateral offset beyond the table, a vertical offset beyond its tolerance, and an empty
    table: the rows of the exact detection, bit for bit, counted as scanned."""
    args = pair_args(WHEEL, ROLLER)
    table = build_geometry_table(args, TableRange(lateral_half_range=3e-3))
    work = detection.workspace(args[2].shape[1])
    frame = _frame(0.002, 0.0)
    for origin, used in (
        (np.array([0.0, -5e-3, table[10]]), table),
        (np.array([0.0, -1.5e-3, table[10] + 3e-4]), table),
        (np.array([0.0, -1.5e-3, table[10]]), np.zeros(0)),
    ):
        exact, n = detection.detect_into(frame, origin, *args, 1e-3, work)
        exact = exact[:n].copy()
        scanned = work[10][1]
        rows, k = tabulated.detect_tabulated(frame, origin, *args, 1e-3, work, used)
        assert k == n and np.array_equal(rows[:k], exact)
        assert work[10][1] == scanned + (1.0 if used.size else 0.0)


def test_rig_contact_loads_with_the_table_equal_the_exact_ones() -> None:
    """The rig's four pairs (``RigContact.evaluate``) with ``model.contact_geometry =
    "tabulated"`` against the exact configuration, on drawn states near rest: every load to 1e-9
    relative, normal forces to the issue's 0.5 %."""
    base = load_rig_model()
    params = rig_parameters(base)
    exact = rig_contact(base, params)
    tabulated_model = base.model.model_copy(update={"contact_geometry": "tabulated"})
    table = rig_contact(base.model_copy(update={"model": tabulated_model}), params)
    assert all(t.size > 0 for t in table.kernel_args[10]) and all(t.size == 0 for t in exact.kernel_args[10])
    rng = np.random.default_rng(5)
    touching = table.kernel_args[10][0][10]  # the table's vertical offset (at the static indentation)
    heights = [exact.band_origin[(i, 1)][2] + touching for i in (0, 1)]
    compared = 0
    for _ in range(60):
        position = np.array([[params.roller_axes[i][0], rng.uniform(-1e-3, 1e-3), 0.0] for i in (0, 1)])
        angles = rng.uniform([-3e-3, -2e-4], [3e-3, 2e-4], (2, 2))
        rotation = np.array([Rotation.from_euler("ZX", a).as_matrix() for a in angles])
        for i in (0, 1):
            position[i, 2] = heights[i] + rng.uniform(-4e-5, 0.0)
        velocity = rng.normal(0.0, 1e-3, (2, 3)) + [[10.0, 0.0, 0.0]] * 2
        omega = np.array([[0.0, 10.0 / params.wheel_radius, 0.0]] * 2) + rng.normal(0.0, 1e-2, (2, 3))
        roller_speed = -10.0 / params.roller_radius * np.ones(2) * (1.0 + rng.uniform(-0.01, 0.01))
        state = (position, rotation, velocity, omega, roller_speed)
        a, b = exact.evaluate(*state), table.evaluate(*state)
        for name in ("wheelset_force", "wheelset_torque", "roller_torque", "roller_force"):
            x, y = getattr(a, name), getattr(b, name)
            np.testing.assert_allclose(y, x, rtol=1e-9, atol=1e-9 * max(1.0, float(np.abs(x).max())))
        for pa, pb in zip(a.pairs, b.pairs, strict=True):
            assert len(pa.contacts) == len(pb.contacts)
            for ca, cb in zip(pa.contacts, pb.contacts, strict=True):
                assert cb.normal_force == pytest.approx(ca.normal_force, rel=NORMAL_FORCE_REL)
                compared += 1
    served, scanned = table.table_detections
    assert compared > 100 and served > scanned
