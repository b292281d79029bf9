"""MCAP records with real processes: a launch recorded and read back by mcap and rosbags (counts per
topic against the run summary), a SIGKILLed recorder's file, replay into a separate subscriber, and
``report run.mcap`` against ``report run.json`` (all on the secure default)."""

import json
import os
import signal
import time
from collections import Counter

import pytest
from runtime_helpers import cli_session, hub, scenario, spawn, stop, wait_until, zenswarm

from zenswarm.core import keys
from zenswarm.core.session import free_port, port_in_use
from zenswarm.runtime import records
from zenswarm.runtime.credentials import ensure_swarm_credentials

pytestmark = pytest.mark.processes

#: a separate process that prints every sample of a swarm as "key payload-hex", sharing no code with replay
LISTENER = """
import sys
from zenswarm.core.session import SessionOptions, open_session
from zenswarm.core.signals import wait_for_signal
swarm, endpoint = sys.argv[1], sys.argv[2]
stop = wait_for_signal()
s = open_session(SessionOptions(swarm=swarm, endpoint=endpoint).as_identity("viewer"))
sub = s.declare_subscriber(f"zenswarm/{swarm}/**", lambda x: print(x.key_expr, x.payload.to_bytes().hex(), flush=True))
print("ready", flush=True)
stop.wait()
sub.undeclare()
s.close()
"""


@pytest.fixture(scope="module")
def run(tmp_path_factory):
    """One recorded launch: 6 robots in hosts of 3, lockstep, 2 s of sim time."""
    tmp = tmp_path_factory.mktemp("mcap")
    path, opts = scenario(tmp, duration=2.0, swarm="mcap")
    summary, mcap = tmp / "run.json", tmp / "run.mcap"
    proc = zenswarm("launch", str(path), "--headless", "--quiet", "--lockstep", "--agents-per-process", "3",
                    "--record", str(mcap), "--summary", str(summary))
    out, err = proc.communicate(timeout=300)
    assert proc.returncode == 0, (out, err[-3000:])
    return json.loads(summary.read_text()), summary, mcap, opts


def test_every_message_is_recorded_as_the_summary_counts_them(run):
    """Exact counts: frames = the summary's ticks (simworld publishes one per tick; the recorder
    listens before the first and stops after the last), poses = ticks x robots, each host's batches
    on its ``batch/*/lo-hi`` keys = its ``sent`` (hosts count every batch they put, nothing else),
    its commands on ``cmds/lo-hi`` = one per tick its agents ran."""
    from mcap.reader import make_reader
    from rosbags.highlevel import AnyReader

    s, _, mcap, opts = run
    sw = opts.swarm
    assert s["completed"] and s["record"]["messages"] > 0 and s["record"]["skipped"] == {}
    with mcap.open("rb") as f:
        reader = make_reader(f)
        by_topic = Counter(c.topic for _, c, _ in reader.iter_messages(log_time_order=False))
        statistics = reader.get_summary().statistics
    assert sum(by_topic.values()) == statistics.message_count == s["record"]["messages"]
    with AnyReader([mcap], default_typestore=records.typestore()) as bag:
        decoded = Counter()
        for conn, _, raw in bag.messages():
            bag.deserialize(raw, conn.msgtype)          # every message, through rosbags' CDR
            decoded[conn.topic] += 1
    assert decoded == by_topic
    assert by_topic[f"/{keys.sim_frame(sw)}"] == s["ticks"] > 30
    assert by_topic[f"/{keys.sim_clock(sw)}"] == s["ticks"]
    assert sum(n for t, n in by_topic.items() if t.startswith(f"/zenswarm/{sw}/sim/pose/")) == s["ticks"] * 6
    for p in s["processes"]:
        lo, hi = min(p["ids"]), max(p["ids"])
        batches = sum(n for t, n in by_topic.items() if t.startswith(f"/zenswarm/{sw}/batch/")
                      and t.endswith(f"/{lo}-{hi}"))
        assert batches == p["sent"] > 0
        assert by_topic[f"/{keys.cmd_batch(sw, lo, hi)}"] == s["agents"][lo]["ticks"]


