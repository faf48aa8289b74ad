"""A run as rerun entities: the one place (with :mod:`fleet.tools.taps.bridge`) that imports rerun.

The live bridge and ``fleet replay`` both hand decoded wire messages to a :class:`RunLogger`, so a
recording looks the same whether it was streamed from the bus or read back from an MCAP log: same
entities, same colours (:data:`fleet.tools.observe.views.ROBOT_COLORS`), same events (:class:`fleet.tools.observe.events.EventTracker`),
same default :func:`blueprint`, all on one ``sim_time`` timeline (a duration, in sim time; the wall
clock is never logged, so a lockstep run gives the same recording every time).

Frames. The map frame is y up (ROS, and the project's Grid). Rerun's 2D view draws y *down*, so every
position is logged as ``(x, -y)`` (:func:`to_view_xy`) and headings as ``-theta``; the map image is
flipped to match (row 0 of the image is the top, the highest y). Nothing is shown mirrored.

Entities (``<id>`` a robot id; colours per robot, the target's truth in red)::

    world/map                      Image, the occupancy grid (static, under everything)
    world/grid                     LineStrips2D: a faint metre grid (every 1 m, or 5 m on a map over 30 m)
    world/scale                    LineStrips2D + label: a scale bar under the map's lower left corner
    world/target                   Points2D: the target's TRUE position (truth; never read by a robot), a
                                   red disc of its radius; world/target/marker, the same in TARGET_MIN_PX on
                                   screen, under it. No text label, so nothing of it hides a robot
    world/robots/<id>/body         LineStrips2D: the Pioneer's oriented outline and a heading line (true pose)
    world/robots/<id>/marker       Points2D: a dot of ROBOT_MIN_PX on screen at the robot, whatever the zoom
                                   (a 0.5 m body is a pixel on a 70 m map), in the robot's colour, which the
                                   plots' legends name; no text label over the map
    world/robots/<id>/scan         LineStrips2D: the laser beams as rays from the odometry pose
    world/robots/<id>/footprint    LineStrips2D: the fiducial finder's unoccluded footprint (negative information)
    world/robots/<id>/particles    Points2D: the particle cloud (the robot's estimate of the target)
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
from fleet.occupancy import Grid
from fleet.proto import fleet_pb2 as pb
from fleet.tools.observe.events import Event, EventTracker
from fleet.tools.observe.views import TARGET_COLOR, ViewParams, robot_color

APP_ID = "searchfleet"
TIMELINE = "sim_time"
DEFAULT_VIEWER_URL = "rerun+http://127.0.0.1:9876/proxy"
METRICS: tuple[tuple[str, str], ...] = (
    ("live_particles", "live particles"),
    ("ess", "effective sample size"),
    ("entropy_nats", "entropy (nats)"),
    ("seen_fraction", "seen fraction"),
)
FREE_GREY, BLOCKED_GREY = 242, 70
UNKNOWN_GREY, OUTSIDE_GREY = 150, 205  # unknown cells and the outside (map.exterior: outside), not walls
FLUSH_TIMEOUT_S = 10.0
LIVE_BATCH_VIEW_TICKS = 10  # a lockstep run's bridge sends rerun 10 view ticks at a time (5 s of sim at 2 Hz)
REPLAY_BATCH_VIEW_TICKS = 200  # a replay has no one waiting: larger batches
ROBOT_MIN_PX = 6.0  # screen radius of a robot's marker (rerun ui points: negative radii)
TARGET_MIN_PX = 5.0  # screen radius of the target's marker
GRID_COLOR = (120, 150, 200, 70)
SCALE_COLOR = (235, 235, 235)  # the scale bar, light on the viewer's dark background
_LEVEL = {"INFO": "INFO", "WARNING": "WARN", "ERROR": "ERROR"}


def robot_path(robot_id: str, leaf: str) -> str:
    return f"world/robots/{robot_id}/{leaf}"


def metric_path(metric: str, robot_id: str) -> str:
    return f"metrics/{metric}/{robot_id}"


# ---------------------------------------------------------------------------------------------------
# geometry in the view frame (pure numpy)


def to_view_xy(xy_m: ArrayLike) -> NDArray[np.float32]:
    """Map frame (y up) -> rerun's 2D view (y down): (x, y) -> (x, -y). Works on (2,) and (N, 2)."""
    out = np.array(xy_m, dtype=np.float32, copy=True)
    out[..., 1] *= -1.0
    return out


