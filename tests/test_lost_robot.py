"""Losing a robot (``sim.on_controller_failure: continue``, paper section 6.3) in the simulator's loop, over
the in-memory bus: a seeded kill takes effect at the tick of ``at_s``, a death the launcher reports takes
effect in the tick it arrives in, and either way the clock lists the robot, its body holds still, nobody
waits for it and the run goes to its last tick."""

from __future__ import annotations

import logging
import threading
from pathlib import Path

from test_lockstep import fake_controller

from fleet import wire
from fleet.bus import Inbox, Message
from fleet.config import load_config
from fleet.keys import Keys
from fleet.memory_bus import MemoryBus, MemoryNetwork
from fleet.proc import StopFlag
from fleet.proto import fleet_pb2 as pb
from simserver.node import SimNode

ROOT = Path(__file__).resolve().parents[1]
A1 = ROOT / "configs" / "maps" / "a1_figure8.yaml"


def config(tmp_path: Path, extra: str) -> Path:
    p = tmp_path / "c.yaml"
    p.write_text(
        f"map: {{path: {A1}}}\n"
        "sim: {duration_s: 1.0, cmd_timeout_s: 5, on_controller_failure: continue}\n"
        "robots:\n  - {id: r1, start: {x_m: 8.5, y_m: 1.1, theta_deg: 0}}\n"
        "  - {id: r2, start: {x_m: 11.5, y_m: 1.1, theta_deg: 0}}\n"
        "target: {behaviour: none}\n" + extra
    )
    return p


def run(
    tmp_path: Path, extra: str, r2_skips: int | None = None, during=None
) -> tuple[SimNode, list[Message]]:
    cfg = load_config(config(tmp_path, extra))
    keys = Keys("t")
    net = MemoryNetwork()
    tap = Inbox()
    MemoryBus(net).subscribe(keys.everything, tap)
    recorder = MemoryBus(net)
    recorder.declare_alive(keys.alive("recorder", "rec"))
    clock = Inbox()
    recorder.subscribe(keys.clock, clock)

    def recorder_and_test() -> None:
        while (msg := clock.get(10)) is not None:
            c = wire.decode(pb.Clock, msg.payload)
            if during is not None:
                during(c, MemoryBus(net), keys)
            recorder.publish(keys.recorded, pb.Progress(tick=c.tick).SerializeToString())
            if c.final:
                recorder.close()
                return

    threading.Thread(target=recorder_and_test, daemon=True).start()
    fake_controller(net, keys, "r1")
    fake_controller(net, keys, "r2", skip_tick=r2_skips)
    node = SimNode(cfg, keys, MemoryBus(net), logging.getLogger("test"), StopFlag())
    assert node.run() == 0
    return node, list(tap.drain())


def decoded(msgs: list[Message], key: str, cls):
    return [wire.decode(cls, m.payload) for m in msgs if m.key == key]


def test_a_seeded_kill_with_continue_loses_the_robot_at_the_tick_of_at_s(tmp_path):
    keys = Keys("t")
    node, msgs = run(tmp_path, "faults: {processes: [{process: controller/r2, at_s: 0.5, action: kill}]}\n")
    assert node.lost == {"r2": 5}
    clocks = decoded(msgs, keys.clock, pb.Clock)
    assert [c.tick for c in clocks] == list(range(11))
    assert [list(c.lost) for c in clocks] == [[]] * 5 + [["r2"]] * 6  # the final clock too
    assert [s.tick for s in decoded(msgs, keys.sense("r2"), pb.SensorFrame)] == [0, 1, 2, 3, 4]
    truths = decoded(msgs, keys.truth, pb.Truth)
    assert any("r2 lost at tick 5 (its controller is killed" in e for e in truths[5].events)
    r2 = [(t.robots[1].pose.x_m, t.robots[1].pose.y_m) for t in truths]
    assert len(set(r2[5:])) == 1 and r2[4] != r2[5]  # moving until tick 5, then still
    r1 = [t.robots[0].pose.x_m for t in truths]
    assert r1[-1] > r1[5] + 0.05  # the team goes on
    # an ordinary clock's bytes are what they were: an empty lost list is left off the wire
    plain = pb.Clock(tick=3, stamp_ns=300_000_000, last_tick=9)
    assert wire.encode_clock(tick=3, stamp_ns=300_000_000, last_tick=9) == plain.SerializeToString()


def test_a_death_the_launcher_reports_ends_the_wait_for_that_robot_in_the_tick_it_comes(tmp_path):
    """r2 never answers tick 3 (its process died); the launcher says so on ``lost``: tick 3's clock is sent
    again listing r2, and the run goes on to its last tick without it."""
    keys = Keys("t")
    told = []

    def report_death(c: pb.Clock, bus: MemoryBus, keys: Keys) -> None:
        if c.tick == 3 and not told:
            told.append(True)
            bus.publish(keys.lost, pb.Lost(robot_id="r2", why="exit status -9 (SIGKILL)").SerializeToString())

    node, msgs = run(tmp_path, "", r2_skips=3, during=report_death)
    assert node.lost == {"r2": 3}
    clocks = decoded(msgs, keys.clock, pb.Clock)
    assert [(c.tick, list(c.lost)) for c in clocks[:5]] == [(0, []), (1, []), (2, []), (3, []), (3, ["r2"])]
    assert clocks[-1].final and clocks[-1].tick == 10 and list(clocks[-1].lost) == ["r2"]
    events = [e for t in decoded(msgs, keys.truth, pb.Truth) for e in t.events]
    assert any("r2 lost at tick 3 (its controller died: exit status -9 (SIGKILL))" in e for e in events)


def test_with_stop_a_seeded_kill_is_not_the_simulators_business(tmp_path):
    p = config(tmp_path, "faults: {processes: [{process: controller/r2, at_s: 0.5, action: kill}]}\n")
    p.write_text(p.read_text().replace("on_controller_failure: continue", "on_controller_failure: stop"))
    cfg = load_config(p)
    node = SimNode(cfg, Keys("t"), MemoryBus(MemoryNetwork()), logging.getLogger("test"), StopFlag())
    assert node.seeded_losses == [] and not node.continue_on_failure
