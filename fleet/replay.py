"""Reading recorded runs: iterate an MCAP log, digest its wire content, summarise a run.

``iter_log(path)`` yields ``(channel, payload, log_time_ns)`` for every wire message in file order
using mcap's streaming reader (no seeking, no summary needed), so a file cut short by SIGKILL is read up to its last complete
chunk; :class:`LogReport` says whether the end was missing.

``wire_digest`` is the fingerprint the launcher prints: SHA-256 over channels in sorted order, each
channel's payloads in their order on that channel (one publisher per channel, so that order is fixed),
length-prefixed. Two lockstep runs of the same config and seed give the same digest.
"""

from __future__ import annotations

import hashlib
import struct
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from mcap.exceptions import McapError
from mcap.stream_reader import StreamReader
from mcap.records import Channel, Message, Metadata

from fleet import wire
from fleet.proto import fleet_pb2 as pb


@dataclass
class LogReport:
    """What reading a log found besides its messages."""

    truncated: bool = False
    error: str = ""
    metadata: dict[str, dict[str, str]] = field(default_factory=dict)


def iter_log(path: str | Path, report: LogReport | None = None) -> Iterator[tuple[str, bytes, int]]:
    """(channel, payload, log_time_ns) in file order; stops quietly at a truncated tail."""
    report = report if report is not None else LogReport()
    channels: dict[int, str] = {}
    with open(path, "rb") as f:
        reader = StreamReader(f, validate_crcs=True)
        try:
            for record in reader.records:
                if isinstance(record, Channel):
                    channels[record.id] = record.topic
                elif isinstance(record, Message):
                    yield channels[record.channel_id], bytes(record.data), int(record.log_time)
                elif isinstance(record, Metadata):
                    report.metadata[record.name] = dict(record.metadata)
        except (McapError, EOFError, struct.error, ValueError, KeyError) as exc:
            report.truncated = True
            report.error = f"{type(exc).__name__}: {exc}"


def wire_digest(path: str | Path) -> str:
    per_channel: dict[str, Any] = {}
    for channel, payload, _t in iter_log(path):
        h = per_channel.setdefault(channel, hashlib.sha256())
        h.update(struct.pack("<Q", len(payload)))
        h.update(payload)
    top = hashlib.sha256()
    for channel in sorted(per_channel):
        top.update(channel.encode() + b"\0" + per_channel[channel].digest())
    return top.hexdigest()


@dataclass
class RunSummary:
    ticks: int = 0
    sim_s: float = 0.0
    first_seen_s: dict[str, float | None] = field(default_factory=dict)
    team_first_seen_s: float | None = None
    missed_commands: int = 0
    messages: int = 0
    channels: dict[str, int] = field(default_factory=dict)
    digest: str = ""
    truncated: bool = False


def summarize(path: str | Path, robot_ids: list[str] | tuple[str, ...]) -> RunSummary:
    """Ticks, sim time, first target observation per robot and for the team, missed commands, digest."""
    s = RunSummary(first_seen_s=dict.fromkeys(robot_ids))
    report = LogReport()
    last_truth: pb.Truth | None = None
    for channel, payload, t_ns in iter_log(path, report):
        s.messages += 1
        s.channels[channel] = s.channels.get(channel, 0) + 1
        if channel == "clock":
            clock = wire.decode(pb.Clock, payload)
            if not clock.final:
                s.ticks += 1
            s.sim_s = max(s.sim_s, t_ns / 1e9)
        elif channel == "truth":
            last_truth = wire.decode(pb.Truth, payload)
        elif channel.endswith("/sense"):
            rid = channel.split("/")[1]
            if s.first_seen_s.get(rid) is None:
                frame = wire.decode(pb.SensorFrame, payload)
                if len(frame.fiducials):
                    s.first_seen_s[rid] = t_ns / 1e9
    seen = [v for v in s.first_seen_s.values() if v is not None]
    s.team_first_seen_s = min(seen) if seen else None
    if last_truth is not None:
        s.missed_commands = sum(int(b.missed_commands) for b in last_truth.robots)
    s.truncated = report.truncated
    s.digest = wire_digest(path)
    return s
