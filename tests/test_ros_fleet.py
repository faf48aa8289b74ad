"""The fleet in ROS 2 over real DDS (docs/ros2.md): the mirror, the gateway, ``fleet ros-sim``, the
rosbag2 export, and what bad ROS input does.

Each test has a ROS_DOMAIN_ID of its own (from its name and this process, so two sessions on one
machine do not meet) and ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST. The ROS 2 peers are processes of
``tests/ros_peers.py``, written against rclpy alone. rclpy is part of what ``make`` installs: where it
is missing these tests fail (they import it), they are never skipped.
"""

from __future__ import annotations

import json
import os
import re
import subprocess
import sys
import zlib
from collections import Counter
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

import pytest
import rclpy  # noqa: F401  (the ros extra is installed: fail here, never skip, if it is not)
from procs import processes_of

from fleet import wire
from fleet.proto import fleet_pb2 as pb
from fleet.tools.formats.mcaplog import iter_log
from fleet.tools.formats.rosbag2 import read_bag

ROOT = Path(__file__).resolve().parents[1]
DEMO = ROOT / "configs" / "demo.yaml"
PEERS = Path(__file__).resolve().parent / "ros_peers.py"


def ros_env(name: str) -> dict[str, str]:
    """The environment of one test's processes: its own ROS 2 domain, discovery on this machine only."""
    domain = 1 + (zlib.crc32(name.encode()) + os.getpid()) % 200
    env = {k: v for k, v in os.environ.items() if k not in ("DISPLAY", "WAYLAND_DISPLAY")}
    return {**env, "ROS_DOMAIN_ID": str(domain), "ROS_AUTOMATIC_DISCOVERY_RANGE": "LOCALHOST"}


@contextmanager
def peer(env: dict[str, str], *args: str) -> Iterator[subprocess.Popen[str]]:
    """A ROS 2 peer process, handed over once it says it is ready; stopped (SIGTERM, then SIGKILL) and
    reaped at the end."""
    proc = subprocess.Popen(
        [sys.executable, str(PEERS), *args],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        env=env,
    )
    try:
        assert proc.stdout is not None
        line = proc.stdout.readline()
        assert line.strip() == "ready", line
        yield proc
    finally:
        if proc.poll() is None:
            proc.terminate()
        try:
            proc.communicate(timeout=30)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.communicate()


def finish(proc: subprocess.Popen[str], timeout_s: float) -> str:
    """Wait for a peer to end by itself; its stderr."""
    _out, err = proc.communicate(timeout=timeout_s)
    return err


def fleet(
    env: dict[str, str], tmp: Path, run_id: str, *args: str, timeout_s: float = 400
) -> subprocess.CompletedProcess[str]:
    argv = [sys.executable, "-m", "fleet", "run", str(DEMO), "--no-progress", "--run-id", run_id,
            "--set", f"logging.dir={tmp / 'logs'}", *args]  # fmt: skip
    return subprocess.run(argv, capture_output=True, text=True, cwd=tmp, env=env, timeout=timeout_s)


