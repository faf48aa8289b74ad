"""The controller process's loop over the in-memory bus: map by query, lockstep, bad input dropped."""

from __future__ import annotations

import logging
import math
import threading
import time
from pathlib import Path

import numpy as np

import controller.node
from controller.node import ControllerNode
from fleet import wire
from fleet.bus import AliveEvent, Inbox, Message
from fleet.config import load_config
from fleet.keys import Keys
from fleet.maps import load_map
from fleet.memory_bus import MemoryBus, MemoryNetwork
from fleet.proc import StopFlag
from fleet.proto import fleet_pb2 as pb

ROOT = Path(__file__).resolve().parents[1]
A1 = ROOT / "configs" / "maps" / "a1_figure8.yaml"


def sense(tick: int) -> bytes:
    return wire.encode_sense(
        tick=tick,
        stamp_ns=tick * 100_000_000,
        robot_id="r1",
        dt_s=0.1,
        odom_xyt=(8.5, 1.1, math.pi),
        angle_min_rad=-math.pi / 2,
        angle_increment_rad=math.pi / 179,
        range_max_m=8.0,
        ranges_m=np.full(180, 8.0),
    )


def test_controller_answers_each_sense_and_drops_malformed_input(tmp_path):
    cfg_path = tmp_path / "c.yaml"
    cfg_path.write_text(
        f"map: {{path: {A1}}}\nrobots:\n  - {{id: r1, start: {{x_m: 8.5, y_m: 1.1}}}}\n"
        "  - {id: r2, start: {x_m: 11.5, y_m: 1.1}}\ncontroller: {particles: 300, force_subset: 50}\n"
    )
    cfg = load_config(cfg_path)
    keys = Keys("t")
    net = MemoryNetwork()
    sim = MemoryBus(net)
    sim.serve(keys.map, lambda: wire.encode_map(load_map(A1).grid))
    sim.declare_alive(keys.alive("simserver", "sim"))
    cmds, clouds = Inbox(), Inbox()
    sim.subscribe(keys.cmd("r1"), cmds)
    sim.subscribe(keys.cloud("r1"), clouds)
    alive = Inbox()
    sim.watch_alive(keys.alive("controller", "r1"), alive)
    node = ControllerNode(cfg, "r1", keys, MemoryBus(net), logging.getLogger("test"), StopFlag())
    result: list[int] = []
    thread = threading.Thread(target=lambda: result.append(node.run()), daemon=True)
    thread.start()
    assert isinstance(alive.get(30), AliveEvent)  # up once it has the map and its subscriptions

    sim.publish(keys.sense("r1"), b"\xff\xfe not a frame")  # malformed: counted and dropped
    sim.publish(
        keys.share("r2"),
        wire.encode_share(
            tick=0, stamp_ns=0, robot_id="r3", pose_xyt=(1, 1, 0), target_xy=None, particles_xy=None
        ),
    )  # lies about its sender
    sim.publish(
        keys.share("r2"),
        wire.encode_share(
            tick=0, stamp_ns=0, robot_id="r2", pose_xyt=(math.nan, 1, 0), target_xy=None, particles_xy=None
        ),
    )  # no real pose: the brain's grid walks would read garbage
    nan_sense = wire.decode(pb.SensorFrame, sense(0))
    nan_sense.odom.x_m = math.inf
    sim.publish(keys.sense("r1"), nan_sense.SerializeToString())  # nor a real odometry
    sim.publish(keys.clock, wire.encode_clock(tick=0, stamp_ns=0, last_tick=1))
    sim.publish(keys.sense("r1"), sense(0))
    first = cmds.get(30)
    assert isinstance(first, Message) and wire.decode(pb.Command, first.payload).tick == 0
    # tick 1 waits for the teammate's share of tick 0
    sim.publish(keys.clock, wire.encode_clock(tick=1, stamp_ns=100_000_000, last_tick=1))
    sim.publish(keys.sense("r1"), sense(1))
    assert cmds.get(0.5) is None
    sim.publish(
        keys.share("r2"),
        wire.encode_share(
            tick=0, stamp_ns=0, robot_id="r2", pose_xyt=(11.5, 1.1, 0), target_xy=None, particles_xy=None
        ),
    )
    second = cmds.get(30)
    assert isinstance(second, Message) and wire.decode(pb.Command, second.payload).tick == 1
    sim.publish(keys.clock, wire.encode_clock(tick=2, stamp_ns=200_000_000, last_tick=1, final=True))
    thread.join(30)
    assert result == [0]
    assert node.malformed == 4
    # the cloud's points on view ticks only (view_hz 2 at dt 0.1 s: ticks 0, 5, ...), its mean every tick
    got = [wire.decode(pb.Cloud, m.payload) for m in clouds.drain() if isinstance(m, Message)]
    assert [c.tick for c in got] == [0, 1]
    assert len(got[0].xy_m) == 2 * 200 and len(got[1].xy_m) == 0  # cloud_max_points 200 of the 300
    assert all(c.total_particles == 300 and 0 < c.metrics.mean_x_m < 20 for c in got)
    # and every particle counted on the view grid (A1, 20 m: 0.3 m cells, two planning cells), view ticks only
    density = wire.decode_density(got[0])
    assert density is not None and wire.decode_density(got[1]) is None
    grid, counts = density
    assert grid.cell_m == 2 * cfg.map.cell_m and counts.shape == (grid.rows, grid.cols)
    assert counts.sum() == 300 and grid.cols * grid.cell_m >= 20.0
    # the brain plans on the 15 cm grid and casts footprints on the map the simulator sent (5 cm)
    assert node.brain is not None
    assert (
        node.brain.grid.cell_m == cfg.map.cell_m and node.brain.sight_grid.cell_m == load_map(A1).grid.cell_m
    )
    assert np.array_equal(node.brain.sight_grid.blocked, load_map(A1).grid.blocked)


