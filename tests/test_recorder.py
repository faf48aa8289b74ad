"""The recorder's MCAP file: every compression reads back the same messages, chunks close by sim time."""

import pytest
from mcap.records import Chunk
from mcap.stream_reader import StreamReader

from fleet import wire
from fleet.proto import fleet_pb2 as pb
from fleet.tools.formats.mcaplog import McapLog, iter_log


@pytest.mark.parametrize("compression", ["zstd", "lz4", "none"])
def test_every_compression_reads_back_verbatim(tmp_path, compression):
    path = tmp_path / f"{compression}.mcap"
    log = McapLog(path, chunk_ns=1_000_000_000, compression=compression)
    payloads = [wire.encode_clock(tick=k, stamp_ns=k * 250_000_000, last_tick=9) for k in range(10)]
    for k, p in enumerate(payloads):
        log.write("clock", pb.Clock, p, k * 250_000_000)
    log.finish()
    got = list(iter_log(path))
    assert [p for _, p, _ in got] == payloads
    assert [t for _, _, t in got] == [k * 250_000_000 for k in range(10)]
    with open(path, "rb") as f:
        chunks = [r for r in StreamReader(f, emit_chunks=True).records if isinstance(r, Chunk)]
    # 10 messages 0.25 s apart, a chunk closed once a second of sim time has passed: 4 + 4 + 2
    assert [c.message_start_time for c in chunks] == [0, 1_000_000_000, 2_000_000_000]
    assert {c.compression for c in chunks} == {"" if compression == "none" else compression}


def test_a_chunk_spans_less_than_chunk_ns_when_messages_come_out_of_log_time_order(tmp_path):
    """Messages come as they arrive: a cloud of tick k can come after the clock of tick k + 1."""
    path = tmp_path / "late.mcap"
    log = McapLog(path, chunk_ns=1_000_000_000)
    # in ms: 0.9 s comes after 1.0 s, then 0.1 s after 1.2 s, then in order to 2.0 s
    times_ms = [0, 500, 1000, 900, 1200, 100, 1500, 1900, 2000]
    for t_ms in times_ms:
        log.write(
            "clock", pb.Clock, wire.encode_clock(tick=0, stamp_ns=t_ms * 10**6, last_tick=9), t_ms * 10**6
        )
    log.finish()
    assert [t // 10**6 for _, _, t in iter_log(path)] == times_ms  # the order they came in, kept
    with open(path, "rb") as f:
        chunks = [r for r in StreamReader(f, emit_chunks=True).records if isinstance(r, Chunk)]
    spans_ms = [(c.message_start_time // 10**6, c.message_end_time // 10**6) for c in chunks]
    # 1000 would widen [0, 500] to a second: a new chunk; 100 would widen [900, 1200] past one; ...
    assert spans_ms == [(0, 500), (900, 1200), (100, 100), (1500, 2000)]
