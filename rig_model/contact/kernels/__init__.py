"""The contact maths, once, as compiled (numba) kernels: :mod:`.detection` (eqs (1)-(12)),
:mod:`.forces` (eqs (13)-(15), Hertz, Kalker, saturation) and :mod:`.pairs` (the rig's four
wheel-roller pairs in one call). The checked public functions are those of
:mod:`rollerrig.rig_model.contact`."""
