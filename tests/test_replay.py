"""``fleet replay``: back onto zenoh in the log's order, into rerun, and from a log cut short.

The logs here are written by the recorder's own :class:`fleet.tools.formats.mcaplog.McapLog` and
:class:`fleet.tools.observe.views.ViewBuilder` from messages built with fleet.wire (30 ticks of 0.1 s, two robots),
so every count is known by hand: a tick is 6 wire messages (truth, 2 sense, 2 cloud, clock), and the
recorder closes a chunk every simulated second, so chunks hold ticks 0-9, 10-19, 20-29 and the final
clock. The bus tests run ``fleet replay --bus`` as a process against a router started by the test and
listen with a plain zenoh subscriber.
"""

from __future__ import annotations

import subprocess
import sys
from collections import Counter
from pathlib import Path

import numpy as np
import pytest
from mcap.reader import make_reader
from rerun.chunk import RrdReader

from fleet import wire
from fleet.bus import EmbeddedRouter, Inbox, Message, ZenohBus
from fleet.grid import Grid
from fleet.keys import Keys
from fleet.proto import fleet_pb2 as pb
from fleet.tools.cli import main
from fleet.tools.formats.mcaplog import LogReport, McapLog, iter_log, summarize
from fleet.tools.logs.replay import scan_log
from fleet.tools.observe import views

TICKS = 30
PER_TICK = 6
ROBOTS = ("r1", "r2")


def write_log(path: Path, run_id: str = "synth") -> list[tuple[str, bytes]]:
    """A recorder-like log; returns its wire messages (channel, payload) in file order."""
    log = McapLog(path, chunk_ns=1_000_000_000)
    log.metadata("fleet.run", {"run_id": run_id, "robots": ",".join(ROBOTS)})
    vb = views.ViewBuilder(views.ViewParams(ROBOTS))
    grid = Grid(np.zeros((20, 30), dtype=bool), 0.5)
    m = vb.map_view(wire.encode_map(grid))
    log.write(m.topic, type(m.message), m.message.SerializeToString(), 0)
    rng = np.random.default_rng(5)
    wire_msgs: list[tuple[str, bytes]] = []

    def put(channel: str, cls, payload: bytes, stamp: int) -> None:
        log.write(channel, cls, payload, stamp)
        wire_msgs.append((channel, payload))
        for r in vb.take(channel, wire.decode(cls, payload)):
            log.write(r.topic, type(r.message), r.message.SerializeToString(), r.stamp_ns)

    for k in range(TICKS):
        st = k * 100_000_000
        robots = [("r1", (2.0 + 0.05 * k, 3.0, 0.0), False, 0), ("r2", (9.0, 3.0 + 0.05 * k, 1.0), False, 0)]
        put(
            "truth",
            pb.Truth,
            wire.encode_truth(tick=k, stamp_ns=st, robots=robots, target_xyt=(7.0, 7.0, 0.5)),
            st,
        )
        for rid, xyt, _s, _m in robots:
            sense = wire.encode_sense(
                tick=k,
                stamp_ns=st,
                robot_id=rid,
                dt_s=0.1,
                odom_xyt=xyt,
                angle_min_rad=-1.5,
                angle_increment_rad=0.1,
                range_max_m=8.0,
                ranges_m=rng.uniform(0.5, 8.0, 31),
            )
            put(f"robot/{rid}/sense", pb.SensorFrame, sense, st)
        for rid, _xyt, _s, _m in robots:
            cl = wire.encode_cloud(
                tick=k,
                stamp_ns=st,
                robot_id=rid,
                xy=rng.uniform(0, 10, (50, 2)),
                total_particles=50,
                live_particles=50 - k,
                ess=40.0,
                entropy_nats=3.0,
                seen_fraction=k / 100,
                force_xy=(1.0, 0.0),
            )
            put(f"robot/{rid}/cloud", pb.Cloud, cl, st)
        put("clock", pb.Clock, wire.encode_clock(tick=k, stamp_ns=st, last_tick=TICKS - 1), st)
    end = TICKS * 100_000_000
    put("clock", pb.Clock, wire.encode_clock(tick=TICKS, stamp_ns=end, last_tick=TICKS - 1, final=True), end)
    log.finish()
    return wire_msgs


