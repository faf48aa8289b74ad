"""The live rerun bridge: one process that watches a run on the bus and streams it to rerun.

    python -m fleet.tools.taps.bridge --config C --run-id ID --connect EP [--viewer-url URL | --rrd OUT | --spawn]

It is one more zenoh client of the run's router (docs/architecture.md, "Processes"): it subscribes to
``fleet/<run>/**``, watches the run's liveliness tokens, queries the simulator's ``map`` once the
simulator is up, and hands every message to a :class:`fleet.tools.formats.rerun_log.RunLogger` (the same entities and
blueprint as ``fleet replay``). The controllers and the simulator never import rerun, and the bridge
never imports numba. In a lockstep run the logger sends rerun
:data:`~fleet.tools.formats.rerun_log.LIVE_BATCH_VIEW_TICKS` view ticks at a time (a fraction of a wall second
at a lockstep run's speed), in a real-time run each message's rows as they are drawn.

The zenoh callbacks only queue ``(key, payload)`` (:class:`fleet.bus.Inbox`); decoding and logging run
on the main loop. Where the recording goes is decided before the zenoh session opens (spawning a
viewer starts a process, and nothing forks after ``zenoh.open``):

- ``--spawn``: start a rerun viewer (or reuse one on rerun's default port) and stream to it;
- ``--viewer-url URL``: stream to a running viewer (default rerun's local gRPC address);
- ``--rrd OUT``: write a recording file, for machines with no screen (``rerun OUT`` opens it later).

It declares ``fleet/<run>/alive/bridge/viewer`` only after its subscription, so a launcher that waits
for that token before starting the simulator loses no message. The run ends for the bridge as it does
for the recorder: the final ``clock`` has arrived and every robot's last cloud is in, or the simulator
and controllers have left and the bus has gone quiet (or SIGTERM); the recording is then flushed and
closed (an ``.rrd`` gets its footer).
"""

from __future__ import annotations

import logging
import sys
from pathlib import Path

from google.protobuf.message import Message as ProtoMessage

from fleet.bus import Bus, ZenohBus
from fleet.config import ConfigError, FleetConfig, load_config
from fleet.keys import BRIDGE, Keys
from fleet.proc import EXIT_CONFIG, StopFlag, base_parser, run_main, setup_logging
from fleet.tools.formats.rerun_log import LIVE_BATCH_VIEW_TICKS, RunLogger, open_recording
from fleet.tools.observe.views import ViewParams
from fleet.tools.taps.tap import ViewerTap


class Bridge(ViewerTap):
    """Every message of a run handed to a :class:`~fleet.tools.formats.rerun_log.RunLogger`."""

    def __init__(
        self,
        cfg: FleetConfig,
        keys: Keys,
        bus: Bus,
        logger: RunLogger,
        log: logging.Logger,
        stop: StopFlag,
    ) -> None:
        super().__init__(keys, bus, log, stop, BRIDGE)
        self.cfg = cfg
        self.logger = logger

    @property
    def count(self) -> int:
        return self.tap.count

    def subscriptions(self) -> list[str]:
        """What the viewer draws and its events come from: the clock, the truth, every robot's sense
        and cloud; not the commands and shares, which it would only decode and drop."""
        k = self.keys
        return [k.clock, k.truth, k.all_robots("sense"), k.all_robots("cloud")]

    def on_message(self, rel: str, decoded: ProtoMessage, payload: bytes) -> None:
        self.logger.take(rel, decoded)

    def on_joined(self, role: str, ident: str) -> None:
        self.logger.process_joined(role, ident)

    def on_left(self, role: str, ident: str) -> None:
        self.logger.process_left(role, ident)

    def on_map(self, payload: bytes) -> None:
        self.logger.log_map(payload)

    def finish(self) -> None:
        self.logger.close()

    def report(self) -> None:
        if self.logger.flush_error:
            self.log.warning("the viewer did not take the whole recording: %s", self.logger.flush_error)
        self.log.info(
            "logged %d messages to rerun (dropped %d malformed, %d unbelievable); %s",
            self.tap.count,
            self.tap.malformed,
            self.tap.rejected,
            "every robot's last cloud came in"
            if self.all_in()
            else f"stopped ({self.stop.reason or 'senders left'})",
        )


def main() -> int:
    parser = base_parser(
        "fleet.tools.taps.bridge", "Searchfleet rerun bridge: stream a run from the bus to a rerun viewer"
    )
    where = parser.add_mutually_exclusive_group()
    where.add_argument(
        "--viewer-url", help="stream to this rerun viewer (default rerun+http://127.0.0.1:9876/proxy)"
    )
    where.add_argument("--rrd", type=Path, help="write a rerun recording to this file instead")
    where.add_argument("--spawn", action="store_true", help="start a rerun viewer and stream to it")
    args = parser.parse_args()
    log = setup_logging("bridge", args.log_level)
    try:
        cfg = load_config(args.config, check_map=False)
        keys = Keys(args.run_id)
    except (ConfigError, ValueError) as exc:
        print(exc, file=sys.stderr, flush=True)
        return EXIT_CONFIG
    params = ViewParams.from_config(cfg)
    # before zenoh.open: a spawned viewer is a new process
    rec = open_recording(
        args.run_id, params.robot_ids, rrd_path=args.rrd, spawn=args.spawn, viewer_url=args.viewer_url
    )
    # a lockstep run goes faster than anyone watches: send the viewer a batch of view ticks at a time
    batch = LIVE_BATCH_VIEW_TICKS if cfg.sim.mode == "lockstep" else 1
    logger = RunLogger(rec, params, batch)
    stop = StopFlag().install()
    try:
        with ZenohBus(args.connect) as bus:
            return Bridge(cfg, keys, bus, logger, log, stop).run()
    finally:
        logger.close()


if __name__ == "__main__":
    run_main(main)
