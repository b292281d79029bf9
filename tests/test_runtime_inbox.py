"""The agent's inbox: exchange messages wait in real Zenoh ring buffers and the mailbox drains them.

A hub process, a publisher process sending states and law vectors as agent 3 would (plus garbage),
and in this process an ``Agent`` whose exchange subscribers are drained only while it waits.
"""

import threading

import pytest
from runtime_helpers import hub, options, scenario, spawn, stop, wait_until

from zenswarm.agents.process import Agent, settings_from
from zenswarm.core.scenario import load_scenario
from zenswarm.core.session import open_session

PUBLISHER = """
import sys, time
from zenswarm.core import keys, wire
from zenswarm.core.session import SessionOptions, open_session
opts = SessionOptions(swarm=sys.argv[1], endpoint=sys.argv[2], insecure=True)
s = open_session(opts)
time.sleep(1.0)   # the test's subscribers are declared before this process starts; let routes settle
send = lambda key, msg: s.put(key, wire.encode(wire.stamped(msg)))
for rnd in range(3):
    send(keys.agent_state(opts.swarm, 3, (0, 0)), wire.AgentState(tick=4, id=3, x_m=0.2, y_m=0.3, cell_radius_m=0.1))
    send(keys.agent_state(opts.swarm, 3, (0, 0)), wire.AgentState(tick=7, id=3, x_m=0.25, y_m=0.3, cell_radius_m=0.1))
    send(keys.agent_law(opts.swarm, 3, (0, 0)), wire.LawMsg(tick=7, id=3, round=1, zx_m_s=0.5, zy_m_s=-0.5))
    send(keys.agent_law(opts.swarm, 4, (0, 0)), wire.LawMsg(tick=7, id=3, round=1, zx_m_s=9.0, zy_m_s=9.0))
    s.put(keys.agent_law(opts.swarm, 3, (0, 0)), b"not msgpack")
    time.sleep(0.2)
print("sent", flush=True)
time.sleep(2.0)
s.close()
"""


@pytest.mark.processes
def test_the_mailbox_drains_the_ring_buffers_and_counts_late_and_bad_messages(tmp_path):
    opts = options("inbox")
    path, _ = scenario(tmp_path, swarm="inbox", endpoint=opts.endpoint, exchange="all", insecure=True)
    scn = load_scenario(path)
    agent = Agent(scn, opts, settings_from(scn, 0), threading.Event())
    with hub(opts):
        agent.session = open_session(opts)
        try:
            agent._set_regions(agent.grid.all())          # the all-to-all subscription, ring-buffered
            agent._tick_now = 7                           # as if tick 7 were in progress
            pub = spawn("-c", PUBLISHER, opts.swarm, opts.endpoint)
            try:
                assert wait_until(lambda: agent.box.wait_for(7, 1, {3}, 0.05) != {}, 15.0), stop(pub)
                assert wait_until(lambda: pub.poll() is not None or "sent" in pub.stdout.readline(), 15.0)
                got0 = agent.box.wait_for(7, 0, {3, 5}, 0.5)      # 5 never speaks: returns at the deadline
            finally:
                stop(pub)
        finally:
            agent.session.close()
    assert got0 == {3: (0.25, 0.3)}
    assert agent.box.get(7, 1) == {3: (0.5, -0.5)}
    assert agent.late == 3                          # the three tick-4 states: read after their tick
    assert agent.stats.by_reason["key-mismatch"] == 3      # id 3 on agent 4's key
    assert agent.stats.malformed == 6                       # and three payloads that are not msgpack maps
    assert agent.ages.count == 6                    # only what the law could use is aged
