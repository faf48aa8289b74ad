"""Realtime mode: the simulator holds its tick rate on the wall clock while controllers run.

The rate is measured by this test's own zenoh subscriber on the ``clock`` key, over 20 s of sim time
of a real fleet (simulator, two controllers, recorder) on a router this test owns, run at
``realtime_factor`` 4: 40 ticks a wall second, 5 s of wall clock.
"""

from __future__ import annotations

import subprocess
import sys
import time
from pathlib import Path

import pytest

from fleet import wire
from fleet.bus import EmbeddedRouter, Inbox, Message, ZenohBus
from fleet.keys import Keys
from fleet.proto import fleet_pb2 as pb

ROOT = Path(__file__).resolve().parents[1]
A1 = ROOT / "configs" / "maps" / "a1_figure8.yaml"

pytestmark = pytest.mark.integration

FACTOR = 4.0


def test_realtime_holds_its_scaled_tick_rate_within_5_percent(tmp_path):
    cfg = tmp_path / "rt.yaml"
    cfg.write_text(
        f"map: {{path: {A1}}}\n"
        f"sim: {{mode: realtime, dt_s: 0.1, duration_s: 21, realtime_factor: {FACTOR}}}\n"
        "robots:\n  - {id: r1, start: {x_m: 8.5, y_m: 1.1, theta_deg: 180}}\n"
        "  - {id: r2, start: {x_m: 11.5, y_m: 1.1, theta_deg: 0}}\n"
        "controller: {particles: 1000, force_subset: 100}\n"
        f"logging: {{dir: {tmp_path / 'logs'}}}\n"
    )
    run_id = "it-realtime"
    arrivals: list[tuple[int, float]] = []
    with EmbeddedRouter() as router, ZenohBus(router.endpoint) as bus:
        inbox = Inbox()
        bus.subscribe(Keys(run_id).clock, inbox)
        proc = subprocess.Popen(
            [
                sys.executable,
                "-m",
                "fleet.tools",
                "run",
                str(cfg),
                "--run-id",
                run_id,
                "--no-progress",
                "--connect",
                router.endpoint,
            ],
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            text=True,
            cwd=ROOT,
        )
        final = False
        deadline = time.monotonic() + 180
        while not final and time.monotonic() < deadline:
            msg = inbox.get(1.0)
            if isinstance(msg, Message):
                clock = wire.decode(pb.Clock, msg.payload)
                final = clock.final
                if not final:
                    arrivals.append((int(clock.tick), time.monotonic()))
        _out, err = proc.communicate(timeout=60)
    assert proc.returncode == 0, err
    assert final, "the run never ended"
    assert [t for t, _ in arrivals] == list(range(210))
    # 20 s of sim time after the first second (tick 10 to tick 210 - 1)
    (k0, t0), (k1, t1) = arrivals[10], arrivals[-1]
    rate_hz = (k1 - k0) / (t1 - t0)
    assert rate_hz == pytest.approx(10.0 * FACTOR, rel=0.05)
    log = (tmp_path / "logs" / run_id / "simserver.log").read_text()
    assert "realtime: 210 ticks in" in log
