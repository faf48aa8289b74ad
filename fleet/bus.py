"""The transport seam: a small pub/sub ``Bus`` with a zenoh implementation and an in-memory one.

Every process of a fleet talks through a :class:`Bus`. :class:`ZenohBus` is the real one: a zenoh
**client** session of the run's router (processes are clients, never peers: ``docs/architecture.md``,
"Processes"), with

- publishers declared once per key (``publish``), and a matching check (``matched``) so a sender can
  wait until a subscriber is there instead of sleeping; each is a zenoh **advanced publisher** that keeps
  its newest :data:`HISTORY_SAMPLES` samples and says its last sequence number every
  :data:`HEARTBEAT_S`, so a subscriber whose link dropped can ask for what it missed;
- a recovering subscription (``subscribe_recovering``, the recorder's): an advanced subscriber that
  notices a gap in any publisher's sequence (on the next sample or heartbeat), fetches the missing
  samples from that publisher's history and hands them over in order (asking again itself where
  zenoh's one ask went unanswered), and reports as :class:`Missed` what the history no longer held;
- subscriptions that only copy ``(key, payload)`` into a thread-safe queue (:class:`Inbox`): no work runs
  in a zenoh callback, so a slow consumer never blocks the session;
- liveliness tokens (``declare_alive``) and a liveliness watch (``watch_alive``) that reports tokens
  appearing and disappearing, which is how a crash is seen within the link lease (about 1 s);
- a queryable and a query for the map.

:class:`fleet.memory_bus.MemoryBus` implements the same interface inside one process, for tests of
node logic that do not need a network. :mod:`fleet.zenoh_config` (:func:`~fleet.zenoh_config.router_config`,
:func:`~fleet.zenoh_config.client_config`) is the only place zenoh is configured. Always close a bus (``with`` block): a zenoh session left open hangs the process at exit.
"""

from __future__ import annotations

import json
import queue
import threading
import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Protocol

from fleet.security import (
    ENV_VAR,
    Credentials,
    CredentialsError,
    RouterSecurity,
    credentials_from_env,
)
from fleet.zenoh_config import (
    BusError,
    answers,
    client_config,
    free_tcp_port,
    local_endpoint,
    router_config,
)

FIFO_CAPACITY = 1 << 16  # samples zenoh queues for a subscriber while its process is busy


HISTORY_SAMPLES = 256  # samples each publisher keeps for a subscriber that lost its link (see publish)
HEARTBEAT_S = 0.5  # how often a publisher says its last sequence number (a lost last sample is noticed)
RECOVER_EACH_S = 2.0  # one ask of a publisher's history for a gap zenoh gave up (see ZenohBus._recover)
RECOVER_GIVE_UP_S = 15.0  # how long a gap's history is asked for before its samples are said lost


@dataclass(frozen=True)
class Message:
    key: str
    payload: bytes
    source: str = ""  # the publisher it came from (recovering subscriptions only): names a Missed
    sn: int = -1  # its sequence number at that publisher (recovering subscriptions only)


@dataclass(frozen=True)
class Missed:
    """Samples of one publisher (``source``, as on :attr:`Message.source`) lost for good: its history no
    longer held them when the subscriber asked (``count`` of them, in a row)."""

    source: str
    count: int


@dataclass(frozen=True)
class AliveEvent:
    key: str
    alive: bool


def _recovered_message(s: Any) -> Message:
    """A recovering subscription's sample as a :class:`Message` naming its publisher and sequence number."""
    info = s.source_info
    if info is None:
        return Message(str(s.key_expr), s.payload.to_bytes())
    return Message(str(s.key_expr), s.payload.to_bytes(), str(info.source_id), int(info.source_sn))


class Inbox:
    """A queue of :class:`Message` (or :class:`AliveEvent`) filled by subscriptions."""

    def __init__(self) -> None:
        self._queue: queue.SimpleQueue[Any] = queue.SimpleQueue()

    def put(self, item: Any) -> None:
        self._queue.put(item)

    def empty(self) -> bool:
        """Nothing waits in it right now (another thread may put something the next moment)."""
        return self._queue.empty()

    def get(self, timeout_s: float | None = None) -> Any | None:
        """The next item, or None after ``timeout_s`` seconds (None: wait forever)."""
        try:
            return self._queue.get(timeout=timeout_s)
        except queue.Empty:
            return None

    def drain(self) -> Iterator[Any]:
        while True:
            try:
                yield self._queue.get_nowait()
            except queue.Empty:
                return


