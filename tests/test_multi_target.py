"""Several intruders (paper section 6.7): the config, the simulator, one filter per target, the measures.

The pure parts one by one (the allocation rules against numbers worked out by hand, the world with two
targets, the filters of ``controller.multi``, the trial measures), and the bad configs that must be
one line and exit 2 before any process starts.
"""

from __future__ import annotations

import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from test_controller_brain import observe, room_grid, sensors

from controller.brain import Detection, Teammate
from controller.multi import MultiBrain, greedy_assignment, optimal_assignment, slots
from controller.params import BrainParams
from fleet.config import ConfigError, load_config
from fleet.proto import fleet_pb2 as pb
from fleet.tools.observe.metrics import TrialMetrics
from simserver.params import BodyParams, FiducialParams, LaserParams, TargetParams
from simserver.world import Pose, World

ROOT = Path(__file__).resolve().parents[1]
TWO = ROOT / "configs" / "two_targets.yaml"


# ---------------------------------------------------------------------------------------------- allocation
def test_assigned_takes_the_least_total_distance_first():
    # D[searcher, target]: r2-t1 (5) is the least, then r1-t2 (20); r3 is left over for the pooled field
    cost = np.array([[10.0, 20.0], [5.0, 30.0], [12.0, 25.0]])
    assert greedy_assignment(cost) == {1: 0, 0: 1}
    # more targets than searchers: the one searcher takes its nearest
    assert greedy_assignment(np.array([[7.0, 3.0, 9.0]])) == {0: 1}


def test_optimal_gives_the_spread_cloud_the_extra_searchers():
    # 4 searchers, 2 targets: one each, the 2 extra by spread 300 : 100 -> quotas 1.5 / 0.5 -> 2 and 1
    # by largest remainder (a tie of remainders goes to the earlier target)
    assert slots([300.0, 100.0], 4) == [3, 1]
    assert slots([100.0, 300.0], 4) == [2, 2]  # 0.5 / 1.5: the tie of remainders to t1
    assert slots([100.0, 500.0], 4) == [1, 3]  # 0.33 / 1.67
    assert slots([1.0, 1.0], 4) == [2, 2]
    # the cost matrix: t1's columns twice (slots [2, 1]); the least total is r1,r2 -> t1, r3 -> t2 (1+2+1)
    cost = np.array([[1.0, 9.0], [2.0, 8.0], [6.0, 1.0]])
    assert optimal_assignment(cost, [10.0, 1.0]) == {0: 0, 1: 0, 2: 1}
    # an even spread: one each, and the matrix decides who: r2 -> t1 (2) and r1 -> t2 (3) beat 1 + 8
    assert optimal_assignment(np.array([[1.0, 3.0], [2.0, 8.0]]), [1.0, 1.0]) == {0: 1, 1: 0}


# ---------------------------------------------------------------------------------------------- the config
def _write(tmp_path: Path, text: str) -> Path:
    p = tmp_path / "c.yaml"
    p.write_text(text.replace("MAP", str(ROOT / "configs" / "maps" / "b1_office.yaml")))
    return p


BASE = """map: {path: MAP}
robots:
  - {id: r1, start: {x_m: 11.0, y_m: 5.75, theta_deg: 180}}
  - {id: r2, start: {x_m: 13.0, y_m: 5.75, theta_deg: 0}}
targets:
"""


@pytest.mark.parametrize(
    "targets, field, words",
    [
        ("  - {id: t1, fiducial_id: 1}\n  - {id: t1, fiducial_id: 2}\n", "targets[1].id", "duplicate id"),
        (
            "  - {id: t1, fiducial_id: 3}\n  - {id: t2, fiducial_id: 3}\n",
            "targets[1].fiducial_id",
            "duplicate",
        ),
        (
            "  - {id: t1, fiducial_id: 1}\n  - {id: t2, fiducial_id: 2, start: {x_m: 0.0, y_m: 0.0}}\n",
            "targets[1].start",
            "wall",
        ),
        (
            "  - {id: t1, fiducial_id: 1, start: {x_m: 11.3, y_m: 5.75}}\n  - {id: t2, fiducial_id: 2}\n",
            "targets[0].start",
            "on robot r1",
        ),
    ],
)
def test_bad_targets_are_one_line(tmp_path, targets, field, words):
    with pytest.raises(ConfigError) as err:
        load_config(_write(tmp_path, BASE + targets))
    text = str(err.value)
    assert "\n" not in text and field in text and words in text, text


