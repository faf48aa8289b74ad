"""fleet.tools.observe.views: wire messages -> Foxglove view messages and run events; the recorder's view channels.

Messages are built with fleet.wire's encoders, the views decoded back and compared with numbers worked
out by hand. The MCAP tests decode every view channel with mcap's own protobuf decoder, as Foxglove and
any other reader would, and one test runs the real Recorder over an in-memory bus.
"""

from __future__ import annotations

import math
import threading
import time
from pathlib import Path

import numpy as np
import pytest
from mcap.reader import make_reader
from mcap_protobuf.decoder import DecoderFactory

from fleet import wire
from fleet.config import load_config
from fleet.grid import Grid
from fleet.keys import Keys
from fleet.memory_bus import MemoryBus, MemoryNetwork
from fleet.proc import StopFlag
from fleet.proto import fleet_pb2 as pb
from fleet.tools.formats.mcaplog import LogReport, McapLog, iter_log
from fleet.tools.observe import events, views
from fleet.tools.taps.recorder import Recorder

ROOT = Path(__file__).resolve().parents[1]
A1 = ROOT / "configs" / "maps" / "a1_figure8.yaml"
HALF = math.sqrt(0.5)


def sense(rid: str, tick: int, *, xyt=(1.0, 2.0, 0.0), fiducials=(), n: int = 3) -> pb.SensorFrame:
    payload = wire.encode_sense(
        tick=tick,
        stamp_ns=tick * 100_000_000,
        robot_id=rid,
        dt_s=0.1,
        odom_xyt=xyt,
        angle_min_rad=-math.pi / 2,
        angle_increment_rad=math.pi / (n - 1),
        range_max_m=8.0,
        ranges_m=np.array([1.0, 2.0, 8.0][:n], dtype=np.float32),
        fiducials=fiducials,
    )
    return wire.decode(pb.SensorFrame, payload)


def cloud(rid: str, tick: int, xy, events=()) -> pb.Cloud:
    payload = wire.encode_cloud(
        tick=tick,
        stamp_ns=tick * 100_000_000,
        robot_id=rid,
        xy=np.asarray(xy, dtype=np.float64),
        total_particles=len(xy),
        live_particles=len(xy),
        ess=1.5,
        entropy_nats=0.7,
        seen_fraction=0.25,
        force_xy=(0.0, 1.0),
        events=events,
    )
    return wire.decode(pb.Cloud, payload)


def truth(tick: int, robots, target=(5.0, 6.0, 0.0), events=()) -> pb.Truth:
    payload = wire.encode_truth(
        tick=tick, stamp_ns=tick * 100_000_000, robots=robots, target_xyt=target, events=events
    )
    return wire.decode(pb.Truth, payload)


def by_topic(records):
    out: dict[str, list] = {}
    for r in records:
        out.setdefault(r.topic, []).append(r)
    return out


# ---------------------------------------------------------------------------------------------------
# pure conversions


def test_view_topics_cannot_be_mistaken_for_wire_channels():
    assert views.is_view_topic("view/robot/r1/cloud")
    assert views.is_view_topic(views.TOPIC_MAP)
    for wire_channel in ("robot/r1/cloud", "truth", "clock", "robot/view/sense"):
        assert not views.is_view_topic(wire_channel)
        assert wire.message_type_for(wire_channel) is not None
    for topic in (
        views.topic_pose("r1"),
        views.topic_tf("r1"),
        views.topic_scan("r1"),
        views.topic_cloud("r1"),
        views.TOPIC_TARGET,
        views.TOPIC_SCENE,
        views.TOPIC_LOG,
    ):
        assert views.is_view_topic(topic)


def test_yaw_quaternion_hand_values():
    assert views.yaw_quaternion(0.0) == (0.0, 0.0, 0.0, 1.0)
    x, y, z, w = views.yaw_quaternion(math.pi / 2)
    assert (x, y) == (0.0, 0.0)
    assert z == pytest.approx(HALF) and w == pytest.approx(HALF)
    _, _, z, w = views.yaw_quaternion(math.pi)
    assert z == pytest.approx(1.0) and w == pytest.approx(0.0, abs=1e-12)


