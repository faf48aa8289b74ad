"""The walking skeleton end to end: real processes over a real zenoh router, the MCAP read back.

Each fleet is ``fleet run`` as a user would start it (a subprocess of this test), on a short config
written to a temporary folder; every test checks that it left no process behind. The read-only checks
share one module-scoped run (:func:`shared_run`); the determinism test adds a second run of the same
seed through ``--connect`` to a router the test owns, and a third of another seed.
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import numpy as np
import pytest
from procs import processes_of

from fleet import wire
from fleet.maps import load_map
from fleet.proto import fleet_pb2 as pb
from fleet.tools.formats.mcaplog import LogReport, NotMcapError, iter_log, read_summary, summarize

ROOT = Path(__file__).resolve().parents[1]
A1 = ROOT / "configs" / "maps" / "a1_figure8.yaml"

pytestmark = pytest.mark.integration


def write_config(tmp_path: Path, *, seed: int = 1, duration_s: float = 8.0, extra: str = "") -> Path:
    cfg = tmp_path / f"run-s{seed}.yaml"
    cfg.write_text(
        f"""
map: {{path: {A1}, cell_m: 0.15}}
sim: {{seed: {seed}, dt_s: 0.1, duration_s: {duration_s}, mode: lockstep}}
robots:
  - {{id: r1, start: {{x_m: 8.5, y_m: 1.1, theta_deg: 180}}}}
  - {{id: r2, start: {{x_m: 11.5, y_m: 1.1, theta_deg: 0}}}}
