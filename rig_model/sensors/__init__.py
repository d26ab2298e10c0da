"""What the rig measures, and the one owner of the measurement noise.

* :mod:`rollerrig.rig_model.sensors.measurements`: the rig's sensor read (:class:`Sensors`): roller speeds
  and angles and the support forces T_mis, nothing more (:class:`RigMeasurements`); the ground
  truth recorded for evaluation only (:class:`RigTruth`);
* :mod:`rollerrig.rig_model.sensors.noise`: the seeded noise of those channels (:class:`MeasurementNoise`).

This package is the home of these names (import them from ``rollerrig.rig_model.sensors``).
"""

from rollerrig.rig_model.sensors.measurements import (
    REFILL_STAGGER,
    RigMeasurements,
    RigTruth,
    Sensors,
    support_reaction,
)
from rollerrig.rig_model.sensors.noise import MeasurementNoise, NoiseSample

__all__ = [
    "REFILL_STAGGER",
    "MeasurementNoise",
    "NoiseSample",
    "RigMeasurements",
    "RigTruth",
    "Sensors",
    "support_reaction",
]
