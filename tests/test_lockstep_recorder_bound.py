"""The simulator in lockstep never runs more than ``RECORDER_WINDOW`` ticks ahead of the recorder."""

from __future__ import annotations

import logging
import threading
import time
from pathlib import Path

import pytest
from test_lockstep import config, fake_controller

import simserver.node
from fleet import wire
from fleet.bus import Inbox, Message
from fleet.config import load_config
from fleet.keys import Keys
from fleet.memory_bus import MemoryBus, MemoryNetwork
from fleet.proc import StopFlag
from fleet.proto import fleet_pb2 as pb
from simserver.node import SimNode

WINDOW = 2
HOLD_AT = 3  # the recorder reports ticks up to this one at once, then holds its progress back a while
HOLD_S = 0.6


def test_the_simulator_waits_for_the_recorder_to_catch_up(tmp_path: Path, monkeypatch: pytest.MonkeyPatch):
    monkeypatch.setattr(simserver.node, "RECORDER_WINDOW", WINDOW)
    cfg = load_config(config(tmp_path, duration_s=1.0))
    keys = Keys("t")
    net = MemoryNetwork()
    recorder = MemoryBus(net)
    inbox = Inbox()
    recorder.subscribe(keys.everything, inbox)
    recorder.declare_alive(keys.alive("recorder", "rec"))
    seen: list[tuple[int, int, float]] = []  # (sense tick, progress reported when it came, wall time)
    progress = [-1]
    held_since: list[float] = []

    def report(tick: int) -> None:
        progress[0] = tick
        recorder.publish(keys.recorded, pb.Progress(tick=tick).SerializeToString())

    def loop() -> None:
        pending: list[int] = []
        while True:
            msg = inbox.get(0.05)
            now = time.monotonic()
            if held_since and now - held_since[0] >= HOLD_S:
                for t in pending:
                    report(t)
                pending.clear()
            if not isinstance(msg, Message):
                continue
            if msg.key == keys.sense("r1"):
                seen.append((wire.decode(pb.SensorFrame, msg.payload).tick, progress[0], now))
            elif msg.key == keys.truth:
                tick = wire.decode(pb.Truth, msg.payload).tick
                if tick <= HOLD_AT or (held_since and now - held_since[0] >= HOLD_S):
                    report(tick)
                else:
                    held_since[:1] = held_since[:1] or [now]
                    pending.append(tick)
            elif msg.key == keys.clock and (clock := wire.decode(pb.Clock, msg.payload)).final:
                report(clock.tick)  # as the recorder does: it holds the final clock, then leaves
                recorder.close()
                return

    threading.Thread(target=loop, daemon=True).start()
    threads = [fake_controller(net, keys, "r1"), fake_controller(net, keys, "r2")]
    node = SimNode(cfg, keys, MemoryBus(net), logging.getLogger("test"), StopFlag())
    assert node.run() == 0
    for t in threads:
        t.join(10)
    assert [tick for tick, _, _ in seen] == list(range(10))
    for tick, reported, _ in seen:
        assert reported >= tick - WINDOW, f"sense({tick}) went out while the recorder held only {reported}"
    # it did hold the fleet back: sense(HOLD_AT + WINDOW + 2) waited for the held progress
    held = dict((tick, at) for tick, _, at in seen)
    assert held[HOLD_AT + WINDOW + 2] - held[HOLD_AT + WINDOW] >= HOLD_S * 0.8
    assert node.recorded == 10  # the final clock's tick