def test_report_of_the_recording_equals_the_report_of_the_summary(run):
    """Where they overlap: the sampled metrics are the monitor's, computed the same way from the same
    frames. Ages are left out: the summary has each agent's final counters (printed at its exit),
    the recording the last ones it published."""
    _, summary, mcap, _ = run
    got = {}
    for path in (summary, mcap):
        p = zenswarm("report", str(path), "--json")
        out, err = p.communicate(timeout=120)
        assert p.returncode == 0, err
        got[path.suffix] = json.loads(out)
    same = ("kind", "agents", "t_end_s", "centroid_error_first", "centroid_error_last", "cost_first", "cost_last")
    assert {k: got[".mcap"][k] for k in same} == {k: got[".json"][k] for k in same}
    assert got[".json"]["centroid_error_last"] < got[".json"]["centroid_error_first"]


def test_replay_publishes_the_recorded_samples_in_order_into_a_live_subscriber(run, tmp_path):
    s, _, mcap, opts = run
    opts = opts.with_(endpoint=f"tls/127.0.0.1:{free_port()}", credentials=None)   # a fresh hub, no world
    ensure_swarm_credentials(opts.swarm, [[i] for i in range(6)])   # this test's state folder: hub, viewer, replay
    with hub(opts.as_identity("hub")):
        listener = spawn("-c", LISTENER, opts.swarm, opts.endpoint)
        try:
            assert listener.stdout.readline().strip() == "ready", listener.stderr.read()
            rep = zenswarm("replay", str(mcap), "--speed", "4", "--from", "0.5", "--to", "2.5", *cli_session(opts))
            out, err = rep.communicate(timeout=300)
            assert rep.returncode == 0, err[-2000:]
            time.sleep(0.5)   # the last samples' way through the hub (no assertion on timing)
        finally:
            got, lerr = stop(listener)
    received = [tuple(line.split(" ")) for line in got.splitlines() if line]
    expected = [(x.key, x.payload.hex()) for x in records.read_samples(mcap, from_s=0.5, to_s=2.5)]
    assert len(expected) > 100 and f"replay: {len(expected)} messages" in out
    assert received == expected, (len(received), len(expected), lerr[-1000:])


def test_replay_refuses_bad_options_in_one_line(run):
    _, _, mcap, opts = run
    p = zenswarm("replay", str(mcap), "--speed", "0", *cli_session(opts))
    _, err = p.communicate(timeout=60)
    assert p.returncode == 2 and err.strip() == "error: --speed must be > 0, got 0"
    p = zenswarm("replay", str(mcap), "--swarm", "other", *cli_session(opts)[2:])
    _, err = p.communicate(timeout=60)
    assert p.returncode == 2 and "is a run of swarm 'mcap'" in err and len(err.strip().splitlines()) == 1


def test_a_sigkilled_recorder_leaves_a_file_read_up_to_its_last_flush(tmp_path):
    from mcap.exceptions import EndOfFile
    from mcap.reader import NonSeekingReader

    path, opts = scenario(tmp_path, duration=600.0, swarm="cut")
    out = tmp_path / "cut.mcap"
    sim = zenswarm("sim", str(path), "--realtime", "--no-wait", *cli_session(opts))   # hosts the hub alone
    rec = None
    try:
        assert wait_until(lambda: port_in_use(opts.endpoint), 60), sim.poll()   # its credentials exist by then
        rec = zenswarm("record", str(out), "--scenario", str(path), *cli_session(opts))
        sizes = []

        def grew_three_times() -> bool:
            size = out.stat().st_size if out.exists() else 0
            if not sizes or size != sizes[-1]:
                sizes.append(size)
            return len(sizes) >= 4
        assert wait_until(grew_three_times, 120), (rec.poll(), sizes)
        os.kill(rec.pid, signal.SIGKILL)       # mid-run: no close, no summary, no footer
        rec.communicate(timeout=30)
    finally:
        if rec is not None:
            stop(rec)
        stop(sim)
    ticks, error = [], None
    with out.open("rb") as f:
        try:
            for _, channel, message in NonSeekingReader(f, validate_crcs=True).iter_messages(log_time_order=False):
                if channel.topic == f"/{keys.sim_frame(opts.swarm)}":
                    ticks.append(records.from_cdr(message.data, records.wire_type("zenswarm_msgs/msg/Frame")).tick)
        except EndOfFile as exc:    # where the footer would be: every record before it whole (CRCs checked)
            error = exc
    assert error is not None and len(ticks) > 10
    assert ticks == list(range(ticks[0], ticks[0] + len(ticks)))      # no frame missing up to the cut
    assert sum(1 for s in records.read_samples(out) if s.key == keys.sim_frame(opts.swarm)) == len(ticks)
