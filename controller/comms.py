"""The comms model: which teammate shares reach this robot, and when (paper section 6.3).

The paper's robots talk over TCP and the paper claims (section 6.3) that the method degrades
gracefully when they cannot: shares that are lost, late, or out of radio range, with teammates in range
relaying ("hops"). This module decides, for the receiving controller, the fate of each share it has:

- ``drop_prob``: each share is lost with this probability, drawn from a generator seeded by (run seed,
  tick, sender, receiver) (:func:`fleet.seeds.comms_rng`), so a share's fate is the same on every run
  and does not depend on anything else that happened;
- ``delay_ticks``: a share of tick t is used at tick t + delay (the lockstep wait still waits for
  ``share(k-1)``, so the wait set never changes; the model applies after the wait);
- ``range_m``: beyond this distance between the sender's shared pose and this robot's own pose a share
  is not delivered (0: no limit), unless ``relay`` and some teammate whose own share this robot
  receives is within range of the sender (one hop).

Pure and I/O-free: the controller node calls :meth:`CommsModel.deliver` with the shares it holds.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass

from fleet.seeds import comms_rng


@dataclass(frozen=True)
class CommsModel:
    seed: int
    drop_prob: float = 0.0
    delay_ticks: int = 0
    range_m: float = 0.0  # 0: no limit
    relay: bool = False

    @property
    def perfect(self) -> bool:
        return self.drop_prob <= 0.0 and self.delay_ticks == 0 and self.range_m <= 0.0

    def arrives(self, tick: int, sender_index: int, receiver_index: int) -> bool:
        """Whether the share ``sender`` sent at ``tick`` survives the loss draw on its way to ``receiver``."""
        if self.drop_prob <= 0.0:
            return True
        return bool(comms_rng(self.seed, tick, sender_index, receiver_index).random() >= self.drop_prob)

    def in_range(self, a_xy: tuple[float, float], b_xy: tuple[float, float]) -> bool:
        return self.range_m <= 0.0 or math.dist(a_xy, b_xy) <= self.range_m

    def deliver(
        self,
        tick: int,
        receiver_index: int,
        receiver_xy: tuple[float, float],
        sent: Mapping[int, tuple[float, float]],
    ) -> list[int]:
        """The senders (config indices) whose share of ``tick`` this robot uses.

        ``sent`` maps each teammate's index to the position in its share of ``tick``. A share is used
        when it survives the loss draw and its sender is in range, or, with ``relay``, when a teammate
        in range received it (that teammate's own loss draw from the sender) and passes it on (a draw
        of the relay's link to this robot).
        """
        direct = {
            s
            for s, xy in sent.items()
            if self.in_range(xy, receiver_xy) and self.arrives(tick, s, receiver_index)
        }
        if not self.relay or self.range_m <= 0.0:
            return sorted(direct)
        relayed = set()
        for s, s_xy in sent.items():
            if s in direct:
                continue
            for r in sorted(direct):
                r_xy = sent[r]
                if (
                    self.in_range(s_xy, r_xy)
                    and self.arrives(tick, s, r)
                    and self.arrives(tick, r, receiver_index)
                ):
                    relayed.add(s)
                    break
        return sorted(direct | relayed)


def delayed_tick(tick: int, model: CommsModel) -> int:
    """The tick whose shares this robot uses at ``tick``: ``tick - 1 - delay_ticks`` (the lockstep share
    is of the previous tick); negative means none yet."""
    return tick - 1 - model.delay_ticks


def indices(robot_ids: Sequence[str]) -> dict[str, int]:
    """Each robot's position in the config's list: the index its comms draws are keyed by."""
    return {rid: i for i, rid in enumerate(robot_ids)}
