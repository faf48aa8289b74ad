"""The rerun side: fleet.tools.formats.rerun_log's geometry and entities, and a headless ``fleet run --viewer``.

The unit tests log hand-made messages into an .rrd and read it back with ``rerun.chunk.RrdReader``.
The integration tests run one short real fleet (10 s of sim time, 500 particles) with ``--viewer`` and
no display, so the bridge saves ``logs/<run>.rrd``; they check that rerun accepts it, that it holds
every robot's entities, that ``fleet replay --rrd`` of the run's MCAP gives the same entities and rows,
and that the MCAP's Foxglove view channels come out of ``rerun mcap convert`` as points and poses.
"""

from __future__ import annotations

import itertools
import math
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from mcap.reader import make_reader
from mcap_protobuf.decoder import DecoderFactory
from procs import processes_of
from rerun.chunk import RrdReader

from fleet import wire
from fleet.grid import Grid
from fleet.proto import fleet_pb2 as pb
from fleet.tools.formats import rerun_log
from fleet.tools.formats.mcaplog import iter_log
from fleet.tools.observe import view2d, views

ROOT = Path(__file__).resolve().parents[1]
A1 = ROOT / "configs" / "maps" / "a1_figure8.yaml"
RERUN = Path(sys.executable).with_name("rerun")
ROBOTS = ("r1", "r2")
ROBOT_LEAVES = ("body", "scan", "footprint", "particles", "force")


def rrd_contents(path: Path) -> dict[str, dict[str, list]]:
    """entity path -> component column -> every row's value (static and temporal), in file order."""
    out: dict[str, dict[str, list]] = {}
    for ch in RrdReader(path).store().stream().to_chunks():
        batch = ch.to_record_batch()
        cols = out.setdefault(str(ch.entity_path), {})
        for name in batch.schema.names:
            if ":" in name:
                cols.setdefault(name, []).extend(batch.column(name).to_pylist())
    return out


def flat(rows: list) -> list:
    return [v for row in rows for v in row]


def timed_texts(path: Path) -> list[tuple[object, str]]:
    """The event log as sorted (sim time, text): rerun shows it by time, whatever the chunk order."""
    out: list[tuple[object, str]] = []
    for ch in RrdReader(path).store().stream().to_chunks():
        if str(ch.entity_path) == "/log":
            batch = ch.to_record_batch()
            out += zip(
                batch.column("sim_time").to_pylist(),
                flat(batch.column("TextLog:text").to_pylist()),
                strict=True,
            )
    return sorted(out)


def entity_ticks(path: Path) -> dict[str, set[int]]:
    """entity path -> the ticks (sim time / 0.1 s) it has rows at (static styles left out)."""
    out: dict[str, set[int]] = {}
    for ch in RrdReader(path).store().stream().to_chunks():
        if not ch.is_static:
            times = ch.to_record_batch().column("sim_time").to_pylist()
            out.setdefault(str(ch.entity_path), set()).update(round(t.total_seconds() * 10) for t in times)
    return out


# Every tick must be there: the bus moves samples through zenoh FifoChannels (no GIL on zenoh's receive
# thread, so no link lease runs out under load) and the recorder and the bridge wait for every robot's
# message of the last tick before they close.
TICKS = 60
MIN_TICKS = TICKS
VIEW_EVERY = 5  # the view channels come every 5th tick: logging.view_hz 2 (the default) at dt 0.1 s


def entity_values(path: Path, entity: str, column: str) -> dict[int, object]:
    """tick -> the value of ``column`` on ``entity`` at that tick."""
    out: dict[int, object] = {}
    for ch in RrdReader(path).store().stream().to_chunks():
        if str(ch.entity_path) == entity and not ch.is_static:
            batch = ch.to_record_batch()
            for t, v in zip(
                batch.column("sim_time").to_pylist(), batch.column(column).to_pylist(), strict=True
            ):
                out[round(t.total_seconds() * 10)] = v
    return out


def rows_per_entity(path: Path) -> dict[str, int]:
    """entity path -> number of rows logged on the timeline (static styles left out)."""
    out: dict[str, int] = {}
    for ch in RrdReader(path).store().stream().to_chunks():
        if not ch.is_static:
            out[str(ch.entity_path)] = out.get(str(ch.entity_path), 0) + ch.num_rows
    return out


# ---------------------------------------------------------------------------------------------------
# geometry (pure)


