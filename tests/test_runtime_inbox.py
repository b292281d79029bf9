"""A host's inbox: exchange batches wait in real Zenoh ring buffers and the batch box drains them.

A hub process, a publisher process sending batches as a host of robots 3-4 would (plus garbage,
forged ranges and a phantom position), and in this process a ``Host`` of robot 0 whose region
subscription is drained only while it waits.
"""

import time

import numpy as np
import pytest
from runtime_helpers import host_for, hub, options, scenario, spawn, stop, wait_until

from zenswarm.core.session import open_session

PUBLISHER = """
import sys, time
from zenswarm.core import keys, wire
from zenswarm.core.session import SessionOptions, open_session
opts = SessionOptions(swarm=sys.argv[1], endpoint=sys.argv[2], insecure=True)
s = open_session(opts)
time.sleep(1.0)   # the test's subscribers are declared before this process starts; let routes settle
key = keys.batch(opts.swarm, (0, 0), 3, 4)
def send(tick, rnd, ids, a, b, lo=3, hi=4):
    s.put(key, wire.encode(wire.ExchangeBatch(stamp=time.time(), tick=tick, round=rnd, lo=lo, hi=hi,
                                              entries=wire.pack(ids, a, b, 0.1))))
for rnd in range(3):
    send(4, 0, [3], [0.2], [0.3])                       # a tick already over: late
    send(7, 0, [3, 4], [0.25, 1e6], [0.3, 0.5])         # 4 reports a position 1e6 m away
    send(7, 1, [3], [0.5], [-0.5])
    send(7, 1, [3], [9.0], [9.0], lo=3, hi=3)           # the batch names 3-3, its key 3-4
    s.put(key, b"not msgpack")
    time.sleep(0.2)
print("sent", flush=True)
time.sleep(2.0)
s.close()
"""


@pytest.mark.processes
def test_the_batch_box_drains_the_ring_buffers_and_counts_late_and_bad_messages(tmp_path):
    opts = options("inbox")
    path, _ = scenario(tmp_path, swarm="inbox", endpoint=opts.endpoint, exchange="all", insecure=True)
    host = host_for(path, ids=(0,), opts=opts)
    three = np.zeros(host.n, dtype=bool)
    three[3] = True
    with hub(opts):
        host.session = open_session(opts)
        try:
            host.exchange.open(host.session)              # every region, ring-buffered
            host.exchange.tick_now = 7                    # as if tick 7 were in progress
            pub = spawn("-c", PUBLISHER, opts.swarm, opts.endpoint)
            try:
                assert wait_until(lambda: host.exchange.box.wait_for(7, 1, three, 0.05), 15.0), stop(pub)
                assert wait_until(lambda: pub.poll() is not None or "sent" in pub.stdout.readline(), 15.0)
                five = three.copy()
                five[5] = True                                   # 5 never speaks: returns at the deadline
                assert not host.exchange.box.wait_for(7, 0, five, 0.5)
            finally:
                stop(pub)
        finally:
            host.session.close()
    assert host.exchange.box.values(7, 0, {3, 4}) == {3: (0.25, 0.3, 0.1)}   # the phantom 4 was refused
    assert host.exchange.box.values(7, 1, {3}) == {3: (0.5, -0.5, 0.1)}
    assert host.exchange.late == 3                    # the three tick-4 batches: read after their tick
    assert host.stats.by_reason["key-mismatch"] == 3  # a range the key does not name
    assert host.stats.by_reason["out-of-domain"] == 3
    assert host.stats.malformed == 9                  # those six and three payloads that are not msgpack maps
    assert host.ages.count == 6                       # only what the law could use is aged


@pytest.mark.processes
def test_a_robots_batches_are_its_beats_their_silence_takes_it_out_and_a_pause_does_not(tmp_path):
    import threading

    from zenswarm.core import keys, wire

    opts = options("beats")
    path, _ = scenario(tmp_path, swarm="beats", endpoint=opts.endpoint, exchange="all", insecure=True)
    host = host_for(path, ids=(0,), opts=opts)
    ex = host.exchange
    with hub(opts):
        host.session, peer = open_session(opts), open_session(opts)
        sending, stop_sending = threading.Event(), threading.Event()

        def send():   # as robot 3's host of one, a tick every 0.1 s while ``sending``
            key, tick = keys.batch(opts.swarm, (0, 0), 3, 3), 100
            while not stop_sending.wait(0.1):
                if sending.is_set():
                    tick += 1
                    peer.put(key, wire.encode(wire.ExchangeBatch(stamp=time.time(), tick=tick, round=0, lo=3, hi=3,
                                                                 entries=wire.pack([3], [0.2], [0.3], 0.1))))

        sender = threading.Thread(target=send, daemon=True)
        try:
            ex.open(host.session)
            ex.presence.silence_s = 1.0
            sender.start()
            token = peer.liveliness().declare_token(keys.alive(opts.swarm, "agent", 3))
            assert wait_until(lambda: ex.live_remote()[3], 15.0)         # its token: never heard yet
            assert ex.presence.heard[3] == -np.inf
            sending.set()
            assert wait_until(lambda: ex.pump() is None or ex.presence.heard[3] > -np.inf, 15.0)
            sending.clear()                                              # the token stays, the batches stop
            time.sleep(3.0)                                              # the host pauses: nothing read
            assert ex.live_remote()[3]                                   # the pause counted at most 0.5 s
            t_read = time.monotonic()
            assert wait_until(lambda: ex.pump() is None or not ex.live_remote()[3], 15.0)
            assert time.monotonic() - t_read >= 0.4                      # 1 s of silence, at most 0.5 s of it the pause
            assert ex.presence.tokens[3]
            sending.set()                                                # back with its next batch
            assert wait_until(lambda: ex.pump() is None or ex.live_remote()[3], 15.0)
            token.undeclare()
        finally:
            stop_sending.set()
            sender.join(5.0)
            peer.close()
            host.session.close()
