"""Draw the paper's experiment maps as ROS map_server pairs (PNG + YAML) into configs/maps/.

(``configs`` is a link to ``fleet/examples/configs``: the maps ship inside the package.)

The paper's maps (section 5) are only shown as pictures, so the project draws its own stand-ins, to the
stated sizes, with numpy rectangles at 0.05 m per pixel:

- ``a1_figure8`` (section 5.1, A1, after Jung & Sukhatme 2004): a figure-8 corridor world, 20 m x 12 m,
  1.8 m corridors: an outer ring of corridors with a middle cross corridor, so two loops share it;
- ``b1_office`` (section 5.3, B1): a 24 m x 20.5 m office, rooms off a corridor ring, so the target is
  often occluded;
- ``b2_tasc`` (section 5.4, B2): a 70 m x 19 m office building after SFU TASC, two long corridors joined
  by cross corridors and a lobby into loops, with many rooms and suites behind doors.

Pixels: 0 = wall, 254 = free, 205 = unknown (the solid inside of the figure-8's blocks, service cores).
Every room opens through a doorway at least 1.0 m wide (a Pioneer is 0.511 m x 0.4 m); the outer walls
are closed. The drawing is plain numpy with no randomness and the PNG carries no timestamp, so a rerun
writes byte-identical files (tests/test_maps.py checks it)::

    .venv/bin/python scripts/draw_maps.py            # writes configs/maps/
    .venv/bin/python scripts/draw_maps.py --out /tmp/maps
"""

from __future__ import annotations

import argparse
import io
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from PIL import Image

RESOLUTION_M = 0.05
PX_PER_M = 20  # 1 / RESOLUTION_M, exact
WALL = 0
FREE = 254
UNKNOWN = 205
OUTER_WALL_M = 0.2
INNER_WALL_M = 0.15
DOOR_M = 1.0

REPO = Path(__file__).resolve().parents[1]
DEFAULT_OUT = REPO / "fleet" / "examples" / "configs" / "maps"


def px(metres: float) -> int:
    """Metres to whole pixels; every coordinate in this file is a multiple of 0.05 m."""
    value = metres * PX_PER_M
    rounded = round(value)
    if abs(value - rounded) > 1e-6:
        raise ValueError(f"{metres} m is not a multiple of {RESOLUTION_M} m")
    return int(rounded)


@dataclass(frozen=True)
class Rect:
    """An axis-aligned rectangle in metres, map frame (y up): x0 <= x < x1, y0 <= y < y1."""

    x0: float
    y0: float
    x1: float
    y1: float


@dataclass
class Plan:
    """A floor plan: free spaces (rooms, corridors) walled by ``wall_m``, doors cut through the walls."""

    name: str
    width_m: float
    height_m: float
    description: str
    starts: Sequence[tuple[float, float, float]]
    wall_m: float = INNER_WALL_M
    spaces: list[Rect] = field(default_factory=list)
    doors: list[Rect] = field(default_factory=list)
    solids: list[Rect] = field(default_factory=list)

    def space(self, x0: float, y0: float, x1: float, y1: float) -> None:
        self.spaces.append(Rect(x0, y0, x1, y1))

    def door_v(self, x_mid: float, y0: float, y1: float, width_m: float = DOOR_M) -> None:
        """A doorway through a horizontal wall: free from y0 to y1, ``width_m`` wide centred at x_mid."""
        self.doors.append(Rect(x_mid - width_m / 2, y0, x_mid + width_m / 2, y1))

    def door_h(self, y_mid: float, x0: float, x1: float, width_m: float = DOOR_M) -> None:
        """A doorway through a vertical wall: free from x0 to x1, ``width_m`` wide centred at y_mid."""
        self.doors.append(Rect(x0, y_mid - width_m / 2, x1, y_mid + width_m / 2))

    def solid(self, x0: float, y0: float, x1: float, y1: float) -> None:
        """A wall block inside a free space (a pillar, a counter)."""
        self.solids.append(Rect(x0, y0, x1, y1))


def row_of_rooms(
    plan: Plan, x0: float, x1: float, y0: float, y1: float, widths: Sequence[float]
) -> list[Rect]:
    """Rooms side by side from x0 to x1, separated by inner walls; the last room takes what is left."""
    rooms = []
    x = x0
    for width in widths:
        rooms.append(Rect(x, y0, x + width, y1))
        x = round(x + width + plan.wall_m, 2)
    if x1 - x < 1.5:
        raise ValueError(f"{plan.name}: rooms overrun the row {x0}..{x1} m")
    rooms.append(Rect(x, y0, x1, y1))
    for room in rooms:
        plan.spaces.append(room)
    return rooms


