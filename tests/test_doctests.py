"""The examples in the docstrings of the names vlcpose exports run, and print what they say."""

import doctest
import inspect

import pytest

import vlcpose
from vlcpose import status

# Exported names without an example of their own: the subpackages.
WITHOUT = {"sim", "vlc"}


def _run(obj, name) -> tuple[int, int]:
    """(examples, failures) of the docstring of `obj` itself."""
    finder = doctest.DocTestFinder(recurse=False)
    runner = doctest.DocTestRunner(optionflags=doctest.ELLIPSIS | doctest.NORMALIZE_WHITESPACE)
    examples = 0
    for test in finder.find(obj, name):
        examples += len(test.examples)
        runner.run(test)
    return examples, runner.failures


@pytest.mark.parametrize("name", sorted(set(vlcpose.__all__) - WITHOUT))
def test_each_exported_names_examples_run(name):
    obj = getattr(vlcpose, name)
    assert inspect.getdoc(obj), f"vlcpose.{name} has no docstring"
    examples, failures = _run(obj, f"vlcpose.{name}")
    assert examples > 0, f"vlcpose.{name}'s docstring has no example"
    assert failures == 0, f"vlcpose.{name}'s examples fail (above)"


def test_the_status_vocabularys_examples_run():
    examples, failures = _run(status, "vlcpose.status")
    assert examples > 0 and failures == 0