def map_image(grid: Grid, occupancy: NDArray[np.uint8] | None = None) -> NDArray[np.uint8]:
    """The grid as a greyscale image whose row 0 is the top of the map (the highest y).

    Free cells light, walls dark; with the wire's ``occupancy`` (``fleet.wire.OCC_*``) unknown cells mid
    grey and the outside a pale grey, apart from walls."""
    img = np.where(grid.blocked, BLOCKED_GREY, FREE_GREY).astype(np.uint8)
    if occupancy is not None:
        img[occupancy == wire.OCC_UNKNOWN] = UNKNOWN_GREY
        img[occupancy == wire.OCC_OUTSIDE] = OUTSIDE_GREY
    return np.ascontiguousarray(img[::-1])


def map_image_translation(grid: Grid) -> tuple[float, float, float]:
    """Where the image's top-left pixel corner goes in the view frame (the map's top-left corner)."""
    return float(grid.origin_x_m), -float(grid.origin_y_m + grid.rows * grid.cell_m), 0.0


def _ui_px(px: float) -> float:
    """A radius in screen points whatever the zoom: rerun reads a negative radius as UI points."""
    return -float(px)


def scale_marks(grid: Grid) -> tuple[list[NDArray[np.float32]], NDArray[np.float32], list[float], str]:
    """View-frame lines of a metre grid over the map (every 1 m, or 5 m on a map over 30 m across), a
    scale bar under its lower left corner (a fifth of the width, rounded to 1, 2, 5, 10, 20 or 50 m) and
    where its label goes."""
    x0, y0 = float(grid.origin_x_m), float(grid.origin_y_m)
    x1, y1 = x0 + grid.cols * grid.cell_m, y0 + grid.rows * grid.cell_m
    step = 1.0 if max(x1 - x0, y1 - y0) <= 30.0 else 5.0
    lines = [
        to_view_xy([[x, y0], [x, y1]]) for x in np.arange(math.ceil(x0 / step) * step, x1 + 1e-9, step)
    ] + [to_view_xy([[x0, y], [x1, y]]) for y in np.arange(math.ceil(y0 / step) * step, y1 + 1e-9, step)]
    bar_m = next((b for b in (50.0, 20.0, 10.0, 5.0, 2.0) if b <= (x1 - x0) / 5.0), 1.0)
    below = y0 - max(0.4, 0.02 * (y1 - y0))
    bar = to_view_xy([[x0, below], [x0 + bar_m, below]])
    label_xy = [float(x0 + bar_m / 2.0), float(-(below - max(0.4, 0.02 * (y1 - y0))))]
    return lines, bar, label_xy, f"{bar_m:g} m"


NOSE_M = 0.45  # the heading mark: from the body's centre this far ahead


def body_strip(
    x_m: float, y_m: float, theta_rad: float, length_m: float, width_m: float, nose_m: float = NOSE_M
) -> NDArray[np.float64]:
    """The body's outline and its heading mark as one line strip (8, 2), map frame: from the centre to
    the middle of the front edge, round the outline back to it, then on to the nose's tip. The same
    segments as the closed outline and a centre-to-tip line, in one strip that rerun takes as one
    array (a list of strips costs a conversion each)."""
    hl, hw = 0.5 * length_m, 0.5 * width_m
    local = np.array(
        [[0.0, 0.0], [hl, 0.0], [hl, hw], [-hl, hw], [-hl, -hw], [hl, -hw], [hl, 0.0], [nose_m, 0.0]]
    )
    c, s = math.cos(theta_rad), math.sin(theta_rad)
    return np.column_stack([x_m + c * local[:, 0] - s * local[:, 1], y_m + s * local[:, 0] + c * local[:, 1]])