def render(plan: Plan) -> np.ndarray:
    """uint8 image, row 0 = top (image orientation), of the plan."""
    rows, cols = px(plan.height_m), px(plan.width_m)
    world = np.full((rows, cols), UNKNOWN, dtype=np.uint8)  # row 0 = bottom while drawing

    def paint(rect: Rect, value: int, grow_m: float = 0.0) -> None:
        r0 = max(px(rect.y0 - grow_m), 0)
        r1 = min(px(rect.y1 + grow_m), rows)
        c0 = max(px(rect.x0 - grow_m), 0)
        c1 = min(px(rect.x1 + grow_m), cols)
        world[r0:r1, c0:c1] = value

    for rect in plan.spaces:
        paint(rect, WALL, plan.wall_m)
    for rect in plan.spaces:
        paint(rect, FREE)
    for rect in plan.doors:
        paint(rect, FREE)
    for rect in plan.solids:
        paint(rect, WALL)
    t = px(OUTER_WALL_M)
    world[:t, :] = WALL
    world[-t:, :] = WALL
    world[:, :t] = WALL
    world[:, -t:] = WALL
    return np.ascontiguousarray(np.flipud(world))


def a1_figure8() -> Plan:
    """Section 5.1 (A1): two loops of 1.8 m corridors sharing a middle corridor; searchers start at the bottom."""
    plan = Plan(
        name="a1_figure8",
        width_m=20.0,
        height_m=12.0,
        description="figure-8 corridor world, 20 m x 12 m, 1.8 m corridors, two loops sharing a middle corridor",
        starts=[(8.5, 1.1, 180.0), (11.5, 1.1, 0.0)],
        wall_m=0.2,
    )
    lo, hi = 0.2, 2.0  # corridor band next to each outer wall
    plan.space(lo, lo, 19.8, hi)  # bottom corridor
    plan.space(lo, 10.0, 19.8, 11.8)  # top corridor
    plan.space(lo, lo, hi, 11.8)  # left corridor
    plan.space(18.0, lo, 19.8, 11.8)  # right corridor
    plan.space(9.1, lo, 10.9, 11.8)  # middle cross corridor: the figure 8's waist
    return plan


def b1_office() -> Plan:
    """Section 5.3 (B1): a 24 m x 20.5 m office; rooms off a corridor ring, a meeting room and labs inside."""
    plan = Plan(
        name="b1_office",
        width_m=24.0,
        height_m=20.5,
        description="24 m x 20.5 m office: a ring of 1.8 m corridors, 19 rooms off it behind 1 m doors",
        starts=[(11.0, 5.75, 180.0), (13.0, 5.75, 0.0)],
    )
    w = plan.wall_m
    # Corridors: south and north run wall to wall, west and east join them into a loop.
    s_lo, s_hi = 4.85, 6.65
    n_lo, n_hi = 13.85, 15.65
    plan.space(0.2, s_lo, 23.8, s_hi)
    plan.space(0.2, n_lo, 23.8, n_hi)
    plan.space(4.85, s_hi, 6.65, n_lo)
    plan.space(17.35, s_hi, 19.15, n_lo)
    # South rooms, doors up into the south corridor.
    south = row_of_rooms(plan, 0.2, 23.8, 0.2, s_lo - w, [4.5, 3.6, 3.6, 4.8, 3.0])
    for room, offset in zip(south, [2.6, 1.0, 2.6, 2.4, 1.5, 2.0], strict=True):
        plan.door_v(room.x0 + offset, room.y1, s_lo)
    # North rooms, doors down into the north corridor; the corner room opens into its neighbour only.
    north = row_of_rooms(plan, 0.2, 23.8, n_hi + w, 20.3, [3.0, 5.2, 3.6, 3.6, 4.0])
    for room, offset in zip(north[1:], [1.0, 1.8, 2.6, 2.0, 2.3], strict=True):
        plan.door_v(room.x0 + offset, n_hi, room.y0)
    plan.door_h(18.0, north[0].x1, north[1].x0)
    # West and east rooms between the corridors, doors into the side corridors.
    mid_lo, mid_hi = s_hi + w, n_lo - w
    for x0, x1, door_x0, door_x1 in ((0.2, 4.7, 4.7, 4.85), (19.3, 23.8, 19.15, 19.3)):
        plan.space(x0, mid_lo, x1, 10.2)
        plan.space(x0, 10.2 + w, x1, mid_hi)
        plan.door_h(mid_lo + 1.2, door_x0, door_x1)
        plan.door_h(mid_hi - 1.4, door_x0, door_x1)
    # The inner block: a meeting room with two doors and two labs, the lower one a short cut.
    plan.space(6.8, mid_lo, 11.0, mid_hi)
    plan.door_h(8.0, 6.65, 6.8)
    plan.door_v(9.6, mid_hi, n_lo)
    plan.solid(8.0, 9.0, 9.8, 11.2)  # the meeting table
    plan.space(11.15, mid_lo, 17.2, 10.0)
    plan.door_v(12.4, s_hi, mid_lo)
    plan.door_h(8.2, 17.2, 17.35)
    plan.space(11.15, 10.15, 17.2, mid_hi)
    plan.door_v(15.6, mid_hi, n_lo)
    return plan


