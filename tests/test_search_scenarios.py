"""The paper's behaviour end to end, lockstep over a real router on a real floorplan (Stage's cave).

Two coordinated searchers (comms ``pose``) find a wandering target (the run ends after the tick of the
first sighting); with no target present (the
paper's A2) they eliminate every particle, and each reports "map cleared".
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


def test_with_no_target_the_robots_clear_the_map_and_say_so(tmp_path):
    # A target that could be anywhere and as fast as 0.3 m/s outruns two searchers at 0.2 m/s on a map
    # with loops (the cloud regrows behind them); the paper's A2 corridors are easier. A prior speed of
    # 0.1 m/s models a slower intruder, and the team then clears the cave (seed 2: r1 at 281 s, r2 at
    # 451 s; at 17 degrees of heading noise a tick both by 396 s, the cloud then diffusing more slowly).
    log = run(
        tmp_path,
        "cave-empty",
        "{behaviour: none}",
        500.0,
        "{particles: 500, force_subset: 200, prior_speed_mps: 0.1}",
        "duration",
    )
    cleared_at: dict[str, float] = {}
    for channel, payload, t_ns in iter_log(log):
        if channel.endswith("/cloud"):
            cloud = wire.decode(pb.Cloud, payload)
            if "map_cleared" in cloud.events and cloud.robot_id not in cleared_at:
                cleared_at[cloud.robot_id] = t_ns / 1e9
    assert set(cleared_at) == {"r1", "r2"}, f"cleared: {cleared_at}"
    assert all(t > 10.0 for t in cleared_at.values())  # found by searching, not at the start
