"""What self-localization costs: each robot's estimated pose against its true pose, per tick (section 2.1).

A controller with ``controller.localization: mcl`` puts its pose estimate in every ``cloud``
(``Cloud.pose_estimate``); the simulator's ``truth`` of the same tick has the true pose. The error of a
tick is the distance between the two positions (metres; the heading's error is not counted).
:class:`LocalizationErrors` is fed both, in any order across channels, pairs them by (robot, tick) and
keeps every tick's error (eight bytes a robot a tick: a five-minute run of two robots holds 48 kB), from
which the median and the 95th percentile come. A run whose controllers localize by the truth has no
estimates and so no errors: every figure is None.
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
        self.errors: dict[str, list[float]] = {rid: [] for rid in robot_ids}
        self._truth: dict[tuple[str, int], tuple[float, float]] = {}
        self._estimate: dict[tuple[str, int], tuple[float, float]] = {}
        self._newest = -1

    def take(self, msg: Any) -> None:
        """A wire message: a Cloud with a pose estimate or a Truth; anything else is passed over."""
        if isinstance(msg, pb.Cloud):
            if msg.HasField("pose_estimate") and msg.robot_id in self.errors:
                p = msg.pose_estimate
                self._pair(self._estimate, self._truth, msg.robot_id, int(msg.tick), (p.x_m, p.y_m))
        elif isinstance(msg, pb.Truth):
            tick = int(msg.tick)
            for b in msg.robots:
                if b.id in self.errors:
                    self._pair(self._truth, self._estimate, b.id, tick, (b.pose.x_m, b.pose.y_m))
            if tick > self._newest:
                self._newest = tick
                old = tick - PENDING_TICKS
                for buf in (self._truth, self._estimate):
                    for key in [k for k in buf if k[1] < old]:
                        del buf[key]

    def _pair(
        self,
        mine: dict[tuple[str, int], tuple[float, float]],
        other: dict[tuple[str, int], tuple[float, float]],
        rid: str,
        tick: int,
        xy: tuple[float, float],
    ) -> None:
        key = (rid, tick)
        match = other.pop(key, None)
        if match is None:
            mine[key] = xy
        else:
            self.errors[rid].append(math.dist(xy, match))

    @property
    def any(self) -> bool:
        return any(self.errors.values())

    def figures(self, rid: str | None = None) -> tuple[float | None, float | None]:
        """(median, 95th percentile) of one robot's errors, or of every robot's together (None)."""
        values = self.errors[rid] if rid is not None else [e for v in self.errors.values() for e in v]
        if not values:
            return None, None
        a = np.asarray(values, dtype=np.float64)
        return float(np.median(a)), float(np.percentile(a, 95))
