"""A log that is whole or says it is not (``docs/architecture.md``, "Recording").

A recorder paused past its link lease is dropped by the router and comes back on a new link; what was
sent meanwhile comes back from the publishers' histories (``fleet.bus``). In lockstep, paused 2.5 s at
three points of the demo (just after the fleet is up, in the middle, and half a second before the last
tick), the log is the undisturbed one, byte for byte: the digest docs/two-machines.md quotes for the
20 s demo. That run is also the same-bytes check of an AVX2 machine's fleet (``tests/machines.py``;
``tests/test_same_bytes.py`` holds the others): every process runs numpy at AVX2 and OpenBLAS's
Haswell kernels, as far as this CPU can act as that machine. In realtime, where the simulator does not
wait, a pause that outruns the histories fails the run, naming each channel and its missing ticks, and
``fleet info`` says the log is incomplete.
"""

from __future__ import annotations

import itertools
import re
import subprocess
import sys
import threading
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

import pytest
from machines import avx2_machine, clean_env

from fleet.bus import EmbeddedRouter, Inbox, Message, Missed, ZenohBus
from fleet.zenoh_config import client_config

pytestmark = pytest.mark.integration

ROOT = Path(__file__).resolve().parents[1]
DEMO = ROOT / "configs" / "demo.yaml"


def quoted_20s_digest() -> str:
    found = re.findall(
        r"^\s*wire digest\s+([0-9a-f]{64})\s*$", (ROOT / "docs/two-machines.md").read_text(), re.M
    )
    assert len(found) == 1
    return found[0]


def run(
    tmp_path: Path, run_id: str, *sets: str, machine: dict[str, str] | None = None
) -> subprocess.CompletedProcess[str]:
    """``fleet run`` of the demo's first 20 s (``sets`` on top), its processes run as ``machine``."""
    return subprocess.run(
        [sys.executable, "-m", "fleet.tools", "run", str(DEMO), "--no-progress", "--run-id", run_id]
        + [a for s in (f"logging.dir={tmp_path}", "sim.duration_s=20", *sets) for a in ("--set", s)],
        capture_output=True,
        text=True,
        timeout=600,
        cwd=ROOT,
        env=clean_env(machine or {}),
    )


def pauses(*at_s: float, for_s: float) -> str:
    return (
        "faults.processes=["
        + ", ".join(f"{{process: recorder/rec, at_s: {t}, action: stop, for_s: {for_s}}}" for t in at_s)
        + "]"
    )


def info(mcap: Path) -> str:
    proc = subprocess.run(
        [sys.executable, "-m", "fleet.tools", "info", str(mcap)], capture_output=True, text=True, cwd=ROOT
    )
    assert proc.returncode == 0, proc.stderr
    return proc.stdout


@contextmanager
def recovering_beside_a_history(cache_samples: int) -> Iterator[tuple[Any, Any, Inbox]]:
    """A router, a recovering subscription of ``t/**`` (the recorder's, into the inbox handed out) and,
    on a session of its own, an advanced publisher of ``t/k`` that keeps ``cache_samples`` samples but
    sends nothing to other sessions (:func:`forged_stream` sends in its name)."""
    import zenoh
    from zenoh import ext

    with (
        EmbeddedRouter() as router,
        ZenohBus(router.endpoint, credentials=None) as bus,
        zenoh.open(client_config(router.endpoint)) as session,
    ):
        inbox = Inbox()
        bus.subscribe_recovering("t/**", inbox)
        history = ext.declare_advanced_publisher(
            session,
            "t/k",
            allowed_destination=zenoh.Locality.SESSION_LOCAL,
            cache=ext.CacheConfig(cache_samples),
            sample_miss_detection=ext.MissDetectionConfig(heartbeat=0.5, sporadic_heartbeat=None),
        )
        yield session, history, inbox


def forged_stream(session: Any, history: Any, sns: tuple[int, ...]) -> None:
    """Put ``sns`` on ``t/k`` as if ``history``'s publisher had sent them (its id, those sequence
    numbers), once a subscriber matches; ``history`` itself sends nothing to other sessions."""
    import zenoh

    live = session.declare_publisher("t/k")
    matching = live.declare_matching_listener(zenoh.handlers.FifoChannel(16))
    while not live.matching_status.matching:
        matching.recv()
    for sn in sns:
        live.put(str(sn).encode(), source_info=zenoh.SourceInfo(history.id, sn))