@pytest.mark.integration
def test_fleet_run_ros_mirrors_the_run_and_its_log_exports_to_rosbag2(tmp_path):
    env = ros_env("mirror")
    run_id = "it-ros-mirror"
    with peer(env, "probe", str(tmp_path / "probe.json")) as probe:
        # on the wall clock (6 s), so the probe's late DDS match costs it the first second or so of
        # messages however fast the machine: in lockstep a fast one ran the 30 s in about as long as
        # the match took
        realtime = ["--set", "sim.mode=realtime", "--set", "sim.realtime_factor=5"]
        fewer = ["--set", "controller.particles=300", "--set", "controller.force_subset=60"]
        done = fleet(env, tmp_path, run_id, "--ros", "--set", "sim.duration_s=30", *realtime, *fewer)
        finish(probe, 120)
    assert done.returncode == 0, done.stderr
    assert "launcher: ros: mirroring the run into ROS 2" in done.stderr
    assert processes_of(run_id, DEMO) == [], "processes left behind"
    seen = json.loads((tmp_path / "probe.json").read_text())
    counts = seen["counts"]
    assert counts.get("map") == 1 and seen["map"][:4] == ["map", 400, 240, pytest.approx(0.05)]  # A1, 5 cm
    assert set(seen["map"][4]) <= {-1, 0, 100} and {0, 100} <= set(seen["map"][4])
    assert counts.get("clock", 0) >= 150 and seen["clock_last_s"] == pytest.approx(29.9)  # sim time
    assert counts.get("odom", 0) >= 150 and seen["odom"] == ["map", "r1/base_link"]
    assert counts.get("scan", 0) >= 150 and seen["scan"][:2] == [
        "r1/base_link",
        180,
    ]  # the LMS-200 model's 180 samples
    assert counts.get("particles", 0) >= 10 and seen["particles"][0] == "map" and seen["particles"][1] > 0

    # the log as a rosbag2, read back message for message against the log's own wire messages
    log = tmp_path / "logs" / f"{run_id}.mcap"
    bag = tmp_path / "bag"
    out = subprocess.run(
        [sys.executable, "-m", "fleet", "export", str(log), "--rosbag2", str(bag)],
        capture_output=True, text=True, env=env, timeout=300,
    )  # fmt: skip
    assert out.returncode == 0, out.stderr
    senses = [wire.decode(pb.SensorFrame, p) for ch, p, _t in iter_log(log) if ch == "robot/r1/sense"]
    clouds = [wire.decode(pb.Cloud, p) for ch, p, _t in iter_log(log) if ch == "robot/r1/cloud"]
    got = list(read_bag(bag))
    by_topic = Counter(topic for topic, *_ in got)
    assert by_topic["/map"] == 1 and got[0][0] == "/map"
    assert by_topic["/clock"] == 300 and by_topic["/r1/odom"] == by_topic["/r1/scan"] == len(senses) == 300
    # a cloud at each of the 60 view ticks (2 Hz), but for those a controller late on the wall clock skipped
    viewed = sum(1 for c in clouds if c.xy_m)
    assert by_topic["/r1/particles"] == viewed and 10 <= viewed <= 60, viewed
    odoms = [(t, m) for topic, _ty, t, m in got if topic == "/r1/odom"]
    scans = [m for topic, _ty, _t, m in got if topic == "/r1/scan"]
    for s, (t_ns, o), scan in zip(senses, odoms, scans, strict=True):
        assert t_ns == s.stamp_ns == o.header.stamp.sec * 10**9 + o.header.stamp.nanosec
        assert (o.pose.pose.position.x, o.pose.pose.position.y) == (s.odom.x_m, s.odom.y_m)
        assert list(scan.ranges) == list(s.scan.ranges_m)
    assert f"wrote {len(got)} messages to {bag}" in out.stdout
    again = subprocess.run(
        [sys.executable, "-m", "fleet", "export", str(log), "--rosbag2", str(bag)],
        capture_output=True, text=True, env=env, timeout=120,
    )  # fmt: skip
    assert again.returncode == 2 and "exists already" in again.stderr


@pytest.mark.integration
def test_two_searchers_find_the_demo_target_in_a_world_served_over_ros2(tmp_path):
    """fleet ros-sim beside a fleet with sim.world: ros: the whole loop over DDS, both exit 0."""
    env = ros_env("ros-sim")
    run_id = "it-ros-world"
    # twice real time (the world and the gateway both tick on the wall clock at sim.realtime_factor), on a
    # shared machine: inputs and commands may come a second late without stopping a robot
    slack = ["--set", "sim.realtime_factor=2", "--set", "sim.realtime_hold_s=4", "--set", "ros.stale_s=2"]
    # in the left corridor, north of r1's start: seen after about 12 s of sim time (the demo's own start
    # takes 33 s), so the run is short and still drives both robots over ROS 2 for more than 100 ticks
    slack += ["--set", "target.start={x_m: 1.0, y_m: 5.0, theta_deg: 90}"]
    sets = ["--set", "sim.world=ros", "--set", "sim.mode=realtime", *slack]
    sets += ["--set", "sim.stop_when=first_observation"]
    with subprocess.Popen(
        [sys.executable, "-m", "fleet", "ros-sim", str(DEMO), *slack],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env,
    ) as world:  # fmt: skip
        try:
            done = fleet(env, tmp_path, run_id, *sets)
            _out, world_err = world.communicate(timeout=120)
        finally:
            if world.poll() is None:
                world.kill()
                world.communicate()
    assert done.returncode == 0, done.stderr
    assert world.returncode == 0, world_err
    team = re.search(r"team\s+(\S+) s", done.stdout)
    assert team is not None and float(team.group(1)) > 0, done.stdout  # the target found, not "never"
    driven = re.search(r"robots driven on (\d+) robot-ticks", world_err)
    assert driven is not None and int(driven.group(1)) > 100, world_err
    gateway = (tmp_path / "logs" / run_id / "simserver.log").read_text()
    assert "every robot's odometry and scan came over ROS 2" in gateway
    assert "stopping after tick" in gateway  # sim.stop_when first_observation, from a ROS 2 detection


