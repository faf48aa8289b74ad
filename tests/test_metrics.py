"""fleet.tools.observe.metrics: a trial's rows from the messages the recorder takes, checked by hand."""

from __future__ import annotations

import numpy as np
import pytest

from fleet import wire
from fleet.proto import fleet_pb2 as pb
from fleet.tools.observe.metrics import TrialMetrics

DT_S = 0.1


def sense(tick: int, rid: str, sees: bool) -> pb.SensorFrame:
    frame = pb.SensorFrame(tick=tick, stamp_ns=tick * 10**8, robot_id=rid)
    if sees:
        frame.fiducials.add(fiducial_id=1, range_m=2.0, bearing_rad=0.0)
    return frame


def cloud(tick: int, rid: str, mean_xy: tuple[float, float], events: tuple[str, ...] = ()) -> pb.Cloud:
    pts = np.array([[mean_xy[0] - 1, mean_xy[1]], [mean_xy[0] + 1, mean_xy[1]]])
    return wire.decode(
        pb.Cloud,
        wire.encode_cloud(
            tick=tick,
            stamp_ns=tick * 10**8,
            robot_id=rid,
            xy=pts,
            total_particles=2,
            live_particles=2,
            ess=2.0,
            entropy_nats=0.0,
            seen_fraction=0.0,
            force_xy=(0.0, 0.0),
            events=list(events),
        ),
    )


def truth(tick: int, events: tuple[str, ...] = ()) -> pb.Truth:
    # r1 drives 1 m along x a tick, r2 stands; the target sits at (10, 0)
    robots = [("r1", (float(tick), 0.0, 0.0), False, 0), ("r2", (0.0, 5.0, 0.0), False, 0)]
    t = wire.decode(
        pb.Truth,
        wire.encode_truth(tick=tick, stamp_ns=tick * 10**8, robots=robots, target_xyt=(10.0, 0.0, 0.0)),
    )
    t.events.extend(events)
    return t


def test_rows_by_hand():
    m = TrialMetrics(["r1", "r2"], DT_S)
    # five ticks; r1 sees the target at ticks 2 and 3, r2 at 3 and 4; messages of a tick in any order
    seen = {"r1": {2, 3}, "r2": {3, 4}}
    for k in range(5):
        events = ()
        if k == 1:
            events = (
                "t=0.100s tick 1: robot r1 collided with the target at (1.00, 0.00)",
                "t=0.100s tick 1: the target collided with robot r1 at (1.20, 0.00)",
                "t=0.100s tick 1: robot r2 stalled against a wall at (0.00, 5.00)",
            )
        m.take("truth", truth(k, events))
        for rid in ("r1", "r2"):
            m.take(f"robot/{rid}/sense", sense(k, rid, k in seen[rid]))
            # r1's estimate is 0.5 m off the target, r2's 2 m off; r1 clears its map at tick 1
            ev = ("map_cleared",) if (rid == "r1" and k == 1) else ()
            m.take(f"robot/{rid}/cloud", cloud(k, rid, (10.5, 0.0) if rid == "r1" else (10.0, 2.0), ev))
    r1, r2, team = m.rows()
    assert r1["robot"] == "r1" and team["robot"] == "team"
    assert r1["first_seen_s"] == 0.2 and not r1["censored"]
    assert r1["unobserved_s"] == 0.3  # ticks 0, 1, 4
    assert r1["tracked_share"] == pytest.approx(2 / 3)  # seen 2 of the 3 ticks from its first sighting
    assert r1["est_error_m"] == pytest.approx(0.5)
    assert r1["distance_m"] == pytest.approx(4.0)  # 0 -> 4 m along x
    assert (r1["collisions"], r1["target_collisions"], r1["stalls"], r1["false_clears"]) == (1, 1, 0, 1)
    assert r1["map_cleared_s"] == 0.1
    assert (
        r2["first_seen_s"] == 0.3 and r2["tracked_share"] == 1.0 and r2["est_error_m"] == pytest.approx(2.0)
    )
    assert (r2["collisions"], r2["stalls"], r2["distance_m"]) == (0, 1, 0.0)
    # the team sees at ticks 2, 3, 4
    assert team["first_seen_s"] == 0.2 and team["unobserved_s"] == 0.2 and team["tracked_share"] == 1.0
    assert team["est_error_m"] == pytest.approx(1.25) and team["false_clears"] == 1
    assert all(row["limit_s"] == 0.5 for row in (r1, r2, team))


def test_never_seen_is_censored_at_the_limit():
    m = TrialMetrics(["r1"], DT_S)
    for k in range(3):
        m.take("truth", truth(k))
        m.take("robot/r1/sense", sense(k, "r1", False))
    r1, team = m.rows()
    assert r1["censored"] and r1["first_seen_s"] == 0.3 == r1["limit_s"] and r1["tracked_share"] is None
    assert team["censored"] and team["unobserved_s"] == 0.3


