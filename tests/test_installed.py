"""The package as a new user installs it: a wheel, installed (not editable) into a fresh venv, used from
an empty folder with nothing of the checkout in reach.

The wheel is built from a copy of the source tree without build isolation (the setuptools of the dev
extra), and installed with ``--no-deps`` into a venv that finds the other dependencies in this
environment's site-packages through a ``.pth`` file (pip's own install of them is what a release's
users do and takes minutes; what this test is about is what the wheel carries). Then, in an empty
folder and without ``PYTHONPATH``: ``fleet --version``, ``fleet examples ex``, a 30 s run of the demo
(on the cold numba cache of a fresh install: it says it compiles, and no TqdmWarning), and every
``fleet bench`` mode with short options; all exit 0.
"""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
import sysconfig
import tomllib
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
pytestmark = pytest.mark.integration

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
    run(
        [
            sys.executable,
            "-m",
            "pip",
            "wheel",
            "--no-deps",
            "--no-build-isolation",
            "-q",
            "-w",
            str(wheels),
            str(src),
        ],
        tmp,
        env,
    )
    (wheel,) = wheels.glob("searchfleet-*.whl")
    venv = tmp / "venv"
    run([sys.executable, "-m", "venv", "--without-pip", str(venv)], tmp, env)
    python = venv / "bin" / "python"
    purelib = run([str(python), "-c", "import sysconfig; print(sysconfig.get_paths()['purelib'])"], tmp, env)
    here = dict.fromkeys([sysconfig.get_paths()["purelib"], sysconfig.get_paths()["platlib"]])
    (Path(purelib.stdout.strip()) / "dependencies.pth").write_text("\n".join(here) + "\n")
    run(
        [
            str(python),
            "-m",
            "pip",
            "install",
            "-q",
            "--no-deps",
            "--no-index",
            "--ignore-installed",
            str(wheel),
        ],
        tmp,
        env,
    )
    return venv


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

    demo = run([fleet, "run", "ex/configs/demo.yaml", "--set", "sim.duration_s=30"], tmp_path, env, 900)
    assert "TqdmWarning" not in demo.stderr, demo.stderr[-3000:]
    assert "compiling kernels (first run only)" in demo.stderr  # a fresh install's cache is cold
    assert "wire digest" in demo.stdout and (tmp_path / "logs").is_dir()

    sim = run([fleet, "bench", "sim", "--seconds", "1", "--robots", "1"], tmp_path, env)
    assert "b2_tasc" in sim.stdout
    controller = run(
        [fleet, "bench", "controller", "--robots", "1", "--particles", "1000", "--reps", "10"], tmp_path, env
    )
    assert "b2_tasc" in controller.stdout
    whole = run([fleet, "bench", "fleet", "--robots", "1", "--ticks", "20"], tmp_path, env)
    assert '"robots": 1' in whole.stdout
    assert sorted(p.name for p in tmp_path.iterdir()) == ["ex", "logs"]  # the benchmarks wrote nothing here
