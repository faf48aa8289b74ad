"""``--set PATH=VALUE`` overrides: applied to the file's mapping, validated by the same schema."""

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest
import yaml

from fleet.config import ConfigError, apply_overrides, dump_resolved, load_config, to_dict, write_resolved
from fleet.tools.cli import build_parser, main

FLEET = [sys.executable, "-m", "fleet.tools"]
ROOT = Path(__file__).resolve().parents[1]
DEMO = ROOT / "configs" / "demo.yaml"
A1 = ROOT / "configs" / "maps" / "a1_figure8.yaml"


def error_of(overrides: list[str], path: Path = DEMO) -> ConfigError:
    with pytest.raises(ConfigError) as info:
        load_config(path, overrides)
    err = info.value
    assert "\n" not in str(err) and str(err).startswith(f"{path}: ")
    return err


def test_the_issues_example_seed_and_comms():
    cfg = load_config(DEMO, ["sim.seed=3", "comms.mode=none"])
    assert cfg.sim.seed == 3 and cfg.comms.mode == "none"
    assert cfg.overrides == ("sim.seed=3", "comms.mode=none")
    resolved = yaml.safe_load(dump_resolved(cfg))
    assert resolved["sim"]["seed"] == 3 and resolved["comms"]["mode"] == "none"
    assert load_config(DEMO).sim.seed == 1  # the file is unchanged


def test_list_items_are_indexed_as_errors_name_them():
    cfg = load_config(DEMO, ["robots[0].start.x_m=9", "robots[1].priority=2.5", "target.start.theta_deg=90"])
    assert cfg.robots[0].start is not None and cfg.robots[0].start.x_m == 9.0
    assert cfg.robots[0].start.y_m == 1.1  # the rest of the pose is kept
    assert cfg.robots[1].priority == 2.5 and cfg.target.start is not None and cfg.target.start.theta_deg == 90
    cfg = load_config(DEMO, ["sim.body.odom_error[2]=0.1"])
    assert cfg.sim.body.odom_error == (0.03, 0.03, 0.1)


def test_values_are_yaml_with_the_configs_loader():
    cfg = load_config(
        DEMO,
        ["controller.obs_noise_m=5e-1", "robots=[{id: a, start: {x_m: 8.5, y_m: 1.1}}]", "target.start="],
        check_map=False,
    )
    assert cfg.controller.obs_noise_m == 0.5 and cfg.robot_ids == ("a",)
    assert cfg.target.start is None  # empty value: not given, a random start
    assert load_config(DEMO, ["robots[0].start=null"], check_map=False).robots[0].start is None


def test_later_overrides_win():
    assert load_config(DEMO, ["sim.seed=3", "sim.seed=4"]).sim.seed == 4


def test_missing_sections_are_created(tmp_path):
    path = tmp_path / "min.yaml"
    path.write_text(f"map: {{path: {A1}}}\nrobots: [{{id: r1, start: {{x_m: 8.5, y_m: 1.1}}}}]\n")
    cfg = load_config(
        path, ["sim.body.v_max_mps=0.4", "target.behaviour=none", "robots[0].start.theta_deg=5"]
    )
    assert cfg.sim.body.v_max_mps == 0.4 and cfg.target.behaviour == "none"


def test_apply_overrides_leaves_its_input_alone():
    data = {"sim": {"seed": 1}}
    assert apply_overrides(data, ["sim.seed=2"], "x.yaml") == {"sim": {"seed": 2}}
    assert data == {"sim": {"seed": 1}}
    assert apply_overrides(data, [], "x.yaml") is data


@pytest.mark.parametrize(
    ("override", "field", "hint"),
    [
        ("sim.sede=3", "sim.sede", "did you mean 'seed'?"),
        ("controler.particles=10", "controler", "did you mean 'controller'?"),
        ("robots[0].prio=2", "robots[0].prio", "did you mean 'priority'?"),
        ("sim.body.lenght_m=0.5", "sim.body.lenght_m", "did you mean 'length_m'?"),
        (
            "source=x",
            "source",
            "known keys: map, robots, sim, sensors, target, targets, controller, comms, security, logging, faults, ros",
        ),
    ],
)
def test_an_unknown_path_has_did_you_mean(override, field, hint):
    err = error_of([override])
    assert err.field_path == field and f"unknown key in --set {override.split('=')[0]}" in str(err)
    assert err.fix == hint


def test_no_equals_sign_says_how():
    err = error_of(["sim.seed"])
    assert err.field_path == "sim.seed" and "--set 'sim.seed' has no '='" in str(err)
    assert err.fix.startswith("write --set sim.seed=VALUE")


def test_dotted_index_suggests_brackets():
    err = error_of(["robots.0.priority=2"])
    assert (
        err.field_path == "robots.0.priority"
        and err.fix == "index a list in brackets, --set robots[0].priority=2"
    )
    assert "not of the form" in str(error_of(["sim..seed=2"]))


