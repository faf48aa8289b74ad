"""The house's floors, read from the code's own imports (docs/architecture.md, "Layout").

The kernel (``fleet/`` outside ``fleet/tools/``) never imports the tools or the processes;
``controller/`` and ``simserver/`` stand side by side on the kernel and never import each other or the
tools; rerun is reached through ``fleet/tools/formats/rerun_log.py`` alone, MCAP through
``fleet/tools/formats/mcaplog.py`` (the messages) and ``runmeta.py`` (the metadata, read without
them) alone and foxglove-sdk through ``fleet/tools/formats/foxglove_live.py`` alone, rclpy through ``fleet/tools/ros/dds.py`` alone and rosbags through
``fleet/tools/formats/rosbag2.py`` alone; a robot-side process never loads mcap, rerun, matplotlib, dask
or anything of ROS 2;
inside ``fleet/tools/`` each wing imports only the wings below it; and no source file is over 600 lines.
"""

from __future__ import annotations

import ast
import functools
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


@functools.cache
def imports_of(path: Path) -> frozenset[str]:
    """Every module an ``import`` or ``from ... import`` in ``path`` names (inside functions too); each
    file is parsed once for all the checks below."""
    names: set[str] = set()
    for node in ast.walk(ast.parse(path.read_text(), str(path))):
        if isinstance(node, ast.Import):
            names.update(alias.name for alias in node.names)
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            names.add(node.module)
            names.update(f"{node.module}.{alias.name}" for alias in node.names)
    return frozenset(names)


def sources(folder: str) -> list[Path]:
    return sorted(p for p in (ROOT / folder).rglob("*.py") if "_pb2" not in p.name)


def rel(path: Path) -> str:
    return str(path.relative_to(ROOT))


def importers(prefix: str) -> list[str]:
    return sorted(
        rel(p)
        for d in ("fleet", "controller", "simserver")
        for p in sources(d)
        if any(n == prefix or n.startswith(prefix + ".") for n in imports_of(p))
    )


# fleet/__main__.py is ``python -m fleet``: the command's entry point (the tools), not the kernel
KERNEL = [
    p
    for p in sources("fleet")
    if "tools" not in p.relative_to(ROOT / "fleet").parts and p != ROOT / "fleet" / "__main__.py"
]


@pytest.mark.parametrize("path", KERNEL, ids=rel)
def test_the_kernel_imports_neither_the_tools_nor_the_processes(path):
    bad = {n for n in imports_of(path) if n.startswith(("fleet.tools", "controller", "simserver"))}
    assert not bad, f"{rel(path)} imports {sorted(bad)}"


@pytest.mark.parametrize(
    ("folder", "forbidden"),
    [("controller", ("simserver", "fleet.tools")), ("simserver", ("controller", "fleet.tools"))],
)
def test_the_processes_stand_on_the_kernel_alone(folder, forbidden):
    bad = {rel(p): n for p in sources(folder) for n in imports_of(p) if n.startswith(forbidden)}
    assert not bad, bad


def test_the_tools_reach_the_processes_as_processes():
    """Only the map report builds the simulator's world itself, to place and draw the starts as a run
    places them (its footprint test refuses a start before any process starts), and ``fleet ros-sim``,
    which serves that world over ROS 2 in its own process."""
    reach = {
        rel(p): sorted(n for n in imports_of(p) if n.split(".")[0] in ("controller", "simserver"))
        for p in sources("fleet/tools")
    }
    assert {k: v for k, v in reach.items() if v} == {
        "fleet/tools/mapreport.py": [
            "simserver.build",
            "simserver.build.build_world",
            "simserver.world",
            "simserver.world.StartError",
        ],
        "fleet/tools/ros/sim.py": [
            "simserver.build",
            "simserver.build.build_world",
            "simserver.world",
            "simserver.world.warm_up",
        ],
    }


def test_rerun_mcap_and_foxglove_sdk_each_have_one_home():
    assert importers("rerun") == ["fleet/tools/formats/rerun_log.py"]
    # mcap's two modules: the log's messages, and its metadata read without them (the launcher's)
    assert importers("mcap") == ["fleet/tools/formats/mcaplog.py", "fleet/tools/formats/runmeta.py"]
    assert importers("foxglove") == ["fleet/tools/formats/foxglove_live.py"]  # foxglove-sdk


def test_rclpy_and_rosbags_each_have_one_home():
    assert importers("rclpy") == ["fleet/tools/ros/dds.py"]
    assert importers("rosbags") == ["fleet/tools/formats/rosbag2.py"]


