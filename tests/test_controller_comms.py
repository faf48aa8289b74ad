"""controller.comms: share loss, delay, range and relay, decided the same way on every run."""

from __future__ import annotations

from controller.comms import CommsModel, delayed_tick


def test_perfect_links_deliver_everything():
    m = CommsModel(seed=1)
    assert m.perfect
    assert m.deliver(5, 0, (0.0, 0.0), {1: (100.0, 0.0), 2: (0.0, 50.0)}) == [1, 2]


def test_total_loss_delivers_nothing():
    m = CommsModel(seed=1, drop_prob=1.0)
    assert all(m.deliver(k, 0, (0.0, 0.0), {1: (1.0, 0.0)}) == [] for k in range(100))


def test_loss_is_seeded_by_run_tick_and_pair():
    m = CommsModel(seed=7, drop_prob=0.3)
    fates = [m.arrives(k, 1, 0) for k in range(2000)]
    assert fates == [CommsModel(seed=7, drop_prob=0.3).arrives(k, 1, 0) for k in range(2000)]  # every run
    assert 0.27 < 1 - sum(fates) / len(fates) < 0.33  # about 30 % lost
    assert fates != [m.arrives(k, 0, 1) for k in range(2000)]  # the other direction has its own draws
    assert fates != [CommsModel(seed=8, drop_prob=0.3).arrives(k, 1, 0) for k in range(2000)]


def test_range_limit_and_one_hop_relay():
    # r0 at the origin, r1 8 m away, r2 16 m away; range 10 m: r2 reaches r0 only through r1
    sent = {1: (8.0, 0.0), 2: (16.0, 0.0)}
    direct = CommsModel(seed=1, range_m=10.0)
    assert direct.deliver(3, 0, (0.0, 0.0), sent) == [1]
    relay = CommsModel(seed=1, range_m=10.0, relay=True)
    assert relay.deliver(3, 0, (0.0, 0.0), sent) == [1, 2]
    far = {1: (12.0, 0.0), 2: (16.0, 0.0)}  # nobody in range: nothing to relay through
    assert relay.deliver(3, 0, (0.0, 0.0), far) == []


def test_delay_shifts_the_tick_used():
    assert delayed_tick(10, CommsModel(seed=1)) == 9
    assert delayed_tick(10, CommsModel(seed=1, delay_ticks=3)) == 6
