"""The examples in the docstrings of the HIL blocks, run on the installed modules.

pytest's ``--doctest-modules`` would import ``hil_blocks/wsp.py`` by its folder, as a second module
named after the folder beside the installed ``rollerrig.hil_blocks.wsp`` (``package-dir``): two copies of
every class, and ``isinstance`` fails across them. So ``hil_blocks/`` is not a pytest test path;
this file imports each module of :mod:`rollerrig.hil_blocks` by its installed name and runs every
docstring that has examples, one test per docstring (what ``--doctest-modules`` collected), with
pytest's default option ``ELLIPSIS``. ``--doctest-modules`` still runs the examples of ``tests/``.
"""

from __future__ import annotations

import doctest
import importlib
import pkgutil

import pytest

import rollerrig.hil_blocks


def _docstring_tests() -> list[doctest.DocTest]:
    """Every docstring with examples of the package and its modules, by qualified name."""
    modules = [rollerrig.hil_blocks] + [
        importlib.import_module(info.name)
        for info in pkgutil.iter_modules(rollerrig.hil_blocks.__path__, "rollerrig.hil_blocks.")
    ]
    finder = doctest.DocTestFinder()
    return sorted(
        (test for module in modules for test in finder.find(module, module.__name__) if test.examples),
        key=lambda test: test.name,
    )


@pytest.mark.parametrize("test", _docstring_tests(), ids=lambda test: test.name)
def test_docstring_examples(test: doctest.DocTest) -> None:
    report: list[str] = []
    runner = doctest.DocTestRunner(optionflags=doctest.ELLIPSIS)
    result = runner.run(test, out=report.append)
    assert result.failed == 0, "".join(report)