def b2_tasc() -> Plan:
    """Section 5.4 (B2): a 70 m x 19 m office building after SFU TASC, "its topology is complex"."""
    plan = Plan(
        name="b2_tasc",
        width_m=70.0,
        height_m=19.0,
        description=(
            "70 m x 19 m office building: two 2 m corridors joined into three loops, "
            "a lobby, 53 rooms and suites behind 1 m doors"
        ),
        starts=[(21.0, 5.35, 180.0), (25.0, 5.35, 0.0), (21.0, 13.65, 180.0), (25.0, 13.65, 0.0)],
    )
    w = plan.wall_m
    s_lo, s_hi = 4.35, 6.35  # south corridor
    n_lo, n_hi = 12.65, 14.65  # north corridor
    mid_lo, mid_hi = s_hi + w, n_lo - w  # the band of rooms between the corridors
    plan.space(0.2, s_lo, 62.0, s_hi)
    plan.space(0.2, n_lo, 62.0, n_hi)
    # Cross corridors: west end, two in the middle; the east end is a lobby. Three loops.
    plan.space(0.2, s_hi, 2.2, n_lo)
    plan.space(22.0, s_hi, 24.0, n_lo)
    plan.space(44.0, s_hi, 46.0, n_lo)
    plan.space(62.0, s_lo, 69.8, n_hi)  # lobby
    plan.solid(64.8, 7.6, 65.4, 8.2)  # lobby pillars
    plan.solid(64.8, 10.8, 65.4, 11.4)
    plan.solid(67.4, 8.4, 67.8, 10.6)  # reception counter

    # South offices along the outer wall, each opening up into the south corridor (or the lobby).
    south_widths = [4.0, 3.2, 3.2, 3.2, 6.0, 3.2, 3.2, 3.2, 3.2, 4.8, 3.2, 3.2, 3.2, 6.0, 3.2, 3.2, 3.2]
    south = row_of_rooms(plan, 0.2, 69.8, 0.2, s_lo - w, south_widths)
    for i, room in enumerate(south):
        if i == 7:  # an inner office of a suite: its door is to its neighbour
            plan.door_h(2.0, south[6].x1, room.x0)
            continue
        offset = 1.0 if i % 2 == 0 else room.x1 - room.x0 - 1.0
        plan.door_v(room.x0 + offset, room.y1, s_lo)

    # North offices along the outer wall, opening down into the north corridor (or the lobby).
    north_widths = [3.4, 3.4, 3.4, 5.2, 3.4, 3.4, 3.4, 3.4, 6.4, 3.4, 3.4, 3.4, 3.4, 3.4, 5.0, 3.4]
    north = row_of_rooms(plan, 0.2, 69.8, n_hi + w, 18.8, north_widths)
    for i, room in enumerate(north):
        if i == 11:  # suite again
            plan.door_h(16.8, north[10].x1, room.x0)
            continue
        offset = room.x1 - room.x0 - 1.0 if i % 2 == 0 else 1.0
        plan.door_v(room.x0 + offset, n_hi, room.y0)

    # The middle band between the corridors, per block between cross corridors.
    half = 9.45  # the back-to-back rooms' shared wall runs from 9.45 to 9.6 m
    blocks = [(2.35, 21.85), (24.15, 43.85), (46.15, 61.85)]
    # Block 1: two rows of offices back to back, a service core (unknown) in the middle.
    low = row_of_rooms(plan, 2.35, 8.55, mid_lo, half, [3.0])
    high = row_of_rooms(plan, 2.35, 8.55, half + w, mid_hi, [3.0])
    for room in low:
        plan.door_v(room.x0 + 1.0, s_hi, room.y0)
    for room in high:
        plan.door_v(room.x0 + 1.0, room.y1, n_lo)
    # (8.7 .. 12.3: stairs and lifts, left unknown)
    lab = Rect(12.45, mid_lo, 21.85, mid_hi)  # a lab right through the band: doors on both corridors
    plan.spaces.append(lab)
    plan.door_v(13.6, s_hi, mid_lo)
    plan.door_v(20.4, lab.y1, n_lo)
    plan.solid(15.0, 8.4, 19.4, 9.0)  # benches
    plan.solid(15.0, 10.0, 19.4, 10.6)
    # Block 2: offices facing each corridor.
    low = row_of_rooms(plan, blocks[1][0], blocks[1][1], mid_lo, half, [4.0, 4.0, 5.5])
    high = row_of_rooms(plan, blocks[1][0], blocks[1][1], half + w, mid_hi, [3.5, 3.5, 3.5, 3.5])
    for i, room in enumerate(low):
        plan.door_v(room.x0 + (1.0 if i % 2 else 2.0), s_hi, room.y0)
    for i, room in enumerate(high):
        if i == 2:  # reached through the office below it
            below = low[2]
            plan.door_v(room.x0 + 1.75, below.y1, room.y0)
            continue
        plan.door_v(room.x0 + (2.0 if i % 2 else 1.0), room.y1, n_lo)
    # Block 3: a seminar room across the band, a small dead-end corridor with offices, a core.
    seminar = Rect(46.15, mid_lo, 53.0, mid_hi)
    plan.spaces.append(seminar)
    plan.door_h(mid_lo + 1.5, 46.0, 46.15)
    plan.door_v(51.5, seminar.y1, n_lo)
    plan.space(53.15, 8.6, 61.85, 10.4)  # dead-end corridor from the lobby
    plan.doors.append(Rect(61.85, 8.6, 62.0, 10.4))  # its open end
    for x0, x1 in ((53.15, 57.0), (57.15, 61.85)):
        plan.space(x0, mid_lo, x1, 8.45)
        plan.door_v(x0 + 1.6, 8.45, 8.6)
    plan.space(57.15, 10.55, 61.85, mid_hi)
    plan.door_v(58.4, 10.4, 10.55)
    # (53.15 .. 57.0 above the dead-end corridor: plant room, left unknown)
    return plan