# what a process has loaded if it touched ROS 2: rclpy, its rosidl runtime, the message packages, rosbags
ROS_MODULES = {"rclpy", "rosidl_runtime_py", "rpyutils", "rosbags", "builtin_interfaces", "std_msgs"}
ROS_MODULES |= {"geometry_msgs", "nav_msgs", "sensor_msgs", "visualization_msgs", "rosgraph_msgs", "tf2_msgs"}


def test_a_robot_side_process_loads_no_tool_library():
    code = (
        "import sys, controller.node, simserver.node\n"
        "loaded = sorted({m.split('.')[0] for m in sys.modules} & {'mcap', 'rerun', 'foxglove', 'matplotlib', 'dask'})\n"
        f"loaded += sorted({{m.split('.')[0] for m in sys.modules}} & set({sorted(ROS_MODULES)!r}))\n"
        "print(','.join(loaded))\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=ROOT, check=True)
    assert out.stdout.strip() == ""


def test_the_viewer_bridge_the_launcher_and_the_wire_load_no_numba():
    """The bridge only carries maps (fleet.occupancy), and the launcher reads a log's summary
    (fleet.tools.formats.mcaplog) and has a child of the run's fork server check the map and the
    starts (tests/test_bad_inputs.py): importing numba would cost each ~0.35 s of CPU a run."""
    code = (
        "import sys, fleet.wire, fleet.tools.taps.bridge, fleet.tools.cli, fleet.tools.run.launcher\n"
        "import fleet.tools.formats.mcaplog\nprint('numba' in sys.modules)\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=ROOT, check=True)
    assert out.stdout.strip() == "False"


# The wings of fleet/tools/, bottom floor first: a wing imports only wings below it (and itself); the
# command's faces (cli.py, mapreport.py, __main__.py) stand above them all.
WINGS = ("observe", "formats", "access", "taps", "logs", "run", "ros", "experiments")
FLOOR = {"observe": 0, "formats": 1, "access": 1, "taps": 2, "logs": 2, "run": 3, "ros": 3, "experiments": 4}


def wing_of(module: str) -> str | None:
    parts = module.split(".")
    if parts[:2] != ["fleet", "tools"] or len(parts) < 3:
        return None
    return parts[2] if parts[2] in FLOOR else "faces"


def test_the_tools_are_in_wings():
    loose = sorted(p.name for p in (ROOT / "fleet" / "tools").glob("*.py"))
    assert loose == ["__init__.py", "__main__.py", "cli.py", "entry.py", "mapreport.py"]
    for wing in WINGS:
        assert (ROOT / "fleet" / "tools" / wing / "__init__.py").read_text().startswith('"""'), wing


@pytest.mark.parametrize("wing", WINGS)
def test_a_wing_imports_only_the_wings_below_it(wing):
    bad = {}
    for path in sources(f"fleet/tools/{wing}"):
        for name in imports_of(path):
            other = wing_of(name)
            if other is None or other == wing:
                continue
            if other == "faces" or FLOOR[other] >= FLOOR[wing]:
                bad.setdefault(rel(path), set()).add(name)
    assert not bad, bad


def test_no_source_file_over_600_lines():
    long = {
        rel(p): n
        for d in ("fleet", "controller", "simserver")
        for p in sources(d)
        if (n := len(p.read_text().splitlines())) > 600
    }
    assert not long, long


def module_of(path: Path) -> str:
    parts = list(path.relative_to(ROOT).with_suffix("").parts)
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def test_no_import_circle():
    """No two modules import each other, however far round (inside functions and TYPE_CHECKING too)."""
    paths = [p for d in ("fleet", "controller", "simserver") for p in sources(d)]
    modules = {module_of(p) for p in paths}
    graph = {module_of(p): {n for n in imports_of(p) if n in modules and n != module_of(p)} for p in paths}
    state: dict[str, int] = {}  # 1: on the path being walked, 2: done

    def walk(m: str, path: list[str]) -> list[str] | None:
        state[m] = 1
        for n in sorted(graph.get(m, ())):
            if state.get(n) == 1:
                return [*path[path.index(n) :], n] if n in path else [*path, n]
            if n not in state:
                found = walk(n, [*path, n])
                if found:
                    return found
        state[m] = 2
        return None

    for m in sorted(graph):
        if m not in state:
            circle = walk(m, [m])
            assert circle is None, " -> ".join(circle)
