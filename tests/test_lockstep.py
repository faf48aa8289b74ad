"""The simulator's lockstep loop over the in-memory bus: tick order, waiting, catch-up, watchdog, bad input."""

from __future__ import annotations

import logging
import threading
from pathlib import Path

import simserver.node
from fleet import wire
from fleet.bus import Inbox, Message
from fleet.config import load_config
from fleet.keys import SIMSERVER, Keys
from fleet.memory_bus import MemoryBus, MemoryNetwork
from fleet.proc import StopFlag
from fleet.proto import fleet_pb2 as pb
from simserver.node import SimNode

ROOT = Path(__file__).resolve().parents[1]
A1 = ROOT / "configs" / "maps" / "a1_figure8.yaml"


def config(tmp_path: Path, duration_s: float, timeout_s: float = 5.0, abort_s: float = 60.0) -> Path:
    p = tmp_path / "c.yaml"
    p.write_text(
        f"map: {{path: {A1}}}\n"
        f"sim: {{duration_s: {duration_s}, cmd_timeout_s: {timeout_s}, stall_abort_s: {abort_s}}}\n"
        "robots:\n  - {id: r1, start: {x_m: 8.5, y_m: 1.1, theta_deg: 0}}\n"
        "  - {id: r2, start: {x_m: 11.5, y_m: 1.1, theta_deg: 0}}\n"
        "target: {behaviour: none}\n"
    )
    return p


def fake_controller(
    net: MemoryNetwork,
    keys: Keys,
    rid: str,
    *,
    skip_tick: int | None = None,
    skip_times: int = 1_000_000,
    garbage: bool = False,
) -> threading.Thread:
    """Answers every sense(k) with cmd(k) = (0.2 m/s, 0), except the first ``skip_times`` of ``skip_tick``."""
    bus = MemoryBus(net)
    inbox = Inbox()
    bus.subscribe(keys.sense(rid), inbox)
    bus.subscribe(keys.clock, inbox)
    bus.declare_alive(keys.alive("controller", rid))

    skipped = [0]

    def loop() -> None:
        while True:
            msg = inbox.get(10)
            if msg is None:
                bus.close()
                return
            assert isinstance(msg, Message)
            if msg.key == keys.clock:
                if wire.decode(pb.Clock, msg.payload).final:
                    bus.close()
                    return
                continue
            frame = wire.decode(pb.SensorFrame, msg.payload)
            if garbage:
                bus.publish(keys.cmd(rid), b"\xff\xfe not protobuf")
            if frame.tick == skip_tick and skipped[0] < skip_times:
                skipped[0] += 1
            else:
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
    skip_times: int = 1_000_000,
    garbage: bool = False,
    bus_type: type[MemoryBus] = MemoryBus,
    abort_s: float = 60.0,
    exit_code: int = 0,
) -> tuple[SimNode, list[pb.Truth], list[pb.Clock], list[Message]]:
    cfg = load_config(config(tmp_path, duration_s, timeout_s, abort_s))
    keys = Keys("t")
    net = MemoryNetwork()
    tap = Inbox()
    MemoryBus(net).subscribe(keys.everything, tap)
    stop = StopFlag()
    launcher = MemoryBus(net)
    reports = Inbox()
    launcher.subscribe(keys.watchdog, reports)

    def launcher_stops_the_run_on_an_abort_report() -> None:
        while (msg := reports.get(10)) is not None:
            if pb.Watchdog.FromString(msg.payload).abort:
                stop.set("SIGTERM")  # as fleet.tools.run.launcher does on reading the report
                return

    threading.Thread(target=launcher_stops_the_run_on_an_abort_report, daemon=True).start()
    recorder = MemoryBus(net)
    recorder_clock = Inbox()
    recorder.subscribe(keys.clock, recorder_clock)
    recorder.declare_alive(keys.alive("recorder", "rec"))

    def recorder_leaves_after_the_final_clock() -> None:
        while (msg := recorder_clock.get(10)) is not None:
            c = wire.decode(pb.Clock, msg.payload)  # a recorder that holds every tick it hears of
            recorder.publish(keys.recorded, pb.Progress(tick=c.tick).SerializeToString())
            if c.final:
                recorder.close()
                return

    threading.Thread(target=recorder_leaves_after_the_final_clock, daemon=True).start()
    threads = [
        fake_controller(net, keys, "r1", skip_tick=skip_tick, skip_times=skip_times, garbage=garbage),
        fake_controller(net, keys, "r2"),
    ]
    node = SimNode(cfg, keys, bus_type(net), logging.getLogger("test"), stop)
    assert node.run() == exit_code
    if exit_code == 0:
        assert recorder.closed  # the simulator closed only after the recorder had left
        for t in threads:
            t.join(10)
    truths, clocks, everything = [], [], []
    for msg in tap.drain():
        everything.append(msg)
        if msg.key == keys.truth:
            truths.append(wire.decode(pb.Truth, msg.payload))
        elif msg.key == keys.clock:
            clocks.append(wire.decode(pb.Clock, msg.payload))
    return node, truths, clocks, everything


