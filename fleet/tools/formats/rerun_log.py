"""A run as rerun entities: the one place (with :mod:`fleet.tools.taps.bridge`) that imports rerun.

The live bridge and ``fleet replay`` both hand decoded wire messages to a :class:`RunLogger`, so a
recording looks the same whether it was streamed from the bus or read back from an MCAP log: same
entities, same colours (:data:`fleet.tools.observe.views.ROBOT_COLORS`), same events (:class:`fleet.tools.observe.events.EventTracker`),
same default :func:`blueprint`, all on one ``sim_time`` timeline (a duration, in sim time; the wall
clock is never logged, so a lockstep run gives the same recording every time).

Frames. The map frame is y up (ROS, and the project's Grid). Rerun's 2D view draws y *down*, so every
position is logged as ``(x, -y)`` and headings as ``-theta``; the map image is flipped to match (row 0
of the image is the top, the highest y). Nothing is shown mirrored. That geometry is pure numpy, in
:mod:`fleet.tools.observe.view2d`.

The layout (:func:`blueprint`) is sent again once the map is in: the 2D view framed on the map and
its scale bar (visual bounds), above the plots for a long, low map (B2) and beside them otherwise.

Entities (``<id>`` a robot id; colours per robot, the target's truth in red)::

    world/map                      Image, the occupancy grid (static, under everything)
    world/map/walls                Image, its walls alone, over the densities (static)
    world/grid                     LineStrips2D: a faint grey metre grid (every 1 m, or 5 m on a map over 30 m)
    world/scale                    LineStrips2D + label: a scale bar under the map's lower left corner, light
    world/target                   Points2D: the target's TRUE position (truth; never read by a robot), a
                                   red disc of its radius; world/target/marker, the same in TARGET_MIN_PX on
                                   screen, under it. No text label, so nothing of it hides a robot
    world/robots/<id>/body         LineStrips2D: the Pioneer's oriented outline and a heading line (true pose)
    world/robots/<id>/marker       Points2D: a dot of ROBOT_MIN_PX on screen at the robot, whatever the zoom
                                   (a 0.5 m body is a pixel on a 70 m map), in the robot's colour, which the
                                   plots' legends name; no text label over the map
    world/robots/<id>/scan         LineStrips2D: the laser beams as rays from the odometry pose
    world/robots/<id>/footprint    LineStrips2D: the fiducial finder's unoccluded footprint (negative information)
    world/robots/<id>/density      Image: the whole particle cloud (the robot's estimate of the target),
                                   every particle counted per view cell, in the robot's colour, over the map
                                   (``logging.cloud_view`` density or both; the default)
    world/robots/<id>/particles    Points2D: the cloud's points on the wire (cloud_view points or both, and
                                   a log whose clouds carry no density)
    world/robots/<id>/sighting     Points2D: where the robot's fiducial finder puts the target, while it sees it
                                   (a dot in the robot's colour, drawn over the red truth)
    world/robots/<id>/force        Arrows2D: direction of the potential-field force (paper eqs. 5-8)
    metrics/<metric>/<id>          Scalars: live_particles, ess, entropy_nats, seen_fraction
    log                            TextLog: the run's events
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
import rerun as rr
import rerun.blueprint as rrb
from google.protobuf.message import Message
from numpy.typing import ArrayLike, NDArray
from rerun.blueprint.encodings import TextLogColumn

from fleet import wire
from fleet.density import DensityGrid
from fleet.occupancy import Grid
from fleet.proto import fleet_pb2 as pb
from fleet.tools.observe.events import Event, EventTracker
from fleet.tools.observe.target_views import target_color
from fleet.tools.observe.view2d import (
    body_strip,
    density_image,
    density_translation,
    footprint_polygon,
    map_image,
    map_image_translation,
    scale_marks,
    scan_endpoints,
    sighting_xy,
    to_view_xy,
    view_bounds,
    walls_image,
    wide_layout,
)
from fleet.tools.observe.views import TARGET_COLOR, ViewParams, free_cells, robot_color

APP_ID = "searchfleet"
TIMELINE = "sim_time"
DEFAULT_VIEWER_URL = "rerun+http://127.0.0.1:9876/proxy"
METRICS: tuple[tuple[str, str], ...] = (
    ("live_particles", "live particles"),
    ("ess", "effective sample size"),
    ("entropy_nats", "entropy (nats)"),
    ("seen_fraction", "seen fraction"),
)
FLUSH_TIMEOUT_S = 10.0
LIVE_BATCH_VIEW_TICKS = 10  # a lockstep run's bridge sends rerun 10 view ticks at a time (5 s of sim at 2 Hz)
REPLAY_BATCH_VIEW_TICKS = 200  # a replay has no one waiting: larger batches
ROBOT_MIN_PX = 6.0  # screen radius of a robot's marker (rerun ui points: negative radii)
TARGET_MIN_PX = 5.0  # screen radius of the target's marker
GRID_COLOR = (110, 110, 110, 60)  # neutral grey, faint: no robot's colour
SCALE_COLOR = (235, 235, 235)  # the scale bar and its label, light on the viewer's dark background
_LEVEL = {"INFO": "INFO", "WARNING": "WARN", "ERROR": "ERROR"}


def robot_path(robot_id: str, leaf: str) -> str:
    return f"world/robots/{robot_id}/{leaf}"


def metric_path(metric: str, robot_id: str) -> str:
    return f"metrics/{metric}/{robot_id}"


def _ui_px(px: float) -> float:
    """A radius in screen points whatever the zoom: rerun reads a negative radius as UI points."""
    return -float(px)


def _rgba(rgb: tuple[int, int, int], alpha: int = 255) -> list[int]:
    return [rgb[0], rgb[1], rgb[2], alpha]


# ---------------------------------------------------------------------------------------------------
# blueprint and recording


_LOG_COLUMNS = rrb.TextLogColumns(
    text_log_columns=[
        TextLogColumn("EntityPath", visible=False),
        TextLogColumn("LogLevel"),
        TextLogColumn("Body"),
    ]
)


def blueprint(robot_ids: Sequence[str] = (), grid: Grid | None = None) -> rrb.Blueprint:
    """The default layout: the 2D map large, per-metric time series (one line per robot, in its colour,
    two by two so that every robot's name fits in the legends) and the event log; the time panel on
    ``sim_time``. With the map's ``grid`` the 2D view is framed on the map and its scale bar, and a
    long, low map goes above the plots (which then stand in a row) instead of beside them."""
    del robot_ids  # every robot's series lives under its metric's view; nothing per robot to lay out
    legend = rrb.PlotLegend(visible=True)
    series = [
        rrb.TimeSeriesView(origin=f"metrics/{m}", name=title, plot_legend=legend) for m, title in METRICS
    ]
    events = rrb.TextLogView(origin="log", name="events", columns=_LOG_COLUMNS)
    bounds = None
    if grid is not None:
        x_range, y_range = view_bounds(grid)
        bounds = rrb.VisualBounds2D(x_range=x_range, y_range=y_range)
    world = rrb.Spatial2DView(origin="world", name="map (x right, y up)", visual_bounds=bounds)
    if grid is not None and wide_layout(grid):
        layout: rrb.Container = rrb.Vertical(world, rrb.Horizontal(*series, events), row_shares=[3, 2])
    else:
        plots = rrb.Grid(*series, grid_columns=2)
        layout = rrb.Horizontal(world, rrb.Vertical(plots, events, row_shares=[3, 1]), column_shares=[3, 2])
    return rrb.Blueprint(
        layout,
        rrb.BlueprintPanel(state="collapsed"),
        rrb.SelectionPanel(state="collapsed"),
        rrb.TimePanel(timeline=TIMELINE, state="collapsed"),
    )


def viewer_executable() -> str | None:
    """The rerun viewer that came with rerun-sdk (so a spawn works without the venv on PATH), else None."""
    import importlib.util

    spec = importlib.util.find_spec("rerun_cli")
    if spec is not None and spec.origin is not None:
        exe = Path(spec.origin).with_name("rerun")
        if exe.is_file():
            return str(exe)
    return None


def open_recording(
    recording_id: str,
    robot_ids: Sequence[str],
    *,
    rrd_path: str | Path | None = None,
    spawn: bool = False,
    viewer_url: str | None = None,
    name: str | None = None,
) -> rr.RecordingStream:
    """A recording stream with the default blueprint, to a file, a spawned viewer, or a viewer's URL.

    Call before opening a zenoh session: spawning a viewer starts a process.
    """
    rec = rr.RecordingStream(APP_ID, recording_id=recording_id)
    bp = blueprint(robot_ids)
    if rrd_path is not None:
        Path(rrd_path).parent.mkdir(parents=True, exist_ok=True)
        rec.save(rrd_path, default_blueprint=bp)
    elif spawn:
        rr.spawn(default_blueprint=bp, recording=rec, executable_path=viewer_executable())
    else:
        rec.connect_grpc(viewer_url or DEFAULT_VIEWER_URL, default_blueprint=bp)
    rec.set_log_time_enabled(False)
    rec.set_log_tick_enabled(False)
    rec.send_recording_name(name or recording_id)
    return rec


class _Rows:
    """One entity's rows on the timeline that have not gone to rerun yet (:meth:`RunLogger.flush`).

    ``kind`` names the archetype: ``points`` (Points2D positions, any number a row), ``strip`` (one
    LineStrips2D strip a row), ``scalar`` (Scalars) or ``arrow`` (Arrows2D, one origin and vector a row).
    """

    def __init__(self, kind: str) -> None:
        self.kind = kind
        self.times_ns: list[int] = []
        self.values: list[NDArray[np.float32]] = []

    def add(self, stamp_ns: int, value: NDArray[np.float32]) -> None:
        self.times_ns.append(stamp_ns)
        self.values.append(value)

    def columns(self) -> Any:
        """The rows as rerun component columns, one row per time."""
        v = self.values
        if self.kind == "points":
            return rr.Points2D.columns(positions=np.concatenate(v)).partition([len(a) for a in v])
        if self.kind == "strip":
            return rr.LineStrips2D.columns(strips=v)
        if self.kind == "scalar":
            return rr.Scalars.columns(scalars=np.concatenate(v))
        both = np.stack(v)  # (rows, 2, 2): origin, vector
        return rr.Arrows2D.columns(origins=both[:, 0], vectors=both[:, 1])


class RunLogger:
    """Decoded wire messages of one run -> rerun entities on ``rec`` (see the module docstring).

    Colours, radii and draw orders never change, so they are logged once, static, and each tick logs
    only positions: rerun joins the two at query time, and the per-tick cost halves.

    The positions, scans, clouds and plots of ``batch_view_ticks`` view ticks go to rerun together,
    as columns (``send_columns``, one call an entity), not one ``log`` call an entity a tick: rerun's
    per-call work is most of what a view tick costs. The rows and their times are the same either way;
    what changes is when they reach the viewer: up to ``batch_view_ticks`` view ticks late (the
    bridge batches :data:`LIVE_BATCH_VIEW_TICKS` in a lockstep run, a fraction of a wall second there).
    With ``batch_view_ticks=1`` (a real-time run's bridge) each message's rows go as it is drawn:
    about three times the CPU of one ``log`` call a row, which a real-time run has to spare (about 2 %
    of a core for the demo's two robots). Events, clears and the map go at once.
    """

    def __init__(self, rec: rr.RecordingStream, params: ViewParams, batch_view_ticks: int = 1) -> None:
        if batch_view_ticks < 1:
            raise ValueError(f"batch_view_ticks must be at least 1 (got {batch_view_ticks})")
        self.rec = rec
        self.params = params
        self.batch_view_ticks = batch_view_ticks
        self._rows: dict[str, _Rows] = {}
        self._batch_stamps: set[int] = set()  # the view ticks in the rows not yet sent
        self._stamp_ns = 0  # the view tick being drawn
        self.events = EventTracker(params.robot_ids)
        self.map_logged = False
        self.target_shown = False
        self.sighting_shown: dict[str, bool] = {}
        self.robot_xy: dict[str, tuple[float, float]] = {}  # latest odometry position, where forces start
        self.density_grid: dict[str, DensityGrid] = {}  # each robot's view grid, once placed
        self.map_grid: Grid | None = None
        self._free: dict[DensityGrid, NDArray[np.float64]] = {}  # free_cells of the map, per view grid
        self.closed = False
        self.flush_error = ""  # set by close() when the sink did not take everything
        self._style_target()
        for rid in params.robot_ids:
            self._style_robot(rid)

    def color(self, robot_id: str) -> tuple[int, int, int]:
        return robot_color(self.params.robot_ids, robot_id)

    def _static(self, path: str, archetype: Any) -> None:
        self.rec.log(path, archetype, static=True)

    def _style_target(self) -> None:
        self._static(
            "world/target",
            rr.Points2D.from_fields(
                radii=[self.params.target_radius_m], colors=[_rgba(TARGET_COLOR)], draw_order=50.0
            ),
        )
        self._static(
            "world/target/marker",
            rr.Points2D.from_fields(
                radii=[_ui_px(TARGET_MIN_PX)],
                colors=[_rgba(TARGET_COLOR)],
                draw_order=49.0,
            ),
        )

    def _style_robot(self, rid: str) -> None:
        rgb = self.color(rid)
        rgba = _rgba(rgb)
        self._static(
            robot_path(rid, "body"), rr.LineStrips2D.from_fields(colors=[rgba], radii=[0.03], draw_order=40.0)
        )
        self._static(  # its own pose estimate (controller.localization: mcl), beside the true body
            robot_path(rid, "estimate"),
            rr.LineStrips2D.from_fields(colors=[_rgba(rgb, 150)], radii=[0.015], draw_order=41.0),
        )
        self._static(
            robot_path(rid, "marker"),
            rr.Points2D.from_fields(
                colors=[rgba],
                radii=[_ui_px(ROBOT_MIN_PX)],
                draw_order=45.0,
            ),
        )
        self._static(
            robot_path(rid, "scan"),
            rr.LineStrips2D.from_fields(colors=[_rgba(rgb, 60)], radii=[0.008], draw_order=10.0),
        )
        self._static(
            robot_path(rid, "footprint"),
            rr.LineStrips2D.from_fields(colors=[_rgba(rgb, 200)], radii=[0.015], draw_order=11.0),
        )
        self._static(
            robot_path(rid, "particles"),
            rr.Points2D.from_fields(colors=[_rgba(rgb, 200)], radii=[0.035], draw_order=30.0),
        )
        self._static(
            robot_path(rid, "density"), rr.Image.from_fields(draw_order=-50.0, magnification_filter="Linear")
        )
        self._static(
            robot_path(rid, "sighting"),
            rr.Points2D.from_fields(colors=[rgba], radii=[0.09], draw_order=55.0),
        )
        self._static(
            robot_path(rid, "force"),
            rr.Arrows2D.from_fields(colors=[_rgba((30, 30, 30))], radii=[0.025], draw_order=42.0),
        )
        for metric, _title in METRICS:
            self._static(metric_path(metric, rid), rr.SeriesLines(colors=[rgba], names=[rid], widths=[2.0]))

    def _time(self, stamp_ns: int) -> None:
        self.rec.set_time(TIMELINE, duration=np.timedelta64(int(stamp_ns), "ns"))

    # -- inputs -------------------------------------------------------------------------------------
    def log_map(self, grid: Grid | bytes) -> None:
        """The occupancy grid, once, static (the same at every time), under everything else.

        Given the wire's map payload (``fleet.wire.encode_map``) it also draws unknown and outside cells
        apart from walls."""
        occupancy = None
        if isinstance(grid, bytes | bytearray):
            grid, occupancy = wire.decode_map_occupancy(bytes(grid))
        self.map_grid = grid
        self.rec.log(
            "world/map",
            rr.Transform3D(translation=map_image_translation(grid), scale=[grid.cell_m, grid.cell_m, 1.0]),
            static=True,
        )
        self.rec.log(
            "world/map", rr.Image(map_image(grid, occupancy), color_model="L", draw_order=-100.0), static=True
        )
        # the walls again over the densities (which a smoothed count spreads a little into them)
        self.rec.log(
            "world/map/walls",
            rr.Image(walls_image(grid, occupancy), color_model="RGBA", draw_order=-45.0),
            static=True,
        )
        # framed on the map now that it is known (the layout sent at the start had no bounds)
        self.rec.send_blueprint(blueprint(self.params.robot_ids, grid), make_active=True, make_default=True)
        grid_lines, bar, label_xy, label = scale_marks(grid)
        self._static(
            "world/grid",
            rr.LineStrips2D.from_fields(
                strips=grid_lines,
                colors=[list(GRID_COLOR)],
                radii=[_ui_px(0.5)],
                draw_order=-90.0,
            ),
        )
        self._static(
            "world/scale",
            rr.LineStrips2D.from_fields(strips=[bar], colors=[_rgba(SCALE_COLOR)], radii=[_ui_px(2.0)]),
        )
        self._static(
            "world/scale/label",
            rr.Points2D.from_fields(
                positions=[label_xy],
                radii=[0.0],
                labels=[label],
                show_labels=True,
                colors=[_rgba(SCALE_COLOR)],
            ),
        )
        self.map_logged = True

    def take_payload(self, channel: str, payload: bytes) -> bool:
        """Decode a wire payload on ``channel`` (relative key) and log it; False if it is not a wire
        message this logger knows or it does not decode."""
        cls = wire.message_type_for(channel)
        if cls is None:
            return False
        try:
            msg = wire.decode(cls, payload)
        except wire.WireError:
            return False
        self.take(channel, msg)
        return True

    def take(self, channel: str, msg: Message) -> None:
        """Log one wire message: poses, scans, clouds and the plots every ``view_every_ticks`` ticks,
        as the Foxglove views (:mod:`fleet.tools.observe.views`) and the cloud's points on the wire come;
        events always."""
        if isinstance(msg, pb.SensorFrame):
            self.robot_xy[msg.robot_id] = (msg.odom.x_m, msg.odom.y_m)
        if self.params.on_view_tick(msg) and isinstance(msg, pb.Truth | pb.SensorFrame | pb.Cloud):
            self._start_view_tick(int(msg.stamp_ns))
            if isinstance(msg, pb.Truth):
                self._truth(msg)
            elif isinstance(msg, pb.SensorFrame):
                self._sense(msg)
            elif isinstance(msg, pb.Cloud):
                self._cloud(msg)
            if self.batch_view_ticks == 1:
                self.flush()  # no batch: what was drawn goes now
        self.log_events(self.events.take(channel, msg))

    def process_left(self, role: str, ident: str) -> None:
        self.log_events(self.events.process_left(role, ident))

    def process_joined(self, role: str, ident: str) -> None:
        self.log_events(self.events.process_joined(role, ident))

    def log_events(self, events: Sequence[Event]) -> None:
        for ev in events:
            self._time(ev.stamp_ns)
            color = None if ev.source not in self.params.robot_ids else _rgba(self.color(ev.source))
            self.rec.log("log", rr.TextLog(ev.text, level=_LEVEL.get(ev.level, "INFO"), color=color))

    # -- batched rows ------------------------------------------------------------------------------
    def _start_view_tick(self, stamp_ns: int) -> None:
        """Rows of ``stamp_ns`` follow; a new view tick past a full batch sends the batch first."""
        self._stamp_ns = stamp_ns
        if stamp_ns not in self._batch_stamps:
            if len(self._batch_stamps) >= self.batch_view_ticks:
                self.flush()
            self._batch_stamps.add(stamp_ns)

    def _add(self, path: str, kind: str, value: ArrayLike) -> None:
        rows = self._rows.get(path)
        if rows is None:
            rows = self._rows[path] = _Rows(kind)
        rows.add(self._stamp_ns, np.asarray(value, dtype=np.float32))

    def _clear(self, path: str, recursive: bool) -> None:
        """Clear ``path`` at the current view tick, at once: rerun orders rows by sim time, not arrival."""
        self._time(self._stamp_ns)
        self.rec.log(path, rr.Clear(recursive=recursive))

    def flush(self) -> None:
        """Send every row not sent yet: one ``send_columns`` call an entity."""
        for path, rows in self._rows.items():
            if rows.times_ns:
                times = np.asarray(rows.times_ns, dtype=np.int64).astype("timedelta64[ns]")
                self.rec.send_columns(
                    path, indexes=[rr.TimeColumn(TIMELINE, duration=times)], columns=rows.columns()
                )
                rows.times_ns, rows.values = [], []
        self._batch_stamps.clear()

    # -- per message ------------------------------------------------------------------------------
    def _truth(self, t: pb.Truth) -> None:
        p = self.params
        for b in t.robots:
            x, y, th = b.pose.x_m, b.pose.y_m, b.pose.theta_rad
            self._add(
                robot_path(b.id, "body"),
                "strip",
                to_view_xy(body_strip(x, y, th, p.body_length_m, p.body_width_m)),
            )
            self._add(robot_path(b.id, "marker"), "points", to_view_xy([[x, y]]))
        if t.target_present:  # several intruders: every one (their clouds carry their colours)
            at = [[ts.pose.x_m, ts.pose.y_m] for ts in t.targets] or [[t.target.x_m, t.target.y_m]]
            xy = to_view_xy(at)
            self._add("world/target", "points", xy)
            self._add("world/target/marker", "points", xy)
            self.target_shown = True
        elif self.target_shown:
            self._clear("world/target", recursive=True)
            self.target_shown = False

    def _sense(self, s: pb.SensorFrame) -> None:
        rid = s.robot_id
        if len(s.scan.ranges_m):
            origin = to_view_xy([s.odom.x_m, s.odom.y_m])
            ends = to_view_xy(scan_endpoints(s))
            # every beam a line from the robot to its end, drawn as one strip there and back (origin,
            # end 0, origin, end 1, ...): the same lines as a strip a beam, at one conversion, not 180
            rays = np.empty((2 * len(ends), 2), dtype=np.float32)
            rays[0::2], rays[1::2] = origin, ends
            self._add(robot_path(rid, "scan"), "strip", rays)
            poly = footprint_polygon(s, self.params.fiducial_range_m, self.params.fiducial_fov_rad)
            self._add(robot_path(rid, "footprint"), "strip", to_view_xy(poly))
        if len(s.fiducials):
            self._add(robot_path(rid, "sighting"), "points", to_view_xy(sighting_xy(s)))
            self.sighting_shown[rid] = True
        elif self.sighting_shown.get(rid):
            self._clear(robot_path(rid, "sighting"), recursive=False)
            self.sighting_shown[rid] = False

    def _cloud(self, c: pb.Cloud) -> None:
        rid = c.robot_id
        try:
            density = wire.decode_density(c)
        except wire.WireError:
            density = None  # a density whose layout does not hold together draws nothing
        view = self.params.cloud_view
        if density is not None and view != "points":
            self._density(rid, *density)
        if view != "density" or density is None:  # the points, or all a log without densities has
            xy = to_view_xy(np.asarray(c.xy_m, dtype=np.float32).reshape(-1, 2))
            self._add(robot_path(rid, "particles"), "points", xy)
        if c.HasField("pose_estimate"):
            e, p = c.pose_estimate, self.params
            strip = body_strip(e.x_m, e.y_m, e.theta_rad, p.body_length_m, p.body_width_m)
            self._add(robot_path(rid, "estimate"), "strip", to_view_xy(strip))
        ids = self.params.target_ids or tuple(t.target_id for t in c.targets)
        for t in c.targets:  # several intruders: each filter's density in its target's colour
            try:
                own = wire.decode_density(pb.Cloud(density=t.density)) if t.HasField("density") else None
            except wire.WireError:
                own = None
            if own is not None:
                self._density(f"{rid}/{t.target_id}", *own, rgb=target_color(ids, t.target_id))
        m = c.metrics
        for metric, _title in METRICS:
            self._add(metric_path(metric, rid), "scalar", [float(getattr(m, metric))])
        fx, fy = m.force_x, m.force_y
        norm = math.hypot(fx, fy)
        origin = self.robot_xy.get(rid)
        if origin is not None and norm > 0 and math.isfinite(norm):
            # direction only: the force's magnitude has no unit worth drawing
            arrow = np.concatenate([to_view_xy([origin]), to_view_xy([[fx / norm, fy / norm]])])
            self._add(robot_path(rid, "force"), "arrow", arrow)

    def _density(
        self, rid: str, g: DensityGrid, counts: NDArray[np.uint32], rgb: tuple[int, int, int] | None = None
    ) -> None:
        """The cloud's density as an image over the map, placed (static) by its first view grid; ``rid``
        ``r1/t2`` is robot r1's filter of target t2 (several intruders), drawn in ``rgb``."""
        path = robot_path(rid, "density")
        if self.density_grid.get(rid) != g:
            self.density_grid[rid] = g
            tf = rr.Transform3D(translation=density_translation(g), scale=[g.cell_m, g.cell_m, 1.0])
            self.rec.log(path, tf, static=True)
        if self.map_grid is not None and g not in self._free:
            self._free[g] = free_cells(self.map_grid, g)
        img = density_image(counts, rgb or self.color(rid), self._free.get(g))
        self._time(self._stamp_ns)
        self.rec.log(path, rr.Image(img, color_model="RGBA"))

    def close(self) -> None:
        """Flush everything to the sink (at most FLUSH_TIMEOUT_S) and disconnect (an .rrd gets its footer)."""
        if not self.closed:
            self.closed = True
            self.flush()
            self.log_events(self.events.finish())
            # bounded: a viewer that went away (or never was at --viewer-url) must not hold the run up
            try:
                self.rec.flush(timeout_sec=FLUSH_TIMEOUT_S)
            except RuntimeError as exc:
                self.flush_error = str(exc)
            self.rec.disconnect()