def test_robot_colours_follow_config_order_and_leave_red_to_the_target():
    ids = ("a", "b", "c")
    assert views.robot_color(ids, "a") == (31, 119, 180)
    assert views.robot_color(ids, "b") == (255, 127, 14)
    assert views.robot_color(ids, "c") == (44, 160, 44)
    assert views.TARGET_COLOR not in views.ROBOT_COLORS
    assert len(set(views.ROBOT_COLORS)) == len(views.ROBOT_COLORS)


def test_truth_gives_pose_transform_target_and_bodies():
    vb = views.ViewBuilder(views.ViewParams(("r1", "r2")))
    recs = by_topic(
        vb.take(
            "truth", truth(3, [("r1", (1.0, 2.0, math.pi / 2), False, 0), ("r2", (3.0, 4.0, 0.0), True, 0)])
        )
    )
    assert set(recs) == {
        "view/robot/r1/pose",
        "view/robot/r1/tf",
        "view/robot/r2/pose",
        "view/robot/r2/tf",
        "view/target/pose",
        "view/scene",
    }
    pose = recs["view/robot/r1/pose"][0]
    assert pose.stamp_ns == 300_000_000
    m = pose.message
    assert (m.frame_id, m.pose.position.x, m.pose.position.y, m.pose.position.z) == ("map", 1.0, 2.0, 0.0)
    assert m.pose.orientation.z == pytest.approx(HALF) and m.pose.orientation.w == pytest.approx(HALF)
    assert m.timestamp.ToNanoseconds() == 300_000_000
    tf = recs["view/robot/r2/tf"][0].message
    assert (tf.parent_frame_id, tf.child_frame_id) == ("map", "r2/base_link")
    assert (tf.translation.x, tf.translation.y, tf.rotation.w) == (3.0, 4.0, 1.0)
    target = recs["view/target/pose"][0].message
    assert (target.pose.position.x, target.pose.position.y) == (5.0, 6.0)
    scene = recs["view/scene"][0].message
    assert [e.id for e in scene.entities] == ["robot/r1", "robot/r2", "target"]
    cube = scene.entities[0].cubes[0]
    assert (cube.size.x, cube.size.y) == (0.511, 0.4)
    assert (cube.pose.position.x, cube.pose.position.y) == (1.0, 2.0)
    assert cube.color.r == pytest.approx(31 / 255) and cube.color.b == pytest.approx(180 / 255)
    assert scene.entities[1].texts[0].text == "r2 (stalled)"
    assert scene.entities[2].cylinders[0].size.x == pytest.approx(0.4)  # target radius 0.2 m
    # no target: no target pose, and the scene deletes the target entity
    recs = by_topic(vb.take("truth", truth(4, [("r1", (1.0, 2.0, 0.0), False, 0)], target=None)))
    assert "view/target/pose" not in recs
    assert [d.id for d in recs["view/scene"][0].message.deletions] == ["target"]


def test_laser_scan_is_in_the_robots_frame():
    vb = views.ViewBuilder(views.ViewParams(("r1",)))
    (rec,) = [
        r
        for r in vb.take("robot/r1/sense", sense("r1", 7, xyt=(1.5, -2.0, math.pi)))
        if r.topic != views.TOPIC_LOG
    ]
    assert rec.topic == "view/robot/r1/scan" and rec.stamp_ns == 700_000_000
    scan = rec.message
    assert scan.start_angle == pytest.approx(-math.pi / 2)
    assert scan.end_angle == pytest.approx(math.pi / 2)  # -90 deg + 2 beams of 90 deg
    assert list(scan.ranges) == [1.0, 2.0, 8.0]
    # in r1/base_link, which the robot's tf (map -> r1/base_link, from the truth) places
    assert scan.frame_id == views.robot_frame("r1") == "r1/base_link"
    assert (scan.pose.position.x, scan.pose.position.y, scan.pose.orientation.w) == (0.0, 0.0, 1.0)


