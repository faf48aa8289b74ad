"""A log that is whole or says it is not (``docs/architecture.md``, "Recording").

A recorder paused past its link lease is dropped by the router and comes back on a new link; what was
sent meanwhile comes back from the publishers' histories (``fleet.bus``). In lockstep, paused 5 s at
three points of the demo (just after the fleet is up, in the middle, and half a second before the last
tick), the log is the undisturbed one, byte for byte: the digest docs/two-machines.md quotes for the
20 s demo. In realtime, where the simulator does not wait, a pause that outruns the histories fails
the run, naming each channel and its missing ticks, and ``fleet info`` says the log is incomplete.
"""

from __future__ import annotations

import re
import subprocess
import sys
from pathlib import Path

import pytest

pytestmark = pytest.mark.integration

ROOT = Path(__file__).resolve().parents[1]
DEMO = ROOT / "configs" / "demo.yaml"


def quoted_20s_digest() -> str:
    found = re.findall(
        r"^\s*wire digest\s+([0-9a-f]{64})\s*$", (ROOT / "docs/two-machines.md").read_text(), re.M
    )
    assert len(found) == 1
    return found[0]


def run(tmp_path: Path, run_id: str, *sets: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-m", "fleet.tools", "run", str(DEMO), "--no-progress", "--run-id", run_id]
        + [a for s in (f"logging.dir={tmp_path}", "sim.duration_s=20", *sets) for a in ("--set", s)],
        capture_output=True,
        text=True,
        timeout=600,
        cwd=ROOT,
    )


def pauses(*at_s: float, for_s: float) -> str:
    return (
        "faults.processes=["
        + ", ".join(f"{{process: recorder/rec, at_s: {t}, action: stop, for_s: {for_s}}}" for t in at_s)
        + "]"
    )


def info(mcap: Path) -> str:
    proc = subprocess.run(
        [sys.executable, "-m", "fleet.tools", "info", str(mcap)], capture_output=True, text=True, cwd=ROOT
    )
    assert proc.returncode == 0, proc.stderr
    return proc.stdout


def test_a_recorder_paused_at_three_points_of_a_lockstep_run_logs_it_whole(tmp_path):
    proc = run(tmp_path, "rr-lockstep", pauses(3, 11, 19.5, for_s=5))
    out = proc.stdout + proc.stderr
    assert proc.returncode == 0, out[-4000:]
    assert out.count("launcher: fault: stopping recorder") == 3
    assert re.search(r"wire digest\s+([0-9a-f]{64})", proc.stdout).group(1) == quoted_20s_digest()  # type: ignore[union-attr]
    assert "messages         2001 on 10 channels" in proc.stdout
    assert "lost for good" not in (tmp_path / "rr-lockstep" / "recorder.log").read_text()
    assert "complete" not in info(tmp_path / "rr-lockstep.mcap")


def test_a_realtime_pause_past_the_histories_fails_the_run_naming_what_is_missing(tmp_path):
    # 50 ticks a second: an 8 s pause is 400 ticks, more than a publisher keeps (fleet.bus.HISTORY_SAMPLES)
    proc = run(
        tmp_path, "rr-realtime", "sim.mode=realtime", "sim.dt_s=0.02", "sim.duration_s=12", pauses(3, for_s=8)
    )
    out = proc.stdout + proc.stderr
    assert proc.returncode == 1, out[-4000:]
    said = re.search(r"rr-realtime\.mcap is incomplete: (.*)", out)
    assert said, out[-4000:]
    for channel in ("clock", "truth", "robot/r1/sense", "robot/r2/cmd"):
        assert re.search(rf"{channel} \d+ messages, ticks \d+-\d+", said.group(1)), said.group(1)
    shown = info(tmp_path / "rr-realtime.mcap")
    assert "complete         no" in shown
    assert re.search(r"^\s+clock\s+\d+ messages, ticks \d+-\d+$", shown, re.M), shown