def test_to_view_xy_flips_y_only():
    assert view2d.to_view_xy([1.5, 2.0]).tolist() == [1.5, -2.0]
    assert view2d.to_view_xy([[0.0, -1.0], [3.0, 4.0]]).tolist() == [[0.0, 1.0], [3.0, -4.0]]


def test_map_image_puts_the_highest_row_on_top():
    blocked = np.zeros((3, 4), dtype=bool)
    blocked[0, 1] = True  # lowest y
    grid = Grid(blocked, 0.5, origin_x_m=-1.0, origin_y_m=-2.0)
    img = view2d.map_image(grid)
    assert img.shape == (3, 4) and img.dtype == np.uint8
    assert img[2, 1] == views.MAP_GREYS[wire.OCC_WALL] and (img == views.MAP_GREYS[wire.OCC_WALL]).sum() == 1
    # the image's top-left corner is the map's top-left: x = -1, y = -2 + 3 * 0.5 = -0.5 -> view y 0.5
    assert view2d.map_image_translation(grid) == (-1.0, 0.5, 0.0)


def test_the_walls_image_is_the_walls_alone_opaque_and_the_rest_clear():
    blocked = np.array([[True, True, False], [False, True, False]])  # row 0 the lowest y
    grid = Grid(blocked, 0.5)
    occ = np.where(blocked, wire.OCC_WALL, wire.OCC_FREE).astype(np.uint8)
    occ[0, 0] = wire.OCC_UNKNOWN  # blocked but unknown: not a wall, the map image draws it
    img = view2d.walls_image(grid, occ)
    assert img.shape == (2, 3, 4) and img[..., 3].tolist() == [[0, 255, 0], [0, 255, 0]]
    assert img[1, 1].tolist() == [views.MAP_GREYS[wire.OCC_WALL]] * 3 + [255]
    assert view2d.walls_image(grid)[..., 3].tolist() == [[0, 255, 0], [255, 255, 0]]


def test_body_strip_is_the_outline_and_the_heading_mark_turned_by_the_heading():
    strip = view2d.body_strip(1.0, 2.0, math.pi / 2, 2.0, 1.0, nose_m=1.5)
    assert strip.shape == (8, 2)
    segments = {
        tuple(sorted((tuple(np.round(a, 9)), tuple(np.round(b, 9))))) for a, b in itertools.pairwise(strip)
    }
    # turned by 90 deg, local (u, v) -> (1 - v, 2 + u): front-left (1, 0.5) -> (0.5, 3), and so on
    fl, rl, rr_, fr = (0.5, 3.0), (0.5, 1.0), (1.5, 1.0), (1.5, 3.0)
    front_mid, centre, tip = (1.0, 3.0), (1.0, 2.0), (1.0, 3.5)
    assert segments == {
        tuple(sorted(pair))
        for pair in [
            (centre, front_mid),
            (front_mid, fl),
            (fl, rl),
            (rl, rr_),
            (rr_, fr),
            (fr, front_mid),
            (front_mid, tip),
        ]
    }


def _sense(fov_beams=(1.0, 2.0, 8.0), fiducials=()) -> pb.SensorFrame:
    return wire.decode(
        pb.SensorFrame,
        wire.encode_sense(
            tick=0,
            stamp_ns=0,
            robot_id="r1",
            dt_s=0.1,
            odom_xyt=(1.0, 1.0, math.pi / 2),
            angle_min_rad=-math.pi / 2,
            angle_increment_rad=math.pi / 2,
            range_max_m=8.0,
            ranges_m=np.array(fov_beams, dtype=np.float32),
            fiducials=fiducials,
        ),
    )


def test_scan_footprint_and_sighting_in_the_map_frame():
    s = _sense(fiducials=[(1, 2.0, 0.0, 0.0)])
    # heading +y; beams at -90, 0, +90 deg relative: world 0, 90, 180 deg
    assert view2d.scan_endpoints(s) == pytest.approx(np.array([[2.0, 1.0], [1.0, 3.0], [-7.0, 1.0]]))
    # finder: 5 m range and a 120 deg field of view keep the middle beam only, cut at min(2, 5)
    poly = view2d.footprint_polygon(s, range_m=5.0, fov_rad=math.radians(120))
    assert poly == pytest.approx(np.array([[1.0, 1.0], [1.0, 3.0], [1.0, 1.0]]))
    poly = view2d.footprint_polygon(s, range_m=5.0, fov_rad=math.pi)
    assert poly[1:-1] == pytest.approx(np.array([[2.0, 1.0], [1.0, 3.0], [-4.0, 1.0]]))
    assert view2d.sighting_xy(s) == pytest.approx(np.array([[1.0, 3.0]]))


