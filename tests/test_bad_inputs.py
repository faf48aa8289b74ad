"""Bad input never starts a process and never raises a traceback: one line naming the user's own file
and field, exit 2, from ``fleet check``, ``fleet map`` and ``fleet run`` alike.

A start whose centre is free but whose body overlaps a wall is refused by the simulator's own footprint
test (``simserver.world``), run here before any process starts; so are two bodies on one start and a
robot on a map with no room for its body. ``fleet run`` has a child of its fork server make that check
(and the config's against its map), so that the launcher imports no numba; with ``FLEET_FORK_SERVER=off``
it checks in its own process; the line is the same.
"""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest
from PIL import Image

from fleet.tools.cli import main

ROOT = Path(__file__).resolve().parents[1]
DEMO = ROOT / "configs" / "demo.yaml"
A1 = ROOT / "configs" / "maps" / "a1_figure8.yaml"


def config(tmp_path: Path, robots: str, extra: str = "") -> Path:
    path = tmp_path / "mine.yaml"
    path.write_text(f"map: {{path: {A1}}}\nrobots:\n{robots}target: {{behaviour: none}}\n" + extra)
    return path


def one_line(capsys: pytest.CaptureFixture[str], argv: list[str]) -> str:
    assert main(argv) == 2
    err = capsys.readouterr().err
    lines = err.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in err, err
    return lines[0]


# r1's centre at y = 0.3 m is free (the corridor's wall ends at 0.2 m), its 0.4 m wide body is not
INTO_THE_WALL = "  - {id: r1, start: {x_m: 8.5, y_m: 0.3, theta_deg: 0}}\n  - {id: r2, start: {x_m: 11.5, y_m: 1.1, theta_deg: 0}}\n"
ON_ONE_START = "  - {id: r1, start: {x_m: 8.5, y_m: 1.1, theta_deg: 0}}\n  - {id: r2, start: {x_m: 8.6, y_m: 1.1, theta_deg: 0}}\n"


@pytest.fixture(autouse=True)
def _forked(standing_fork_server: Path | None, monkeypatch: pytest.MonkeyPatch) -> None:
    """``fleet run``'s check is forked from the worker's standing fork server (the same code as from a
    run's own server, without its imports)."""
    if standing_fork_server is not None:
        monkeypatch.setenv("FLEET_FORK_SERVER", str(standing_fork_server))


@pytest.fixture(params=["forked", "off"])
def fork_server(request: pytest.FixtureRequest, monkeypatch: pytest.MonkeyPatch) -> str:
    """``fleet run`` with a fork server (the check a child of it) and without one."""
    if request.param == "off":
        monkeypatch.setenv("FLEET_FORK_SERVER", "off")
    return str(request.param)


@pytest.mark.parametrize(
    ("robots", "field", "says"),
    [
        (INTO_THE_WALL, "robots[0].start", "overlapping a wall"),
        (ON_ONE_START, "robots[1].start", "overlapping"),
    ],
    ids=["body-in-wall", "two-on-one-start"],
)
def test_a_start_the_simulator_refuses_is_refused_before_any_process(
    tmp_path, capsys, fork_server, robots, field, says
):
    logs = tmp_path / "logs"
    cfg = config(tmp_path, robots, f"logging: {{dir: {logs}}}\n")
    for argv in (["check", str(cfg)], ["map", str(cfg), "--png", str(tmp_path / "m.png")], ["run", str(cfg)]):
        line = one_line(capsys, argv)
        assert line.startswith(f"{cfg}: {field}: ") and says in line, line
    assert not logs.exists()  # fleet run started nothing
    assert not (tmp_path / "m.png").exists()


def test_with_set_the_line_names_the_users_own_file(capsys, fork_server):
    line = one_line(
        capsys, ["run", str(DEMO), "--set", "robots[0].start.y_m=0.3", "--set", "robots[0].start.theta_deg=0"]
    )
    assert line.startswith(f"{DEMO}: robots[0].start: ") and "overlapping a wall" in line, line


