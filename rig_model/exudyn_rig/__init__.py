"""The MDM roller rig as an Exudyn multibody system (paper section 2.1), top to bottom:

* :mod:`.parameters`: the scaled body and connector parameters from the vehicle and rig files;
* :mod:`.disturbances`: bogie offsets, the dynamic imbalance of wheelsets and rollers, the
  parameter uncertainty (section 3.1.3);
* :mod:`.kinematics`: rotations in the convention of Exudyn's rotation-vector nodes;
* :mod:`.equilibrium`: the static equilibrium the rig starts from (no Exudyn);
* :mod:`.builder`: the Exudyn system: bodies, suspensions, joints, loads;
* :mod:`.kernel`: one compiled evaluation of the rig per solver stage (contacts, loads, supports);
* :mod:`.model`: :class:`~rollerrig.rig_model.exudyn_rig.model.RigModel`, the rig behind its ports
  (``measure``, ``apply``, ``advance``).

Each name's home is its module (``from rollerrig.rig_model.exudyn_rig.model import RigModel``): importing
the package does not import Exudyn.
"""