def test_target_beside_targets_is_refused_and_target_alone_still_reads(tmp_path):
    text = BASE + "  - {id: t1, fiducial_id: 1}\n  - {id: t2, fiducial_id: 2}\ntarget: {speed_mps: 0.1}\n"
    with pytest.raises(ConfigError, match="given beside targets"):
        load_config(_write(tmp_path, text))
    one = load_config(ROOT / "configs" / "demo.yaml")
    assert not one.multi_target and [t.id for t in one.target_list] == ["t1"] and one.targets == ()
    two = load_config(TWO)
    assert two.multi_target and [(t.id, t.fiducial_id) for t in two.target_list] == [("t1", 1), ("t2", 2)]
    assert two.target == two.targets[0]


def test_a_bad_targets_config_exits_2_before_any_process(tmp_path):
    bad = _write(tmp_path, BASE + "  - {id: t1, fiducial_id: 1}\n  - {id: t2, fiducial_id: 1}\n")
    out = subprocess.run(
        [sys.executable, "-m", "fleet", "run", str(bad)], capture_output=True, text=True, cwd=tmp_path
    )
    assert out.returncode == 2
    lines = [ln for ln in out.stderr.splitlines() if ln.strip()]
    assert len(lines) == 1 and "targets[1].fiducial_id" in lines[0], out.stderr


# ---------------------------------------------------------------------------------------------- the world
def _world(extra: bool, t2_xy: tuple[float, float] = (5.0, 3.5)) -> World:
    g = room_grid()
    fid = FiducialParams(range_max_id_m=2.0)
    t1 = TargetParams(behaviour="waypoints", waypoints=((1.0, 1.0),), id="t1", fiducial_id=1)
    t2 = TargetParams(behaviour="waypoints", waypoints=((5.0, 1.0),), id="t2", fiducial_id=7)
    return World(
        g,
        [("r1", Pose(3.0, 2.2, math.pi / 2))],
        Pose(2.0, 3.5, 0.0),
        BodyParams(),
        LaserParams(),
        fid,
        t1,
        0.1,
        np.random.default_rng(3),
        extra_targets=[(t2, Pose(*t2_xy, 0.0))] if extra else [],
    )


def test_the_world_moves_both_and_reports_each_by_its_id():
    world = _world(True)
    sense = world.sense()[0]
    # the robot faces +y: t1 at (2.0, 3.5) is 1.64 m off (id readable), t2 at (5.0, 3.5) 2.39 m (beyond 2 m)
    assert sorted(f.fiducial_id for f in sense.fiducials) == [-1, 1]
    far = next(f for f in sense.fiducials if f.fiducial_id == -1)
    assert far.range_m == pytest.approx(math.hypot(2.0, 1.3))
    targets = world.targets()
    assert [(t[0], t[1], t[4]) for t in targets] == [("t1", 1, ["r1"]), ("t2", 7, ["r1"])]
    one = _world(False)
    assert one.targets() == []  # one target: nothing new on the wire
    for _ in range(40):
        world.sense(), one.sense()
        world.step({"r1": (0.0, 0.0)}), one.step({"r1": (0.0, 0.0)})
    # both moved to their waypoints; the first target's path is the one it has without the second
    assert world.truth()[1] == one.truth()[1]
    t2 = world.targets()[1][2]
    assert t2.y_m < 3.0  # heading for (5, 1) at 0.3 m/s, after turning to it


# ---------------------------------------------------------------------------------------------- the filters
def _brain(**kw) -> MultiBrain:
    g = room_grid()
    params = BrainParams(particles=600, force_subset=60, **kw)
    return MultiBrain(
        g,
        ~g.blocked,
        params,
        sensors(),
        np.random.default_rng(0),
        None,
        [("t1", 1), ("t2", 2)],
        ["r1", "r2"],
        "r1",
    )


def test_negative_information_clears_every_filter_and_a_detection_only_its_own():
    brain = _brain()
    res = brain.step(observe(brain.grid, 0, 1.0, 2.2, 0.0), [])
    live = [t.live for t in res.targets]
    assert all(0 < n < 600 for n in live)  # both clouds lost what the robot saw
    # t2 seen 2 m ahead: only t2's filter gathers there, t1's keeps spreading outside the footprint
    det = Detection(target_id=2, range_m=2.0, bearing_rad=0.0, heading_rad=0.0)
    res = brain.step(observe(brain.grid, 1, 1.0, 2.2, 0.0, dets=[det]), [])
    t1, t2 = (t.cloud_xy.astype(float) for t in res.targets)
    assert np.median(np.hypot(t2[:, 0] - 3.0, t2[:, 1] - 2.2)) < 0.5
    assert np.median(np.hypot(t1[:, 0] - 3.0, t1[:, 1] - 2.2)) > 1.0
    assert [t.own_xy is not None for t in res.targets] == [False, True]
    assert "target_seen t2" in res.events