PLANS = (a1_figure8, b1_office, b2_tasc)


def png_bytes(image: np.ndarray) -> bytes:
    """8-bit grayscale PNG, maximum compression, no metadata chunks (so the bytes are reproducible)."""
    buffer = io.BytesIO()
    Image.fromarray(image, mode="L").save(buffer, format="PNG", optimize=True, compress_level=9)
    return buffer.getvalue()


def yaml_text(plan: Plan) -> str:
    starts = ", ".join(f"[{x:.2f}, {y:.2f}, {t:.0f}]" for x, y, t in plan.starts)
    return (
        f"# {plan.name}: {plan.description}.\n"
        "# Drawn by scripts/draw_maps.py (do not edit; change the script and rerun it).\n"
        "# 0 = wall, 254 = free, 205 = unknown; image row 0 is the top (ROS map_server).\n"
        f"# Suggested searcher start poses [x_m, y_m, theta_deg]: {starts}\n"
        f"image: {plan.name}.png\n"
        f"resolution: {RESOLUTION_M}\n"
        "origin: [0.0, 0.0, 0.0]\n"
        "negate: 0\n"
        "occupied_thresh: 0.65\n"
        "free_thresh: 0.196\n"
        "mode: trinary\n"
    )


def write_maps(out_dir: Path) -> list[Path]:
    """Draw every plan into ``out_dir``; returns the written paths."""
    out_dir.mkdir(parents=True, exist_ok=True)
    written = []
    for make in PLANS:
        plan = make()
        png_path = out_dir / f"{plan.name}.png"
        yaml_path = out_dir / f"{plan.name}.yaml"
        png_path.write_bytes(png_bytes(render(plan)))
        yaml_path.write_text(yaml_text(plan), encoding="utf-8")
        written += [png_path, yaml_path]
    return written


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument(
        "--out", type=Path, default=DEFAULT_OUT, help=f"output directory (default {DEFAULT_OUT})"
    )
    args = parser.parse_args(argv)
    for path in write_maps(args.out):
        print(f"wrote {path} ({path.stat().st_size} bytes)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
