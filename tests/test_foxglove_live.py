"""The live Foxglove view: foxglove-sdk's WebSocket server with the run's view channels.

A WebSocket client (the ``websockets`` package) connects as Foxglove's app does, offering the protocol
under both its names, ``foxglove.websocket.v1`` and ``foxglove.sdk.v1`` (the same protocol; foxglove-sdk
0.30 answers to the second alone), reads the server's advertise, subscribes to the map Grid and a
robot's scan, transform and density, and decodes the binary message frames (opcode 1: subscription id,
log time, payload) as the channels' Foxglove schemas. The unit test drives :class:`LiveServer` with hand-made view records;
the integration test runs ``fleet run configs/demo.yaml --foxglove PORT`` and reads the live run.
"""

from __future__ import annotations

import base64
import json
import math
import os
import socket
import struct
import subprocess
import sys
import threading
import time
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from foxglove_schemas_protobuf import FrameTransform_pb2, Grid_pb2, LaserScan_pb2
from procs import processes_of
from websockets.sync.client import ClientConnection, connect
from websockets.typing import Subprotocol

from fleet import wire
from fleet.grid import Grid
from fleet.proto import fleet_pb2 as pb
from fleet.tools.formats.foxglove_live import SUBPROTOCOL, LiveServer, file_descriptor_set
from fleet.tools.observe import views

OFFERED = [
    Subprotocol("foxglove.websocket.v1"),
    Subprotocol(SUBPROTOCOL),
]  # what Foxglove's app offers: the protocol's two names

ROOT = Path(__file__).resolve().parents[1]
DECODE = {"foxglove.Grid": Grid_pb2.Grid, "foxglove.LaserScan": LaserScan_pb2.LaserScan}
DECODE["foxglove.FrameTransform"] = FrameTransform_pb2.FrameTransform


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


class Client:
    """A Foxglove WebSocket client: the advertised channels, subscriptions, decoded messages by topic."""

    def __init__(self, ws: ClientConnection) -> None:
        self.ws = ws
        self.channels: dict[str, dict[str, Any]] = {}
        self.server_info: dict[str, Any] = {}
        self.subscribed: dict[int, str] = {}  # subscription id -> topic
        self.messages: dict[str, list[tuple[int, Any]]] = {}
        self.times: list[int] = []

    @classmethod
    @contextmanager
    def open(cls, port: int, timeout_s: float = 60.0) -> Iterator[Client]:
        """Connect (retrying until the server listens, up to ``timeout_s``)."""
        deadline = time.monotonic() + timeout_s
        while True:
            try:
                ws = connect(f"ws://127.0.0.1:{port}", subprotocols=OFFERED, open_timeout=2)
                break
            except OSError:
                if time.monotonic() > deadline:
                    raise
                time.sleep(0.1)
        with ws:
            assert ws.subprotocol == SUBPROTOCOL
            yield cls(ws)

    def read(self, timeout_s: float) -> bool:
        """Take one frame from the server; False on a timeout or a closed connection."""
        try:
            frame = self.ws.recv(timeout=timeout_s)
        except TimeoutError:
            return False
        except Exception:  # the server went away (the run ended)
            return False
        if isinstance(frame, str):
            msg = json.loads(frame)
            if msg["op"] == "serverInfo":
                self.server_info = msg
            elif msg["op"] == "advertise":
                self.channels |= {c["topic"]: c for c in msg["channels"]}
        elif frame[0] == 1:  # message data: subscription id (u32), log time (u64), payload
            sub, stamp = struct.unpack_from("<IQ", frame, 1)
            topic = self.subscribed[sub]
            msg = DECODE[self.channels[topic]["schemaName"]]()
            msg.ParseFromString(frame[13:])
            self.messages.setdefault(topic, []).append((stamp, msg))
        elif frame[0] == 2:  # time
            self.times.append(struct.unpack_from("<Q", frame, 1)[0])
        return True

    def wait_for(self, done, timeout_s: float = 30.0) -> bool:
        deadline = time.monotonic() + timeout_s
        while not done() and time.monotonic() < deadline:
            self.read(0.2)
        return bool(done())

    def subscribe(self, topics: list[str]) -> None:
        subs = []
        for topic in topics:
            sid = len(self.subscribed) + 1
            self.subscribed[sid] = topic
            subs.append({"id": sid, "channelId": self.channels[topic]["id"]})
        self.ws.send(json.dumps({"op": "subscribe", "subscriptions": subs}))


def _sense(tick: int) -> pb.SensorFrame:
    return wire.decode(
        pb.SensorFrame,
        wire.encode_sense(
            tick=tick, stamp_ns=tick * 100_000_000, robot_id="r1", dt_s=0.1, odom_xyt=(1.0, 2.0, 0.5),
            angle_min_rad=-math.pi / 2, angle_increment_rad=math.pi / 2, range_max_m=8.0,
            ranges_m=np.array([1.0, 2.0, 3.0], dtype=np.float32), fiducials=[],
        ),
    )  # fmt: skip


