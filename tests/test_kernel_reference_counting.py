"""The rule of the kernels compiled without numba's reference counting (``_nrt=False``): they
take arrays their caller keeps alive and give back none. An array returned (a new one or a view,
``_piece``'s slices of the packed pieces) would reach a caller that counts references without
the count it expects, and be freed under it; an allocation does not compile without it."""

from __future__ import annotations

import importlib
import re

import pytest

MODULES = (
    "rollerrig.rig_model.contact.kernels.detection",
    "rollerrig.rig_model.contact.kernels.forces",
    "rollerrig.rig_model.contact.kernels.out_of_round",
    "rollerrig.rig_model.contact.kernels.tabulated",
    "rollerrig.rig_model.contact.kernels.pairs",
    "rollerrig.rig_model.exudyn_rig.kernel",
    "rollerrig.rig_model.exudyn_rig.rotation_kernel",
    "rollerrig.rig_model.exudyn_rig.spring_kernel",
)
#: What an uncounted kernel may return: scalars, None, and tuples of them spelt out (a bare
#: ``tuple`` may hold arrays).
SCALAR_NAMES = {"bool", "float", "int", "None", "tuple"}


def _kernels(module_name: str) -> list:
    module = importlib.import_module(module_name)
    return [
        value
        for value in vars(module).values()
        if getattr(value, "py_func", None) is not None and value.py_func.__module__ == module_name
    ]


def _without_counting(kernel: object) -> bool:
    return kernel.targetoptions.get("_nrt", True) is False


@pytest.mark.parametrize("module_name", MODULES)
def test_uncounted_kernels_return_no_array(module_name: str) -> None:
    for kernel in filter(_without_counting, _kernels(module_name)):
        returned = str(kernel.py_func.__annotations__.get("return"))
        names = set(re.findall(r"[A-Za-z_][A-Za-z_.]*", returned))
        scalars = names <= SCALAR_NAMES and re.search(r"tuple(?!\[)", returned) is None
        assert scalars, f"{module_name}.{kernel.__name__} returns {returned} but is compiled with _nrt=False"


def test_the_hot_helpers_are_uncounted() -> None:
    """The detection's per-evaluation helpers (the exact ``F`` and its parts) stay uncounted: each
    array argument of a counted call costs an atomic increment and decrement (docs/scenarios.md)."""
    detection = importlib.import_module(MODULES[0])
    for name in ("profile_eval", "_line", "_roller_at", "_eval", "_f", "_refine", "_contact", "_interp"):
        assert _without_counting(getattr(detection, name)), name
