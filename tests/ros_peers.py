"""ROS 2 peers of the fleet for the tests, each its own process, written against rclpy alone.

    python tests/ros_peers.py probe OUT.json          subscribe to a run's mirrored topics
    python tests/ros_peers.py robot SPEC.json OUT.json a minimal robot: a unicycle and a scan on the map
    python tests/ros_peers.py wrong TOPIC              advertise TOPIC as geometry_msgs/Twist

None imports the project: the robot integrates ``cmd_vel`` and casts its scan on the map image itself,
so a test of the gateway against it does not rest on the project's own code on both sides. Each prints
``ready`` once its subscriptions and publishers are up, and writes what it saw as JSON at its end.
"""

from __future__ import annotations

import json
import math
import signal
import sys
import threading
import time
from pathlib import Path
from typing import Any

import numpy as np
import rclpy
import yaml
from geometry_msgs.msg import PoseArray, Twist
from nav_msgs.msg import OccupancyGrid, Odometry
from PIL import Image
from rclpy.executors import SingleThreadedExecutor
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from rclpy.signals import SignalHandlerOptions
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import LaserScan

DEEP = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE)
LATCHED = QoSProfile(
    depth=1, reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.TRANSIENT_LOCAL
)
stopped = False


def _stop(*_: Any) -> None:
    global stopped
    stopped = True


def probe(out: Path) -> None:
    """Count /clock, /map, /r1/odom, /r1/scan, /r1/particles; end 5 s after the last /clock."""
    node = rclpy.create_node("probe")
    seen: dict[str, Any] = {"counts": {}, "clock_last_s": 0.0}
    last = [time.monotonic() + 3600.0]

    def count(name: str) -> None:
        seen["counts"][name] = seen["counts"].get(name, 0) + 1

    def on_clock(m: Clock) -> None:
        count("clock")
        seen["clock_last_s"] = m.clock.sec + m.clock.nanosec * 1e-9
        last[0] = time.monotonic()

    def on_map(m: OccupancyGrid) -> None:
        count("map")
        seen["map"] = [m.header.frame_id, m.info.width, m.info.height, m.info.resolution, sorted(set(m.data))]

    def on_odom(m: Odometry) -> None:
        count("odom")
        seen["odom"] = [m.header.frame_id, m.child_frame_id]

    def on_scan(m: LaserScan) -> None:
        count("scan")
        seen["scan"] = [m.header.frame_id, len(m.ranges), m.angle_min, m.angle_max, m.range_max]

    def on_particles(m: PoseArray) -> None:
        count("particles")
        seen["particles"] = [m.header.frame_id, len(m.poses)]

    node.create_subscription(Clock, "/clock", on_clock, DEEP)
    node.create_subscription(OccupancyGrid, "/map", on_map, LATCHED)
    node.create_subscription(Odometry, "/r1/odom", on_odom, DEEP)
    node.create_subscription(LaserScan, "/r1/scan", on_scan, DEEP)
    node.create_subscription(PoseArray, "/r1/particles", on_particles, DEEP)
    print("ready", flush=True)
    deadline = time.monotonic() + 600.0
    while not stopped and time.monotonic() < deadline and time.monotonic() - last[0] < 5.0:
        rclpy.spin_once(node, timeout_sec=0.1)
    out.write_text(json.dumps(seen))


class MapImage:
    """A map_server map, read here with PIL and yaml: blocked where not clearly free."""

    def __init__(self, yaml_path: Path) -> None:
        meta = yaml.safe_load(yaml_path.read_text())
        img = np.asarray(Image.open(yaml_path.parent / meta["image"]).convert("L"), dtype=np.float64)
        p = img / 255.0 if meta.get("negate", 0) else (255.0 - img) / 255.0
        self.blocked = p >= float(meta["free_thresh"])
        self.res = float(meta["resolution"])
        self.x0, self.y0 = float(meta["origin"][0]), float(meta["origin"][1])

    def hit(self, x: np.ndarray, y: np.ndarray) -> np.ndarray:
        col = np.floor((x - self.x0) / self.res).astype(int)
        row = self.blocked.shape[0] - 1 - np.floor((y - self.y0) / self.res).astype(int)
        inside = (col >= 0) & (row >= 0) & (col < self.blocked.shape[1]) & (row < self.blocked.shape[0])
        out = np.ones(x.shape, dtype=bool)
        out[inside] = self.blocked[row[inside], col[inside]]
        return out


