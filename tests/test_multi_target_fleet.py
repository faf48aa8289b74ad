"""Several intruders end to end: one short fleet of real processes over a real router, two targets.

Two searchers on the A1 figure eight share particles (each filter's own subset on the wire), the
allocation ``optimal``; the second target starts 3 m ahead of r2, so it is seen at once and the first is
not. The one run checks what a user sees: exit 0, a summary naming both targets, ``fleet info`` with
both start poses and measures, the per-target parts of the wire messages, and each filter's cloud on
a view channel of its own.
"""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest
from procs import processes_of

from fleet import wire
from fleet.proto import fleet_pb2 as pb
from fleet.tools.formats.mcaplog import LogReport, iter_log

ROOT = Path(__file__).resolve().parents[1]
A1 = ROOT / "configs" / "maps" / "a1_figure8.yaml"

pytestmark = pytest.mark.integration


def test_two_targets_fleet(tmp_path: Path) -> None:
    cfg = tmp_path / "two.yaml"
    cfg.write_text(
        f"""
map: {{path: {A1}}}
sim: {{seed: 1, duration_s: 6.0}}
robots:
  - {{id: r1, start: {{x_m: 8.5, y_m: 1.1, theta_deg: 180}}}}
  - {{id: r2, start: {{x_m: 11.5, y_m: 1.1, theta_deg: 0}}}}
targets:
  - {{id: t1, fiducial_id: 1, behaviour: wander, start: {{x_m: 10.0, y_m: 10.9, theta_deg: 0}}}}
  - {{id: t2, fiducial_id: 2, behaviour: wander, start: {{x_m: 14.5, y_m: 1.1, theta_deg: 0}}}}
controller: {{particles: 500, force_subset: 50, allocation: optimal}}
comms: {{mode: particles}}
logging: {{dir: {tmp_path / "logs"}}}
"""
    )
    run_id = "two-targets"
    out = subprocess.run(
        [sys.executable, "-m", "fleet", "run", str(cfg), "--run-id", run_id, "--no-progress"],
        capture_output=True,
        text=True,
        timeout=300,
        cwd=ROOT,
    )
    assert processes_of(run_id, cfg) == []
    assert out.returncode == 0, out.stdout + out.stderr
    summary = out.stdout
    assert "    t1             never seen" in summary, summary
    assert "    t2             0.0 s; tracked" in summary, summary
    assert "    all seen       never" in summary
    mcap = tmp_path / "logs" / f"{run_id}.mcap"

    channels: set[str] = set()
    truth_ids: set[tuple[str, ...]] = set()
    share_targets: set[tuple[str, ...]] = set()
    subsets = 0
    cloud_targets: set[tuple[str, ...]] = set()
    for channel, payload, _ in iter_log(mcap, LogReport(), views=True):
        channels.add(channel)
        if channel == "truth":
            truth_ids.add(tuple(t.id for t in wire.decode(pb.Truth, payload).targets))
        elif channel.endswith("/share"):
            share = wire.decode(pb.Share, payload)
            share_targets.add(tuple(t.target_id for t in share.targets))
            subsets += all(len(t.particles_xy_m) == 100 for t in share.targets)  # 50 points each
        elif channel.endswith("/cloud") and not channel.startswith("view/"):
            cloud_targets.add(tuple(t.target_id for t in wire.decode(pb.Cloud, payload).targets))
    assert truth_ids == {("t1", "t2")} and share_targets == {("t1", "t2")} and cloud_targets == {("t1", "t2")}
    assert subsets > 0
    for rid in ("r1", "r2"):
        for tid in ("t1", "t2"):
            assert (
                f"view/robot/{rid}/cloud/{tid}" in channels and f"view/robot/{rid}/density/{tid}" in channels
            )
    assert {"view/target/t1/pose", "view/target/t2/pose"} <= channels

    info = subprocess.run(
        [sys.executable, "-m", "fleet", "info", str(mcap)],
        capture_output=True,
        text=True,
        timeout=120,
        cwd=ROOT,
    )
    assert info.returncode == 0, info.stderr
    assert "  target t1      (10.00, 10.90, 0)" in info.stdout, info.stdout
    assert "  target t2      (14.50, 1.10, 0)" in info.stdout
    assert "  t2             0.0 s; tracked" in info.stdout