def test_coordination_measures_by_hand():
    m = TrialMetrics(["r1", "r2"], DT_S)
    for k in range(5):
        m.take("truth", truth(k))  # r1 drives along y = 0 from x = 0; r2 stands at (0, 5)
        for rid in ("r1", "r2"):
            m.take(f"robot/{rid}/cloud", cloud(k, rid, (10.0, 0.0)))
    r1, r2, team = m.rows()
    # one sample (tick 0, every SAMPLE_S = 1 s): the robots 5 m apart in a straight line (no map given)
    assert r1["dispersion_m"] == r2["dispersion_m"] == team["dispersion_m"] == 5.0
    assert r1["overlap_share"] == 0.0 and team["overlap_share"] == 0.0  # cells (0..4, 0) and (0, 5)
    assert r1["live_share"] == 1.0 and r1["same_chase_share"] == 0.0  # 5 m apart: not the same chase


def test_dispersion_is_map_distance_round_a_wall():
    from fleet.grid import Grid

    # a 10 x 10 m room at 1 m cells with a wall along x = 5 from y = 0 to y = 8: round it at the top
    blocked = np.zeros((10, 10), dtype=bool)
    blocked[0:8, 5] = True
    m = TrialMetrics(["r1", "r2"], DT_S)
    m.set_map(Grid(blocked, 1.0))
    t = wire.decode(
        pb.Truth,
        wire.encode_truth(
            tick=0,
            stamp_ns=0,
            robots=[("r1", (4.5, 0.5, 0.0), False, 0), ("r2", (6.5, 0.5, 0.0), False, 0)],
            target_xyt=(1.0, 9.0, 0.0),
        ),
    )
    m.take("truth", t)
    r1, _r2, _team = m.rows()
    # from cell (0, 4) up 8 rows, across 2 columns, down 8: 18 steps of 1 m, where the straight line is 2 m
    assert r1["dispersion_m"] == 18.0


def test_memory_stays_bounded_and_order_within_a_tick_does_not_matter():
    """A long run keeps only the last FOLD_LAG_TICKS ticks by tick; the rows do not depend on the order in
    which a tick's messages come."""
    from fleet.tools.observe.metrics import FOLD_LAG_TICKS

    def feed(m: TrialMetrics, k: int, truth_first: bool) -> None:
        msgs: list[tuple[str, object]] = [("truth", truth(k))]
        for rid in ("r1", "r2"):
            msgs.append((f"robot/{rid}/sense", sense(k, rid, k % 7 == 0)))
            msgs.append((f"robot/{rid}/cloud", cloud(k, rid, (10.0, 1.0))))
        for ch, msg in msgs if truth_first else msgs[::-1]:
            m.take(ch, msg)

    a, b = TrialMetrics(["r1", "r2"], DT_S), TrialMetrics(["r1", "r2"], DT_S)
    for k in range(2000):
        feed(a, k, True)
        feed(b, k, False)
        assert len(a.r["r1"].poses) <= FOLD_LAG_TICKS + 1 and len(a.truth_pending) <= FOLD_LAG_TICKS + 1
    rows_a, rows_b = a.rows(), b.rows()
    assert rows_a == rows_b
    r1 = rows_a[0]
    assert r1["first_seen_s"] == 0.0 and r1["unobserved_s"] == pytest.approx(
        0.1 * (2000 - 286)
    )  # 286 ticks % 7
    assert r1["limit_s"] == 200.0


def test_pinned_intervals_by_hand():
    """The target held up by r1 at ticks 1-3 and 6, by r2 at 4: the longest unbroken interval is
    ticks 1-4 (0.4 s, whoever held it), 0.5 s in all; the summary says the same from the same truths."""
    from fleet.tools.formats.mcaplog import SummaryBuilder

    held = {1: "r1", 2: "r1", 3: "r1", 4: "r2", 6: "r1"}
    m = TrialMetrics(["r1", "r2"], DT_S)
    builder = SummaryBuilder(["r1", "r2"])
    for k in range(8):
        t = truth(k)
        t.target_held_by = held.get(k, "")
        m.take("truth", t)
        builder.add("truth", t.SerializeToString(), k * 10**8, t)
        clock = wire.encode_clock(tick=k, stamp_ns=k * 10**8, last_tick=7)
        builder.add("clock", clock, k * 10**8)
    final = wire.encode_clock(tick=8, stamp_ns=8 * 10**8, last_tick=7, final=True)
    builder.add("clock", final, 8 * 10**8)
    r1, r2, team = m.rows()
    assert r1["pinned_s"] == pytest.approx(0.4) and r2["pinned_s"] == pytest.approx(0.1)
    assert team["pinned_s"] == pytest.approx(0.5) and team["pinned_longest_s"] == pytest.approx(0.4)
    summary = builder.summary()
    assert (summary.pinned_longest_s, summary.pinned_s) == (0.4, 0.5)
