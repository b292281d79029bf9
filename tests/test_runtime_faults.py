"""Faults with real processes: a killed agent, and a flood of malformed messages on every key."""

import os
import random
import re
import signal
import threading
import time

import msgspec
import psutil
import pytest
from runtime_helpers import scenario, stop, wait_until, zenswarm

from zenswarm.core import keys, wire
from zenswarm.core.session import open_session


def _run_launch(path, summary, *extra):
    return zenswarm("launch", str(path), "--headless", "--summary", str(summary), *extra)


def _watch(opts):
    """A client session that tracks sim time and agent pids."""
    session = open_session(opts)
    state = {"t": 0.0, "pids": {}}

    def on_frame(sample):
        f = wire.decode(sample.payload, wire.Frame)
        if f is not None:
            state["t"] = f.t_s

    def on_stats(sample):
        m = wire.decode(sample.payload, wire.AgentStats)
        if m is not None:
            state["pids"][m.id] = m.pid

    subs = [session.declare_subscriber(keys.sim_frame(opts.swarm), on_frame),
            session.declare_subscriber(keys.agent_stats(opts.swarm), on_stats)]
    return session, subs, state


def _restarted(launcher: psutil.Process, agent_id: int, old_pid: int) -> bool:
    """A new ``zenswarm agent --id agent_id`` runs under the launcher."""
    for c in launcher.children():
        try:
            args = c.cmdline()
        except psutil.NoSuchProcess:
            continue
        if c.pid != old_pid and "agent" in args and "--id" in args and args[args.index("--id") + 1:][:1] == [str(agent_id)]:
            return True
    return False


def _kill_agent_during_run(proc, opts, agent_id, after_t_s, hold_hub=False, until_back_s=None):
    """SIGKILL agent ``agent_id`` once sim time passes ``after_t_s``; return the launcher's output.

    ``hold_hub``: the hub is stopped (SIGSTOP) from just before the kill until the launcher has
    started the agent again, so the killed process's token goes only after its restart: the order
    a loaded machine gives by chance, here every time. ``until_back_s``: once the restarted agent's
    stats come (a new pid), let the run go ``until_back_s`` more of sim time, then stop it (SIGINT):
    how long a restart takes depends on the load, so the run is not given a fixed length."""
    session = None
    try:
        assert wait_until(lambda: proc.poll() is None and _port_open(opts.endpoint), 60)
        session, subs, state = _watch(opts)
        assert wait_until(lambda: state["t"] >= after_t_s and agent_id in state["pids"], 90), state
        pid = state["pids"][agent_id]
        launcher = psutil.Process(proc.pid)
        hub = next(c for c in launcher.children() if "zenswarm.runtime.hub" in c.cmdline()) if hold_hub else None
        if hub is not None:
            hub.suspend()
        try:
            os.kill(pid, signal.SIGKILL)
            if hub is not None:
                assert wait_until(lambda: _restarted(launcher, agent_id, pid), 60)
        finally:
            if hub is not None:
                hub.resume()
        if until_back_s is not None:
            assert wait_until(lambda: state["pids"][agent_id] != pid, 120), state
            back = state["t"]
            assert wait_until(lambda: state["t"] >= back + until_back_s, 60), state
            proc.send_signal(signal.SIGINT)
        return proc.communicate(timeout=150)
    finally:
        if session is not None:
            session.close()
        if proc.poll() is None:
            stop(proc)


@pytest.mark.processes
def test_killing_one_agent_lets_its_neighbours_retile(tmp_path):
    # 10 s of sim time: lockstep runs at ~70 ticks/s, so under load the watcher may only kill
    # agent 3 at t = 4-5 s; the 2 s of re-tiling must still fit in the run
    path, opts = scenario(tmp_path, duration=10.0, swarm="kill")
    proc = _run_launch(path, tmp_path / "kill.json")
    out, err = _kill_agent_during_run(proc, opts, agent_id=3, after_t_s=2.0)
    import json

    assert proc.returncode == 0, err[-2000:]
    s = json.loads((tmp_path / "kill.json").read_text())
    assert [e["process"] for e in s["events"]] == ["agent-3"] and "agent-3" in out
    t, cost, alive = s["t"], s["cost"], s["alive"]
    k = next(i for i, n in enumerate(alive) if n == 5)               # first sample without agent 3
    t_kill = t[k]
    final = cost[-1]
    peak = max(cost[k:k + 5])
    later = next(c for tt, c in zip(t, cost) if tt >= t_kill + 2.0)
    assert peak > final  # the hole left by agent 3 costs something ...
    assert later - final <= 0.1 * (peak - final), (t_kill, peak, later, final)  # ... and is re-tiled within 2 s
    for a in s["agents"]:
        if a["id"] != 3:
            assert a["exit_codes"] == [] and a["ticks"] > 0


