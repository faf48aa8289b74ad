"""The run's fork server (fleet/tools/run/spawner.py): a child forked from it is the process
``python -P -m MODULE ARGS`` would have started, seen from outside as from inside.

A real server process imports the controller's modules, then forks ``controller --robot r1 --pool``:
its credentials pipe at the descriptor number its environment names (it blocks reading it, so the test
looks at it meanwhile), its own command line and environment in ``/proc``, its own session, stdin
``/dev/null``, its output in its log, and the server as its parent; its exit code and CPU time come
back when it ends. A child killed by a signal reports the signal; a command the server does not serve
is refused, and ``Child.start`` then starts it with subprocess.

Each of these runs twice: against a run's server the launcher starts itself, and against one a standing
server (``--listen``) forks for it. A standing server serves only a launcher whose start-up environment
is its own; another is told why, and starts its own.
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from collections.abc import Iterator
from pathlib import Path
from typing import IO

import pytest

from fleet.proc import child_env, python_module, run_env
from fleet.security import ENV_VAR, FD_PREFIX
from fleet.tools.run.children import Child
from fleet.tools.run.spawner import SWITCH, ForkServer, SpawnError, served_module
from fleet.tools.run.standing import start_standing

ROOT = Path(__file__).resolve().parents[1]
DEMO = ROOT / "configs" / "demo.yaml"
CREDENTIALS = json.dumps({"user": "controller-r1", "password": "not-a-secret"})


def stat_of(pid: int) -> list[str]:
    return Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()


def stdio(null: IO[bytes], log: IO[bytes]) -> tuple[int, int, int]:
    """``null`` (/dev/null) in, ``log`` out (the server has its own copies once they are sent)."""
    return null.fileno(), log.fileno(), log.fileno()


def proc_strings(pid: int, name: str) -> list[bytes]:
    """``/proc/PID/cmdline`` or ``environ`` as its NUL-separated strings (the padding dropped)."""
    return Path(f"/proc/{pid}/{name}").read_bytes().rstrip(b"\0").split(b"\0")


def inode_at(pid: int, fd: int) -> int | None:
    try:
        return os.stat(f"/proc/{pid}/fd/{fd}").st_ino
    except OSError:
        return None


def wait_until(what, timeout_s: float = 60.0):  # type: ignore[no-untyped-def]
    deadline = time.monotonic() + timeout_s
    while not (value := what()):
        assert time.monotonic() < deadline, "timed out"
        time.sleep(0.02)
    return value


@pytest.fixture
def null():  # type: ignore[no-untyped-def]
    with open(os.devnull, "rb") as f:
        yield f


def launcher_env() -> dict[str, str]:
    """What a launcher gives its run's processes here, with no standing server named."""
    return run_env({k: v for k, v in os.environ.items() if k != SWITCH})


@pytest.fixture(scope="module")
def standing(tmp_path_factory: pytest.TempPathFactory) -> Iterator[Path]:
    path = tmp_path_factory.mktemp("standing") / "forks.sock"
    proc = start_standing(path, environ=launcher_env())
    assert path.is_socket()
    yield path
    assert proc.stdin is not None
    proc.stdin.close()
    assert proc.wait(10) == 0  # EOF on its stdin: it leaves, and takes its socket with it
    assert not path.exists()


@pytest.fixture(params=["own", "standing"])
def server(request: pytest.FixtureRequest) -> Iterator[ForkServer]:
    env = launcher_env()
    if request.param == "standing":
        env[SWITCH] = str(request.getfixturevalue("standing"))
    forks = ForkServer(["controller"], env, "spawn-test", DEMO)
    forks.start()
    assert forks.note is None and forks.pid is not None
    assert (forks.proc is None) == (request.param == "standing")  # forked by the standing one, or started
    yield forks
    forks.close()


def test_the_commands_it_serves_are_the_heavy_children_started_as_python_modules():
    py = sys.executable
    assert served_module([*python_module("controller", py), "--robot", "r1"]) == "controller"
    assert served_module(python_module("simserver", py)) == "simserver"
    assert served_module(python_module("fleet.tools.taps.recorder", py)) == "fleet.tools.taps.recorder"
    assert served_module(python_module("fleet.tools.taps.bridge", py)) is None
    assert served_module([py, "-m", "controller"]) is None  # not the launcher's -P form