def test_a_gap_zenoh_gave_up_on_is_asked_of_the_publishers_history_again():
    """zenoh's advanced subscriber asks a publisher's history once for a gap; a recorder back from a
    pause can ask over the link the router has just dropped, the query ends with no reply, and zenoh
    gives the samples up although the history holds them. Here the history is empty when zenoh asks
    (the same empty answer) and when the subscription first asks again, and holds the samples from its
    next ask on: the subscription still hands over every sample, in order, and says nothing is lost.

    The history is filled while the third ask is held (a real history never holds a newer sample
    without the older ones, so no ask may see it half filled: the third is held until it is full)."""
    asked = threading.Semaphore(0)
    filled = threading.Event()
    asks = itertools.count(1)

    def on_ask(_query: object) -> None:
        asked.release()
        if next(asks) >= 3:
            filled.wait(30)

    with recovering_beside_a_history(16) as (session, history, inbox):
        hid = history.id
        session.declare_queryable(f"t/k/@adv/pub/{hid.zid}/{hid.eid}/_", on_ask)
        forged_stream(session, history, (0, 1, 2, 4))
        # zenoh's ask of the gap and the subscription's first, both answered empty, then a third
        for n in (1, 2, 3):
            assert asked.acquire(timeout=60), f"the gap was asked {n - 1} times only"
            if n == 3:
                for sn in range(5):  # the history now holds samples 0-4
                    history.put(str(sn).encode())
                filled.set()
        got = [inbox.get(timeout_s=60) for _ in range(5)]
        late = list(inbox.drain())
    assert [m.payload if isinstance(m, Message) else m for m in got] == [b"0", b"1", b"2", b"3", b"4"]
    assert [m.sn for m in got if isinstance(m, Message)] == [0, 1, 2, 3, 4]
    assert not [m for m in late if isinstance(m, Missed)]


def test_a_gap_no_history_holds_is_said_lost():
    """What the publisher's history does not hold (it answers, without the gap's samples) is a Missed."""
    with recovering_beside_a_history(2) as (session, history, inbox):
        for sn in range(10):  # the history keeps the newest two, 8 and 9
            history.put(str(sn).encode())
        forged_stream(session, history, (0, 1, 9))
        got = [inbox.get(timeout_s=60) for _ in range(5)]
    assert [(type(m).__name__, getattr(m, "sn", None), getattr(m, "count", None)) for m in got] == [
        ("Message", 0, None),
        ("Message", 1, None),
        ("Missed", None, 6),  # 2-7
        ("Message", 8, None),
        ("Message", 9, None),
    ]


def test_a_recorder_paused_at_three_points_of_a_lockstep_run_logs_it_whole(tmp_path):
    proc = run(tmp_path, "rr-lockstep", pauses(3, 11, 19.5, for_s=2.5), machine=avx2_machine())
    out = proc.stdout + proc.stderr
    assert proc.returncode == 0, out[-4000:]
    assert out.count("launcher: fault: stopping recorder") == 3
    # the pauses outlasted the link lease: the router dropped the recorder, which came back on a new link
    # (the simulator says so of the first two; the third can come once it only waits for the taps to leave)
    sim_log = (tmp_path / "rr-lockstep" / "simserver.log").read_text()
    gone, back = sim_log.count("recorder/rec went away"), sim_log.count("recorder/rec is back")
    assert gone >= 2 and back == gone, sim_log
    assert re.search(r"wire digest\s+([0-9a-f]{64})", proc.stdout).group(1) == quoted_20s_digest()  # type: ignore[union-attr]
    assert re.search(r"missed commands\s+0\n", proc.stdout), proc.stdout
    assert "messages         2001 on 10 channels" in proc.stdout
    assert "lost for good" not in (tmp_path / "rr-lockstep" / "recorder.log").read_text()
    assert "complete" not in info(tmp_path / "rr-lockstep.mcap")


def test_a_realtime_pause_past_the_histories_fails_the_run_naming_what_is_missing(tmp_path):
    # 50 ticks a second: an 8 s pause is 400 ticks, more than a publisher keeps (fleet.bus.HISTORY_SAMPLES)
    proc = run(
        tmp_path,
        "rr-realtime",
        "sim.mode=realtime",
        "sim.dt_s=0.02",
        "sim.duration_s=12",
        pauses(3, for_s=8),
        "controller.particles=300",
        "controller.force_subset=60",  # what is lost is the point, not the search
    )
    recorder_log = (tmp_path / "rr-realtime" / "recorder.log").read_text()
    out = proc.stdout + proc.stderr + "\nrecorder.log:\n" + recorder_log[-6000:]
    assert proc.returncode == 1, out[-10000:]
    said = re.search(r"rr-realtime\.mcap is incomplete: (.*)", out)
    assert said, out[-10000:]
    # the simulator's channels skip no tick, whatever the publishers' sequences say (Recorder.note_ticks)
    for channel in ("clock", "truth", "robot/r1/sense", "robot/r2/sense"):
        assert re.search(rf"{channel} \d+ messages, ticks \d+-\d+", said.group(1)), out[-10000:]
    shown = info(tmp_path / "rr-realtime.mcap")
    assert "complete         no" in shown
    assert re.search(r"^\s+clock\s+\d+ messages, ticks \d+-\d+$", shown, re.M), shown
