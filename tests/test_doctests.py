"""The examples in module docstrings are run, so they stay true."""

import doctest

import pytest

import fleet.config.schema
import fleet.keys
import fleet.presence
import fleet.proc
import fleet.seeds
import fleet.tools.formats.mcaplog
import fleet.tools.observe.pinned
import fleet.tools.run.summary


@pytest.mark.parametrize(
    "module",
    [
        fleet.config.schema,
        fleet.keys,
        fleet.seeds,
        fleet.presence,
        fleet.proc,
        fleet.tools.formats.mcaplog,
        fleet.tools.observe.pinned,
        fleet.tools.run.summary,
    ],
    ids=lambda m: m.__name__,
)
def test_docstring_examples(module):
    result = doctest.testmod(module)
    assert result.attempted > 0 and result.failed == 0