def test_a_forked_child_is_the_process_python_would_have_started(
    server: ForkServer, null: IO[bytes], tmp_path: Path
):
    read_fd, write_fd = os.pipe()
    at = read_fd  # at the same number in the child (as subprocess's pass_fds), not where the server got it
    env = {**child_env(os.environ), ENV_VAR: f"{FD_PREFIX}{at}"}
    argv = [*python_module("controller"), "--robot", "r1", "--pool", "--log-level", "INFO"]
    log = tmp_path / "controller.log"
    with open(log, "wb") as out:
        child = server.spawn(argv, env, stdio(null, out), [read_fd])
    os.close(read_fd)
    try:
        # it reads its identity first thing: blocked on the pipe, with everything in place (its
        # environment is the last thing it sets before that)
        expected = sorted(os.fsencode(f"{k}={v}") for k, v in env.items())
        wait_until(lambda: sorted(proc_strings(child.pid, "environ")) == expected)
        assert proc_strings(child.pid, "cmdline") == [os.fsencode(a) for a in argv]
        assert inode_at(child.pid, at) == os.fstat(write_fd).st_ino
        assert stat_of(child.pid)[1] == str(server.pid)  # ppid
        assert int(stat_of(child.pid)[3]) == child.pid  # its own session
        assert os.readlink(f"/proc/{child.pid}/fd/0") == os.devnull
        assert os.readlink(f"/proc/{child.pid}/fd/1") == os.readlink(f"/proc/{child.pid}/fd/2") == str(log)
        assert child.poll() is None
    finally:
        os.write(write_fd, CREDENTIALS.encode())
        os.close(write_fd)
    assert child.wait(60.0) == 0  # a pooled controller with no trial on stdin (/dev/null) ends at once
    assert child.cpu_s is not None and child.cpu_s > 0
    assert server.idle()


def test_a_child_killed_by_a_signal_reports_it(server: ForkServer, null: IO[bytes], tmp_path: Path):
    read_fd, write_fd = os.pipe()
    env = {**child_env(os.environ), ENV_VAR: f"{FD_PREFIX}{read_fd}"}
    with open(tmp_path / "c.log", "wb") as out:
        child = server.spawn(
            [*python_module("controller"), "--robot", "r1", "--pool"], env, stdio(null, out), [read_fd]
        )
    os.close(read_fd)
    with pytest.raises(Exception, match=str(child.pid)):
        child.wait(0.2)  # blocked on its pipe: still running
    os.killpg(child.pid, signal.SIGKILL)
    assert child.wait(60.0) == -signal.SIGKILL
    os.close(write_fd)
    server.close()  # the server leaves at EOF; its own CPU time comes back, without its child's
    assert server.cpu_s is not None and child.cpu_s is not None


def test_a_standing_server_started_by_hand_serves_a_launcher_started_by_hand(tmp_path: Path):
    """``python -m fleet.tools.run.standing --listen PATH`` from a shell's environment: it starts itself
    again with the environment a launcher gives its run, so a launcher in that shell is served."""
    path = tmp_path / "by-hand.sock"
    env = {k: v for k, v in os.environ.items() if k not in (SWITCH, "PYTHONUNBUFFERED")}
    proc = subprocess.Popen(
        [sys.executable, "-m", "fleet.tools.run.standing", "--listen", str(path), "controller"],
        stdin=subprocess.PIPE,
        stdout=subprocess.PIPE,
        env=env,
    )
    try:
        assert proc.stdout is not None and proc.stdout.readline().startswith(b"listening")
        forks = ForkServer(["controller"], {**run_env(env), SWITCH: str(path)}, "by-hand", DEMO)
        forks.start()
        try:
            assert forks.note is None and forks.proc is None and forks.pid is not None
            pid = forks.pid
            wait_until(lambda: b"--run-id\0by-hand" in Path(f"/proc/{pid}/cmdline").read_bytes())  # its title
        finally:
            forks.close()
        assert forks.cpu_s is not None
    finally:
        assert proc.stdin is not None and proc.stdout is not None
        proc.stdin.close()
        proc.stdout.close()
        assert proc.wait(10) == 0


def test_a_standing_server_serves_only_a_launcher_of_its_own_startup_environment(standing: Path):
    """numba compiles for the CPU a process's environment names as it imports: a server imported for
    another one would hand its children the wrong kernels."""
    env = {**launcher_env(), SWITCH: str(standing), "NUMBA_CPU_NAME": "generic"}
    forks = ForkServer(["controller"], env, "refused", DEMO)
    forks.start()
    try:
        assert forks.note is not None and "environment differs in NUMBA_CPU_NAME" in forks.note, forks.note
        assert forks.proc is not None and forks.pid == forks.proc.pid  # its own, started with subprocess
    finally:
        forks.close()


def test_a_command_it_does_not_serve_is_refused_and_starts_with_subprocess(
    server: ForkServer, null: IO[bytes], tmp_path: Path
):
    bridge = [*python_module("fleet.tools.taps.bridge"), "--help"]
    with pytest.raises(SpawnError, match="does not start"), open(tmp_path / "b.log", "wb") as out:
        server.spawn(bridge, dict(os.environ), stdio(null, out))
    assert server.failure is None  # not a failure of the server: the launcher goes on forking
    child = Child("bridge/viewer", bridge, tmp_path / "bridge.log")
    child.start(child_env(os.environ), None, server)
    assert not hasattr(child.proc, "server")  # a subprocess.Popen
    assert wait_until(lambda: child.poll() is not None) and child.proc is not None
    assert child.proc.returncode == 0 and "usage:" in (tmp_path / "bridge.log").read_text()
    child.close()
