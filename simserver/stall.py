"""The wall-clock side of one lockstep wait of the simulator: when to re-send, report and give up.

In lockstep nothing the simulator decides waits on the wall clock (``docs/architecture.md``, "Time:
lockstep and real time"); the wall clock only drives its catch-up and its watchdog while it waits for a
tick's commands or for the recorder. A :class:`Stall` is that timing for one wait: re-send the tick's
messages every :data:`RESEND_S`, report every ``sim.cmd_timeout_s``, abort after ``sim.stall_abort_s``
(``simserver.node.SimNode`` does the sending, reporting and aborting).
"""

from __future__ import annotations

import time

RESEND_S = 1.0
"""Lockstep catch-up: a tick that has waited this long (wall seconds) re-sends its messages to whoever
it still waits for, and again every RESEND_S. It decides nothing: a receiver drops a tick it holds."""


class Stall:
    """The wall-clock side of one lockstep wait: when to re-send, report and give up.

    >>> s = Stall(report_s=10.0, abort_s=60.0, now=0.0)
    >>> s.wake_in(0.0), s.resend_due(0.5), s.resend_due(1.0), s.report_due(10.0), s.abort_due(59.0)
    (1.0, False, True, True, False)
    """

    def __init__(self, report_s: float, abort_s: float, now: float | None = None) -> None:
        self.started = time.monotonic() if now is None else now
        self.report_s = report_s
        self.next_resend = self.started + RESEND_S
        self.next_report = self.started + report_s
        self.abort_at = self.started + abort_s

    def waited(self, now: float) -> float:
        return now - self.started

    def wake_in(self, now: float) -> float:
        return max(0.0, min(self.next_resend, self.next_report, self.abort_at) - now)

    def resend_due(self, now: float) -> bool:
        if now < self.next_resend:
            return False
        self.next_resend = now + RESEND_S
        return True

    def report_due(self, now: float) -> bool:
        if now < self.next_report:
            return False
        self.next_report += self.report_s
        return True

    def abort_due(self, now: float) -> bool:
        return now >= self.abort_at
