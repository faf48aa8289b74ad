"""``fleet export LOG --rosbag2 OUT``: a run's MCAP log as a rosbag2 that ROS 2 tools play.

The log's wire channels go through the same :class:`fleet.tools.ros.translate.RunTranslator` as the
live mirror, so the bag holds the messages of ``fleet run --ros`` (the map first, then every tick's in
the log's order), each stamped with the run's sim time, the log time of the wire message it comes from.
TF is written when tf2_msgs definitions are wanted (``--tf``): ``rosbags`` knows the type, so a bag can
carry ``/tf`` on a machine without tf2_msgs. Needs ``rosbags``, not rclpy.
"""

from __future__ import annotations

from pathlib import Path

from fleet import wire
from fleet.tools.formats.mcaplog import LogReport, iter_log
from fleet.tools.formats.rosbag2 import BagWriter
from fleet.tools.logs.replay import scan_log, view_params_from_metadata
from fleet.tools.ros.translate import RunTranslator


class ExportError(Exception):
    """The bag cannot be written (OUT exists already): one line."""


def export_rosbag2(log: str | Path, out: str | Path, *, tf: bool = False) -> tuple[int, bool]:
    """Write ``log``'s run into the rosbag2 folder ``out``; (messages written, the log was cut short)."""
    out = Path(out)
    if out.exists():
        raise ExportError(f"{out}: exists already; give a new folder for the bag (rosbag2 writes a folder)")
    head = scan_log(log)
    params = view_params_from_metadata(head.metadata, head.channels)
    translate = RunTranslator(params.robot_ids, params.view_every_ticks, tf)
    bag = BagWriter(out)
    try:
        if head.map_payload is not None:
            topic, tree = translate.map(head.map_payload)
            bag.write(topic, tree, head.start_ns)
        report = LogReport()
        for channel, payload, t_ns in iter_log(log, report):
            cls = wire.message_type_for(channel)
            if cls is None:
                continue
            try:
                decoded = wire.decode(cls, payload)
            except wire.WireError:
                continue
            for topic, tree in translate.take(decoded):
                bag.write(topic, tree, t_ns)
    finally:
        bag.close()
    return bag.count, head.truncated or report.truncated
