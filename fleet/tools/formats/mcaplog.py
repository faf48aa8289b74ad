"""The one home of the run log: writing, reading, digesting and summarising MCAP files.

A run's log holds every wire message verbatim, each on a channel named by its key relative to the
run (``robot/r1/sense``), with its protobuf schema and log time = the message's sim time, plus the
Foxglove view channels (``view/...``, :mod:`fleet.tools.observe.views`) and metadata (``fleet.config``,
``fleet.run``). This module and :mod:`fleet.tools.formats.runmeta` (the metadata the recorder writes,
read without the messages) are the only ones that touch the MCAP format:

- :class:`McapLog` writes it in chunks that each span less than ``chunk_ns`` of log time (mcap's
  ``Writer.flush`` closes one), so a file cut short by SIGKILL stays readable up to its last complete
  chunk. Messages come in the order they arrive, not always in log time (a cloud of tick k can come
  after the clock of tick k + 1): a chunk is closed before the message that would widen its span to
  ``chunk_ns``, whichever end it widens;
- :func:`iter_log` reads it with mcap's streaming reader (no seeking, no summary section needed).
  A truncated file and a damaged chunk (bad CRC, a compressed block that does not decompress, a
  record that does not parse) end the reading there, and the :class:`LogReport` says so: the tools
  show what came before with one warning. A file that is not MCAP at all raises :class:`NotMcapError`;
- :class:`WireDigest` is the fingerprint the launcher prints: SHA-256 over channels in sorted order,
  each channel's payloads in their order on that channel (one publisher per channel, so that order is
  fixed), length-prefixed. Two lockstep runs of the same config and seed give the same digest;
- :class:`SummaryBuilder` makes a :class:`RunSummary` (digest included) from the messages as they
  come: the recorder feeds it what it writes and stores the result as metadata ``fleet.summary``, so
  :func:`read_summary` has it at once after a run (:func:`~fleet.tools.formats.runmeta.stored_summary`);
  :func:`summarize` makes it from a log read back.
"""

from __future__ import annotations

import dataclasses
import hashlib
import struct
from collections.abc import Iterator, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import IO, Any

from mcap.records import Channel, Chunk, Message, Metadata
from mcap.stream_reader import StreamReader, breakup_chunk
from mcap.writer import CompressionType, Writer
from mcap_protobuf.schema import build_file_descriptor_set

from fleet import wire
from fleet.proto import fleet_pb2 as pb
from fleet.tools.formats import NotMcapError
from fleet.tools.formats.runmeta import SUMMARY_METADATA, RunSummary, stored_summary
from fleet.tools.observe.localization import LocalizationErrors
from fleet.tools.observe.pinned import PinnedRuns
from fleet.tools.observe.views import is_view_topic

MCAP_MAGIC = b"\x89MCAP0\r\n"  # the first 8 bytes of every MCAP file (MCAP spec, "Magic")


COMPRESSION = {"zstd": CompressionType.ZSTD, "lz4": CompressionType.LZ4, "none": CompressionType.NONE}


class McapLog:
    """An MCAP file of protobuf channels whose chunks are closed by log time, not only by size."""

    def __init__(self, path: Path, chunk_ns: int, compression: str = "zstd") -> None:
        path.parent.mkdir(parents=True, exist_ok=True)
        self.path = path
        self.stream: IO[bytes] = open(path, "wb")  # noqa: SIM115 - closed in finish()
        self.writer = Writer(self.stream, compression=COMPRESSION[compression], chunk_size=64 * 1024 * 1024)
        self.writer.start(profile="", library="searchfleet")
        self.schemas: dict[str, int] = {}
        self.channels: dict[str, int] = {}
        self.chunk_ns = chunk_ns
        self.chunk_span_ns: tuple[int, int] | None = None  # the chunk in progress: earliest, latest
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
        span = (log_time_ns, log_time_ns)
        if self.chunk_span_ns is not None:
            earliest, latest = self.chunk_span_ns
            span = min(earliest, log_time_ns), max(latest, log_time_ns)
            if span[1] - span[0] >= self.chunk_ns:
                self.close_chunk()
                span = (log_time_ns, log_time_ns)
        self.chunk_span_ns = span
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
        """End the chunk in progress and push it to the file (mcap's public ``Writer.flush``, mcap >= 1.6)."""
        self.writer.flush()

    def metadata(self, name: str, data: dict[str, str]) -> None:
        self.writer.add_metadata(name, data)

    def finish(self) -> None:
        if not self.finished:
            self.finished = True
            self.writer.finish()
            self.stream.close()