@pytest.mark.parametrize(
    ("override", "field", "text"),
    [
        ("robots[5].priority=2", "robots[5]", "robots has 2 items"),
        ("sim[0]=1", "sim[0]", "sim is a mapping, not a list"),
        ("sim.seed.x=1", "sim.seed", "sim.seed is an integer, it has no key 'x'"),
        ("robots=[{id: r1", "robots", "is not valid YAML"),
        (
            "robots=[{id: r1, id: r2}]",
            "robots[0].id",
            "duplicate key 'id' at line 1 (first at line 1) of the --set",
        ),
        ("target.start={x_m: 1, x_m: 2}", "target.start.x_m", "duplicate key 'x_m'"),
        ("sim.seed=-1", "sim.seed", "out of range"),
        ("sim.seed=three", "sim.seed", "expected an integer"),
        ("comms.mode=nne", "comms.mode", "did you mean 'none'?"),
        ("robots[0].start.x_m=0.05", "robots[0].start", "inside a wall"),
    ],
)
def test_bad_overrides_are_one_line_on_the_field(override, field, text):
    err = error_of([override])
    assert err.field_path == field and text in str(err)


def test_write_resolved_loads_anywhere_to_the_same_config(tmp_path):
    cfg = load_config(DEMO, ["sim.seed=7", "comms.mode=particles"])
    out = write_resolved(cfg, tmp_path)
    assert out == tmp_path / "demo.yaml"
    text = out.read_text()
    assert text.startswith(f"# resolved from {DEMO}\n#   --set sim.seed=7\n#   --set comms.mode=particles\n")
    again = load_config(out)
    assert again.map_path == cfg.map_path
    mine, theirs = to_dict(again), to_dict(cfg)
    mine["map"].pop("path"), theirs["map"].pop("path")
    assert mine == theirs


def test_fleet_check_takes_set(capsys):
    assert main(["check", str(DEMO), "--set", "sim.seed=3", "--set", "comms.mode=none"]) == 0
    assert "comms none" in capsys.readouterr().out
    assert main(["check", str(DEMO), "--set", "sim.sed=3"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert err == [f"{DEMO}: sim.sed: unknown key in --set sim.sed; did you mean 'seed'?"]


@pytest.mark.parametrize("command", ["run", "check"])
def test_help_describes_set(command):
    sub = build_parser()._subparsers._group_actions[0].choices[command]  # type: ignore[union-attr]
    text = sub.format_help()
    assert "--set PATH=VALUE" in text and "sim.seed=3" in text and "repeatable" in text


def test_fleet_run_with_a_bad_set_exits_2_before_starting(tmp_path):
    logs = tmp_path / "logs"
    proc = subprocess.run(
        [*FLEET, "run", str(DEMO), "--set", "comms.mod=none", "--set", f"logging.dir={logs}"],
        capture_output=True,
        text=True,
        timeout=60,
        cwd=ROOT,
    )
    assert proc.returncode == 2
    assert proc.stderr.strip().splitlines() == [
        f"{DEMO}: comms.mod: unknown key in --set comms.mod; did you mean 'mode'?"
    ]
    assert not logs.exists()


@pytest.mark.integration
def test_fleet_run_processes_see_the_overrides(tmp_path):
    from mcap.reader import make_reader

    logs = tmp_path / "logs"
    sets = ["sim.seed=3", "comms.mode=none", "sim.duration_s=2", "controller.particles=500"]
    sets += ["controller.force_subset=50", f"logging.dir={logs}"]
    argv = [*FLEET, "run", str(DEMO), "--run-id", "it-set", "--no-progress"]
    for s in sets:
        argv += ["--set", s]
    proc = subprocess.run(argv, capture_output=True, text=True, timeout=240, cwd=ROOT)
    assert proc.returncode == 0, proc.stderr
    with (logs / "it-set.mcap").open("rb") as f:
        metadata = {m.name: m.metadata for m in make_reader(f).iter_metadata()}
    recorded = yaml.safe_load(metadata["fleet.config"]["yaml"])
    assert recorded["sim"]["seed"] == 3 and recorded["comms"]["mode"] == "none"
    assert recorded["sim"]["duration_s"] == 2 and recorded["controller"]["particles"] == 500


def test_fleet_check_into_a_closed_pipe_ends_quietly():
    # ``fleet check CONFIG | head -1``: the reader has gone before fleet writes (the read end is closed
    # before the child starts, so this does not depend on timing): exit 141 as a shell's SIGPIPE, no
    # traceback
    read_end, write_end = os.pipe()
    os.close(read_end)
    try:
        proc = subprocess.run(
            [*FLEET, "check", str(DEMO)], stdout=write_end, stderr=subprocess.PIPE, text=True
        )
    finally:
        os.close(write_end)
    assert proc.returncode == 141
    assert proc.stderr == ""


def test_python_dash_m_fleet_is_the_fleet_command():
    proc = subprocess.run([sys.executable, "-m", "fleet", "check", str(DEMO)], capture_output=True, text=True)
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.startswith(f"{DEMO}: ok (2 robots")


def test_fleet_bench_passes_the_benchmarks_own_options_on():
    """``fleet bench WHAT ...``: what follows the benchmark's name reaches the benchmark (its map, team
    sizes, length), and ``--help`` there is the benchmark's own."""
    proc = subprocess.run(
        [*FLEET, "bench", "sim", "--json", str(A1), "--seconds", "2", "--robots", "1", "2"],
        capture_output=True,
        text=True,
    )
    assert proc.returncode == 0, proc.stderr
    rows = [json.loads(line)["sim"] for line in proc.stdout.splitlines()]
    assert [(r["map"], r["robots"], r["ticks"]) for r in rows] == [
        ("a1_figure8", 1, 20),
        ("a1_figure8", 2, 20),
    ]
    helped = subprocess.run([*FLEET, "bench", "fleet", "--help"], capture_output=True, text=True)
    assert helped.returncode == 0 and "--robots" in helped.stdout and "--ticks" in helped.stdout