def test_a_clouds_density_is_a_grid_in_the_robots_colour():
    from fleet.density import DensityGrid

    g = DensityGrid(-1.0, 2.0, 0.5, 3, 2)
    counts = np.array([[0, 1, 9], [4, 0, 0]], dtype=np.uint32)
    payload = wire.encode_cloud(
        tick=2, stamp_ns=200_000_000, robot_id="r2", xy=np.zeros((0, 2)), total_particles=14,
        live_particles=14, ess=1.0, entropy_nats=1.0, seen_fraction=0.0, force_xy=(0.0, 0.0),
        density=(g, counts),
    )  # fmt: skip
    vb = views.ViewBuilder(views.ViewParams(("r1", "r2")))
    recs = by_topic(vb.take("robot/r2/cloud", wire.decode(pb.Cloud, payload)))
    assert set(recs) == {"view/robot/r2/cloud", "view/robot/r2/density"}
    grid = recs["view/robot/r2/density"][0].message
    assert (grid.frame_id, grid.column_count, grid.cell_size.x, grid.cell_stride) == ("map", 3, 0.5, 8)
    assert (grid.pose.position.x, grid.pose.position.y) == (-1.0, 2.0)
    assert grid.timestamp.ToNanoseconds() == 200_000_000
    fields = {f.name: f.offset for f in grid.fields}
    assert fields == {"count": 0, "red": 4, "green": 5, "blue": 6, "alpha": 7}
    cells = np.frombuffer(grid.data, dtype=[("count", "<u4"), ("rgba", "u1", 4)]).reshape(2, 3)
    assert cells["count"].tolist() == counts.tolist()  # row 0 (lowest y) first, every particle
    assert (cells["rgba"][..., :3] == (255, 127, 14)).all()  # r2: orange
    assert (cells["rgba"][..., 3] == views.density_alpha(counts)).all()


def test_density_alpha_is_a_smoothed_wash_clear_where_no_particle_is_near():
    counts = np.zeros((5, 7), dtype=np.uint32)
    counts[2, 2] = 16
    s = views.smoothed(counts)
    assert s[2, 2] == 4.0 and s[1, 2] == s[2, 1] == 2.0 and s[1, 1] == 1.0 and s[2, 4] == 0.0
    assert s.sum() == 16.0  # nothing lost away from the edges
    a = views.density_alpha(counts)
    lo, hi = views.DENSITY_ALPHA
    assert a[2, 2] == hi and a[1, 1] == round(lo + (hi - lo) * 0.5) and a[2, 4] == 0 and a[0, 6] == 0
    # a cell half free draws at half the opacity, a wall cell not at all
    free = np.ones((5, 7))
    free[2, 2], free[1, 2] = 0.5, 0.0
    b = views.density_alpha(counts, free)
    assert b[2, 2] == round(hi / 2) and b[1, 2] == 0 and b[1, 1] == a[1, 1]
    assert not views.density_alpha(np.zeros((2, 2), dtype=np.uint32)).any()


def test_free_cells_is_the_share_of_each_view_cell_in_free_space():
    from fleet.density import DensityGrid

    blocked = np.zeros((4, 4), dtype=bool)
    blocked[:, 2:] = True  # the right half of the map is wall
    grid = Grid(blocked, 0.5)  # 2 m x 2 m
    free = views.free_cells(grid, DensityGrid(-1.0, 0.0, 1.0, 4, 2))  # a grid wider than the map
    assert free.tolist() == [[0.0, 1.0, 0.0, 0.0], [0.0, 1.0, 0.0, 0.0]]


def test_the_map_grid_sets_unknown_and_outside_cells_apart_from_walls():
    grid = Grid(np.array([[False, True, True, True]]), 0.5)
    kinds = np.array([[0, 1, 2, 3]], dtype=np.uint8)  # free, wall, unknown, outside
    g = views.map_grid(wire.encode_map(grid, kinds=kinds))
    cells = np.frombuffer(g.data, dtype=np.uint8).reshape(4, 5)
    assert cells[:, 0].tolist() == [wire.OCC_FREE, wire.OCC_WALL, wire.OCC_UNKNOWN, wire.OCC_OUTSIDE]
    assert cells[:, 1].tolist() == [242, 70, 150, 205]  # grey values, as rerun draws them
    assert len({*cells[:, 1].tolist()}) == 4 and (cells[:, 4] == 255).all()


