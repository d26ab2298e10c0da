"""Kalker linear-theory coefficients (rig_model.kalker) against the published table."""

from __future__ import annotations

import csv
import math
from pathlib import Path

import numpy as np
import pytest

from rig_model import kalker

TABLE = Path(__file__).resolve().parent.parent / "data" / "contact" / "kalker_coefficients.csv"
NU_NODES = (0.0, 0.25, 0.5)


def _rows() -> list[dict[str, float]]:
    with TABLE.open(newline="") as fh:
        reader = csv.DictReader(line for line in fh if not line.startswith("#"))
        return [{k: float(v) for k, v in row.items()} for row in reader]


ROWS = _rows()


def _entry(nu: float, a_over_b: float) -> np.ndarray:
    (row,) = [r for r in ROWS if r["nu"] == nu and math.isclose(r["a_over_b"], a_over_b)]
    return np.array([row["c11"], row["c22"], row["c23"], row["c33"]])


def test_table_has_all_entries() -> None:
    assert len(ROWS) == 57
    assert sorted({r["nu"] for r in ROWS}) == list(NU_NODES)


@pytest.mark.parametrize("row", ROWS, ids=lambda r: f"nu={r['nu']}-ab={r['a_over_b']:.4g}")
def test_reproduces_every_table_entry(row: dict[str, float]) -> None:
    got = kalker.kalker_coefficients(row["a_over_b"], row["nu"])
    want = (row["c11"], row["c22"], row["c23"], row["c33"])
    # a_over_b is printed with 10 digits (1/0.9 = 1.111111111): relative step ~1e-10 in g
    assert got == pytest.approx(want, rel=1e-9)


@pytest.mark.parametrize("a_over_b", [0.03, 0.1, 0.37, 0.5, 1.0, 1.7, 4.2, 10.0, 25.0])
def test_c11_equals_c22_at_nu_zero(a_over_b: float) -> None:
    c11, c22, _, _ = kalker.kalker_coefficients(a_over_b, 0.0)
    assert c11 == pytest.approx(c22, rel=1e-12)


@pytest.mark.parametrize("nu", [0.1, 0.28, 0.3, 0.45])
def test_nu_interpolation_is_parabola_in_inverse(nu: float) -> None:
    for a_over_b in (0.2, 0.7, 1.0, 1.25, 5.0):
        nodes = np.array([_entry(n, a_over_b) for n in NU_NODES])  # (3, 4)
        want = [1.0 / np.polyval(np.polyfit(NU_NODES, 1.0 / nodes[:, k], 2), nu) for k in range(4)]
        got = kalker.kalker_coefficients(a_over_b, nu)
        assert got == pytest.approx(want, rel=1e-12)
        # lies between the neighbouring nodes (the coefficients are monotonic in nu here)
        for k in range(3):
            lo, hi = sorted(nodes[:, k])[0], sorted(nodes[:, k])[-1]
            assert lo - 1e-12 <= got[k] <= hi + 1e-12


def test_interpolation_linear_in_g_within_each_half() -> None:
    nu = 0.25
    # a < b half: g = a/b = 0.55 between rows 0.5 and 0.6
    mid = 0.5 * (_entry(nu, 0.5) + _entry(nu, 0.6))
    assert kalker.kalker_coefficients(0.55, nu) == pytest.approx(mid, rel=1e-12)
    # a > b half: g = b/a = 0.55 between a/b = 2 and 1/0.6
    mid = 0.5 * (_entry(nu, 2.0) + _entry(nu, 1.0 / 0.6))
    assert kalker.kalker_coefficients(1.0 / 0.55, nu) == pytest.approx(mid, rel=1e-12)


@pytest.mark.parametrize("nu", NU_NODES)
@pytest.mark.parametrize("a_over_b", [0.1, 10.0])
def test_asymptotes_close_to_table_edge(nu: float, a_over_b: float) -> None:
    # just outside the table the asymptotic formulas take over: they must agree with the g = 0.1
    # row within a few percent (CONTACT accepts the same step; largest: C23, nu = 0.5, a < b, 6 %)
    just_outside = a_over_b * (0.999 if a_over_b < 1 else 1.001)
    got = np.array(kalker.kalker_coefficients(just_outside, nu))
    want = _entry(nu, a_over_b)
    assert got[:3] == pytest.approx(want[:3], rel=0.06)
    assert got[3] == pytest.approx(want[3], rel=1e-12)  # C33 clamped at the table edge


def test_asymptote_c23_limit_a_much_smaller_than_b() -> None:
    # Kalker: for a/b -> 0, C23 -> pi sqrt(g) / (3 (1 - nu)) (1 + nu (ln(16/g) - 5))
    g, nu = 1e-3, 0.3
    c23 = kalker.kalker_coefficients(g, nu)[2]
    assert c23 == pytest.approx(
        math.pi * math.sqrt(g) / (3 * (1 - nu)) * (1 + nu * (math.log(16 / g) - 5)), rel=1e-12
    )


def test_creep_coefficients_dimensions() -> None:
    a, b, shear, nu = 4e-4, 5e-4, 8.2e10, 0.25
    f11, f22, f23, f33 = kalker.creep_coefficients(a, b, shear, nu)
    c11, c22, c23, c33 = kalker.kalker_coefficients(a / b, nu)
    c = math.sqrt(a * b)
    assert (f11, f22, f23, f33) == pytest.approx(
        (shear * c**2 * c11, shear * c**2 * c22, shear * c**3 * c23, shear * c**4 * c33), rel=1e-14
    )
    # same shape, doubled size: f11 x4, f23 x8, f33 x16
    g11, g22, g23, g33 = kalker.creep_coefficients(2 * a, 2 * b, shear, nu)
    assert (g11 / f11, g22 / f22, g23 / f23, g33 / f33) == pytest.approx((4, 4, 8, 16), rel=1e-12)


@pytest.mark.parametrize(
    "a_over_b,nu", [(0.0, 0.25), (-1.0, 0.25), (math.nan, 0.25), (1.0, -0.1), (1.0, 0.6)]
)
def test_bad_input_raises(a_over_b: float, nu: float) -> None:
    with pytest.raises(ValueError, match="kalker"):
        kalker.kalker_coefficients(a_over_b, nu)
