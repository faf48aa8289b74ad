"""Starts that survive load: no wall-clock timeout decides a run (``docs/wall-clock.md``).

Four fleets started at once beside a busy loop (21 runnable processes on a machine of two cores, while
every fleet process starts, connects and asks for the map; the loop ends once each simulator has its
whole fleet up) all exit 0 with the digest the same config gives alone: the map query is retried until
``sim.stall_abort_s``, the starts wait on liveliness, and lockstep makes the wire independent of the
timing.
"""

from __future__ import annotations

import re
import subprocess
import sys
from pathlib import Path

import pytest

pytestmark = pytest.mark.integration

ROOT = Path(__file__).resolve().parents[1]
DEMO = ROOT / "configs" / "demo.yaml"
FLEETS = 4
# a busy loop until every fleet's simulator says its fleet is up (the start is what the load is for)
BUSY = """
import pathlib, sys
logs = [pathlib.Path(p) / "simserver.log" for p in sys.argv[1:]]
while not all(p.is_file() and b"fleet up" in p.read_bytes() for p in logs):
    for _ in range(200_000):
        pass
"""


def fleet(tmp_path: Path, run_id: str) -> subprocess.Popen[str]:
    return subprocess.Popen(
        [
            *(sys.executable, "-m", "fleet.tools", "run", str(DEMO), "--no-progress", "--run-id", run_id),
            *("--set", f"logging.dir={tmp_path / run_id}", "--set", "sim.duration_s=3"),
        ],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        cwd=ROOT,
    )


def digest_of(out: str) -> str:
    found = re.search(r"wire digest\s+([0-9a-f]{64})", out)
    assert found, out[-3000:]
    return found.group(1)


def test_four_fleets_started_at_once_beside_a_busy_loop_all_give_the_undisturbed_wire(tmp_path):
    ids = [f"load-{i}" for i in range(FLEETS)]
    busy = [subprocess.Popen([sys.executable, "-c", BUSY, *(str(tmp_path / i / i) for i in ids)])]
    try:
        runs = [fleet(tmp_path, run_id) for run_id in ids]
        results = [(p, *p.communicate(timeout=900)) for p in runs]
    finally:
        for b in busy:
            b.kill()
            b.wait()
    for proc, out, err in results:
        assert proc.returncode == 0, out[-2000:] + err[-3000:]
    alone = fleet(tmp_path, "alone")
    out, err = alone.communicate(timeout=600)
    assert alone.returncode == 0, err[-3000:]
    assert {digest_of(out) for _proc, out, _err in results} == {digest_of(out)}
