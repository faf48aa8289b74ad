"""The simulator's lockstep loop over the in-memory bus: tick order, waiting, misses, malformed input."""

from __future__ import annotations

import logging
import threading
from pathlib import Path

import simserver.node
from fleet import wire
from fleet.bus import Inbox, MemoryBus, MemoryNetwork, Message
from fleet.config import load_config
from fleet.keys import Keys
from fleet.proc import StopFlag
from fleet.proto import fleet_pb2 as pb
from simserver.node import SimNode

ROOT = Path(__file__).resolve().parents[1]
A1 = ROOT / "configs" / "maps" / "a1_figure8.yaml"


def config(tmp_path: Path, duration_s: float, timeout_s: float = 5.0) -> Path:
    p = tmp_path / "c.yaml"
    p.write_text(
        f"map: {{path: {A1}}}\n"
        f"sim: {{duration_s: {duration_s}, cmd_timeout_s: {timeout_s}}}\n"
        "robots:\n  - {id: r1, start: {x_m: 8.5, y_m: 1.1, theta_deg: 0}}\n"
        "  - {id: r2, start: {x_m: 11.5, y_m: 1.1, theta_deg: 0}}\n"
        "target: {behaviour: none}\n"
    )
    return p


def fake_controller(
    net: MemoryNetwork, keys: Keys, rid: str, *, skip_tick: int | None = None, garbage: bool = False
) -> threading.Thread:
    """Answers every sense(k) with cmd(k) = (0.2 m/s, 0), except ``skip_tick``."""
    bus = MemoryBus(net)
    inbox = Inbox()
    bus.subscribe(keys.sense(rid), inbox)
    bus.subscribe(keys.clock, inbox)
    bus.declare_alive(keys.alive("controller", rid))

    def loop() -> None:
        while True:
            msg = inbox.get(10)
            assert isinstance(msg, Message)
            if msg.key == keys.clock:
                if wire.decode(pb.Clock, msg.payload).final:
                    bus.close()
                    return
                continue
            frame = wire.decode(pb.SensorFrame, msg.payload)
            if garbage:
                bus.publish(keys.cmd(rid), b"\xff\xfe not protobuf")
            if frame.tick != skip_tick:
                bus.publish(
                    keys.cmd(rid),
                    wire.encode_command(
                        tick=frame.tick,
                        stamp_ns=frame.stamp_ns,
                        robot_id=rid,
                        linear_mps=0.2,
                        angular_radps=0.0,
                    ),
                )

    t = threading.Thread(target=loop, daemon=True)
    t.start()
    return t


def run_sim(
    tmp_path: Path,
    duration_s: float,
    timeout_s: float = 5.0,
    *,
    skip_tick: int | None = None,
    garbage: bool = False,
    bus_type: type[MemoryBus] = MemoryBus,
) -> tuple[SimNode, list[pb.Truth], list[pb.Clock]]:
    cfg = load_config(config(tmp_path, duration_s, timeout_s))
    keys = Keys("t")
    net = MemoryNetwork()
    tap = Inbox()
    MemoryBus(net).subscribe(keys.everything, tap)
    recorder = MemoryBus(net)
    recorder_clock = Inbox()
    recorder.subscribe(keys.clock, recorder_clock)
    recorder.declare_alive(keys.alive("recorder", "rec"))

    def recorder_leaves_after_the_final_clock() -> None:
        while (msg := recorder_clock.get(10)) is not None:
            if wire.decode(pb.Clock, msg.payload).final:
                recorder.close()
                return

    threading.Thread(target=recorder_leaves_after_the_final_clock, daemon=True).start()
    threads = [
        fake_controller(net, keys, "r1", skip_tick=skip_tick, garbage=garbage),
        fake_controller(net, keys, "r2"),
    ]
    node = SimNode(cfg, keys, bus_type(net), logging.getLogger("test"), StopFlag())
    assert node.run() == 0
    assert recorder.closed  # the simulator closed only after the recorder had left
    for t in threads:
        t.join(10)
    truths, clocks = [], []
    for msg in tap.drain():
        if msg.key == keys.truth:
            truths.append(wire.decode(pb.Truth, msg.payload))
        elif msg.key == keys.clock:
            clocks.append(wire.decode(pb.Clock, msg.payload))
    return node, truths, clocks


def test_lockstep_runs_every_tick_and_moves_robots(tmp_path):
    node, truths, clocks = run_sim(tmp_path, duration_s=1.0)
    assert [c.tick for c in clocks] == list(range(11)) and clocks[-1].final and not clocks[-2].final
    assert [c.stamp_ns for c in clocks[:-1]] == [k * 100_000_000 for k in range(10)]
    assert len(truths) == 10
    x0 = truths[0].robots[0].pose.x_m
    x9 = truths[-1].robots[0].pose.x_m
    assert x9 > x0 + 0.05  # drove forward (+x) under 0.2 m/s commands
    assert node.missed == {"r1": 0, "r2": 0}


def test_a_missing_command_is_counted_and_the_robot_holds_still(tmp_path):
    node, truths, _ = run_sim(tmp_path, duration_s=1.0, timeout_s=0.3, skip_tick=4)
    assert node.missed == {"r1": 1, "r2": 0}
    assert any("missed command: r1" in e for t in truths for e in t.events)
    assert truths[-1].robots[0].missed_commands == 1


def test_malformed_commands_are_counted_and_dropped(tmp_path):
    node, truths, _ = run_sim(tmp_path, duration_s=0.5, garbage=True)
    assert node.malformed == 5
    assert node.missed == {"r1": 0, "r2": 0}
    assert len(truths) == 5


def test_the_simulator_warms_up_before_it_declares_anything(tmp_path, monkeypatch):
    order: list[str] = []
    real_warm_up = simserver.node.warm_up

    def recorded_warm_up(*args, **kwargs):
        order.append("warm-up starts")
        real_warm_up(*args, **kwargs)
        order.append("warm-up done")

    class RecordingBus(MemoryBus):
        def declare_alive(self, key: str) -> None:
            order.append("token")
            super().declare_alive(key)

        def serve(self, key, reply) -> None:
            order.append("map queryable")
            super().serve(key, reply)

    monkeypatch.setattr(simserver.node, "warm_up", recorded_warm_up)
    node, truths, _ = run_sim(tmp_path, duration_s=0.3, bus_type=RecordingBus)
    assert order == ["warm-up starts", "warm-up done", "map queryable", "token"]
    assert len(truths) == 3 and node.missed == {"r1": 0, "r2": 0}