def chunk_spans(path: Path) -> list[tuple[int, int]]:
    """(start offset, end offset) of each chunk, from the complete file's summary."""
    with open(path, "rb") as f:
        summary = make_reader(f).get_summary()
    assert summary is not None
    return sorted(
        (c.chunk_start_offset, c.chunk_start_offset + c.chunk_length) for c in summary.chunk_indexes
    )


def fleet(
    *args: str, env: dict[str, str] | None = None, timeout: float = 120
) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-m", "fleet.tools", *args], capture_output=True, text=True, timeout=timeout, env=env
    )


def listen_to_replay(
    log: Path, run_id: str, *extra: str, expect: int | None = None
) -> tuple[list[Message], bytes | None, subprocess.CompletedProcess[str]]:
    """Run ``fleet replay LOG --bus`` against a router of our own; collect what a plain subscriber gets.

    The subscriber leaves once it has the messages it waits for, and the replay, which stays up while
    one listens (what zenoh still queues would be lost if it closed at once), then ends."""
    keys = Keys(run_id)
    inbox = Inbox()
    with EmbeddedRouter() as router:
        bus = ZenohBus(router.endpoint)
        bus.subscribe(keys.everything, inbox)
        proc = subprocess.Popen(
            [
                sys.executable,
                "-m",
                "fleet.tools",
                "replay",
                str(log),
                "--bus",
                "--connect",
                router.endpoint,
                "--run-id",
                run_id,
                *extra,
            ],
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            text=True,
            start_new_session=True,
        )
        got: list[Message] = []
        map_payload: bytes | None = None
        try:
            while True:
                item = inbox.get(30.0)
                if item is None:  # what came, and what the replay said, for a failure that comes rarely
                    proc.kill()
                    _out, said = proc.communicate()
                    by_channel = Counter(
                        keys.relative(m.key) if isinstance(m, Message) else type(m).__name__ for m in got
                    )
                    raise AssertionError(
                        f"the replay went quiet after {len(got)} messages {dict(by_channel)}: {said}"
                    )
                got.append(item)
                if len(got) == 1:
                    map_payload = bus.query(keys.map, timeout_s=5.0)  # served while the replay runs
                if expect is not None and len(got) == expect:
                    break
                if item.key == keys.clock and wire.decode(pb.Clock, item.payload).final:
                    break
            bus.close()
            out, err = proc.communicate(timeout=60)
        finally:
            bus.close()
            if proc.poll() is None:
                proc.kill()
                proc.wait()
        assert list(inbox.drain()) == []  # nothing after the last message
    assert f"published {len(got)} messages" in err  # all it published came, and nothing more
    return got, map_payload, subprocess.CompletedProcess(proc.args, proc.returncode, out, err)


def test_replay_bus_gives_a_subscriber_the_log_in_order(tmp_path):
    log = tmp_path / "synth.mcap"
    expected = write_log(log)
    assert len(expected) == TICKS * PER_TICK + 1
    got, map_payload, proc = listen_to_replay(log, "again", "--rate", "3")
    assert proc.returncode == 0, proc.stderr
    assert [(Keys("again").relative(m.key), m.payload) for m in got] == expected
    assert all(not views.is_view_topic(Keys("again").relative(m.key)) for m in got)
    assert map_payload is not None and wire.decode_map(map_payload).blocked.shape == (20, 30)
    assert f"published {len(expected)} messages under fleet/again/" in proc.stderr
    assert "ends early" not in proc.stderr