def test_point_cloud_packs_xy_and_the_robot_colour():
    vb = views.ViewBuilder(views.ViewParams(("r1", "r2")))
    (rec,) = vb.take("robot/r2/cloud", cloud("r2", 2, [[1.0, 2.0], [3.5, -4.25]]))
    pc = rec.message
    assert rec.topic == "view/robot/r2/cloud"
    assert pc.point_stride == 16 and len(pc.data) == 32
    names = {f.name: (f.offset, f.type) for f in pc.fields}
    assert names["x"][0] == 0 and names["y"][0] == 4 and names["z"][0] == 8 and names["red"][0] == 12
    raw = np.frombuffer(pc.data, dtype=np.uint8).reshape(2, 16)
    xyz = raw[:, :12].copy().view("<f4")
    assert xyz.tolist() == [[1.0, 2.0, 0.0], [3.5, -4.25, 0.0]]
    assert raw[:, 12:].tolist() == [[255, 127, 14, 255]] * 2  # r2 is the second robot: orange


# ---------------------------------------------------------------------------------------------------
# events


def test_sight_events_are_edge_triggered_and_the_team_first_is_reported_once():
    ev = events.EventTracker(("r1", "r2"))
    seen = [(1, 3.0, math.radians(30.0), 0.0)]
    assert ev.take("robot/r1/sense", sense("r1", 4)) == []
    first = ev.take("robot/r1/sense", sense("r1", 5, fiducials=seen))
    assert [e.text for e in first] == [
        "r1: first observation of the target at t=0.5 s (range 3.00 m, bearing 30 deg)",
        "team: first observation of the target at t=0.5 s, by r1",
    ]
    assert all(e.stamp_ns == 500_000_000 and e.level == events.INFO for e in first)
    assert ev.take("robot/r1/sense", sense("r1", 6, fiducials=seen)) == []
    assert [e.text for e in ev.take("robot/r1/sense", sense("r1", 7))] == ["r1 lost sight of the target"]
    again = ev.take("robot/r1/sense", sense("r1", 9, fiducials=seen))
    assert [e.text for e in again] == ["r1 sees the target again (range 3.00 m, bearing 30 deg)"]
    r2 = ev.take("robot/r2/sense", sense("r2", 12, fiducials=seen))
    assert [e.text for e in r2] == [
        "r2: first observation of the target at t=1.2 s (range 3.00 m, bearing 30 deg)"
    ]


def test_map_cleared_is_reported_when_it_starts_not_every_tick():
    ev = events.EventTracker(("r1",))
    xy = [[0.0, 0.0]]
    out = ev.take("robot/r1/cloud", cloud("r1", 1, xy, events=["map_cleared"]))
    assert len(out) == 1 and out[0].level == events.WARNING and "map cleared" in out[0].text
    assert ev.take("robot/r1/cloud", cloud("r1", 2, xy, events=["map_cleared"])) == []
    assert ev.take("robot/r1/cloud", cloud("r1", 3, xy)) == []
    assert len(ev.take("robot/r1/cloud", cloud("r1", 4, xy, events=["map_cleared"]))) == 1
    # sight events come from the sensor frames; the brain's own flags are not repeated
    assert ev.take("robot/r1/cloud", cloud("r1", 5, xy, events=["target_seen"])) == []


def test_simulator_lines_and_unexplained_missed_commands():
    ev = events.EventTracker(("r1", "r2"))
    line = "missed command: r1 sent no cmd for tick 3; it holds still"
    stall = "t=0.400s tick 4: r2 stalled against a wall at (3.00, 4.00)"
    out = ev.take(
        "truth", truth(4, [("r1", (0, 0, 0), False, 1), ("r2", (3, 4, 0), True, 0)], events=[line, stall])
    )
    assert [(e.level, e.source, e.text) for e in out] == [
        (events.WARNING, "simserver", line),
        (events.WARNING, "simserver", stall),
    ]
    # the counter rose by 2 with no line to say why (realtime mode counts, it does not log)
    out = ev.take("truth", truth(5, [("r1", (0, 0, 0), False, 3), ("r2", (3, 4, 0), False, 0)]))
    assert [e.text for e in out] == ["r1: 2 missed commands (3 so far)"]


def clock(tick: int, final: bool = False) -> pb.Clock:
    return wire.decode(
        pb.Clock, wire.encode_clock(tick=tick, stamp_ns=tick * 100_000_000, last_tick=99, final=final)
    )