# ---------------------------------------------------------------------------------------------------
# RunLogger into an .rrd


def _sense_payload(
    k: int, rid: str, xyt: tuple[float, float, float], ranges: list[float], fid: list
) -> bytes:
    """A 3-beam sense frame of tick ``k`` (beams at -1, 0 and 1 rad)."""
    return wire.encode_sense(
        tick=k,
        stamp_ns=k * 100_000_000,
        robot_id=rid,
        dt_s=0.1,
        odom_xyt=xyt,
        angle_min_rad=-1.0,
        angle_increment_rad=1.0,
        range_max_m=8.0,
        ranges_m=np.array(ranges),
        fiducials=fid,
    )


def _cloud_payload(k: int, rid: str, xy: np.ndarray, live: int, ess: float, seen: float, force_xy) -> bytes:
    """A cloud of tick ``k`` (entropy 0.5 nats)."""
    return wire.encode_cloud(
        tick=k,
        stamp_ns=k * 100_000_000,
        robot_id=rid,
        xy=xy,
        total_particles=max(1, len(xy)),
        live_particles=live,
        ess=ess,
        entropy_nats=0.5,
        seen_fraction=seen,
        force_xy=force_xy,
    )


def test_run_logger_entities_values_and_blueprint(tmp_path):
    path = tmp_path / "unit.rrd"
    params = views.ViewParams(ROBOTS)
    rec = rerun_log.open_recording("unit", ROBOTS, rrd_path=path)
    logger = rerun_log.RunLogger(rec, params)
    logger.log_map(Grid(np.zeros((4, 6), dtype=bool), 0.5))
    for k in range(2):
        stamp = k * 100_000_000
        robots = [("r1", (1.0, 2.0, 0.0), False, 0), ("r2", (4.0, 2.0, math.pi), False, 0)]
        logger.take_payload(
            "truth", wire.encode_truth(tick=k, stamp_ns=stamp, robots=robots, target_xyt=(2.5, 3.0, 0.0))
        )
        for rid, xyt, _s, _m in robots:
            fid = [(1, 1.5, 0.0, 0.0)] if rid == "r1" else []
            logger.take_payload(f"robot/{rid}/sense", _sense_payload(k, rid, xyt, [1.0, 1.0, 1.0], fid))
            xy = np.array([[0.5, 0.25]])
            logger.take_payload(f"robot/{rid}/cloud", _cloud_payload(k, rid, xy, 7 + k, 1.0, 0.1, (0.0, 2.0)))
    assert not logger.take_payload("robot/r1/cloud", b"\xff\xff")  # malformed: refused, not raised
    logger.close()
    assert subprocess.run([str(RERUN), "rrd", "verify", str(path)], capture_output=True).returncode == 0
    c = rrd_contents(path)
    for rid in ROBOTS:
        for leaf in ROBOT_LEAVES:
            assert f"/world/robots/{rid}/{leaf}" in c, (rid, leaf)
        for metric, _title in rerun_log.METRICS:
            assert f"/metrics/{metric}/{rid}" in c
    assert c["/metrics/live_particles/r1"]["Scalars:scalars"] == [[7.0], [8.0]]
    assert c["/world/target"]["Points2D:positions"][-1] == [[2.5, -3.0]]  # y up -> view y down
    assert c["/world/robots/r2/particles"]["Points2D:positions"][0] == [[0.5, -0.25]]
    # r1 sees the target 1.5 m ahead: sighting at (2.5, 2) -> (2.5, -2); r2 sees nothing
    assert c["/world/robots/r1/sighting"]["Points2D:positions"][0] == [[2.5, -2.0]]
    assert "Points2D:positions" not in c["/world/robots/r2/sighting"]  # only its static style
    # the force (0, 2) is drawn as a unit arrow from the robot, y flipped
    assert c["/world/robots/r1/force"]["Arrows2D:vectors"][0] == [[0.0, -1.0]]
    assert c["/world/robots/r1/force"]["Arrows2D:origins"][0] == [[1.0, -2.0]]
    texts = flat(c["/log"]["TextLog:text"])
    assert texts == [
        "r1: first observation of the target at t=0.0 s (range 1.50 m, bearing 0 deg)",
        "team: first observation of the target at t=0.0 s, by r1",
    ]
    # the layout of the start, then the one framed on the map once the map is in (the viewer's active one)
    assert len(RrdReader(path).blueprints()) == 2
    # legible at any zoom: each robot has a marker of ROBOT_MIN_PX on screen (a negative radius is ui
    # points); no text label over the map hides a robot; a metre grid and a scale bar
    for rid in ROBOTS:
        marker = c[f"/world/robots/{rid}/marker"]
        assert marker["Points2D:radii"][0] == [-rerun_log.ROBOT_MIN_PX] and "Points2D:labels" not in marker
    assert c["/world/robots/r1/marker"]["Points2D:positions"][-1] == [[1.0, -2.0]]
    assert "Points2D:labels" not in c["/world/target"] and "Points2D:labels" not in c["/world/target/marker"]
    assert c["/world/target/marker"]["Points2D:radii"][0] == [-rerun_log.TARGET_MIN_PX]
    assert len(c["/world/grid"]["LineStrips2D:strips"][0]) == 4 + 3  # the 3 m x 2 m map, every metre
    assert "Image:buffer" in c["/world/map/walls"]  # the walls again, over the densities
    assert c["/world/scale/label"]["Points2D:labels"][0] == ["1 m"]