target: {{behaviour: wander, start: {{x_m: 10.0, y_m: 10.9, theta_deg: 0}}}}
controller: {{particles: 1000, force_subset: 100}}
comms: {{mode: pose}}
logging: {{dir: {tmp_path / "logs"}}}
{extra}
"""
    )
    return cfg


def fleet_cmd(*args: str) -> list[str]:
    return [sys.executable, "-m", "fleet.tools", *args]


def run_fleet(cfg: Path, run_id: str, timeout_s: float = 240.0) -> subprocess.CompletedProcess[str]:
    proc = subprocess.run(
        fleet_cmd("run", str(cfg), "--run-id", run_id, "--no-progress"),
        capture_output=True,
        text=True,
        timeout=timeout_s,
        cwd=ROOT,
    )
    assert processes_of(run_id, cfg) == [], f"processes left behind by {run_id}"
    return proc


def body_corners(x: float, y: float, th: float, length_m: float = 0.511, width_m: float = 0.4) -> np.ndarray:
    hl, hw = length_m / 2, width_m / 2
    local = np.array([[hl, hw], [hl, -hw], [-hl, hw], [-hl, -hw], [hl, 0], [-hl, 0], [0, hw], [0, -hw]])
    c, s = np.cos(th), np.sin(th)
    return np.column_stack([x + c * local[:, 0] - s * local[:, 1], y + s * local[:, 0] + c * local[:, 1]])


SHARED_SEED = 3
SHARED_TICKS = 80


@pytest.fixture(scope="module")
def shared_run(tmp_path_factory):
    """One 8 s fleet run that the read-only checks below share: (process, config, log path)."""
    tmp = tmp_path_factory.mktemp("shared")
    cfg = write_config(tmp, seed=SHARED_SEED, duration_s=SHARED_TICKS / 10)
    proc = run_fleet(cfg, "it-shared")
    assert proc.returncode == 0, proc.stderr
    return proc, cfg, tmp / "logs" / "it-shared.mcap"


def test_fleet_run_writes_a_complete_log(shared_run):
    proc, _cfg, log = shared_run
    assert "wire digest" in proc.stdout and "real-time factor" in proc.stdout
    report = LogReport()
    messages = list(iter_log(log, report))
    assert not report.truncated
    assert {"fleet.config", "fleet.run"} <= set(report.metadata)
    ticks = SHARED_TICKS
    by_channel: dict[str, list[tuple[bytes, int]]] = {}
    for channel, payload, t_ns in messages:
        by_channel.setdefault(channel, []).append((payload, t_ns))
    for rid in ("r1", "r2"):
        for leaf in ("sense", "cmd", "share", "cloud"):
            assert f"robot/{rid}/{leaf}" in by_channel, f"no robot/{rid}/{leaf} channel"
        cmd_ticks = [wire.decode(pb.Command, p).tick for p, _ in by_channel[f"robot/{rid}/cmd"]]
        assert cmd_ticks == list(range(ticks)), f"{rid}: one cmd per tick"
        # log time is sim time: tick k at k * dt
        assert [t for _, t in by_channel[f"robot/{rid}/cmd"]] == [k * 100_000_000 for k in range(ticks)]
    truths = [wire.decode(pb.Truth, p) for p, _ in by_channel["truth"]]
    assert len(truths) == ticks
    grid = load_map(A1).grid
    first = {b.id: (b.pose.x_m, b.pose.y_m) for b in truths[0].robots}
    last = {b.id: (b.pose.x_m, b.pose.y_m) for b in truths[-1].robots}
    for rid in ("r1", "r2"):
        moved = np.hypot(last[rid][0] - first[rid][0], last[rid][1] - first[rid][1])
        assert moved > 0.3, f"{rid} moved only {moved:.2f} m in 8 s"
    for t in truths:
        for b in t.robots:
            corners = body_corners(b.pose.x_m, b.pose.y_m, b.pose.theta_rad)
            assert grid.is_free_xy(corners[:, 0], corners[:, 1]).all(), (
                f"{b.id} inside a wall at tick {t.tick}"
            )
        assert t.target_present and grid.is_free_xy(t.target.x_m, t.target.y_m)
    assert all(b.missed_commands == 0 for b in truths[-1].robots)


def test_chunks_close_every_sim_second(shared_run):
    from mcap.records import Chunk
    from mcap.stream_reader import StreamReader

    with open(shared_run[2], "rb") as f:
        chunks = [r for r in StreamReader(f, emit_chunks=True).records if isinstance(r, Chunk)]
    assert len(chunks) >= SHARED_TICKS // 10
    assert all(c.message_end_time - c.message_start_time < 1_000_000_000 for c in chunks)


def test_same_seed_same_digest_through_another_router_other_seed_differs(shared_run, tmp_path):
    """The same seed gives the same digest, also through ``--connect`` to an existing router and with
    every process started afresh by subprocess instead of forked from the run's fork server
    (``FLEET_FORK_SERVER=off``, fleet/tools/run/spawner.py); another seed gives another."""
    from fleet.bus import EmbeddedRouter

    proc0, _cfg, log0 = shared_run
    digest0 = summarize(log0, ["r1", "r2"]).digest
    assert f"wire digest      {digest0}" in proc0.stdout
    same = tmp_path / "same"
    same.mkdir()
    cfg = write_config(same, seed=SHARED_SEED, duration_s=SHARED_TICKS / 10)
    with EmbeddedRouter() as router:
        proc = subprocess.run(
            fleet_cmd(
                "run", str(cfg), "--run-id", "it-connect", "--no-progress", "--connect", router.endpoint
            ),
            capture_output=True,
            text=True,
            timeout=240,
            cwd=ROOT,
            env={**os.environ, "FLEET_FORK_SERVER": "off"},
        )
    assert proc.returncode == 0, proc.stderr
    assert processes_of("it-connect", cfg) == []
    assert summarize(same / "logs" / "it-connect.mcap", ["r1", "r2"]).digest == digest0
    other = tmp_path / "other"
    other.mkdir()
    proc = run_fleet(write_config(other, seed=SHARED_SEED + 1, duration_s=SHARED_TICKS / 10), "it-other")
    assert proc.returncode == 0, proc.stderr
    assert summarize(other / "logs" / "it-other.mcap", ["r1", "r2"]).digest != digest0


def test_killed_controller_is_reported_and_nothing_is_left(tmp_path):
    cfg = write_config(tmp_path, duration_s=600.0)
    run_id = "it-kill"
    proc = subprocess.Popen(
        fleet_cmd("run", str(cfg), "--run-id", run_id, "--no-progress"),
        stdout=subprocess.DEVNULL,
        stderr=subprocess.PIPE,
        text=True,
        cwd=ROOT,
    )
    lines: list[tuple[float, str]] = []

    def read_stderr() -> None:
        assert proc.stderr is not None
        for line in proc.stderr:
            lines.append((time.monotonic(), line))

    reader = threading.Thread(target=read_stderr, daemon=True)
    reader.start()
    log = tmp_path / "logs" / run_id / "simserver.log"
    mcap = tmp_path / "logs" / f"{run_id}.mcap"
    deadline = time.monotonic() + 120
    victim = None
    while time.monotonic() < deadline:  # wait until the log's closed chunks hold more than 10 commands
        if log.exists() and "fleet up" in log.read_text() and len(r1_commands(mcap)) > 10:
            victim = next(
                (
                    pid
                    for pid in processes_of(run_id, cfg)
                    if b"--robot\0r1" in Path(f"/proc/{pid}/cmdline").read_bytes()
                ),
                None,
            )
            if victim:
                break
        time.sleep(0.2)
    assert victim, "the run never got going"
    os.kill(victim, signal.SIGKILL)
    killed_at = time.monotonic()
    code = proc.wait(timeout=60)
    reader.join(5)
    assert proc.stderr is not None
    proc.stderr.close()
    assert code != 0
    reported = [t for t, line in lines if "controller r1 died" in line and "SIGKILL" in line]
    assert reported, "".join(line for _, line in lines)
    assert reported[0] - killed_at < 2.0
    assert processes_of(run_id, cfg) == []
    cmds = r1_commands(mcap)
    assert len(cmds) > 10 and cmds == list(range(len(cmds)))


def r1_commands(mcap: Path) -> list[int]:
    """The ticks of r1's commands in a run's log, as far as it is written (none before its header is)."""
    try:
        messages = list(iter_log(mcap, LogReport()))
    except (FileNotFoundError, NotMcapError):
        return []
    return [wire.decode(pb.Command, p).tick for ch, p, _ in messages if ch == "robot/r1/cmd"]


BAD_CONFIGS = {
    "unknown_key": (
        "robots:\n  - {id: r1, strat: {x_m: 1, y_m: 1}}\n",
        "robots[0].strat",
        "did you mean 'start'",
    ),
    "wrong_type": (
        "robots: [{id: r1}]\ncontroller: {particles: lots}\n",
        "controller.particles",
        "write an integer",
    ),
    "missing_map": (None, "map.path", "does not exist"),
    "start_in_wall": (
        "robots: [{id: r1, start: {x_m: 0.05, y_m: 5.0}}]\n",
        "robots[0].start",
        "inside a wall",
    ),
}


def _write_bad(tmp_path: Path, case: str) -> Path:
    body = BAD_CONFIGS[case][0]
    path = tmp_path / f"{case}.yaml"
    if body is None:
        path.write_text(
            f"map: {{path: {tmp_path / 'missing.yaml'}}}\nrobots: [{{id: r1}}]\nlogging: {{dir: {tmp_path / 'logs'}}}\n"
        )
    else:
        path.write_text(f"map: {{path: {A1}}}\nlogging: {{dir: {tmp_path / 'logs'}}}\n" + body)
    return path


def _one_line(stderr: str, path: Path, case: str) -> None:
    _body, field, fix = BAD_CONFIGS[case]
    err = stderr.strip().splitlines()
    assert len(err) == 1, stderr
    assert err[0].startswith(f"{path}: {field}: ") and fix in err[0]


def test_a_bad_config_exits_2_with_one_line_and_starts_no_process(tmp_path):
    """As a user meets it: ``fleet run`` in a process of its own; nothing starts, nothing is written."""
    path = _write_bad(tmp_path, "unknown_key")
    proc = run_fleet(path, "it-bad", timeout_s=60)
    assert proc.returncode == 2
    _one_line(proc.stderr, path, "unknown_key")
    assert not (tmp_path / "logs").exists(), "a process started or wrote logs"


@pytest.mark.parametrize("case", sorted(BAD_CONFIGS))
def test_each_bad_config_is_one_line_and_exit_2(tmp_path, case, capsys):
    """The same path in this process: the CLI returns 2 before the launcher starts anything."""
    from fleet.tools.cli import main

    path = _write_bad(tmp_path, case)
    assert main(["run", str(path), "--no-progress"]) == 2
    _one_line(capsys.readouterr().err, path, case)
    assert not (tmp_path / "logs").exists(), "a process started or wrote logs"


def test_the_summary_stored_by_the_recorder_is_the_log_read_back(shared_run):
    _proc, _cfg, log = shared_run
    stored = read_summary(log, ["r1", "r2"])
    assert stored == summarize(log, ["r1", "r2"])
    assert stored.ticks == SHARED_TICKS
    every = {"recorder": 0, "simserver": 0, "controller r1": 0, "controller r2": 0}
    assert stored.dropped == every and stored.malformed == every


def test_the_launcher_prints_the_stored_summary_without_numpy_or_the_log_reader(tmp_path):
    """``fleet run`` reads the summary the recorder stored through fleet.tools.formats.runmeta: its
    launcher loads neither numpy nor the wire code nor mcaplog, a tenth of a CPU-second of every run."""
    cfg = write_config(tmp_path, duration_s=0.3)
    heavy = ("numpy", "numba", "fleet.wire", "fleet.tools.formats.mcaplog")
    code = (
        "import sys\nfrom fleet.tools.cli import main\n"
        f"code = main(['run', {str(cfg)!r}, '--no-progress', '--run-id', 'it-light'])\n"
        f"print(code, *[m for m in {heavy!r} if m in sys.modules])\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=ROOT, timeout=240)
    assert "wire digest" in out.stdout, out.stdout + out.stderr
    assert out.stdout.splitlines()[-1] == "0", out.stdout + out.stderr
    assert processes_of("it-light", cfg) == []


@pytest.mark.parametrize(
    ("endpoint", "says"),
    [("tcp/127.0.0.1:1", "no zenoh router answers there"), ("notanendpoint", "not a zenoh endpoint")],
)
def test_an_unreachable_or_malformed_connect_is_one_line_and_exit_2(tmp_path, capsys, endpoint, says):
    from fleet.tools.cli import main

    cfg = write_config(tmp_path, duration_s=1.0)
    assert main(["run", str(cfg), "--no-progress", "--connect", endpoint]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith(f"--connect {endpoint}: ") and says in err[0]
    assert not (tmp_path / "logs").exists()


def test_a_run_id_already_live_on_the_router_is_refused(tmp_path, capsys):
    """A second fleet under a live run id would cross-talk with the first: it exits 2, starting nothing."""
    from fleet.bus import EmbeddedRouter, ZenohBus
    from fleet.keys import Keys
    from fleet.tools.cli import main

    cfg = write_config(tmp_path, duration_s=1.0)
    with EmbeddedRouter() as router, ZenohBus(router.endpoint) as other:
        other.declare_alive(Keys("it-twice").alive("controller", "r1"))  # the first fleet's controller
        assert Keys("it-twice").alive("controller", "r1") in other.alive_now(Keys("it-twice").alive_all())
        code = main(["run", str(cfg), "--no-progress", "--run-id", "it-twice", "--connect", router.endpoint])
    assert code == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "already live" in err[0] and "controller/r1" in err[0]
    assert not (tmp_path / "logs").exists()
