"""A reusable fleet (fleet.tools.run.pool): trials back to back on the same processes, each the same run as
a fresh fleet's, byte for byte on the wire; a process lost in a trial comes back for the next.

Real processes over real zenoh routers (one per trial), on the demo map, a few seconds of sim time each.
The pooled processes are forked from the pool's fork server (fleet/tools/run/spawner.py); the fresh
fleets they are checked against are ``fleet run``'s, a new fleet each, from the worker's standing fork
server (that a fleet of processes started with subprocess gives the same wire is
``tests/test_fleet_integration.py``'s).
"""

from __future__ import annotations

import json
import signal
import subprocess
import sys
from pathlib import Path

import pytest

from fleet.proc import EXIT_CONFIG, EXIT_FAILED, EXIT_OK, TrialRequest
from fleet.tools.experiments.runner import FleetPool
from fleet.tools.formats.mcaplog import read_summary

ROOT = Path(__file__).resolve().parents[1]
DEMO = ROOT / "configs" / "demo.yaml"
SHORT = ["sim.duration_s=4", "controller.particles=300", "controller.force_subset=60"]

pytestmark = pytest.mark.integration


def sets(log_dir: Path, *more: str) -> list[str]:
    return [*SHORT, *more, f"logging.dir={json.dumps(str(log_dir))}"]


def digest(log_dir: Path, run_id: str, robots: tuple[str, ...] = ("r1", "r2")) -> str:
    return read_summary(log_dir / f"{run_id}.mcap", list(robots)).digest


def fresh(log_dir: Path, run_id: str, *more: str) -> str:
    argv = [sys.executable, "-m", "fleet.tools", "run", str(DEMO), "--run-id", run_id, "--no-progress"]
    for s in sets(log_dir, *more):
        argv += ["--set", s]
    proc = subprocess.run(argv, capture_output=True, text=True, timeout=300, cwd=ROOT)
    assert proc.returncode == EXIT_OK, proc.stderr
    return digest(log_dir, run_id)


def children_of(pid: int) -> list[int]:
    kids = []
    for entry in Path("/proc").iterdir():
        try:
            if entry.name.isdigit() and int((entry / "stat").read_text().rsplit(")", 1)[1].split()[1]) == pid:
                kids.append(int(entry.name))
        except OSError:
            continue
    return kids


def cmdline(pid: int) -> bytes:
    try:
        return Path(f"/proc/{pid}/cmdline").read_bytes()
    except OSError:
        return b""


@pytest.fixture(scope="module")
def fresh_digests(tmp_path_factory):
    logs = tmp_path_factory.mktemp("fresh")
    return {seed: fresh(logs, f"fresh-s{seed}", f"sim.seed={seed}") for seed in (1, 2)}


@pytest.mark.own_fork_server  # the pooled processes are looked for among the pool server's descendants
def test_a_trial_is_the_same_whether_it_ran_first_or_third(tmp_path, fresh_digests):
    """Seeds 1, 2, 1 on one pool: the third trial's wire digest is the first's and a fresh fleet's; the
    second is seed 2's fresh one, so the pool carried nothing from one trial to the next."""
    pool = FleetPool()
    try:
        codes = [
            pool.run(str(DEMO), sets(tmp_path, f"sim.seed={seed}"), f"pooled-{i}", 300)
            for i, seed in enumerate((1, 2, 1))
        ]
        pids = pool.proc.pid if pool.proc is not None else None
        assert pids is not None
        # the pool server's fork server, and the four pooled processes its children
        (forks,) = [p for p in children_of(pids) if b"fleet.tools.run.spawner" in cmdline(p)]
        pooled = sorted(cmdline(p).split(b"\0")[3] for p in children_of(forks))
        assert pooled == [b"controller", b"controller", b"fleet.tools.taps.recorder", b"simserver"]
    finally:
        pool.close()
    assert codes == [(EXIT_OK, "")] * 3
    assert pids is not None
    got = [digest(tmp_path, f"pooled-{i}") for i in range(3)]
    assert got == [fresh_digests[1], fresh_digests[2], fresh_digests[1]]
    # each trial kept its own process logs, as a fresh fleet's
    for i in range(3):
        sim_log = (tmp_path / f"pooled-{i}" / "simserver.log").read_text()
        assert "run over after 40 ticks" in sim_log and sim_log.count("run over") == 1