@dataclass
class LogReport:
    """What reading a log found besides its messages."""

    truncated: bool = False
    error: str = ""
    metadata: dict[str, dict[str, str]] = field(default_factory=dict)


def iter_log(
    path: str | Path, report: LogReport | None = None, *, views: bool = False
) -> Iterator[tuple[str, bytes, int]]:
    """(channel, payload, log_time_ns) in file order; stops quietly at a truncated tail.

    Wire channels only, unless ``views``: then the Foxglove view channels (``view/...``) come too.
    """
    report = report if report is not None else LogReport()
    channels: dict[int, str] = {}
    with open(path, "rb") as f:
        if f.read(len(MCAP_MAGIC)) != MCAP_MAGIC:
            raise NotMcapError(
                f"{path}: not an MCAP file (no MCAP magic at its start); give a run's log, logs/<run_id>.mcap"
            )
        f.seek(0)
        reader = StreamReader(f, validate_crcs=True, emit_chunks=True)
        try:
            for record in _records(reader):
                if isinstance(record, Channel):
                    channels[record.id] = record.topic
                elif isinstance(record, Message):
                    topic = channels[record.channel_id]
                    if views or not is_view_topic(topic):
                        yield topic, bytes(record.data), int(record.log_time)
                elif isinstance(record, Metadata):
                    report.metadata[record.name] = dict(record.metadata)
        except GeneratorExit:
            raise
        except Exception as exc:
            report.truncated = True
            report.error = f"{type(exc).__name__}: {exc}"


MAX_CHUNK_BYTES = 1 << 28  # a chunk that claims to hold more than 256 MiB is damage, not a chunk of a run


class ChunkSizeError(ValueError):
    """A chunk header whose uncompressed size no run writes (or, uncompressed, that its data contradicts)."""


def _records(reader: StreamReader) -> Iterator[Any]:
    """The reader's records with each chunk opened here: its claimed size is checked before mcap
    decompresses it (zstd would allocate whatever the header claims)."""
    for record in reader.records:
        if not isinstance(record, Chunk):
            yield record
            continue
        claimed = int(record.uncompressed_size)
        if claimed > MAX_CHUNK_BYTES:
            raise ChunkSizeError(f"a chunk claims {claimed} uncompressed bytes (more than {MAX_CHUNK_BYTES})")
        if record.compression == "" and claimed != len(record.data):
            raise ChunkSizeError(f"an uncompressed chunk claims {claimed} bytes and holds {len(record.data)}")
        yield from breakup_chunk(record, validate_crc=True)


class WireDigest:
    """The run's fingerprint, fed one wire message at a time (see the module docstring).

    >>> d = WireDigest()
    >>> d.add("clock", b"\\x08\\x01")
    >>> d.hexdigest() == WireDigest().hexdigest()
    False
    """

    def __init__(self) -> None:
        self._per_channel: dict[str, Any] = {}

    def add(self, channel: str, payload: bytes) -> None:
        h = self._per_channel.get(channel)
        if h is None:
            h = self._per_channel[channel] = hashlib.sha256()
        h.update(struct.pack("<Q", len(payload)))
        h.update(payload)

    def hexdigest(self) -> str:
        top = hashlib.sha256()
        for channel in sorted(self._per_channel):
            top.update(channel.encode() + b"\0" + self._per_channel[channel].digest())
        return top.hexdigest()


