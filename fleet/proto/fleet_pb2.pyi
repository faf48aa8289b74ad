from google.protobuf.internal import containers as _containers
from google.protobuf import descriptor as _descriptor
from google.protobuf import message as _message
from collections.abc import Iterable as _Iterable, Mapping as _Mapping
from typing import ClassVar as _ClassVar, Optional as _Optional, Union as _Union

DESCRIPTOR: _descriptor.FileDescriptor

class Pose2D(_message.Message):
    __slots__ = ("x_m", "y_m", "theta_rad")
    X_M_FIELD_NUMBER: _ClassVar[int]
    Y_M_FIELD_NUMBER: _ClassVar[int]
    THETA_RAD_FIELD_NUMBER: _ClassVar[int]
    x_m: float
    y_m: float
    theta_rad: float
    def __init__(self, x_m: _Optional[float] = ..., y_m: _Optional[float] = ..., theta_rad: _Optional[float] = ...) -> None: ...

class Scan(_message.Message):
    __slots__ = ("angle_min_rad", "angle_increment_rad", "range_max_m", "ranges_m")
    ANGLE_MIN_RAD_FIELD_NUMBER: _ClassVar[int]
    ANGLE_INCREMENT_RAD_FIELD_NUMBER: _ClassVar[int]
    RANGE_MAX_M_FIELD_NUMBER: _ClassVar[int]
    RANGES_M_FIELD_NUMBER: _ClassVar[int]
    angle_min_rad: float
    angle_increment_rad: float
    range_max_m: float
    ranges_m: _containers.RepeatedScalarFieldContainer[float]
    def __init__(self, angle_min_rad: _Optional[float] = ..., angle_increment_rad: _Optional[float] = ..., range_max_m: _Optional[float] = ..., ranges_m: _Optional[_Iterable[float]] = ...) -> None: ...

class Fiducial(_message.Message):
    __slots__ = ("fiducial_id", "range_m", "bearing_rad", "heading_rad")
    FIDUCIAL_ID_FIELD_NUMBER: _ClassVar[int]
    RANGE_M_FIELD_NUMBER: _ClassVar[int]
    BEARING_RAD_FIELD_NUMBER: _ClassVar[int]
    HEADING_RAD_FIELD_NUMBER: _ClassVar[int]
    fiducial_id: int
    range_m: float
    bearing_rad: float
    heading_rad: float
    def __init__(self, fiducial_id: _Optional[int] = ..., range_m: _Optional[float] = ..., bearing_rad: _Optional[float] = ..., heading_rad: _Optional[float] = ...) -> None: ...

class SensorFrame(_message.Message):
    __slots__ = ("tick", "stamp_ns", "robot_id", "odom", "scan", "fiducials", "stalled", "dt_s")
    TICK_FIELD_NUMBER: _ClassVar[int]
    STAMP_NS_FIELD_NUMBER: _ClassVar[int]
    ROBOT_ID_FIELD_NUMBER: _ClassVar[int]
    ODOM_FIELD_NUMBER: _ClassVar[int]
    SCAN_FIELD_NUMBER: _ClassVar[int]
    FIDUCIALS_FIELD_NUMBER: _ClassVar[int]
    STALLED_FIELD_NUMBER: _ClassVar[int]
    DT_S_FIELD_NUMBER: _ClassVar[int]
    tick: int
    stamp_ns: int
    robot_id: str
    odom: Pose2D
    scan: Scan
    fiducials: _containers.RepeatedCompositeFieldContainer[Fiducial]
    stalled: bool
    dt_s: float
    def __init__(self, tick: _Optional[int] = ..., stamp_ns: _Optional[int] = ..., robot_id: _Optional[str] = ..., odom: _Optional[_Union[Pose2D, _Mapping]] = ..., scan: _Optional[_Union[Scan, _Mapping]] = ..., fiducials: _Optional[_Iterable[_Union[Fiducial, _Mapping]]] = ..., stalled: _Optional[bool] = ..., dt_s: _Optional[float] = ...) -> None: ...

