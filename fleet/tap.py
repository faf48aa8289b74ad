"""What the processes that listen to a whole run share: the recorder and the viewer bridge.

A :class:`RunTap` turns the bus's messages into decoded wire messages (a payload that does not decode
as its key's message is counted, logged and dropped), keeps the newest tick seen on each channel and
the run's last tick from the final ``clock``, and keeps which processes are up (``presence``). A tap
knows the run is over for it when the channels it cares about have reached the last tick
(:meth:`reached_last_tick`): neither a liveliness token going away nor a quiet bus says that the
sender's data is all in.
"""

from __future__ import annotations

import logging
from collections.abc import Iterable

from google.protobuf.message import Message as ProtoMessage

from fleet import wire
from fleet.bus import Message
from fleet.keys import SENDER_ROLES, Keys
from fleet.presence import Presence
from fleet.proto import fleet_pb2 as pb


class RunTap:
    def __init__(self, keys: Keys, log: logging.Logger) -> None:
        self.keys = keys
        self.log = log
        self.presence = Presence(keys)
        self.count = 0
        self.malformed = 0
        self.final_seen = False
        self.last_tick: int | None = None  # from the final clock
        self.tick_of: dict[str, int] = {}  # newest tick per wire channel

    def decode(self, msg: Message) -> tuple[str, ProtoMessage] | None:
        """(channel relative to the run, decoded message), or None for anything that is not one."""
        try:
            rel = self.keys.relative(msg.key)
        except ValueError:
            return None
        try:
            decoded = wire.decode_relative(rel, msg.payload)
        except wire.WireError as exc:
            self.malformed += 1
            self.log.warning("dropped malformed message on %s: %s", rel, exc)
            return None
        if decoded is None:
            return None
        self.count += 1
        self.tick_of[rel] = max(self.tick_of.get(rel, -1), int(decoded.tick))  # type: ignore[attr-defined]
        if isinstance(decoded, pb.Clock) and decoded.final:
            self.final_seen = True
            self.last_tick = int(decoded.last_tick)
        return rel, decoded

    def reached_last_tick(self, channels: Iterable[str]) -> bool:
        """Every one of ``channels`` holds its message of the run's last tick."""
        last = self.last_tick
        return last is not None and all(self.tick_of.get(ch, -1) >= last for ch in channels)

    def senders_left(self) -> bool:
        """No controller and no simulator is up any more."""
        return not self.presence.any_of(SENDER_ROLES)