def test_the_density_is_drawn_by_default_and_the_points_on_request(tmp_path):
    from fleet.density import DensityGrid

    g = DensityGrid(0.0, 0.0, 1.0, 3, 2)
    counts = np.array([[0, 0, 5], [1, 0, 0]], dtype=np.uint32)
    payload = wire.encode_cloud(
        tick=0, stamp_ns=0, robot_id="r1", xy=np.array([[2.5, 0.5]]), total_particles=6, live_particles=6,
        ess=6.0, entropy_nats=1.0, seen_fraction=0.0, force_xy=(0.0, 0.0), density=(g, counts),
    )  # fmt: skip
    out = {}
    for view in ("density", "points", "both"):
        path = tmp_path / f"{view}.rrd"
        rec = rerun_log.open_recording("unit", ROBOTS, rrd_path=path)
        logger = rerun_log.RunLogger(rec, views.ViewParams(ROBOTS, cloud_view=view))
        logger.log_map(wire.encode_map(Grid(np.zeros((4, 6), dtype=bool), 0.5)))
        logger.take_payload("robot/r1/cloud", payload)
        logger.close()
        out[view] = rrd_contents(path)
    c = out["density"]
    assert "Points2D:positions" not in c["/world/robots/r1/particles"]
    (buffer,) = c["/world/robots/r1/density"]["Image:buffer"]
    img = np.asarray(buffer, dtype=np.uint8).reshape(2, 3, 4)
    # row 0 is the top (the highest y), in r1's blue, at density_alpha's opacity
    assert img[..., :3].tolist() == [[[31, 119, 180]] * 3] * 2
    assert img[..., 3].tolist() == views.density_alpha(counts)[::-1].tolist()
    # placed by the view grid: its top-left corner (0, 2) -> view (0, -2), a pixel a cell
    assert c["/world/robots/r1/density"]["Transform3D:translation"] == [[[0.0, -2.0, 0.0]]]
    assert "Image:buffer" not in out["points"]["/world/robots/r1/density"]
    assert out["points"]["/world/robots/r1/particles"]["Points2D:positions"] == [[[2.5, -0.5]]]
    assert "Image:buffer" in out["both"]["/world/robots/r1/density"]
    assert out["both"]["/world/robots/r1/particles"]["Points2D:positions"] == [[[2.5, -0.5]]]