class Command(_message.Message):
    __slots__ = ("tick", "stamp_ns", "robot_id", "linear_mps", "angular_radps", "map_cleared")
    TICK_FIELD_NUMBER: _ClassVar[int]
    STAMP_NS_FIELD_NUMBER: _ClassVar[int]
    ROBOT_ID_FIELD_NUMBER: _ClassVar[int]
    LINEAR_MPS_FIELD_NUMBER: _ClassVar[int]
    ANGULAR_RADPS_FIELD_NUMBER: _ClassVar[int]
    MAP_CLEARED_FIELD_NUMBER: _ClassVar[int]
    tick: int
    stamp_ns: int
    robot_id: str
    linear_mps: float
    angular_radps: float
    map_cleared: bool
    def __init__(self, tick: _Optional[int] = ..., stamp_ns: _Optional[int] = ..., robot_id: _Optional[str] = ..., linear_mps: _Optional[float] = ..., angular_radps: _Optional[float] = ..., map_cleared: _Optional[bool] = ...) -> None: ...

class Share(_message.Message):
    __slots__ = ("tick", "stamp_ns", "robot_id", "pose", "target_seen", "target_x_m", "target_y_m", "particles_xy_m", "targets")
    TICK_FIELD_NUMBER: _ClassVar[int]
    STAMP_NS_FIELD_NUMBER: _ClassVar[int]
    ROBOT_ID_FIELD_NUMBER: _ClassVar[int]
    POSE_FIELD_NUMBER: _ClassVar[int]
    TARGET_SEEN_FIELD_NUMBER: _ClassVar[int]
    TARGET_X_M_FIELD_NUMBER: _ClassVar[int]
    TARGET_Y_M_FIELD_NUMBER: _ClassVar[int]
    PARTICLES_XY_M_FIELD_NUMBER: _ClassVar[int]
    TARGETS_FIELD_NUMBER: _ClassVar[int]
    tick: int
    stamp_ns: int
    robot_id: str
    pose: Pose2D
    target_seen: bool
    target_x_m: float
    target_y_m: float
    particles_xy_m: _containers.RepeatedScalarFieldContainer[float]
    targets: _containers.RepeatedCompositeFieldContainer[TargetShare]
    def __init__(self, tick: _Optional[int] = ..., stamp_ns: _Optional[int] = ..., robot_id: _Optional[str] = ..., pose: _Optional[_Union[Pose2D, _Mapping]] = ..., target_seen: _Optional[bool] = ..., target_x_m: _Optional[float] = ..., target_y_m: _Optional[float] = ..., particles_xy_m: _Optional[_Iterable[float]] = ..., targets: _Optional[_Iterable[_Union[TargetShare, _Mapping]]] = ...) -> None: ...

class TargetShare(_message.Message):
    __slots__ = ("target_id", "seen", "x_m", "y_m", "particles_xy_m")
    TARGET_ID_FIELD_NUMBER: _ClassVar[int]
    SEEN_FIELD_NUMBER: _ClassVar[int]
    X_M_FIELD_NUMBER: _ClassVar[int]
    Y_M_FIELD_NUMBER: _ClassVar[int]
    PARTICLES_XY_M_FIELD_NUMBER: _ClassVar[int]
    target_id: str
    seen: bool
    x_m: float
    y_m: float
    particles_xy_m: _containers.RepeatedScalarFieldContainer[float]
    def __init__(self, target_id: _Optional[str] = ..., seen: _Optional[bool] = ..., x_m: _Optional[float] = ..., y_m: _Optional[float] = ..., particles_xy_m: _Optional[_Iterable[float]] = ...) -> None: ...

