"""The recorder process: every wire message of a run, verbatim, into ``logs/<run_id>.mcap``.

It subscribes to ``fleet/<run>/**`` and writes each payload unchanged on a channel named by the key
relative to the run (``robot/r1/sense``), with the protobuf schema of its message and log time = the
message's own sim time (``stamp_ns``), never the wall clock. The resolved config is stored as MCAP
metadata ``fleet.config`` (and the run id, map and seed as ``fleet.run``).

A chunk is closed at least every ``logging.chunk_s`` of sim time and flushed to disk, so a file cut
short by SIGKILL stays readable up to its last complete chunk (mcap's NonSeekingReader). A payload that
does not decode as its key's message is counted, logged and dropped.

Beside the wire channels it writes **view channels** (``view/...``, built by :mod:`fleet.views`) in
Foxglove's well-known schemas, so Foxglove and ``rerun RUN.mcap`` show the run without our code: the map
(queried once from the simulator's ``map`` queryable when its liveliness token appears), poses,
transforms, scans, particle clouds, bodies and the event log (including a process whose token went
away before the run ended). A replay re-publishes the wire channels only.

The run ends for the recorder when the simulator's final ``clock`` has arrived and every wire channel
holds its message of the last tick (or, if one never comes, after a drain timeout of
``DRAIN_TIMEOUT_S``), or on SIGTERM; either way the file is finished properly.

    python -m fleet.recorder --config C --run-id ID --connect EP --out logs/ID.mcap
"""

from __future__ import annotations

import logging
import sys
import time
from pathlib import Path
from typing import IO, Any

from mcap.writer import CompressionType, Writer
from mcap_protobuf.schema import build_file_descriptor_set

from fleet import wire
from fleet.bus import AliveEvent, Inbox, Message, ZenohBus
from fleet.config import ConfigError, FleetConfig, dump_resolved, load_config
from fleet.keys import RECORDER, SIMSERVER, Keys
from fleet.proc import EXIT_CONFIG, EXIT_OK, StopFlag, base_parser, run_main, setup_logging
from fleet.tap import RunTap
from fleet.views import ViewBuilder, ViewParams, ViewRecord

DRAIN_TIMEOUT_S = 10.0
MAP_QUERY_TIMEOUT_S = 5.0


class McapLog:
    """An MCAP file of protobuf channels with time-bounded chunks."""

    def __init__(self, path: Path, chunk_ns: int, compression: str = "zstd") -> None:
        path.parent.mkdir(parents=True, exist_ok=True)
        self.path = path
        self.stream: IO[bytes] = open(path, "wb")  # noqa: SIM115 - closed in finish()
        kind = {"zstd": CompressionType.ZSTD, "lz4": CompressionType.LZ4, "none": CompressionType.NONE}[
            compression
        ]
        self.writer = Writer(self.stream, compression=kind, chunk_size=64 * 1024 * 1024)
        self.writer.start(profile="", library="searchfleet")
        self.schemas: dict[str, int] = {}
        self.channels: dict[str, int] = {}
        self.chunk_ns = chunk_ns
        self.chunk_started_ns: int | None = None
        self.sequence = 0
        self.finished = False

    def schema_id(self, cls: Any) -> int:
        name = cls.DESCRIPTOR.full_name
        sid = self.schemas.get(name)
        if sid is None:
            fds = build_file_descriptor_set(cls)
            sid = self.writer.register_schema(name=name, encoding="protobuf", data=fds.SerializeToString())
            self.schemas[name] = sid
        return sid

    def channel_id(self, topic: str, cls: Any) -> int:
        cid = self.channels.get(topic)
        if cid is None:
            cid = self.writer.register_channel(
                topic=topic, message_encoding="protobuf", schema_id=self.schema_id(cls)
            )
            self.channels[topic] = cid
        return cid

    def write(self, topic: str, cls: Any, payload: bytes, log_time_ns: int) -> None:
        if self.chunk_started_ns is None:
            self.chunk_started_ns = log_time_ns
        elif log_time_ns - self.chunk_started_ns >= self.chunk_ns:
            self.close_chunk()
            self.chunk_started_ns = log_time_ns
        cid = self.channel_id(topic, cls)
        self.writer.add_message(
            channel_id=cid,
            log_time=log_time_ns,
            data=payload,
            publish_time=log_time_ns,
            sequence=self.sequence,
        )
        self.sequence += 1

    def close_chunk(self) -> None:
        # mcap's Writer closes chunks by size only; a run needs them closed by time, so that a killed
        # recorder leaves a file readable to its last second. The writer offers no public call for it.
        self.writer._Writer__finalize_chunk()  # type: ignore[attr-defined]
        self.stream.flush()

    def metadata(self, name: str, data: dict[str, str]) -> None:
        self.writer.add_metadata(name, data)

    def finish(self) -> None:
        if not self.finished:
            self.finished = True
            self.writer.finish()
            self.stream.close()


