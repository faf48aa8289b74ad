"""``fleet replay``: a recorded run shown again, in rerun or back on the bus.

``fleet replay LOG`` (:func:`replay_rerun`) shows a recorded run in rerun with the same entities and
blueprint as the live bridge (``--rrd OUT`` writes a recording instead); ``fleet replay LOG --bus``
(:func:`replay_bus`) re-publishes the wire channels (never the ``view/`` channels) onto zenoh at the
recorded sim rate. Both read a log cut short by SIGKILL up to its last complete chunk, say so on
stderr and exit 0.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from fleet import wire
from fleet.tools.formats.mcaplog import LogReport, iter_log
from fleet.tools.observe.views import is_view_topic

# ---------------------------------------------------------------------------------------------------
# fleet replay LOG: into rerun (same entities and blueprint as the live bridge), or back onto zenoh


@dataclass
class LogContents:
    """What a first pass over a log finds: its wire channels (in order of appearance), map, run id."""

    channels: list[str] = field(default_factory=list)
    map_payload: bytes | None = None
    run_id: str | None = None
    metadata: dict[str, dict[str, str]] = field(default_factory=dict)
    truncated: bool = False
    error: str = ""
    start_ns: int = 0  # the first and the last message's log time (sim time), for a progress bar
    end_ns: int = 0


def scan_log(path: str | Path) -> LogContents:
    from fleet.tools.observe.views import TOPIC_MAP, wire_map

    out = LogContents()
    report = LogReport()
    seen: set[str] = set()
    first: int | None = None
    for channel, payload, t in iter_log(path, report, views=True):
        first = t if first is None else min(first, t)
        out.end_ns = max(out.end_ns, t)
        if channel == TOPIC_MAP and out.map_payload is None:
            out.map_payload = wire_map(payload)  # the simulator's map, as a replay serves it
        elif not is_view_topic(channel) and channel not in seen:
            seen.add(channel)
            out.channels.append(channel)
    out.start_ns = first or 0
    out.metadata = report.metadata
    out.run_id = report.metadata.get("fleet.run", {}).get("run_id") or None
    out.truncated, out.error = report.truncated, report.error
    return out


def view_params_from_metadata(metadata: dict[str, dict[str, str]], channels: list[str]) -> Any:
    """ViewParams from the log's resolved config (``fleet.config``), else from its channel names."""
    import yaml

    from fleet.config import ConfigError, parse_config
    from fleet.tools.observe.views import ViewParams

    meta = metadata.get("fleet.config", {})
    if "yaml" in meta:
        try:
            return ViewParams.from_config(
                parse_config(yaml.safe_load(meta["yaml"]), meta.get("source", "log"))
            )
        except (ConfigError, yaml.YAMLError, TypeError, ValueError):
            pass
    robots = metadata.get("fleet.run", {}).get("robots", "")
    ids = [r for r in robots.split(",") if r] or sorted(
        {c.split("/")[1] for c in channels if c.startswith("robot/")}
    )
    return ViewParams(robot_ids=tuple(ids))


def _say_truncated(path: str | Path, report: LogReport | LogContents, count: int, err: Any) -> None:
    if report.truncated:
        print(
            f"replay: warning: {path} ends early ({report.error.rstrip(': ')}); read up to its last complete chunk "
            f"({count} messages)",
            file=err,
            flush=True,
        )


def has_display(env: dict[str, str] | None = None) -> bool:
    import os

    e = os.environ if env is None else env
    return bool(e.get("DISPLAY") or e.get("WAYLAND_DISPLAY"))


def progress_bar(head: LogContents, what: str, err: Any) -> Any:
    """A bar over the log's sim time (:func:`advance` moves it), on ``err``."""
    from tqdm import tqdm

    return tqdm(
        total=round((head.end_ns - head.start_ns) / 1e9, 1),
        desc=what,
        file=err,
        dynamic_ncols=True,
        bar_format="{l_bar}{bar}| {n:.1f}/{total:.1f} sim s [{elapsed}<{remaining}]",
    )


def advance(bar: Any, head: LogContents, t_ns: int) -> None:
    """Set ``bar`` to the sim time of ``t_ns`` (assigned, never summed: it cannot pass its total)."""
    n = min(round((t_ns - head.start_ns) / 1e9, 1), bar.total)
    if n > bar.n:
        bar.n = n
        bar.update(0)  # tqdm's own pacing of redraws