class Metrics(_message.Message):
    __slots__ = ("live_particles", "ess", "entropy_nats", "seen_fraction", "force_x", "force_y", "mean_x_m", "mean_y_m")
    LIVE_PARTICLES_FIELD_NUMBER: _ClassVar[int]
    ESS_FIELD_NUMBER: _ClassVar[int]
    ENTROPY_NATS_FIELD_NUMBER: _ClassVar[int]
    SEEN_FRACTION_FIELD_NUMBER: _ClassVar[int]
    FORCE_X_FIELD_NUMBER: _ClassVar[int]
    FORCE_Y_FIELD_NUMBER: _ClassVar[int]
    MEAN_X_M_FIELD_NUMBER: _ClassVar[int]
    MEAN_Y_M_FIELD_NUMBER: _ClassVar[int]
    live_particles: int
    ess: float
    entropy_nats: float
    seen_fraction: float
    force_x: float
    force_y: float
    mean_x_m: float
    mean_y_m: float
    def __init__(self, live_particles: _Optional[int] = ..., ess: _Optional[float] = ..., entropy_nats: _Optional[float] = ..., seen_fraction: _Optional[float] = ..., force_x: _Optional[float] = ..., force_y: _Optional[float] = ..., mean_x_m: _Optional[float] = ..., mean_y_m: _Optional[float] = ...) -> None: ...

class Cloud(_message.Message):
    __slots__ = ("tick", "stamp_ns", "robot_id", "xy_m", "total_particles", "metrics", "events", "linear_mps", "angular_radps", "density", "pose_estimate", "targets")
    TICK_FIELD_NUMBER: _ClassVar[int]
    STAMP_NS_FIELD_NUMBER: _ClassVar[int]
    ROBOT_ID_FIELD_NUMBER: _ClassVar[int]
    XY_M_FIELD_NUMBER: _ClassVar[int]
    TOTAL_PARTICLES_FIELD_NUMBER: _ClassVar[int]
    METRICS_FIELD_NUMBER: _ClassVar[int]
    EVENTS_FIELD_NUMBER: _ClassVar[int]
    LINEAR_MPS_FIELD_NUMBER: _ClassVar[int]
    ANGULAR_RADPS_FIELD_NUMBER: _ClassVar[int]
    DENSITY_FIELD_NUMBER: _ClassVar[int]
    POSE_ESTIMATE_FIELD_NUMBER: _ClassVar[int]
    TARGETS_FIELD_NUMBER: _ClassVar[int]
    tick: int
    stamp_ns: int
    robot_id: str
    xy_m: _containers.RepeatedScalarFieldContainer[float]
    total_particles: int
    metrics: Metrics
    events: _containers.RepeatedScalarFieldContainer[str]
    linear_mps: float
    angular_radps: float
    density: Density
    pose_estimate: Pose2D
    targets: _containers.RepeatedCompositeFieldContainer[TargetCloud]
    def __init__(self, tick: _Optional[int] = ..., stamp_ns: _Optional[int] = ..., robot_id: _Optional[str] = ..., xy_m: _Optional[_Iterable[float]] = ..., total_particles: _Optional[int] = ..., metrics: _Optional[_Union[Metrics, _Mapping]] = ..., events: _Optional[_Iterable[str]] = ..., linear_mps: _Optional[float] = ..., angular_radps: _Optional[float] = ..., density: _Optional[_Union[Density, _Mapping]] = ..., pose_estimate: _Optional[_Union[Pose2D, _Mapping]] = ..., targets: _Optional[_Iterable[_Union[TargetCloud, _Mapping]]] = ...) -> None: ...

class TargetCloud(_message.Message):
    __slots__ = ("target_id", "xy_m", "density", "live_particles", "mean_x_m", "mean_y_m", "events")
    TARGET_ID_FIELD_NUMBER: _ClassVar[int]
    XY_M_FIELD_NUMBER: _ClassVar[int]
    DENSITY_FIELD_NUMBER: _ClassVar[int]
    LIVE_PARTICLES_FIELD_NUMBER: _ClassVar[int]
    MEAN_X_M_FIELD_NUMBER: _ClassVar[int]
    MEAN_Y_M_FIELD_NUMBER: _ClassVar[int]
    EVENTS_FIELD_NUMBER: _ClassVar[int]
    target_id: str
    xy_m: _containers.RepeatedScalarFieldContainer[float]
    density: Density
    live_particles: int
    mean_x_m: float
    mean_y_m: float
    events: _containers.RepeatedScalarFieldContainer[str]
    def __init__(self, target_id: _Optional[str] = ..., xy_m: _Optional[_Iterable[float]] = ..., density: _Optional[_Union[Density, _Mapping]] = ..., live_particles: _Optional[int] = ..., mean_x_m: _Optional[float] = ..., mean_y_m: _Optional[float] = ..., events: _Optional[_Iterable[str]] = ...) -> None: ...

