"""Kalker linear-theory coefficients (rollerrig.rig_model.contact.kalker) against the published table."""

from __future__ import annotations

import csv
import math
from pathlib import Path

import numpy as np
import pytest

from rollerrig.rig_model.contact import kalker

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


# Kalker's table E.3 (source as KALKER_TABLE_E3 below) opens with the limit a/b -> 0 (the
# two-dimensional, strip-like contact): C11 = pi^2 / (4 (1 - nu)) and C22 = pi^2 / 4, printed
# as 2.47, 3.29, 4.93 and 2.47 for nu = 0, 0.25, 0.5; typed in as printed.
KALKER_LIMIT_A_OVER_B_0 = {0.0: ("2.47", "2.47"), 0.25: ("3.29", "2.47"), 0.5: ("4.93", "2.47")}


@pytest.mark.parametrize("nu", NU_NODES)
def test_asymptotes_reach_kalkers_published_limit(nu: float) -> None:
    """Far below the table (a/b = 1e-6) C11 and C22 are Kalker's printed a/b -> 0 limits within
    their rounding; C23 vanishes like sqrt(a/b) (leading term pi sqrt(g) / (3 (1 - nu))): at
    nu = 0 the asymptote just below the table's edge meets the printed a/b = 0.1 entry 0.334
    within 1.5 % (its neglected terms are of higher order in g; measured 0.9 %)."""
    c11, c22, c23, _ = kalker.kalker_coefficients(1e-6, nu)
    for value, printed in zip((c11, c22), KALKER_LIMIT_A_OVER_B_0[nu], strict=True):
        assert abs(value - float(printed)) <= _half_last_digit(printed) * (1 + 1e-9), (value, printed)
    # sqrt scaling: a hundredfold smaller a/b, a tenfold smaller C23 (up to the log term)
    ratio = kalker.kalker_coefficients(1e-6, nu)[2] / kalker.kalker_coefficients(1e-4, nu)[2]
    assert 0.05 < ratio < 0.2
    if nu == 0.0:
        edge = kalker.kalker_coefficients(0.0999, 0.0)[2]
        assert edge == pytest.approx(float(KALKER_TABLE_E3[0.0, 0.1][2]), rel=0.015)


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


# Kalker's published table (J.J. Kalker, Three-Dimensional Elastic Bodies in Rolling Contact,
# Kluwer 1990, Table E.3; first in his 1967 thesis), rows a/b = 0.1, 1 and b/a = 0.1 (a/b = 10),
# typed in here as printed (three significant digits), NOT read from data/contact: a typo in the
# shipped table or a fault of the interpolation shows here. (Transcribed via the reproductions
# listed in shared/reference/kalker_coefficients.csv: CONTACT's linrol, OpenVSD; the a/b = 1,
# nu = 0.25 row is also the one quoted in issue 23.)
KALKER_TABLE_E3 = {
    # (nu, a/b): (C11, C22, C23, C33)
    (0.0, 0.1): ("2.51", "2.51", "0.334", "6.42"),
    (0.0, 1.0): ("3.40", "3.40", "1.33", "1.21"),
    (0.0, 10.0): ("10.7", "10.7", "12.2", "0.795"),
    (0.25, 0.1): ("3.31", "2.52", "0.473", "8.28"),
    (0.25, 1.0): ("4.12", "3.67", "1.47", "1.19"),
    (0.25, 10.0): ("11.7", "12.8", "14.6", "0.526"),
    (0.5, 0.1): ("4.85", "2.53", "0.731", "11.7"),
    (0.5, 1.0): ("5.20", "3.98", "1.63", "1.16"),
    (0.5, 10.0): ("12.9", "16.0", "18.0", "0.228"),
}


def _half_last_digit(printed: str) -> float:
    """Half a unit of the last printed digit: the rounding of a three-digit table entry."""
    decimals = len(printed.partition(".")[2])
    return 0.5 * 10.0 ** (-decimals)


@pytest.mark.parametrize(("nu", "a_over_b"), list(KALKER_TABLE_E3), ids=lambda v: f"{v:g}")
def test_matches_kalkers_published_table(nu: float, a_over_b: float) -> None:
    """Each coefficient within the rounding of the printed value (0.2 % or less), so an error
    of 1 % in any entry or in the interpolation at a node fails."""
    got = kalker.kalker_coefficients(a_over_b, nu)
    for name, value, printed in zip(
        ("C11", "C22", "C23", "C33"), got, KALKER_TABLE_E3[nu, a_over_b], strict=True
    ):
        assert abs(value - float(printed)) <= _half_last_digit(printed) * (1 + 1e-9), (name, value, printed)