def test_a_process_that_leaves_and_the_run_goes_on_died():
    ev = events.EventTracker(("r1",))
    ev.take("clock", clock(12))
    assert ev.process_left("controller", "r1") == []  # not yet: the final clock may still be on its way
    assert ev.process_left("recorder", "rec") == []  # only the senders of the run count
    assert ev.take("clock", clock(12)) == []  # the same tick again says nothing
    (died,) = ev.take("clock", clock(13))  # the run went on without it
    assert (
        died.level == events.ERROR and died.source == events.ALIVE_SOURCE and died.stamp_ns == 1_200_000_000
    )
    assert died.text == "controller r1 died: its liveliness token went away at t=1.2 s, before the run ended"
    assert ev.take("clock", clock(14)) == [] and ev.finish() == []  # reported once
    assert views.event_from_log(views.log_message(died)) == died


def test_leaving_just_before_the_final_clock_is_a_normal_exit():
    # zenoh can deliver a token's removal ahead of the last data its owner published
    ev = events.EventTracker(("r1",))
    ev.take("clock", clock(99))
    ev.process_left("simserver", "sim")
    assert ev.take("clock", clock(100, final=True)) == []
    assert ev.finish() == []
    assert ev.process_left("controller", "r1") == [] and ev.finish() == []  # after the end


def test_a_token_that_comes_back_was_a_lost_link_not_a_death():
    ev = events.EventTracker(("r1",))
    ev.take("clock", clock(20))
    ev.process_left("simserver", "sim")
    assert ev.process_joined("simserver", "sim") == []  # back before the run went on: nothing to say
    assert ev.take("clock", clock(21)) == [] and ev.finish() == []
    ev.process_left("controller", "r1")
    (gone,) = ev.take("clock", clock(22))
    assert gone.level == events.ERROR and gone.stamp_ns == 2_100_000_000
    (back,) = ev.process_joined("controller", "r1")
    assert back.level == events.WARNING and back.stamp_ns == 2_200_000_000
    assert back.text.startswith("controller r1 is back at t=2.2 s")
    assert ev.process_joined("controller", "r1") == []


def test_a_process_that_leaves_and_no_final_clock_comes_died_at_the_end():
    ev = events.EventTracker(("r1",))
    ev.take("clock", clock(40))
    ev.process_left("simserver", "sim")
    (died,) = ev.finish()
    assert died.text.startswith("simserver died") and died.stamp_ns == 4_000_000_000


# ---------------------------------------------------------------------------------------------------
# MCAP


def decode_all(path: Path) -> dict[str, list]:
    out: dict[str, list] = {}
    with open(path, "rb") as f:
        for schema, channel, _message, decoded in make_reader(
            f, decoder_factories=[DecoderFactory()]
        ).iter_decoded_messages():
            assert schema is not None and type(decoded).DESCRIPTOR.full_name == schema.name
            out.setdefault(channel.topic, []).append((schema.name, decoded))
    return out


EXPECTED_SCHEMAS = {
    "view/map": "foxglove.Grid",
    "view/robot/r1/pose": "foxglove.PoseInFrame",
    "view/robot/r1/tf": "foxglove.FrameTransform",
    "view/robot/r1/scan": "foxglove.LaserScan",
    "view/robot/r1/cloud": "foxglove.PointCloud",
    "view/target/pose": "foxglove.PoseInFrame",
    "view/scene": "foxglove.SceneUpdate",
    "view/log": "foxglove.Log",
}


