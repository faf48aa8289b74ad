"""Who is up in a run: presence kept from liveliness events, and the run protocol built on it.

The transport (:mod:`fleet.bus`) reports liveliness tokens appearing and going away; this module turns
those events into the set of processes that are up (:class:`Presence`, by the ``role/id`` names of
:mod:`fleet.keys`) and holds the steps of the run protocol that wait on it
(:func:`wait_for_taps_to_leave`). The simulator, the controllers and the tools share it.
"""

from __future__ import annotations

import time
from collections.abc import Iterable

from fleet.bus import AliveEvent, Inbox
from fleet.keys import TAP_ROLES, Keys, process_name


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


def wait_for_taps_to_leave(presence: Presence, inbox: Inbox, timeout_s: float) -> bool:
    """After the run, block until no recorder or viewer bridge is up, or ``timeout_s`` passes.

    A sender that closes its session right after its last messages was seen to cost the recorder one
    of them (the viewer bridge still got it): the router can drop what is in flight from a closing
    session. The taps leave only once they hold the last tick of every channel, so a sender that waits
    for them first loses nothing. True if they left in time.
    """
    deadline = time.monotonic() + timeout_s
    while presence.any_of(TAP_ROLES):
        left = deadline - time.monotonic()
        if left <= 0:
            return False
        item = inbox.get(min(left, 0.25))
        if isinstance(item, AliveEvent):
            presence.update(item)
    return True