def test_an_unidentified_detection_goes_to_the_filter_that_explains_it():
    brain = _brain()
    g = brain.grid
    brain.step(observe(g, 0, 1.0, 2.2, 0.0), [])
    det = Detection(target_id=1, range_m=2.0, bearing_rad=0.0, heading_rad=0.0)
    brain.step(observe(g, 1, 1.0, 2.2, 0.0, dets=[det]), [])  # t1 now sits at (3.0, 2.2)
    far = Detection(target_id=-1, range_m=2.1, bearing_rad=0.0, heading_rad=0.0)  # beyond the id range
    res = brain.step(observe(g, 2, 1.0, 2.2, 0.0, dets=[far]), [])
    assert [t.own_xy is not None for t in res.targets] == [True, False]


def test_a_teammates_observation_reweights_only_its_target_and_allocations_all_run():
    for allocation in ("none", "pooled", "assigned", "optimal"):
        brain = _brain(allocation=allocation, comm_mode="pose")
        g = brain.grid
        mate = Teammate(
            "r2", 5.0, 2.2, math.pi, math.pi, 0.5, 1.0, None, None, targets=((None, None), ((4.0, 1.0), None))
        )
        res = brain.step(observe(g, 0, 1.0, 2.2, 0.0), [mate])
        t1, t2 = (t.cloud_xy.astype(float) for t in res.targets)
        assert np.median(np.hypot(t2[:, 0] - 4.0, t2[:, 1] - 1.0)) < 0.6, allocation
        assert np.median(np.hypot(t1[:, 0] - 4.0, t1[:, 1] - 1.0)) > 1.0, allocation
        assert math.isfinite(res.linear_mps) and math.isfinite(res.angular_radps)
        if allocation == "none":
            assert brain.assigned_to == ""
        if allocation in ("assigned", "optimal"):
            # r2 stands next to t2's tight cloud: r1 gets t1
            assert brain.assigned_to == "t1", allocation


# ---------------------------------------------------------------------------------------------- measures
def _truth(tick: int, seen1: list[str], seen2: list[str]) -> pb.Truth:
    t = pb.Truth(tick=tick, target_present=True)
    t.robots.add(id="r1")
    t.targets.add(id="t1", fiducial_id=1, seen_by=seen1)
    t.targets.add(id="t2", fiducial_id=2, seen_by=seen2)
    return t


def test_per_target_measures_in_the_team_row():
    m = TrialMetrics(["r1"], 0.1)
    # ten ticks: t1 seen at ticks 2-5 and 8, t2 first at tick 6 and 6-7; t2's filter cleared at tick 4
    for k in range(10):
        m.take("truth", _truth(k, ["r1"] if k in (2, 3, 4, 5, 8) else [], ["r1"] if k in (6, 7) else []))
    c = pb.Cloud(tick=4, robot_id="r1")
    c.targets.add(target_id="t2", events=["map_cleared"])
    m.take("robot/r1/cloud", c)
    team = m.rows()[-1]
    assert team["first_seen_s@t1"] == 0.2 and team["first_seen_s@t2"] == 0.6
    assert team["tracked_share@t1"] == pytest.approx(5 / 8)  # ticks 2..9: 8, seen in 5
    assert team["tracked_share@t2"] == pytest.approx(2 / 4)  # ticks 6..9: 4, seen in 2
    assert team["tracked_share_all"] == pytest.approx(7 / 12)
    assert team["all_seen_s"] == 0.6 and team["targets_seen"] == 2
    assert team["map_cleared_s@t2"] == 0.4 and team["map_cleared_s@t1"] is None
    never = TrialMetrics(["r1"], 0.1)
    for k in range(10):
        never.take("truth", _truth(k, ["r1"] if k == 3 else [], []))
    row = never.rows()[-1]
    assert row["all_seen_s"] == row["limit_s"] == 1.0 and row["targets_seen"] == 1
    assert "all_seen_s" not in TrialMetrics(["r1"], 0.1).rows()[-1]  # one target: no new columns