def _log_scripted_run(logger: rerun_log.RunLogger, ticks: int) -> None:
    """Ticks that take every path of a view tick: the target hidden (ticks 3-4), r1's sighting on and
    off, a cloud of no points (tick 4), a zero force (no arrow) on r2's even ticks."""
    logger.log_map(Grid(np.zeros((4, 6), dtype=bool), 0.5))
    for k in range(ticks):
        stamp = k * 100_000_000
        robots = [
            ("r1", (1.0 + 0.1 * k, 2.0, 0.1 * k), False, 0),
            ("r2", (4.0, 2.0 - 0.1 * k, math.pi), False, 0),
        ]
        target = None if k in (3, 4) else (2.5 + 0.1 * k, 3.0, 0.0)
        logger.take_payload(
            "truth", wire.encode_truth(tick=k, stamp_ns=stamp, robots=robots, target_xyt=target)
        )
        for rid, xyt, _s, _m in robots:
            fid = [(1, 1.5, 0.1 * k, 0.0)] if rid == "r1" and k in (1, 2, 5) else []
            logger.take_payload(
                f"robot/{rid}/sense", _sense_payload(k, rid, xyt, [1.0, 2.0 + 0.1 * k, 1.0], fid)
            )
            n = 0 if k == 4 else k + 1
            xy = np.arange(2 * n, dtype=float).reshape(n, 2) * 0.1
            force = (0.0, 0.0) if rid == "r2" and k % 2 == 0 else (1.0, 2.0)
            logger.take_payload(f"robot/{rid}/cloud", _cloud_payload(k, rid, xy, n, 1.0 + k, 0.1 * k, force))
    logger.close()


def _rows_by_time(path: Path) -> dict[tuple[str, str], dict[object, list]]:
    """(entity, component) -> sim time (None: static) -> its values, whatever chunks carried them; the
    recording's own properties (its wall-clock start) left out."""
    out: dict[tuple[str, str], dict[object, list]] = {}
    for ch in RrdReader(path).store().stream().to_chunks():
        if str(ch.entity_path).startswith("/__properties"):
            continue
        batch = ch.to_record_batch()
        times = [None] * batch.num_rows if ch.is_static else batch.column("sim_time").to_pylist()
        for name in batch.schema.names:
            if ":" in name:
                rows = out.setdefault((str(ch.entity_path), name), {})
                for t, v in zip(times, batch.column(name).to_pylist(), strict=True):
                    if v is not None:
                        rows.setdefault(t, []).append(v)
    return out


def test_a_batched_logger_records_the_same_rows_as_one_sent_a_tick_at_a_time(tmp_path):
    paths = {}
    for batch in (1, 3, 200):
        paths[batch] = tmp_path / f"batch{batch}.rrd"
        rec = rerun_log.open_recording("unit", ROBOTS, rrd_path=paths[batch])
        _log_scripted_run(rerun_log.RunLogger(rec, views.ViewParams(ROBOTS), batch), ticks=8)
        assert (
            subprocess.run([str(RERUN), "rrd", "verify", str(paths[batch])], capture_output=True).returncode
            == 0
        )
    one = _rows_by_time(paths[1])
    assert one == _rows_by_time(paths[3]) == _rows_by_time(paths[200])
    # and the rows are the scripted ones: 8 bodies a robot, a cloud of none at tick 4, clears where hidden
    assert len(one[("/world/robots/r1/body", "LineStrips2D:strips")]) == 8
    at = {
        round(t.total_seconds() * 10): v
        for t, v in one[("/world/robots/r1/particles", "Points2D:positions")].items()
    }
    assert at[4] == [[]] and len(at[2][0]) == 3

    def ticks(entity: str, component: str) -> list[int]:
        return sorted(round(t.total_seconds() * 10) for t in one[(entity, component)])

    assert ticks("/world/target", "Clear:is_recursive") == [3]  # hidden at 3, still hidden at 4
    assert ticks("/world/target", "Points2D:positions") == [0, 1, 2, 5, 6, 7]
    assert ticks("/world/robots/r1/sighting", "Clear:is_recursive") == [3, 6]
    assert ticks("/world/robots/r2/force", "Arrows2D:vectors") == [1, 3, 5, 7]
    with pytest.raises(ValueError, match="batch_view_ticks"):
        rerun_log.RunLogger(
            rerun_log.open_recording("x", ROBOTS, rrd_path=tmp_path / "x.rrd"), views.ViewParams(ROBOTS), 0
        )


# ---------------------------------------------------------------------------------------------------
# a real headless run with --viewer


