"""What the dashboard and the records see of the Exudyn rig besides its ports: the pose of every
body and the contact points with their forces (:class:`RigViews`, a part of
:class:`rollerrig.rig_model.exudyn_rig.model.RigModel`).
"""

from __future__ import annotations

import exudyn as exu
import numpy as np

from rollerrig.rig_model.contact import PAIRS, RigContactResult
from rollerrig.rig_model.exudyn_rig import kernel as rig_kernel
from rollerrig.rig_model.exudyn_rig.kinematics import rotation_y
from rollerrig.rig_model.exudyn_rig.parameters import ROLLER_NAMES


class RigViews:
    """Body poses and contact points of the current state. The class that has them provides the
    Exudyn system (``mbs``, ``system``), ``parameters``, ``contact``, ``_evaluate_current()`` and the buffers
    of the fused evaluation (``_state``, ``_body``, ``_pairs``, ``_count``, ``_values``)."""

    def body_poses(self) -> dict[str, tuple[np.ndarray, np.ndarray]]:
        """Position [m] and rotation matrix of every body (rollers: axis centre, spin)."""
        poses = {}
        for name, n in self.system.node_index.items():
            pos = np.asarray(self.mbs.GetNodeOutput(n, exu.OutputVariableType.Position))
            rot = np.asarray(self.mbs.GetNodeOutput(n, exu.OutputVariableType.RotationMatrix))
            poses[name] = (pos, rot.reshape(3, 3))
        self._evaluate_current()
        for j, name in enumerate(ROLLER_NAMES):
            angle = float(self._state[j, rig_kernel.STATE_ROLLER_ANGLE])
            poses[name] = (self.parameters.roller_axes[j].copy(), rotation_y(angle))
        return poses

    def contact_result(self) -> RigContactResult:
        """The contact evaluation of the current state (the one the loads see): loads per body
        and, in ``pairs``, every contact point with its forces (band frame of its roller)."""
        self._evaluate_current()
        return RigContactResult.from_arrays(
            self._body.copy(), self._pairs.copy(), self._count.copy(), self._values.copy()
        )

    def contact_points(self) -> list[dict[str, object]]:
        """Contact points [m] and the contact force on each wheel [N, scaled], global frame, with
        the pair name and the normal force: the points of :meth:`contact_result` shifted from
        their roller's band frame (parallel to the global frame) by its origin (the contact
        model's ``band_origin``)."""
        return self.contact_result().points([self.contact.band_origin[pair] for pair in PAIRS])