def test_a_start_in_a_wall_is_the_line_fleet_check_gives(capsys, fork_server):
    """The map's check of a start's cell: ``fleet run`` says what ``fleet check`` says, map path and all."""
    sets = ["--set", "robots[0].start.x_m=0.05"]
    checked = one_line(capsys, ["check", str(DEMO), *sets])
    assert "is inside a wall of maps/a1_figure8.yaml" in checked, checked
    assert one_line(capsys, ["run", str(DEMO), *sets]) == checked


def test_the_launcher_refuses_a_start_without_importing_numba():
    code = (
        "import sys\nfrom fleet.tools.cli import main\n"
        f"code = main(['run', {str(DEMO)!r}, '--set', 'robots[0].start.y_m=0.3'])\n"
        "print(code, 'numba' in sys.modules)\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=ROOT, timeout=300)
    assert out.stdout.split() == ["2", "False"], out.stdout + out.stderr
    assert "overlapping a wall" in out.stderr, out.stderr


def test_a_map_with_no_room_for_the_body(tmp_path, capsys):
    Image.new("L", (1, 1), 255).save(tmp_path / "one.png")
    (tmp_path / "one.yaml").write_text(
        "image: one.png\nresolution: 0.05\norigin: [0, 0, 0]\nnegate: 0\noccupied_thresh: 0.65\nfree_thresh: 0.196\n"
    )
    cfg = tmp_path / "one-cfg.yaml"
    cfg.write_text(
        f"map: {{path: {tmp_path / 'one.yaml'}}}\nrobots:\n  - {{id: r1, start: {{x_m: 0.025, y_m: 0.025, theta_deg: 0}}}}\n"
        "target: {behaviour: none}\n"
    )
    for argv in (["check", str(cfg)], ["run", str(cfg)]):
        assert one_line(capsys, argv).startswith(f"{cfg}: robots[0].start: ")


def test_yaml_nested_too_deep_is_one_line(tmp_path, capsys):
    deep = tmp_path / "deep.yaml"
    deep.write_text("a: " + "[" * 5000 + "]" * 5000 + "\n")
    assert one_line(capsys, ["check", str(deep)]).startswith(f"{deep}: nested deeper")


def test_a_run_id_too_long_for_a_file_name(capsys):
    line = one_line(capsys, ["run", str(DEMO), "--run-id", "x" * 5000])
    assert line.startswith("--run-id ") and "at most 100" in line


@pytest.mark.parametrize("where", ["/proc/searchfleet-logs", "a-file", "a-file/below"])
def test_a_logging_dir_that_cannot_be_written(tmp_path, capsys, where):
    (tmp_path / "a-file").write_text("")
    folder = where if where.startswith("/") else str(tmp_path / where)
    line = one_line(capsys, ["run", str(DEMO), "--set", f"logging.dir={folder}"])
    assert line.startswith(f"{DEMO}: logging.dir: {folder}: "), line


def test_localization_an_unknown_mode_and_a_global_spread_too_thin_are_one_line(capsys):
    line = one_line(capsys, ["run", str(DEMO), "--set", "controller.localization=amcl"])
    assert line.startswith(f"{DEMO}: controller.localization: ") and "did you mean 'mcl'?" in line, line
    thin = ["--set", "controller.localization=mcl", "--set", "controller.mcl_start=global"]
    line = one_line(capsys, ["run", str(DEMO), *thin, "--set", "controller.mcl_particles=100"])
    assert line.startswith(f"{DEMO}: controller.mcl_particles: ") and "controller.mcl_start: known" in line, (
        line
    )
    need = int(line.split("mcl_particles >= ")[1].split(",")[0])
    assert main(["check", str(DEMO), *thin, "--set", f"controller.mcl_particles={need}"]) == 0
    capsys.readouterr()
    line = one_line(capsys, ["check", str(DEMO), "--set", "controller.mcl_odom_alpha=[0.1, -1, 0, 0]"])
    assert line.startswith(f"{DEMO}: controller.mcl_odom_alpha: "), line
