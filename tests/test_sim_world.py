"""simserver.world: random starts, the tick clock, determinism, the frames the node publishes, crowds of
bodies that collide without overlapping, and the benchmark's output shape."""

from __future__ import annotations

import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from fleet.grid import Grid, distance_transform_m, flood_fill
from fleet.maps import load_map
from simserver.bench import bench_sim
from simserver.params import BodyParams, FiducialParams, LaserParams, TargetParams
from simserver.world import Pose, World, random_poses, warm_up

MAPS = Path(__file__).resolve().parents[2] / "shared" / "maps"


def two_rooms() -> Grid:
    """10 m x 5 m at 0.05 m: two rooms joined by a 1 m door in the wall at x = 5 m."""
    blocked = np.zeros((100, 200), dtype=bool)
    blocked[0, :] = blocked[-1, :] = True
    blocked[:, 0] = blocked[:, -1] = True
    blocked[:, 100] = True
    blocked[40:60, 100] = False
    return Grid(blocked, 0.05)


def make(grid, robots, target, seed=0, **kw):
    return World(
        grid,
        robots,
        target,
        kw.get("body", BodyParams()),
        kw.get("laser", LaserParams()),
        FiducialParams(),
        kw.get("target_params", TargetParams()),
        kw.get("dt_s", 0.1),
        np.random.default_rng(seed),
    )


def test_random_poses_are_clear_apart_and_mutually_reachable():
    grid = load_map(MAPS / "hospital_section.yaml").grid
    clearance = BodyParams().radius_m + 0.05
    poses = random_poses(grid, None, 12, clearance, np.random.default_rng(4))
    assert len(poses) == 12
    edt = distance_transform_m(grid.blocked, grid.cell_m)
    rc = [tuple(int(v) for v in grid.cell_of(p.x_m, p.y_m)) for p in poses]
    for r, c in rc:  # centre-to-centre distance transform, minus a cell diagonal: a lower bound
        assert edt[r, c] - grid.cell_m * math.sqrt(2) >= clearance
    for i, p in enumerate(poses):
        for q in poses[:i]:
            assert math.hypot(p.x_m - q.x_m, p.y_m - q.y_m) >= 2 * clearance
    # all in one region that a body of that radius can drive through
    eroded = edt - grid.cell_m * math.sqrt(2) < clearance
    fill = flood_fill(eroded, rc[0])
    assert all(fill[r, c] >= 0 for r, c in rc)
    # and a World accepts them
    make(grid, [(f"r{i}", p) for i, p in enumerate(poses[:-1])], poses[-1])


def test_random_poses_stay_with_the_avoid_poses_and_in_the_mask():
    grid = two_rooms()
    left = Pose(2.0, 2.5, 0.0)
    mask = np.zeros(grid.blocked.shape, dtype=bool)
    mask[:, :150] = True  # x < 7.5 m
    poses = random_poses(grid, mask, 5, 0.4, np.random.default_rng(1), avoid=[left])
    for p in poses:
        assert p.x_m < 7.5
        assert math.hypot(p.x_m - left.x_m, p.y_m - left.y_m) >= 0.8
    # the door (1 m) is too narrow for 0.6 m clearance: with that, all poses stay in the left room
    poses = random_poses(grid, None, 4, 0.6, np.random.default_rng(2), avoid=[left])
    assert all(p.x_m < 5.0 for p in poses)
    with pytest.raises(ValueError, match="could not place"):
        random_poses(grid, None, 40, 0.6, np.random.default_rng(2), avoid=[left])


def test_clock_truth_and_frames():
    grid = two_rooms()
    world = make(grid, [("a", Pose(2.0, 2.5, 0.0)), ("b", Pose(7.0, 2.5, math.pi))], Pose(4.0, 1.0, 0.0))
    assert (world.tick, world.time_ns) == (0, 0)
    frames = world.sense()
    assert [f.robot_id for f in frames] == ["a", "b"]
    assert frames[0].odom == Pose(2.0, 2.5, 0.0)
    assert frames[0].ranges_m.shape == (180,) and not frames[0].stalled
    for _ in range(3):
        world.step({"a": (0.1, 0.0)})
    assert (world.tick, world.time_ns) == (3, 300_000_000)
    robots, target = world.truth()
    assert set(robots) == {"a", "b"} and target is not None
    assert (
        robots["a"].x_m == pytest.approx(2.0 + 0.005 + 0.01 + 0.01) and robots["a"].y_m == 2.5
    )  # 0.05, 0.1, 0.1 m/s
    assert robots["b"] == Pose(7.0, 2.5, -math.pi)  # headings are reported in [-pi, pi)


