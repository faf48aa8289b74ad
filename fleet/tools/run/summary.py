"""What a run prints: its result, the one-line stall reports, and the summary read back from its log.

:class:`RunResult` is what :meth:`fleet.tools.run.launcher.Launcher.run` returns; :func:`format_summary`
turns it and the log's summary (:func:`fleet.tools.formats.runmeta.stored_summary`) into the block ``fleet
run`` prints at the end; :func:`describe_stall` is one line for a lockstep watchdog report.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from fleet.config import FleetConfig
from fleet.tools.formats.runmeta import targets_lines
from fleet.tools.run.children import person


@dataclass
class RunResult:
    """How a run ended: its exit code, why it failed, its times and CPU, and where its processes ran."""

    code: int
    run_id: str
    mcap_path: Path
    wall_s: float
    failures: list[str] = field(default_factory=list)
    startup_s: float | None = None  # from the launcher's start to tick 0's clock
    cpu_s: dict[str, float] = field(default_factory=dict)  # per process (role/id): user + system CPU
    cpu_run_s: dict[str, float] = field(default_factory=dict)  # the same from tick 0 on (start-up apart)
    lost: dict[str, float] = field(default_factory=dict)  # robot -> sim time it was lost (exit 3)
    where: dict[str, list[str]] = field(default_factory=dict)  # where -> the processes that ran there


def describe_stall(report: Any) -> str:
    """One line for a ``Watchdog`` report.

    >>> from fleet.proto import fleet_pb2 as pb
    >>> describe_stall(pb.Watchdog(tick=272, waiting_for="cmd", processes=["controller/r2"], waited_s=10.2))
    'stalled at tick 272: waiting for cmd from controller r2 for 10 s'
    >>> describe_stall(pb.Watchdog(tick=80, waiting_for="recorded", processes=["recorder/rec"], waited_s=3))
    'stalled at tick 80: waiting for the recorder to catch up for 3 s'
    """
    who = ", ".join(person(p) for p in report.processes)
    if report.waiting_for == "recorded":
        what = "the recorder to catch up"
    else:
        what = f"{report.waiting_for} from {who}"
    return f"stalled at tick {report.tick}: waiting for {what} for {report.waited_s:.0f} s"


def format_summary(cfg: FleetConfig, result: RunResult, summary: Any) -> str:
    sim_s = summary.sim_s
    rtf = sim_s / result.wall_s if result.wall_s > 0 else 0.0

    malformed = getattr(summary, "malformed", {})

    def count(name: str, n: int) -> str:
        bad = malformed.get(name, 0)
        return f"{name} {n}" + (f" ({bad} malformed)" if bad else "")

    dropped = ", ".join(count(name, n) for name, n in sorted(summary.dropped.items())) or "none"

    def t(v: float | None) -> str:
        return "never" if v is None else f"{v:.1f} s"

    lines = [
        f"run {result.run_id}",
        f"  ticks            {summary.ticks}",
        f"  sim time         {sim_s:.1f} s",
        f"  wall time        {result.wall_s:.1f} s",
        f"  real-time factor {rtf:.1f}x",
        "  first target observation (sim time):",
        *[f"    {rid:<14} {t(v)}" for rid, v in summary.first_seen_s.items()],
        f"    {'team':<14} {t(summary.team_first_seen_s)}",
        *targets_lines(summary),
        f"  missed commands  {summary.missed_commands}",
        f"  dropped input    {dropped}",
        f"  target pinned    longest {summary.pinned_longest_s:.1f} s, {summary.pinned_s:.1f} s in all; "
        f"{summary.contacts} body contacts",
        f"  messages         {summary.messages} on {len(summary.channels)} channels",
        f"  log              {result.mcap_path}",
        f"  wire digest      {summary.digest}",
    ]
    loc = localization_line(cfg, summary)
    if loc:
        lines.insert(lines.index(f"  missed commands  {summary.missed_commands}"), loc)
    if result.lost:
        lines.append(f"  lost robots      {', '.join(f'{r} at {t:.1f} s' for r, t in result.lost.items())}")
    for i, (place, procs) in enumerate(result.where.items()):
        lines.append(f"  {'processes' if i == 0 else '':<16} {place}: {', '.join(procs) or 'none'}")
    if summary.truncated:
        lines.append("  (the log ends early: it was read up to its last complete chunk)")
    return "\n".join(lines)


def localization_line(cfg: FleetConfig, summary: Any) -> str | None:
    """``  localization error  median 0.07 m, p95 0.15 m`` for a run whose robots do not act on their
    true pose (``controller.localization: mcl``, or dead reckoning: ``truth`` under ``sim.body.odom:
    odom``), None otherwise; says so when MCL localizes from noise-free odometry (``gps``)."""
    mcl = cfg.controller.localization == "mcl"
    odom = cfg.sim.body.odom == "odom"
    if not (mcl or odom):
        return None
    median, p95 = (
        getattr(summary, "localization_median_m", None),
        getattr(summary, "localization_p95_m", None),
    )
    figures = (
        "no estimate recorded" if median is None or p95 is None else f"median {median:.2f} m, p95 {p95:.2f} m"
    )
    if mcl:
        note = "" if odom else " (mcl on noise-free odometry: sim.body.odom is gps)"
    else:
        note = " (dead reckoning: controller.localization is truth, sim.body.odom is odom)"
    return f"  localization error  {figures}{note}"
