"""Session helper: a hub process and client processes on loopback really exchange messages."""


import pytest
from runtime_helpers import hub, options, spawn, wait_until

from zenswarm.core import keys, wire
from zenswarm.core.errors import ZenswarmError
from zenswarm.core.session import SessionOptions, config_dict, open_session, zenoh_config

PUBLISHER = """
import sys, time
from zenswarm.core import keys, wire
from zenswarm.core.session import SessionOptions, open_session
opts = SessionOptions(swarm=sys.argv[1], endpoint=sys.argv[2], insecure=True)
s = open_session(opts)
for i in range(400):
    s.put(keys.agent_cmd(opts.swarm, 5), wire.encode(wire.stamped(wire.Command(tick=i, id=5, vx_m_s=0.0, vy_m_s=0.1))))
    s.put(keys.agent_cmd(opts.swarm, 5), b"not msgpack")
    time.sleep(0.01)
s.close()
"""


def test_overrides_and_bad_values():
    opts = SessionOptions(listen=("tcp/127.0.0.1:0",), zenoh_cfg=("transport/unicast/max_links:2",), insecure=True)
    assert config_dict(opts, "hub")["listen/endpoints"] == ["tcp/127.0.0.1:0"]
    assert '"max_links":2' in zenoh_config(opts, "hub").get_json("transport/unicast").replace(" ", "")
    with pytest.raises(ZenswarmError, match="KEY:JSON5"):
        zenoh_config(SessionOptions(zenoh_cfg=("nocolon",), insecure=True), "client")
    with pytest.raises(ZenswarmError, match="role"):
        config_dict(SessionOptions(), "boss")


def test_every_session_queues_16_data_batches_unless_told_otherwise():
    """A tick of 1,000 robots overflows Zenoh's default 2-batch data queue (docs/runtime.md, Records)."""
    import json

    queue = "transport/link/tx/queue/size"
    for role in ("hub", "client"):
        assert json.loads(zenoh_config(SessionOptions(insecure=True), role).get_json(queue))["data"] == 16
    told = SessionOptions(insecure=True, zenoh_cfg=("transport/link/tx/queue/size/data:4",))
    assert json.loads(zenoh_config(told, "hub").get_json(queue))["data"] == 4
    assert json.loads(zenoh_config(SessionOptions(insecure=True), "hub").get_json(queue))["real_time"] == 2


def test_client_without_hub_fails_with_one_line():
    with pytest.raises(ZenswarmError, match="cannot open Zenoh session"):
        open_session(options(), role="client", wait_s=0.2)


@pytest.mark.processes
def test_hub_relays_between_client_processes_and_bad_messages_are_counted():
    opts = options("wiretest")
    with hub(opts):
        session = open_session(opts)
        got, stats = [], wire.WireStats()

        def on_cmd(sample):
            msg = wire.decode(sample.payload, wire.Command, stats)
            if msg is not None:
                got.append((msg, wire.age_s(msg)))

        sub = session.declare_subscriber(keys.agent_cmd(opts.swarm), on_cmd)
        other = open_session(opts.with_(swarm="otherswarm"))
        heard_other = []
        other_sub = other.declare_subscriber(keys.swarm_all("otherswarm"), lambda s: heard_other.append(s))
        pub = spawn("-c", PUBLISHER, opts.swarm, opts.endpoint)
        out, err = pub.communicate(timeout=60)
        assert pub.returncode == 0, err
        assert wait_until(lambda: len(got) >= 390, 30)  # a generous deadline: the wait ends when true
        assert stats.malformed >= 390 and not heard_other
        ages = sorted(a for _, a in got)
        assert 0 <= ages[len(ages) // 2] < 1.0  # sanity, not a timing assertion: same clock
        sub.undeclare()
        other_sub.undeclare()
        session.close()
        other.close()


@pytest.mark.processes
def test_clients_reconnect_after_hub_restart():
    opts = options("restart")
    session = None
    try:
        with hub(opts):
            session = open_session(opts)
            got = []
            session.declare_subscriber(keys.agent_cmd(opts.swarm), lambda s: got.append(1))
        with hub(opts):
            # the old session reconnects by itself; wait for that (a probe reaches its subscriber)
            # instead of assuming it is back within the publisher's 4 s, which a loaded machine breaks
            probe = open_session(opts)
            ping = wire.encode(wire.stamped(wire.Command(tick=0, id=5, vx_m_s=0.0, vy_m_s=0.0)))
            assert wait_until(lambda: probe.put(keys.agent_cmd(opts.swarm, 5), ping) or bool(got), 120, 0.2)
            probe.close()
            got.clear()
            pub = spawn("-c", PUBLISHER, opts.swarm, opts.endpoint)
            pub.communicate(timeout=120)
            assert wait_until(lambda: len(got) > 300, 30), len(got)
    finally:
        if session is not None:
            session.close()
