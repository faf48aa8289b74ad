"""How fleet configs are read as YAML: duplicate keys are errors, YAML 1.2 exponent floats are numbers."""

from pathlib import Path

import pytest
import yaml

from fleet.config import ConfigError, ConfigLoader, load_config, read_yaml
from fleet.config.load import dump_yaml, to_dict

A1 = str(Path(__file__).resolve().parents[1] / "configs" / "maps" / "a1_figure8.yaml")
HEAD = f"map: {{path: {A1}}}\nrobots: [{{id: r1, start: {{x_m: 8.5, y_m: 1.1}}}}]\n"


def write(tmp_path: Path, text: str) -> Path:
    p = tmp_path / "fleet.yaml"
    p.write_text(text)
    return p


def error_of(path: Path) -> ConfigError:
    with pytest.raises(ConfigError) as info:
        load_config(path)
    err = info.value
    assert "\n" not in str(err) and str(err).startswith(f"{path}: ")
    return err


def test_duplicate_section_names_the_key_both_lines_and_the_fix(tmp_path):
    path = write(tmp_path, HEAD + "sim:\n  seed: 2\ncomms: {mode: pose}\nsim:\n  dt_s: 0.05\n")
    err = error_of(path)
    assert err.field_path == "sim"
    assert "duplicate key 'sim' at line 6 (first at line 3)" in str(err)
    assert err.fix == "keep one 'sim:' and merge the two into it"


def test_duplicate_key_inside_a_mapping(tmp_path):
    err = error_of(write(tmp_path, HEAD + "sim:\n  seed: 2\n  dt_s: 0.1\n  seed: 3\n"))
    assert err.field_path == "sim.seed" and "duplicate key 'seed' at line 6 (first at line 4)" in str(err)


def test_duplicate_key_in_a_list_item_and_in_flow_style(tmp_path):
    text = f"map: {{path: {A1}}}\nrobots:\n  - id: r1\n  - id: r2\n    priority: 1\n    priority: 2\n"
    err = error_of(write(tmp_path, text))
    assert err.field_path == "robots[1].priority" and "at line 6 (first at line 5)" in str(err)
    err = error_of(write(tmp_path, HEAD + "comms: {mode: pose, mode: none}\n"))
    assert err.field_path == "comms.mode" and "duplicate key 'mode' at line 3" in str(err)


def test_same_key_in_different_mappings_is_fine(tmp_path):
    text = HEAD + "sensors:\n  laser: {range_max_m: 8}\n  fiducial: {range_max_m: 8}\n"
    assert load_config(write(tmp_path, text)).sensors.fiducial.range_max_m == 8.0


def test_aliases_and_merge_keys_are_not_duplicates():
    data = read_yaml("a: &p {x: 1, y: 2}\nb:\n  <<: *p\n  x: 3\nc: *p\n", "t.yaml")
    assert data == {"a": {"x": 1, "y": 2}, "b": {"x": 3, "y": 2}, "c": {"x": 1, "y": 2}}


@pytest.mark.parametrize(
    ("text", "value"),
    [
        ("1e-3", 1e-3),
        ("1E-3", 1e-3),
        ("5e2", 500.0),
        ("5E+2", 500.0),
        ("1.5e3", 1500.0),
        ("-2e-1", -0.2),
        ("+1e1", 10.0),
        (".5", 0.5),
        (".5e1", 5.0),
        ("1.0e-3", 1e-3),
    ],
)
def test_yaml_12_floats_are_numbers(text, value):
    got = read_yaml(f"v: {text}\n", "t.yaml")["v"]
    assert isinstance(got, float) and got == pytest.approx(value)


@pytest.mark.parametrize(
    ("text", "value"),
    [("5", 5), ("-3", -3), ("0", 0), ("e5", "e5"), ("1e", "1e"), ("1.2.3", "1.2.3"), ("1e-3x", "1e-3x")],
)
def test_ints_stay_ints_and_non_numbers_stay_strings(text, value):
    got = read_yaml(f"v: {text}\n", "t.yaml")["v"]
    assert got == value and type(got) is type(value)


def test_global_safe_loader_is_untouched():
    assert yaml.safe_load("v: 1e-3\n") == {"v": "1e-3"}
    assert ConfigLoader is not yaml.SafeLoader
    assert "yaml_implicit_resolvers" in ConfigLoader.__dict__


def test_exponent_floats_in_a_config(tmp_path):
    text = HEAD + "sim: {dt_s: 5e-2, duration_s: 1E2}\ncontroller: {obs_noise_m: 3e-1, sigma_m: 2.5e0}\n"
    cfg = load_config(write(tmp_path, text))
    assert cfg.sim.dt_s == 0.05 and cfg.sim.duration_s == 100.0
    assert cfg.controller.obs_noise_m == 0.3 and cfg.controller.sigma_m == 2.5


def test_exponent_float_for_an_integer_field_is_a_type_error(tmp_path):
    err = error_of(write(tmp_path, HEAD + "controller: {particles: 1e3}\n"))
    assert err.field_path == "controller.particles" and "expected an integer, got float 1000.0" in str(err)


def test_libyaml_and_pyyaml_read_and_write_every_shipped_file_alike():
    """Where PyYAML has libyaml, configs are parsed and written by it (``fleet/config``): the same data
    and the same text as PyYAML's own parser and emitter give, which is what a process without libyaml
    uses (a log's stored config and the resolved file a run's processes read)."""
    assert hasattr(yaml, "CSafeLoader") and hasattr(yaml, "CSafeDumper"), "PyYAML without libyaml"
    root = Path(__file__).resolve().parents[1]
    shipped = sorted([*(root / "configs").glob("*.yaml"), *(root / "experiments").glob("*.yaml")])
    assert len(shipped) >= 5
    # ConfigLoader's resolvers on PyYAML's own parser
    pure = type(
        "PureConfigLoader",
        (yaml.SafeLoader,),
        {"yaml_implicit_resolvers": ConfigLoader.yaml_implicit_resolvers},
    )
    for path in shipped:
        text = path.read_text()
        assert read_yaml(text, path) == yaml.load(text, Loader=pure), path
    for path in sorted((root / "configs").glob("*.yaml")):
        data = to_dict(load_config(path))
        assert dump_yaml(data) == yaml.safe_dump(data, sort_keys=True, default_flow_style=False), path
    assert yaml.load("v: 1e-3\n", Loader=yaml.CSafeLoader) == {"v": "1e-3"}  # libyaml's own loader untouched
