"""What the processes that listen to a whole run share: the recorder and the viewer bridge.

:class:`TapProcess` is their one run loop: subscribe to ``fleet/<run>/**`` and the run's liveliness
tokens, declare the tap's own token only after that (so a launcher that waits for it loses no
message), hand every decoded message and every process joining or leaving to the subclass, fetch the
simulator's map once it is up, and end when the subclass has all it needs after the final ``clock``
(or a drain timeout passes, or SIGTERM).

A :class:`RunTap` turns the bus's messages into decoded wire messages (a payload that does not decode
as its key's message is counted, logged and dropped), keeps the newest tick seen on each channel and
the run's last tick from the final ``clock``, and keeps which processes are up (``presence``). A tap
knows the run is over for it when the channels it cares about have reached the last tick
(:meth:`reached_last_tick`): neither a liveliness token going away nor a quiet bus says that the
sender's data is all in.
"""

from __future__ import annotations

import logging
import math
import time
from collections.abc import Iterable
from dataclasses import dataclass
from typing import Any

from google.protobuf.message import Message as ProtoMessage

from fleet import wire
from fleet.bus import AliveEvent, Bus, Inbox, Message, Missed, query_patiently
from fleet.keys import SENDER_ROLES, SIMSERVER, Keys
from fleet.presence import ClockSequence, Presence
from fleet.proc import EXIT_OK, DropLog, StopFlag
from fleet.proto import fleet_pb2 as pb

DRAIN_TIMEOUT_S = 10.0  # after the final clock, how long a tap waits for the last messages at most
LINGER_S = 5.0  # a viewer tap: after the last sender left, how long the bus must stay quiet before it ends
MAP_GIVE_UP_S = 60.0  # how long a tap asks for the map (the recorder gives sim.stall_abort_s)
HOLD_MAX = 4096  # commands ahead of the clock a tap holds until the clock catches up (see RunTap.decode)
CHANNELS_KNOWN = 4096  # keys a tap remembers what they are; past that (keys made up by a stranger) it works them out each time


@dataclass(frozen=True)
class _Channel:
    """A wire key of the run: relative channel, message class, robot id (None if not a robot's)."""

    rel: str
    cls: type[ProtoMessage]
    robot: str | None


def _finite(*values: float) -> bool:
    return all(math.isfinite(v) for v in values)


def _refused(decoded: ProtoMessage, tick: int, sim_tick: int) -> str:
    """Why a process of the run refuses ``decoded`` ('' if none would), so the log keeps what they used.

    The simulator takes a command only for the tick it is on, and drives a robot with finite values
    only (``simserver.node``, ``simserver.world``); a controller takes a teammate's share only with a
    finite pose and target (``controller.node``). A command for a tick the simulator has not reached
    (more than one past the newest clock, which a genuine command can outrun) is refused likewise."""
    if isinstance(decoded, pb.Command):
        if not _finite(decoded.linear_mps, decoded.angular_radps):
            return "a command that is not finite (the simulator does not drive it)"
        if tick > sim_tick + 1:
            return f"a command for tick {tick} while the simulator is at tick {sim_tick}"
    elif isinstance(decoded, pb.Share):
        if not _finite(decoded.pose.x_m, decoded.pose.y_m, decoded.pose.theta_rad):
            return "a share whose pose is not finite (teammates drop it)"
        if decoded.target_seen and not _finite(decoded.target_x_m, decoded.target_y_m):
            return "a share whose target is not finite (teammates drop it)"
    return ""