def test_lockstep_runs_every_tick_and_moves_robots(tmp_path):
    node, truths, clocks, _ = run_sim(tmp_path, duration_s=1.0)
    assert [c.tick for c in clocks] == list(range(11)) and clocks[-1].final and not clocks[-2].final
    assert [c.stamp_ns for c in clocks[:-1]] == [k * 100_000_000 for k in range(10)]
    assert len(truths) == 10
    x0 = truths[0].robots[0].pose.x_m
    x9 = truths[-1].robots[0].pose.x_m
    assert x9 > x0 + 0.05  # drove forward (+x) under 0.2 m/s commands
    assert node.missed == {"r1": 0, "r2": 0}


def test_a_lost_command_is_asked_again_and_never_decides_the_tick(tmp_path):
    """A command that does not come is waited for: the watchdog reports it, the simulator re-sends the
    tick's messages, and the answer to the re-sent sense(k) drives tick k as the first would have."""
    node, truths, clocks, msgs = run_sim(tmp_path, duration_s=1.0, timeout_s=0.3, skip_tick=4, skip_times=1)
    assert node.missed == {"r1": 0, "r2": 0}
    assert not any("missed command" in e for t in truths for e in t.events)
    reports = [pb.Watchdog.FromString(m.payload) for m in msgs if m.key == Keys("t").watchdog]
    assert reports and all(r.tick == 4 and list(r.processes) == ["controller/r1"] for r in reports)
    assert not any(r.abort for r in reports) and reports[0].waiting_for == "cmd"
    senses = [wire.decode(pb.SensorFrame, m.payload).tick for m in msgs if m.key == Keys("t").sense("r1")]
    assert senses == [0, 1, 2, 3, 4, 4, 5, 6, 7, 8, 9]  # sense(4) again, byte for byte the same frame
    assert [c.tick for c in clocks] == [0, 1, 2, 3, 4, 4, 5, 6, 7, 8, 9, 10]
    # what the robots did does not depend on the wait: the same truth as an undisturbed run
    _, undisturbed, _, _ = run_sim(tmp_path, duration_s=1.0)
    assert [t.SerializeToString() for t in dedup(truths)] == [t.SerializeToString() for t in undisturbed]


def dedup(truths: list[pb.Truth]) -> list[pb.Truth]:
    out: list[pb.Truth] = []
    for t in truths:
        if not out or t.tick > out[-1].tick:
            out.append(t)
    return out


def test_a_stall_past_stall_abort_s_stops_the_simulator_with_exit_1(tmp_path):
    node, truths, _, msgs = run_sim(
        tmp_path, duration_s=1.0, timeout_s=0.3, abort_s=1.5, skip_tick=2, exit_code=1
    )
    reports = [pb.Watchdog.FromString(m.payload) for m in msgs if m.key == Keys("t").watchdog]
    assert reports[-1].abort and reports[-1].tick == 2 and list(reports[-1].processes) == ["controller/r1"]
    assert reports[-1].waited_s >= 1.5 and not any(r.abort for r in reports[:-1])
    assert node.stalled_on is not None and "controller/r1" in node.stalled_on
    assert [t.tick for t in dedup(truths)] == [0, 1, 2]


def test_malformed_commands_are_counted_and_dropped(tmp_path):
    node, truths, _, msgs = run_sim(tmp_path, duration_s=0.5, garbage=True)
    assert node.malformed == 5
    # said at the end, for the run's summary: before the final clock, on the simulator's stats key
    keys = Keys("t")
    said = [pb.ProcessStats.FromString(m.payload) for m in msgs if m.key == keys.stats(SIMSERVER)]
    assert [(s.dropped, s.malformed) for s in said] == [(5, 5)]
    at = [m.key for m in msgs].index(keys.stats(SIMSERVER))
    assert wire.decode(pb.Clock, msgs[at + 1].payload).final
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
    node, truths, _, _ = run_sim(tmp_path, duration_s=0.3, bus_type=RecordingBus)
    assert order == ["warm-up starts", "warm-up done", "map queryable", "token"]
    assert len(truths) == 3 and node.missed == {"r1": 0, "r2": 0}
