"""What self-localization costs: each robot's estimated pose against its true pose, per tick (section 2.1).

The pose a controller acts on is, with ``controller.localization: mcl``, its MCL estimate, which it
puts in every ``cloud`` (``Cloud.pose_estimate``); with ``truth`` it is the odometry of its ``sense``
frame (the true pose under ``sim.body.odom: gps``, dead reckoning under ``odom``). The simulator's
``truth`` of the same tick has the true pose. The error of a tick is the distance between the two
positions (metres; the heading's error is not counted). :class:`LocalizationErrors` is fed all three,
in any order across channels, pairs them by (robot, tick) and keeps every tick's error (eight bytes a
robot a tick: a five-minute run of two robots holds 48 kB), from which the median and the 95th
percentile come: the estimates' when the run has any, else the odometry's.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

import numpy as np

from fleet.proto import fleet_pb2 as pb

PENDING_TICKS = 200  # a tick whose pair has not come after this many newer truths is dropped


class LocalizationErrors:
    """Per robot, the distance between the estimated and the true position of every tick both exist."""

    def __init__(self, robot_ids: Sequence[str]) -> None:
        self.errors: dict[str, list[float]] = {rid: [] for rid in robot_ids}  # the MCL estimates'
        self.odom_errors: dict[str, list[float]] = {rid: [] for rid in robot_ids}  # the sense frames'
        # (robot, tick) -> (x, y) waiting for its other half: the truth's, the estimate's, the odometry's
        self._truth: dict[tuple[str, int], tuple[float, float]] = {}
        self._estimate: dict[tuple[str, int], tuple[float, float]] = {}
        self._odom: dict[tuple[str, int], tuple[float, float]] = {}
        self._newest = -1

    def take(self, msg: Any) -> None:
        """A wire message: a Cloud with a pose estimate, a SensorFrame or a Truth; others pass by."""
        if isinstance(msg, pb.Cloud):
            if msg.HasField("pose_estimate") and msg.robot_id in self.errors:
                p = msg.pose_estimate
                self._estimate[(msg.robot_id, int(msg.tick))] = (p.x_m, p.y_m)
                self._match(msg.robot_id, int(msg.tick))
        elif isinstance(msg, pb.SensorFrame):
            if msg.robot_id in self.errors:
                self._odom[(msg.robot_id, int(msg.tick))] = (msg.odom.x_m, msg.odom.y_m)
                self._match(msg.robot_id, int(msg.tick))
        elif isinstance(msg, pb.Truth):
            tick = int(msg.tick)
            for b in msg.robots:
                if b.id in self.errors:
                    self._truth[(b.id, tick)] = (b.pose.x_m, b.pose.y_m)
                    self._match(b.id, tick)
            if tick > self._newest:
                self._newest = tick
                old = tick - PENDING_TICKS
                for buf in (self._truth, self._estimate, self._odom):
                    for key in [k for k in buf if k[1] < old]:
                        del buf[key]

    def _match(self, rid: str, tick: int) -> None:
        key = (rid, tick)
        true_xy = self._truth.get(key)
        if true_xy is None:
            return
        for buf, out in ((self._estimate, self.errors), (self._odom, self.odom_errors)):
            xy = buf.pop(key, None)
            if xy is not None:
                out[rid].append(math.dist(xy, true_xy))

    @property
    def estimated(self) -> bool:
        """Whether any robot put a pose estimate on the wire (``controller.localization: mcl``)."""
        return any(self.errors.values())

    def figures(self, rid: str | None = None) -> tuple[float | None, float | None]:
        """(median, 95th percentile) of one robot's errors, or of every robot's together (None): the
        estimates' when the run has any, else the odometry's."""
        series = self.errors if self.estimated else self.odom_errors
        values = series[rid] if rid is not None else [e for v in series.values() for e in v]
        if not values:
            return None, None
        a = np.asarray(values, dtype=np.float64)
        return float(np.median(a)), float(np.percentile(a, 95))
