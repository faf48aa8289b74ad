"""The run's configured process faults (``faults.processes``): a child stopped or killed at a sim time.

A :class:`FaultPlan` is told each new sim time from the clock (:meth:`FaultPlan.due`) and acts on the
faults whose time has come: ``stop`` sends SIGSTOP and, ``for_s`` wall seconds later
(:meth:`FaultPlan.resume_due`), SIGCONT; ``kill`` sends SIGKILL. Faults are config and seeded, so a run
with them is as repeatable as one without (``docs/architecture.md``, "Faults and comms").

Under ``sim.on_controller_failure: continue`` a controller's kill is the simulator's to time: it takes
the robot out at the first tick at or after ``at_s`` and lists it as lost in that tick's clock, and only
then does the launcher kill the process (:meth:`FaultPlan.lost`), so the same seed gives the same digest.
"""

from __future__ import annotations

import signal
import time
from collections.abc import Callable, Sequence

from fleet.config import ProcessFault
from fleet.keys import controller_name
from fleet.tools.run.children import Child


class FaultPlan:
    """Which of a run's faults are done, and which stopped children are due to go on."""

    def __init__(
        self, faults: Sequence[ProcessFault], *, continue_on_failure: bool, say: Callable[[str], None]
    ):
        self.faults = tuple(faults)
        self.continue_on_failure = continue_on_failure
        self.say = say
        self.done: set[int] = set()
        self.resume_at: list[tuple[float, Child]] = []  # stopped children and when to let them go on

    def due(self, sim_s: float, now: float, children: Sequence[Child]) -> None:
        """Act on every fault whose sim time ``sim_s`` has reached (``now``: the monotonic clock)."""
        for i, fault in enumerate(self.faults):
            if i in self.done or sim_s < fault.at_s:
                continue
            if (
                self.continue_on_failure
                and fault.action == "kill"
                and fault.process.startswith("controller/")
            ):
                continue  # the simulator times it: see lost()
            self.done.add(i)
            child = _find(children, fault.process)
            if child is None:
                continue
            if fault.action == "kill":
                self.say(f"launcher: fault: killing {child.name} at t={sim_s:.1f} s")
                child.signal(signal.SIGKILL)
            else:
                self.say(f"launcher: fault: stopping {child.name} at t={sim_s:.1f} s for {fault.for_s:g} s")
                child.signal(signal.SIGSTOP)
                self.resume_at.append((now + fault.for_s, child))

    def resume_due(self) -> None:
        """SIGCONT to every stopped child whose ``for_s`` is over."""
        now = time.monotonic()
        for when, child in [r for r in self.resume_at if r[0] <= now]:
            self.resume_at.remove((when, child))
            child.signal(signal.SIGCONT)
            self.say(f"launcher: fault: {child.name} goes on")

    def lost(self, robot_id: str, sim_s: float, tick: int, children: Sequence[Child]) -> None:
        """The simulator took ``robot_id`` out at ``tick``: kill its controller if a seeded kill says so."""
        for i, fault in enumerate(self.faults):
            if i in self.done or fault.action != "kill" or fault.process != controller_name(robot_id):
                continue
            self.done.add(i)
            child = _find(children, fault.process)
            if child is not None:
                self.say(
                    f"launcher: fault: killing {child.name} at t={sim_s:.1f} s "
                    f"(the simulator took {robot_id} out at tick {tick})"
                )
                child.signal(signal.SIGKILL)


def _find(children: Sequence[Child], process: str) -> Child | None:
    return next((c for c in children if c.process == process), None)
