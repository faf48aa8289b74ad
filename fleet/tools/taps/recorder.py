"""The recorder process: every wire message of a run, verbatim, into ``logs/<run_id>.mcap``.

It subscribes to ``fleet/<run>/**`` and writes each payload unchanged on a channel named by the key
relative to the run (``robot/r1/sense``), with the protobuf schema of its message and log time = the
message's own sim time (``stamp_ns``), never the wall clock. The resolved config is stored as MCAP
metadata ``fleet.config`` (and the run id, map and seed as ``fleet.run``).

A chunk is closed at least every ``logging.chunk_s`` of sim time and flushed to disk, so a file cut
short by SIGKILL stays readable up to its last complete chunk (mcap's NonSeekingReader). A payload that
does not decode as its key's message is counted, logged and dropped. The simulator and each controller
say at their end what they dropped (``stats/<role>/<id>``, not a wire channel); those counts go into the
summary beside the recorder's own, and the recording waits for them from every sender still up.

Beside the wire channels it writes **view channels** (``view/...``, built by :mod:`fleet.tools.observe.views`) in
Foxglove's well-known schemas, so Foxglove and ``rerun RUN.mcap`` show the run without our code: the map
(queried once from the simulator's ``map`` queryable when its liveliness token appears), poses,
transforms, scans, particle clouds, bodies and the event log (including a process whose token went
away before the run ended). A replay re-publishes the wire channels only.

Progress: every ``PROGRESS_EVERY`` ticks, whenever it has caught up with its inbox and holds a newer
complete tick (so the simulator's wait for the last tick before its final clock ends at once), and at
most every ``PROGRESS_REPEAT_S`` again while messages arrive, it publishes on ``fleet/<run>/recorded`` a ``Progress`` with the newest tick it holds on every
wire channel; the simulator in lockstep keeps within ``simserver.node.RECORDER_WINDOW`` ticks of it.

Memory: what the recorder holds does not grow with the run but for one thing the format needs, the
MCAP writer's chunk index (kept until the file's summary section is written at the end): about 1.8 kB
a chunk, one chunk a ``logging.chunk_s`` of sim time, so 2.7 MB over a 15,000-tick run at the default
(measured with tracemalloc on ``McapLog`` alone: 1.3 MB in ChunkIndex records, 0.8 MB in their message
index offsets).

Nothing lost unsaid: the recorder's subscription recovers (:meth:`fleet.bus.Bus.subscribe_recovering`).
A recorder paused past its link lease, or cut off by a dropped link, gets back on reconnecting every
message it missed from the publishers' histories, in each publisher's order, while the lockstep
simulator waits within its window; the log is then the same as an undisturbed one. What a history no
longer held (in realtime mode a long enough pause outruns it) is a hole: the recorder names each channel
and its missing ticks in the file (``fleet.incomplete`` metadata, which ``fleet info`` shows), says so on
its log and exits :data:`fleet.proc.EXIT_INCOMPLETE`, and the launcher's run fails naming them. The
simulator's channels (``clock``, ``truth``, each robot's ``sense``) carry one message every tick, so
ticks missing from one of them are a hole too, whatever the publishers' sequences said.

The run ends for the recorder when the simulator's final ``clock`` has arrived and every wire channel
holds its message of the last tick (or, if one never comes, after a drain timeout of
``DRAIN_TIMEOUT_S``), or on SIGTERM; either way the file is finished properly.

    python -m fleet.tools.taps.recorder --config C --run-id ID --connect EP --out logs/ID.mcap
"""

from __future__ import annotations

import contextlib
import json
import logging
import sys
import time
from pathlib import Path

from google.protobuf.message import Message as ProtoMessage

from fleet import wire
from fleet.bus import Bus, Message, Missed, ZenohBus
from fleet.config import ConfigError, FleetConfig, dump_resolved, load_config
from fleet.keys import RECORDER, SENDER_ROLES, Keys, describe_process
from fleet.maps import planning_grid
from fleet.proc import (
    EXIT_CONFIG,
    EXIT_INCOMPLETE,
    EXIT_NO_SPACE,
    INCOMPLETE_SAID,
    NO_SPACE_ERRNOS,
    StopFlag,
    TrialRequest,
    base_parser,
    run_main,
    serve_trials,
    setup_logging,
)
from fleet.proto import fleet_pb2 as pb
from fleet.tools.formats.mcaplog import McapLog, SummaryBuilder
from fleet.tools.formats.runmeta import INCOMPLETE_METADATA, METRICS_METADATA, SUMMARY_METADATA
from fleet.tools.observe.metrics import TrialMetrics
from fleet.tools.observe.views import ViewBuilder, ViewParams, ViewRecord
from fleet.tools.taps.tap import DRAIN_TIMEOUT_S, TapProcess