def replay_rerun(
    path: str | Path,
    *,
    rrd: str | Path | None = None,
    viewer_url: str | None = None,
    err: Any = None,
    progress: bool = True,
) -> int:
    """Log a recorded run into rerun: a spawned viewer, a running one (``viewer_url``) or a file (``rrd``).

    The same :class:`fleet.tools.formats.rerun_log.RunLogger` as the live bridge, so the same entities and blueprint.
    The map comes from the ``view/map`` channel, process deaths from ``view/log``; everything else from
    the wire channels.
    """
    import sys

    from fleet.tools.formats import rerun_log
    from fleet.tools.observe.events import ALIVE_SOURCE
    from fleet.tools.observe.views import TOPIC_LOG, TOPIC_MAP, event_from_log, wire_map

    err = err if err is not None else sys.stderr
    head = scan_log(path)
    params = view_params_from_metadata(head.metadata, head.channels)
    run_id = head.run_id or Path(path).stem
    spawn = rrd is None and viewer_url is None
    if spawn and not has_display():
        print(
            "replay: no display ($DISPLAY, $WAYLAND_DISPLAY) to open a viewer on; use --rrd OUT or --viewer-url URL",
            file=err,
            flush=True,
        )
        return 2
    rec = rerun_log.open_recording(
        f"{run_id}-replay",
        params.robot_ids,
        rrd_path=rrd,
        spawn=spawn,
        viewer_url=viewer_url,
        name=f"{run_id} (replay)",
    )
    logger = rerun_log.RunLogger(rec, params, rerun_log.REPLAY_BATCH_VIEW_TICKS)
    report = LogReport()
    count = 0
    bar = progress_bar(head, f"replay {run_id}", err) if progress else None
    try:
        from foxglove_schemas_protobuf import Log_pb2

        for channel, payload, t in iter_log(path, report, views=True):
            count += 1
            if bar is not None:
                advance(bar, head, t)
            if channel == TOPIC_MAP:
                if not logger.map_logged:
                    logger.log_map(wire_map(payload))
            elif channel == TOPIC_LOG:
                ev = event_from_log(wire.decode(Log_pb2.Log, payload))
                if ev.source == ALIVE_SOURCE:
                    logger.log_events([ev])
            elif not is_view_topic(channel):
                logger.take_payload(channel, payload)
    finally:
        logger.close()
        if bar is not None:
            bar.close()
    _say_truncated(path, report, count, err)
    where = rrd if rrd is not None else (viewer_url or "a new rerun viewer")
    print(f"replay: {count} messages of {path} logged to {where}", file=err, flush=True)
    return 0


def replay_bus(
    path: str | Path,
    *,
    connect: str | None,
    run_id: str | None = None,
    rate: float = 1.0,
    wait_s: float = 10.0,
    linger_s: float = 5.0,
    err: Any = None,
) -> int:
    """Re-publish a log's wire messages (never its view channels) onto zenoh, in file order.

    Paced at the recorded sim rate times ``rate`` (0: as fast as the network takes them), under
    ``run_id`` (default: the recorded run's id), through the router at ``connect`` or a router started
    here (its endpoint is printed). The recorded map is served on the run's ``map`` key, so a
    controller can run against the log. Before the first message it waits up to ``wait_s`` for a
    subscriber to match any of the log's keys (zenoh matching status, not a sleep).

    After the last message it stays up while a subscriber still matches, for at most ``linger_s``. A
    put returns once zenoh has queued the sample, not once it is sent, and closing the session (or the
    router started here) drops what is still queued: on a loaded machine a subscriber was seen to get
    13 of 120 messages published as fast as possible. A subscriber that has what it wants and leaves
    ends the wait.
    """
    import sys
    import time

    from fleet.bus import EmbeddedRouter, ZenohBus
    from fleet.keys import Keys

    err = err if err is not None else sys.stderr
    head = scan_log(path)
    keys = Keys(run_id or head.run_id or Path(path).stem)
    router = EmbeddedRouter() if connect is None else None
    endpoint = router.endpoint if router is not None else connect
    assert endpoint is not None
    report = LogReport()
    count = 0
    try:
        if router is not None:
            print(f"replay: zenoh router listening on {endpoint}", file=err, flush=True)
        with ZenohBus(endpoint) as bus:
            if head.map_payload is not None:
                map_payload = head.map_payload
                bus.serve(keys.map, lambda: map_payload)
            bus.declare_alive(keys.alive("replay", "log"))

            def listened(want: bool, for_s: float) -> bool:
                """Whether a subscriber matches any of the log's keys, once that is ``want`` or
                ``for_s`` has passed (zenoh's matching status, polled)."""
                deadline = time.monotonic() + for_s
                while (now := any(bus.matched(keys.absolute(c)) for c in head.channels)) != want:
                    if time.monotonic() >= deadline:
                        break
                    time.sleep(0.01)
                return now

            if not listened(True, wait_s):
                print(
                    f"replay: no subscriber on {keys.prefix}/** after {wait_s:g} s; publishing anyway",
                    file=err,
                    flush=True,
                )
            print(
                f"replay: publishing {path} as run {keys.run_id} at {rate:g}x"
                if rate > 0
                else f"replay: publishing {path} as run {keys.run_id} as fast as possible",
                file=err,
                flush=True,
            )
            t0_wall = time.monotonic()
            t0_ns: int | None = None
            for channel, payload, t_ns in iter_log(path, report):
                if rate > 0:
                    t0_ns = t_ns if t0_ns is None else t0_ns
                    ahead_s = (t_ns - t0_ns) / 1e9 / rate - (time.monotonic() - t0_wall)
                    if ahead_s > 0:
                        time.sleep(ahead_s)  # pacing at the recorded sim rate
                bus.publish(keys.absolute(channel), payload)
                count += 1
            listened(False, linger_s)  # the samples still queued go out meanwhile
    finally:
        if router is not None:
            router.close()
    _say_truncated(path, report, count, err)
    print(f"replay: published {count} messages under {keys.prefix}/", file=err, flush=True)
    return 0
