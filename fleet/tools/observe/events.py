"""Run events: what an experimenter watches for, told once, stamped with sim time.

:class:`EventTracker` turns the stream of decoded wire messages and liveliness changes into
:class:`Event` lines (paper section 5: a robot's first observation of the target, losing and regaining
sight of it, a brain's "map cleared" of section 2.2.2, the simulator's stall, collision and
missed-command lines, a process that died). The recorder writes them to ``view/log``
(:mod:`fleet.tools.observe.views`), the live viewer and a replay show them in rerun
(:mod:`fleet.tools.formats.rerun_log`): one tracker, so all three tell the same story.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field

from google.protobuf.message import Message

from fleet.keys import describe_process
from fleet.proto import fleet_pb2 as pb

# Event levels, shared by foxglove.Log and rerun's TextLog.
INFO, WARNING, ERROR = "INFO", "WARNING", "ERROR"
ALIVE_SOURCE = "alive"  # foxglove.Log ``name`` of process events (a replay reads them back from view/log)


@dataclass(frozen=True)
class Event:
    """A line of the run's event log."""

    stamp_ns: int
    level: str  # INFO, WARNING or ERROR
    source: str  # a robot id, "simserver", or ALIVE_SOURCE
    text: str


@dataclass
class EventTracker:
    """Turns the stream of wire messages into run events; edge-triggered, so nothing repeats per tick.

    Feed it every decoded message (``take``), every token that went away (``process_left``) or
    appeared (``process_joined``), and call ``finish`` at the end; each call returns the events it caused, stamped with sim time.
    """

    robot_ids: tuple[str, ...]
    sighted: dict[str, bool] = field(default_factory=dict)
    first_seen: set[str] = field(default_factory=set)
    team_seen: bool = False
    brain_events: dict[str, frozenset[str]] = field(default_factory=dict)
    missed: dict[str, int] = field(default_factory=dict)
    last_stamp_ns: int = 0
    run_over: bool = False
    departed: dict[tuple[str, str], int] = field(default_factory=dict)  # (role, id) -> sim time it left
    gone: set[tuple[str, str]] = field(default_factory=set)  # reported as gone, not back yet

    def take(self, channel: str, msg: Message) -> list[Event]:
        stamp = int(getattr(msg, "stamp_ns", 0))
        self.last_stamp_ns = max(self.last_stamp_ns, stamp)
        if isinstance(msg, pb.SensorFrame):
            return self._sense(msg)
        if isinstance(msg, pb.Cloud):
            return self._cloud(msg)
        if isinstance(msg, pb.Truth):
            return self._truth(msg)
        if isinstance(msg, pb.Clock):
            if msg.final:
                self.run_over = True
                self.departed.clear()  # they left at the end of the run: a normal exit
                return []
            return self._confirm(lambda left_ns: stamp > left_ns)
        return []

    def _sense(self, s: pb.SensorFrame) -> list[Event]:
        rid, stamp = s.robot_id, int(s.stamp_ns)
        sees = len(s.fiducials) > 0
        before = self.sighted.get(rid, False)
        self.sighted[rid] = sees
        if sees == before:
            return []
        if not sees:
            return [Event(stamp, INFO, rid, f"{rid} lost sight of the target")]
        f = s.fiducials[0]
        where = f"range {f.range_m:.2f} m, bearing {math.degrees(f.bearing_rad):.0f} deg"
        if rid in self.first_seen:
            return [Event(stamp, INFO, rid, f"{rid} sees the target again ({where})")]
        self.first_seen.add(rid)
        out = [
            Event(
                stamp, INFO, rid, f"{rid}: first observation of the target at t={stamp / 1e9:.1f} s ({where})"
            )
        ]
        if not self.team_seen:
            self.team_seen = True
            out.append(
                Event(
                    stamp,
                    INFO,
                    rid,
                    f"team: first observation of the target at t={stamp / 1e9:.1f} s, by {rid}",
                )
            )
        return out

    def _cloud(self, c: pb.Cloud) -> list[Event]:
        rid, stamp = c.robot_id, int(c.stamp_ns)
        now = frozenset(c.events)
        new = sorted(now - self.brain_events.get(rid, frozenset()))
        self.brain_events[rid] = now
        out = []
        for name in new:
            if name in ("target_seen", "target_lost"):
                continue  # sight changes are reported from the sensor frames, once
            if name == "map_cleared":
                text = f"{rid}: every particle eliminated: the target is not in the unseen space (map cleared); the cloud respawns"
                out.append(Event(stamp, WARNING, rid, text))
            else:
                out.append(Event(stamp, INFO, rid, f"{rid}: {name}"))
        return out

    def _truth(self, t: pb.Truth) -> list[Event]:
        stamp = int(t.stamp_ns)
        out = []
        for line in t.events:
            low = line.lower()
            level = (
                WARNING
                if ("missed" in low or "stall" in low or "collid" in low or "not finite" in low)
                else INFO
            )
            out.append(Event(stamp, level, "simserver", line))
        for b in t.robots:
            before = self.missed.get(b.id, 0)
            self.missed[b.id] = int(b.missed_commands)
            gained = int(b.missed_commands) - before
            explained = any("missed command" in line and b.id in line for line in t.events)
            if gained > 0 and not explained:
                text = (
                    f"{b.id}: {gained} missed command{'s' if gained > 1 else ''} ({b.missed_commands} so far)"
                )
                out.append(Event(stamp, WARNING, "simserver", text))
        return out

    def process_left(self, role: str, ident: str) -> list[Event]:
        """A liveliness token went away. Reported as a death once the run goes on without it (a later
        tick's clock) or ends without a final clock (:meth:`finish`); forgotten if the final clock
        follows, since zenoh may deliver a token's removal ahead of the last data its owner sent."""
        if not self.run_over and role in ("simserver", "controller"):
            self.departed[(role, ident)] = self.last_stamp_ns
        return []

    def process_joined(self, role: str, ident: str) -> list[Event]:
        """A liveliness token appeared. If it had gone away, its process lost its link for a while (a
        lease that ran out under load) rather than died: a pending departure is forgotten, a reported
        one is followed by a warning that it is back."""
        key = (role, ident)
        self.departed.pop(key, None)
        if key not in self.gone:
            return []
        self.gone.discard(key)
        text = f"{describe_process(role, ident)} is back at t={self.last_stamp_ns / 1e9:.1f} s: its link was lost for a while, messages in between may be missing"
        return [Event(self.last_stamp_ns, WARNING, ALIVE_SOURCE, text)]

    def finish(self) -> list[Event]:
        """The run is over for the observer: every departure not explained by a final clock was a death."""
        return self._confirm(lambda _left_ns: True)

    def _confirm(self, due: Callable[[int], bool]) -> list[Event]:
        out = []
        for (role, ident), left_ns in list(self.departed.items()):
            if due(left_ns):
                del self.departed[(role, ident)]
                self.gone.add((role, ident))
                text = f"{describe_process(role, ident)} died: its liveliness token went away at t={left_ns / 1e9:.1f} s, before the run ended"
                out.append(Event(left_ns, ERROR, ALIVE_SOURCE, text))
        return out