def test_same_seed_same_world():
    grid = load_map(MAPS / "cave.yaml").grid

    def run(seed):
        rng = np.random.default_rng(seed)
        poses = random_poses(grid, None, 4, 0.5, rng)
        laser = LaserParams(noise_std_m=0.01)
        world = World(
            grid,
            [(f"r{i}", p) for i, p in enumerate(poses[:3])],
            poses[3],
            BodyParams(),
            laser,
            FiducialParams(),
            TargetParams(),
            0.1,
            rng,
        )
        scans = []
        for k in range(200):
            frames = world.sense()
            scans.append(np.stack([f.ranges_m for f in frames]))
            world.step({f"r{i}": (0.4, 0.5 * math.sin(0.05 * k + i)) for i in range(3)})
        return world.truth(), np.stack(scans)

    (r1, t1), s1 = run(7)
    (r2, t2), s2 = run(7)
    (_r3, t3), _ = run(8)
    assert r1 == r2 and t1 == t2
    np.testing.assert_array_equal(s1, s2)
    assert t1 != t3


def test_a_crowd_collides_but_never_overlaps():
    # 8 robots in a 4 m x 4 m room, all driving in circles of different radii for 60 s
    blocked = np.zeros((80, 80), dtype=bool)
    blocked[0, :] = blocked[-1, :] = True
    blocked[:, 0] = blocked[:, -1] = True
    grid = Grid(blocked, 0.05)
    body = BodyParams()
    starts = [Pose(0.6 + 0.9 * (i % 4), 1.0 + 2.0 * (i // 4), 0.5 * i) for i in range(8)]
    world = make(
        grid,
        [(f"r{i}", p) for i, p in enumerate(starts)],
        None,
        target_params=TargetParams(behaviour="none"),
        body=body,
    )
    events = []
    rng = np.random.default_rng(3)
    for _ in range(600):
        events += world.step({f"r{i}": (0.5, float(rng.uniform(-1.5, 1.5))) for i in range(8)})
        poses = list(world.truth()[0].values())
        corners = [_corners(p, body) for p in poses]
        for i in range(8):
            for j in range(i):
                assert not _rects_overlap(corners[i], corners[j])
    assert sum("collided with robot" in e for e in events) >= 3
    assert sum("stalled against a wall" in e for e in events) >= 3


def _corners(p: Pose, body: BodyParams) -> np.ndarray:
    lx = np.array([-1, 1, 1, -1]) * body.half_length_m + body.offset_x_m
    ly = np.array([-1, -1, 1, 1]) * body.half_width_m
    c, s = math.cos(p.theta_rad), math.sin(p.theta_rad)
    return np.stack([p.x_m + c * lx - s * ly, p.y_m + s * lx + c * ly], axis=1)


def _rects_overlap(a: np.ndarray, b: np.ndarray) -> bool:
    """Separating axis test on the edge normals of two convex quadrilaterals (touching is not overlap)."""
    for poly in (a, b):
        for k in range(4):
            e = poly[(k + 1) % 4] - poly[k]
            n = np.array([-e[1], e[0]])
            pa, pb = a @ n, b @ n
            if pa.max() <= pb.min() + 1e-12 or pb.max() <= pa.min() + 1e-12:
                return False
    return True


def test_bench_reports_one_row_per_team_size():
    grid = load_map(MAPS / "cave.yaml").grid
    rows = bench_sim(grid, (1, 2), seconds_sim=1.0, rng=np.random.default_rng(0), map_name="cave", chunks=2)
    assert [r["sim"]["robots"] for r in rows] == [1, 2]
    assert [r["sim"]["beams"] for r in rows] == [180, 360]
    assert all(r["sim"]["map"] == "cave" and r["sim"]["rtf_median"] > 0 for r in rows)
    assert all(r["sim"]["clock"] == "wall" for r in rows)
    cpu = bench_sim(grid, (1,), seconds_sim=1.0, rng=np.random.default_rng(0), chunks=2, cpu=True)
    assert cpu[0]["sim"]["clock"] == "cpu" and cpu[0]["sim"]["rtf_median"] > 0


def noisy_evader_world(seed: int, behaviour: str = "evade") -> World:
    """Three Pioneers with odometry error and noisy sensors, an evading target (or ``behaviour``), on the
    cave."""
    grid = load_map(MAPS / "cave.yaml").grid
    poses = random_poses(grid, None, 4, 0.5, np.random.default_rng(seed))
    return World(
        grid,
        [(f"r{i}", p) for i, p in enumerate(poses[:3])],
        poses[3],
        BodyParams(odom="odom"),
        LaserParams(noise_std_m=0.01, noise_prop=0.01, noise_angle_deg=math.degrees(0.1)),
        FiducialParams(
            noise_range_m=0.05, noise_bearing_deg=math.degrees(0.01), noise_heading_deg=math.degrees(0.01)
        ),
        TargetParams(behaviour=behaviour),
        0.1,
        np.random.default_rng(seed),
    )


def run_world(world: World, ticks: int) -> list:
    out = []
    for k in range(ticks):
        out.append((world.sense(), world.truth()))
        world.step({rid: (0.4, 0.5 * math.sin(0.05 * k + i)) for i, rid in enumerate(world.robot_ids)})
    return out


def test_warm_up_leaves_the_world_as_it_was():
    warmed, fresh = noisy_evader_world(3), noisy_evader_world(3)
    warm_up(warmed)
    assert warmed.tick == 0 and warmed.time_ns == 0
    for (sa, ta), (sb, tb) in zip(run_world(warmed, 60), run_world(fresh, 60), strict=True):
        assert ta == tb
        for fa, fb in zip(sa, sb, strict=True):
            np.testing.assert_array_equal(fa.ranges_m, fb.ranges_m)
            assert (fa.odom, fa.fiducials, fa.stalled) == (fb.odom, fb.fiducials, fb.stalled)


CHECK = """
import sys
import numba
sys.path.insert(0, {tests!r})
import fleet.cells, fleet.flood, fleet.portable_math, fleet.rays, simserver.geometry, simserver.sensors
import simserver.target
from simserver.world import warm_up
from test_sim_world import noisy_evader_world, run_world

MODULES = [fleet.cells, fleet.flood, fleet.portable_math, fleet.rays, simserver.geometry, simserver.sensors,
           simserver.target]

def signatures():
    return {{f"{{m.__name__}}.{{name}}": set(map(str, d.signatures))
            for m in MODULES for name, d in vars(m).items()
            if isinstance(d, numba.core.dispatcher.Dispatcher)}}

for behaviour in ("evade", "wander"):
    world = noisy_evader_world(5, behaviour)
    warm_up(world)
    before = signatures()
    run_world(world, 100)
    after = signatures()
    new = {{k: after[k] - before[k] for k in after if after[k] != before[k]}}
    assert not new, f"{{behaviour}}: compiled after the warm-up: {{new}}"
print("no new signatures")
"""


def test_after_the_warm_up_the_run_compiles_nothing():
    # in a fresh interpreter: this one has compiled whatever other tests called
    root = Path(__file__).resolve().parents[1]
    code = CHECK.format(tests=str(root / "tests"))
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=root, timeout=300)
    assert proc.returncode == 0, proc.stderr[-3000:]
    assert "no new signatures" in proc.stdout


@pytest.mark.parametrize(
    ("cls", "kwargs", "field"),
    [
        (BodyParams, {"v_max_mps": 0.0}, "v_max_mps"),
        (BodyParams, {"odom": "slam"}, "odom"),
        (BodyParams, {"offset_x_m": 0.3}, "offset_x_m"),
        (LaserParams, {"samples": 0}, "samples"),
        (LaserParams, {"fov_deg": 400.0}, "fov_deg"),
        (FiducialParams, {"range_max_id_m": -1.0}, "range_max_id_m"),
        (TargetParams, {"behaviour": "flee"}, "behaviour"),
        (TargetParams, {"behaviour": "waypoints"}, "waypoints"),
        (TargetParams, {"radius_m": 0.0}, "radius_m"),
    ],
)
def test_params_are_validated_with_the_field_named(cls, kwargs, field):
    with pytest.raises(ValueError, match=field):
        cls(**kwargs)


def test_stage_defaults():
    b, las, fid, tgt = BodyParams(), LaserParams(), FiducialParams(), TargetParams()
    assert (b.length_m, b.width_m, b.offset_x_m) == (0.511, 0.4, -0.04465)
    assert (b.v_max_mps, b.w_max_radps, b.accel_mps2, b.alpha_radps2) == pytest.approx(
        (0.5, math.pi / 2, 0.5, math.pi / 2)
    )
    assert b.odom == "gps" and b.odom_error == (0.03, 0.03, 0.05)
    assert b.radius_m == pytest.approx(math.hypot(0.04465 + 0.2555, 0.2))
    assert (las.range_max_m, las.fov_rad, las.samples) == (8.0, math.pi, 180)
    assert (fid.range_max_m, fid.range_max_id_m, fid.fov_rad) == (8.0, 5.0, math.pi)
    assert (tgt.behaviour, tgt.speed_mps, tgt.radius_m) == ("wander", 0.3, 0.2)
