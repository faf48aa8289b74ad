"""Codec round trips and malformed input for the wire contract."""

import numpy as np
import pytest

from fleet import wire
from fleet.grid import Grid
from fleet.proto import fleet_pb2 as pb


def test_sense_round_trip():
    ranges = np.array([1.0, 2.5, 8.0], dtype=np.float32)
    payload = wire.encode_sense(
        tick=7,
        stamp_ns=700_000_000,
        robot_id="r1",
        dt_s=0.1,
        odom_xyt=(1.0, 2.0, 0.5),
        angle_min_rad=-1.5,
        angle_increment_rad=1.5,
        range_max_m=8.0,
        ranges_m=ranges,
        fiducials=[(1, 3.0, 0.25, -0.5)],
        stalled=True,
    )
    msg = wire.decode(pb.SensorFrame, payload)
    assert (msg.tick, msg.stamp_ns, msg.robot_id, msg.dt_s) == (7, 700_000_000, "r1", 0.1)
    assert (msg.odom.x_m, msg.odom.y_m, msg.odom.theta_rad) == (1.0, 2.0, 0.5)
    assert (
        msg.scan.angle_min_rad == -1.5 and msg.scan.angle_increment_rad == 1.5 and msg.scan.range_max_m == 8.0
    )
    np.testing.assert_array_equal(np.asarray(msg.scan.ranges_m, dtype=np.float32), ranges)
    f = msg.fiducials[0]
    assert (f.fiducial_id, f.range_m, f.bearing_rad, f.heading_rad) == (1, 3.0, 0.25, -0.5)
    assert msg.stalled


def test_same_values_same_bytes():
    kw = dict(
        tick=1,
        stamp_ns=2,
        robot_id="r1",
        pose_xyt=(0.1, 0.2, 0.3),
        target_xy=(4.0, 5.0),
        particles_xy=np.array([[1.0, 2.0], [3.0, 4.0]]),
    )
    assert wire.encode_share(**kw) == wire.encode_share(**kw)


def test_share_round_trip_with_and_without_target():
    payload = wire.encode_share(
        tick=3,
        stamp_ns=300,
        robot_id="r2",
        pose_xyt=(1.0, 2.0, 3.0),
        target_xy=(4.0, 5.0),
        particles_xy=np.array([[1.0, 2.0], [3.0, 4.0]]),
    )
    msg = wire.decode(pb.Share, payload)
    assert msg.target_seen and (msg.target_x_m, msg.target_y_m) == (4.0, 5.0)
    np.testing.assert_array_equal(wire.unpack_xy(msg.particles_xy_m), [[1.0, 2.0], [3.0, 4.0]])
    bare = wire.decode(
        pb.Share,
        wire.encode_share(
            tick=3, stamp_ns=300, robot_id="r2", pose_xyt=(1.0, 2.0, 3.0), target_xy=None, particles_xy=None
        ),
    )
    assert not bare.target_seen and len(bare.particles_xy_m) == 0


def test_cloud_command_truth_clock_round_trip():
    c = wire.decode(
        pb.Cloud,
        wire.encode_cloud(
            tick=1,
            stamp_ns=100,
            robot_id="r1",
            xy=np.array([[0.5, 1.5]]),
            total_particles=10,
            live_particles=9,
            ess=8.5,
            entropy_nats=2.0,
            seen_fraction=0.25,
            force_xy=(0.1, -0.2),
            events=["map_cleared"],
        ),
    )
    assert c.total_particles == 10 and c.metrics.live_particles == 9 and c.metrics.ess == 8.5
    assert list(c.events) == ["map_cleared"] and list(c.xy_m) == [0.5, 1.5]
    cmd = wire.decode(
        pb.Command,
        wire.encode_command(tick=4, stamp_ns=400, robot_id="r1", linear_mps=0.2, angular_radps=-0.1),
    )
    assert (cmd.tick, cmd.linear_mps, cmd.angular_radps) == (4, 0.2, -0.1)
    t = wire.decode(
        pb.Truth,
        wire.encode_truth(
            tick=2,
            stamp_ns=200,
            robots=[("r1", (1.0, 2.0, 0.0), False, 3)],
            target_xyt=(5.0, 6.0, 1.0),
            events=["stall r1"],
        ),
    )
    assert t.target_present and t.target.x_m == 5.0 and t.robots[0].missed_commands == 3
    none = wire.decode(pb.Truth, wire.encode_truth(tick=2, stamp_ns=200, robots=[], target_xyt=None))
    assert not none.target_present
    clk = wire.decode(pb.Clock, wire.encode_clock(tick=9, stamp_ns=900, last_tick=9, final=True))
    assert clk.final and clk.last_tick == 9


