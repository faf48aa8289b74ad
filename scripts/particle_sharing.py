"""What a shared particle subset does to the receiver's cloud: ``python scripts/particle_sharing.py``.

The paper's mode 3 (section 4, ``comms.mode: particles``) has each searcher send its force subset
(N_s particles) to its teammates, which put them in their clouds (``Brain._merge_shared``). This script
runs the B1 world (``configs/b1_office.yaml``: two searchers, 120-degree sensors, the wanderer) in one
process, as ``tests/demo_steps.py`` runs the demo, for ``--ticks`` ticks of each ``--seeds`` seed,
before the first sighting (the ticks of Table 1), and measures, at every merge, what the received points
are to the receiver:

- ``seen_now``: the share of the points merged that lie in the receiver's own footprint of this very
  tick, eliminated at once;
- ``already_swept``: the share that lies in 1 m cells where the receiver's cloud held no particle just
  before (hypotheses it had ruled out: 2000 particles spread evenly over B1's floor leave e^-5 of them
  empty), of which ``in_sender_view`` lies in the sender's own footprint of the tick the share was
  made in: the sender saw that spot empty and still sent it;
- ``distinct``: distinct positions over the cloud's size after the step (both modes), the cloud's
  diversity, and the robots' first sightings in each mode.

It prints one table per mode. A measurement, not a test: ``tests/test_controller_share_merge.py``
holds the mechanism it found.
"""

from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path
from typing import Any

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from controller.brain import Brain, Detection, Observation, SensorGeometry, ShareOut, Teammate  # noqa: E402
from controller.params import BrainParams  # noqa: E402
from controller.weighting import seen_by_any  # noqa: E402
from fleet.config import load_config  # noqa: E402
from fleet.maps import free_space, load_map, planning_grid, resolve  # noqa: E402
from fleet.seeds import RngPurpose, rng_for  # noqa: E402
from simserver.build import build_world  # noqa: E402

B1 = ROOT / "configs" / "b1_office.yaml"
SUPPORT_CELL_M = 1.0  # a uniform cloud of 2000 over B1's free floor leaves e^-5 of these cells empty


class ProbedBrain(Brain):
    """A brain that notes, at each merge, where the received points fall (module docstring)."""

    notes: list[dict[str, float]]
    recording = True  # before the team's first sighting only: negative information alone
    mate_footprints_sent: list[Any] = []  # noqa: RUF012  (set before every step)
    own_footprint_now: Any = None

    def _merge_shared(self, mates: list[Teammate]) -> None:
        before = self.particles.copy()
        slots_before = set(map(tuple, before[:, :2].round(9)))
        super()._merge_shared(mates)
        changed = np.any(self.particles[:, :2] != before[:, :2], axis=1)
        pts = self.particles[changed, :2]
        self._merged = pts
        if not len(pts) or not self.recording:
            return
        cell = SUPPORT_CELL_M
        held = {(int(a), int(b)) for a, b in np.floor(before[:, :2] / cell)}
        swept = np.array([(int(a), int(b)) not in held for a, b in np.floor(pts / cell)])
        sender_fp = [fp for m, fp in zip(mates, self.mate_footprints_sent, strict=False) if fp is not None]
        in_view = (
            seen_by_any(sender_fp, pts[:, 0], pts[:, 1], self.params.footprint_margin_m)
            if sender_fp
            else np.zeros(len(pts), dtype=bool)
        )
        self.notes.append(
            {
                "merged": float(len(pts)),
                "already_swept": float(swept.mean()),
                "in_sender_view": float((swept & in_view).mean()),
                "echo": float(np.mean([tuple(p) in slots_before for p in pts.round(9)])),
                "in_own_last_view": float(
                    seen_by_any(
                        [self.own_footprint_now], pts[:, 0], pts[:, 1], self.params.footprint_margin_m
                    ).mean()
                )
                if getattr(self, "own_footprint_now", None) is not None
                else 0.0,
            }
        )

    def _footprints(self, obs, mates):  # type: ignore[no-untyped-def]
        fps = super()._footprints(obs, mates)
        merged = getattr(self, "_merged", None)
        if merged is not None and len(merged) and self.notes and self.recording:
            own = seen_by_any(fps[:1], merged[:, 0], merged[:, 1], self.params.footprint_margin_m)
            self.notes[-1]["seen_now"] = float(own.mean())
        self._merged = None
        self.own_footprint_now = fps[0]
        return fps


