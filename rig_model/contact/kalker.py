"""Kalker's linear-theory creepage and spin coefficients (paper section 3.1.2, eq. (14)).

Table: ``data/contact/kalker_coefficients.csv`` (Kalker 1990, Table E.3 via CONTACT ``linrol``;
C33 via OpenVSD; see the file header). ``C11, C22, C23, C33`` are given for ``a/b`` in two halves,
``g = a/b`` (a < b) and ``g = b/a`` (a > b) with ``g = 0.1, 0.2, ..., 1.0``, at
``nu = 0, 0.25, 0.5``. ``a`` is the semi-axis along the rolling direction.

Interpolation (CONTACT ``linrol``): linear in ``g = min(a/b, b/a)`` within each half at each of the
three ``nu`` nodes, then in ``nu`` a parabola through the three nodes fitted to ``1/C``.
Below ``g = 0.1`` CONTACT's asymptotes (csv header) give C11, C22, C23 (a small step against the
table at ``g = 0.1`` remains, as in CONTACT); C33 has no published asymptote and is clamped to its
``g = 0.1`` value of the same half (this underestimates the spin stiffness of very elongated
patches with a << b, where C33 grows roughly like 1/g).

Dimensional coefficients with ``c = sqrt(a b)`` and shear modulus ``G``::

    f11 = G c^2 C11,  f22 = G c^2 C22,  f23 = G c^3 C23,  f33 = G c^4 C33

The table is read once at import into :data:`KALKER_TABLE`; the interpolation is the compiled
:func:`rollerrig.rig_model.contact.kernels.forces.kalker_coefficients`.
"""

from __future__ import annotations

import csv
import math
from pathlib import Path

import numpy as np

from rollerrig.rig_model.base.config import DATA_DIR
from rollerrig.rig_model.contact.kernels import forces as force_kernel

KALKER_TABLE_FILE = DATA_DIR / "contact" / "kalker_coefficients.csv"

_NU_NODES = (0.0, 0.25, 0.5)
_G_NODES = tuple(0.1 * k for k in range(1, 11))


def _read_table(path: Path) -> tuple[tuple[tuple[float, ...], ...], tuple[tuple[float, ...], ...]]:
    """Rows of the two table halves indexed by g = 0.1..1.0.

    Each row holds 12 floats ``C(nu_j, coef_k)`` at index ``4 j + k`` (coef order C11, C22, C23,
    C33). Half 0 is a <= b (g = a/b), half 1 is a >= b (g = b/a).
    """
    with path.open(newline="") as fh:
        rows = list(csv.DictReader(line for line in fh if not line.startswith("#")))
    entries: dict[tuple[float, float], tuple[float, float, float, float]] = {}
    for row in rows:
        key = (float(row["nu"]), float(row["a_over_b"]))
        entries[key] = (float(row["c11"]), float(row["c22"]), float(row["c23"]), float(row["c33"]))
    halves: list[tuple[tuple[float, ...], ...]] = []
    for half in (0, 1):
        table_rows = []
        for g in _G_NODES:
            a_over_b = g if half == 0 else 1.0 / g
            row: list[float] = []
            for nu in _NU_NODES:
                match = [v for (n, ab), v in entries.items() if n == nu and math.isclose(ab, a_over_b)]
                if len(match) != 1:
                    raise RuntimeError(f"{path}: no unique row for nu={nu}, a_over_b={a_over_b:.6g}")
                row.extend(match[0])
            table_rows.append(tuple(row))
        halves.append(tuple(table_rows))
    return halves[0], halves[1]


_HALF_A_LT_B, _HALF_A_GT_B = _read_table(KALKER_TABLE_FILE)

#: The two halves as the flat table of the compiled kernels (a <= b, then a >= b at offset
#: ``force_kernel.KALKER_HALF``; ``rollerrig.rig_model.force_kernel.kalker_coefficients``).
KALKER_TABLE = np.ascontiguousarray(np.asarray((_HALF_A_LT_B, _HALF_A_GT_B), dtype=float).ravel())


def kalker_coefficients(a_over_b: float, nu: float) -> tuple[float, float, float, float]:
    """Kalker's ``(C11, C22, C23, C33)`` [-] for the ellipse ratio ``a/b`` and Poisson ratio ``nu``.

    ``a`` is the semi-axis along the rolling direction, ``b`` the lateral one.
    """
    if not (a_over_b > 0.0 and math.isfinite(a_over_b)):
        raise ValueError(f"kalker: a_over_b must be positive and finite, got {a_over_b!r}")
    if not (0.0 <= nu <= 0.5):
        raise ValueError(f"kalker: poisson ratio nu must be in [0, 0.5], got {nu!r}")
    return force_kernel.kalker_coefficients(KALKER_TABLE, a_over_b, nu)


def creep_coefficients(
    a: float, b: float, shear_modulus: float, nu: float
) -> tuple[float, float, float, float]:
    """Kalker's ``(f11 [N], f22 [N], f23 [N m], f33 [N m^2])`` for semi-axes ``a`` (rolling), ``b``.

    ``f11 = G c^2 C11, f22 = G c^2 C22, f23 = G c^3 C23, f33 = G c^4 C33`` with ``c = sqrt(a b)``.
    """
    if not (a > 0.0 and b > 0.0):
        raise ValueError(f"kalker: semi-axes must be positive, got a={a!r}, b={b!r}")
    if not (0.0 <= nu <= 0.5):
        raise ValueError(f"kalker: poisson ratio nu must be in [0, 0.5], got {nu!r}")
    return force_kernel.creep_coefficients(KALKER_TABLE, a, b, shear_modulus, nu)
