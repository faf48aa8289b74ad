"""The warm-up compiles exactly what a run calls (controller.warmup).

Checked in a fresh interpreter (this process has compiled whatever other tests called): after
:func:`controller.warmup.warm_up`, two brains searching the cave with the real simulated world, their
teammate's share, a detection and the node's parameters compile nothing more, and the motion model's
kernel holds the float32 noise signature that ``predict`` uses.
"""

from __future__ import annotations

import subprocess
import sys
import textwrap
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]

CHECK = textwrap.dedent(
    """
    import math, sys
    import numba
    import numpy as np
    sys.path.insert(0, {tests!r})
    import controller.fields, controller.forces, controller.metrics, controller.motion
    import controller.resample, controller.vfh, controller.weighting, fleet.cells, fleet.flood, fleet.rays
    import fleet.portable_math
    from controller.brain import Brain, Detection, SensorGeometry, Teammate
    from controller.params import BrainParams
    from controller.warmup import warm_up
    from fleet.maps import downsample, free_space, load_map
    from simserver.params import BodyParams, FiducialParams, LaserParams, TargetParams
    from simserver.world import World
    from test_controller_scenario import CAVE, DT, STARTS, TARGET_START, observation

    MODULES = [controller.fields, controller.forces, controller.metrics, controller.motion,
               controller.resample, controller.vfh, controller.weighting, fleet.cells, fleet.flood,
               fleet.rays, fleet.portable_math]

    def signatures():
        return {{f"{{m.__name__}}.{{name}}": tuple(map(str, d.signatures))
                for m in MODULES for name, d in vars(m).items()
                if isinstance(d, numba.core.dispatcher.Dispatcher)}}

    laser, fiducial = LaserParams(), FiducialParams()
    sensors = SensorGeometry(laser.angle_min_rad, laser.angle_increment_rad, laser.range_max_m,
                             fiducial.fov_rad, fiducial.range_max_m)
    params = BrainParams(particles=500, force_subset=50, comm_mode={mode!r})
    warm_up(params, sensors, teammates=1)
    warmed = signatures()
    assert any("float32" in s for s in warmed["controller.motion.advance_particles"]), warmed

    fine = load_map(CAVE).grid
    grid = downsample(fine, 0.15)
    world = World(fine, list(STARTS.items()), TARGET_START, BodyParams(), laser, fiducial,
                  TargetParams(), DT, np.random.default_rng(0))
    free = free_space(grid, np.array([[p.x_m, p.y_m] for p in STARTS.values()]))
    brains = {{rid: Brain(grid, free, params, sensors, np.random.default_rng(i))
              for i, rid in enumerate(STARTS)}}
    shares = {{}}
    new = {{}}
    for tick in range(40):
        results = {{}}
        for s in world.sense():
            obs = observation(tick, s)
            if tick == 30:  # a detection, own, and one shared by the teammate
                obs = type(obs)(**{{**obs.__dict__, "detections": (Detection(1, 2.0, 0.1, 0.3),)}})
            mates = [Teammate(rid, sh.x_m, sh.y_m, sh.theta_rad, math.pi, 8.0, 1.0,
                              (sh.x_m + 1.0, sh.y_m) if tick == 31 else sh.target_xy,
                              None if sh.particles_xy is None else sh.particles_xy.astype(np.float64))
                     for rid, sh in shares.items() if rid != s.robot_id]
            before = signatures()
            results[s.robot_id] = brains[s.robot_id].step(obs, mates)
            after = signatures()
            new.update({{k: set(after[k]) - set(before[k]) for k in after if after[k] != before[k]}})
        shares = {{rid: r.share for rid, r in results.items()}}
        world.step({{rid: (r.linear_mps, r.angular_radps) for rid, r in results.items()}})
    assert not new, f"compiled after the warm-up: {{new}}"
    print("no new signatures")
    """
)


def check(mode: str) -> None:
    code = CHECK.format(tests=str(ROOT / "tests"), mode=mode)
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=ROOT, timeout=300)
    assert proc.returncode == 0, proc.stderr[-3000:]
    assert "no new signatures" in proc.stdout


def test_after_the_warm_up_a_real_step_compiles_nothing_pose_mode():
    check("pose")


def test_after_the_warm_up_a_real_step_compiles_nothing_particles_mode():
    check("particles")