def _port_open(endpoint):
    from zenswarm.core.session import port_in_use
    return port_in_use(endpoint)


def _garbage(rng, swarm):
    good = [wire.encode(m) for m in (
        wire.Pose(stamp=time.time(), tick=1, t_s=0.0, id=0, x_m=0.5, y_m=0.5, theta_rad=0.0),
        wire.Command(stamp=time.time(), tick=1, id=0, vx_m_s=9.0, vy_m_s=9.0),
        wire.AgentState(stamp=time.time(), tick=1, id=99, x_m=0.5, y_m=0.5),
        wire.DensityState(stamp=time.time(), version=99, t_effective_s=0.0,
                          density={"floor": 0.1, "gaussian": [{"mean": [0.5, 0.5], "sigma": -1.0}]}),
        wire.DensityState(stamp=time.time(), version=98, t_effective_s=0.0,   # valid, but not the next version
                          density={"floor": 0.1, "gaussian": [{"mean": [0.9, 0.9], "sigma": 0.05}]}),
    )]
    choice = rng.randrange(4)
    if choice == 0:
        return bytes(rng.randrange(256) for _ in range(rng.randrange(1, 64)))
    if choice == 1:
        return rng.choice(good)                                   # right bytes, usually the wrong type
    if choice == 2:
        raw = msgspec.msgpack.decode(rng.choice(good))
        raw["v"] = 7                                              # another schema version
        return msgspec.msgpack.encode(raw)
    data = bytearray(rng.choice(good))
    data[rng.randrange(len(data))] ^= 0xFF
    return bytes(data)


@pytest.mark.processes
def test_flood_of_malformed_messages_on_every_key_is_counted_and_survived(tmp_path):
    # plain tcp: this tests decoding; with access control the hub would drop the flood (tests/test_security.py)
    path, opts = scenario(tmp_path, duration=3.0, swarm="flood", insecure=True)
    proc = _run_launch(path, tmp_path / "flood.json", "--insecure")
    done = threading.Event()
    sent = [0]

    def flood():
        rng = random.Random(1)
        session = open_session(opts, wait_s=60)
        sw = opts.swarm
        targets = [keys.sim_clock(sw), keys.sim_frame(sw), keys.density_state(sw)]
        for i in range(6):
            targets += [keys.batch(sw, (r, c), i, i) for r in range(4) for c in range(4)]
            targets += [keys.cmd_batch(sw, i, i), keys.agent_cmd(sw, i), keys.sim_pose(sw, i),
                        keys.agent_stats(sw, i)]
        while not done.is_set():
            for key in targets:
                session.put(key, _garbage(rng, sw))
                sent[0] += 1
            time.sleep(0.02)
        session.close()

    thread = threading.Thread(target=flood, daemon=True)
    thread.start()
    try:
        out, err = proc.communicate(timeout=150)
    finally:
        done.set()
        thread.join(10)
        if proc.poll() is None:
            stop(proc)
    import json

    assert proc.returncode == 0, err[-2000:]
    s = json.loads((tmp_path / "flood.json").read_text())
    assert sent[0] > 1000
    assert all(a["dropped_malformed"] > 0 for a in s["agents"]), [a["dropped_malformed"] for a in s["agents"]]
    assert not s["events"] and s["completed"]
    assert s["centroid_error"][-1] < s["centroid_error"][0] / 5
    assert max(s["density_version"]) == 0  # an impostor density never took over


@pytest.mark.processes
def test_a_crashed_agent_is_restarted_when_asked_and_rejoins(tmp_path):
    path, opts = scenario(tmp_path, duration=600.0, swarm="restart", extra="")     # stopped once agent 2 is back
    path.write_text(path.read_text().replace("[launch]\n", "[launch]\nrestart_agents = true\n"))
    proc = zenswarm("launch", str(path), "--headless", "--realtime", "--summary", str(tmp_path / "r.json"))
    out, err = _kill_agent_during_run(proc, opts, agent_id=2, after_t_s=1.0, hold_hub=True, until_back_s=1.0)
    import json

    assert proc.returncode == 130, err[-2000:]    # the test's SIGINT
    s = json.loads((tmp_path / "r.json").read_text())
    assert s["interrupted"]
    # agent 2 stops once: the killed process's token going after its restart is not a second stop
    # (runtime/launch_supervisor.py: stopped_inside; a full run under load once counted it twice)
    assert [e["process"] for e in s["events"]] == ["agent-2"] and "restarted agent-2" in out
    agent2 = s["agents"][2]
    assert agent2["restarts"] == 1 and agent2["exit_codes"] == [-9]
    alive = "".join(map(str, s["alive"]))      # e.g. 666655556666 (then fewer as the run stops)
    assert re.fullmatch(r"6+5+6+.*", alive) and "4" not in alive[:alive.rindex("6")], alive   # it left, came back