def test_controller_declares_its_token_only_after_the_warm_up(tmp_path, monkeypatch):
    cfg_path = tmp_path / "c.yaml"
    cfg_path.write_text(
        f"map: {{path: {A1}}}\nrobots:\n  - {{id: r1, start: {{x_m: 8.5, y_m: 1.1}}}}\n"
        "controller: {particles: 300, force_subset: 50}\n"
    )
    order: list[str] = []
    real_warm_up = controller.node.warm_up

    def recorded_warm_up(*args, **kwargs):
        order.append("warm-up starts")
        brain = real_warm_up(*args, **kwargs)
        order.append("warm-up done")
        return brain

    class RecordingBus(MemoryBus):
        def declare_alive(self, key: str) -> None:
            order.append(f"token {key.rsplit('/', 1)[-1]}")
            super().declare_alive(key)

    monkeypatch.setattr(controller.node, "warm_up", recorded_warm_up)
    keys = Keys("t")
    net = MemoryNetwork()
    sim = MemoryBus(net)
    sim.serve(keys.map, lambda: wire.encode_map(load_map(A1).grid))
    sim.declare_alive(keys.alive("simserver", "sim"))
    alive = Inbox()
    sim.watch_alive(keys.alive("controller", "r1"), alive)
    node = ControllerNode(
        load_config(cfg_path), "r1", keys, RecordingBus(net), logging.getLogger("t"), StopFlag()
    )
    result: list[int] = []
    thread = threading.Thread(target=lambda: result.append(node.run()), daemon=True)
    thread.start()
    assert isinstance(alive.get(30), AliveEvent)
    sim.publish(keys.clock, wire.encode_clock(tick=0, stamp_ns=0, last_tick=0))
    sim.publish(keys.clock, wire.encode_clock(tick=0, stamp_ns=0, last_tick=0, final=True))  # no tick 0 yet
    thread.join(1)
    assert thread.is_alive()  # a final clock that follows no tick it answered ends nothing
    sim.publish(keys.sense("r1"), sense(0))
    sim.publish(keys.clock, wire.encode_clock(tick=1, stamp_ns=100_000_000, last_tick=0, final=True))
    thread.join(30)
    assert result == [0]
    assert order == ["warm-up starts", "warm-up done", "token r1"]


def share(tick: int, rid: str = "r2") -> bytes:
    return wire.encode_share(
        tick=tick,
        stamp_ns=tick * 100_000_000,
        robot_id=rid,
        pose_xyt=(11.5, 1.1, 0),
        target_xy=None,
        particles_xy=None,
    )