PROGRESS_EVERY = 10  # ticks between two progress reports (well inside the simulator's window)
PROGRESS_REPEAT_S = 1.0  # a report lost to a dropped link is said again this long after, on the next message


class Recorder(TapProcess):
    """Every wire message into an :class:`~fleet.tools.formats.mcaplog.McapLog`, with the view channels beside them."""

    recovering = True

    def __init__(
        self,
        cfg: FleetConfig,
        keys: Keys,
        bus: Bus,
        out: Path,
        log: logging.Logger,
        stop: StopFlag,
        drain_timeout_s: float = DRAIN_TIMEOUT_S,
    ) -> None:
        super().__init__(keys, bus, log, stop, RECORDER, drain_timeout_s, cfg.sim.stall_abort_s)
        self.cfg = cfg
        self.mcap = McapLog(out, int(cfg.logging.chunk_s * 1e9), cfg.logging.compression)
        self.mcap.metadata("fleet.config", {"yaml": dump_resolved(cfg), "source": str(cfg.source)})
        self.mcap.metadata(
            "fleet.run",
            {
                "run_id": keys.run_id,
                "seed": str(cfg.sim.seed),
                "map": str(cfg.map.path),
                "robots": ",".join(cfg.robot_ids),
            },
        )
        leaves = ["sense", "cmd", "cloud"] + (["share"] if cfg.comms.mode != "none" else [])
        self.expected = [keys.relative(keys.truth)] + [
            keys.relative(getattr(keys, leaf)(rid)) for rid in cfg.robot_ids for leaf in leaves
        ]
        # the simulator's channels: one message every tick, in any mode (a controller's can skip ticks in
        # realtime, when it acts on the newest of several frames); a world served over ROS 2 sends no
        # sense frame for a robot whose scan or odometry is late (fleet.tools.ros.gateway)
        self.every_tick = {keys.relative(keys.clock), keys.relative(keys.truth)}
        if cfg.sim.world != "ros":
            self.every_tick |= {keys.relative(keys.sense(rid)) for rid in cfg.robot_ids}
        self.newest_tick: dict[str, int] = {}  # a simulator channel -> the newest tick written on it
        self.views = ViewBuilder(ViewParams.from_config(cfg))
        self.summary = SummaryBuilder(cfg.robot_ids)
        self.metrics = TrialMetrics(cfg.robot_ids, cfg.sim.dt_s)
        self.stats: dict[str, pb.ProcessStats] = {}  # each sender's last word on what it dropped
        self.stats_malformed = 0
        self.progress_sent = -1  # the newest complete tick reported on ``recorded``
        self.progress_at = 0.0  # monotonic time of that report
        self.channel_of: dict[str, str] = {}  # publisher (Message.source) -> its channel
        self.last_of: dict[str, tuple[int, int]] = {}  # publisher -> (sequence number, tick) of its newest
        self.holes: dict[str, list[tuple[int, int]]] = {}  # channel -> ticks (first, last) lost for good
        self.incomplete: dict[str, str] = {}  # channel -> what is missing (set by finish)
        self.taking: Message | None = None  # the message being taken (its publisher and sequence number)
        self.final_said = False  # progress past the last tick sent: the final clock is in the log

    def complete_tick(self) -> int:
        """The newest tick every wire channel holds (-1 if none); a lost robot's channels are left out."""
        return min(
            (self.tap.tick_of.get(ch, -1) for ch in self.expected if not self.tap.of_lost_robot(ch)),
            default=self.tap.tick_of.get(self.expected[0], -1),
        )

    def take(self, msg: Message) -> None:
        sender = self.keys.parse_stats(msg.key)
        if sender is not None:
            self.take_stats(sender, msg)
            if self.tap.final_seen and self.all_in():
                self.say_final()
            return
        self.taking = msg
        super().take(msg)
        if self.tap.final_seen and self.all_in():
            self.say_final()
        tick = (
            self.tap.tick_of.get(self.keys.relative(msg.key), -1)
            if msg.key.startswith(self.keys.prefix + "/")
            else -1
        )
        now = time.monotonic()
        caught_up = self.inbox.empty()
        if (
            tick < self.progress_sent + PROGRESS_EVERY
            and now - self.progress_at < PROGRESS_REPEAT_S
            and not (caught_up and tick > self.progress_sent)
        ):
            return  # cheap test first: nothing new enough to report
        done = self.complete_tick()
        if (
            done >= self.progress_sent + PROGRESS_EVERY
            or (done >= 0 and now - self.progress_at >= PROGRESS_REPEAT_S)
            or (caught_up and done > self.progress_sent)
        ):
            self.progress_sent, self.progress_at = done, now
            self.bus.publish(self.keys.recorded, pb.Progress(tick=done).SerializeToString())

    def note_sequence(self, msg: Message, rel: str, tick: int) -> None:
        """Where a publisher's sequence skips, the samples between were lost for good (a recovering
        subscription delivers everything else in order): the ticks between its two messages written are
        a hole in its channel."""
        self.channel_of.setdefault(msg.source, rel)
        last = self.last_of.get(msg.source)
        if last is not None and msg.sn > last[0] + 1 and tick > last[1] + 1:
            self.holes.setdefault(rel, []).append((last[1] + 1, tick - 1))
        self.last_of[msg.source] = (msg.sn, tick)

    def note_ticks(self, rel: str, tick: int) -> None:
        """A simulator channel skips no tick: ticks between two of its messages that its publisher's
        sequence did not say were lost (:meth:`note_sequence`) are a hole all the same, and a warning.
        Nothing reaches the log unsaid, however it went missing."""
        newest = self.newest_tick.get(rel)
        self.newest_tick[rel] = tick
        if newest is None or tick <= newest + 1:
            return
        hole = (newest + 1, tick - 1)
        if hole in self.holes.get(rel, []):
            return  # the publisher's sequence skipped too
        self.holes.setdefault(rel, []).append(hole)
        self.log.warning(
            "%s: ticks %d-%d never arrived, and its publisher's sequence shows no gap (sequence number %s)",
            rel,
            *hole,
            self.taking.sn if self.taking is not None else "unknown",
        )

    def note_ends(self) -> None:
        """At the end of a run whose final clock is in: a simulator channel of a robot still in the run
        that stops short of the last tick lost its end."""
        last = self.tap.last_tick
        if last is None:
            return
        for rel in sorted(self.every_tick - {self.keys.relative(self.keys.clock)}):
            newest = self.newest_tick.get(rel, -1)
            if newest < last and not self.tap.of_lost_robot(rel):
                self.holes.setdefault(rel, []).append((newest + 1, last))
                self.log.warning("%s: ticks %d-%d never arrived", rel, newest + 1, last)

    def on_missed(self, missed: Missed) -> None:
        super().on_missed(missed)
        channel = self.channel_of.get(missed.source, f"publisher {missed.source}")
        self.log.error(
            "%s: %d messages lost for good (the publisher's history no longer held them)",
            channel,
            missed.count,
        )

    def say_final(self) -> None:
        """Once: progress past the last tick, which says the log holds the final clock; the simulator
        stays up (and its history with it) until it hears this, or its wait for the taps runs out."""
        if not self.final_said:
            self.final_said = True
            last = self.tap.last_tick
            self.bus.publish(self.keys.recorded, pb.Progress(tick=(last or 0) + 1).SerializeToString())

    def take_stats(self, sender: str, msg: Message) -> None:
        """A process's count of what it dropped, said at its end; a malformed one is counted and dropped."""
        try:
            self.stats[sender] = wire.decode(pb.ProcessStats, msg.payload)
        except wire.WireError as exc:
            self.stats_malformed += 1
            self.tap.drops.dropped(self.keys.relative(msg.key), f"malformed: {exc}")

    def write_views(self, records: list[ViewRecord]) -> None:
        for r in records:
            self.mcap.write(r.topic, type(r.message), r.message.SerializeToString(), r.stamp_ns)

    def on_map(self, payload: bytes) -> None:
        """The map view, once: the simulator's ``map`` reply is a foxglove.Grid, logged at sim time 0."""
        self.write_views([self.views.map_view(payload)])
        grid = wire.decode_map(payload)
        m = self.cfg.map
        if grid.cell_m < m.cell_m:  # map distances on the planning grid, the one the brains plan on
            grid = planning_grid(grid, m.cell_m, m.min_obstacle_px)
        self.metrics.set_map(grid)

    def on_message(self, rel: str, decoded: ProtoMessage, payload: bytes) -> None:
        stamp_ns = int(decoded.stamp_ns)  # type: ignore[attr-defined]
        msg = self.taking
        if not (isinstance(decoded, pb.Clock) and decoded.final):  # the final clock has no tick of its own
            tick = int(decoded.tick)  # type: ignore[attr-defined]
            if msg is not None and msg.source:
                self.note_sequence(msg, rel, tick)
            if rel in self.every_tick:
                self.note_ticks(rel, tick)
        self.mcap.write(rel, type(decoded), payload, stamp_ns)
        self.summary.add(rel, payload, stamp_ns, decoded)
        self.metrics.take(rel, decoded)
        self.write_views(self.views.take(rel, decoded))

    def on_joined(self, role: str, ident: str) -> None:
        self.write_views(self.views.process_joined(role, ident))

    def on_left(self, role: str, ident: str) -> None:
        self.write_views(self.views.process_left(role, ident))

    def all_in(self) -> bool:
        """Every wire channel has its message of the last tick.

        Neither the senders' liveliness tokens going away nor a quiet bus means their data is all in:
        on a loaded machine a process's last messages were seen to arrive more than a second after its
        token had gone. Only every channel's last tick, or the drain deadline, ends the recording.
        """
        return self.tap.reached_last_tick(self.expected) and self.stats_in()

    def stats_in(self) -> bool:
        """Every sender still up has said what it dropped (one that went away says nothing more)."""
        senders = (n for n in self.tap.presence.names if n.split("/", 1)[0] in SENDER_ROLES)
        return all(n in self.stats for n in senders)

    def missing(self) -> dict[str, str]:
        """Each channel with messages lost for good -> which: the ticks of its holes, and the count zenoh
        reported (a loss at a channel's very end shows as a count with no hole after it)."""
        lost: dict[str, int] = {}
        for source, count in self.missed.items():
            channel = self.channel_of.get(source, f"publisher {source}")
            lost[channel] = lost.get(channel, 0) + count
        for channel, holes in self.holes.items():
            lost.setdefault(channel, sum(b - a + 1 for a, b in holes))
        out = {}
        for channel, count in sorted(lost.items()):
            holes = self.holes.get(channel, [])
            ticks = ", ".join(f"{a}" if a == b else f"{a}-{b}" for a, b in holes)
            out[channel] = f"{count} messages" + (f", ticks {ticks}" if ticks else " at its end")
        return out

    def run(self) -> int:
        code = super().run()
        if self.incomplete:
            what = "; ".join(f"{ch} {gone}" for ch, gone in self.incomplete.items())
            self.log.error("%s%s", INCOMPLETE_SAID, what)
            return EXIT_INCOMPLETE
        return code

    def finish(self) -> None:
        if self.tap.final_seen:
            self.say_final()
            self.note_ends()
        self.incomplete = self.missing()
        if self.incomplete:
            self.mcap.metadata(INCOMPLETE_METADATA, self.incomplete)
        self.write_views(self.views.finish())
        summary = self.summary.summary()
        summary.dropped = {
            "recorder": self.tap.malformed + self.tap.rejected + self.stats_malformed,
            **{describe_process(*n.split("/")): int(st.dropped) for n, st in self.stats.items()},
        }
        summary.malformed = {
            "recorder": self.tap.malformed + self.stats_malformed,
            **{describe_process(*n.split("/")): int(st.malformed) for n, st in self.stats.items()},
        }
        self.mcap.metadata(SUMMARY_METADATA, summary.to_metadata())
        self.mcap.metadata(METRICS_METADATA, {"json": json.dumps(self.metrics.rows(), sort_keys=True)})
        self.mcap.finish()

    def report(self) -> None:
        self.log.info(
            "wrote %d messages to %s (dropped %d malformed, %d unbelievable)",
            self.tap.count,
            self.mcap.path,
            self.tap.malformed,
            self.tap.rejected,
        )


