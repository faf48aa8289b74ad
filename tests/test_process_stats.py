"""Every process's dropped input reaches the run's summary: the simulator and each controller say it at
their end (``stats/<role>/<id>``), the recorder waits for it from every sender still up."""

from __future__ import annotations

import logging
import threading
import time
from pathlib import Path

import numpy as np
import one_robot_feed

from fleet import wire
from fleet.config import load_config
from fleet.grid import Grid
from fleet.keys import SIMSERVER, Keys, controller_name
from fleet.memory_bus import MemoryBus, MemoryNetwork
from fleet.proc import DropLog, StopFlag
from fleet.proto import fleet_pb2 as pb
from fleet.tools.formats.mcaplog import read_summary
from fleet.tools.logs.info import format_info, read_info
from fleet.tools.taps.recorder import Recorder

A1 = Path(__file__).resolve().parents[1] / "configs" / "maps" / "a1_figure8.yaml"


def _quiet() -> logging.Logger:
    log = logging.getLogger("test-stats")
    log.addHandler(logging.NullHandler())
    log.propagate = False
    return log


def test_a_drop_log_says_its_counts_as_process_stats() -> None:
    drops = DropLog(_quiet())
    drops.dropped("robot/r1/cmd", "malformed")
    drops.dropped("robot/r1/cmd", "stale")
    drops.dropped("lost", "no robot 'r9' in this run")
    said = pb.ProcessStats.FromString(drops.stats(malformed=1))
    assert (said.dropped, said.malformed) == (3, 1)
    assert dict(said.dropped_by_key) == {"robot/r1/cmd": 2, "lost": 1}


def test_the_summary_names_what_each_process_dropped(tmp_path: Path) -> None:
    cfg_path = tmp_path / "c.yaml"
    cfg_path.write_text(
        f"map: {{path: {A1}}}\nrobots:\n  - {{id: r1, start: {{x_m: 8.5, y_m: 1.1}}}}\n"
        f"comms: {{mode: none}}\nlogging: {{dir: {tmp_path}}}\n"
    )
    cfg = load_config(cfg_path, check_map=False)
    keys = Keys("s1")
    net = MemoryNetwork()
    out = tmp_path / "s1.mcap"
    # the drain timeout is far off: what ends this recording is the controller's stats, not a timeout
    recorder = Recorder(cfg, keys, MemoryBus(net), out, _quiet(), StopFlag(), drain_timeout_s=60.0)
    done = threading.Thread(target=recorder.run)
    done.start()
    deadline = time.monotonic() + 10
    while keys.alive("recorder", "rec") not in net.alive and time.monotonic() < deadline:
        time.sleep(0.01)  # the recorder's token: it is subscribed
    sim, ctl, stranger = MemoryBus(net), MemoryBus(net), MemoryBus(net)
    sim.serve(keys.map, lambda: wire.encode_map(Grid(np.zeros((2, 2), dtype=bool), 1.0)))
    sim.declare_alive(keys.alive("simserver", "sim"))
    ctl.declare_alive(keys.alive("controller", "r1"))
    sim.publish(
        keys.truth,
        wire.encode_truth(
            tick=0, stamp_ns=0, robots=[("r1", (8.5, 1.1, 0.0), False, 0)], target_xyt=(2.0, 2.0, 0.0)
        ),
    )
    one_robot_feed.sense(sim, keys, 0, 0)
    sim.publish(keys.clock, wire.encode_clock(tick=0, stamp_ns=0, last_tick=0))
    one_robot_feed.controller_tick(ctl, keys, 0, 0)
    sim.publish(keys.stats(SIMSERVER), pb.ProcessStats(dropped=5, malformed=4).SerializeToString())
    stranger.publish(keys.stats(controller_name("r1")), b"\xff\xfe not stats")  # counted, dropped
    sim.publish(keys.clock, wire.encode_clock(tick=1, stamp_ns=10**8, last_tick=0, final=True))
    done.join(0.5)
    assert done.is_alive(), "the recorder ended before the controller still up said what it dropped"
    ctl.publish(keys.stats(controller_name("r1")), pb.ProcessStats(dropped=2).SerializeToString())
    done.join(20)
    assert not done.is_alive()
    for bus in (sim, ctl, stranger):
        bus.close()
    summary = read_summary(out, ["r1"])
    assert summary is not None
    assert summary.dropped == {"recorder": 1, "simserver": 5, "controller r1": 2}
    assert summary.malformed == {"recorder": 1, "simserver": 4, "controller r1": 0}
    info = format_info(read_info(out))
    assert "dropped input    controller r1 2, recorder 1 (1 malformed), simserver 5 (4 malformed)" in info