class Recorder:
    def __init__(
        self,
        cfg: FleetConfig,
        keys: Keys,
        bus: ZenohBus,
        out: Path,
        log: logging.Logger,
        stop: StopFlag,
        drain_timeout_s: float = DRAIN_TIMEOUT_S,
    ) -> None:
        self.cfg = cfg
        self.drain_timeout_s = drain_timeout_s
        self.keys = keys
        self.bus = bus
        self.log = log
        self.stop = stop
        self.inbox = Inbox()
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
        self.tap = RunTap(keys, log)
        leaves = ["sense", "cmd", "cloud"] + (["share"] if cfg.comms.mode != "none" else [])
        self.expected = [keys.relative(keys.truth)] + [
            keys.relative(getattr(keys, leaf)(rid)) for rid in cfg.robot_ids for leaf in leaves
        ]
        self.views = ViewBuilder(ViewParams.from_config(cfg))
        self.map_written = False

    def write_views(self, records: list[ViewRecord]) -> None:
        for r in records:
            self.mcap.write(r.topic, type(r.message), r.message.SerializeToString(), r.stamp_ns)

    def fetch_map(self) -> None:
        """The map view, once: the simulator's ``map`` reply is a foxglove.Grid, logged at sim time 0."""
        self.map_written = True
        payload = self.bus.query(self.keys.map, timeout_s=MAP_QUERY_TIMEOUT_S)
        if payload is None:
            self.log.warning("the simulator did not answer the map query; the log has no view/map")
            return
        try:
            wire.decode_map(payload)
        except wire.WireError as exc:
            self.log.warning("the simulator's map does not decode (%s); the log has no view/map", exc)
            return
        self.write_views([self.views.map_view(payload)])

    def take(self, msg: Message) -> None:
        taken = self.tap.decode(msg)
        if taken is None:
            return
        rel, decoded = taken
        self.mcap.write(rel, type(decoded), msg.payload, int(decoded.stamp_ns))  # type: ignore[attr-defined]
        self.write_views(self.views.take(rel, decoded))

    def all_in(self) -> bool:
        """Every wire channel has its message of the last tick."""
        return self.tap.reached_last_tick(self.expected)

    def done(self, now_s: float, deadline_s: float) -> bool:
        # Neither the senders' liveliness tokens going away nor a quiet bus means their data is all in:
        # on a loaded machine a process's last messages were seen to arrive more than a second after its
        # token had gone. Only every channel's last tick, or the drain deadline, ends the recording.
        return self.all_in() or now_s > deadline_s

    def note_alive(self, ev: AliveEvent) -> None:
        change = self.tap.presence.update(ev)
        if change is None:
            return
        name, joined = change
        role, ident = name.split("/")
        self.write_views(
            self.views.process_joined(role, ident) if joined else self.views.process_left(role, ident)
        )
        if joined and name == SIMSERVER and not self.map_written:
            self.fetch_map()

    def run(self) -> int:
        self.bus.subscribe(self.keys.everything, self.inbox)
        self.bus.watch_alive(self.keys.alive_all(), self.inbox)
        self.bus.declare_alive(self.keys.alive_of(RECORDER))
        drain_deadline: float | None = None
        try:
            while not self.stop:
                item = self.inbox.get(0.25)
                if isinstance(item, Message):
                    self.take(item)
                elif isinstance(item, AliveEvent):
                    self.note_alive(item)
                if self.tap.final_seen:
                    drain_deadline = drain_deadline or time.monotonic() + self.drain_timeout_s
                    if self.done(time.monotonic(), drain_deadline):
                        break
            for item in self.inbox.drain():
                if isinstance(item, Message):
                    self.take(item)
        finally:
            self.write_views(self.views.finish())
            self.mcap.finish()
        self.log.info(
            "wrote %d messages to %s (%d malformed dropped)",
            self.tap.count,
            self.mcap.path,
            self.tap.malformed,
        )
        return EXIT_OK


def main() -> int:
    parser = base_parser("fleet.recorder", "Searchfleet recorder: every wire message of a run into MCAP")
    parser.add_argument("--out", required=True, help="MCAP file to write")
    args = parser.parse_args()
    log = setup_logging("recorder", args.log_level)
    try:
        cfg = load_config(args.config, check_map=False)
    except ConfigError as exc:
        print(exc, file=sys.stderr, flush=True)
        return EXIT_CONFIG
    stop = StopFlag().install()
    with ZenohBus(args.connect) as bus:
        return Recorder(cfg, Keys(args.run_id), bus, Path(args.out), log, stop).run()


if __name__ == "__main__":
    run_main(main)
