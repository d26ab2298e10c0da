"""The wheel-roller contact of the rig: detection, normal and tangential forces, the rig's pairs.

The paper's semi-analytic contact model (section 2.2), in the order a contact is computed:

* :mod:`rollerrig.rig_model.contact.detection`: contact points between two surfaces of revolution, eqs
  (1)-(12) (:func:`detect_contacts`, :class:`ContactDetector`, :class:`ContactPoint`);
* :mod:`rollerrig.rig_model.contact.hertz`: the normal problem, Hertz's ellipse and stiffness (eq (13));
* :mod:`rollerrig.rig_model.contact.kalker`: Kalker's linear creep coefficients (eq (14));
* :mod:`rollerrig.rig_model.contact.forces`: creepages, creep forces and their Shen-Hedrick-Elkins
  saturation, the wrench of a contact and of a pair (eq (15); :func:`contact_wrench`,
  :func:`pair_wrench`, :class:`BodyMotion`);
* :mod:`rollerrig.rig_model.contact.rig_pairs`: the rig's four wheel-roller pairs in one call
  (:class:`RigContact`);
* :mod:`rollerrig.rig_model.contact.kernels`: the maths of all of the above, once, compiled (numba).

This package is the home of the detection, force and pair names (import them from
``rollerrig.rig_model.contact``); the Hertz and Kalker functions and tables live in their modules.
"""

from rollerrig.rig_model.contact.detection import (
    DEFAULT_GRID_STEP,
    ROLLER_TABLE_POINTS,
    ContactDetector,
    ContactPoint,
    KernelArgs,
    RollerPiece,
    contact_detector,
    detect_contacts,
)
from rollerrig.rig_model.contact.forces import (
    DEFAULT_CONTACT_DAMPING,
    DEFAULT_MIN_ROLLING_SPEED,
    BodyMotion,
    ContactWrench,
    PairWrench,
    contact_wrench,
    pair_wrench,
    she_saturation,
)
from rollerrig.rig_model.contact.rig_pairs import (
    INITIAL_CONTACT_CAPACITY,
    PAIR_NAMES,
    PAIRS,
    RigContact,
    RigContactResult,
    wheel_frame_rotation,
)

__all__ = [
    "DEFAULT_CONTACT_DAMPING",
    "DEFAULT_GRID_STEP",
    "DEFAULT_MIN_ROLLING_SPEED",
    "INITIAL_CONTACT_CAPACITY",
    "PAIRS",
    "PAIR_NAMES",
    "ROLLER_TABLE_POINTS",
    "BodyMotion",
    "ContactDetector",
    "ContactPoint",
    "ContactWrench",
    "KernelArgs",
    "PairWrench",
    "RigContact",
    "RigContactResult",
    "RollerPiece",
    "contact_detector",
    "contact_wrench",
    "detect_contacts",
    "pair_wrench",
    "she_saturation",
    "wheel_frame_rotation",
]
