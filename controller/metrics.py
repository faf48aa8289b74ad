"""Per-tick measures of the search, for the recorder (issue: "per-tick metrics").

- Entropy of the cloud on the grid (section 3: the searchers "should try to decrease the entropy of the
  probability distribution over target locations"): the particles binned into planning-grid cells,
  ``H = -sum_c p_c ln p_c`` with p_c the fraction of particles in cell c. ln(N) for N particles in N
  different cells, 0 when the whole cloud sits in one cell.
- Seen fraction: the share of the reachable free cells that have ever been inside a footprint this
  brain knows of (its own and, when poses are shared, its teammates'): coverage since the start. Each
  footprint is rasterised by walking its beams in steps of 0.7 cell up to the beam's range, marking the
  cells passed (a step under a cell's width cannot jump a cell along the beam; a cell the beam only clips
  at a corner may be missed, and the next tick's beams, a few centimetres on, catch it).
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from controller.kernels import grid_entropy, mark_beams
from controller.weighting import Footprint
from fleet.grid import Grid


def cloud_entropy_nats(
    rows: NDArray[np.int64], cols: NDArray[np.int64], n_cols: int, scratch: NDArray[np.int32] | None = None
) -> float:
    """Entropy, in nats, of the particles' distribution over grid cells.

    ``scratch`` is a zeroed int32 array of at least rows x cols entries, reused across calls (it is left
    zeroed); without one a temporary is allocated.
    """
    flat = np.ascontiguousarray(rows * n_cols + cols, dtype=np.int64)
    if flat.size == 0:
        return 0.0
    if scratch is None:
        scratch = np.zeros(int(flat.max()) + 1, dtype=np.int32)
    return float(grid_entropy(flat, scratch))


class Coverage:
    """Cells of the reachable free space ever seen by a footprint (the ``seen_fraction`` metric)."""

    def __init__(self, grid: Grid, free: NDArray[np.bool_]) -> None:
        self.grid = grid
        self.free = np.ascontiguousarray(free, dtype=bool)
        self.seen = np.zeros(free.shape, dtype=bool)
        self.free_cells = int(free.sum())
        self.seen_cells = 0

    def mark(self, fp: Footprint) -> None:
        """Mark the free cells along the footprint's beams (within its field of view and range)."""
        g = self.grid
        rel = fp.angle_min_rad + fp.angle_increment_rad * np.arange(fp.ranges_m.size)
        keep = np.abs(rel) <= fp.half_fov_rad + 1e-9
        reach = np.ascontiguousarray(np.minimum(fp.ranges_m[keep], fp.range_m))
        angles = np.ascontiguousarray(fp.theta_rad + rel[keep])
        self.seen_cells += int(
            mark_beams(
                self.seen, self.free, g.cell_m, g.origin_x_m, g.origin_y_m, fp.x_m, fp.y_m, angles, reach, 0.7
            )
        )

    @property
    def fraction(self) -> float:
        return self.seen_cells / self.free_cells if self.free_cells else 0.0
