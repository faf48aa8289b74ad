"""One declaration per setting: the brain's and the simulator's parameters are their config sections
(``controller``, ``sim.body``, ``sensors.laser``, ``sensors.fiducial``, ``target``) with their own figures
added, built from the validated config by one constructor each; every setting of a section reaches them
by its name with the config's default, the settings in degrees are read in radians, and the figures the
brain takes from other sections are named."""

from __future__ import annotations

import dataclasses
import functools
import json
import math
from collections.abc import Callable, Mapping
from pathlib import Path
from typing import Any

import pytest

from controller.params import BrainParams
from fleet.config import (
    BodyConfig,
    ControllerConfig,
    FiducialConfig,
    FleetConfig,
    LaserConfig,
    TargetConfig,
    load_config,
)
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


def other_number(default: float, meta: Mapping[str, Any]) -> float:
    lo, hi = meta.get("lo"), meta.get("hi")
    value = default * 1.5 if default else 0.5
    return 0.5 * (default + (lo or 0.0)) if hi is not None and value > hi else value


def other_value(f: dataclasses.Field[Any]) -> Any:
    """A value of setting ``f`` other than its default, inside its bounds and words, as plain data."""
    default, meta = f.default, f.metadata
    if default is None:  # an optional pose
        return {"x_m": 1.0, "y_m": 2.0}
    if isinstance(default, tuple):
        return [[1.0, 2.0]] if not default else [other_number(v, {}) for v in default]
    if isinstance(default, bool):
        return not default
    if isinstance(default, str):  # a word of its choices, or a free string (an id)
        return next(c for c in meta["choices"] if c != default) if meta["choices"] else default + "x"
    if isinstance(default, int):
        hi = meta.get("hi")
        return default + 1 if hi is None or default + 1 <= hi else default - 1
    assert isinstance(default, float), f"{f.name}: a setting of a type this test does not know"
    return other_number(default, meta)


#: Each config section a process takes over whole, its parameters' class, and how the process builds
#: them from a config.
SECTIONS: list[tuple[str, type, type, Callable[[FleetConfig], Any]]] = [
    ("controller", ControllerConfig, BrainParams, lambda cfg: BrainParams.from_config(cfg, "r1")),
    ("sim.body", BodyConfig, BodyParams, lambda cfg: SimParams.from_config(cfg).body),
    ("sensors.laser", LaserConfig, LaserParams, lambda cfg: SimParams.from_config(cfg).laser),
    ("sensors.fiducial", FiducialConfig, FiducialParams, lambda cfg: SimParams.from_config(cfg).fiducial),
    ("target", TargetConfig, TargetParams, lambda cfg: SimParams.from_config(cfg).target),
]
IDS = [s[0] for s in SECTIONS]


@pytest.mark.parametrize(("prefix", "section", "params", "build"), SECTIONS, ids=IDS)
def test_every_setting_of_a_section_is_a_parameter_with_its_default(tmp_path, prefix, section, params, build):
    own = {f.name: f for f in dataclasses.fields(params)}
    for f in dataclasses.fields(section):
        assert f.name in own, f"{prefix}.{f.name} is no {params.__name__} field"
        assert own[f.name].default == f.default, f.name
        assert getattr(params(), f.name) == getattr(section(), f.name), f.name
    assert build(default_config(tmp_path)) == params()  # and a default config builds the defaults


@pytest.mark.parametrize(("prefix", "section", "params", "build"), SECTIONS, ids=IDS)
def test_every_setting_of_a_section_reaches_its_process_by_name(tmp_path, prefix, section, params, build):
    settings = dataclasses.fields(section)
    changed = {f.name: other_value(f) for f in settings}
    cfg = default_config(tmp_path, tuple(f"{prefix}.{k}={json.dumps(v)}" for k, v in changed.items()))
    given = functools.reduce(getattr, prefix.split("."), cfg)
    p = build(cfg)
    for f in settings:
        assert getattr(given, f.name) != f.default, f"{prefix}.{f.name}: the override did not take"
        assert getattr(p, f.name) == getattr(given, f.name), f"{prefix}.{f.name} does not reach the process"
    assert isinstance(p, params)


def test_the_settings_in_degrees_are_read_in_radians(tmp_path):
    degrees = (
        "controller.heading_noise_deg=12",
        "sim.body.w_max_dps=45",
        "sim.body.alpha_dps2=60",
        "sensors.laser.fov_deg=120",
        "sensors.laser.noise_angle_deg=2",
        "sensors.fiducial.fov_deg=90",
        "sensors.fiducial.noise_bearing_deg=3",
        "sensors.fiducial.noise_heading_deg=4",
    )
    cfg = default_config(tmp_path, degrees)
    brain, sp = BrainParams.from_config(cfg), SimParams.from_config(cfg)
    assert brain.heading_noise_rad == math.radians(12.0)
    assert (sp.body.w_max_radps, sp.body.alpha_radps2) == (math.radians(45.0), math.radians(60.0))
    assert (sp.laser.fov_rad, sp.laser.noise_angle) == (math.radians(120.0), math.radians(2.0))
    f = sp.fiducial
    assert (f.fov_rad, f.noise_bearing_rad, f.noise_heading_rad) == tuple(map(math.radians, (90.0, 3.0, 4.0)))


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