class Bus(Protocol):
    def publish(self, key: str, payload: bytes) -> None: ...
    def matched(self, key: str) -> bool: ...
    def subscribe(self, key_expr: str, inbox: Inbox) -> None: ...
    def subscribe_recovering(self, key_expr: str, inbox: Inbox) -> None: ...
    def declare_alive(self, key: str) -> None: ...
    def watch_alive(self, key_expr: str, inbox: Inbox) -> None: ...
    def alive_now(self, key_expr: str, timeout_s: float = 2.0) -> set[str]: ...
    def serve(self, key: str, reply: Callable[[], bytes]) -> None: ...
    def query(self, key: str, timeout_s: float) -> bytes | None: ...
    def close(self) -> None: ...


QUERY_EACH_S = 5.0  # one ask of a query; a patient query asks again until its give-up time


def query_patiently(
    bus: Bus,
    key: str,
    *,
    give_up_s: float,
    warn: Callable[[str], None],
    stopped: Callable[[], bool] = lambda: False,
    each_s: float = QUERY_EACH_S,
) -> bytes | None:
    """Ask ``key`` until it answers: each ask waits ``each_s``, a missed one is said through ``warn``
    and asked again, and after ``give_up_s`` of asking (or once ``stopped()``) the answer is None.

    A loaded machine can take longer than one ask to answer; the give-up time is a watchdog that ends
    a run whose server is gone (the callers give ``sim.stall_abort_s``), never what decides a run
    that is merely slow."""
    started = time.monotonic()
    while not stopped():
        payload = bus.query(key, timeout_s=each_s)
        if payload is not None:
            return payload
        waited_s = time.monotonic() - started
        if waited_s >= give_up_s:
            return None
        warn(f"no answer to the {key} query after {waited_s:.0f} s; asking again (up to {give_up_s:g} s)")
    return None


#: ``ZenohBus(connect)`` without ``credentials=``: take them from ``FLEET_ZENOH_CREDENTIALS`` if it is set.
FROM_ENV: Any = object()