@pytest.mark.integration
def test_the_gateway_drives_a_minimal_ros2_robot_and_stops_it_while_its_scan_is_late(tmp_path):
    env = ros_env("minimal-robot")
    run_id = "it-ros-robot"
    spec = {"id": "r1", "map": str(ROOT / "configs" / "maps" / "a1_figure8.yaml"), "start": [8.5, 1.1, 3.14159],
            "drop_after_s": 3.0, "drop_for_s": 3.0}  # fmt: skip
    (tmp_path / "spec.json").write_text(json.dumps(spec))
    with peer(env, "robot", str(tmp_path / "spec.json"), str(tmp_path / "robot.json")) as robot:
        done = fleet(env, tmp_path, run_id, "--set", "sim.team_size=1", "--set", "sim.world=ros",
                     "--set", "sim.mode=realtime", "--set", "sim.duration_s=11")  # fmt: skip
        finish(robot, 60)
    assert done.returncode == 0, done.stderr
    seen = json.loads((tmp_path / "robot.json").read_text())
    assert seen["travelled_m"] > 0.5, seen  # driven by the controller through cmd_vel
    assert seen["scans_held_back"] > 10
    drop0, drop1 = spec["drop_after_s"], spec["drop_after_s"] + spec["drop_for_s"]
    # ros.stale_s (0.5 s) after the last scan the robot is late; a second more for a loaded machine
    during = [c for c in seen["cmds"] if drop0 + 1.5 <= c[0] <= drop1]
    after = [c for c in seen["cmds"] if c[0] >= drop1 + 1.0]
    assert during and all(v == 0.0 and w == 0.0 for _t, v, w in during), during  # stopped while late
    assert any(v != 0.0 or w != 0.0 for _t, v, w in after), after  # and driven again once back
    gateway = (tmp_path / "logs" / run_id / "simserver.log").read_text()
    assert re.search(r"r1 late \(scan \d+\.\d s old\): stopped", gateway), gateway
    assert "r1 back: its topics are up to date" in gateway
    assert re.search(r"late ticks \{'ros/r1/scan late': \d+\}", gateway), gateway
    assert re.search(r"dropped input +controller r1 0, recorder 0, simserver [1-9]", done.stdout), done.stdout


@pytest.mark.integration
def test_bad_ros_input_is_one_line_and_exit_2(tmp_path):
    env = ros_env("bad-input")
    base = ["--set", "sim.team_size=1", "--set", "sim.world=ros", "--set", "sim.mode=realtime"]
    # a robot whose topics never appear, named after the wait the config sets
    never = fleet(env, tmp_path, "it-ros-never", *base, "--set", "ros.wait_s=1")
    assert never.returncode == 2, never.stderr
    last = never.stderr.strip().splitlines()[-1]
    assert "ros.wait_s: no odometry or scan within 1 s from r1 (/r1/odom, /r1/scan)" in last, never.stderr
    # a topic of the wrong type
    with peer(env, "wrong", "/r1/scan"):
        typed = fleet(env, tmp_path, "it-ros-wrong", *base, "--set", "ros.wait_s=20")
    assert typed.returncode == 2, typed.stderr
    assert (
        "ROS 2 topic /r1/scan is geometry_msgs/msg/Twist, not sensor_msgs/msg/LaserScan"
        in (typed.stderr.strip().splitlines()[-1])
    )
    assert processes_of("it-ros-wrong", DEMO) == [] and processes_of("it-ros-never", DEMO) == []


def test_without_ros2_the_run_is_refused_in_one_line(monkeypatch, capsys):
    from fleet.tools.cli import main

    monkeypatch.setitem(sys.modules, "rclpy", None)  # as if it were not installed
    assert main(["run", str(DEMO), "--ros"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert err == [
        "ROS 2 is not installed here (no rclpy); pip install 'searchfleet[ros]' (make installs it)"
    ]
    assert main(["run", str(DEMO), "--set", "sim.world=ros", "--set", "sim.mode=realtime"]) == 2
    assert "ROS 2 is not installed here" in capsys.readouterr().err
    monkeypatch.undo()
    assert main(["run", str(DEMO), "--ros", "--set", "sim.world=ros", "--set", "sim.mode=realtime"]) == 2
    assert "--ros with sim.world: ros" in capsys.readouterr().err
