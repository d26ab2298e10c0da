"""Rotations of the rig's rotation-vector (Lie group) nodes as a compiled (numba) kernel: Exudyn's
RotVecLG node parametrizes its rotation by the rotation vector, whose matrix is Rodrigues'
formula (:func:`rotation_from_vector`; :mod:`rollerrig.rig_model.exudyn_rig.kernel` and
:mod:`rollerrig.rig_model.exudyn_rig.spring_kernel` use it)."""

from __future__ import annotations

import math

import numpy as np
from numba import njit


@njit(cache=True, error_model="numpy", _nrt=False)
def rotation_from_vector(x: float, y: float, z: float, out: np.ndarray) -> None:
    """Rotation matrix of the rotation vector ``(x, y, z)`` (Rodrigues) into ``out`` (3, 3)."""
    angle = math.sqrt(x * x + y * y + z * z)
    if angle < 1e-8:
        a, b = 1.0, 0.5
    else:
        a, b = math.sin(angle) / angle, (1.0 - math.cos(angle)) / (angle * angle)
    # I + a K + b K^2 with K the cross-product matrix of (x, y, z)
    xx, yy, zz, xy, xz, yz = x * x, y * y, z * z, x * y, x * z, y * z
    out[0, 0] = 1.0 - b * (yy + zz)
    out[0, 1] = -a * z + b * xy
    out[0, 2] = a * y + b * xz
    out[1, 0] = a * z + b * xy
    out[1, 1] = 1.0 - b * (xx + zz)
    out[1, 2] = -a * x + b * yz
    out[2, 0] = -a * y + b * xz
    out[2, 1] = a * x + b * yz
    out[2, 2] = 1.0 - b * (xx + yy)
