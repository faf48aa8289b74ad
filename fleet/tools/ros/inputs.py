"""What the gateway holds of each robot's ROS 2 topics: the newest message of each, when it came, and
whether the robot is late (pure bookkeeping, no ROS import; wall times are passed in).

A robot is **late** at a tick when its odometry or its scan is missing or older than ``ros.stale_s``
wall seconds: the gateway then sends its controller no frame for the tick (the controller acts on the
newest frame it has, as in any real-time run), counts the tick against the topic, says so once when
the robot falls behind and once when it is back, and stops the robot (zero ``cmd_vel``) meanwhile.
Detections are an event stream, not a state: a detections message counts for the first tick after it
came and is then spent, so a target seen once is not seen again on every later tick.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

from fleet.tools.ros.messages import RosSense, fiducials_of, pose_of_odometry, scan_of, sense_of

REQUIRED = ("odom", "scan")  # what a robot's frame cannot do without; fiducials are optional


@dataclass
class RobotInputs:
    """One robot's newest ROS 2 inputs."""

    robot_id: str
    newest: dict[str, Any] = field(default_factory=dict)  # what ("odom", "scan") -> message
    came_s: dict[str, float] = field(default_factory=dict)  # what -> wall time it came
    fiducials: Any | None = None  # the detections not yet spent on a tick
    late_ticks: dict[str, int] = field(default_factory=dict)  # what -> ticks it was missing or stale
    late: bool = False

    def take(self, what: str, message: Any, now_s: float) -> None:
        """Keep ``message`` as the newest of ``what``; RosInputError (and nothing kept) if it does not fit a
        frame, so a bad message is no input and the robot goes late until a good one comes."""
        check = {"fiducials": fiducials_of, "odom": pose_of_odometry, "scan": scan_of}[what]
        check(message)
        if what == "fiducials":
            self.fiducials = message
            return
        self.newest[what] = message
        self.came_s[what] = now_s

    def seen_all(self) -> bool:
        return all(w in self.newest for w in REQUIRED)

    def stale(self, now_s: float, stale_s: float) -> list[str]:
        """The required topics missing or older than ``stale_s`` (empty: the robot is up to date)."""
        return [w for w in REQUIRED if w not in self.came_s or now_s - self.came_s[w] > stale_s]

    def frame(self, now_s: float, stale_s: float) -> tuple[RosSense | None, list[str], str]:
        """This tick's sense contents (None when late), the stale topics, and a line to say when the
        robot has just fallen behind or just come back ('' otherwise)."""
        stale = self.stale(now_s, stale_s)
        for w in stale:
            self.late_ticks[w] = self.late_ticks.get(w, 0) + 1
        was = self.late
        self.late = bool(stale)
        if stale:
            ages = ", ".join(
                f"{w} {'never came' if w not in self.came_s else f'{now_s - self.came_s[w]:.1f} s old'}"
                for w in stale
            )
            return None, stale, f"{self.robot_id} late ({ages}): stopped" if not was else ""
        found, self.fiducials = self.fiducials, None
        sense = sense_of(self.newest["odom"], self.newest["scan"], found)
        return sense, [], f"{self.robot_id} back: its topics are up to date" if was else ""
