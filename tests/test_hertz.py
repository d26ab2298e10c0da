"""Hertz normal contact (rollerrig.rig_model.contact.hertz) against closed forms and the reference table."""

from __future__ import annotations

import csv
import math
from pathlib import Path

import numpy as np
import pytest

from rollerrig.rig_model.contact import hertz

TABLE = Path(__file__).resolve().parent.parent / "data" / "contact" / "hertz_coefficients.csv"
E_STEEL = 2.0992e11
NU_STEEL = 0.28
E_STAR = E_STEEL / (2.0 * (1.0 - NU_STEEL**2))


def _table_rows() -> list[dict[str, float]]:
    with TABLE.open(newline="") as fh:
        reader = csv.DictReader(line for line in fh if not line.startswith("#"))
        return [{k: float(v) for k, v in row.items() if v} for row in reader]


def test_effective_modulus_matches_contact_form() -> None:
    # CONTACT uses e_star = G / (1 - nu) for identical materials
    g_mod = E_STEEL / (2.0 * (1.0 + NU_STEEL))
    assert hertz.effective_modulus(E_STEEL, NU_STEEL) == pytest.approx(g_mod / (1.0 - NU_STEEL))


def test_sphere_on_plane() -> None:
    radius, force = 0.05, 300.0
    a_ref = (3.0 * force * radius / (4.0 * E_STAR)) ** (1.0 / 3.0)
    A = B = 0.5 / radius  # sphere (1/R both directions) on a plane
    a, b = hertz.semi_axes_from_force(A, B, force, E_STAR)
    assert a == pytest.approx(a_ref, rel=1e-12)
    assert b == pytest.approx(a_ref, rel=1e-12)
    k_h = hertz.hertz_stiffness(A, B, E_STAR)
    assert k_h == pytest.approx(4.0 / 3.0 * E_STAR * math.sqrt(radius), rel=1e-12)
    # classic approach delta = a^2 / R
    delta = hertz.penetration_from_force(A, B, force, E_STAR)
    assert delta == pytest.approx(a_ref**2 / radius, rel=1e-12)


def test_crossed_cylinders_equal_radius_are_circular() -> None:
    radius, force = 0.092, 450.0
    A, B = hertz.curvature_sums((1.0 / radius, 0.0), (0.0, 1.0 / radius))
    a, b = hertz.semi_axes_from_force(A, B, force, E_STAR)
    assert a == pytest.approx(b, rel=1e-12)
    # equivalent to a sphere of radius R on a plane
    assert a == pytest.approx((3.0 * force * radius / (4.0 * E_STAR)) ** (1.0 / 3.0), rel=1e-12)


@pytest.mark.parametrize("row", _table_rows(), ids=lambda r: f"theta={r['theta_deg']:g}")
def test_shape_against_reference_table(row: dict[str, float]) -> None:
    theta = math.radians(row["theta_deg"])
    ratio = (1.0 - math.cos(theta)) / (1.0 + math.cos(theta))
    shape = hertz.ellipse_shape(ratio * 7.0, 7.0)
    # table values are printed with 5 decimals (b_over_a with 8)
    assert shape.g == pytest.approx(row["b_over_a"], abs=6e-9, rel=1e-7)
    for key in ("m", "n", "r_delta"):
        assert getattr(shape, key) == pytest.approx(row[key], abs=6e-6), key
    assert shape.kappa == pytest.approx(row["kappa_kh"], abs=6e-6)


def test_major_axis_along_smaller_curvature() -> None:
    A, B, force = 2.0, 10.0, 200.0
    a1, b1 = hertz.semi_axes_from_force(A, B, force, E_STAR)
    a2, b2 = hertz.semi_axes_from_force(B, A, force, E_STAR)
    assert a1 > b1  # smaller curvature along x -> long in x
    assert (a2, b2) == pytest.approx((b1, a1), rel=1e-14)


