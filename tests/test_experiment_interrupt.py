"""SIGKILL of ``fleet experiment`` leaves no process behind: its trial pool and its fleet notice their
parent is gone and stop within seconds (each launcher watches the process that started it). Ctrl-C
stops two pools side by side, each process on its own, and ``--resume`` runs the broken trials again."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
DEMO = ROOT / "configs" / "demo.yaml"

# it looks for processes below the experiment: its runs start their own fork servers
pytestmark = [pytest.mark.integration, pytest.mark.own_fork_server]


def descendants(pid: int) -> set[int]:
    """Every live process below ``pid`` (children, their children, ...), from /proc."""
    parent_of: dict[int, int] = {}
    for entry in Path("/proc").iterdir():
        if entry.name.isdigit():
            try:
                fields = (entry / "stat").read_text().rsplit(")", 1)[1].split()
            except OSError:
                continue
            if fields[0] != "Z":
                parent_of[int(entry.name)] = int(fields[1])
    found: set[int] = set()
    frontier = {pid}
    while frontier:
        frontier = {p for p, pp in parent_of.items() if pp in frontier} - found
        found |= frontier
    return found


def alive(pids: set[int]) -> set[int]:
    out = set()
    for pid in pids:
        try:
            state = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
        except OSError:
            continue
        if state != "Z":
            out.add(pid)
    return out


def long_experiment(folder: Path) -> Path:
    """Two 600 s trials (one a condition), far longer than any test waits, on the wall clock: while the
    test waits their fleets tick ten times a second instead of as fast as the machine goes."""
    exp = folder / "long.yaml"
    exp.write_text(
        f"name: long\nbase: {DEMO}\n"
        "set: {sim.duration_s: 600, sim.mode: realtime, controller.particles: 300}\n"
        "conditions:\n  comms.mode: [none, pose]\ntrials: 1\nstop: duration\nmetrics: [first_seen_s]\n"
    )
    return exp


def wait_for_fleets(pid: int, pools: int) -> set[int]:
    """The processes below ``pid`` once the trials' fleets are up (``pools`` pools, each with a
    simulator, two controllers and a recorder) and well into their trials."""
    below: set[int] = set()
    deadline = time.monotonic() + 240
    while time.monotonic() < deadline and len(below) < 5 * pools:
        time.sleep(0.5)
        below = descendants(pid)
    assert len(below) >= 5 * pools, f"the experiment's fleets did not come up: {len(below)} processes"
    time.sleep(2.0)
    return descendants(pid)


# The experiment as a shell in a terminal starts it, with SIGINT's default action. Started from a
# background job (``make test &``), the suite and every process it starts inherit SIGINT ignored, and a
# Python started so never raises KeyboardInterrupt: this re-arms the default, which ``exec`` keeps.
AS_FROM_A_TERMINAL = (
    sys.executable,
    "-c",
    "import os, signal, sys; signal.signal(signal.SIGINT, signal.SIG_DFL); os.execv(sys.argv[1], sys.argv[1:])",
)


def evidence(stderr: str | bytes | None, out: Path) -> str:
    """What the experiment said and recorded, for a failure's message."""
    said = stderr.decode(errors="replace") if isinstance(stderr, bytes) else (stderr or "")
    rows = (out / "trials.jsonl").read_text() if (out / "trials.jsonl").exists() else "(no trials.jsonl)"
    return f"stderr:\n{said[-3000:]}\ntrials.jsonl:\n{rows[-3000:]}"


def test_sigkill_of_an_experiment_leaves_no_process(tmp_path):
    exp = long_experiment(tmp_path)
    proc = subprocess.Popen(
        [
            sys.executable,
            "-m",
            "fleet",
            "experiment",
            str(exp),
            "--out",
            str(tmp_path / "out"),
            "--workers",
            "1",
            "--no-progress",
        ],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
        cwd=ROOT,
        start_new_session=True,
    )
    below: set[int] = set()
    try:
        below = wait_for_fleets(proc.pid, pools=1)
        os.kill(proc.pid, signal.SIGKILL)
        proc.wait()
        deadline = time.monotonic() + 6.0
        while time.monotonic() < deadline and alive(below):
            time.sleep(0.2)
        assert not alive(below), (
            f"{len(alive(below))} of {len(below)} processes outlived the experiment by 6 s"
        )
    finally:
        for pid in alive(descendants(proc.pid) | below):
            os.kill(pid, signal.SIGKILL)


def test_ctrl_c_stops_every_process_without_a_kill_and_resume_runs_the_broken_trials_again(tmp_path):
    exp = long_experiment(tmp_path)
    out = tmp_path / "out"
    argv = [sys.executable, "-m", "fleet", "experiment", str(exp), "--out", str(out), "--no-progress"]
    proc = subprocess.Popen(
        [*AS_FROM_A_TERMINAL, *argv, "--workers", "2"],
        stderr=subprocess.PIPE,
        text=True,
        cwd=ROOT,
        start_new_session=True,
    )
    below: set[int] = set()
    try:
        below = wait_for_fleets(proc.pid, pools=2)
        t0 = time.monotonic()
        os.kill(proc.pid, signal.SIGINT)
        try:
            _out, err = proc.communicate(timeout=60)
        except subprocess.TimeoutExpired as exc:
            raise AssertionError(f"still running 60 s after Ctrl-C: {evidence(exc.stderr, out)}") from exc
        took_s = time.monotonic() - t0
        assert proc.returncode == 130, evidence(err, out)
        # every process stopped on its own: none had to be signalled again or killed (the pools and the
        # launchers say so on stderr); the seconds it took depend on the machine's load, and are only shown
        assert "still running" not in err and "killed it" not in err, f"after {took_s:.1f} s: {err}"
        assert not alive(below)
        results = out / "trials.jsonl"
        assert not results.exists() or results.read_text().strip() == ""  # both trials broken: none recorded
        again = subprocess.Popen(
            [*argv, "--resume"], stderr=subprocess.PIPE, text=True, cwd=ROOT, start_new_session=True
        )
        assert again.stderr is not None
        first = again.stderr.readline()
        below |= descendants(again.pid)
        os.kill(again.pid, signal.SIGKILL)
        again.communicate(timeout=30)
        assert "2 to run (0 already in" in first, first
    finally:
        for pid in alive(descendants(proc.pid) | below):
            os.kill(pid, signal.SIGKILL)
        if proc.poll() is None:  # a failed test leaves nothing running, and no pipe open, for the next
            proc.kill()
        proc.communicate()
