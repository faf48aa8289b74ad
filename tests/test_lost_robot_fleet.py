"""Losing a robot in a real fleet (``sim.on_controller_failure``, paper section 6.3): real processes over
the launcher's own router (with its access control), a controller SIGKILLed.

With ``continue`` a seeded kill of r2 lets r1 search on to the run's last tick, the launcher exits 3
and names r2, and two runs of the same seed give the same digest; with ``stop`` (the default) the same
kill stops the run, exit 1, as ever. A death nobody planned (the test kills r2's process itself) is a
lost robot too: exit 3, and the run finishes.
"""

from __future__ import annotations

import os
import re
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
from procs import processes_of
from test_lockstep_faults import controller_pid

from fleet import wire
from fleet.proc import EXIT_DEGRADED, EXIT_FAILED
from fleet.proto import fleet_pb2 as pb
from fleet.tools.formats.mcaplog import iter_log

ROOT = Path(__file__).resolve().parents[1]
DEMO = ROOT / "configs" / "demo.yaml"
DURATION_S = 10  # a seeded kill: half-way, at tick 50, so 50 ticks show the team going on
KILL_AT_S = 5
TICKS = DURATION_S * 10
# a kill from outside comes about a second of wall time into the run: on the wall clock at four times
# real time, 4 s of the run's 12, whatever the machine's speed
UNPLANNED_S = 12
UNPLANNED_CLOCK = ("sim.mode=realtime", "sim.realtime_factor=4")
SEEDED_KILL = f"faults.processes=[{{process: controller/r2, at_s: {KILL_AT_S}, action: kill}}]"

pytestmark = pytest.mark.integration


def fleet_run(
    tmp: Path, run_id: str, *sets: str, during=None, duration_s: float = DURATION_S
) -> tuple[subprocess.CompletedProcess[str], Path]:
    args = [
        f"sim.duration_s={duration_s}",
        "controller.particles=500",
        "controller.force_subset=100",
        f"logging.dir={tmp / 'logs'}",
        *sets,
    ]
    argv = [sys.executable, "-m", "fleet.tools", "run", str(DEMO), "--run-id", run_id, "--no-progress"]
    argv += [a for s in args for a in ("--set", s)]
    proc = subprocess.Popen(argv, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, cwd=ROOT)
    try:
        if during is not None:
            during(tmp / "logs" / run_id, proc)
        out, err = proc.communicate(timeout=300)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.communicate()
    assert processes_of(run_id, DEMO) == [], f"processes left behind by {run_id}"
    return subprocess.CompletedProcess(proc.args, proc.returncode, out, err), tmp / "logs" / f"{run_id}.mcap"


def digest(out: str) -> str:
    m = re.search(r"wire digest\s+([0-9a-f]{64})", out)
    assert m, out
    return m.group(1)


def truths(log: Path) -> list[pb.Truth]:
    return [wire.decode(pb.Truth, p) for ch, p, _ in iter_log(log) if ch == "truth"]


def test_continue_after_a_seeded_kill_the_team_goes_on_deterministically(tmp_path):
    runs = [
        fleet_run(tmp_path / str(i), f"lost-seeded-{i}", "sim.on_controller_failure=continue", SEEDED_KILL)
        for i in range(2)
    ]
    for proc, _log in runs:
        assert proc.returncode == EXIT_DEGRADED, proc.stderr
        assert f"ticks            {TICKS}" in proc.stdout  # the run reached its last tick
        assert re.search(rf"lost robots +r2 at {KILL_AT_S}\.0 s", proc.stdout), proc.stdout
        assert re.search(
            rf"launcher: controller r2 died \(exit status -9 \(SIGKILL\)\) at t={KILL_AT_S}\.\d s; the team goes on",
            proc.stderr,
        ), proc.stderr
    assert digest(runs[0][0].stdout) == digest(runs[1][0].stdout)
    ts = truths(runs[0][1])
    k = KILL_AT_S * 10
    assert len(ts) == TICKS
    assert any(f"r2 lost at tick {k} (its controller is killed" in e for e in ts[k].events)
    r1 = {(t.robots[0].pose.x_m, t.robots[0].pose.y_m) for t in ts[k:]}
    r2 = {(t.robots[1].pose.x_m, t.robots[1].pose.y_m) for t in ts[k:]}
    assert len(r1) > 10 and len(r2) == 1  # r1 searches on, r2's body holds still
    channels = {ch for ch, _, _ in iter_log(runs[0][1])}
    assert "lost" not in channels  # the launcher's control key is never recorded


def test_stop_the_default_ends_the_run_when_a_controller_is_killed(tmp_path):
    proc, _ = fleet_run(tmp_path, "lost-stop", SEEDED_KILL)
    assert proc.returncode == EXIT_FAILED, proc.stderr
    assert "launcher: controller r2 died (exit status -9 (SIGKILL)); stopping the fleet" in proc.stderr


def test_continue_after_an_unplanned_death_the_run_finishes(tmp_path):
    run_id = "lost-unplanned"

    def kill_r2_mid_run(logs: Path, proc: subprocess.Popen[str]) -> None:
        deadline = time.monotonic() + 240
        sim_log = logs / "simserver.log"
        while "fleet up" not in (sim_log.read_text() if sim_log.exists() else ""):
            assert proc.poll() is None and time.monotonic() < deadline, "the fleet never came up"
            time.sleep(0.2)
        time.sleep(1.0)  # tick 0 is out: the run is going
        os.kill(controller_pid(run_id, "r2"), signal.SIGKILL)

    proc, log = fleet_run(
        tmp_path,
        run_id,
        "sim.on_controller_failure=continue",
        *UNPLANNED_CLOCK,
        during=kill_r2_mid_run,
        duration_s=UNPLANNED_S,
    )
    assert proc.returncode == EXIT_DEGRADED, proc.stderr
    assert f"ticks            {UNPLANNED_S * 10}" in proc.stdout
    assert re.search(r"lost robots +r2 at \d+\.\d s", proc.stdout), proc.stdout
    assert "launcher: controller r2 died (exit status -9 (SIGKILL)) at t=" in proc.stderr
    events = [e for t in truths(log) for e in t.events]
    assert any(
        "r2 lost at tick" in e and "its controller died: exit status -9 (SIGKILL)" in e for e in events
    )