@pytest.fixture(scope="module")
def viewer_run(tmp_path_factory, standing_fork_server):
    """The integration tests' shared run with ``--viewer`` (forked from the worker's standing server)."""
    tmp = tmp_path_factory.mktemp("viewer")
    cfg = tmp / "viewer.yaml"
    # the target starts 1.5 m in front of r1, so the run has sightings and a "first observation" event
    cfg.write_text(
        f"""
map: {{path: {A1}, cell_m: 0.15}}
sim: {{seed: 2, dt_s: 0.1, duration_s: 6.0, mode: lockstep}}
robots:
  - {{id: r1, start: {{x_m: 8.5, y_m: 1.1, theta_deg: 180}}}}
  - {{id: r2, start: {{x_m: 11.5, y_m: 1.1, theta_deg: 0}}}}
target: {{behaviour: wander, start: {{x_m: 7.0, y_m: 1.1, theta_deg: 0}}}}
controller: {{particles: 500, force_subset: 100}}
logging: {{dir: {tmp / "logs"}, cloud_view: both}}
"""
    )
    env = {k: v for k, v in os.environ.items() if k not in ("DISPLAY", "WAYLAND_DISPLAY")}
    if standing_fork_server is not None:
        env["FLEET_FORK_SERVER"] = str(standing_fork_server)
    run_id = "it-viewer"
    proc = subprocess.run(
        [
            sys.executable,
            "-m",
            "fleet.tools",
            "run",
            str(cfg),
            "--run-id",
            run_id,
            "--no-progress",
            "--viewer",
        ],
        capture_output=True,
        text=True,
        timeout=240,
        cwd=tmp,
        env=env,
    )
    assert proc.returncode == 0, proc.stderr
    assert processes_of(run_id, cfg) == [], "processes left behind"
    return {
        "mcap": tmp / "logs" / f"{run_id}.mcap",
        "rrd": tmp / "logs" / f"{run_id}.rrd",
        "tmp": tmp,
        "proc": proc,
    }


@pytest.mark.integration
def test_headless_viewer_run_saves_an_rrd_rerun_verifies(viewer_run):
    assert "no display: saving the recording to" in viewer_run["proc"].stderr
    assert f"viewer recording {viewer_run['rrd']}" in viewer_run["proc"].stdout
    verify = subprocess.run(
        [str(RERUN), "rrd", "verify", str(viewer_run["rrd"])], capture_output=True, text=True
    )
    assert verify.returncode == 0, verify.stderr


@pytest.mark.integration
def test_live_rrd_holds_every_robots_entities(viewer_run):
    c = rrd_contents(viewer_run["rrd"])
    ticks = entity_ticks(viewer_run["rrd"])
    everyone = [f"/world/robots/{rid}/{leaf}" for rid in ROBOTS for leaf in ("body", "scan", "footprint")]
    everyone += [f"/metrics/{metric}/{rid}" for rid in ROBOTS for metric, _title in rerun_log.METRICS]
    # everything but the events comes at the view rate: every VIEW_EVERY-th tick, every one of them
    clouds = [f"/world/robots/{rid}/{leaf}" for rid in ROBOTS for leaf in ("particles", "density")]
    for path in [*everyone, "/world/target", *clouds]:  # logging.cloud_view both: points and density
        assert ticks[path] == set(range(0, TICKS, VIEW_EVERY)), path
    assert "Image:buffer" in c["/world/map"] and "Image:buffer" in c["/world/robots/r2/density"]
    assert ticks["/world/robots/r1/sighting"]
    assert any("r1: first observation of the target" in t for t in flat(c["/log"]["TextLog:text"]))
    # the truth's target pose at the last view tick, y flipped
    truths = [wire.decode(pb.Truth, p) for ch, p, _t in iter_log(viewer_run["mcap"]) if ch == "truth"]
    last = [t for t in truths if t.tick % VIEW_EVERY == 0][-1]
    assert c["/world/target"]["Points2D:positions"][-1][0] == pytest.approx(
        [last.target.x_m, -last.target.y_m], abs=1e-5
    )
    assert len(RrdReader(viewer_run["rrd"]).blueprints()) == 2  # the start's, then framed on the map