class ZenohBus:
    """A :class:`Bus` over a zenoh client session."""

    def __init__(self, connect: str, credentials: Credentials | None = FROM_ENV) -> None:
        """Open a client session of the router at ``connect``.

        ``credentials``: the identity to present (zenoh usrpwd); by default the one named by
        ``FLEET_ZENOH_CREDENTIALS`` (how the launcher hands each child its own, see
        :mod:`fleet.security`), else none. ``None``: present none.
        """
        import zenoh

        self._zenoh = zenoh
        if "/" not in connect:
            raise BusError(
                f"--connect {connect}: not a zenoh endpoint; write <protocol>/<host>:<port>, e.g. tcp/127.0.0.1:7447"
            )
        if credentials is FROM_ENV:
            try:
                credentials = credentials_from_env()
            except CredentialsError as exc:
                raise BusError(str(exc)) from None
        self.user = credentials.user if credentials is not None else None
        try:
            self.session = zenoh.open(client_config(connect, credentials))
        except zenoh.ZError as exc:
            text = str(exc).split(" at /", 1)[0]
            if "Unable to connect" in text:
                if answers(connect):  # something listens there: the router turned this session down
                    who = (
                        f"the credentials of {credentials.user!r}"
                        if credentials
                        else "a session without credentials"
                    )
                    fix = (
                        "check the credentials file"
                        if credentials
                        else f"set {ENV_VAR} to a credentials file this router accepts"
                    )
                    raise BusError(f"--connect {connect}: the router there refused {who}; {fix}") from None
                raise BusError(
                    f"--connect {connect}: no zenoh router answers there; start one (zenohd -l {connect}) "
                    "or leave --connect out to let the launcher start its own"
                ) from None
            raise BusError(
                f"--connect {connect}: {text}; write <protocol>/<host>:<port>, e.g. tcp/127.0.0.1:7447"
            ) from None
        self._pubs: dict[str, Any] = {}
        self._matchers: dict[str, Any] = {}  # plain publishers asked for matching only (see matched)
        self._keep: list[Any] = []  # subscribers, tokens, queryables: undeclared with the session
        self._pumps: list[threading.Thread] = []
        self._lock = threading.Lock()

    def __enter__(self) -> ZenohBus:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def _pub(self, key: str) -> Any:
        """The key's publisher: reliable, blocking, with a history and a heartbeat (see ``publish``)."""
        pub = self._pubs.get(key)
        if pub is None:
            from zenoh import ext

            pub = ext.declare_advanced_publisher(
                self.session,
                key,
                congestion_control=self._zenoh.CongestionControl.BLOCK,
                reliability=self._zenoh.Reliability.RELIABLE,
                # replies block like the samples themselves: under a catching-up recorder's load a big
                # sample (a cloud) sent back with the default congestion control was seen to be dropped
                cache=ext.CacheConfig(
                    HISTORY_SAMPLES,
                    replies_config=ext.RepliesConfig(congestion_control=self._zenoh.CongestionControl.BLOCK),
                ),
                sample_miss_detection=ext.MissDetectionConfig(heartbeat=HEARTBEAT_S, sporadic_heartbeat=None),
            )
            self._pubs[key] = pub
        return pub

    def publish(self, key: str, payload: bytes) -> None:
        """Put ``payload`` on ``key``, reliably, blocking while the router's queue is full.

        What the link to a subscriber loses (a process paused past its lease is dropped by the router
        and comes back on a new link) is not lost for good: the publisher keeps its newest
        :data:`HISTORY_SAMPLES` samples, and a recovering subscription asks for them. The payload on
        the wire is the same bytes either way; the sequence number rides in zenoh's own sample header.
        """
        self._pub(key).put(payload)

    def matched(self, key: str) -> bool:
        """Some subscriber matches ``key`` (a zenoh advanced publisher cannot say: a plain publisher
        declared beside it, never put on, does)."""
        probe: Any = self._matchers.get(key)
        if probe is None:
            probe = self._matchers[key] = self.session.declare_publisher(key)
        return bool(probe.matching_status.matching)

    def _pump(self, sub: Any, convert: Callable[[Any], Any], inbox: Inbox, name: str) -> None:
        """Move samples from a zenoh FifoChannel into ``inbox`` on a thread of their own.

        Why not a Python callback: a callback runs on zenoh's receive thread and needs the GIL, so while
        this process computes (a brain step, rerun logging) the receive thread waits, keep-alives go
        unanswered, the link lease (1 s) can run out and samples are lost (seen with zenoh 1.10.2 on a
        loaded 2-core machine). A FifoChannel queues samples in Rust without the GIL; the pump takes it
        only to hand each one over. The loop ends when the subscriber is undeclared.
        """

        def pump() -> None:
            try:
                for sample in sub:
                    inbox.put(convert(sample))
            except Exception:
                return

        thread = threading.Thread(target=pump, name=f"zenoh-pump-{name}", daemon=True)
        thread.start()
        self._pumps.append(thread)

    def subscribe(self, key_expr: str, inbox: Inbox) -> None:
        sub = self.session.declare_subscriber(key_expr, self._zenoh.handlers.FifoChannel(FIFO_CAPACITY))
        self._keep.append(sub)
        self._pump(sub, lambda s: Message(str(s.key_expr), s.payload.to_bytes()), inbox, key_expr)

    def subscribe_recovering(self, key_expr: str, inbox: Inbox) -> None:
        """Like :meth:`subscribe`, but nothing a dropped link lost goes missing unsaid.

        A zenoh advanced subscriber tracks each publisher's sequence numbers; on a gap (seen on the next
        sample or heartbeat) it queries that publisher's history and delivers the missing samples, then
        the held-back ones, in the publisher's order. Each :class:`Message` names its publisher
        (``source``); what a history no longer held arrives as a :class:`Missed`.

        zenoh asks a history once: a gap seen on samples still in the socket of a link the router has
        already dropped (a process paused past its lease) is asked over that dead link, the query ends
        at once with no reply as the link closes, and zenoh gives the samples up and goes on. So the
        pump watches the sequence itself: where a publisher's next sample skips, it asks that
        publisher's history for the samples between (:meth:`_recover`) before handing the sample over,
        and only what the history did not hold becomes a :class:`Missed`."""
        from zenoh import ext

        sub = ext.declare_advanced_subscriber(
            self.session,
            key_expr,
            self._zenoh.handlers.FifoChannel(FIFO_CAPACITY),
            recovery=ext.RecoveryConfig(periodic_queries=None, heartbeat=True),
        )
        self._keep.append(sub)

        def pump() -> None:
            last: dict[str, int] = {}  # publisher -> sequence number of the newest sample handed over
            try:
                for sample in sub:
                    msg = _recovered_message(sample)
                    if msg.source:
                        prev = last.get(msg.source)
                        if prev is not None and msg.sn <= prev:
                            continue  # already handed over (a late retransmission)
                        info = sample.source_info
                        if prev is not None and msg.sn > prev + 1 and info is not None:
                            for item in self._recover(key_expr, info.source_id, msg.source, prev + 1, msg.sn):
                                inbox.put(item)
                        last[msg.source] = msg.sn
                    inbox.put(msg)
            except Exception:
                return

        thread = threading.Thread(target=pump, name=f"zenoh-pump-{key_expr}", daemon=True)
        thread.start()
        self._pumps.append(thread)

    def _recover(self, key_expr: str, source_id: Any, source: str, first: int, upto: int) -> list[Any]:
        """Samples ``first`` .. ``upto - 1`` of one publisher, asked of its history (the advanced
        publisher's cache queryable, ``<key_expr>/@adv/*/<zid>/<eid>/**?_sn=first..upto``), in order,
        followed by a :class:`Missed` for those it did not hold.

        The range asked takes in ``upto`` too, the sample just received, which a reachable history most
        likely still holds: a reply with any sample of the publisher's says its history was asked and
        answered, and what it lacks is gone (with no reply at all, the history's newest sample, asked
        alone, says whether it was reached). A query that ends with no reply (the link it went out on was dropped, or
        the router has no route to the publisher yet) is asked again after the publisher's next
        heartbeat arrives (it comes over a link that works, at most :data:`RECOVER_EACH_S` later), for up
        to :data:`RECOVER_GIVE_UP_S`. Runs on the pump thread, never in a zenoh callback."""
        zenoh = self._zenoh
        publisher = f"{source_id.zid}/{source_id.eid}"
        beat = threading.Event()
        beats = self.session.declare_subscriber(
            f"{key_expr}/@adv/pub/{publisher}/**", lambda _sample: beat.set()
        )
        history = f"{key_expr}/@adv/*/{publisher}/**"
        got: dict[int, Message] = {}

        def ask(parameters: str) -> bool:
            """One ask of the history; True if it answered with any sample of the publisher's."""
            answered = False
            replies = self.session.get(
                f"{history}?{parameters}",
                target=zenoh.QueryTarget.ALL,
                consolidation=zenoh.ConsolidationMode.NONE,
                accept_replies=zenoh.ReplyKeyExpr.ANY,
                timeout=RECOVER_EACH_S,
            )
            for reply in replies:
                sample = reply.ok
                if sample is None or sample.source_info is None:
                    continue
                msg = _recovered_message(sample)
                if msg.source == source:
                    answered = True
                    if first <= msg.sn < upto:
                        got[msg.sn] = msg
            return answered

        give_up = time.monotonic() + RECOVER_GIVE_UP_S
        try:
            while not self.session.is_closed():
                beat.clear()
                if ask(f"_sn={first}..{upto}"):
                    break
                # nothing, not even the sample just received: the publisher may be far past it (its
                # history holds the newest samples only), or the ask did not reach it. Its newest
                # sample says which; once reached, the gap's answer is the history's last word.
                if ask("_max=1"):
                    ask(f"_sn={first}..{upto}")
                    break
                if time.monotonic() >= give_up:
                    break
                beat.wait(max(0.0, min(RECOVER_EACH_S, give_up - time.monotonic())))
        except zenoh.ZError:
            pass  # the session is closing
        finally:
            beats.undeclare()
        out: list[Any] = [got[sn] for sn in sorted(got)]
        lost = upto - first - len(got)
        if lost:
            out.append(Missed(source, lost))
        return out

    def declare_alive(self, key: str) -> None:
        self._keep.append(self.session.liveliness().declare_token(key))

    def watch_alive(self, key_expr: str, inbox: Inbox) -> None:
        put_kind = self._zenoh.SampleKind.PUT
        handler: Any = self._zenoh.handlers.FifoChannel(1024)
        sub = self.session.liveliness().declare_subscriber(key_expr, handler, history=True)
        self._keep.append(sub)
        self._pump(sub, lambda s: AliveEvent(str(s.key_expr), s.kind == put_kind), inbox, "alive")

    def alive_now(self, key_expr: str, timeout_s: float = 2.0) -> set[str]:
        keys: set[str] = set()
        for reply in self.session.liveliness().get(key_expr, timeout=timeout_s):
            if reply.ok is not None:
                keys.add(str(reply.ok.key_expr))
        return keys

    def serve(self, key: str, reply: Callable[[], bytes]) -> None:
        def on_query(query: Any) -> None:
            query.reply(key, reply())

        self._keep.append(self.session.declare_queryable(key, on_query))

    def query(self, key: str, timeout_s: float) -> bytes | None:
        for r in self.session.get(key, timeout=timeout_s):
            if r.ok is not None:
                return bytes(r.ok.payload.to_bytes())
        return None

    def close(self) -> None:
        with self._lock:
            if self.session.is_closed():
                return
            for pub in [*self._pubs.values(), *self._matchers.values()]:
                pub.undeclare()
            self._matchers.clear()
            for item in self._keep:
                undeclare = getattr(item, "undeclare", None)
                if undeclare is not None:
                    undeclare()
            self._pubs.clear()
            self._keep.clear()
            self.session.close()
            # A pump still inside zenoh when the interpreter exits would be killed mid-call (the process
            # then aborts): the undeclared subscribers end their loops, wait for them here.
            for thread in self._pumps:
                thread.join(timeout=5.0)
            self._pumps.clear()