def run(seed: int, mode: str, ticks: int) -> tuple[list[dict[str, float]], list[float], dict[str, int]]:
    cfg = load_config(B1, [f"sim.seed={seed}", f"comms.mode={mode}", "target.min_start_distance_m=8"])
    info = resolve(load_map(cfg.map_path), cfg.map.exterior, cfg.map.unknown)
    world = build_world(
        cfg,
        info.grid,
        rng_for(cfg.sim.seed, RngPurpose.SIM_WORLD),
        rng_for(cfg.sim.seed, RngPurpose.SIM_STARTS),
    )
    grid = planning_grid(info.grid, cfg.map.cell_m, cfg.map.min_obstacle_px)
    ids = [r.id for r in cfg.robots]
    fid = cfg.sensors.fiducial
    brains: dict[str, ProbedBrain] = {}
    shares: dict[str, ShareOut] = {}
    sent_fp: dict[str, object] = {}
    notes: list[dict[str, float]] = []
    distinct: list[float] = []
    first: dict[str, int] = {}
    for tick in range(ticks):
        results = {}
        for s in world.sense():
            if s.robot_id not in brains:
                sensors = SensorGeometry(
                    world.laser.angle_min_rad, world.laser.angle_increment_rad, world.laser.range_max_m,
                    math.radians(fid.fov_deg), fid.range_max_m,
                )  # fmt: skip
                free = free_space(grid, np.array([[s.odom.x_m, s.odom.y_m]]))
                b = ProbedBrain(
                    grid, free, BrainParams.from_config(cfg, s.robot_id), sensors,
                    rng_for(cfg.sim.seed, RngPurpose.CONTROLLER, ids.index(s.robot_id)), sight_grid=info.grid,
                )  # fmt: skip
                b.notes = notes
                brains[s.robot_id] = b
            if s.fiducials and s.robot_id not in first:
                first[s.robot_id] = tick
            obs = Observation(
                tick, cfg.sim.dt_s, s.odom.x_m, s.odom.y_m, s.odom.theta_rad, np.asarray(s.ranges_m, np.float64),
                tuple(Detection(f.fiducial_id, f.range_m, f.bearing_rad, f.heading_rad) for f in s.fiducials),
            )  # fmt: skip
            mates = [
                Teammate(
                    rid,
                    sh.x_m,
                    sh.y_m,
                    sh.theta_rad,
                    math.radians(fid.fov_deg),
                    fid.range_max_m,
                    1.0,
                    sh.target_xy,
                    None if sh.particles_xy is None else sh.particles_xy.astype(np.float64),
                )
                for rid, sh in shares.items()
                if rid != s.robot_id
            ]
            brain = brains[s.robot_id]
            brain.recording = not first
            brain.mate_footprints_sent = [sent_fp.get(m.robot_id) for m in mates]
            r = brain.step(obs, mates)
            results[s.robot_id] = r
            if not first:
                xy = brain.particles[:, :2]
                distinct.append(len(np.unique(xy, axis=0)) / len(xy))
        sent_fp = {rid: brains[rid].own_footprint_now for rid in results}
        shares = {rid: r.share for rid, r in results.items()}
        world.step({rid: (r.linear_mps, r.angular_radps) for rid, r in results.items()})
        if len(first) == len(ids):
            break
    before_sighting = [n for n in notes]  # every merge up to the last tick run
    return before_sighting, distinct, first


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, nargs="+", default=[1, 2, 3, 4])
    ap.add_argument("--ticks", type=int, default=600, help="ticks of 0.1 s per seed (stops once both saw it)")
    args = ap.parse_args()
    for mode in ("pose", "particles"):
        all_notes: list[dict[str, float]] = []
        dist: list[float] = []
        for seed in args.seeds:
            notes, distinct, first = run(seed, mode, args.ticks)
            all_notes += notes
            dist += distinct
            print(f"{mode} seed {seed}: first sightings (s) { ({k: v / 10 for k, v in first.items()}) }")
        print(f"{mode}: distinct positions / cloud before the first sighting: median {np.median(dist):.3f}")
        if all_notes:
            for key in ("merged", "seen_now", "in_own_last_view", "already_swept", "in_sender_view", "echo"):
                vals = [n[key] for n in all_notes if key in n]
                print(f"  {key:<15} mean {np.mean(vals):.4f}  median {np.median(vals):.4f}  (n {len(vals)})")
    return 0


if __name__ == "__main__":
    sys.exit(main())
