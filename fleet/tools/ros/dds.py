"""The one module that imports rclpy: a small ROS 2 node for the fleet's ROS processes.

:class:`RosNode` opens its own rclpy context (ROS 2's signal handlers off: the process's
:class:`fleet.proc.StopFlag` decides when it stops), publishes message trees
(:mod:`fleet.tools.ros.messages`) with the QoS each topic is documented with (docs/ros2.md, "QoS"),
and takes subscriptions whose callbacks only queue ``(topic, message)``; an executor spins on a thread
of its own and the process's loop drains the queue, as :class:`fleet.bus.Inbox` does for zenoh. The
participants find each other as ``ROS_DOMAIN_ID`` and ``ROS_AUTOMATIC_DISCOVERY_RANGE`` say.

:func:`require_ros` says in one line what is missing when ROS 2 is not installed (the ``ros`` extra).
"""

from __future__ import annotations

import array
import importlib
import queue
import threading
from collections.abc import Callable
from typing import Any

import numpy as np

from fleet.tools.ros.messages import Tree

INSTALL_HINT = "pip install 'searchfleet[ros]' (make installs it)"

#: QoS by kind of topic (docs/ros2.md): every publisher reliable, so best-effort subscribers (RViz's
#: sensor defaults, use_sim_time's /clock) and reliable ones both match; the map transient-local.
QOS_DEPTH = {"clock": 10, "sensor": 10, "latched": 1, "cloud": 5, "tf": 100, "command": 10}


class RosMissingError(RuntimeError):
    """ROS 2's Python client (rclpy) or a message package does not import."""


def require_ros() -> None:
    """Import rclpy and the message packages the fleet uses; RosMissingError in one line if one fails."""
    for name in (
        "rclpy",
        "rosgraph_msgs.msg",
        "nav_msgs.msg",
        "sensor_msgs.msg",
        "geometry_msgs.msg",
        "visualization_msgs.msg",
    ):
        try:
            importlib.import_module(name)
        except ImportError as exc:
            raise RosMissingError(f"ROS 2 is not installed here ({name}: {exc}); {INSTALL_HINT}") from None


def tf_available() -> bool:
    """tf2_msgs imports (it has no wheel on the registry today): TF is then published too."""
    try:
        importlib.import_module("tf2_msgs.msg")
    except ImportError:
        return False
    return True


def message_class(type_name: str) -> Any:
    """rclpy's class of ``pkg/msg/Name``."""
    pkg, _, name = type_name.split("/")
    return getattr(importlib.import_module(f"{pkg}.msg"), name)


def build(tree: Tree) -> Any:
    """An rclpy message filled from a tree; fields the tree leaves out keep their defaults."""
    out = message_class(tree["_type"])()
    for field, value in tree.items():
        if field == "_type":
            continue
        if isinstance(value, dict):
            setattr(out, field, build(value))
        elif isinstance(value, list) and value and isinstance(value[0], dict):
            setattr(out, field, [build(v) for v in value])
        elif isinstance(value, np.ndarray):
            current = getattr(out, field)
            if isinstance(current, array.array):  # a sequence: array.array of its own type code
                setattr(out, field, array.array(current.typecode, value.astype(current.typecode).tobytes()))
            else:  # a fixed-size array: numpy of its dtype
                setattr(out, field, value.astype(current.dtype))
        else:
            setattr(out, field, value)
    return out


def qos(kind: str) -> Any:
    from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

    return QoSProfile(
        history=HistoryPolicy.KEEP_LAST,
        depth=QOS_DEPTH[kind],
        reliability=ReliabilityPolicy.RELIABLE,
        durability=DurabilityPolicy.TRANSIENT_LOCAL if kind == "latched" else DurabilityPolicy.VOLATILE,
    )


def sensor_qos_in() -> Any:
    """What the fleet's subscriptions ask of a robot's topics: best effort, so a robot publishing
    either reliable or best-effort (``SensorDataQoS``, as many drivers do) matches."""
    from rclpy.qos import qos_profile_sensor_data

    return qos_profile_sensor_data


class RosNode:
    """One ROS 2 node in a context of its own; a context manager (closing it shuts the context down)."""

    def __init__(self, name: str) -> None:
        require_ros()
        import rclpy
        from rclpy.context import Context
        from rclpy.executors import SingleThreadedExecutor
        from rclpy.signals import SignalHandlerOptions

        self.context = Context()
        rclpy.init(context=self.context, signal_handler_options=SignalHandlerOptions.NO)
        self.node = rclpy.create_node(name, context=self.context)
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)
        self.inbox: queue.Queue[tuple[str, Any]] = queue.Queue()
        self._publishers: dict[str, Any] = {}
        self._spinner: threading.Thread | None = None

    # --- publishing --------------------------------------------------------------------------------
    def advertise(self, topic: str, type_name: str, kind: str) -> None:
        self._publishers[topic] = self.node.create_publisher(message_class(type_name), topic, qos(kind))

    def publish(self, topic: str, tree: Tree) -> None:
        self._publishers[topic].publish(build(tree))

    def subscribers(self, topic: str) -> int:
        return int(self.node.count_subscribers(topic))

    def publishers(self, topic: str) -> int:
        return int(self.node.count_publishers(topic))

    def topic_types(self) -> dict[str, list[str]]:
        """Every topic the graph knows, with its types (``nav_msgs/msg/Odometry``)."""
        return dict(self.node.get_topic_names_and_types())

    # --- subscribing -------------------------------------------------------------------------------
    def subscribe(self, topic: str, type_name: str, qos_profile: Any | None = None) -> None:
        """Queue every message of ``topic`` as ``(topic, message)`` on :attr:`inbox`."""

        def put(message: Any, topic: str = topic) -> None:
            self.inbox.put((topic, message))

        self.node.create_subscription(
            message_class(type_name), topic, put, qos_profile if qos_profile is not None else sensor_qos_in()
        )
        self.spin()

    def spin(self) -> None:
        """Start the executor's thread (once)."""
        if self._spinner is not None:
            return

        def loop() -> None:
            while self.context.ok():
                try:
                    self.executor.spin_once(timeout_sec=0.1)
                except Exception:  # the context shut down under the spin: the node is closing
                    if self.context.ok():
                        raise
                    return

        self._spinner = threading.Thread(target=loop, name="ros-spin", daemon=True)
        self._spinner.start()

    def drain(
        self, wait_s: float = 0.0, on: Callable[[str, Any], None] | None = None
    ) -> list[tuple[str, Any]]:
        """Everything queued; waits up to ``wait_s`` for the first item if none is."""
        items: list[tuple[str, Any]] = []
        try:
            items.append(self.inbox.get(timeout=wait_s) if wait_s > 0 else self.inbox.get_nowait())
        except queue.Empty:
            return items
        while True:
            try:
                items.append(self.inbox.get_nowait())
            except queue.Empty:
                break
        if on is not None:
            for topic, message in items:
                on(topic, message)
        return items

    def close(self) -> None:
        import rclpy

        if self.context.ok():
            self.executor.shutdown(timeout_sec=1.0)
            self.node.destroy_node()
            rclpy.shutdown(context=self.context)
        if self._spinner is not None:
            self._spinner.join(timeout=2.0)

    def __enter__(self) -> RosNode:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
