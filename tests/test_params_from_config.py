"""One default per setting (issue 11, item 3): the brain's and the simulator's parameters are built from
the validated config by one constructor each, and their dataclass defaults are the config's defaults."""

from __future__ import annotations

import math
from pathlib import Path

import pytest

from controller.params import BrainParams
from fleet.config import FleetConfig, load_config
from simserver.params import BodyParams, FiducialParams, LaserParams, SimParams, TargetParams


def default_config(tmp_path: Path, overrides: tuple[str, ...] = ()) -> FleetConfig:
    path = tmp_path / "default.yaml"
    path.write_text("map:\n  path: map.yaml\nrobots:\n  - id: r1\n  - id: r2\n", encoding="utf-8")
    return load_config(path, overrides, check_map=False)


def test_the_default_config_maps_to_the_documented_brain_values(tmp_path):
    p = BrainParams.from_config(default_config(tmp_path), "r2")
    assert p == BrainParams()  # the benchmark and the brain tests run what a real run runs
    assert p.heading_noise_rad == pytest.approx(math.radians(8.0)) == pytest.approx(0.1396, abs=1e-4)
    assert (p.particles, p.force_subset, p.sigma_m, p.lookahead_m) == (2000, 200, 3.0, 0.8)
    assert (p.prior_speed_mps, p.sigma1_ratio, p.sigma2_ratio, p.obs_noise_m) == (0.3, 1.0 / 3.0, 1.0, 0.3)
    assert (p.inertia_weight, p.max_speed_mps, p.robot_radius_m) == (0.5, 0.2, 0.3)
    assert (p.priority, p.comm_mode) == (1.0, "pose")
    assert p.body_radius_m == pytest.approx(0.3607, abs=1e-4)  # a Pioneer's circumscribed radius


def test_config_values_reach_the_brain(tmp_path):
    cfg = default_config(
        tmp_path, ("controller.heading_noise_deg=10", "comms.mode=none", "robots[1].priority=2.5")
    )
    p = BrainParams.from_config(cfg, "r2")
    assert p.heading_noise_rad == math.radians(10.0)
    assert (p.comm_mode, p.priority) == ("none", 2.5)
    assert BrainParams.from_config(cfg, "r1").priority == 1.0
    with pytest.raises(ValueError, match="no robot"):
        BrainParams.from_config(cfg, "r9")


def test_the_default_config_maps_to_the_documented_simulator_values(tmp_path):
    sp = SimParams.from_config(default_config(tmp_path))
    assert sp == SimParams(BodyParams(), LaserParams(), FiducialParams(), TargetParams())
    b = sp.body
    assert (b.length_m, b.width_m, b.offset_x_m, b.v_max_mps, b.accel_mps2) == (
        0.511,
        0.4,
        -0.04465,
        0.5,
        0.5,
    )
    assert b.w_max_radps == b.alpha_radps2 == math.radians(90.0)
    assert (sp.laser.range_max_m, sp.laser.fov_rad, sp.laser.samples) == (8.0, math.pi, 180)
    assert (sp.fiducial.range_max_m, sp.fiducial.range_max_id_m, sp.fiducial.fov_rad) == (8.0, 5.0, math.pi)
    t = sp.target
    assert (t.behaviour, t.speed_mps, t.goal_interval_s, t.radius_m, t.fiducial_id) == (
        "wander",
        0.3,
        30.0,
        0.2,
        1,
    )


def test_config_values_reach_the_simulator(tmp_path):
    cfg = default_config(
        tmp_path, ("sensors.laser.fov_deg=120", "target.speed_mps=0.1", "sim.body.w_max_dps=45")
    )
    sp = SimParams.from_config(cfg)
    assert sp.laser.fov_rad == math.radians(120.0) and sp.target.speed_mps == 0.1
    assert sp.body.w_max_radps == math.radians(45.0)
