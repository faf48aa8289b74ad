"""Lockstep you can trust: real fleets over a router the test owns, disturbed, and their digests.

A controller SIGSTOPped for 3 s (a seeded fault of the config, ``faults.processes``) or 6 s (from
outside the fleet) loses its zenoh link (lease 1 s) and comes back; the run must heal and give the
undisturbed run's digest. The simulator's watchdog reports the stall (the launcher
prints one line) and, past ``sim.stall_abort_s``, stops the run with exit 1 naming the process. A
forged final clock from another client ends nothing. Every fleet is ``fleet run --connect`` to an
:class:`~fleet.bus.EmbeddedRouter` of the test, watched through the test's own :class:`~fleet.bus.ZenohBus`.
"""

from __future__ import annotations

import contextlib
import os
import re
import signal
import subprocess
import sys
import time
from collections.abc import Callable
from pathlib import Path

import pytest
from procs import processes_of

from fleet import wire
from fleet.bus import EmbeddedRouter, Inbox, Message, ZenohBus
from fleet.keys import Keys
from fleet.proto import fleet_pb2 as pb

ROOT = Path(__file__).resolve().parents[1]
DEMO = ROOT / "configs" / "demo.yaml"
TICKS = 150
PAUSE_AT_TICK = 40

pytestmark = pytest.mark.integration


def overrides(tmp: Path) -> list[str]:
    sets = [
        f"sim.duration_s={TICKS / 10}",
        "controller.particles=500",
        "controller.force_subset=100",
        "sim.cmd_timeout_s=1",
        f"logging.dir={tmp / 'logs'}",
    ]
    return [arg for s in sets for arg in ("--set", s)]


def controller_pid(run_id: str, robot: str) -> int:
    """The pid of the controller process of ``robot`` in run ``run_id`` (from /proc cmdlines)."""
    for entry in Path("/proc").iterdir():
        if not entry.name.isdigit():
            continue
        try:
            argv = (entry / "cmdline").read_bytes().split(b"\0")
        except OSError:
            continue
        wanted = run_id.encode() in argv and b"controller" in argv and b"--robot" in argv
        if wanted and argv[argv.index(b"--robot") + 1] == robot.encode():
            return int(entry.name)
    raise AssertionError(f"no controller {robot} of {run_id}")


def wait_for_tick(inbox: Inbox, tick: int, proc: subprocess.Popen[str], timeout_s: float = 120.0) -> None:
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        assert proc.poll() is None, "the fleet ended early"
        item = inbox.get(0.2)
        if isinstance(item, Message) and wire.decode(pb.Clock, item.payload).tick >= tick:
            return
    raise AssertionError(f"tick {tick} never came")


def run_fleet(
    tmp: Path,
    run_id: str,
    during: Callable[[ZenohBus, Inbox, subprocess.Popen[str]], None] | None = None,
    extra: tuple[str, ...] = (),
    timeout_s: float = 240.0,
) -> tuple[subprocess.CompletedProcess[str], str | None]:
    """``fleet run`` of the short demo through a router of the test; ``during`` runs once it is going.

    Returns the finished process and the wire digest of its summary (None if it printed none).
    """
    argv = [sys.executable, "-m", "fleet.tools", "run", str(DEMO), "--run-id", run_id, "--no-progress"]
    with EmbeddedRouter() as router, ZenohBus(router.endpoint) as bus:
        clock = Inbox()
        bus.subscribe(Keys(run_id).clock, clock)
        proc = subprocess.Popen(
            [*argv, "--connect", router.endpoint, *overrides(tmp), *extra],
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            text=True,
            cwd=ROOT,
        )
        try:
            if during is not None:
                during(bus, clock, proc)
            out, err = proc.communicate(timeout=timeout_s)
        finally:
            if proc.poll() is None:
                proc.kill()
                proc.communicate()
    done = subprocess.CompletedProcess(proc.args, proc.returncode, out, err)
    assert processes_of(run_id, DEMO) == [], f"processes left behind by {run_id}"
    m = re.search(r"wire digest\s+([0-9a-f]{64})", out)
    return done, m.group(1) if m else None


