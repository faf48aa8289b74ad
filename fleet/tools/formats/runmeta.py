"""What a run's log says of itself, read without its messages: the metadata records the recorder
writes (:data:`SUMMARY_METADATA`, :data:`METRICS_METADATA`, :data:`INCOMPLETE_METADATA`), the
:class:`RunSummary` it stores, and :func:`read_metadata` and :func:`stored_summary`, which read them
through the file's summary section.

The light half of the log's home (:mod:`fleet.tools.formats.mcaplog` writes the log and reads its
messages): it imports mcap's reader alone, no numpy and no wire code, so that ``fleet run``'s launcher,
which prints every run's summary, loads neither (0.19 CPU-s of each launcher's start).
"""

from __future__ import annotations

import dataclasses
import json
from dataclasses import dataclass, field
from pathlib import Path

from mcap.reader import SeekingReader

SUMMARY_METADATA = "fleet.summary"  # the recorder's RunSummary of what it wrote
INCOMPLETE_METADATA = "fleet.incomplete"  # channel -> what of it is missing, when the log is not whole
METRICS_METADATA = "fleet.metrics"  # the recorder's trial rows (fleet.tools.observe.metrics), as JSON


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
    dropped: dict[str, int] = field(default_factory=dict)  # per process: input it counted and dropped
    malformed: dict[str, int] = field(default_factory=dict)  # per process: of which did not decode
    pinned_longest_s: float = 0.0  # the longest unbroken time a searcher held the target up
    pinned_s: float = 0.0  # all the time a searcher held the target up (Truth.target_held_by)
    contacts: int = 0  # bodies running into bodies: the simulator's "collided with" lines
    # every robot's ticks of the position it acts on (its MCL estimate, else its odometry) against the truth
    localization_median_m: float | None = None
    localization_p95_m: float | None = None
    # several intruders (Truth.targets): per target id, its first sighting by anyone (s, None: never),
    # and the share of the ticks from then on in which someone sees it; empty with one target
    targets: dict[str, dict[str, float | None]] = field(default_factory=dict)

    @property
    def all_seen_s(self) -> float | None:
        """Several intruders: when the last of them was first seen (None: some target never was)."""
        firsts = [t.get("first_seen_s") for t in self.targets.values()]
        return None if not firsts or None in firsts else max(v for v in firsts if v is not None)

    def to_metadata(self) -> dict[str, str]:
        """As MCAP metadata (string to string): what the recorder stores as ``fleet.summary``."""
        return {"json": json.dumps(dataclasses.asdict(self), sort_keys=True)}

    @classmethod
    def from_metadata(cls, data: dict[str, str]) -> RunSummary:
        return cls(**json.loads(data["json"]))


def read_metadata(path: str | Path, name: str) -> dict[str, str] | None:
    """The metadata record ``name`` through the file's summary section, without reading its messages;
    None where the file has no summary section (cut short) or no such record."""
    try:
        with open(path, "rb") as f:
            reader = SeekingReader(f)
            if reader.get_summary() is None:
                return None
            for record in reader.iter_metadata():
                if record.name == name:
                    return dict(record.metadata)
    except Exception:
        return None
    return None


def stored_summary(path: str | Path) -> RunSummary | None:
    """The summary the recorder stored (``fleet.summary``), read at once; None where the log has none
    (cut short, or an older recorder): :func:`fleet.tools.formats.mcaplog.read_summary` reads it whole."""
    stored = read_metadata(path, SUMMARY_METADATA)
    return None if stored is None else RunSummary.from_metadata(stored)


def targets_lines(summary: RunSummary) -> list[str]:
    """Several intruders: each target's first sighting and tracked share, and when all were seen."""
    targets = summary.targets
    if not targets:
        return []
    lines = ["  targets (first seen by anyone; share of the time seen after it):"]
    for tid, m in targets.items():
        first, share = m.get("first_seen_s"), m.get("tracked_share")
        seen = "never seen" if first is None else f"{first:.1f} s; tracked {100 * (share or 0.0):.0f} %"
        lines.append(f"    {tid:<14} {seen}")
    every = summary.all_seen_s
    lines.append(f"    {'all seen':<14} {'never' if every is None else f'{every:.1f} s'}")
    return lines
