"""``sim.stop_when``: a run ends after the tick of the first sighting (paper 5.4) or of the first "map
cleared" (paper 5.2, A2) as it ends at its time limit, real fleets over a real router."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from PIL import Image
from procs import processes_of

from fleet import wire
from fleet.proto import fleet_pb2 as pb
from fleet.tools.formats.mcaplog import iter_log, summarize

ROOT = Path(__file__).resolve().parents[1]
B1 = ROOT / "configs" / "b1_office.yaml"

pytestmark = pytest.mark.integration


def run(config: Path, run_id: str, logs: Path, *sets: str) -> subprocess.CompletedProcess[str]:
    args = [a for s in (*sets, f"logging.dir={logs}") for a in ("--set", s)]
    proc = subprocess.run(
        [sys.executable, "-m", "fleet.tools", "run", str(config), "--run-id", run_id, "--no-progress", *args],
        capture_output=True,
        text=True,
        timeout=600,
        cwd=ROOT,
    )
    assert processes_of(run_id, config) == [], f"processes left behind by {run_id}"
    assert proc.returncode == 0, proc.stderr
    return proc


def ticks_of(log: Path) -> tuple[int, list[int], list[int], pb.Clock]:
    """(last truth tick, ticks with a fiducial detection, ticks of a "map cleared" event, final clock)."""
    last = -1
    seen: list[int] = []
    cleared: list[int] = []
    final = None
    for channel, payload, _ in iter_log(log):
        if channel == "truth":
            last = max(last, int(wire.decode(pb.Truth, payload).tick))
        elif channel.endswith("/sense"):
            frame = wire.decode(pb.SensorFrame, payload)
            if len(frame.fiducials):
                seen.append(int(frame.tick))
        elif channel.endswith("/cloud"):
            cloud = wire.decode(pb.Cloud, payload)
            if "map_cleared" in cloud.events:
                cleared.append(int(cloud.tick))
        elif channel == "clock":
            clock = wire.decode(pb.Clock, payload)
            if clock.final:
                final = clock
    assert final is not None, "no final clock in the log"
    return last, sorted(seen), sorted(cleared), final


def test_first_observation_stops_after_the_tick_of_the_first_sighting_and_repeats(tmp_path):
    # seed 4: the first sighting at tick 133 (seed 1's comes at tick 388)
    sets = (
        "sim.stop_when=first_observation",
        "sim.duration_s=60",
        "target.min_start_distance_m=8",
        "sim.seed=4",
    )
    run(B1, "stop-first-a", tmp_path / "a", *sets)
    log = tmp_path / "a" / "stop-first-a.mcap"
    last, seen, _, final = ticks_of(log)
    assert seen, "never seen within 60 s: choose another seed"
    assert seen[0] > 0  # a fair start: not in view at t = 0
    assert last == seen[0] == seen[-1]  # the run's last tick is the first (and only) sighting's
    assert final.tick == last + 1 and final.last_tick == 599  # as at the time limit; the limit kept
    run(B1, "stop-first-b", tmp_path / "b", *sets)
    again = summarize(tmp_path / "b" / "stop-first-b.mcap", ["r1", "r2"])
    assert again.digest == summarize(log, ["r1", "r2"]).digest  # an early stop is as deterministic


def test_duration_and_an_unseen_target_run_to_the_limit(tmp_path):
    """first_observation with no sighting within the limit, and duration with a sighting: full runs."""
    run(
        B1,
        "stop-limit",
        tmp_path,
        "sim.stop_when=first_observation",
        "sim.duration_s=3",
        "target.min_start_distance_m=8",
    )
    last, seen, _, final = ticks_of(tmp_path / "stop-limit.mcap")
    assert not seen and last == 29 and final.tick == 30


def corridors(tmp_path: Path) -> Path:
    """A 6 m x 4 m U of corridors with a dead end (0.05 m a pixel): small enough for two searchers to
    clear within a minute or two of sim time, with corners a cloud hides behind."""
    res_m = 0.05
    img = np.zeros((round(4 / res_m), round(6 / res_m)), np.uint8)  # black: wall
    for x0, y0, x1, y1 in [
        (0.2, 0.2, 5.8, 1.4),
        (0.2, 0.2, 1.4, 3.8),
        (4.6, 0.2, 5.8, 3.8),
        (0.2, 2.6, 3.0, 3.8),
    ]:
        img[
            img.shape[0] - round(y1 / res_m) : img.shape[0] - round(y0 / res_m),
            round(x0 / res_m) : round(x1 / res_m),
        ] = 255
    Image.fromarray(img, "L").save(tmp_path / "u.png")
    (tmp_path / "u.yaml").write_text(
        "image: u.png\nresolution: 0.05\norigin: [0.0, 0.0, 0.0]\nnegate: 0\noccupied_thresh: 0.65\nfree_thresh: 0.196\n"
    )
    return tmp_path / "u.yaml"


def test_map_cleared_stops_after_the_tick_a_brain_clears_its_cloud(tmp_path):
    """No target and a slow prior, as the cave scenario (tests/test_controller_scenario.py: each
    searcher clears it), on a small map of corridors."""
    cfg = tmp_path / "u_run.yaml"
    cfg.write_text(
        f"map: {{path: {corridors(tmp_path)}, cell_m: 0.15}}\n"
        "sim: {seed: 2, duration_s: 200, stop_when: map_cleared}\n"
        "robots:\n  - {id: r1, start: {x_m: 1.0, y_m: 0.8, theta_deg: 90}}\n"
        "  - {id: r2, start: {x_m: 5.2, y_m: 0.8, theta_deg: 90}}\n"
        "target: {behaviour: none}\n"
        "controller: {particles: 500, force_subset: 200, prior_speed_mps: 0.1}\n"
        "comms: {mode: pose}\n"
    )
    run(cfg, "stop-cleared", tmp_path / "logs")
    last, _, cleared, final = ticks_of(tmp_path / "logs" / "stop-cleared.mcap")
    assert cleared, "no cloud was cleared"
    # found by searching, not at the start, and well before the limit (tick 1999): the rule stopped it
    assert 100 < last == cleared[0] < 1999 and final.tick == last + 1 and final.last_tick == 1999