def test_view_records_decode_with_mcaps_protobuf_decoder(tmp_path):
    path = tmp_path / "views.mcap"
    log = McapLog(path, chunk_ns=1_000_000_000)
    vb = views.ViewBuilder(views.ViewParams(("r1",)))
    grid = Grid(np.array([[False, True, False], [False, False, False]]), 0.5, -1.0, 2.0)
    records = [vb.map_view(wire.encode_map(grid))]
    records += vb.take("truth", truth(0, [("r1", (1.0, 2.0, 0.0), False, 0)]))
    records += vb.take("robot/r1/sense", sense("r1", 0, fiducials=[(1, 2.0, 0.0, 0.0)]))
    records += vb.take("robot/r1/cloud", cloud("r1", 0, [[1.0, 1.0]]))
    for r in records:
        log.write(r.topic, type(r.message), r.message.SerializeToString(), r.stamp_ns)
    log.finish()
    decoded = decode_all(path)
    assert {t: names[0][0] for t, names in decoded.items()} == EXPECTED_SCHEMAS
    g = decoded["view/map"][0][1]
    assert (g.column_count, g.cell_size.x, g.pose.position.x, g.pose.position.y) == (3, 0.5, -1.0, 2.0)
    assert [f.name for f in g.fields] == ["occupancy", "red", "green", "blue", "alpha"]
    cells = np.frombuffer(g.data, dtype=np.uint8).reshape(6, 5)
    assert cells[:, 0].tolist() == [0, 100, 0, 0, 0, 0]  # row 0 (lowest y) first, blocked = 100
    assert cells[1, 1:].tolist() == [70, 70, 70, 255] and cells[0, 1:].tolist() == [242, 242, 242, 255]
    # the simulator's map comes back out of the view (what a replay serves)
    back = views.wire_map(g.SerializeToString())
    assert back == wire.encode_map(grid)
    assert wire.decode_map(back).blocked.tolist() == grid.blocked.tolist()
    texts = [m.message for _s, m in decoded["view/log"]]
    assert texts[0].startswith("r1: first observation of the target at t=0.0 s")
    # view channels are not wire channels: iter_log leaves them out unless asked
    assert [c for c, _p, _t in iter_log(path)] == []
    assert len(list(iter_log(path, views=True))) == len(records)


def test_recorder_writes_view_channels_beside_the_wire_ones(tmp_path):
    """The real Recorder over an in-memory bus: map queried once the simulator is up, views beside wire,
    and a controller that leaves while the run goes on is logged as dead. Views at 5 Hz of sim time
    (every second tick of 0.1 s); events on every tick."""
    cfg_path = tmp_path / "c.yaml"
    cfg_path.write_text(
        f"map: {{path: {A1}}}\nrobots:\n  - {{id: r1, start: {{x_m: 8.5, y_m: 1.1}}}}\n"
        f"logging: {{dir: {tmp_path}, view_hz: 5}}\n"
    )
    cfg = load_config(cfg_path, check_map=False)
    keys = Keys("t1")
    net = MemoryNetwork()
    out = tmp_path / "t1.mcap"
    grid = Grid(np.zeros((2, 2), dtype=bool), 1.0)
    rec_bus = MemoryBus(net)
    # the run below ends early (final clock at tick 3 of 10): a short drain timeout ends the recording
    recorder = Recorder(cfg, keys, rec_bus, out, _quiet_log(), StopFlag(), drain_timeout_s=0.5)
    done = threading.Thread(target=recorder.run)
    done.start()
    deadline = time.monotonic() + 10
    while keys.alive("recorder", "rec") not in net.alive and time.monotonic() < deadline:
        time.sleep(0.01)  # the recorder's token: it is subscribed
    sim, ctl = MemoryBus(net), MemoryBus(net)
    sim.serve(keys.map, lambda: wire.encode_map(grid))
    sim.declare_alive(keys.alive("simserver", "sim"))
    ctl.declare_alive(keys.alive("controller", "r1"))
    for k in range(3):
        sim.publish(
            keys.truth,
            wire.encode_truth(
                tick=k,
                stamp_ns=k * 10**8,
                robots=[("r1", (1.0, 1.0, 0.0), False, 0)],
                target_xyt=(2.0, 2.0, 0.0),
            ),
        )
        sim.publish(keys.clock, wire.encode_clock(tick=k, stamp_ns=k * 10**8, last_tick=9))
        if k == 1:
            ctl.close()  # the controller dies after tick 1; tick 2 goes on without it
    sim.publish(keys.clock, wire.encode_clock(tick=3, stamp_ns=3 * 10**8, last_tick=9, final=True))
    sim.close()
    done.join(20)
    assert not done.is_alive()
    report = LogReport()
    wire_channels = [c for c, _p, _t in iter_log(out, report)]
    assert wire_channels.count("truth") == 3 and wire_channels.count("clock") == 4
    decoded = decode_all(out)
    assert len(decoded["view/map"]) == 1
    assert len(decoded["view/robot/r1/pose"]) == 2 and len(decoded["view/scene"]) == 2  # ticks 0 and 2
    logs = [m for _s, m in decoded["view/log"]]
    assert [m.message.split(":")[0] for m in logs] == ["controller r1 died"]
    assert logs[0].timestamp.ToNanoseconds() == 1 * 10**8 and logs[0].name == events.ALIVE_SOURCE