def robot(spec_path: Path, out: Path) -> None:
    """A unicycle at ``spec["start"]`` integrating its newest ``cmd_vel``; odometry and a 181-beam scan at
    10 Hz; no scan from ``drop_after_s`` after its first command for ``drop_for_s`` seconds. Ends once its
    cmd_vel has had no publisher for 2 s after having had one."""
    spec = json.loads(spec_path.read_text())
    rid = spec["id"]
    world = MapImage(Path(spec["map"]))
    x, y, th = spec["start"]
    node = rclpy.create_node(f"robot_{rid}")
    odom_pub = node.create_publisher(Odometry, f"/{rid}/odom", 10)
    scan_pub = node.create_publisher(LaserScan, f"/{rid}/scan", 10)
    cmd = [0.0, 0.0]
    log: list[list[float]] = []
    first: list[float | None] = [None]

    def on_cmd(m: Twist) -> None:
        now = time.monotonic()
        t0 = first[0] = first[0] or now
        cmd[0], cmd[1] = m.linear.x, m.angular.z
        log.append([now - t0, m.linear.x, m.angular.z])

    node.create_subscription(Twist, f"/{rid}/cmd_vel", on_cmd, 10)
    executor = SingleThreadedExecutor()
    executor.add_node(node)
    spinner = threading.Thread(target=executor.spin, daemon=True)  # commands are timed as they come
    spinner.start()
    angles = np.linspace(-math.pi / 2, math.pi / 2, 181)
    steps = np.arange(0.0, 8.0, 0.02)
    start, travelled, dropped = (x, y), 0.0, 0
    t_prev = time.monotonic()
    had_driver_at = None
    print("ready", flush=True)
    while not stopped:
        now = time.monotonic()
        dt, t_prev = now - t_prev, now
        nx, ny = x + cmd[0] * dt * math.cos(th), y + cmd[0] * dt * math.sin(th)
        if not world.hit(np.array([nx]), np.array([ny]))[0]:
            travelled += math.hypot(nx - x, ny - y)
            x, y = nx, ny
        th = math.atan2(math.sin(th + cmd[1] * dt), math.cos(th + cmd[1] * dt))
        stamp = node.get_clock().now().to_msg()
        o = Odometry()
        o.header.stamp, o.header.frame_id, o.child_frame_id = stamp, "map", f"{rid}/base_link"
        o.pose.pose.position.x, o.pose.pose.position.y = x, y
        o.pose.pose.orientation.z, o.pose.pose.orientation.w = math.sin(th / 2), math.cos(th / 2)
        odom_pub.publish(o)
        since = None if first[0] is None else now - first[0]
        if since is not None and spec["drop_after_s"] <= since < spec["drop_after_s"] + spec["drop_for_s"]:
            dropped += 1
        else:
            a = th + angles
            px = x + steps[None, :] * np.cos(a)[:, None]
            py = y + steps[None, :] * np.sin(a)[:, None]
            hits = world.hit(px, py)
            first_hit = np.where(hits.any(axis=1), hits.argmax(axis=1), len(steps))
            ranges = np.minimum(steps[np.minimum(first_hit, len(steps) - 1)], 8.0)
            ranges[first_hit == len(steps)] = 8.0
            s = LaserScan()
            s.header.stamp, s.header.frame_id = stamp, f"{rid}/base_link"
            s.angle_min, s.angle_max, s.angle_increment = -math.pi / 2, math.pi / 2, math.pi / 180
            s.range_max = 8.0
            s.ranges = ranges.astype(np.float32).tolist()
            scan_pub.publish(s)
        drivers = node.count_publishers(f"/{rid}/cmd_vel")
        if drivers:
            had_driver_at = now
        elif had_driver_at is not None and now - had_driver_at > 2.0:
            break
        time.sleep(max(0.0, 0.1 - (time.monotonic() - now)))
    executor.shutdown(timeout_sec=1.0)
    out.write_text(
        json.dumps(
            {"start": start, "end": [x, y], "travelled_m": travelled, "cmds": log, "scans_held_back": dropped}
        )
    )


def wrong(topic: str) -> None:
    """Advertise ``topic`` with the wrong type until stopped."""
    node = rclpy.create_node("wrong_type")
    pub = node.create_publisher(Twist, topic, 10)
    print("ready", flush=True)
    while not stopped:
        pub.publish(Twist())
        rclpy.spin_once(node, timeout_sec=0.1)


if __name__ == "__main__":
    signal.signal(signal.SIGTERM, _stop)
    signal.signal(signal.SIGINT, _stop)
    rclpy.init(signal_handler_options=SignalHandlerOptions.NO)
    try:
        mode = sys.argv[1]
        if mode == "probe":
            probe(Path(sys.argv[2]))
        elif mode == "robot":
            robot(Path(sys.argv[2]), Path(sys.argv[3]))
        else:
            wrong(sys.argv[2])
    finally:
        rclpy.try_shutdown()
