"""One default per setting (issue 11, item 3): the brain's and the simulator's parameters are built from
the validated config by one constructor each, and their dataclass defaults are the config's defaults."""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path
from typing import Any

import pytest

from controller.params import BrainParams
from fleet.config import ControllerConfig, FleetConfig, load_config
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


def other_value(f: dataclasses.Field[Any]) -> Any:
    """A value of setting ``f`` other than its default, inside its bounds and words."""
    default, meta = f.default, f.metadata
    if isinstance(default, bool):
        return not default
    if isinstance(default, str):
        return next(c for c in meta["choices"] if c != default)
    lo, hi = meta.get("lo"), meta.get("hi")
    if isinstance(default, int):
        return default + 1 if hi is None or default + 1 <= hi else default - 1
    assert isinstance(default, float), f"{f.name}: a setting of a type this test does not know"
    value = default * 1.5 if default else 0.5
    if hi is not None and value > hi:
        value = 0.5 * (default + (lo or 0.0))
    return value


def test_every_controller_setting_is_a_brain_parameter_with_its_default():
    brain = {f.name: f for f in dataclasses.fields(BrainParams)}
    for f in dataclasses.fields(ControllerConfig):
        assert f.name in brain, f"controller.{f.name} is no BrainParams field"
        assert brain[f.name].default == f.default, f.name
        assert getattr(BrainParams(), f.name) == getattr(ControllerConfig(), f.name), f.name


def test_every_controller_setting_reaches_the_brain_by_name(tmp_path):
    settings = dataclasses.fields(ControllerConfig)
    changed = {f.name: other_value(f) for f in settings}
    cfg = default_config(tmp_path, tuple(f"controller.{name}={value!r}" for name, value in changed.items()))
    p = BrainParams.from_config(cfg, "r1")
    for f in settings:
        assert getattr(cfg.controller, f.name) == changed[f.name] != f.default, f.name
        assert getattr(p, f.name) == changed[f.name], f"controller.{f.name} does not reach the brain"
    assert p.heading_noise_rad == math.radians(changed["heading_noise_deg"])  # the one unit conversion


def test_the_figures_from_other_sections_reach_the_brain(tmp_path):
    cfg = default_config(
        tmp_path,
        ("comms.mode=particles", "robots[0].priority=3", "target.radius_m=0.25", "sim.body.length_m=0.6"),
    )
    p = BrainParams.from_config(cfg)  # no robot named: the first robot's priority
    assert (p.comm_mode, p.priority, p.target_radius_m) == ("particles", 3.0, 0.25)
    assert p.body_radius_m == cfg.sim.body.radius_m != BrainParams().body_radius_m
    assert p.body_radius_m == pytest.approx(math.hypot(0.04465 + 0.3, 0.2))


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
