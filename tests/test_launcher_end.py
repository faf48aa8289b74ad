"""The launcher's end of a run: when a process exits 0, was the run over?

A process that exits 0 before the final clock is a failure (it quit early), unless the run did end and
only the launcher missed the final clock (on a loaded machine its link to the router can drop for a
moment; the final then follows a tick it never saw and is not believed): the simulator's own clean exit
says the run is over. Scripted children and clocks, no processes.
"""

from __future__ import annotations

import io
from pathlib import Path

import pytest

from fleet.bus import Inbox, Message
from fleet.config import load_config
from fleet.keys import RECORDER, SIMSERVER, controller_name
from fleet.proc import EXIT_FAILED, EXIT_OK
from fleet.proto import fleet_pb2 as pb
from fleet.tools.run import launcher as launcher_mod
from fleet.tools.run.children import Child
from fleet.tools.run.launcher import Launcher
from fleet.tools.run.options import RunOptions

ROOT = Path(__file__).resolve().parents[1]
DEMO = ROOT / "configs" / "demo.yaml"


class Scripted(Child):
    """A child whose exit status shows up after ``after`` polls (None: it never exits)."""

    def __init__(self, process: str, after: int | None, status: int = 0) -> None:
        super().__init__(process, [], Path("/nonexistent.log"))
        self.after, self.status, self.polls = after, status, 0

    def poll(self) -> int | None:
        self.polls += 1
        return self.status if self.after is not None and self.polls > self.after else None

    def signal(self, sig: int) -> None:
        self.after = 0

    def wait_stopped(self, deadline: float) -> bool:
        return False


def clocks(ticks: list[int], final_tick: int | None) -> Inbox:
    inbox = Inbox()
    for t in ticks:
        inbox.put(
            Message("clock", pb.Clock(tick=t, stamp_ns=t * 100_000_000, last_tick=99).SerializeToString())
        )
    if final_tick is not None:
        inbox.put(Message("clock", pb.Clock(tick=final_tick, last_tick=99, final=True).SerializeToString()))
    return inbox


def supervise(children: list[Child], inbox: Inbox) -> tuple[tuple[int, list[str]], str]:
    cfg = load_config(DEMO)
    err = io.StringIO()
    launcher = Launcher(RunOptions(cfg=cfg, config_path=DEMO, run_id="end-test"), err=err)
    launcher.children = children
    return launcher.supervise(inbox), err.getvalue()


def team(controller_after: int, sim_after: int | None) -> list[Child]:
    return [
        Scripted(RECORDER, sim_after),
        Scripted(controller_name("r1"), controller_after),
        Scripted(controller_name("r2"), controller_after),
        Scripted(SIMSERVER, sim_after),
    ]


def test_a_run_whose_final_clock_came_ends_ok():
    result, err = supervise(team(1, 2), clocks(list(range(10)), 10))
    assert result == (EXIT_OK, []) and err == ""


def test_a_missed_final_clock_is_not_a_failure_when_the_simulator_finished(monkeypatch):
    """Tick 9's clock never came, so the final (tick 10) is not believed; the simulator exits 0."""
    monkeypatch.setattr(launcher_mod, "END_CHECK_S", 2.0)
    result, err = supervise(team(1, 3), clocks(list(range(9)), 10))
    assert result == (EXIT_OK, [])
    assert "the final clock never reached the launcher (last tick seen 8" in err


def test_a_controller_that_quits_early_is_still_a_failure(monkeypatch):
    monkeypatch.setattr(launcher_mod, "END_CHECK_S", 0.3)
    code, failures = supervise(team(1, None), clocks(list(range(5)), None))[0]
    assert code == EXIT_FAILED
    assert failures[0] == "controller r1: exit status 0 before the run ended", failures


@pytest.mark.parametrize("status", [1, -9])
def test_a_controller_that_dies_is_a_failure_at_once(status):
    children = team(1, None)
    children[1] = Scripted(controller_name("r1"), 1, status)
    code, failures = supervise(children, clocks(list(range(5)), None))[0]
    assert code == EXIT_FAILED and failures[0].startswith("controller r1: exit status")


def test_a_process_that_refuses_its_input_before_tick_0_ends_the_run_with_its_line_and_exit_2(tmp_path):
    """The ROS 2 gateway whose topics never came says why in one line and exits 2 before tick 0: the run
    exits 2 with that line (after tick 0 an exit 2 is a failure like any other)."""
    log = tmp_path / "simserver.log"
    log.write_text(
        "gateway INFO waiting\nconfigs/demo.yaml: ros.wait_s: no odometry or scan within 1 s from r1\n"
    )
    children = team(None, None)
    children[3] = Scripted(SIMSERVER, 1, 2)
    children[3].log_path = log
    code, failures = supervise(children, Inbox())[0]
    assert (code, failures) == (2, ["configs/demo.yaml: ros.wait_s: no odometry or scan within 1 s from r1"])
    children = team(None, None)
    children[3] = Scripted(SIMSERVER, 3, 2)
    code, failures = supervise(children, clocks(list(range(5)), None))[0]
    assert code == EXIT_FAILED and failures == ["simserver: exit status 2"]