class SummaryBuilder:
    """A :class:`RunSummary` fed one wire message at a time, the digest from the same messages.

    The recorder feeds it what it writes, so the summary is ready when the file is; :func:`summarize`
    feeds it a log read back.
    """

    def __init__(self, robot_ids: Sequence[str]) -> None:
        self.s = RunSummary(first_seen_s=dict.fromkeys(robot_ids))
        self.digest = WireDigest()
        self.last_truth: pb.Truth | None = None
        self.pinned = PinnedRuns(1.0)  # in ticks; seconds at the end
        self.localization = LocalizationErrors(robot_ids)
        self.target_ticks: dict[str, list[int]] = {}  # several targets: [first tick seen, ticks seen since]
        self.last_truth_tick = -1

    def add(self, channel: str, payload: bytes, t_ns: int, decoded: Any = None) -> None:
        """One wire message; ``decoded`` saves a second parse where the caller has one."""
        s = self.s
        self.digest.add(channel, payload)
        s.messages += 1
        s.channels[channel] = s.channels.get(channel, 0) + 1
        if channel == "clock":
            clock = decoded if decoded is not None else wire.decode(pb.Clock, payload)
            if not clock.final:
                s.ticks += 1
            s.sim_s = max(s.sim_s, t_ns / 1e9)
        elif channel == "truth":
            truth = decoded if decoded is not None else wire.decode(pb.Truth, payload)
            self.last_truth = truth
            if truth.target_present:
                self.pinned.take(truth.target_held_by)
            s.contacts += sum(" collided with " in line for line in truth.events)
            self.localization.take(truth)
            self.last_truth_tick = int(truth.tick)
            for t in truth.targets:
                seen = self.target_ticks.setdefault(t.id, [-1, 0])
                if len(t.seen_by):
                    seen[0] = int(truth.tick) if seen[0] < 0 else seen[0]
                    seen[1] += 1
        elif channel.endswith("/cloud"):
            cloud = decoded if decoded is not None else wire.decode(pb.Cloud, payload)
            self.localization.take(cloud)
        elif channel.endswith("/sense"):
            rid = channel.split("/")[1]
            frame = decoded if decoded is not None else wire.decode(pb.SensorFrame, payload)
            self.localization.take(frame)
            if s.first_seen_s.get(rid) is None and len(frame.fiducials):
                s.first_seen_s[rid] = t_ns / 1e9

    def summary(self, *, truncated: bool = False) -> RunSummary:
        s = dataclasses.replace(
            self.s, channels=dict(self.s.channels), first_seen_s=dict(self.s.first_seen_s)
        )
        seen = [v for v in s.first_seen_s.values() if v is not None]
        s.team_first_seen_s = min(seen) if seen else None
        if self.last_truth is not None:
            s.missed_commands = sum(int(b.missed_commands) for b in self.last_truth.robots)
        dt_s = s.sim_s / s.ticks if s.ticks else 0.0  # the final clock's time is ticks x dt exactly
        s.pinned_longest_s = round(self.pinned.longest_ticks * dt_s, 6)
        s.pinned_s = round(self.pinned.ticks * dt_s, 6)
        s.localization_median_m, s.localization_p95_m = self.localization.figures()
        s.truncated = truncated
        s.digest = self.digest.hexdigest()
        s.targets = {
            tid: {
                "first_seen_s": round(first * dt_s, 6) if first >= 0 else None,
                "tracked_share": n / (self.last_truth_tick - first + 1) if first >= 0 else None,
            }
            for tid, (first, n) in self.target_ticks.items()
        }
        return s


def summarize(path: str | Path, robot_ids: Sequence[str]) -> RunSummary:
    """Ticks, sim time, first target observation per robot and for the team, missed commands, digest.

    One pass over the log: the digest is fed from the same messages.
    """
    report = LogReport()
    builder = SummaryBuilder(robot_ids)
    for channel, payload, t_ns in iter_log(path, report):
        builder.add(channel, payload, t_ns)
    out = builder.summary(truncated=report.truncated)
    stored = report.metadata.get(SUMMARY_METADATA)
    if stored is not None:
        counted = RunSummary.from_metadata(stored)
        out.dropped, out.malformed = counted.dropped, counted.malformed
    return out


def read_summary(path: str | Path, robot_ids: Sequence[str]) -> RunSummary:
    """The summary the recorder stored (``fleet.summary``), read at once; a log without one (cut short,
    or an older recorder) is read whole."""
    stored = stored_summary(path)
    return stored if stored is not None else summarize(path, robot_ids)
