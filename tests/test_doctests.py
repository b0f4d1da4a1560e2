"""The numpydoc ``Examples`` of the most used public functions run as doctests (closed-form values)."""

import doctest
import importlib

import pytest

MODULES = ["nanotune.params", "nanotune.analysis.metrics", "nanotune.analysis.crossings", "nanotune.frd",
           "nanotune.design.loopshape",
           "nanotune.design.siso", "nanotune.plant.realize", "nanotune.plant.statespace", "nanotune.optimize.gradient",
           "nanotune.optimize.shaping", "nanotune.optimize.cost", "nanotune.io.results", "nanotune.config.units",
           "nanotune.config.loader", "nanotune.motion.profile", "nanotune.motion.tracking", "nanotune.measure.quadrature",
           "nanotune.api"]


@pytest.mark.parametrize("name", MODULES)
def test_the_examples_run(name):
    r = doctest.testmod(importlib.import_module(name), optionflags=doctest.ELLIPSIS)
    assert r.failed == 0
    assert r.attempted > 0


def test_twenty_functions_have_examples():
    finder = doctest.DocTestFinder()
    with_examples = [t.name for m in MODULES for t in finder.find(importlib.import_module(m)) if t.examples]
    assert len(with_examples) >= 20, with_examples
