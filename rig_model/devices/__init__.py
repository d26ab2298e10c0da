"""The rig's actuators as devices, behind the rig's ``apply`` port (``docs/devices.md``).

* :mod:`rollerrig.rig_model.devices.drives`: a motor with its servo drive (:class:`Drive`): torque and
  torque-rate limits, dead time, current-loop bandwidth, torque ripple locked to the motor angle;
  the roller and bogie-motor drives of a rig (:class:`RigDrives`).

The sensors as devices are in :mod:`rollerrig.rig_model.sensors.devices`. This package is the home of
these names (import them from ``rollerrig.rig_model.devices``).
"""

from rollerrig.rig_model.devices.drives import Drive, RigDrives

__all__ = ["Drive", "RigDrives"]
