"""A fleet started on an empty numba cache compiles before its first tick, not during it.

Every process warms up (compiles its kernels) before it declares its liveliness token, so even on a
cold cache the simulator's lockstep never waits out a command timeout: the demo's world for 30 s of
sim time with a 2 s command timeout (compiling the brain takes longer), once with an empty
``NUMBA_CACHE_DIR`` and once with the cache that run filled, both with no missed command and the same
wire digest. The cold run says that it compiles, before tick 0, and how many kernels; the warm one
says nothing of compiling (``fleet.compiling``: numba's compile events, not a guess).
"""

from __future__ import annotations

import os
import re
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
A1 = ROOT / "configs" / "maps" / "a1_figure8.yaml"

pytestmark = pytest.mark.integration


def run(cfg: Path, run_id: str, cache: Path) -> tuple[int, str, str]:
    proc = subprocess.run(
        [sys.executable, "-m", "fleet.tools", "run", str(cfg), "--run-id", run_id, "--no-progress"],
        capture_output=True,
        text=True,
        timeout=300,
        cwd=ROOT,
        env={**os.environ, "NUMBA_CACHE_DIR": str(cache)},
    )
    assert proc.returncode == 0, proc.stderr[-3000:]
    missed = re.search(r"missed commands\s+(\d+)", proc.stdout)
    digest = re.search(r"wire digest\s+([0-9a-f]{64})", proc.stdout)
    assert missed and digest, proc.stdout
    return int(missed.group(1)), digest.group(1), proc.stderr


def test_a_cold_numba_cache_misses_no_command(tmp_path):
    cfg = tmp_path / "demo-30s.yaml"
    cfg.write_text(
        f"map: {{path: {A1}, cell_m: 0.15}}\n"
        "sim: {seed: 1, dt_s: 0.1, duration_s: 30, mode: lockstep, cmd_timeout_s: 2.0}\n"
        "robots:\n  - {id: r1, start: {x_m: 8.5, y_m: 1.1, theta_deg: 180}}\n"
        "  - {id: r2, start: {x_m: 11.5, y_m: 1.1, theta_deg: 0}}\n"
        "target: {behaviour: wander, speed_mps: 0.3, start: {x_m: 10.0, y_m: 10.9, theta_deg: 0}}\n"
        "comms: {mode: pose}\n"
        f"logging: {{dir: {tmp_path / 'logs'}}}\n"
    )
    cache = tmp_path / "numba-cache"
    cache.mkdir()
    cold = run(cfg, "cold", cache)
    assert any(cache.rglob("*.nbi")), "the run did not use the empty cache"
    warm = run(cfg, "warm", cache)
    assert cold[0] == 0, f"{cold[0]} commands missed on a cold cache"
    assert warm[:2] == cold[:2]
    said = cold[2].splitlines()
    assert "launcher: compiling kernels (first run only); tick 0 waits for them" in said, cold[2]
    done = [line for line in said if re.fullmatch(r"launcher: compiled \d+ kernels in 3 processes .*", line)]
    assert len(done) == 1 and int(done[0].split()[2]) > 0, cold[2]
    assert "compil" not in warm[2], warm[2]
    for log in (tmp_path / "logs" / "cold").glob("*.log"):
        if log.name != "recorder.log":  # the recorder compiles nothing before tick 0
            assert "compiling kernels (first run only)" in log.read_text(), log
