"""Realtime mode reads its inputs as lockstep does: the recorder's progress is progress, a late command
is late (not malformed), and a paused controller's robot stops until its commands come again.

The simulator runs on the in-memory bus against scripted controllers and a scripted recorder, at a
high ``realtime_factor`` so a few simulated seconds take a fraction of a wall second.
"""

from __future__ import annotations

import logging
import threading
import time
from pathlib import Path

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
FACTOR = 10.0  # 100 ticks a wall second
TICKS = 60


def config(tmp_path: Path, hold_s: float = 0.5) -> Path:
    p = tmp_path / "rt.yaml"
    p.write_text(
        f"map: {{path: {A1}}}\n"
        f"sim: {{mode: realtime, dt_s: 0.1, duration_s: {TICKS / 10}, realtime_factor: {FACTOR}, "
        f"realtime_hold_s: {hold_s}}}\n"
        "robots:\n  - {id: r1, start: {x_m: 8.5, y_m: 1.1, theta_deg: 0}}\n"
        "  - {id: r2, start: {x_m: 11.5, y_m: 1.1, theta_deg: 0}}\n"
        "target: {behaviour: none}\n"
    )
    return p


def controller(net: MemoryNetwork, keys: Keys, rid: str, *, silent: range = range(0), late_by: int = 0):
    """Answers sense(k) with cmd(k) = (0.2 m/s, 0); none for the ticks in ``silent``; ``late_by`` ticks late."""
    bus = MemoryBus(net)
    inbox = Inbox()
    bus.subscribe(keys.sense(rid), inbox)
    bus.subscribe(keys.clock, inbox)
    bus.declare_alive(keys.alive("controller", rid))
    backlog: list[int] = []

    def loop() -> None:
        while True:
            msg = inbox.get(10)
            if not isinstance(msg, Message) or (
                msg.key == keys.clock and wire.decode(pb.Clock, msg.payload).final
            ):
                bus.close()
                return
            if msg.key == keys.clock:
                continue
            tick = int(wire.decode(pb.SensorFrame, msg.payload).tick)
            if tick in silent:
                continue
            backlog.append(tick)
            while backlog and backlog[0] <= tick - late_by:
                k = backlog.pop(0)
                cmd = pb.Command(robot_id=rid, tick=k, linear_mps=0.2, angular_radps=0.0)
                bus.publish(keys.cmd(rid), cmd.SerializeToString())

    thread = threading.Thread(target=loop, daemon=True)
    thread.start()
    return thread


def recorder(net: MemoryNetwork, keys: Keys) -> tuple[threading.Thread, list[tuple[int, float]]]:
    """Reports each truth tick as recorded, as the recorder does; collects (tick, r2's x) from the truth."""
    bus = MemoryBus(net)
    inbox = Inbox()
    bus.subscribe(keys.truth, inbox)
    bus.subscribe(keys.clock, inbox)
    bus.declare_alive(keys.alive("recorder", "rec"))
    poses: list[tuple[int, float]] = []

    def loop() -> None:
        while True:
            msg = inbox.get(10)
            if not isinstance(msg, Message):
                bus.close()
                return
            if msg.key == keys.clock:
                if wire.decode(pb.Clock, msg.payload).final:
                    bus.close()
                    return
                continue
            truth = wire.decode(pb.Truth, msg.payload)
            r2 = next(r for r in truth.robots if r.id == "r2")
            poses.append((int(truth.tick), float(r2.pose.x_m)))
            bus.publish(keys.recorded, pb.Progress(tick=truth.tick).SerializeToString())

    thread = threading.Thread(target=loop, daemon=True)
    thread.start()
    return thread, poses


def run(tmp_path: Path, hold_s: float = 0.5, **r2) -> tuple[SimNode, list[tuple[int, float]]]:
    cfg = load_config(config(tmp_path, hold_s))
    keys = Keys("rt")
    net = MemoryNetwork()
    rec, poses = recorder(net, keys)
    threads = [controller(net, keys, "r1"), controller(net, keys, "r2", **r2), rec]
    node = SimNode(cfg, keys, MemoryBus(net), logging.getLogger("test"), StopFlag())
    t0 = time.monotonic()
    assert node.run() == 0
    assert time.monotonic() - t0 < 30
    for t in threads:
        t.join(10)
    return node, poses


# a tick is 10 ms of wall time here: a loaded machine can hold a scripted controller back for several,
# so the tests that are not about the hold give it 50 ticks
LONG_HOLD_S = 5.0


def test_the_recorders_progress_is_progress_not_a_malformed_command(tmp_path):
    node, poses = run(tmp_path, LONG_HOLD_S)
    assert node.malformed == 0
    assert node.recorded >= TICKS - 3  # it read the progress (the last reports may come after the end)
    assert [t for t, _ in poses] == list(range(TICKS))
    assert node.hold.held == {"r1": 0, "r2": 0}


def test_a_late_command_is_late_not_malformed(tmp_path):
    node, _poses = run(tmp_path, LONG_HOLD_S, late_by=2)
    assert node.malformed == 0
    assert node.missed["r2"] >= TICKS - 5  # its newest command is always two ticks old: behind, counted
    assert node.hold.held["r2"] == 0  # and well within realtime_hold_s


def test_a_paused_controllers_robot_stops_and_drives_on_when_it_is_back(tmp_path):
    silent = range(20, 40)  # two sim seconds without a command from r2
    node, poses = run(tmp_path, silent=silent)
    assert node.malformed == 0
    x = dict(poses)
    # 0.5 s of hold (five ticks) after its last command, then it stands until its commands come again
    assert node.hold.held["r2"] > 10
    standing = [x[k + 1] - x[k] for k in range(32, 39)]  # held from tick 25 at the latest, until 40
    assert max(abs(d) for d in standing) < 1e-9, standing
    assert x[TICKS - 1] - x[45] > 0.1  # and drives on afterwards
    assert x[19] - x[5] > 0.1  # it had been driving before the pause
