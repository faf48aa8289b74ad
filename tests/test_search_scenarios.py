"""The paper's behaviour end to end, lockstep over a real router on a real floorplan (Stage's cave).

Two coordinated searchers (comms ``pose``) find a wandering target (the run ends after the tick of the
first sighting). With no target present (the paper's A2) each searcher clears the cave and reports
"map cleared" in tests/test_controller_scenario.py, the same brains and world in one process (5,000
ticks, which as a fleet cost ten times the CPU); a fleet ending at its first "map cleared" over a real
router is tests/test_stop_rules.py's, on a small drawn map.
"""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

from fleet import wire
from fleet.proto import fleet_pb2 as pb
from fleet.tools.formats.mcaplog import iter_log, summarize

ROOT = Path(__file__).resolve().parents[1]
CAVE = ROOT.parent / "shared" / "maps" / "cave.yaml"

pytestmark = pytest.mark.integration


def run(tmp_path: Path, run_id: str, target: str, duration_s: float, controller: str, stop: str) -> Path:
    cfg = tmp_path / f"{run_id}.yaml"
    cfg.write_text(
        f"map: {{path: {CAVE}, cell_m: 0.15}}\n"
        f"sim: {{seed: 2, duration_s: {duration_s}, stop_when: {stop}}}\n"
        "robots:\n  - {id: r1, start: {x_m: 6.0, y_m: 3.46, theta_deg: 90}}\n"
        "  - {id: r2, start: {x_m: 6.98, y_m: 1.52, theta_deg: 0}}\n"
        f"target: {target}\n"
        f"controller: {controller}\n"
        "comms: {mode: pose}\n"
        f"logging: {{dir: {tmp_path / 'logs'}}}\n"
    )
    proc = subprocess.run(
        [sys.executable, "-m", "fleet.tools", "run", str(cfg), "--run-id", run_id, "--no-progress"],
        capture_output=True,
        text=True,
        timeout=400,
        cwd=ROOT,
    )
    assert proc.returncode == 0, proc.stderr
    return tmp_path / "logs" / f"{run_id}.mcap"


def test_two_coordinated_robots_find_a_wandering_target(tmp_path):
    log = run(
        tmp_path,
        "cave-find",
        "{behaviour: wander, start: {x_m: 11.59, y_m: 12.99, theta_deg: 0}}",
        200.0,
        "{particles: 2000, force_subset: 200}",
        "first_observation",  # the run ends after the tick of the first sighting
    )
    summary = summarize(log, ["r1", "r2"])
    assert summary.team_first_seen_s is not None, "the target was never seen"
    events = [
        e for ch, p, _ in iter_log(log) if ch.endswith("/cloud") for e in wire.decode(pb.Cloud, p).events
    ]
    assert "target_seen" in events