@pytest.mark.integration
def test_replay_rrd_has_the_live_entities_and_rows(viewer_run):
    out = viewer_run["tmp"] / "replay.rrd"
    proc = subprocess.run(
        [sys.executable, "-m", "fleet.tools", "replay", str(viewer_run["mcap"]), "--rrd", str(out)],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert proc.returncode == 0, proc.stderr
    assert "ends early" not in proc.stderr
    live, replay = entity_ticks(viewer_run["rrd"]), entity_ticks(out)
    assert set(replay) == set(live)
    for entity, column in [("/world/target", "Points2D:positions")] + [
        (f"/world/robots/{rid}/{leaf}", col)
        for rid in ROBOTS
        for leaf, col in (
            ("particles", "Points2D:positions"),
            ("density", "Image:buffer"),
            ("body", "LineStrips2D:strips"),
            ("scan", "LineStrips2D:strips"),
        )
    ]:
        a, b = entity_values(viewer_run["rrd"], entity, column), entity_values(out, entity, column)
        both = set(a) & set(b)
        assert len(both) == TICKS // VIEW_EVERY, entity
        assert all(a[k] == b[k] for k in both), entity  # the same code drew the same thing
    firsts = [x for _t, x in timed_texts(viewer_run["rrd"]) if "first observation" in x]
    assert firsts and firsts == [x for _t, x in timed_texts(out) if "first observation" in x]
    assert len(RrdReader(out).blueprints()) == 2


@pytest.mark.integration
def test_rerun_mcap_convert_gives_points3d_clouds_and_poses(viewer_run):
    out = viewer_run["tmp"] / "converted.rrd"
    proc = subprocess.run(
        [str(RERUN), "mcap", "convert", str(viewer_run["mcap"]), "-o", str(out)],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert proc.returncode == 0, proc.stderr
    c = rrd_contents(out)
    wire_counts: dict[str, int] = {}
    viewed: dict[str, int] = {}  # wire messages of a tick that has views: every VIEW_EVERY-th
    for ch, _p, t_ns in iter_log(viewer_run["mcap"]):
        wire_counts[ch] = wire_counts.get(ch, 0) + 1
        viewed[ch] = viewed.get(ch, 0) + (round(t_ns / 1e8) % VIEW_EVERY == 0)
    for i, rid in enumerate(ROBOTS):
        cloud = c[f"/view/robot/{rid}/cloud"]
        clouds = wire_counts[f"robot/{rid}/cloud"]
        assert MIN_TICKS <= clouds <= TICKS
        # one PointCloud per recorded cloud message of a viewed tick
        assert len(cloud["Points3D:positions"]) == viewed[f"robot/{rid}/cloud"] > 0
        assert len(cloud["Points3D:positions"][-1]) > 0
        r, g, b = views.ROBOT_COLORS[i]
        assert cloud["Points3D:colors"][-1][0] == (r << 24) | (g << 16) | (b << 8) | 255  # packed RGBA
        pose = c[f"/view/robot/{rid}/pose"]
        assert len(pose["InstancePoses3D:translations"]) == viewed["truth"]
        assert flat(c[f"/view/robot/{rid}/tf"]["Transform3D:child_frame"])[-1] == f"{rid}/base_link"
    assert len(c["/view/target/pose"]["InstancePoses3D:translations"]) == viewed["truth"]
    assert MIN_TICKS <= wire_counts["truth"] <= TICKS


@pytest.mark.integration
def test_every_view_channel_of_the_run_decodes_as_its_foxglove_type(viewer_run):
    counts: dict[str, int] = {}
    schemas: dict[str, str] = {}
    with open(viewer_run["mcap"], "rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        for schema, channel, _m, decoded in reader.iter_decoded_messages():
            assert type(decoded).DESCRIPTOR.full_name == schema.name
            counts[channel.topic] = counts.get(channel.topic, 0) + 1
            schemas[channel.topic] = schema.name
    view_schemas = {t: s for t, s in schemas.items() if views.is_view_topic(t)}
    expected = {
        "view/map": "foxglove.Grid",
        "view/target/pose": "foxglove.PoseInFrame",
        "view/scene": "foxglove.SceneUpdate",
        "view/log": "foxglove.Log",
    }
    for rid in ROBOTS:
        expected |= {
            f"view/robot/{rid}/pose": "foxglove.PoseInFrame",
            f"view/robot/{rid}/tf": "foxglove.FrameTransform",
            f"view/robot/{rid}/scan": "foxglove.LaserScan",
            f"view/robot/{rid}/cloud": "foxglove.PointCloud",
            f"view/robot/{rid}/density": "foxglove.Grid",
        }
    assert view_schemas == expected
    assert counts["view/map"] == 1
    assert MIN_TICKS <= counts["truth"] <= TICKS

    def viewed(n: int) -> int:  # ticks 0..n-1 of which every VIEW_EVERY-th has views
        return -(-n // VIEW_EVERY)

    assert counts["view/scene"] == viewed(counts["truth"])
    for rid in ROBOTS:  # one view message per wire message of a viewed tick
        assert counts[f"view/robot/{rid}/pose"] == counts[f"view/robot/{rid}/tf"] == viewed(counts["truth"])
        assert counts[f"view/robot/{rid}/scan"] == viewed(counts[f"robot/{rid}/sense"])
        assert counts[f"view/robot/{rid}/cloud"] == viewed(counts[f"robot/{rid}/cloud"])
        assert counts[f"view/robot/{rid}/density"] == viewed(counts[f"robot/{rid}/cloud"])
    assert all(schemas[t].startswith("searchfleet.v1.") for t in schemas if not views.is_view_topic(t))


def test_bridge_over_a_memory_bus_waits_for_the_last_clouds(tmp_path):
    """The bridge's loop: map fetched when the simulator appears, every message logged, and a last
    cloud that arrives after its controller's token went away (zenoh sends declarations ahead of
    queued data) still makes it into the recording."""
    import logging
    import threading

    from fleet.config import load_config
    from fleet.keys import Keys
    from fleet.memory_bus import MemoryBus, MemoryNetwork
    from fleet.proc import StopFlag
    from fleet.tools.taps.bridge import Bridge

    cfg_path = tmp_path / "c.yaml"
    cfg_path.write_text(f"map: {{path: {A1}}}\nrobots:\n  - {{id: r1, start: {{x_m: 8.5, y_m: 1.1}}}}\n")
    cfg = load_config(cfg_path, check_map=False)
    keys = Keys("b1")
    net = MemoryNetwork()
    rrd = tmp_path / "b1.rrd"
    logger = rerun_log.RunLogger(
        rerun_log.open_recording("b1", ("r1",), rrd_path=rrd), views.ViewParams(("r1",))
    )
    bridge = Bridge(cfg, keys, MemoryBus(net), logger, logging.getLogger("test-bridge"), StopFlag())
    thread = threading.Thread(target=bridge.run)
    thread.start()
    while keys.alive("bridge", "viewer") not in net.alive:
        thread.join(0.01)  # its token follows its subscription
    sim, ctl = MemoryBus(net), MemoryBus(net)
    sim.serve(keys.map, lambda: wire.encode_map(Grid(np.zeros((3, 3), dtype=bool), 1.0)))
    sim.declare_alive(keys.alive("simserver", "sim"))
    ctl.declare_alive(keys.alive("controller", "r1"))

    def cloud_payload(k: int) -> bytes:
        return wire.encode_cloud(
            tick=k,
            stamp_ns=k * 10**8,
            robot_id="r1",
            xy=np.array([[1.0, 1.0]]),
            total_particles=1,
            live_particles=1,
            ess=1.0,
            entropy_nats=0.0,
            seen_fraction=0.5,
            force_xy=(1.0, 0.0),
        )

    for k in range(2):
        sim.publish(
            keys.truth,
            wire.encode_truth(
                tick=k, stamp_ns=k * 10**8, robots=[("r1", (1.0, 1.0, 0.0), False, 0)], target_xyt=None
            ),
        )
        sim.publish(keys.clock, wire.encode_clock(tick=k, stamp_ns=k * 10**8, last_tick=1))
        if k == 0:
            ctl.publish(keys.cloud("r1"), cloud_payload(0))
        # commands are not the viewer's: the bridge does not even take them
        ctl.publish(
            keys.cmd("r1"),
            wire.encode_command(tick=k, stamp_ns=k * 10**8, robot_id="r1", linear_mps=0.1, angular_radps=0.0),
        )
    ctl.close()
    sim.publish(keys.clock, wire.encode_clock(tick=2, stamp_ns=2 * 10**8, last_tick=1, final=True))
    ctl.publish(keys.cloud("r1"), cloud_payload(1))  # overtaken by the token's removal
    thread.join(20)
    assert not thread.is_alive()
    sim.close()
    assert bridge.count == 7 and bridge.all_in()  # 2 truth, 3 clock, 2 cloud, and no command
    rows = rows_per_entity(rrd)
    assert rows["/world/robots/r1/particles"] == 2 and rows["/world/robots/r1/body"] == 2
    assert "Image:buffer" in rrd_contents(rrd)["/world/map"]
    assert "/log" not in rows  # the controller left at the end of the run: no death reported
