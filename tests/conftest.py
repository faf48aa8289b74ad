"""Shared test fixtures (paths to the project and to the real floorplans in ../shared/maps, the
worker's standing fork server) and the order the suite's files are handed to pytest-xdist's workers in."""

from __future__ import annotations

import os
import subprocess
from collections.abc import Iterator
from pathlib import Path

import pytest
from xdist.remote import Producer
from xdist.scheduler import LoadFileScheduling
from xdist.workermanage import WorkerController

from fleet.tools.run.spawner import SWITCH, wanted
from fleet.tools.run.standing import start_standing

ROOT = Path(__file__).resolve().parents[1]
SHARED_MAPS = ROOT.parent / "shared" / "maps"
CONFIGS = ROOT / "configs"


@pytest.fixture
def root() -> Path:
    return ROOT


@pytest.fixture
def shared_maps() -> Path:
    if not SHARED_MAPS.is_dir():
        pytest.fail(
            f"the real floorplans are missing: expected {SHARED_MAPS} (../shared beside the checkout)"
        )
    return SHARED_MAPS


@pytest.fixture(scope="session")
def standing_fork_server(tmp_path_factory: pytest.TempPathFactory) -> Iterator[Path | None]:
    """The worker's standing fork server (``fleet/tools/run/spawner.py``), with the demo's kernels
    loaded: the runs of its integration tests start their servers from it, a fork each instead of an
    interpreter's imports. None where ``FLEET_FORK_SERVER`` is set already (off, or a server of one's own)."""
    if os.environ.get(SWITCH) or not wanted(os.environ):
        yield None
        return
    path = tmp_path_factory.mktemp("forks") / "server.sock"
    proc = start_standing(path, CONFIGS / "demo.yaml")
    try:
        yield path
    finally:
        assert proc.stdin is not None
        proc.stdin.close()
        try:
            proc.wait(10)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait()


def _standing_wanted(node: pytest.Item | pytest.Collector) -> bool:
    return bool(node.get_closest_marker("integration")) and not node.get_closest_marker("own_fork_server")


@pytest.fixture(scope="module", autouse=True)
def _standing_fork_server_of_module(request: pytest.FixtureRequest) -> Iterator[None]:
    """The same for a module's shared runs (its module-scoped fixtures, which pytest sets up before
    any fixture of a test): an integration module's runs ask the worker's standing fork server."""
    path = request.getfixturevalue("standing_fork_server") if _standing_wanted(request.node) else None
    with pytest.MonkeyPatch.context() as mp:
        if path is not None:
            mp.setenv(SWITCH, str(path))
        yield


@pytest.fixture(autouse=True)
def _standing_fork_server(request: pytest.FixtureRequest, monkeypatch: pytest.MonkeyPatch) -> None:
    """An integration test's runs ask the worker's standing fork server for theirs, unless the test is
    marked ``own_fork_server`` (it checks what a user's run starts: its runs start their own)."""
    if _standing_wanted(request.node):
        path = request.getfixturevalue("standing_fork_server")
        if path is not None:
            monkeypatch.setenv(SWITCH, str(path))
    elif (module := request.node.getparent(pytest.Module)) is not None and _standing_wanted(module):
        path = request.getfixturevalue("standing_fork_server")  # the module's, set up already
        if path is not None and os.environ.get(SWITCH) == str(path):  # set for its shared runs
            monkeypatch.delenv(SWITCH)


# The files that take longest (each over 10 s of a worker's time on the 2-core development machine,
# ``pytest --durations=0`` summed by file), handed out first: ``make test`` runs the files side by side
# (``--dist loadfile --no-loadscope-reorder``), and a long file handed out last is a tail with one
# worker busy and the others idle. Only the order changes, never what runs; a file missing here, or
# named here and gone, costs time, not correctness.
LONGEST_FIRST = (
    "test_same_bytes.py",
    "test_installed.py",
    "test_experiment.py",
    "test_ros_fleet.py",
    "test_lockstep_faults.py",
    "test_recorder_recovery.py",
    "test_pool.py",
    "test_stop_rules.py",
    "test_fleet_integration.py",
    "test_lost_robot_fleet.py",
    "test_report.py",
    "test_start_under_load.py",
    "test_experiment_interrupt.py",
    "test_multihost.py",
    "test_starts.py",
    "test_progress.py",
    "test_security.py",
    "test_faults.py",
)


# The files whose tests mostly wait on the wall clock (ROS 2 and real-time runs, paused processes):
# about half a core while they run. ``-n auto`` starts one worker more than there are cores, and that
# worker takes these files first (then any), the others everything else first, so the waits overlap
# the suite's CPU-bound files instead of leaving a core idle.
WALL_CLOCK = (
    "test_ros_fleet.py",
    "test_recorder_recovery.py",
    "test_lockstep_faults.py",
    "test_realtime.py",
)


class WallClockLane(LoadFileScheduling):
    """pytest-xdist's ``--dist loadfile``, with the last worker for the :data:`WALL_CLOCK` files."""

    def _assign_work_unit(self, node: WorkerController) -> None:
        lane = node.workerinput["workerid"] == f"gw{len(self.nodes) - 1}" and len(self.nodes) > 1
        pick = next(
            (f for f in self.workqueue if (Path(f).name in WALL_CLOCK) == lane), next(iter(self.workqueue))
        )
        self.workqueue.move_to_end(pick, last=False)
        super()._assign_work_unit(node)


def pytest_xdist_make_scheduler(config: pytest.Config, log: Producer) -> WallClockLane | None:
    return WallClockLane(config, log) if config.getvalue("dist") == "loadfile" else None


def pytest_xdist_auto_num_workers(config: pytest.Config) -> int:
    """One worker per core, and one for the :data:`WALL_CLOCK` files."""
    return len(os.sched_getaffinity(0)) + 1


def pytest_collection_modifyitems(items: list[pytest.Item]) -> None:
    """The files of :data:`LONGEST_FIRST` first, in its order; the rest after, as collected."""
    rank = {name: i for i, name in enumerate(LONGEST_FIRST)}
    items.sort(
        key=lambda item: rank.get(item.path.name, len(rank))
    )  # stable: a file's tests keep their order