def _quiet_log():
    import logging

    log = logging.getLogger("test-recorder")
    log.addHandler(logging.NullHandler())
    log.propagate = False
    return log


def test_the_tap_believes_only_the_runs_own_messages():
    """Garbage that happens to decode never reaches the log: a clock out of sequence (a forged final),
    a robot message naming another robot, a tick that is not newer than its channel's last."""
    from fleet.bus import Message
    from fleet.tools.taps.tap import RunTap

    keys = Keys("t")
    tap = RunTap(keys, _quiet_log())
    clock = keys.clock

    def take(key: str, payload: bytes) -> bool:
        return tap.decode(Message(key, payload)) is not None

    assert take(clock, wire.encode_clock(tick=0, stamp_ns=0, last_tick=9))
    assert not take(clock, pb.Clock(final=True).SerializeToString())  # 2 bytes from anyone
    assert not tap.final_seen
    cmd = wire.encode_command(tick=0, stamp_ns=0, robot_id="r1", linear_mps=0.1, angular_radps=0.0)
    assert take(keys.cmd("r1"), cmd)
    assert not take(keys.cmd("r1"), cmd)  # the same message again: a re-send, passed over
    assert tap.resent == 1
    again = wire.encode_command(tick=0, stamp_ns=0, robot_id="r1", linear_mps=0.5, angular_radps=0.0)
    assert not take(keys.cmd("r1"), again)  # another command for a tick already taken
    assert not take(keys.cmd("r2"), cmd)  # r1's command on r2's key
    assert not take(keys.cmd("r1"), b"\xff\xff\xff")  # does not decode
    assert take(clock, wire.encode_clock(tick=1, stamp_ns=10**8, last_tick=9))
    assert take(clock, wire.encode_clock(tick=2, stamp_ns=2 * 10**8, last_tick=9, final=True))
    assert tap.final_seen and tap.last_tick == 1
    assert (tap.count, tap.rejected, tap.malformed) == (4, 3, 1)
    assert tap.drops.counts == {"clock": 1, "robot/r1/cmd": 2, "robot/r2/cmd": 1}


def test_the_log_keeps_what_the_simulator_and_teammates_used():
    """A command that is not finite, or for a tick the simulator has not reached, is refused by the
    simulator; a share whose pose or target is not finite is dropped by its teammates: the tap refuses
    them too, so a forger's messages neither reach the log nor push the genuine ones out as "not newer"."""
    import math

    from fleet.bus import Message
    from fleet.tools.taps.tap import RunTap

    keys = Keys("t")
    tap = RunTap(keys, _quiet_log())

    def take(key: str, payload: bytes) -> bool:
        return tap.decode(Message(key, payload)) is not None

    def cmd(tick: int, v: float) -> bytes:
        return wire.encode_command(
            tick=tick, stamp_ns=tick * 10**8, robot_id="r1", linear_mps=v, angular_radps=0.0
        )

    assert take(keys.clock, wire.encode_clock(tick=0, stamp_ns=0, last_tick=99))
    assert not take(keys.cmd("r1"), cmd(0, math.nan))
    assert not take(keys.cmd("r1"), cmd(0, math.inf))
    assert not take(keys.cmd("r1"), cmd(30, 0.1))  # the simulator is at tick 0: held, never reached
    assert take(keys.cmd("r1"), cmd(0, 0.2))  # the genuine command of tick 0 is still newer
    assert take(keys.cmd("r1"), cmd(1, 0.2))  # one ahead of the newest clock: a command can outrun it
    share = pb.Share(tick=0, robot_id="r1", pose=pb.Pose2D(x_m=math.nan, y_m=1.0, theta_rad=0.0))
    assert not take(keys.share("r1"), share.SerializeToString())
    share = pb.Share(
        tick=0, robot_id="r1", pose=pb.Pose2D(x_m=1.0, y_m=1.0), target_seen=True, target_x_m=math.inf
    )
    assert not take(keys.share("r1"), share.SerializeToString())
    assert take(
        keys.share("r1"), pb.Share(tick=0, robot_id="r1", pose=pb.Pose2D(x_m=1.0)).SerializeToString()
    )
    tap.refuse_held()  # the run ends before tick 30
    assert tap.rejected == 5 and tap.drops.counts == {"robot/r1/cmd": 3, "robot/r1/share": 2}


