"""``fleet info LOG``: what a recorded run holds, at a glance (as ``ros2 bag info`` is for a bag).

One pass over the log (:func:`fleet.tools.formats.mcaplog.iter_log`, view channels included): the run's id,
seed, map and robots from its metadata; its duration in sim time; every channel with its message
count and rate; the robots' and the target's start poses (the first ``truth``); the run's events (the
``view/log`` channel the recorder writes); missed commands (the last ``truth``); each process's dropped input and, under ``controller.localization: mcl``, the
localization error (both from the stored summary); and the resolved
config on request. A log cut short or damaged is read up to the damage, with one warning; a file that
is not MCAP is one line and exit 2.
"""

from __future__ import annotations

import math
import sys
from dataclasses import dataclass, field
from pathlib import Path
from typing import IO

from foxglove_schemas_protobuf import Log_pb2

from fleet import wire
from fleet.proto import fleet_pb2 as pb
from fleet.tools.formats.mcaplog import LogReport, iter_log
from fleet.tools.formats.runmeta import INCOMPLETE_METADATA, SUMMARY_METADATA, RunSummary, targets_lines
from fleet.tools.observe.views import TOPIC_LOG


@dataclass
class ChannelInfo:
    count: int = 0
    first_ns: int | None = None
    last_ns: int = 0


@dataclass
class LogInfo:
    path: Path
    metadata: dict[str, dict[str, str]] = field(default_factory=dict)
    channels: dict[str, ChannelInfo] = field(default_factory=dict)
    start_ns: int | None = None
    end_ns: int = 0
    start_poses: dict[str, tuple[float, float, float]] = field(default_factory=dict)
    target_start: tuple[float, float, float] | None = None
    target_starts: dict[str, tuple[float, float, float]] = field(default_factory=dict)  # several targets
    events: list[tuple[int, str]] = field(default_factory=list)
    missed_commands: dict[str, int] = field(default_factory=dict)
    truncated: bool = False
    error: str = ""

    @property
    def duration_s(self) -> float:
        return 0.0 if self.start_ns is None else (self.end_ns - self.start_ns) / 1e9

    @property
    def messages(self) -> int:
        return sum(c.count for c in self.channels.values())


def read_info(path: str | Path) -> LogInfo:
    """Everything :func:`format_info` prints, from one pass over the log."""
    info = LogInfo(Path(path))
    report = LogReport()
    first_truth = True
    for channel, payload, t_ns in iter_log(path, report, views=True):
        c = info.channels.setdefault(channel, ChannelInfo())
        c.count += 1
        c.first_ns = t_ns if c.first_ns is None else c.first_ns
        c.last_ns = max(c.last_ns, t_ns)
        info.start_ns = t_ns if info.start_ns is None else min(info.start_ns, t_ns)
        info.end_ns = max(info.end_ns, t_ns)
        try:
            if channel == "truth":
                truth = wire.decode(pb.Truth, payload)
                if first_truth:
                    first_truth = False
                    info.start_poses = {
                        b.id: (b.pose.x_m, b.pose.y_m, b.pose.theta_rad) for b in truth.robots
                    }
                    if truth.target_present:
                        info.target_start = (truth.target.x_m, truth.target.y_m, truth.target.theta_rad)
                    info.target_starts = {
                        t.id: (t.pose.x_m, t.pose.y_m, t.pose.theta_rad) for t in truth.targets
                    }
                info.missed_commands = {b.id: int(b.missed_commands) for b in truth.robots}
            elif channel == TOPIC_LOG:
                msg = wire.decode(Log_pb2.Log, payload)
                info.events.append((msg.timestamp.ToNanoseconds(), msg.message))
        except wire.WireError:
            continue  # the recorder stores only what decodes; a foreign log's oddity is not ours to stop on
    info.metadata = report.metadata
    info.truncated, info.error = report.truncated, report.error
    return info


def format_info(info: LogInfo, *, config: bool = False, max_events: int = 40) -> str:
    run = info.metadata.get("fleet.run", {})
    lines = [
        f"log              {info.path}",
        f"run              {run.get('run_id', '?')}",
        f"seed             {run.get('seed', '?')}",
        f"map              {run.get('map', '?')}",
        f"robots           {run.get('robots', '?')}",
        f"duration         {info.duration_s:.1f} s of sim time",
        f"messages         {info.messages} on {len(info.channels)} channels",
        "channels:",
    ]
    width = max((len(ch) for ch in info.channels), default=0)
    for ch in sorted(info.channels):
        c = info.channels[ch]
        span_s = (c.last_ns - (c.first_ns or 0)) / 1e9
        rate = f"{(c.count - 1) / span_s:.1f} Hz" if c.count > 1 and span_s > 0 else "-"
        lines.append(f"  {ch:<{width}}  {c.count:>7}  {rate:>9}")
    if info.start_poses:
        lines.append("start poses (x m, y m, heading deg):")
        for rid, (x, y, th) in info.start_poses.items():
            lines.append(f"  {rid:<14} ({x:.2f}, {y:.2f}, {math.degrees(th):.0f})")
        starts = info.target_starts or ({"target": info.target_start} if info.target_start else {})
        for name, (x, y, th) in starts.items():
            label = name if name == "target" else f"target {name}"
            lines.append(f"  {label:<14} ({x:.2f}, {y:.2f}, {math.degrees(th):.0f})")
    if info.missed_commands:
        missed = ", ".join(f"{rid} {n}" for rid, n in info.missed_commands.items())
        lines.append(f"missed commands  {missed}")
    stored = info.metadata.get(SUMMARY_METADATA)
    if stored is not None:
        summary = RunSummary.from_metadata(stored)
        dropped = ", ".join(
            f"{name} {n}" + (f" ({summary.malformed[name]} malformed)" if summary.malformed.get(name) else "")
            for name, n in sorted(summary.dropped.items())
        )
        lines.append(f"dropped input    {dropped or 'none'}")
        if summary.targets:
            lines.extend(line[2:] for line in targets_lines(summary))
        if summary.localization_median_m is not None and summary.localization_p95_m is not None:
            lines.append(
                f"localization error  median {summary.localization_median_m:.2f} m, "
                f"p95 {summary.localization_p95_m:.2f} m (estimated against true position, every robot's ticks)"
            )
    incomplete = info.metadata.get(INCOMPLETE_METADATA)
    if incomplete:
        lines.append(
            "complete         no: messages lost for good (the run's recorder could not get them back)"
        )
        lines.extend(f"  {ch:<{width}}  {gone}" for ch, gone in sorted(incomplete.items()))
    lines.append(f"events           {len(info.events)}")
    for t_ns, text in info.events[:max_events]:
        lines.append(f"  {t_ns / 1e9:7.1f} s  {text}")
    if len(info.events) > max_events:
        lines.append(f"  ... {len(info.events) - max_events} more")
    if config and "fleet.config" in info.metadata:
        lines.append("config:")
        lines.extend("  " + line for line in info.metadata["fleet.config"].get("yaml", "").splitlines())
    return "\n".join(lines)


def info_command(
    path: str | Path, *, config: bool = False, out: IO[str] | None = None, err: IO[str] | None = None
) -> int:
    out = out if out is not None else sys.stdout
    err = err if err is not None else sys.stderr
    info = read_info(path)
    print(format_info(info, config=config), file=out, flush=True)
    if info.truncated:
        print(
            f"info: warning: {path} ends early or is damaged ({info.error}); read up to there "
            f"({info.messages} messages)",
            file=err,
            flush=True,
        )
    return 0
