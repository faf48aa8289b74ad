"""The localization error a run reports (fleet.tools.observe.localization): the estimate, the odometry
and the truth paired by robot and tick whatever the order they come in, the trial rows, the summary
line, and the estimate drawn beside the true pose."""

from __future__ import annotations

import numpy as np
import pytest
from foxglove_schemas_protobuf import SceneUpdate_pb2 as fg_scene

from fleet import wire
from fleet.config import load_config
from fleet.proto import fleet_pb2 as pb
from fleet.tools.formats.mcaplog import SummaryBuilder
from fleet.tools.observe import views
from fleet.tools.observe.localization import LocalizationErrors
from fleet.tools.observe.metrics import TrialMetrics
from fleet.tools.run.summary import localization_line


def truth(tick: int, poses: dict[str, tuple[float, float]]) -> pb.Truth:
    t = pb.Truth(tick=tick, stamp_ns=tick * 100_000_000)
    for rid, (x, y) in poses.items():
        b = t.robots.add(id=rid)
        b.pose.x_m, b.pose.y_m = x, y
    return t


def cloud(tick: int, rid: str, estimate: tuple[float, float, float] | None) -> pb.Cloud:
    payload = wire.encode_cloud(
        tick=tick, stamp_ns=tick * 100_000_000, robot_id=rid, xy=np.zeros((0, 2), np.float32),
        total_particles=10, live_particles=10, ess=10.0, entropy_nats=1.0, seen_fraction=0.0,
        force_xy=(0.0, 0.0), pose_estimate=estimate,
    )  # fmt: skip
    return wire.decode(pb.Cloud, payload)


def sense(tick: int, rid: str, x: float, y: float) -> pb.SensorFrame:
    f = pb.SensorFrame(tick=tick, robot_id=rid)
    f.odom.x_m, f.odom.y_m = x, y
    return f


def test_errors_pair_by_robot_and_tick_in_any_order() -> None:
    loc = LocalizationErrors(["r1", "r2"])
    loc.take(cloud(0, "r1", (1.0, 1.0, 0.0)))  # before its truth
    loc.take(truth(0, {"r1": (1.3, 1.4), "r2": (5.0, 5.0)}))  # 0.5 m off
    loc.take(truth(1, {"r1": (2.0, 2.0), "r2": (5.0, 5.0)}))
    loc.take(cloud(1, "r2", (5.0, 5.1, 0.0)))  # after: 0.1 m off
    loc.take(cloud(1, "r1", (2.0, 2.0, 0.0)))  # on the spot
    loc.take(cloud(2, "r1", None))  # truth mode: no estimate, nothing to pair
    loc.take(cloud(3, "r9", (0.0, 0.0, 0.0)))  # a robot of no run: passed over
    assert loc.errors == {"r1": [pytest.approx(0.5), 0.0], "r2": [pytest.approx(0.1)]}
    assert loc.figures("r1") == (pytest.approx(0.25), pytest.approx(0.475))
    median, p95 = loc.figures()
    assert median == pytest.approx(0.1)  # of 0.5, 0, 0.1
    assert p95 == pytest.approx(0.46)  # numpy's linear interpolation: 0.1 + 0.9 * (0.5 - 0.1)


def test_without_estimates_the_odometry_is_what_the_robot_acts_on() -> None:
    loc = LocalizationErrors(["r1"])
    for k, (odom_x, true_x) in enumerate([(0.0, 0.0), (1.0, 1.2), (2.0, 2.6)]):
        loc.take(sense(k, "r1", odom_x, 0.0))
        loc.take(truth(k, {"r1": (true_x, 0.0)}))
    assert not loc.estimated
    assert loc.figures("r1") == (pytest.approx(0.2), pytest.approx(0.56))
    loc.take(cloud(3, "r1", (3.0, 0.0, 0.0)))
    loc.take(truth(3, {"r1": (3.0, 0.1)}))
    assert loc.estimated and loc.figures() == (pytest.approx(0.1), pytest.approx(0.1))  # the estimates', now


def test_trial_rows_summary_and_summary_line(root) -> None:
    rows_in = TrialMetrics(["r1", "r2"], 0.1)
    builder = SummaryBuilder(["r1", "r2"])
    for k in range(4):
        t = truth(k, {"r1": (float(k), 0.0), "r2": (0.0, float(k))})
        msgs: list[tuple[str, pb.Truth | pb.Cloud]] = [
            ("truth", t),
            ("robot/r1/cloud", cloud(k, "r1", (k + 0.1 * k, 0.0, 0.0))),
        ]
        msgs.append(("robot/r2/cloud", cloud(k, "r2", (0.0, float(k), 0.0))))
        for channel, m in msgs:
            rows_in.take(channel, m)
            builder.add(channel, m.SerializeToString(), int(m.stamp_ns), m)
    rows = {r["robot"]: r for r in rows_in.rows()}
    assert rows["r1"]["loc_error_median_m"] == pytest.approx(0.15)  # errors 0, 0.1, 0.2, 0.3
    assert rows["r2"]["loc_error_p95_m"] == 0.0
    assert rows["team"]["loc_error_median_m"] == pytest.approx(0.0)  # 0, 0, 0, 0, 0, 0.1, 0.2, 0.3
    s = builder.summary()
    assert s.localization_median_m == pytest.approx(0.0)
    demo = root / "configs" / "demo.yaml"
    assert localization_line(load_config(demo, check_map=False), s) is None  # truth, gps: nothing to say
    mcl = load_config(demo, ["controller.localization=mcl", "sim.body.odom=odom"], check_map=False)
    assert (
        localization_line(mcl, s) == f"  localization error  median 0.00 m, p95 {s.localization_p95_m:.2f} m"
    )
    gps = load_config(demo, ["controller.localization=mcl"], check_map=False)
    assert "noise-free odometry" in str(localization_line(gps, s))
    dead = load_config(demo, ["sim.body.odom=odom"], check_map=False)
    assert "dead reckoning" in str(localization_line(dead, s))


def test_the_views_draw_the_estimate_beside_the_true_body() -> None:
    vb = views.ViewBuilder(views.ViewParams(("r1",)))
    out = vb.take("robot/r1/cloud", cloud(0, "r1", (2.0, 3.0, 0.5)))
    scenes = [r.message for r in out if r.topic == views.TOPIC_SCENE]
    assert all(isinstance(m, fg_scene.SceneUpdate) for m in scenes)
    assert len(scenes) == 1
    (ent,) = scenes[0].entities  # type: ignore[attr-defined]
    assert ent.id == "estimate/r1" and ent.arrows[0].pose.position.x == 2.0
    assert not [r for r in vb.take("robot/r1/cloud", cloud(0, "r1", None)) if r.topic == views.TOPIC_SCENE]