def test_log_cut_mid_chunk_replays_to_its_last_full_chunk_onto_the_bus(tmp_path):
    full = tmp_path / "full.mcap"
    expected = write_log(full)
    spans = chunk_spans(full)
    assert len(spans) == 4  # ticks 0-9, 10-19, 20-29, the final clock
    cut = tmp_path / "cut.mcap"
    start, end = spans[2]
    cut.write_bytes(full.read_bytes()[: (start + end) // 2])  # SIGKILL in the middle of the third chunk
    report = LogReport()
    assert [(c, p) for c, p, _t in iter_log(cut, report)] == expected[: 20 * PER_TICK]
    assert report.truncated
    got, _map, proc = listen_to_replay(cut, "cut", "--rate", "0", expect=20 * PER_TICK)
    assert proc.returncode == 0, proc.stderr
    assert [(Keys("cut").relative(m.key), m.payload) for m in got] == expected[:120]
    assert "ends early" in proc.stderr and "last complete chunk (120 messages)" in proc.stderr


def test_log_cut_mid_chunk_replays_into_rerun_with_a_warning(tmp_path):
    full = tmp_path / "full.mcap"
    write_log(full)
    start, _end = chunk_spans(full)[1]
    cut = tmp_path / "cut.mcap"
    cut.write_bytes(full.read_bytes()[: start + 100])  # a few bytes into the second chunk
    assert scan_log(cut).truncated
    out = tmp_path / "cut.rrd"
    proc = fleet("replay", str(cut), "--rrd", str(out))
    assert proc.returncode == 0, proc.stderr
    assert "warning" in proc.stderr and "ends early" in proc.stderr and "last complete chunk" in proc.stderr
    rows: dict[str, int] = {}
    static: set[str] = set()
    for ch in RrdReader(out).store().stream().to_chunks():
        if ch.is_static:
            static.add(str(ch.entity_path))
        else:
            rows[str(ch.entity_path)] = rows.get(str(ch.entity_path), 0) + ch.num_rows
    # the first chunk only: ticks 0-9 and the map
    assert rows["/world/robots/r1/particles"] == 10 and rows["/world/robots/r2/body"] == 10
    assert rows["/metrics/live_particles/r2"] == 10
    assert "/world/map" in static
    verify = subprocess.run(
        [str(Path(sys.executable).with_name("rerun")), "rrd", "verify", str(out)], capture_output=True
    )
    assert verify.returncode == 0


def test_replay_into_rerun_uses_the_run_id_and_the_map_of_the_log(tmp_path):
    log = tmp_path / "synth.mcap"
    write_log(log, run_id="orig")
    head = scan_log(log)
    assert head.run_id == "orig" and head.map_payload is not None and not head.truncated
    assert head.channels[:2] == ["truth", "robot/r1/sense"]
    out = tmp_path / "synth.rrd"
    proc = fleet("replay", str(log), "--rrd", str(out))
    assert proc.returncode == 0, proc.stderr
    (entry,) = RrdReader(out).recordings()
    assert entry.recording_id == "orig-replay" and entry.application_id == "searchfleet"


def refused(capsys: pytest.CaptureFixture[str], *args: str) -> str:
    """``fleet ARGS`` (in this process: the command's own ``main``) exits 2; its stderr."""
    assert main(list(args)) == 2
    return capsys.readouterr().err


def test_replay_needs_a_screen_or_a_target(tmp_path, capsys, monkeypatch):
    log = tmp_path / "synth.mcap"
    write_log(log)
    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    assert "--rrd OUT" in refused(capsys, "replay", str(log))
    assert "no such file" in refused(capsys, "replay", str(tmp_path / "nope.mcap"))
    assert "--rate -1" in refused(capsys, "replay", str(log), "--bus", "--rate", "-1")
    assert "--linger-s -1" in refused(capsys, "replay", str(log), "--bus", "--linger-s", "-1")
    assert "--wait-s nan" in refused(capsys, "replay", str(log), "--bus", "--wait-s", "nan")


@pytest.mark.parametrize("bad", ["a/b", "x*"])
def test_replay_refuses_a_bad_run_id(tmp_path, capsys, bad):
    log = tmp_path / "synth.mcap"
    write_log(log)
    assert "--run-id" in refused(capsys, "replay", str(log), "--bus", "--run-id", bad)


def _damage_second_chunk(full: Path, out: Path) -> None:
    """64 flipped bytes in the middle of the second chunk (its compressed records)."""
    start, end = chunk_spans(full)[1]
    data = bytearray(full.read_bytes())
    mid = (start + end) // 2
    for i in range(mid, mid + 64):
        data[i] ^= 0xFF
    out.write_bytes(bytes(data))


def test_a_damaged_chunk_reads_like_a_truncated_log(tmp_path):
    full = tmp_path / "full.mcap"
    expected = write_log(full)
    bad = tmp_path / "bad.mcap"
    _damage_second_chunk(full, bad)
    report = LogReport()
    assert [(c, p) for c, p, _t in iter_log(bad, report)] == expected[: 10 * PER_TICK]
    assert report.truncated and report.error
    summary = summarize(bad, list(ROBOTS))
    assert summary.truncated and summary.ticks == 10


def test_the_tools_read_a_damaged_log_up_to_the_damage_with_one_warning(tmp_path):
    full = tmp_path / "full.mcap"
    write_log(full)
    bad = tmp_path / "bad.mcap"
    _damage_second_chunk(full, bad)
    info = fleet("info", str(bad))
    assert info.returncode == 0, info.stderr
    counts = {line.split()[0]: line.split()[1] for line in info.stdout.splitlines() if line.startswith("  ")}
    assert counts["truth"] == "10" and counts["robot/r2/cloud"] == "10"  # the first chunk: ticks 0-9
    warnings = [line for line in info.stderr.splitlines() if line.strip()]
    assert len(warnings) == 1 and "warning" in warnings[0] and "damaged" in warnings[0]
    replay = fleet("replay", str(bad), "--rrd", str(tmp_path / "bad.rrd"))
    assert replay.returncode == 0, replay.stderr
    assert "Traceback" not in replay.stderr and "warning" in replay.stderr


def test_a_file_that_is_not_mcap_is_one_line_and_exit_2(tmp_path, capsys):
    junk = tmp_path / "notes.mcap"
    junk.write_text("these are not the logs you are looking for\n")
    for args in (("info", str(junk)), ("replay", str(junk), "--rrd", str(tmp_path / "x.rrd"))):
        lines = refused(capsys, *args).strip().splitlines()
        assert len(lines) == 1 and "not an MCAP file" in lines[0] and str(junk) in lines[0]


def test_info_tells_channels_start_poses_and_the_config(tmp_path):
    log = tmp_path / "synth.mcap"
    write_log(log, run_id="orig")
    proc = fleet("info", str(log), "--config")
    assert proc.returncode == 0, proc.stderr
    out = proc.stdout
    assert "run              orig" in out
    assert "duration         3.0 s of sim time" in out  # ticks 0..29 and the final clock at 3.0 s
    rows = {line.split()[0]: line.split()[1:] for line in out.splitlines() if line.startswith("  robot/")}
    assert rows["robot/r1/sense"][0] == str(TICKS) and rows["robot/r1/sense"][1] == "10.0"
    assert "  r1             (2.00, 3.00, 0)" in out and "  target         (7.00, 7.00, 29)" in out
    assert proc.stderr == ""


def test_a_chunk_that_claims_an_absurd_size_is_damage_not_an_allocation(tmp_path):
    full = tmp_path / "full.mcap"
    expected = write_log(full)
    start, _end = chunk_spans(full)[1]
    data = bytearray(full.read_bytes())
    # a chunk record: opcode (1), record length (8), message start and end time (8 + 8), then its
    # uncompressed size (8, little-endian)
    data[start + 25 : start + 33] = (1 << 62).to_bytes(8, "little")
    bad = tmp_path / "claims.mcap"
    bad.write_bytes(bytes(data))
    report = LogReport()
    assert [(c, p) for c, p, _t in iter_log(bad, report)] == expected[: 10 * PER_TICK]
    assert report.truncated and "claims 4611686018427387904 uncompressed bytes" in report.error