class EmbeddedRouter:
    """A zenoh router inside this process, on 127.0.0.1 and a free port (the launcher's), or on
    ``listen`` (an endpoint, e.g. ``tls/0.0.0.0:7447``) alone; ``endpoint`` is where this machine's
    processes reach it (:func:`local_endpoint`).

    ``security`` (:class:`fleet.security.RouterSecurity`): authenticate every session and apply the
    run's access control; without it the router admits anyone. ``site_config``: see :func:`router_config`.
    """

    def __init__(
        self,
        host: str = "127.0.0.1",
        port: int | None = None,
        *,
        security: RouterSecurity | None = None,
        site_config: str | Path | None = None,
        extra_listen: tuple[str, ...] = (),
        listen: str | None = None,
    ) -> None:
        import zenoh

        if listen is not None:
            self.endpoint = local_endpoint(listen)
            self.port = int(listen.rpartition(":")[2])
            try:
                self.session = zenoh.open(router_config([listen, *extra_listen], security, site_config))
            except zenoh.ZError as exc:
                text = str(exc).split(" at /", 1)[0]
                raise BusError(f"--listen {listen}: the router cannot listen there ({text})") from None
            return
        last: Exception | None = None
        for _ in range(5):
            self.port = port or free_tcp_port(host)
            self.endpoint = f"tcp/{host}:{self.port}"
            try:
                conf = router_config([self.endpoint, *extra_listen], security, site_config)
                self.session = zenoh.open(conf)
                return
            except zenoh.ZError as exc:  # the port was taken between probe and bind
                last = exc
                if port:
                    break
        raise RuntimeError(f"cannot start a zenoh router on {host}: {last}")

    def clients(self, timeout_s: float = 1.0) -> dict[str, str]:
        """Who is connected, as the router's admin space says: each link's authenticated identity (the
        certificate common name under mutual TLS, the usrpwd user) -> the address it comes from."""
        zid = str(self.session.zid())
        out: dict[str, str] = {}
        for reply in self.session.get(f"@/{zid}/session/transport/unicast/*/link/*", timeout=timeout_s):
            if reply.ok is None:
                continue
            try:
                link = json.loads(reply.ok.payload.to_string())
            except ValueError:
                continue
            who, dst = link.get("auth_identifier"), str(link.get("dst") or "")
            if who:
                out[str(who)] = dst.partition("/")[2].rpartition(":")[0].strip("[]") or dst
        return out

    def __enter__(self) -> EmbeddedRouter:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def close(self) -> None:
        if not self.session.is_closed():
            self.session.close()
