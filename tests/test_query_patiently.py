"""``fleet.bus.query_patiently``: a query that a loaded machine answers late is asked again, never
decided by one wall-clock timeout; only its give-up time (``sim.stall_abort_s``) ends it."""

from __future__ import annotations

import time

from fleet.bus import query_patiently


class SlowServer:
    """A bus whose query is answered on the ``answer_on``-th ask (each unanswered ask waits its timeout)."""

    def __init__(self, answer_on: int) -> None:
        self.answer_on = answer_on
        self.asks: list[float] = []

    def query(self, key: str, timeout_s: float) -> bytes | None:
        self.asks.append(timeout_s)
        if len(self.asks) >= self.answer_on:
            return b"map"
        time.sleep(timeout_s)
        return None


def test_a_late_answer_is_waited_for_and_each_miss_is_said():
    bus = SlowServer(answer_on=3)
    said: list[str] = []
    payload = query_patiently(bus, "fleet/r/map", give_up_s=60.0, warn=said.append, each_s=0.05)  # type: ignore[arg-type]
    assert payload == b"map"
    assert bus.asks == [0.05, 0.05, 0.05]
    assert len(said) == 2 and all("fleet/r/map" in s and "asking again" in s for s in said)


def test_it_gives_up_after_its_give_up_time_and_when_stopped():
    bus = SlowServer(answer_on=10**9)
    t0 = time.monotonic()
    assert query_patiently(bus, "k", give_up_s=0.3, warn=lambda _s: None, each_s=0.05) is None  # type: ignore[arg-type]
    assert 0.3 <= time.monotonic() - t0 < 2.0
    stopped = SlowServer(answer_on=10**9)
    assert query_patiently(stopped, "k", give_up_s=60, warn=lambda _s: None, stopped=lambda: True) is None  # type: ignore[arg-type]
    assert stopped.asks == []