def test_a_process_lost_in_a_trial_is_started_again_for_the_next(tmp_path, fresh_digests):
    """A controller killed mid-trial (a seeded fault, the run stops): that trial fails naming it, the
    next trial starts the controller again and is a fresh fleet's run; a smaller team leaves the other
    controller idle, and the one after uses it again."""
    pool = FleetPool()
    try:
        killed = pool.run(
            str(DEMO),
            sets(tmp_path, "faults.processes=[{process: controller/r2, at_s: 1, action: kill}]"),
            "killed",
            300,
        )
        solo = pool.run(str(DEMO), sets(tmp_path, "sim.team_size=1"), "solo", 300)
        after = pool.run(str(DEMO), sets(tmp_path, "sim.seed=1"), "after", 300)
    finally:
        pool.close()
    assert killed[0] == EXIT_FAILED and "controller r2" in killed[1], killed
    assert solo == (EXIT_OK, "")
    assert read_summary(tmp_path / "solo.mcap", ["r1"]).ticks == 40
    assert after == (EXIT_OK, "")
    assert digest(tmp_path, "after") == fresh_digests[1]


def test_a_bad_trial_is_one_line_and_the_pool_goes_on(tmp_path):
    pool = FleetPool()
    try:
        bad = pool.run(str(DEMO), sets(tmp_path, "sim.dt_s=-1"), "bad", 300)
        good = pool.run(str(DEMO), sets(tmp_path), "good", 300)
    finally:
        pool.close()
    assert bad[0] == EXIT_CONFIG and "sim.dt_s" in bad[1] and "\n" not in bad[1], bad
    assert good == (EXIT_OK, "")


def test_a_pooled_process_drops_a_malformed_request_and_stops_at_eof():
    """A pooled simulator given a line that is not a trial answers with exit 2 for it and goes on
    waiting; EOF ends it with 0."""
    proc = subprocess.run(
        [sys.executable, "-m", "simserver", "--pool"],
        input='{"config": 1}\nnot json\n',
        capture_output=True,
        text=True,
        timeout=120,
        cwd=ROOT,
    )
    assert proc.returncode == EXIT_OK, proc.stderr
    answers = [json.loads(line) for line in proc.stdout.splitlines()]
    assert answers == [{"run_id": None, "code": EXIT_CONFIG}] * 2
    assert proc.stderr.count("malformed trial request") == 2


def test_a_process_without_pool_still_needs_its_run():
    proc = subprocess.run(
        [sys.executable, "-m", "simserver", "--config", str(DEMO)],
        capture_output=True,
        text=True,
        timeout=120,
        cwd=ROOT,
    )
    assert proc.returncode == 2 and "--run-id, --connect (or --pool)" in proc.stderr, proc.stderr


def test_a_trial_request_round_trips():
    req = TrialRequest("c.yaml", "run-1", "tcp/127.0.0.1:7447", {"K": "v"}, "/tmp/x.log", None)
    assert TrialRequest.from_line(req.to_line()) == req


def test_a_pool_ends_its_lingering_processes_side_by_side():
    """Each grace period is waited once for all: every process still running after the first is sent
    SIGTERM before any is sent SIGKILL (one after another, each would get both in turn)."""
    from fleet.tools.run.pool import end_processes

    stubborn = "import signal, sys, time; signal.signal(signal.SIGTERM, signal.SIG_IGN); print(flush=True); time.sleep(120)"
    procs = {
        f"p{i}": subprocess.Popen(
            [sys.executable, "-c", stubborn], stdout=subprocess.PIPE, start_new_session=True
        )
        for i in range(3)
    }
    for proc in procs.values():
        assert proc.stdout is not None
        proc.stdout.readline()  # its SIGTERM is ignored from here on
    said: list[str] = []
    end_processes(procs, (0.2, signal.SIGTERM), (0.2, signal.SIGKILL), say=said.append)
    assert said == [f"pool: p{i} still running 0.2 s on; sending SIGTERM" for i in range(3)] + [
        f"pool: p{i} still running 0.2 s on; sending SIGKILL" for i in range(3)
    ]
    assert all(proc.returncode == -signal.SIGKILL for proc in procs.values())
    for proc in procs.values():
        assert proc.stdout is not None
        proc.stdout.close()
