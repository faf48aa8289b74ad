"""No silent waits: the run's bar is set from sim time (no TqdmWarning, never past its total), a replay
into rerun shows its progress over the log's sim time, and the experiment report names its steps."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from fleet.tools.experiments.report import write_report

ROOT = Path(__file__).resolve().parents[1]
DEMO = ROOT / "configs" / "demo.yaml"
# the bar is what is checked, not the search
FEWER_PARTICLES = ("--set", "controller.particles=300", "--set", "controller.force_subset=60")


def fleet(*args: str, cwd: Path) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-m", "fleet", *args], capture_output=True, text=True, timeout=600, cwd=cwd
    )


def frames(stderr: str) -> list[str]:
    """What a terminal showed, one redraw of a bar or one line each."""
    return [f.strip() for f in stderr.replace("\r", "\n").splitlines() if f.strip()]


@pytest.mark.integration
def test_a_30_s_run_and_its_replay_show_progress_without_a_tqdm_warning(tmp_path):
    run = fleet(
        "run", str(DEMO), "--set", "sim.duration_s=30", "--set", f"logging.dir={tmp_path}", "--run-id", "p30",
        *FEWER_PARTICLES, cwd=tmp_path,
    )  # fmt: skip
    assert run.returncode == 0, run.stderr[-3000:]
    assert "TqdmWarning" not in run.stderr and "clamping" not in run.stderr, run.stderr[-3000:]
    bars = [f for f in frames(run.stderr) if f.startswith("run p30:")]
    assert bars and "100%" in bars[-1] and "30.0/30.0 sim s" in bars[-1], bars[-3:]
    shown = [float(f.split("|")[2].split("/")[0]) for f in bars]
    assert shown == sorted(shown) and max(shown) == 30.0

    replay = fleet("replay", str(tmp_path / "p30.mcap"), "--rrd", str(tmp_path / "p30.rrd"), cwd=tmp_path)
    assert replay.returncode == 0, replay.stderr
    bars = [f for f in frames(replay.stderr) if f.startswith("replay p30:")]
    assert bars and "100%" in bars[-1] and "/30.0 sim s" in bars[-1], frames(replay.stderr)
    assert "TqdmWarning" not in replay.stderr
    quiet = fleet(
        "replay", str(tmp_path / "p30.mcap"), "--rrd", str(tmp_path / "q.rrd"), "--no-progress", cwd=tmp_path
    )
    assert quiet.returncode == 0, quiet.stderr
    (line,) = frames(quiet.stderr)  # the closing line alone
    assert line.startswith("replay: ") and line.endswith(f"logged to {tmp_path / 'q.rrd'}")


def test_the_report_names_each_step_as_it_goes(tmp_path):
    rng = np.random.default_rng(0)
    rows = [
        {
            "experiment": "e", "condition": c, "params": {"comms.mode": c}, "trial": i, "seed": 1 + i,
            "robot": robot, "limit_s": 100.0, "first_seen_s": float(rng.uniform(0, 100)), "censored": False,
            "distance_m": float(rng.uniform(5, 50)), "valid": True, "missed_commands": 0,
        }
        for c in ("none", "pose") for i in range(6) for robot in ("r1", "r2", "team")
    ]  # fmt: skip
    spec = {
        "name": "e",
        "metrics": ["first_seen_s", "distance_m", "unobserved_s"],  # unobserved_s has no data: no plot
        "figures": [{"kind": "histogram", "metric": "first_seen_s", "per": "team", "cols": "comms.mode"}],
    }
    heard: list[tuple[str, int, int]] = []
    write_report(rows, spec, tmp_path, np.random.default_rng(1), lambda *step: heard.append(step))
    assert [what for what, _d, _t in heard] == [
        "e: the paper's tables and the descriptives",
        "e: figure 1 (histogram)",
        "e: box plot of first_seen_s",
        "e: box plot of distance_m",
        "written",
    ]
    assert [done for _w, done, _t in heard] == [0, 1, 2, 3, 4]
    assert heard[-1][2] == 4 and all(done <= total for _w, done, total in heard)