def run_one(config: str, run_id: str, connect: str, out: str, log: logging.Logger, stop: StopFlag) -> int:
    """One run's recording: its config, a fresh MCAP at ``out`` and zenoh session, to the end."""
    try:
        cfg = load_config(config, check_map=False)
    except ConfigError as exc:
        print(exc, file=sys.stderr, flush=True)
        return EXIT_CONFIG
    try:
        with ZenohBus(connect) as bus:
            return Recorder(cfg, Keys(run_id), bus, Path(out), log, stop).run()
    except OSError as exc:
        if exc.errno not in NO_SPACE_ERRNOS:
            raise
        with contextlib.suppress(OSError):  # this process's own log is most likely on the same disk
            log.error("%s: %s; the log is readable up to its last complete chunk", out, exc.strerror)
        return EXIT_NO_SPACE


def main() -> int:
    parser = base_parser(
        "fleet.tools.taps.recorder", "Searchfleet recorder: every wire message of a run into MCAP"
    )
    parser.add_argument("--out", help="MCAP file to write (with --pool: each trial names its own)")
    args = parser.parse_args()
    if not args.pool and args.out is None:
        parser.error("the following arguments are required: --out")
    log = setup_logging("recorder", args.log_level)
    stop = StopFlag().install()

    def trial(req: TrialRequest) -> int:
        if req.out is None:
            log.error("trial %s names no MCAP file (out); not run", req.run_id)
            return EXIT_CONFIG
        return run_one(req.config, req.run_id, req.connect, req.out, log, stop)

    if args.pool:
        return serve_trials(trial, stop, log)
    return run_one(args.config, args.run_id, args.connect, args.out, log, stop)


if __name__ == "__main__":
    run_main(main)
