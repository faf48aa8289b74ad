"""The recorder's own check that a log is whole, on an in-memory bus (no publisher sequence numbers).

The simulator sends one ``clock``, one ``truth`` and one ``sense`` a robot every tick. Ticks missing
between two of them, or at a channel's end once the final clock is in, make the log incomplete even
where no publisher's sequence said anything was lost (``Recorder.note_ticks``, ``Recorder.note_ends``).
"""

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
from fleet.proc import EXIT_INCOMPLETE, EXIT_OK, StopFlag
from fleet.proto import fleet_pb2 as pb
from fleet.tools.formats.runmeta import INCOMPLETE_METADATA
from fleet.tools.logs.info import read_info
from fleet.tools.taps.recorder import Recorder

A1 = Path(__file__).resolve().parents[1] / "configs" / "maps" / "a1_figure8.yaml"


def record(tmp_path: Path, sim_ticks: dict[str, list[int]], last_tick: int) -> tuple[int, Path, list[str]]:
    """A one-robot run whose simulator channels carry ``sim_ticks`` (``clock``, ``truth``, ``sense``),
    the controller's every tick, then the final clock: the recorder's exit code, the log, its warnings."""
    cfg_path = tmp_path / "c.yaml"
    cfg_path.write_text(
        f"map: {{path: {A1}}}\nrobots:\n  - {{id: r1, start: {{x_m: 8.5, y_m: 1.1}}}}\n"
        f"comms: {{mode: none}}\nlogging: {{dir: {tmp_path}}}\n"
    )
    cfg = load_config(cfg_path, check_map=False)
    keys, net, out = Keys("h1"), MemoryNetwork(), tmp_path / "h1.mcap"
    warnings: list[str] = []

    class Keep(logging.Handler):
        def emit(self, record: logging.LogRecord) -> None:
            if record.levelno >= logging.WARNING:
                warnings.append(record.getMessage())

    log = logging.getLogger(f"holes-{id(tmp_path)}")
    log.propagate = False
    log.addHandler(Keep())
    recorder = Recorder(cfg, keys, MemoryBus(net), out, log, StopFlag(), drain_timeout_s=2.0)
    code: list[int] = []
    done = threading.Thread(target=lambda: code.append(recorder.run()))
    done.start()
    deadline = time.monotonic() + 10
    while keys.alive("recorder", "rec") not in net.alive and time.monotonic() < deadline:
        time.sleep(0.01)  # the recorder's token: it is subscribed
    sim, ctl = MemoryBus(net), MemoryBus(net)
    sim.serve(keys.map, lambda: wire.encode_map(Grid(np.zeros((2, 2), dtype=bool), 1.0)))
    for tick in range(last_tick + 1):
        stamp = tick * 10**8
        if tick in sim_ticks["truth"]:
            sim.publish(
                keys.truth,
                wire.encode_truth(
                    tick=tick, stamp_ns=stamp, robots=[("r1", (8.5, 1.1, 0.0), False, 0)], target_xyt=None
                ),
            )
        if tick in sim_ticks["sense"]:
            one_robot_feed.sense(sim, keys, tick, stamp)
        if tick in sim_ticks["clock"]:
            sim.publish(keys.clock, wire.encode_clock(tick=tick, stamp_ns=stamp, last_tick=last_tick))
        one_robot_feed.controller_tick(ctl, keys, tick, stamp)
    sim.publish(keys.stats(SIMSERVER), pb.ProcessStats().SerializeToString())
    ctl.publish(keys.stats(controller_name("r1")), pb.ProcessStats().SerializeToString())
    final = (last_tick + 1) * 10**8
    sim.publish(
        keys.clock, wire.encode_clock(tick=last_tick + 1, stamp_ns=final, last_tick=last_tick, final=True)
    )
    done.join(30)
    assert not done.is_alive()
    for bus in (sim, ctl):
        bus.close()
    return code[0], out, warnings


def test_a_whole_run_is_complete(tmp_path: Path) -> None:
    every = list(range(6))
    code, out, warnings = record(tmp_path, {"clock": every, "truth": every, "sense": every}, 5)
    assert code == EXIT_OK, warnings
    assert warnings == []
    assert INCOMPLETE_METADATA not in read_info(out).metadata


def test_ticks_missing_without_a_sequence_gap_are_a_hole(tmp_path: Path) -> None:
    gap = [0, 1, 4, 5]  # ticks 2 and 3 never came, and nothing said so
    code, out, warnings = record(tmp_path, {"clock": gap, "truth": gap, "sense": [0, 1, 2, 3]}, 5)
    assert code == EXIT_INCOMPLETE
    info = read_info(out)
    assert info.metadata[INCOMPLETE_METADATA] == {
        "clock": "2 messages, ticks 2-3",
        "robot/r1/sense": "2 messages, ticks 4-5",  # its end never came
        "truth": "2 messages, ticks 2-3",
    }
    assert any(w.startswith("clock: ticks 2-3 never arrived") for w in warnings), warnings
    assert "robot/r1/sense: ticks 4-5 never arrived" in warnings
