"""The one module that imports ``rosbags``: ROS 2 message trees written to (and read from) a rosbag2.

``rosbags`` is pure Python (CDR serialisation and the rosbag2 formats, no ROS install), so a machine
without ROS 2 exports a run's log for ``ros2 bag play``. A bag is written in MCAP storage with CDR
payloads and the type definitions of ROS 2 Kilted (the distribution of the ``ros`` extra's wheels).
A tree (``{"_type": "nav_msgs/msg/Odometry", ...}``, :mod:`fleet.tools.ros.messages`) names only the
fields it sets; the others get their message's defaults here, from the type store's definitions.
"""

from __future__ import annotations

from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np

_BASE_DEFAULT = {"string": "", "bool": False, "float32": 0.0, "float64": 0.0}
_DTYPE = {
    "bool": np.bool_,
    "byte": np.uint8,
    "char": np.uint8,
    "int8": np.int8,
    "uint8": np.uint8,
    "int16": np.int16,
    "uint16": np.uint16,
    "int32": np.int32,
    "uint32": np.uint32,
    "int64": np.int64,
    "uint64": np.uint64,
    "float32": np.float32,
    "float64": np.float64,
}


def _typestore() -> Any:
    from rosbags.typesys import Stores, get_typestore

    return get_typestore(Stores.ROS2_KILTED)


class _Builder:
    """Trees into rosbags message objects, missing fields defaulted from the definitions."""

    def __init__(self, store: Any) -> None:
        self.store = store

    def default(self, desc: Any) -> Any:
        from rosbags.interfaces import Nodetype

        kind, rest = desc
        if kind == Nodetype.NAME:
            return self.build({"_type": rest})
        if kind == Nodetype.BASE:
            name = rest[0]
            return _BASE_DEFAULT.get(name, 0)
        sub, size = rest
        if sub[0] == Nodetype.BASE and sub[1][0] != "string":
            return np.zeros(size if kind == Nodetype.ARRAY else 0, dtype=_DTYPE[sub[1][0]])
        return [self.default(sub) for _ in range(size)] if kind == Nodetype.ARRAY else []

    def build(self, tree: dict[str, Any]) -> Any:
        from rosbags.interfaces import Nodetype

        type_name = tree["_type"]
        _, fields = self.store.fielddefs[type_name]
        kwargs = {}
        for name, desc in fields:
            if name not in tree:
                kwargs[name] = self.default(desc)
                continue
            value = tree[name]
            if isinstance(value, dict):
                value = self.build(value)
            elif isinstance(value, list):
                value = [self.build(v) if isinstance(v, dict) else v for v in value]
            elif isinstance(value, np.ndarray):
                sub = desc[1][0]
                value = value.astype(_DTYPE[sub[1][0]]) if sub[0] == Nodetype.BASE else value
            kwargs[name] = value
        return self.store.types[type_name](**kwargs)


class BagWriter:
    """A new rosbag2 folder (MCAP storage, CDR): :meth:`write` trees on topics, then :meth:`close`."""

    def __init__(self, out: str | Path) -> None:
        from rosbags.rosbag2 import StoragePlugin, Writer

        self.store = _typestore()
        self.builder = _Builder(self.store)
        self.writer = Writer(Path(out), version=9, storage_plugin=StoragePlugin.MCAP)
        self.writer.open()
        self.connections: dict[str, Any] = {}
        self.count = 0

    def write(self, topic: str, tree: dict[str, Any], stamp_ns: int) -> None:
        type_name = tree["_type"]
        conn = self.connections.get(topic)
        if conn is None:
            conn = self.connections[topic] = self.writer.add_connection(
                topic, type_name, typestore=self.store
            )
        message = self.builder.build(tree)
        self.writer.write(conn, int(stamp_ns), self.store.serialize_cdr(message, type_name))
        self.count += 1

    def close(self) -> None:
        self.writer.close()


def read_bag(path: str | Path) -> Iterator[tuple[str, str, int, Any]]:
    """(topic, message type, timestamp ns, deserialised message) of every message of a rosbag2, in order."""
    from rosbags.rosbag2 import Reader

    store = _typestore()
    with Reader(Path(path)) as reader:
        for conn, stamp_ns, raw in reader.messages():
            yield conn.topic, conn.msgtype, int(stamp_ns), store.deserialize_cdr(raw, conn.msgtype)
