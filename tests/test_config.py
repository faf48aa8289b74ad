"""Config validation: every error is one line naming the file, the field and the fix."""

from pathlib import Path

import pytest
import yaml

from fleet.config import ConfigError, dump_resolved, load_config, parse_config

A1 = str(Path(__file__).resolve().parents[1] / "configs" / "maps" / "a1_figure8.yaml")


def write(tmp_path: Path, text: str) -> Path:
    p = tmp_path / "fleet.yaml"
    p.write_text(text)
    return p


def error_of(path: Path) -> ConfigError:
    with pytest.raises(ConfigError) as info:
        load_config(path)
    err = info.value
    assert "\n" not in str(err)
    assert str(err).startswith(f"{path}: ")
    return err


def test_demo_config_loads_with_paper_defaults(root):
    cfg = load_config(root / "configs" / "demo.yaml")
    assert cfg.robot_ids == ("r1", "r2")
    assert cfg.map.cell_m == 0.15
    assert cfg.sim.mode == "lockstep" and cfg.sim.duration_s == 120
    assert cfg.ticks == 1200
    assert cfg.controller.sigma1_ratio == pytest.approx(1 / 3) and cfg.controller.sigma2_ratio == 1.0
    assert cfg.controller.max_speed_mps == 0.2 and cfg.target.speed_mps == 0.3
    assert (
        cfg.sensors.laser.range_max_m == 8.0
        and cfg.sensors.laser.fov_deg == 180
        and cfg.sensors.laser.samples == 180
    )
    assert cfg.map_path.name == "a1_figure8.yaml" and cfg.map_path.exists()


def test_unknown_key_has_did_you_mean(tmp_path):
    err = error_of(
        write(tmp_path, f"map: {{path: {A1}}}\nrobots: [{{id: r1}}]\ncontroler: {{particles: 10}}\n")
    )
    assert err.field_path == "controler"
    assert "did you mean 'controller'" in str(err)


def test_nested_unknown_key(tmp_path):
    err = error_of(write(tmp_path, f"map: {{path: {A1}}}\nrobots: [{{id: r1}}]\nsim: {{sede: 3}}\n"))
    assert err.field_path == "sim.sede" and "did you mean 'seed'" in str(err)


def test_wrong_type(tmp_path):
    err = error_of(
        write(tmp_path, f"map: {{path: {A1}}}\nrobots: [{{id: r1}}]\ncontroller: {{particles: many}}\n")
    )
    assert err.field_path == "controller.particles"
    assert "expected an integer" in str(err)


def test_out_of_range(tmp_path):
    err = error_of(write(tmp_path, f"map: {{path: {A1}}}\nrobots: [{{id: r1}}]\nsim: {{dt_s: -1}}\n"))
    assert err.field_path == "sim.dt_s" and "out of range" in str(err) and ">= 0.001" in str(err)


def test_bad_choice_suggests(tmp_path):
    err = error_of(write(tmp_path, f"map: {{path: {A1}}}\nrobots: [{{id: r1}}]\ncomms: {{mode: particle}}\n"))
    assert err.field_path == "comms.mode" and "did you mean 'particles'" in str(err)


def test_missing_map_file(tmp_path):
    err = error_of(write(tmp_path, "map: {path: nowhere.yaml}\nrobots: [{id: r1}]\n"))
    assert err.field_path == "map.path" and "does not exist" in str(err)


def test_start_inside_a_wall(tmp_path):
    # (0.05, 0.05) lies in the outer wall of the A1 map
    err = error_of(
        write(tmp_path, f"map: {{path: {A1}}}\nrobots: [{{id: r1, start: {{x_m: 0.05, y_m: 0.05}}}}]\n")
    )
    assert (
        err.field_path == "robots[0].start"
        and "inside a wall" in str(err)
        and "move it to free space" in str(err)
    )


def test_missing_required_and_duplicates(tmp_path):
    err = error_of(write(tmp_path, "robots: [{id: r1}]\n"))
    assert err.field_path == "map" and "missing" in str(err)
    err = error_of(write(tmp_path, f"map: {{path: {A1}}}\nrobots: [{{id: r1}}, {{id: r1}}]\n"))
    assert err.field_path == "robots[1].id" and "duplicate" in str(err)


def test_yaml_syntax_error(tmp_path):
    err = error_of(write(tmp_path, "map: [unclosed\n"))
    assert "YAML syntax error at line" in str(err)


def test_resolved_dump_is_canonical(root, tmp_path):
    """The resolved dump holds every default, sorted, and reads back to the same config: dumping what
    was loaded from a dump gives the dump again, wherever the file is."""
    cfg = load_config(root / "configs" / "demo.yaml")
    text = dump_resolved(cfg)
    data = yaml.safe_load(text)
    assert list(data) == sorted(data) and list(data["sim"]) == sorted(data["sim"])
    assert data["controller"]["particles"] == 2000 and data["sim"]["cmd_timeout_s"] == 10.0  # defaults filled
    data["map"]["path"] = str(cfg.map_path)  # the dump's map path is relative to the config's folder
    again = tmp_path / "again.yaml"
    again.write_text(yaml.safe_dump(data))
    reloaded = load_config(again)
    assert reloaded.robots == cfg.robots and reloaded.controller == cfg.controller and reloaded.sim == cfg.sim
    assert dump_resolved(reloaded).replace(str(cfg.map_path), cfg.map.path) == text


def test_parse_requires_a_mapping():
    with pytest.raises(ConfigError, match=r"expected a mapping"):
        parse_config([1, 2], "x.yaml")


def test_every_shipped_config_is_valid(root):
    shipped = sorted((root / "configs").glob("*.yaml"))
    assert {p.name for p in shipped} >= {"demo.yaml", "b1_office.yaml", "b2_tasc.yaml"}
    for path in shipped:
        load_config(path)
