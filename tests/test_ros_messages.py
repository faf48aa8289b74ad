"""Wire messages as ROS 2 messages and back (fleet/tools/ros/messages.py, inputs.py), checked against
numbers worked out by hand; and the two builders of a message tree, rclpy's and rosbags', giving the
same message (the same CDR bytes, padding aside)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from rclpy.serialization import serialize_message

from fleet import wire
from fleet.occupancy import Grid
from fleet.proto import fleet_pb2 as pb
from fleet.tools.formats.rosbag2 import BagWriter, _Builder, _typestore, read_bag
from fleet.tools.ros import dds
from fleet.tools.ros import messages as rm
from fleet.tools.ros.inputs import RobotInputs
from fleet.tools.ros.translate import RunTranslator


def sense(tick: int = 3, ranges: list[float] | None = None, fiducials=()) -> pb.SensorFrame:
    r = np.array(ranges if ranges is not None else [1.0, 2.0, 8.0], dtype=np.float64)
    payload = wire.encode_sense(
        tick=tick, stamp_ns=tick * 100_000_000, robot_id="r1", dt_s=0.1, odom_xyt=(2.0, 1.0, math.pi / 2),
        angle_min_rad=-math.pi / 2, angle_increment_rad=math.pi / 2, range_max_m=8.0, ranges_m=r,
        fiducials=fiducials,
    )  # fmt: skip
    return wire.decode(pb.SensorFrame, payload)


def test_stamps_and_rotations_by_hand():
    assert rm.stamp(12_345_678_901)["sec"] == 12 and rm.stamp(12_345_678_901)["nanosec"] == 345_678_901
    q = rm.quaternion(math.pi / 2)  # a quarter turn about +z: (0, 0, sin 45°, cos 45°)
    assert (q["z"], q["w"]) == pytest.approx((math.sqrt(0.5), math.sqrt(0.5)))
    back = dds.build(q)
    assert rm.yaw_of(back) == pytest.approx(math.pi / 2)


def test_odometry_and_scan_of_a_sense_frame():
    s = sense()
    o = dds.build(rm.odometry(s, 0.2, -0.1))
    assert (o.header.frame_id, o.child_frame_id) == ("map", "r1/base_link")
    assert (o.header.stamp.sec, o.header.stamp.nanosec) == (0, 300_000_000)
    assert (o.pose.pose.position.x, o.pose.pose.position.y) == (2.0, 1.0)
    assert (o.twist.twist.linear.x, o.twist.twist.angular.z) == (0.2, -0.1)
    scan = dds.build(rm.laser_scan(s))
    # three beams from -90° in steps of 90°: the last at +90°
    assert (scan.angle_min, scan.angle_max) == pytest.approx((-math.pi / 2, math.pi / 2))
    assert (
        list(scan.ranges) == [1.0, 2.0, 8.0]
        and scan.range_max == 8.0
        and scan.header.frame_id == "r1/base_link"
    )


def test_the_map_as_an_occupancy_grid():
    blocked = np.array([[False, True, False], [True, True, False]])
    kinds = np.array([[0, 1, 0], [2, 3, 0]], dtype=np.uint8)  # free, wall / unknown, outside
    payload = wire.encode_map(Grid(blocked, 0.5, -1.0, 2.0), kinds=kinds)
    g = dds.build(rm.occupancy_grid(payload))
    assert (g.info.width, g.info.height, g.info.resolution) == (3, 2, 0.5)
    assert (g.info.origin.position.x, g.info.origin.position.y) == (-1.0, 2.0)
    assert list(g.data) == [0, 100, 0, -1, -1, 0]  # row 0 first, at the origin; unknown and outside -1


def test_fiducials_there_and_back():
    # a detection 2 m away at 30° left, heading 0.1 rad: at (2 cos 30°, 2 sin 30°) = (1.7321, 1.0)
    tree = rm.fiducials("r1", 5, [(7, 2.0, math.pi / 6, 0.1)])
    array = dds.build(tree)
    m = array.markers[0]
    assert m.id == 7 and m.header.frame_id == "r1/base_link"
    assert (m.pose.position.x, m.pose.position.y) == pytest.approx((math.sqrt(3), 1.0))
    ((fid, r, b, h),) = rm.fiducials_of(array)
    assert (fid, r, b, h) == (7, pytest.approx(2.0), pytest.approx(math.pi / 6), pytest.approx(0.1))


def test_a_scan_read_back_takes_misses_as_range_max_and_refuses_no_beams():
    scan = dds.build(rm.laser_scan(sense(ranges=[1.0, 2.0, 3.0])))
    scan.ranges = [1.0, float("inf"), float("nan")]
    assert list(rm.scan_of(scan)[3]) == [1.0, 8.0, 8.0]  # REP-117 "no return" is a miss
    scan.ranges = [9.5]
    assert list(rm.scan_of(scan)[3]) == [8.0]
    scan.ranges = []
    with pytest.raises(rm.RosInputError):
        rm.scan_of(scan)


def test_a_robot_is_late_when_its_scan_is_stale_and_back_when_it_comes():
    s = sense()
    odom, scan = dds.build(rm.odometry(s)), dds.build(rm.laser_scan(s))
    inp = RobotInputs("r1")
    assert inp.frame(0.0, 0.5) == (
        None,
        ["odom", "scan"],
        "r1 late (odom never came, scan never came): stopped",
    )
    inp.take("odom", odom, 1.0)
    inp.take("scan", scan, 1.0)
    inp.take("fiducials", dds.build(rm.fiducials("r1", 0, [(1, 2.0, 0.0, 0.0)])), 1.0)
    got, stale, line = inp.frame(1.2, 0.5)
    assert got is not None and stale == [] and line == "r1 back: its topics are up to date"
    assert got.odom_xyt == pytest.approx((2.0, 1.0, math.pi / 2)) and len(got.fiducials) == 1
    assert inp.frame(1.3, 0.5)[0].fiducials == ()  # a detection counts for one tick
    inp.take("odom", odom, 2.0)
    assert inp.frame(2.0, 0.5)[1:] == (["scan"], "r1 late (scan 1.0 s old): stopped")
    assert inp.frame(2.1, 0.5)[1:] == (["scan"], "")  # said once
    assert inp.late_ticks == {"odom": 1, "scan": 3}
    bad = dds.build(rm.odometry(s))
    bad.pose.pose.position.x = float("nan")
    with pytest.raises(rm.RosInputError):
        inp.take("odom", bad, 3.0)  # not kept: the robot stays late until a good one


def test_rclpy_and_rosbags_make_the_same_bytes_of_a_tree_and_a_bag_reads_back(tmp_path):
    s = sense(fiducials=[(1, 2.0, 0.3, 0.1)])
    truth = pb.Truth(tick=3, stamp_ns=300_000_000, target_present=True)
    truth.robots.add(id="r1").pose.x_m = 2.0
    cloud = pb.Cloud(tick=3, stamp_ns=300_000_000, robot_id="r1", xy_m=[1.0, 2.0, 3.0, 4.0])
    translate = RunTranslator(["r1"], 1, tf=False)
    trees = translate.take(cloud) + translate.take(s) + translate.take(truth)
    trees.append(translate.map(wire.encode_map(Grid(np.zeros((2, 2), bool), 0.1))))
    store = _typestore()
    builder = _Builder(store)
    for _topic, tree in trees:
        theirs = bytes(store.serialize_cdr(builder.build(tree), tree["_type"]))
        # rclpy's CDR leaves its alignment padding as it finds it: compare what the bytes say, read by
        # rosbags and written again with zero padding
        ours = store.deserialize_cdr(serialize_message(dds.build(tree)), tree["_type"])
        assert bytes(store.serialize_cdr(ours, tree["_type"])) == theirs, tree["_type"]
    bag = BagWriter(tmp_path / "bag")
    for i, (topic, tree) in enumerate(trees):
        bag.write(topic, tree, 1000 + i)
    bag.close()
    back = list(read_bag(tmp_path / "bag"))
    assert [(t, ty, ns) for t, ty, ns, _m in back] == [
        (t, tr["_type"], 1000 + i) for i, (t, tr) in enumerate(trees)
    ]
    odom = next(m for t, _ty, _ns, m in back if t == "/r1/odom")
    assert (odom.pose.pose.position.x, odom.twist.twist.linear.x) == (2.0, 0.0)
