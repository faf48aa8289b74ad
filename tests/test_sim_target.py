"""The target's behaviours (simserver.target via World): scripted waypoints, none, the paper's random-goal
wanderer on every real floorplan, and the evader."""

from __future__ import annotations

import itertools
import math
from pathlib import Path

import numpy as np
import pytest

from fleet.grid import Grid
from fleet.maps import load_map
from simserver.params import BodyParams, FiducialParams, LaserParams, TargetParams
from simserver.world import Pose, World, random_poses

MAPS = Path(__file__).resolve().parents[2] / "shared" / "maps"
B1_OFFICE = Path(__file__).resolve().parents[1] / "configs" / "maps" / "b1_office.yaml"


def world_of(grid, robots, target, params, rng_seed=0, dt_s=0.1):
    return World(
        grid,
        robots,
        target,
        BodyParams(),
        LaserParams(),
        FiducialParams(),
        params,
        dt_s,
        np.random.default_rng(rng_seed),
    )


def longest_hold_s(world, ticks: int) -> tuple[float, list[str]]:
    """Step ``world`` ``ticks`` times with no commands: the longest unbroken time the target was held
    by a searcher (s) and the world's events."""
    run = longest = 0
    events: list[str] = []
    for _ in range(ticks):
        events += world.step({})
        run = run + 1 if world.target_status().held_by else 0
        longest = max(longest, run)
    return longest * world.dt_s, events


def box(rows, cols, cell_m):
    blocked = np.zeros((rows, cols), dtype=bool)
    blocked[0, :] = blocked[-1, :] = True
    blocked[:, 0] = blocked[:, -1] = True
    return blocked