def test_a_client_reads_the_advertised_view_channels_and_their_messages():
    params = views.ViewParams(("r1", "r2"))
    vb = views.ViewBuilder(params)
    server = LiveServer(views.view_schemas(params.robot_ids), port=free_port(), name="unit")
    try:
        grid = Grid(np.array([[False, True], [False, False]]), 0.5, 1.0, 2.0)
        server.log([vb.map_view(wire.encode_map(grid))])  # before anyone subscribes: kept for them
        with Client.open(server.port) as client:
            assert client.wait_for(lambda: len(client.channels) == len(views.view_schemas(params.robot_ids)))
            assert client.server_info["name"] == "unit"
            for topic, cls in views.view_schemas(params.robot_ids).items():
                ch = client.channels[topic]
                assert (ch["encoding"], ch["schemaEncoding"]) == ("protobuf", "protobuf")
                assert ch["schemaName"] == cls.DESCRIPTOR.full_name
                assert base64.b64decode(ch["schema"]) == file_descriptor_set(cls)  # the MCAP's schema
            client.subscribe([views.TOPIC_MAP, views.topic_scan("r1")])
            # the map went out before the subscription: the server sends its newest one again
            assert client.wait_for(lambda: views.TOPIC_MAP in client.messages)
            (stamp, g), *_ = client.messages[views.TOPIC_MAP]
            assert g.SerializeToString() == vb.map_view(wire.encode_map(grid)).message.SerializeToString()
            assert (g.column_count, g.pose.position.x, [f.name for f in g.fields][:2]) == (
                2,
                1.0,
                ["occupancy", "red"],
            )
            server.log(vb.take("robot/r1/sense", _sense(5)))
            assert client.wait_for(lambda: views.topic_scan("r1") in client.messages)
            stamp, scan = client.messages[views.topic_scan("r1")][-1]
            assert stamp == 500_000_000 and scan.frame_id == "r1/base_link" and list(scan.ranges) == [1, 2, 3]
            assert client.wait_for(lambda: 500_000_000 in client.times)  # the server's time is sim time
    finally:
        server.close()


@pytest.mark.integration
def test_fleet_run_foxglove_serves_the_live_run(tmp_path):
    port = free_port()
    run_id = "it-foxglove"
    cfg = ROOT / "configs" / "demo.yaml"
    env = {k: v for k, v in os.environ.items() if k not in ("DISPLAY", "WAYLAND_DISPLAY")}
    argv = [sys.executable, "-m", "fleet", "run", str(cfg), "--set", "sim.duration_s=30",
            "--set", f"logging.dir={tmp_path / 'logs'}", "--run-id", run_id, "--no-progress",
            "--set", "controller.particles=300", "--set", "controller.force_subset=60",
            "--foxglove", str(port)]  # fmt: skip
    proc = subprocess.Popen(
        argv, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, cwd=tmp_path, env=env
    )
    wanted = [views.TOPIC_MAP, views.topic_scan("r1"), views.topic_tf("r1"), views.topic_density("r1")]
    got: dict[str, Client] = {}

    def watch() -> None:
        with Client.open(port, timeout_s=90) as client:
            got["client"] = client
            client.wait_for(lambda: set(wanted) <= set(client.channels), timeout_s=30)
            client.subscribe(wanted)
            while client.read(5.0):  # until the server goes away with the run's end
                pass

    thread = threading.Thread(target=watch, daemon=True)
    thread.start()
    out, err = proc.communicate(timeout=300)
    thread.join(30)
    assert proc.returncode == 0, err
    assert f"launcher: foxglove: serving the run on ws://127.0.0.1:{port}" in err
    assert processes_of(run_id, cfg) == [], "processes left behind"
    client = got["client"]
    msgs = client.messages
    assert set(wanted) <= set(msgs), sorted(msgs)
    assert len(msgs[views.TOPIC_MAP]) >= 1 and msgs[views.TOPIC_MAP][0][1].column_count == 400  # A1, 5 cm
    scans = msgs[views.topic_scan("r1")]
    assert len(scans) >= 30 and all(s.frame_id == "r1/base_link" for _t, s in scans)  # 2 Hz of 30 s
    tfs = msgs[views.topic_tf("r1")]
    assert tfs[-1][1].child_frame_id == "r1/base_link" and tfs[-1][1].parent_frame_id == "map"
    density = msgs[views.topic_density("r1")][-1][1]
    counts = np.frombuffer(density.data, dtype=[("count", "<u4"), ("rgba", "u1", 4)])["count"]
    assert counts.sum() == 300  # every particle of r1's cloud (controller.particles)
    assert max(client.times) >= 29 * 10**9  # the server's time followed the run's sim time
    assert "wire digest" in out


def test_fleet_run_refuses_a_foxglove_port_out_of_range(capsys):
    from fleet.tools.cli import main

    assert main(["run", str(ROOT / "configs" / "demo.yaml"), "--foxglove", "70000"]) == 2
    assert "--foxglove 70000" in capsys.readouterr().err