def test_map_round_trip_keeps_orientation():
    blocked = np.zeros((3, 4), dtype=bool)
    blocked[0, 3] = True  # bottom-right cell (lowest y)
    g = Grid(blocked, 0.25, -1.0, 2.0)
    back = wire.decode_map(wire.encode_map(g))
    np.testing.assert_array_equal(back.blocked, blocked)
    assert (back.cell_m, back.origin_x_m, back.origin_y_m) == (0.25, -1.0, 2.0)


@pytest.mark.parametrize("payload", [b"\xff\xff\xff", b"\x0a\x05ab", b"\x08"])
def test_malformed_payloads_raise_wire_error(payload):
    with pytest.raises(wire.WireError):
        wire.decode(pb.SensorFrame, payload)


def test_odd_xy_is_a_wire_error():
    with pytest.raises(wire.WireError):
        wire.unpack_xy([1.0, 2.0, 3.0])


def test_message_type_for_keys():
    assert wire.message_type_for("robot/r1/sense") is pb.SensorFrame
    assert wire.message_type_for("truth") is pb.Truth
    assert wire.message_type_for("map") is None


def test_a_clouds_density_counts_every_particle_and_round_trips():
    from fleet.density import density_grid

    g = density_grid(0.0, 0.0, 70.0, 19.0, 0.15, 0.0)  # B2: the longer side in at most 100 cells
    assert (g.cell_m, g.cols, g.rows) == (pytest.approx(0.75), 94, 26)
    assert (g.origin_x_m, g.origin_y_m) == (pytest.approx(-0.15), pytest.approx(-0.15))  # centred on the map
    assert density_grid(0.0, 0.0, 20.0, 12.0, 0.15, 0.0).cell_m == pytest.approx(0.3)
    assert density_grid(0.0, 0.0, 20.0, 12.0, 0.15, 1.0).cell_m == pytest.approx(1.05)  # 7 planning cells
    xy = np.array([[0.1, 0.1], [0.2, 0.7], [69.9, 18.9], [80.0, -3.0], [37.6, 5.0]])
    counts = g.count(xy)
    assert counts.shape == (26, 94) and counts.sum() == 5
    assert (
        counts[0, 0] == 1
        and counts[1, 0] == 1
        and counts[25, 93] == 1
        and counts[0, 93] == 1
        and counts[6, 50] == 1
    )
    payload = wire.encode_cloud(
        tick=5, stamp_ns=1, robot_id="r1", xy=xy[:2], total_particles=5, live_particles=5, ess=5.0,
        entropy_nats=1.0, seen_fraction=0.0, force_xy=(0.0, 0.0), density=(g, counts),
    )  # fmt: skip
    assert payload == wire.encode_cloud(
        tick=5, stamp_ns=1, robot_id="r1", xy=xy[:2], total_particles=5, live_particles=5, ess=5.0,
        entropy_nats=1.0, seen_fraction=0.0, force_xy=(0.0, 0.0), density=(g, counts.copy()),
    )  # fmt: skip
    back = wire.decode_density(wire.decode(pb.Cloud, payload))
    assert back is not None and back[0] == g and np.array_equal(back[1], counts)
    bad = wire.decode(pb.Cloud, payload)
    del bad.density.counts[-1]
    with pytest.raises(wire.WireError):
        wire.decode_density(bad)