class RunTap:
    """Decoded, believable wire messages of one run, with the newest tick of each channel.

    A message is taken only when it is believable: it decodes as its key's message; a robot's message
    names the robot of its key; it is newer than the last one on its channel (every wire channel has one
    message a tick); and a clock follows the simulator's sequence (:class:`fleet.presence.ClockSequence`).
    Anything else is counted (``malformed``, ``rejected``) and dropped, and logged at most once a second
    per channel, so a flood of garbage neither fills the log nor reaches the MCAP. A repeat of one of a
    channel's two newest messages, byte for byte, is a sender's re-send after a dropped link (a
    controller re-sends its last two shares): counted in ``resent`` and passed over, not dropped input.

    ``lost`` holds the robots the simulator's clocks list as lost (``sim.on_controller_failure:
    continue``): their channels end early, so :meth:`reached_last_tick` leaves them out. A clock that
    repeats the newest tick to announce a loss in mid-tick is taken for its ``lost`` and passed over.
    """

    def __init__(self, keys: Keys, log: logging.Logger) -> None:
        self.keys = keys
        self.log = log
        self.presence = Presence(keys)
        self.clock = ClockSequence()
        self.count = 0
        self.malformed = 0
        self.rejected = 0
        self.tick_of: dict[str, int] = {}  # newest tick per wire channel
        self.last_payload: dict[str, tuple[bytes, ...]] = {}  # the two newest messages taken per channel
        self.resent = 0  # repeats of a channel's newest message (re-sends after a dropped link)
        self.lost: set[str] = set()  # robots out of the run, from the clocks (Clock.lost)
        self.drops = DropLog(log)
        self.held: dict[tuple[str, int], Message] = {}  # (channel, tick) -> a command ahead of the clock
        self.sender_of: dict[str, str] = {}  # channel -> the publisher its commands are taken from
        self._channels: dict[str, _Channel] = {}  # key -> what it is (_channel)

    @property
    def final_seen(self) -> bool:
        return self.clock.final

    @property
    def last_tick(self) -> int | None:
        """The run's last tick, from the simulator's final clock."""
        return self.clock.last_tick

    def _channel(self, key: str) -> _Channel | None:
        """What a key is: its channel relative to the run, the message it carries, the robot it names;
        None for a key outside the run or one that carries no wire message. Worked out once a key (a
        run has a few channels a robot), for at most :data:`CHANNELS_KNOWN` keys."""
        info = self._channels.get(key)
        if info is not None:
            return info
        try:
            rel = self.keys.relative(key)
        except ValueError:
            return None
        cls = wire.message_type_for(rel)
        if cls is None:
            return None
        info = _Channel(rel, cls, self.keys.robot_of(key))
        if len(self._channels) < CHANNELS_KNOWN:
            self._channels[key] = info
        return info

    def decode(self, msg: Message) -> tuple[str, ProtoMessage] | None:
        """(channel relative to the run, decoded message), or None for anything that is not one."""
        info = self._channel(msg.key)
        if info is None:
            return None
        rel = info.rel
        try:
            decoded = wire.decode(info.cls, msg.payload)
        except wire.WireError as exc:
            self.malformed += 1
            self.drops.dropped(rel, f"malformed: {exc}")
            return None
        if msg.payload in self.last_payload.get(rel, ()):
            self.resent += 1  # a sender healing a dropped link re-sends its last messages, byte for byte
            return None
        if (
            isinstance(decoded, pb.Clock)
            and decoded.lost
            and not decoded.final
            and decoded.tick == self.clock.last_seen
            and not self.clock.final
        ):
            self.lost.update(decoded.lost)  # the simulator announcing a loss in the middle of a tick
            self.resent += 1
            return None
        if self._ahead_of_clock(decoded):
            where = (rel, int(decoded.tick))  # type: ignore[attr-defined]
            if len(self.held) < HOLD_MAX or where in self.held:
                self.held[where] = msg
                return None
        why = self._unbelievable(rel, decoded, info.robot)
        if why:
            self.rejected += 1
            self.drops.dropped(rel, why)
            return None
        if isinstance(decoded, pb.Command):
            self.sender_of.setdefault(rel, msg.source)
        self.count += 1
        self.last_payload[rel] = (*self.last_payload.get(rel, ())[-1:], msg.payload)
        if not isinstance(decoded, pb.Clock) or not decoded.final:
            self.tick_of[rel] = int(decoded.tick)  # type: ignore[attr-defined]
        if isinstance(decoded, pb.Clock):
            self.lost.update(decoded.lost)
        return rel, decoded

    def _ahead_of_clock(self, decoded: ProtoMessage) -> bool:
        """A finite command for a tick past the newest clock this tap holds (+1, which a genuine command
        can outrun). It is held, not refused: a tap whose link dropped gets each publisher's missed
        samples back in that publisher's order, but not in order across publishers, so a controller's
        commands can come back before the clocks they answer. Held commands are released when the clock
        reaches them (:meth:`release`); a later command for the same channel and tick replaces a held
        one, as the simulator keeps the last it got for its tick; what the clock never reaches is refused
        at the end (:meth:`refuse_held`). A held command from another publisher than the one the
        channel's commands came from (an insider writing ahead on a robot's key, which the simulator
        drops for a tick it is not on) is refused when released."""
        if not isinstance(decoded, pb.Command) or not _finite(decoded.linear_mps, decoded.angular_radps):
            return False
        sim_tick = -1 if self.clock.last_seen is None else self.clock.last_seen
        return int(decoded.tick) > sim_tick + 1

    def release(self) -> list[Message]:
        """The held commands the clock has now reached, in tick order (those of a stranger refused)."""
        sim_tick = -1 if self.clock.last_seen is None else self.clock.last_seen
        out = []
        for tick, rel in sorted((tick, rel) for rel, tick in self.held if tick <= sim_tick + 1):
            msg = self.held.pop((rel, tick))
            if msg.source and self.sender_of.get(rel, msg.source) != msg.source:
                self.rejected += 1
                self.drops.dropped(
                    rel, f"a command for tick {tick} from another publisher, sent ahead of its tick"
                )
                continue
            out.append(msg)
        return out

    def refuse_held(self) -> None:
        """At the end: the held commands the clock never reached are refused, counted and logged."""
        sim_tick = -1 if self.clock.last_seen is None else self.clock.last_seen
        for rel, tick in sorted(self.held, key=lambda k: k[1]):
            self.rejected += 1
            self.drops.dropped(rel, f"a command for tick {tick} while the simulator is at tick {sim_tick}")
        self.held.clear()

    def _unbelievable(self, rel: str, decoded: ProtoMessage, robot: str | None) -> str:
        """Why ``decoded`` on channel ``rel`` (of ``robot``, if a robot's) cannot be the run's own
        message ('' if it can)."""
        if isinstance(decoded, pb.Clock):
            return "" if self.clock.accept(decoded) else f"clock tick {decoded.tick} out of sequence"
        sender = getattr(decoded, "robot_id", None)
        if robot is not None and sender is not None and sender != robot:
            return f"names robot {sender!r} on {robot}'s channel"
        tick = int(decoded.tick)  # type: ignore[attr-defined]
        if tick <= self.tick_of.get(rel, -1):
            return f"tick {tick} is not newer than {self.tick_of[rel]}"
        return _refused(decoded, tick, -1 if self.clock.last_seen is None else self.clock.last_seen)

    def reached_last_tick(self, channels: Iterable[str]) -> bool:
        """Every one of ``channels`` holds its message of the run's last tick (a lost robot's channels
        are left out: they ended when it was lost)."""
        last = self.last_tick
        return last is not None and all(
            self.tick_of.get(ch, -1) >= last for ch in channels if not self.of_lost_robot(ch)
        )

    def of_lost_robot(self, channel: str) -> bool:
        """``channel`` (relative) is a channel of a robot the run lost."""
        parts = channel.split("/")
        return len(parts) == 3 and parts[0] == "robot" and parts[1] in self.lost

    def senders_left(self) -> bool:
        """No controller and no simulator is up any more."""
        return not self.presence.any_of(SENDER_ROLES)