def beam_angles(s: pb.SensorFrame) -> NDArray[np.float64]:
    """World angle of each beam: heading + angle_min + i * increment."""
    n = len(s.scan.ranges_m)
    return (
        s.odom.theta_rad + s.scan.angle_min_rad + s.scan.angle_increment_rad * np.arange(n, dtype=np.float64)
    )


def scan_endpoints(s: pb.SensorFrame, clip_m: float | None = None) -> NDArray[np.float64]:
    """(N, 2) beam end points in the map frame, ranges clipped to ``clip_m`` if given."""
    r = np.asarray(s.scan.ranges_m, dtype=np.float64)
    if clip_m is not None:
        r = np.minimum(r, clip_m)
    a = beam_angles(s)
    return np.column_stack([s.odom.x_m + r * np.cos(a), s.odom.y_m + r * np.sin(a)])


def footprint_polygon(s: pb.SensorFrame, range_m: float, fov_rad: float) -> NDArray[np.float64]:
    """The fiducial finder's unoccluded footprint as a closed polygon (map frame): the robot, then each
    beam inside the finder's field of view cut at min(beam range, finder range), then the robot again."""
    rel = s.scan.angle_min_rad + s.scan.angle_increment_rad * np.arange(len(s.scan.ranges_m))
    keep = np.abs(rel) <= 0.5 * fov_rad + 1e-9
    ends = scan_endpoints(s, clip_m=range_m)[keep]
    origin = np.array([[s.odom.x_m, s.odom.y_m]])
    return np.concatenate([origin, ends, origin])


def sighting_xy(s: pb.SensorFrame) -> NDArray[np.float64]:
    """Where each fiducial detection puts the target, (K, 2) in the map frame."""
    out = [
        (
            s.odom.x_m + f.range_m * math.cos(s.odom.theta_rad + f.bearing_rad),
            s.odom.y_m + f.range_m * math.sin(s.odom.theta_rad + f.bearing_rad),
        )
        for f in s.fiducials
    ]
    return np.asarray(out, dtype=np.float64).reshape(-1, 2)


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


def blueprint(robot_ids: Sequence[str] = ()) -> rrb.Blueprint:
    """The default layout: the 2D map large on the left; per-metric time series (one line per robot, in
    its colour) and the event log on the right; the time panel on ``sim_time``."""
    del robot_ids  # every robot's series lives under its metric's view; nothing per robot to lay out
    series = [rrb.TimeSeriesView(origin=f"metrics/{m}", name=title) for m, title in METRICS]
    return rrb.Blueprint(
        rrb.Horizontal(
            rrb.Spatial2DView(origin="world", name="map (x right, y up)"),
            rrb.Vertical(
                *series,
                rrb.TextLogView(origin="log", name="events", columns=_LOG_COLUMNS),
                row_shares=[1, 1, 1, 1, 2],
            ),
            column_shares=[3, 2],
        ),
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
        self.rec.log(
            "world/map",
            rr.Transform3D(translation=map_image_translation(grid), scale=[grid.cell_m, grid.cell_m, 1.0]),
            static=True,
        )
        self.rec.log(
            "world/map", rr.Image(map_image(grid, occupancy), color_model="L", draw_order=-100.0), static=True
        )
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
                colors=[_rgba((20, 20, 20))],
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
        if t.target_present:
            xy = to_view_xy([[t.target.x_m, t.target.y_m]])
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
        xy = to_view_xy(np.asarray(c.xy_m, dtype=np.float32).reshape(-1, 2))
        self._add(robot_path(rid, "particles"), "points", xy)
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
