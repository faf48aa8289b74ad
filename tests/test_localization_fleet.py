"""One short real fleet with ``controller.localization: mcl`` on noisy odometry (``sim.body.odom: odom``):
it ends 0, its summary and ``fleet info`` report the localization error, every cloud carries the
robot's pose estimate, the share and the estimate are the same pose (the estimate is what the robot
acts on and tells its teammates), and the estimate is nearer the truth than the odometry it came from."""

from __future__ import annotations

import math
import subprocess

import pytest
from test_fleet_integration import ROOT, fleet_cmd, run_fleet, write_config

from fleet import wire
from fleet.proto import fleet_pb2 as pb
from fleet.tools.formats.mcaplog import LogReport, iter_log

pytestmark = pytest.mark.integration


def test_a_fleet_that_localizes_itself(tmp_path) -> None:
    # odometry error at ten times Stage's, so that 12 s of driving leave the odometry decimetres off
    cfg = write_config(tmp_path, seed=2, duration_s=12.0)
    text = cfg.read_text()
    for old, new in (
        ("force_subset: 100}", "force_subset: 100, localization: mcl}"),
        ("mode: lockstep}", "mode: lockstep, body: {odom: odom, odom_error: [0.3, 0.3, 0.5]}}"),
    ):
        assert old in text
        text = text.replace(old, new)
    cfg.write_text(text)
    proc = run_fleet(cfg, "mcl-fleet")
    assert proc.returncode == 0, proc.stdout + proc.stderr
    line = next(s for s in proc.stdout.splitlines() if "localization error" in s)
    assert "median" in line and "p95" in line and "noise-free" not in line, line
    log = next((tmp_path / "logs").glob("mcl-fleet*.mcap"))
    truth: dict[tuple[str, int], tuple[float, float]] = {}
    odom: dict[tuple[str, int], tuple[float, float]] = {}
    est: dict[tuple[str, int], tuple[float, float, float]] = {}
    shares: dict[tuple[str, int], tuple[float, float, float]] = {}
    for channel, payload, _t in iter_log(log, LogReport()):
        if channel == "truth":
            t = wire.decode(pb.Truth, payload)
            truth |= {(b.id, int(t.tick)): (b.pose.x_m, b.pose.y_m) for b in t.robots}
        elif channel.endswith("/sense"):
            f = wire.decode(pb.SensorFrame, payload)
            odom[(f.robot_id, int(f.tick))] = (f.odom.x_m, f.odom.y_m)
        elif channel.endswith("/cloud"):
            c = wire.decode(pb.Cloud, payload)
            assert c.HasField("pose_estimate")
            p = c.pose_estimate
            est[(c.robot_id, int(c.tick))] = (p.x_m, p.y_m, p.theta_rad)
        elif channel.endswith("/share"):
            s = wire.decode(pb.Share, payload)
            shares[(s.robot_id, int(s.tick))] = (s.pose.x_m, s.pose.y_m, s.pose.theta_rad)
    assert len(est) == 2 * 120 and shares == est
    last = [k for k in est if k[1] == 119]
    est_err = max(math.dist(est[k][:2], truth[k]) for k in last)
    odom_err = min(math.dist(odom[k], truth[k]) for k in last)
    assert odom_err > 0.1 and est_err < odom_err, (est_err, odom_err)
    info = subprocess.run(fleet_cmd("info", str(log)), capture_output=True, text=True, cwd=ROOT, timeout=120)
    assert info.returncode == 0 and "localization error  median" in info.stdout, info.stdout
