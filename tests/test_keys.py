"""The key space: every key under fleet/<run>/, built in one module."""

import pytest

from fleet.keys import Keys


def test_keys_of_a_run():
    k = Keys("r-1")
    assert k.sense("r1") == "fleet/r-1/robot/r1/sense"
    assert k.cmd("r2") == "fleet/r-1/robot/r2/cmd"
    assert k.share("a") == "fleet/r-1/robot/a/share"
    assert k.cloud("a") == "fleet/r-1/robot/a/cloud"
    assert k.truth == "fleet/r-1/truth"
    assert k.clock == "fleet/r-1/clock"
    assert k.map == "fleet/r-1/map"
    assert k.everything == "fleet/r-1/**"
    assert k.alive("controller", "r1") == "fleet/r-1/alive/controller/r1"


def test_relative_and_back():
    k = Keys("x")
    assert k.relative("fleet/x/robot/r1/sense") == "robot/r1/sense"
    assert k.absolute("truth") == "fleet/x/truth"
    assert k.robot_of("fleet/x/robot/r7/cmd") == "r7"
    assert k.robot_of("fleet/x/truth") is None
    assert k.parse_alive("fleet/x/alive/simserver/sim") == ("simserver", "sim")
    assert k.parse_alive("fleet/y/alive/simserver/sim") is None
    with pytest.raises(ValueError):
        k.relative("fleet/other/truth")


@pytest.mark.parametrize("bad", ["", "a/b", "a*", "$x", "a b"])
def test_bad_ids_rejected(bad):
    with pytest.raises(ValueError):
        Keys(bad)
    with pytest.raises(ValueError):
        Keys("ok").sense(bad)