class Density(_message.Message):
    __slots__ = ("origin_x_m", "origin_y_m", "cell_m", "cols", "counts")
    ORIGIN_X_M_FIELD_NUMBER: _ClassVar[int]
    ORIGIN_Y_M_FIELD_NUMBER: _ClassVar[int]
    CELL_M_FIELD_NUMBER: _ClassVar[int]
    COLS_FIELD_NUMBER: _ClassVar[int]
    COUNTS_FIELD_NUMBER: _ClassVar[int]
    origin_x_m: float
    origin_y_m: float
    cell_m: float
    cols: int
    counts: _containers.RepeatedScalarFieldContainer[int]
    def __init__(self, origin_x_m: _Optional[float] = ..., origin_y_m: _Optional[float] = ..., cell_m: _Optional[float] = ..., cols: _Optional[int] = ..., counts: _Optional[_Iterable[int]] = ...) -> None: ...

class BodyState(_message.Message):
    __slots__ = ("id", "pose", "stalled", "missed_commands")
    ID_FIELD_NUMBER: _ClassVar[int]
    POSE_FIELD_NUMBER: _ClassVar[int]
    STALLED_FIELD_NUMBER: _ClassVar[int]
    MISSED_COMMANDS_FIELD_NUMBER: _ClassVar[int]
    id: str
    pose: Pose2D
    stalled: bool
    missed_commands: int
    def __init__(self, id: _Optional[str] = ..., pose: _Optional[_Union[Pose2D, _Mapping]] = ..., stalled: _Optional[bool] = ..., missed_commands: _Optional[int] = ...) -> None: ...

class Truth(_message.Message):
    __slots__ = ("tick", "stamp_ns", "robots", "target_present", "target", "events", "target_held_by", "targets")
    TICK_FIELD_NUMBER: _ClassVar[int]
    STAMP_NS_FIELD_NUMBER: _ClassVar[int]
    ROBOTS_FIELD_NUMBER: _ClassVar[int]
    TARGET_PRESENT_FIELD_NUMBER: _ClassVar[int]
    TARGET_FIELD_NUMBER: _ClassVar[int]
    EVENTS_FIELD_NUMBER: _ClassVar[int]
    TARGET_HELD_BY_FIELD_NUMBER: _ClassVar[int]
    TARGETS_FIELD_NUMBER: _ClassVar[int]
    tick: int
    stamp_ns: int
    robots: _containers.RepeatedCompositeFieldContainer[BodyState]
    target_present: bool
    target: Pose2D
    events: _containers.RepeatedScalarFieldContainer[str]
    target_held_by: str
    targets: _containers.RepeatedCompositeFieldContainer[TargetState]
    def __init__(self, tick: _Optional[int] = ..., stamp_ns: _Optional[int] = ..., robots: _Optional[_Iterable[_Union[BodyState, _Mapping]]] = ..., target_present: _Optional[bool] = ..., target: _Optional[_Union[Pose2D, _Mapping]] = ..., events: _Optional[_Iterable[str]] = ..., target_held_by: _Optional[str] = ..., targets: _Optional[_Iterable[_Union[TargetState, _Mapping]]] = ...) -> None: ...