def pause(
    robot: str, seconds: float, run_id: str
) -> Callable[[ZenohBus, Inbox, subprocess.Popen[str]], None]:
    def during(_bus: ZenohBus, clock: Inbox, proc: subprocess.Popen[str]) -> None:
        wait_for_tick(clock, PAUSE_AT_TICK, proc)
        pid = controller_pid(run_id, robot)
        os.kill(pid, signal.SIGSTOP)
        try:
            # the fault itself: a process that does not run for this long, or until the fleet ends (a
            # stall abort: the launcher sends its stopped children SIGCONT to take their SIGTERM)
            with contextlib.suppress(subprocess.TimeoutExpired):
                proc.wait(seconds)
        finally:
            # the launcher may have ended the run meanwhile (a stall abort lets stopped children go on)
            with contextlib.suppress(ProcessLookupError):
                os.kill(pid, signal.SIGCONT)

    return during


@pytest.fixture(scope="module")
def undisturbed(tmp_path_factory) -> str:
    proc, digest = run_fleet(tmp_path_factory.mktemp("undisturbed"), "lf-undisturbed")
    assert proc.returncode == 0, proc.stderr
    assert digest is not None and f"ticks            {TICKS}" in proc.stdout
    return digest


SEEDED_STOP = "faults.processes=[{process: controller/r2, at_s: 4, action: stop, for_s: 3}]"


@pytest.mark.parametrize("seconds", [3.0, 6.0], ids=["seeded-3s", "from-outside-6s"])
def test_a_controller_paused_past_its_lease_heals_with_the_same_digest(undisturbed, tmp_path, seconds):
    """3 s by the config's seeded fault (the launcher SIGSTOPs r2 at 4 s of sim time), 6 s by a
    SIGSTOP from outside the fleet at tick 40; both past the 1 s link lease, the second past the
    watchdog's report (sim.cmd_timeout_s, 1 s) five times over."""
    run_id = f"lf-sigstop-{int(seconds)}"
    if seconds == 3.0:
        proc, digest = run_fleet(tmp_path, run_id, extra=("--set", SEEDED_STOP))
        assert "fault: stopping controller r2 at t=4.0 s for 3 s" in proc.stderr, proc.stderr
    else:
        proc, digest = run_fleet(tmp_path, run_id, pause("r2", seconds, run_id))
    assert proc.returncode == 0, proc.stderr
    assert f"ticks            {TICKS}" in proc.stdout and "missed commands  0" in proc.stdout
    assert digest == undisturbed
    # the watchdog (sim.cmd_timeout_s=1) said who held the run up, and the run still finished
    assert re.search(
        r"launcher: stalled at tick \d+: waiting for cmd from controller r2 for \d+ s", proc.stderr
    )


def test_a_stall_past_stall_abort_s_stops_the_run_naming_the_process(tmp_path):
    run_id = "lf-abort"
    proc, _ = run_fleet(tmp_path, run_id, pause("r2", 8.0, run_id), extra=("--set", "sim.stall_abort_s=3"))
    assert proc.returncode == 1, proc.stderr
    assert re.search(
        r"launcher: stalled at tick \d+: waiting for cmd from controller r2 for 3 s; stopping the fleet",
        proc.stderr,
    ), proc.stderr
    assert "failed: controller r2: stalled at tick" in proc.stderr  # stopped there, not at its time limit


def test_a_forged_final_clock_from_another_client_ends_nothing(undisturbed, tmp_path):
    keys = Keys("lf-forged")

    def forge(bus: ZenohBus, clock: Inbox, proc: subprocess.Popen[str]) -> None:
        wait_for_tick(clock, TICKS // 2, proc)
        for forged in (pb.Clock(final=True), pb.Clock(tick=0, final=True, last_tick=0)):
            bus.publish(keys.clock, forged.SerializeToString())

    proc, digest = run_fleet(tmp_path, keys.run_id, forge)
    assert proc.returncode == 0, proc.stderr
    assert f"ticks            {TICKS}" in proc.stdout
    assert digest == undisturbed