def test_a_gap_heals_duplicates_are_answered_and_forged_clocks_end_nothing(tmp_path):
    """The catch-up protocol from one controller's side: a sense for a tick it answered brings that
    tick's outputs again, byte for byte; a teammate whose token goes away stays in the wait set; its
    token coming back brings this controller's kept shares again; only the simulator's clock ends it."""
    cfg_path = tmp_path / "c.yaml"
    cfg_path.write_text(
        f"map: {{path: {A1}}}\nrobots:\n  - {{id: r1, start: {{x_m: 8.5, y_m: 1.1}}}}\n"
        "  - {id: r2, start: {x_m: 11.5, y_m: 1.1}}\ncontroller: {particles: 300, force_subset: 50}\n"
    )
    cfg = load_config(cfg_path)
    keys = Keys("t")
    net = MemoryNetwork()
    sim = MemoryBus(net)
    sim.serve(keys.map, lambda: wire.encode_map(load_map(A1).grid))
    sim.declare_alive(keys.alive("simserver", "sim"))
    out = Inbox()
    for key in (keys.cmd("r1"), keys.share("r1"), keys.cloud("r1")):
        sim.subscribe(key, out)
    alive = Inbox()
    sim.watch_alive(keys.alive("controller", "r1"), alive)
    teammate = MemoryBus(net)
    teammate.declare_alive(keys.alive("controller", "r2"))
    node = ControllerNode(cfg, "r1", keys, MemoryBus(net), logging.getLogger("test"), StopFlag())
    result: list[int] = []
    thread = threading.Thread(target=lambda: result.append(node.run()), daemon=True)
    thread.start()
    assert isinstance(alive.get(30), AliveEvent)

    def outputs(n: int) -> list[Message]:
        got = [out.get(30) for _ in range(n)]
        assert all(isinstance(m, Message) for m in got)
        return got  # type: ignore[return-value]

    sim.publish(keys.clock, wire.encode_clock(tick=0, stamp_ns=0, last_tick=1))
    sim.publish(keys.sense("r1"), sense(0))
    tick0 = outputs(3)
    assert [m.key.rsplit("/", 1)[-1] for m in tick0] == ["share", "cloud", "cmd"]
    # the simulator did not get cmd(0): it sends sense(0) again, the controller says tick 0 again
    sim.publish(keys.sense("r1"), sense(0))
    assert outputs(3) == tick0
    # the teammate's link drops: it stays in the wait set, tick 1 waits for its share(0)
    teammate.close()
    sim.publish(keys.clock, wire.encode_clock(tick=1, stamp_ns=100_000_000, last_tick=1))
    sim.publish(keys.sense("r1"), sense(1))
    # the tick waits: the simulator re-sends its clock, a repeat and no dropped input
    sim.publish(keys.clock, wire.encode_clock(tick=1, stamp_ns=100_000_000, last_tick=1))
    time.sleep(0.3)
    assert all(m.key != keys.cmd("r1") for m in out.drain())
    # it comes back: r1 re-sends what r2 may have lost (its share of tick 0), then steps on r2's share(0)
    back = MemoryBus(net)
    back.declare_alive(keys.alive("controller", "r2"))
    again = out.get(30)
    assert isinstance(again, Message) and again.key == keys.share("r1") and again.payload == tick0[0].payload
    back.publish(keys.share("r2"), share(0))
    back.publish(keys.share("r2"), share(0))  # a duplicate is taken once
    cmd_ticks = []
    while 1 not in cmd_ticks:  # the re-sent tick 0 (share, cloud, cmd), then tick 1
        m = out.get(30)
        assert isinstance(m, Message)
        if m.key == keys.cmd("r1"):
            cmd_ticks.append(wire.decode(pb.Command, m.payload).tick)
    assert cmd_ticks in ([0, 1], [1])
    time.sleep(0.2)
    assert [m.key for m in out.drain() if m.key == keys.cmd("r1")] == []  # the duplicate share: no step
    # forged final clocks: out of sequence, or not after the last tick answered
    sim.publish(keys.clock, wire.encode_clock(tick=0, stamp_ns=0, last_tick=0, final=True))
    sim.publish(keys.clock, wire.encode_clock(tick=5, stamp_ns=0, last_tick=4, final=True))
    sim.publish(keys.clock, wire.encode_clock(tick=10**6, stamp_ns=0, last_tick=4))  # would hide the real one
    thread.join(0.5)
    assert thread.is_alive()
    sim.publish(keys.clock, wire.encode_clock(tick=2, stamp_ns=200_000_000, last_tick=1, final=True))
    thread.join(30)
    assert result == [0]
    assert node.duplicates >= 3 and node.malformed == 0
    assert node.drops.counts == {"clock": 3}  # the forged ones only
    back.close()
    sim.close()