def test_view_schemas_name_every_channel_a_run_writes():
    vb = views.ViewBuilder(views.ViewParams(("r1",)))
    records = [vb.map_view(wire.encode_map(Grid(np.zeros((2, 3), dtype=bool), 0.5)))]
    records += vb.take("truth", truth(0, [("r1", (1.0, 2.0, 0.0), False, 0)]))
    records += vb.take("robot/r1/sense", sense("r1", 0, fiducials=[(1, 2.0, 0.0, 0.0)]))
    from fleet.density import DensityGrid

    cloud_payload = wire.encode_cloud(
        tick=0, stamp_ns=0, robot_id="r1", xy=np.array([[1.0, 1.0]]), total_particles=1, live_particles=1,
        ess=1.0, entropy_nats=0.0, seen_fraction=0.0, force_xy=(0.0, 0.0),
        density=(DensityGrid(0.0, 0.0, 1.0, 2, 1), np.array([[1, 0]])),
    )  # fmt: skip
    records += vb.take("robot/r1/cloud", wire.decode(pb.Cloud, cloud_payload))
    schemas = views.view_schemas(("r1",))
    assert {r.topic for r in records} == set(schemas)
    assert all(isinstance(r.message, schemas[r.topic]) for r in records)


def test_commands_that_come_back_before_their_clocks_are_held_not_lost():
    """A recorder whose link dropped gets each publisher's missed messages back in that publisher's
    order, not in order across publishers: a controller's commands can arrive before the clocks they
    answer. They are held until the clock reaches them and then taken in tick order; a held command
    from a publisher other than the one the robot's commands come from (an insider writing ahead) is
    refused, and so is one whose tick the run never reaches."""
    from fleet.bus import Message
    from fleet.tools.taps.tap import RunTap

    keys = Keys("t")
    tap = RunTap(keys, _quiet_log())
    taken: list[tuple[str, int]] = []

    def take(key: str, payload: bytes, source: str = "sim") -> None:
        got = tap.decode(Message(key, payload, source))
        if got is None:
            return
        taken.append((got[0], int(got[1].tick)))  # type: ignore[attr-defined]
        if isinstance(got[1], pb.Clock):
            for held in tap.release():
                take(held.key, held.payload, held.source)

    def cmd(tick: int, v: float = 0.1) -> bytes:
        return wire.encode_command(
            tick=tick, stamp_ns=tick * 10**8, robot_id="r1", linear_mps=v, angular_radps=0.0
        )

    def clock(tick: int) -> bytes:
        return wire.encode_clock(tick=tick, stamp_ns=tick * 10**8, last_tick=99)

    take(keys.clock, clock(0))
    take(keys.cmd("r1"), cmd(0), "ctl")  # the controller's publisher: its commands are believed
    take(keys.cmd("r1"), cmd(5, 9.0), "stranger")  # ahead, from another publisher
    for t in (3, 4, 5):  # back from the controller's history before the clocks 1..4
        take(keys.cmd("r1"), cmd(t), "ctl")
    assert taken == [("clock", 0), ("robot/r1/cmd", 0)] and len(tap.held) == 3
    for t in (1, 2, 3, 4):
        take(keys.clock, clock(t))
    assert [t for ch, t in taken if ch == "robot/r1/cmd"] == [0, 3, 4, 5]
    assert tap.rejected == 0  # the stranger's command for 5 was replaced by the controller's
    take(keys.cmd("r1"), cmd(50, 9.0), "stranger")
    take(keys.clock, clock(49))
    assert tap.rejected == 1 and tap.drops.counts == {"robot/r1/cmd": 1}  # released, refused
    take(keys.cmd("r1"), cmd(90), "ctl")
    tap.refuse_held()  # the run ended at tick 49
    assert tap.rejected == 2 and not tap.held