class TargetState(_message.Message):
    __slots__ = ("id", "fiducial_id", "pose", "held_by", "seen_by")
    ID_FIELD_NUMBER: _ClassVar[int]
    FIDUCIAL_ID_FIELD_NUMBER: _ClassVar[int]
    POSE_FIELD_NUMBER: _ClassVar[int]
    HELD_BY_FIELD_NUMBER: _ClassVar[int]
    SEEN_BY_FIELD_NUMBER: _ClassVar[int]
    id: str
    fiducial_id: int
    pose: Pose2D
    held_by: str
    seen_by: _containers.RepeatedScalarFieldContainer[str]
    def __init__(self, id: _Optional[str] = ..., fiducial_id: _Optional[int] = ..., pose: _Optional[_Union[Pose2D, _Mapping]] = ..., held_by: _Optional[str] = ..., seen_by: _Optional[_Iterable[str]] = ...) -> None: ...

class Clock(_message.Message):
    __slots__ = ("tick", "stamp_ns", "final", "last_tick", "lost")
    TICK_FIELD_NUMBER: _ClassVar[int]
    STAMP_NS_FIELD_NUMBER: _ClassVar[int]
    FINAL_FIELD_NUMBER: _ClassVar[int]
    LAST_TICK_FIELD_NUMBER: _ClassVar[int]
    LOST_FIELD_NUMBER: _ClassVar[int]
    tick: int
    stamp_ns: int
    final: bool
    last_tick: int
    lost: _containers.RepeatedScalarFieldContainer[str]
    def __init__(self, tick: _Optional[int] = ..., stamp_ns: _Optional[int] = ..., final: _Optional[bool] = ..., last_tick: _Optional[int] = ..., lost: _Optional[_Iterable[str]] = ...) -> None: ...

class Watchdog(_message.Message):
    __slots__ = ("tick", "waiting_for", "processes", "waited_s", "abort")
    TICK_FIELD_NUMBER: _ClassVar[int]
    WAITING_FOR_FIELD_NUMBER: _ClassVar[int]
    PROCESSES_FIELD_NUMBER: _ClassVar[int]
    WAITED_S_FIELD_NUMBER: _ClassVar[int]
    ABORT_FIELD_NUMBER: _ClassVar[int]
    tick: int
    waiting_for: str
    processes: _containers.RepeatedScalarFieldContainer[str]
    waited_s: float
    abort: bool
    def __init__(self, tick: _Optional[int] = ..., waiting_for: _Optional[str] = ..., processes: _Optional[_Iterable[str]] = ..., waited_s: _Optional[float] = ..., abort: _Optional[bool] = ...) -> None: ...

class Progress(_message.Message):
    __slots__ = ("tick",)
    TICK_FIELD_NUMBER: _ClassVar[int]
    tick: int
    def __init__(self, tick: _Optional[int] = ...) -> None: ...

class Lost(_message.Message):
    __slots__ = ("robot_id", "why")
    ROBOT_ID_FIELD_NUMBER: _ClassVar[int]
    WHY_FIELD_NUMBER: _ClassVar[int]
    robot_id: str
    why: str
    def __init__(self, robot_id: _Optional[str] = ..., why: _Optional[str] = ...) -> None: ...

class ProcessStats(_message.Message):
    __slots__ = ("dropped", "malformed", "dropped_by_key")
    class DroppedByKeyEntry(_message.Message):
        __slots__ = ("key", "value")
        KEY_FIELD_NUMBER: _ClassVar[int]
        VALUE_FIELD_NUMBER: _ClassVar[int]
        key: str
        value: int
        def __init__(self, key: _Optional[str] = ..., value: _Optional[int] = ...) -> None: ...
    DROPPED_FIELD_NUMBER: _ClassVar[int]
    MALFORMED_FIELD_NUMBER: _ClassVar[int]
    DROPPED_BY_KEY_FIELD_NUMBER: _ClassVar[int]
    dropped: int
    malformed: int
    dropped_by_key: _containers.ScalarMap[str, int]
    def __init__(self, dropped: _Optional[int] = ..., malformed: _Optional[int] = ..., dropped_by_key: _Optional[_Mapping[str, int]] = ...) -> None: ...
