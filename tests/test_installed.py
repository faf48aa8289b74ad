"""The package as a new user installs it: a wheel, installed (not editable) into a fresh venv, used from
an empty folder with nothing of the checkout in reach.

The wheel is built by uv (the dev extra's) from a copy of the source tree without build isolation (the
dev extra's setuptools), and installed with ``--no-deps`` into a venv that finds the other dependencies
in this environment's site-packages through a ``.pth`` file (an install of them is what a release's
users do and takes minutes; what this test is about is what the wheel carries). uv does both in a
fifth of the CPU pip takes. Then, in an empty folder and without ``PYTHONPATH``: ``fleet --version``,
``fleet examples ex``, a 10 s run of the demo with one robot on the cold numba cache of a fresh
install and a second one on the cache it filled, and every ``fleet bench`` mode with short options;
all exit 0.

A fleet started on an empty numba cache compiles before its first tick, not during it: every process
warms up (compiles its kernels) before it declares its liveliness token, so the simulator's lockstep
never waits out a command timeout, here 2 s (compiling the brain takes longer). The cold run says that
it compiles, before tick 0, and how many kernels (``fleet.compiling``: numba's compile events, not a
guess), misses no command and shows no TqdmWarning; the warm one says nothing of compiling and gives
the same wire digest.
"""

from __future__ import annotations

import os
import re
import shutil
import subprocess
import sys
import sysconfig
import tomllib
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
pytestmark = [pytest.mark.integration, pytest.mark.own_fork_server]  # a user's install: no standing one

NOT_SOURCE = shutil.ignore_patterns(
    ".git", ".venv", "logs", "build", "*.egg-info", "__pycache__", ".*_cache", "reports", ".hypothesis"
)


def run(
    argv: list[str], cwd: Path, env: dict[str, str], timeout: float = 600
) -> subprocess.CompletedProcess[str]:
    proc = subprocess.run(argv, cwd=cwd, env=env, capture_output=True, text=True, timeout=timeout)
    assert proc.returncode == 0, (
        f"{' '.join(argv)}: exit {proc.returncode}\n{proc.stdout[-2000:]}\n{proc.stderr[-4000:]}"
    )
    return proc


@pytest.fixture(scope="module")
def venv(tmp_path_factory: pytest.TempPathFactory) -> Path:
    tmp = tmp_path_factory.mktemp("installed")
    src = tmp / "src"
    shutil.copytree(ROOT, src, symlinks=True, ignore=NOT_SOURCE)
    env = {k: v for k, v in os.environ.items() if k != "PYTHONPATH"}
    wheels = tmp / "wheels"
    uv = str(Path(sys.executable).with_name("uv"))
    build = [uv, "build", "--wheel", "--no-build-isolation", "--offline", "-q", "--python", sys.executable]
    run([*build, "--out-dir", str(wheels), str(src)], tmp, env)
    (wheel,) = wheels.glob("searchfleet-*.whl")
    venv = tmp / "venv"
    run([sys.executable, "-m", "venv", "--without-pip", str(venv)], tmp, env)
    python = venv / "bin" / "python"
    purelib = run([str(python), "-c", "import sysconfig; print(sysconfig.get_paths()['purelib'])"], tmp, env)
    here = dict.fromkeys([sysconfig.get_paths()["purelib"], sysconfig.get_paths()["platlib"]])
    (Path(purelib.stdout.strip()) / "dependencies.pth").write_text("\n".join(here) + "\n")
    install = [uv, "pip", "install", "-q", "--python", str(python), "--no-deps", "--no-index", "--offline"]
    run([*install, str(wheel)], tmp, env)
    return venv


def summary_of(stdout: str) -> tuple[str, str]:
    """The run's missed commands and wire digest, as its summary prints them."""
    missed = re.search(r"missed commands\s+(\d+)", stdout)
    digest = re.search(r"wire digest\s+([0-9a-f]{64})", stdout)
    assert missed and digest, stdout
    return missed.group(1), digest.group(1)


def test_the_installed_package_runs_from_an_empty_folder(venv: Path, tmp_path: Path) -> None:
    env = {k: v for k, v in os.environ.items() if k != "PYTHONPATH"}
    env["PATH"] = f"{venv / 'bin'}{os.pathsep}{env.get('PATH', '')}"
    fleet = str(venv / "bin" / "fleet")
    where = run([str(venv / "bin" / "python"), "-c", "import fleet; print(fleet.__file__)"], tmp_path, env)
    assert Path(where.stdout.strip()).is_relative_to(venv), where.stdout  # the wheel's, not the checkout's

    version = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]["version"]
    assert run([fleet, "--version"], tmp_path, env).stdout == f"searchfleet {version}\n"
    run([fleet, "examples", "ex"], tmp_path, env)
    assert (tmp_path / "ex" / "configs" / "maps" / "a1_figure8.png").is_file()
    assert (tmp_path / "ex" / "experiments" / "b2.yaml").is_file()

    # a fresh install's numba cache is cold: the kernels compile before tick 0, not during it, so even
    # with a 2 s command timeout (compiling the brain takes longer) no command is missed
    demo_10s = ["run", "ex/configs/demo.yaml", "--set", "sim.duration_s=10", "--set", "sim.cmd_timeout_s=2"]
    demo_10s += ["--set", "sim.team_size=1"]  # one controller and the simulator compile side by side
    cold = run([fleet, *demo_10s, "--run-id", "cold"], tmp_path, env, 900)
    assert "TqdmWarning" not in cold.stderr, cold.stderr[-3000:]
    # beside the bar, before tick 0 (the bar still at 0.0 sim s), then one line with the count
    assert re.search(r"0\.0/10\.0 sim s \[[^\]\n]*compiling kernels \(first run only\)", cold.stderr), (
        cold.stderr
    )
    done = re.findall(r"launcher: compiled (\d+) kernels in 2 processes", cold.stderr)
    assert len(done) == 1 and int(done[0]) > 0, cold.stderr
    logs = sorted((tmp_path / "logs" / "cold").glob("*.log"))
    assert [p.name for p in logs] == [
        "controller-r1.log",
        "recorder.log",
        "simserver.log",
    ]
    for log in logs:
        if log.name != "recorder.log":  # the recorder compiles nothing before tick 0
            assert "compiling kernels (first run only)" in log.read_text(), log
    warm = run([fleet, *demo_10s, "--run-id", "warm", "--no-progress"], tmp_path, env, 900)
    assert "compil" not in warm.stderr, warm.stderr  # the cache the cold run filled
    missed, digest = summary_of(cold.stdout)
    assert missed == "0", cold.stdout
    assert summary_of(warm.stdout) == (missed, digest), warm.stdout

    sim = run([fleet, "bench", "sim", "--seconds", "1", "--robots", "1"], tmp_path, env)
    assert "b2_tasc" in sim.stdout
    controller = run(
        [fleet, "bench", "controller", "--robots", "1", "--particles", "1000", "--reps", "10"], tmp_path, env
    )
    assert "b2_tasc" in controller.stdout
    whole = run([fleet, "bench", "fleet", "--robots", "1", "--ticks", "20"], tmp_path, env)
    assert '"robots": 1' in whole.stdout
    assert sorted(p.name for p in tmp_path.iterdir()) == ["ex", "logs"]  # the benchmarks wrote nothing here
