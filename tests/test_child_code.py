"""Every process of a run runs the launcher's own code, whatever folder the run is started in.

``python -m controller`` would import a ``controller`` package from the working directory first (a
second checkout, a worktree): the launcher starts its children with ``-P`` and its own code first on
PYTHONPATH (fleet.proc.python_module, child_env). Here the working directory holds a ``controller``
and a ``simserver`` that exit 9 at once; the run must not notice them.
"""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

from fleet.proc import CODE_ROOT, EXIT_OK, child_env, python_module

ROOT = Path(__file__).resolve().parents[1]
DEMO = ROOT / "configs" / "demo.yaml"


def test_child_env_puts_this_code_first_once():
    env = child_env({"PYTHONPATH": f"/elsewhere:{CODE_ROOT}", "HOME": "/h"})
    assert env["PYTHONPATH"] == f"{CODE_ROOT}:/elsewhere" and env["HOME"] == "/h"
    assert child_env({})["PYTHONPATH"] == CODE_ROOT
    assert python_module("controller", "py") == ["py", "-P", "-m", "controller"]


def test_child_env_gives_blas_one_thread_unless_told():
    assert child_env({})["OPENBLAS_NUM_THREADS"] == "1"
    assert child_env({"OPENBLAS_NUM_THREADS": "4"})["OPENBLAS_NUM_THREADS"] == "4"


@pytest.mark.integration
def test_a_run_in_a_folder_with_other_packages_runs_its_own(tmp_path):
    for pkg in ("controller", "simserver"):
        (tmp_path / pkg).mkdir()
        (tmp_path / pkg / "__init__.py").write_text("")
        (tmp_path / pkg / "__main__.py").write_text("raise SystemExit(9)\n")
    logs = tmp_path / "logs"
    proc = subprocess.run(
        [
            sys.executable,
            "-m",
            "fleet.tools",
            "run",
            str(DEMO),
            "--no-progress",
            "--set",
            "sim.duration_s=2",
            "--set",
            f"logging.dir={json.dumps(str(logs))}",
        ],
        capture_output=True,
        text=True,
        timeout=300,
        cwd=tmp_path,
        env=child_env({"PATH": "/usr/bin:/bin"}),
    )
    assert proc.returncode == EXIT_OK, proc.stderr
    assert "ticks            20" in proc.stdout
