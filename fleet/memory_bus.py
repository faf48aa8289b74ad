"""The in-memory :class:`fleet.bus.Bus`: the same interface inside one process, for tests of node logic
that need no network. Several :class:`MemoryBus` share one :class:`MemoryNetwork`; nothing is ever lost
inside one process, so a recovering subscription is a plain one here."""

from __future__ import annotations

import fnmatch
import threading
import time
from collections.abc import Callable

from fleet.bus import AliveEvent, Inbox, Message


class MemoryBus:
    """An in-process :class:`Bus` for tests; several MemoryBus share one :class:`MemoryNetwork`."""

    def __init__(self, network: MemoryNetwork) -> None:
        self.network = network
        self._tokens: list[str] = []
        self.closed = False

    def publish(self, key: str, payload: bytes) -> None:
        self.network.deliver(Message(key, bytes(payload)))

    def matched(self, key: str) -> bool:
        return self.network.has_subscriber(key)

    def subscribe(self, key_expr: str, inbox: Inbox) -> None:
        self.network.add_sub(key_expr, inbox)

    def subscribe_recovering(self, key_expr: str, inbox: Inbox) -> None:
        self.network.add_sub(key_expr, inbox)  # nothing is lost inside one process

    def declare_alive(self, key: str) -> None:
        self._tokens.append(key)
        self.network.set_alive(key, True)

    def watch_alive(self, key_expr: str, inbox: Inbox) -> None:
        self.network.add_watch(key_expr, inbox)

    def alive_now(self, key_expr: str, timeout_s: float = 2.0) -> set[str]:
        return {k for k in self.network.alive if _match(key_expr, k)}

    def serve(self, key: str, reply: Callable[[], bytes]) -> None:
        self.network.queryables[key] = reply

    def query(self, key: str, timeout_s: float) -> bytes | None:
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            fn = self.network.queryables.get(key)
            if fn is not None:
                return fn()
            time.sleep(0.01)
        return None

    def close(self) -> None:
        if not self.closed:
            self.closed = True
            for key in self._tokens:
                self.network.set_alive(key, False)

    def __enter__(self) -> MemoryBus:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def _match(expr: str, key: str) -> bool:
    """Zenoh-style match for the forms the project uses: ``*`` one chunk, ``**`` any tail."""
    if expr.endswith("/**"):
        return key.startswith(expr[:-3] + "/") or key == expr[:-3]
    e, k = expr.split("/"), key.split("/")
    return len(e) == len(k) and all(a == "*" or fnmatch.fnmatchcase(b, a) for a, b in zip(e, k, strict=True))


class MemoryNetwork:
    def __init__(self) -> None:
        self.subs: list[tuple[str, Inbox]] = []
        self.watches: list[tuple[str, Inbox]] = []
        self.alive: set[str] = set()
        self.queryables: dict[str, Callable[[], bytes]] = {}
        self.lock = threading.Lock()

    def add_sub(self, expr: str, inbox: Inbox) -> None:
        with self.lock:
            self.subs.append((expr, inbox))

    def has_subscriber(self, key: str) -> bool:
        with self.lock:
            return any(_match(e, key) for e, _ in self.subs)

    def deliver(self, msg: Message) -> None:
        with self.lock:
            targets = [inbox for e, inbox in self.subs if _match(e, msg.key)]
        for inbox in targets:
            inbox.put(msg)

    def add_watch(self, expr: str, inbox: Inbox) -> None:
        with self.lock:
            self.watches.append((expr, inbox))
            present = [k for k in self.alive if _match(expr, k)]
        for k in present:
            inbox.put(AliveEvent(k, True))

    def set_alive(self, key: str, alive: bool) -> None:
        with self.lock:
            (self.alive.add if alive else self.alive.discard)(key)
            targets = [inbox for e, inbox in self.watches if _match(e, key)]
        for inbox in targets:
            inbox.put(AliveEvent(key, alive))
