"""A run's view channels served live to Foxglove: the one module that imports foxglove-sdk.

:class:`LiveServer` starts foxglove-sdk's WebSocket server on its own :class:`foxglove.Context` (the
Foxglove WebSocket protocol, ``foxglove.websocket.v1``, which foxglove-sdk names ``foxglove.sdk.v1``
in the handshake: Foxglove's app offers both names, a client that offers only the old one is refused) and advertises, from the start, one channel per view topic of the
run (:func:`fleet.tools.observe.views.view_schemas`): the same topics, the same protobuf schemas
(Foxglove's well-known ones, as a ``FileDescriptorSet``) and the same bytes as the MCAP's view
channels, each message stamped with its sim time. The tap (:mod:`fleet.tools.taps.foxglove`) hands it
the :class:`~fleet.tools.observe.views.ViewRecord` s the recorder writes.

The server keeps the newest message of every channel: a client that subscribes to a channel gets it
again at once, so one that connects after the map went out still draws the map (sent once a run), and
every client is told the server's time (sim time, ``Capability.Time``). The re-send runs on a thread
of its own, never in the server's callback.
"""

from __future__ import annotations

import queue
import threading
from collections.abc import Iterable, Mapping
from typing import Any

import foxglove
from foxglove.websocket import Capability, ChannelView, Client, ServerListener, WebSocketServer
from google.protobuf import descriptor_pb2
from google.protobuf.message import Message

from fleet.tools.observe.views import ViewRecord

SUBPROTOCOL = "foxglove.sdk.v1"  # foxglove.websocket.v1 under its new name; foxglove-sdk takes only this
DEFAULT_PORT = 8765


def file_descriptor_set(cls: type[Message]) -> bytes:
    """The ``FileDescriptorSet`` of a message class and every file it imports, dependencies first (how
    Foxglove, as MCAP, reads a protobuf schema)."""
    out = descriptor_pb2.FileDescriptorSet()
    seen: set[str] = set()

    def add(fd: Any) -> None:  # a FileDescriptor (the pure-Python or the upb one)
        if fd.name in seen:
            return
        seen.add(fd.name)
        for dep in fd.dependencies:
            add(dep)
        proto = descriptor_pb2.FileDescriptorProto()
        fd.CopyToProto(proto)
        out.file.append(proto)

    add(cls.DESCRIPTOR.file)
    return out.SerializeToString()


class _Listener(ServerListener):
    """foxglove-sdk's server listener: a subscription queues its channel's newest message for a re-send."""

    def __init__(self, resend: queue.Queue[str | None]) -> None:
        self.resend = resend

    def on_subscribe(self, client: Client, channel: ChannelView) -> None:
        self.resend.put(channel.topic)


class LiveServer:
    """A WebSocket server with one channel per view topic; :meth:`log` publishes, :meth:`close` stops.

    ``port`` 0 takes a free one (:attr:`port` says which)."""

    def __init__(
        self,
        topics: Mapping[str, type[Message]],
        *,
        port: int = DEFAULT_PORT,
        host: str = "127.0.0.1",
        name: str = "searchfleet",
    ) -> None:
        self.context = foxglove.Context()
        self.channels: dict[str, foxglove.Channel] = {}
        schemas: dict[str, foxglove.Schema] = {}
        for topic, cls in topics.items():
            full = cls.DESCRIPTOR.full_name
            if full not in schemas:
                schemas[full] = foxglove.Schema(name=full, encoding="protobuf", data=file_descriptor_set(cls))
            self.channels[topic] = foxglove.Channel(
                topic, schema=schemas[full], message_encoding="protobuf", context=self.context
            )
        self._newest: dict[str, tuple[bytes, int]] = {}
        self._lock = threading.Lock()
        self._resend: queue.Queue[str | None] = queue.Queue()
        self.server: WebSocketServer = foxglove.start_server(
            name=name,
            host=host,
            port=port,
            capabilities=[Capability.Time],
            server_listener=_Listener(self._resend),
            context=self.context,
        )
        self.port = self.server.port
        self._time_ns = 0
        self._thread = threading.Thread(target=self._resender, name="foxglove-resend", daemon=True)
        self._thread.start()
        self.sent = 0

    def log(self, records: Iterable[ViewRecord]) -> None:
        """Publish view records on their channels (a topic the server did not advertise is skipped)."""
        for r in records:
            channel = self.channels.get(r.topic)
            if channel is None:
                continue
            data = r.message.SerializeToString()
            with self._lock:
                self._newest[r.topic] = (data, r.stamp_ns)
            channel.log(data, log_time=int(r.stamp_ns))
            self.sent += 1
            if r.stamp_ns > self._time_ns:
                self._time_ns = int(r.stamp_ns)
                self.server.broadcast_time(self._time_ns)

    def _resender(self) -> None:
        while (topic := self._resend.get()) is not None:
            with self._lock:
                newest = self._newest.get(topic)
            if newest is not None:
                self.channels[topic].log(newest[0], log_time=newest[1])

    def close(self) -> None:
        """Stop the server (every client is disconnected) and the re-send thread."""
        self._resend.put(None)
        self._thread.join(5.0)
        self.server.stop()
        for channel in self.channels.values():
            channel.close()
