"""Seeded faults (config ``faults``): deterministic like everything else (paper section 6.3).

Real fleets over the launcher's router, 10 s of the demo world with fewer particles. A seeded stop of a
controller, healed to the undisturbed digest, is in tests/test_lockstep_faults.py.
"""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest
from procs import processes_of

from fleet.tools.formats.mcaplog import iter_log

ROOT = Path(__file__).resolve().parents[1]
DEMO = ROOT / "configs" / "demo.yaml"
SHORT = [
    "--set",
    "sim.duration_s=10",
    "--set",
    "controller.particles=500",
    "--set",
    "controller.force_subset=100",
]

pytestmark = pytest.mark.integration


def run(tmp_path: Path, run_id: str, *sets: str) -> tuple[subprocess.CompletedProcess[str], Path]:
    logs = tmp_path / run_id
    argv = [sys.executable, "-m", "fleet.tools", "run", str(DEMO), "--run-id", run_id, "--no-progress"]
    argv += [*SHORT, "--set", f"logging.dir={logs}", *sets]
    proc = subprocess.run(argv, capture_output=True, text=True, timeout=300, cwd=ROOT)
    assert processes_of(run_id, DEMO) == []
    return proc, logs / f"{run_id}.mcap"


def commands(log: Path) -> dict[str, list[bytes]]:
    out: dict[str, list[bytes]] = {}
    for channel, payload, _t in iter_log(log):
        if channel.endswith("/cmd"):
            out.setdefault(channel, []).append(payload)
    return out


def test_losing_every_share_in_pose_mode_is_no_coordination(tmp_path):
    """100 % share loss: the robots act exactly as uncoordinated ones, the same command on every tick."""
    lossy, log_a = run(tmp_path, "lossy", "--set", "comms.mode=pose", "--set", "faults.share_drop_prob=1.0")
    alone, log_b = run(tmp_path, "alone", "--set", "comms.mode=none")
    assert lossy.returncode == 0 and alone.returncode == 0, lossy.stderr + alone.stderr
    a, b = commands(log_a), commands(log_b)
    assert len(a["robot/r1/cmd"]) == 100 and a == b