def disc_clearance_m(blocked: np.ndarray, cell_m: float, x: float, y: float, reach_m: float) -> float:
    """Distance from (x, y) to the nearest blocked square within reach_m (brute force; inf if none)."""
    r0, c0 = int(y // cell_m), int(x // cell_m)
    k = math.ceil(reach_m / cell_m) + 1
    rows, cols = blocked.shape
    rr, cc = np.mgrid[r0 - k : r0 + k + 1, c0 - k : c0 + k + 1]
    inside = (rr >= 0) & (rr < rows) & (cc >= 0) & (cc < cols)
    wall = np.ones(rr.shape, dtype=bool)
    wall[inside] = blocked[rr[inside], cc[inside]]
    if not wall.any():
        return math.inf
    lo_x, lo_y = cc[wall] * cell_m, rr[wall] * cell_m
    dx = np.maximum(np.maximum(lo_x - x, x - (lo_x + cell_m)), 0.0)
    dy = np.maximum(np.maximum(lo_y - y, y - (lo_y + cell_m)), 0.0)
    return float(np.sqrt(dx * dx + dy * dy).min())


def test_waypoints_are_followed_exactly():
    grid = Grid(box(100, 100, 0.05), 0.05)
    params = TargetParams(behaviour="waypoints", waypoints=((3.0, 1.0), (3.0, 3.0)), speed_mps=0.3)
    world = world_of(grid, [], Pose(1.0, 1.0, 0.0), params)
    # 2 m at 0.3 m/s: 66 ticks of 0.03 m, then the last 0.02 m (the speed is capped to land on the point)
    for _ in range(67):
        world.step({})
    _, t = world.truth()
    assert (t.x_m, t.y_m, t.theta_rad) == pytest.approx((3.0, 1.0, 0.0), abs=1e-9)
    # turn on the spot to face (3, 3): 90 deg at 90 deg/s is 10 ticks of 9 deg
    for _ in range(10):
        world.step({})
    _, t = world.truth()
    assert (t.x_m, t.y_m, t.theta_rad) == pytest.approx((3.0, 1.0, math.pi / 2), abs=1e-9)
    for _ in range(67):
        world.step({})
    _, t = world.truth()
    assert (t.x_m, t.y_m) == pytest.approx((3.0, 3.0), abs=1e-9)
    assert world.target_status().goals_reached == 1
    for _ in range(5):  # the last waypoint: it stays
        world.step({})
    assert world.truth()[1] == t
    assert world.target_status().goals_reached == 2


def test_no_target():
    grid = Grid(box(100, 100, 0.05), 0.05)
    world = world_of(grid, [("r1", Pose(2.5, 2.5, 0.0))], None, TargetParams(behaviour="none"))
    world.step({"r1": (0.2, 0.0)})
    assert world.truth()[1] is None
    assert world.target_status() is None
    assert world.sense()[0].fiducials == ()
    with pytest.raises(ValueError, match="target_start"):
        world_of(grid, [("r1", Pose(2.5, 2.5, 0.0))], None, TargetParams(behaviour="wander"))


def test_a_new_goal_after_the_interval_or_on_arrival():
    # a long corridor: most goals are farther than 5 s of travel, so the interval decides
    grid = Grid(box(40, 800, 0.05), 0.05)  # 40 m x 2 m
    params = TargetParams(goal_interval_s=5.0)
    world = world_of(grid, [], Pose(20.0, 1.0, 0.0), params, rng_seed=3)
    changes = []  # (tick at which the new goal was chosen, goals reached by then)
    goal = None
    for tick in range(600):  # 60 s
        world.step({})
        s = world.target_status()
        if s.goal_xy != goal:
            changes.append((tick, s.goals_reached))
            goal = s.goal_xy
    by_interval = 0
    for (t0, n0), (t1, n1) in itertools.pairwise(changes):
        if n1 == n0:  # not reached: replaced exactly goal_interval_s = 50 ticks after it was set
            assert t1 - t0 == 50
            by_interval += 1
        else:
            assert n1 == n0 + 1 and t1 - t0 <= 50
    assert by_interval >= 5
    assert world.target_status().goals_set == len(changes)


@pytest.mark.parametrize("name", ["cave", "autolab", "hospital_section"])
def test_wanderer_never_enters_a_wall_and_keeps_reaching_goals(name):
    # the paper's intruder with its defaults (0.3 m/s, a new goal every 30 s), on the native-resolution map
    grid = load_map(MAPS / f"{name}.yaml").grid
    params = TargetParams()
    rng = np.random.default_rng(11)
    (start,) = random_poses(grid, None, 1, params.radius_m + params.clearance_m + 0.1, rng)
    world = World(grid, [], start, BodyParams(), LaserParams(), FiducialParams(), params, 0.1, rng)
    min_clear = math.inf
    squares = set()
    reached_at = []
    for tick in range(10_000):
        world.step({})
        _, t = world.truth()
        min_clear = min(
            min_clear, disc_clearance_m(grid.blocked, grid.cell_m, t.x_m, t.y_m, params.radius_m + 0.05)
        )
        squares.add((int(t.x_m), int(t.y_m)))
        n = world.target_status().goals_reached
        if n > len(reached_at):
            reached_at.append(tick)
    status = world.target_status()
    assert min_clear >= params.radius_m  # the disc never overlapped a wall pixel of the native map
    # 1000 s: one goal at the start and at least one per 30 s; many reached, and still reached late on
    assert status.goals_set >= 1000 // 30
    assert status.goals_reached >= 8
    assert sum(t >= 5_000 for t in reached_at) >= 3
    assert len(squares) >= 40  # it gets around: distinct 1 m squares visited


def test_evader_runs_away_from_a_searcher_it_sees():
    grid = Grid(box(40, 800, 0.05), 0.05)  # 40 m x 2 m corridor
    params = TargetParams(behaviour="evade", goal_interval_s=1000.0)
    world = world_of(grid, [("r1", Pose(5.0, 1.0, 0.0))], Pose(10.0, 1.0, 0.0), params, rng_seed=5)
    for _ in range(100):  # 10 s; the searcher stands still, 5 m away
        world.step({})
    _, t = world.truth()
    # it sees the searcher and keeps heading for the cell within 5 m of path farthest from it
    assert t.x_m > 12.0
    for _ in range(200):
        world.step({})
    _, t = world.truth()
    assert t.x_m > 5.0 + params.sight_range_m  # it ran until the searcher was out of sight
    # the searcher gives chase at 0.2 m/s: after another 60 s the target is still ahead and in the far half
    for _ in range(600):
        world.step({"r1": (0.2, 0.0)})
    robots, t = world.truth()
    assert robots["r1"].x_m > 15.0
    assert t.x_m > robots["r1"].x_m + 1.0 and t.x_m > 25.0


def test_waypoints_loop_goes_round_again():
    grid = Grid(box(100, 100, 0.05), 0.05)
    square = ((2.0, 1.0), (2.0, 2.0), (1.0, 2.0), (1.0, 1.0))
    params = TargetParams(behaviour="waypoints", waypoints=square, waypoints_loop=True, speed_mps=0.5)
    world = world_of(grid, [], Pose(1.0, 1.0, 0.0), params)
    # each 1 m side takes 20 ticks of 0.05 m and each 90 degree corner 10 ticks of 9 degrees; it starts
    # facing the first waypoint, so two laps are 8 sides and 7 corners
    for _ in range(8 * 20 + 7 * 10):
        world.step({})
    _, t = world.truth()
    assert (t.x_m, t.y_m) == pytest.approx((1.0, 1.0), abs=1e-9)
    assert world.target_status().goals_reached == 7  # an arrival counts when the next command is made
    world.step({})
    assert world.target_status().goals_reached == 8
    assert world.target_status().goal_xy == (2.0, 1.0)


def test_a_target_blocked_by_a_robot_stops_at_it_and_a_wanderer_gives_up():
    # a 20 m corridor 1 m wide (free y in [0.05, 1.05]); r1 stands across it, its box centred at
    # (12, 0.55) spanning x in [11.8, 12.2], leaving gaps of 0.24 m: the 0.4 m disc cannot pass
    blocked = np.zeros((22, 400), dtype=bool)
    blocked[0, :] = blocked[-1, :] = True
    blocked[:, 0] = blocked[:, -1] = True
    grid = Grid(blocked, 0.05)
    across = ("r1", Pose(12.0, 0.55 - 0.04465, -math.pi / 2))
    params = TargetParams(behaviour="waypoints", waypoints=((16.0, 0.55),))
    world = world_of(grid, [across], Pose(8.0, 0.55, 0.0), params)
    events = []
    for _ in range(300):
        events += world.step({})
    _, t = world.truth()
    # scripted: it drives up to the robot and stays there, in contact, reported once
    assert t.x_m == pytest.approx(11.8 - 0.2, abs=1e-6) and t.x_m <= 11.8 - 0.2
    assert sum("the target collided with robot r1" in e for e in events) == 1


def test_a_wanderer_keeps_out_of_a_searcher_parked_in_its_way_and_turns_back():
    """The searcher stands across a 1 m corridor: the wanderer stops short of it (no contact), waits at
    most ``stuck_s`` (2 s) and then plans round it, which here means back the way it came."""
    blocked = np.zeros((22, 400), dtype=bool)
    blocked[0, :] = blocked[-1, :] = True
    blocked[:, 0] = blocked[:, -1] = True
    grid = Grid(blocked, 0.05)
    across = ("r1", Pose(12.0, 0.55 - 0.04465, -math.pi / 2))
    params = TargetParams(goal_interval_s=1000.0)
    held_in: list[int] = []
    for seed, start_x in [(1, 11.0), (2, 11.0), (3, 11.3), (4, 11.3), (5, 11.0)]:
        # 11.3: the robot's centre 0.7 m ahead, well inside avoid_m, and it still gets away
        world = world_of(grid, [across], Pose(start_x, 0.55, 0.0), params, rng_seed=seed)
        events: list[str] = []
        held_run = longest = 0
        goals_when_held = -1
        far = 0.0
        for _ in range(1200):
            events += world.step({})
            s = world.target_status()
            if s.held_by == "r1" and held_run == 0:
                goals_when_held = s.goals_set
            elif not s.held_by and held_run:
                # the robot never moves: the target got free by taking a new goal, round it or back
                assert s.goals_set > goals_when_held, seed
                if seed not in held_in:
                    held_in.append(seed)
            held_run = held_run + 1 if s.held_by == "r1" else 0
            longest = max(longest, held_run)
            far = max(far, 12.0 - world.truth()[1].x_m)
        assert not any("collided" in e for e in events), (seed, events)  # it never touched the robot
        assert longest * 0.1 <= params.stuck_s + 0.1 + 1e-9, seed  # never held longer than stuck_s
        assert far > 3.0, seed  # it went off elsewhere, not pressed against the robot
    assert len(held_in) >= 2, held_in  # the robot did stand in its way in these runs


def test_a_wanderer_held_by_a_searcher_between_it_and_the_door_goes_round_it():
    """From a B1 trial (configs/b1_office, seed 5, no coordination): the target in the room east of
    the ring's south-east corridor, a searcher parked 0.99 m from it between it and the room's door,
    watching it. Most random goals are outside the room, so the path round the searcher's disc heads
    for the door past it; aiming along that path by line of sight on the bare planning grid cut back
    through the searcher, and the target stood held for 32 to 42 s. It must be held at most
    ``stuck_s`` at a time, and get past."""
    grid = load_map(B1_OFFICE).grid
    params = TargetParams(goal_interval_s=1000.0)
    searcher = ("r1", Pose(14.68, 12.67, math.radians(-157)))
    for seed in range(5):
        world = world_of(grid, [searcher], Pose(13.75, 12.33, math.radians(-6)), params, rng_seed=seed)
        held_s, _ = longest_hold_s(world, 600)
        assert held_s <= params.stuck_s + 0.1 + 1e-9, (seed, held_s)


def test_a_wanderer_passes_a_searcher_abeam_without_being_held():
    """From a B1 trial (configs/b1_office, seed 20, pose): the target in the ring's north corridor
    heading west, two searchers parked just south of it in the opening of a north-south corridor,
    one 0.99 m off at 61 degrees. Its path west runs past that searcher about 0.9 m abeam; a cone of
    60 degrees around the heading held it there for 10 s, the lane its body sweeps does not."""
    grid = load_map(B1_OFFICE).grid
    params = TargetParams(goal_interval_s=1000.0)
    searchers = [("r1", Pose(18.57, 14.06, math.radians(98))), ("r2", Pose(17.63, 14.21, math.radians(61)))]
    for seed in range(8):
        world = world_of(grid, searchers, Pose(18.10, 15.08, math.radians(-179)), params, rng_seed=seed)
        held_s, events = longest_hold_s(world, 600)
        assert held_s <= params.stuck_s + 0.1 + 1e-9, (seed, held_s)
        assert not any("collided" in e for e in events), (seed, events)


def test_a_wanderer_in_a_door_with_a_searcher_beside_its_far_side_gets_out():
    """From a B1 trial (configs/b1_office, seed 6, pose): the target in the 1 m door of a room north
    of the ring's north corridor, heading out; a searcher 0.93 m off, beside the door's far side.
    The way out south passes 0.48 m from the searcher's centre: too near for the target's body and
    the searcher's. Planning round the searcher only on its own side left that squeeze open, and the
    target, aiming a short step down it, stood held in the door for 36 to 40 s. With every cell within
    the lane width of the searcher blocked for the plan, it goes back into the room or round."""
    grid = load_map(B1_OFFICE).grid
    params = TargetParams(goal_interval_s=1000.0)
    searchers = [("r1", Pose(8.46, 14.72, 0.0)), ("r2", Pose(14.69, 14.74, math.radians(40)))]
    for seed in range(4):
        world = world_of(grid, searchers, Pose(15.19, 15.52, math.radians(-95)), params, rng_seed=seed)
        held_s, events = longest_hold_s(world, 400)
        assert held_s <= params.stuck_s + 0.1 + 1e-9, (seed, held_s)
        assert not any("collided" in e for e in events), (seed, events)


def test_the_compiled_body_ahead_test_picks_what_the_array_steps_picked():
    """``nearest_ahead`` against the numpy steps it replaced, on random bodies round the target."""
    from simserver.target import nearest_ahead

    rng = np.random.default_rng(3)
    picked = 0
    for _ in range(2000):
        k = int(rng.integers(0, 6))
        bodies = rng.uniform(-2.0, 2.0, (k, 2))
        x, y, heading = (float(v) for v in rng.uniform(-0.5, 0.5, 3))
        leg_m, avoid_m, lane_m = float(rng.uniform(0.0, 1.5)), 1.5, 0.62
        dx, dy = bodies[:, 0] - x, bodies[:, 1] - y
        along = dx * math.cos(heading) + dy * math.sin(heading)
        across = dy * math.cos(heading) - dx * math.sin(heading)
        off_leg = np.hypot(np.maximum(along - leg_m, 0.0), across)
        dist = np.hypot(dx, dy)
        ahead = np.flatnonzero((dist < avoid_m) & (along > 0.0) & (off_leg < lane_m))
        want = int(ahead[np.argmin(dist[ahead])]) if ahead.size else -1
        got = nearest_ahead(bodies, x, y, math.cos(heading), math.sin(heading), leg_m, avoid_m, lane_m)
        assert got == want
        picked += want >= 0
    assert picked > 200