def test_spline_matches_direct_root_find() -> None:
    rng = np.random.default_rng(7)
    ratios = np.concatenate(
        [np.exp(rng.uniform(math.log(hertz.MIN_CURVATURE_RATIO), 0.0, 400)), [1e-6, 0.999999, 1.0]]
    )
    worst = 0.0
    for r in ratios:
        fast = hertz.ellipse_shape(1.0, 1.0 / r)
        exact = hertz.ellipse_shape_exact(1.0, 1.0 / r)
        for key in ("g", "m", "n", "r_delta", "kappa"):
            worst = max(worst, abs(getattr(fast, key) / getattr(exact, key) - 1.0))
    assert worst < 1e-8


def test_exact_root_find_solves_the_curvature_relation() -> None:
    from scipy.special import ellipe, ellipk

    for r in (1e-5, 0.01, 0.3, 0.9):
        g = hertz.ellipse_shape_exact(1.0, 1.0 / r).g
        e2 = 1.0 - g * g
        k_int, e_int = ellipk(e2), ellipe(e2)
        assert (k_int - e_int) / (e_int / g**2 - k_int) == pytest.approx(r, rel=1e-9)


@pytest.mark.parametrize("A,B", [(10.87, 8.33), (10.87, 150.0), (10.87, 0.9), (5.0, 5.0)])
def test_force_penetration_inverse_consistency(A: float, B: float) -> None:
    force = 437.0
    delta = hertz.penetration_from_force(A, B, force, E_STAR)
    k_h, a, b = hertz.hertz_patch(A, B, delta, E_STAR)
    assert k_h * delta**1.5 == pytest.approx(force, rel=1e-10)
    assert k_h == pytest.approx(hertz.hertz_stiffness(A, B, E_STAR), rel=1e-14)
    assert (a, b) == pytest.approx(hertz.semi_axes_from_force(A, B, force, E_STAR), rel=1e-10)
    # CONTACT's forms: delta = 2 c^2 g K / (rho E), N = 4 pi c^3 E* sqrt(g) / (3 rho E)
    shape = hertz.ellipse_shape_exact(A, B)
    from scipy.special import ellipe, ellipk

    e2 = 1.0 - shape.g**2
    c2, rho = a * b, 2.0 / (A + B)
    assert delta == pytest.approx(2.0 * c2 * shape.g * ellipk(e2) / (rho * ellipe(e2)), rel=1e-9)
    n_contact = 4.0 * math.pi * c2**1.5 * E_STAR * math.sqrt(shape.g) / (3.0 * rho * ellipe(e2))
    assert n_contact == pytest.approx(force, rel=1e-9)


def test_normal_force_eq13() -> None:
    k_h, k_v = 2.0e10, 5.0e3
    assert hertz.normal_force(1e-6, -1.0, k_h, k_v) == 0.0  # no overlap: no force
    assert hertz.normal_force(0.0, -1.0, k_h, k_v) == 0.0
    elastic = k_h * (3e-6) ** 1.5
    assert hertz.normal_force(-3e-6, 0.0, k_h, k_v) == pytest.approx(elastic, rel=1e-14)
    # approaching (v_n < 0) adds damping force, separating removes it
    assert hertz.normal_force(-3e-6, -0.01, k_h, k_v) == pytest.approx(elastic + 50.0, rel=1e-12)
    assert hertz.normal_force(-3e-6, 0.01, k_h, k_v) == pytest.approx(elastic - 50.0, rel=1e-12)
    # never pulling
    assert hertz.normal_force(-3e-6, 10.0, k_h, k_v) == 0.0


@pytest.mark.parametrize("A,B", [(0.0, 1.0), (-1.0, 2.0), (1.0, math.nan), (1.0, 1e7)])
def test_bad_curvatures_raise(A: float, B: float) -> None:
    with pytest.raises(ValueError, match="hertz"):
        hertz.hertz_patch(A, B, 1e-6, E_STAR)
