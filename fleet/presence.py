"""Who is up in a run: presence kept from liveliness events, and the run protocol built on it.

The transport (:mod:`fleet.bus`) reports liveliness tokens appearing and going away; this module turns
those events into the set of processes that are up (:class:`Presence`, by the ``role/id`` names of
:mod:`fleet.keys`) and holds the steps of the run protocol that wait on it
(:func:`wait_for_fleet` before the first tick, :func:`wait_for_taps_to_leave` after the last). The
simulator, the ROS 2 gateway that stands in for it, the controllers and the tools share it.
"""

from __future__ import annotations

import logging
import time
from collections.abc import Callable, Iterable
from typing import Any

from fleet.bus import AliveEvent, Bus, Inbox, Message
from fleet.keys import RECORDER, TAP_ROLES, Keys, controller_name, process_name

FLEET_STARTUP_TIMEOUT_S = 120.0  # how long the world's side waits for every controller and the recorder


class Presence:
    """Which processes of a run are up, kept from liveliness events (``role/id`` names).

    >>> from fleet.keys import Keys
    >>> p = Presence(Keys("x"))
    >>> p.update(AliveEvent("fleet/x/alive/controller/r1", True))
    ('controller/r1', True)
    >>> "controller/r1" in p
    True
    """

    def __init__(self, keys: Keys, initial: Iterable[str] = ()) -> None:
        self.keys = keys
        self.names: set[str] = set(initial)

    def __contains__(self, name: object) -> bool:
        return name in self.names

    def any_of(self, roles: tuple[str, ...]) -> bool:
        """Some process of one of ``roles`` is up."""
        return any(name.split("/", 1)[0] in roles for name in self.names)

    def update(self, ev: AliveEvent) -> tuple[str, bool] | None:
        """Apply one event; ``(name, joined)`` if it changed anything, else None."""
        parsed = self.keys.parse_alive(ev.key)
        if parsed is None:
            return None
        name = process_name(*parsed)
        if ev.alive == (name in self.names):
            return None
        (self.names.add if ev.alive else self.names.discard)(name)
        return name, ev.alive


def wait_for_fleet(
    bus: Bus,
    keys: Keys,
    robot_ids: Iterable[str],
    presence: Presence,
    inbox: Inbox,
    stop: object,
    log: logging.Logger,
    on_item: Callable[[AliveEvent | Message | None], None],
    timeout_s: float = FLEET_STARTUP_TIMEOUT_S,
) -> bool:
    """Block until every controller and the recorder are up and subscribed to the world's keys.

    The world's side of a run (the simulator, or the ROS 2 gateway) sends its first sensor frames and
    clock only once every controller's liveliness token is up, the recorder's too, and every sense key
    and the clock key have a matching subscriber (docs/architecture.md, "Time: lockstep and real time"): no first
    message is lost and nothing waits on a ``sleep``. Each item the inbox hands over meanwhile goes
    to ``on_item`` (None when nothing came within 50 ms); the caller applies liveliness events to
    ``presence`` there. ``stop`` is the process's stop flag (true once it should stop). False on a
    timeout (logged with what never came up) or a stop.
    """
    robots = list(robot_ids)
    needed = {controller_name(rid) for rid in robots} | {RECORDER}
    deadline = time.monotonic() + timeout_s
    while not stop:
        subscribed = all(bus.matched(keys.sense(r)) for r in robots)
        if needed <= presence.names and subscribed and bus.matched(keys.clock):
            log.info("fleet up: %s", ", ".join(sorted(presence.names)))
            return True
        if time.monotonic() > deadline:
            log.error("timed out waiting for %s", ", ".join(sorted(needed - presence.names)))
            return False
        on_item(inbox.get(0.05))
    return False


def wait_for_taps_to_leave(
    presence: Presence,
    inbox: Inbox,
    timeout_s: float,
    on_message: Callable[[Message], None] | None = None,
    held: Callable[[], bool] = lambda: True,
) -> bool:
    """After the run, block until no recorder or viewer bridge is up and ``held()`` (the simulator's: the
    recorder has said it holds the final clock), or ``timeout_s`` passes.

    A sender that closes its session right after its last messages was seen to cost the recorder one
    of them (the viewer bridge still got it): the router can drop what is in flight from a closing
    session. The taps leave only once they hold the last tick of every channel, so a sender that waits
    for them first loses nothing. True if they left in time.

    A recorder that went away without saying so (paused past its lease) comes back on a new link and
    gets the final clock from the simulator's history, but only while the simulator is up: hence
    ``held``.

    Messages that come meanwhile go to ``on_message`` when one is given (the simulator's count of
    what the recorder holds keeps going up to its last word), and are dropped otherwise.
    """
    deadline = time.monotonic() + timeout_s
    while presence.any_of(TAP_ROLES) or not held():
        left = deadline - time.monotonic()
        if left <= 0:
            return False
        item = inbox.get(min(left, 0.25))
        if isinstance(item, AliveEvent):
            presence.update(item)
        elif isinstance(item, Message) and on_message is not None:
            on_message(item)
    return True


class ClockSequence:
    """The simulator's clock, believed only in sequence: ticks that only go forward, then one final.

    Any client of the router can publish on the ``clock`` key (router access control is its own
    matter), so a process does not end a run on any final clock it sees: a final clock counts only
    when it is the tick right after the newest tick seen, as the simulator's own is. A tick clock
    counts when it is newer than every tick seen; a jump forward (a process whose link dropped for a
    while) is counted in ``gaps``, an old or repeated tick is rejected and counted in ``rejected``.

    >>> from fleet.proto import fleet_pb2 as pb
    >>> seq = ClockSequence()
    >>> seq.accept(pb.Clock(tick=0, last_tick=1)), seq.accept(pb.Clock(final=True))  # a forged final
    (True, False)
    >>> seq.accept(pb.Clock(tick=1, last_tick=1)), seq.accept(pb.Clock(tick=2, last_tick=1, final=True))
    (True, True)
    >>> seq.final, seq.last_tick, seq.rejected
    (True, 1, 1)
    """

    def __init__(self) -> None:
        self.last_seen: int | None = None  # the newest tick accepted
        self.final = False
        self.last_tick: int | None = None  # the run's last tick, once its final clock is accepted
        self.rejected = 0
        self.gaps = 0

    def accept(self, clock: Any) -> bool:
        """Whether ``clock`` (a ``Clock`` message) is the simulator's next; a rejected one is counted."""
        tick, final = int(clock.tick), bool(clock.final)
        newest = self.last_seen
        if self.final:
            ok = False
        elif final:
            ok = newest is not None and tick == newest + 1
        else:
            ok = newest is None or tick > newest
        if not ok:
            self.rejected += 1
            return False
        if final:
            self.final = True
            self.last_tick = newest
        else:
            if newest is not None and tick > newest + 1:
                self.gaps += 1
            self.last_seen = tick
        return True