class TapProcess:
    """The run loop of a process that listens to a whole run; subclasses say what to do with it.

    Subclasses implement :meth:`on_message`, and may override :meth:`on_joined`, :meth:`on_left`,
    :meth:`on_map`, :meth:`all_in`, :meth:`done`, :meth:`finish` and :meth:`report`.
    """

    def __init__(
        self,
        keys: Keys,
        bus: Bus,
        log: logging.Logger,
        stop: StopFlag,
        name: str,
        drain_timeout_s: float = DRAIN_TIMEOUT_S,
        map_give_up_s: float = MAP_GIVE_UP_S,
    ) -> None:
        self.keys = keys
        self.bus = bus
        self.log = log
        self.stop = stop
        self.name = name
        self.drain_timeout_s = drain_timeout_s
        self.map_give_up_s = map_give_up_s
        self.inbox = Inbox()
        self.tap = RunTap(keys, log)
        self.missed: dict[str, int] = {}  # publisher -> samples lost for good (recovering taps only)
        self.map_fetched = False
        self.last_item_s = time.monotonic()

    # --- what a subclass does with the run ---------------------------------------------------------

    def on_message(self, rel: str, decoded: ProtoMessage, payload: bytes) -> None:
        raise NotImplementedError

    def on_joined(self, role: str, ident: str) -> None:
        """A process of the run came up."""

    def on_left(self, role: str, ident: str) -> None:
        """A process of the run went away."""

    def on_map(self, payload: bytes) -> None:
        """The simulator's map (a foxglove.Grid payload that decodes), once."""

    def all_in(self) -> bool:
        """Everything this tap needs of the last tick is in."""
        raise NotImplementedError

    def done(self, now_s: float, deadline_s: float) -> bool:
        """After the final clock: end now? Default: all in, or the drain deadline passed."""
        return self.all_in() or now_s > deadline_s

    def finish(self) -> None:
        """Called once at the end, also after an error."""

    def report(self) -> None:
        """Called after a normal end: say what was done."""

    def on_missed(self, missed: Missed) -> None:
        """A publisher's samples lost for good (a recovering tap only): counted and logged."""
        self.missed[missed.source] = self.missed.get(missed.source, 0) + missed.count
        self.log.error("%d messages of publisher %s are lost for good", missed.count, missed.source)

    # --- the loop ----------------------------------------------------------------------------------

    #: Subscribe with recovery (:meth:`fleet.bus.Bus.subscribe_recovering`): what a dropped link lost
    #: is fetched again from the publishers' histories. The recorder does; a viewer need not.
    recovering = False

    def take(self, msg: Message) -> None:
        taken = self.tap.decode(msg)
        if taken is None:
            return
        self.on_message(taken[0], taken[1], msg.payload)
        if isinstance(taken[1], pb.Clock) and self.tap.held:
            for held in self.tap.release():
                self.take(held)

    def note_alive(self, ev: AliveEvent) -> None:
        change = self.tap.presence.update(ev)
        if change is None:
            return
        name, joined = change
        role, ident = name.split("/")
        if joined:
            self.on_joined(role, ident)
            if name == SIMSERVER and not self.map_fetched:
                self.fetch_map()
        else:
            self.on_left(role, ident)

    def fetch_map(self) -> None:
        """Query the simulator's ``map`` once; a missing or malformed answer is one warning."""
        self.map_fetched = True
        payload = query_patiently(
            self.bus,
            self.keys.map,
            give_up_s=self.map_give_up_s,
            warn=self.log.warning,
            stopped=lambda: bool(self.stop),
        )
        if payload is None:
            self.log.warning(
                "the simulator did not answer the map query within %g s; the %s has no map",
                self.map_give_up_s,
                self.name,
            )
            return
        try:
            wire.decode_map(payload)
        except wire.WireError as exc:
            self.log.warning("the simulator's map does not decode (%s); the %s has no map", exc, self.name)
            return
        self.on_map(payload)

    def subscriptions(self) -> list[str]:
        """The key expressions this tap takes (default: every data key of the run)."""
        return [self.keys.everything]

    def run(self) -> int:
        subscribe = self.bus.subscribe_recovering if self.recovering else self.bus.subscribe
        for key_expr in self.subscriptions():
            subscribe(key_expr, self.inbox)
        self.bus.watch_alive(self.keys.alive_all(), self.inbox)
        self.bus.declare_alive(self.keys.alive_of(self.name))
        drain_deadline: float | None = None
        try:
            while not self.stop:
                item = self.inbox.get(0.25)
                if isinstance(item, Message):
                    self.last_item_s = time.monotonic()
                    self.take(item)
                elif isinstance(item, AliveEvent):
                    self.note_alive(item)
                elif isinstance(item, Missed):
                    self.on_missed(item)
                if self.tap.final_seen:
                    drain_deadline = drain_deadline or time.monotonic() + self.drain_timeout_s
                    if self.done(time.monotonic(), drain_deadline):
                        break
            for item in self.inbox.drain():
                if isinstance(item, Message):
                    self.take(item)
                elif isinstance(item, Missed):
                    self.on_missed(item)
            self.tap.refuse_held()
        finally:
            self.finish()
        self.report()
        return EXIT_OK


class ViewerTap(TapProcess):
    """A tap that shows a run to a person (the rerun bridge, the Foxglove server): it ends once every
    robot's cloud of the last tick is in, or once the senders left and the bus went quiet.

    A subclass sets ``cfg`` (the run's config) before the loop starts."""

    cfg: Any

    def all_in(self) -> bool:
        """Every robot's cloud of the last tick is in (the last thing a lockstep run sends)."""
        return self.tap.reached_last_tick(
            self.keys.relative(self.keys.cloud(rid)) for rid in self.cfg.robot_ids
        )

    def done(self, now_s: float, deadline_s: float) -> bool:
        # A token's removal travels ahead of queued data (zenoh sends declarations first), so "the
        # senders left" alone can come before their last messages; it counts once the bus went quiet.
        quiet = now_s - self.last_item_s > LINGER_S
        return self.all_in() or (self.tap.senders_left() and quiet) or now_s > deadline_s
