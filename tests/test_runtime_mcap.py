"""MCAP records with real processes: a launch recorded and read back by mcap and rosbags (counts per
topic against the run summary), a SIGKILLed recorder's file, replay into a separate subscriber, and
``report run.mcap`` against ``report run.json`` (all on the secure default)."""

import json
import os
import signal
import time
from collections import Counter
from pathlib import Path

import pytest
from runtime_helpers import cli_session, hub, scenario, spawn, stop, wait_until, zenswarm

from zenswarm.core import keys, ros2
from zenswarm.core.session import SessionOptions, free_port, port_in_use
from zenswarm.runtime import records
from zenswarm.runtime.credentials import ensure_swarm_credentials

pytestmark = pytest.mark.processes

#: a separate process that prints every sample of a swarm as "key payload-hex", sharing no code with replay
LISTENER = r"""
import sys
import threading
from zenswarm.core.session import SessionOptions, open_session
from zenswarm.core.signals import wait_for_signal
swarm, endpoint = sys.argv[1], sys.argv[2]
stop = wait_for_signal()
s = open_session(SessionOptions(swarm=swarm, endpoint=endpoint).as_identity("viewer"))
lock = threading.Lock()
def out(line):                     # data and tokens arrive on different threads: one whole line at a time
    with lock:
        sys.stdout.write(line + "\n")
        sys.stdout.flush()
sub = s.declare_subscriber(f"zenswarm/{swarm}/**", lambda x: out(f"{x.key_expr} {x.payload.to_bytes().hex()}"))
tokens = s.liveliness().declare_subscriber(f"zenswarm/{swarm}/alive/**", lambda x: out(f"token {x.key_expr} {x.kind}"))
print("ready", flush=True)
stop.wait()
sub.undeclare()
tokens.undeclare()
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
    assert all(ros2.topic_name_problem(t) is None for t in by_topic), sorted(by_topic)   # ros2 bag play takes them
    by_key = Counter({ros2.topic_key(t): n for t, n in by_topic.items()})       # the keys, from the names alone
    assert by_key[keys.sim_frame(sw)] == s["ticks"] > 30
    assert by_key[keys.sim_clock(sw)] == s["ticks"]
    assert sum(n for k, n in by_key.items() if k.startswith(f"zenswarm/{sw}/sim/pose/")) == s["ticks"] * 6
    for p in s["processes"]:
        lo, hi = min(p["ids"]), max(p["ids"])
        batches = sum(n for k, n in by_key.items() if k.startswith(f"zenswarm/{sw}/batch/")
                      and k.endswith(f"/{lo}-{hi}"))
        assert batches == p["sent"] > 0
        assert by_key[keys.cmd_batch(sw, lo, hi)] == s["agents"][lo]["ticks"]


def test_report_of_the_recording_equals_the_report_of_the_summary(run):
    """Where they overlap: the sampled metrics are the monitor's, computed the same way from the same
    frames, densities and tokens. Ages are left out: the summary has each agent's final counters (printed at its exit),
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
    from zenswarm.runtime.record_summary import summary_from_recording

    s, r = json.loads(summary.read_text()), summary_from_recording(mcap)
    for series in ("t", "alive", "centroid_error", "cost", "density_version", "mean_position"):
        assert r[series] == s[series], series                       # every sample, not only the ends
    assert r["tracks"] == s["tracks"] and r["ticks"] == s["ticks"]


def test_replay_publishes_the_recorded_samples_in_order_into_a_live_subscriber(run, tmp_path):
    s, _, mcap, opts = run
    opts = opts.with_(endpoint=f"tls/127.0.0.1:{free_port()}", credentials=None)   # a fresh hub, no world
    ensure_swarm_credentials(opts.swarm, [[i] for i in range(6)])   # this test's state folder: hub, viewer, replay
    samples = list(records.read_samples(mcap))
    world = next(x.log_time_ns for x in samples if x.key == keys.sim_frame(opts.swarm))   # the first tick
    start = (world - samples[0].log_time_ns) / 1e9          # --from/--to: seconds after the first message
    frames = [x.log_time_ns for x in samples if x.key == keys.sim_frame(opts.swarm)]
    ran = (frames[-1] - world) / 1e9                        # a lockstep run's wall time: <1 s idle, many s loaded
    span = (start + 0.2 * ran, start + 0.8 * ran)           # the middle of the run, whatever the machine's load
    with hub(opts.as_identity("hub")):
        listener = spawn("-c", LISTENER, opts.swarm, opts.endpoint)
        try:
            assert listener.stdout.readline().strip() == "ready", listener.stderr.read()
            rep = zenswarm("replay", str(mcap), "--speed", "4", "--from", f"{span[0]:.3f}", "--to", f"{span[1]:.3f}",
                           *cli_session(opts))
            out, err = rep.communicate(timeout=300)
            assert rep.returncode == 0, err[-2000:]
            time.sleep(0.5)   # the last samples' way through the hub (no assertion on timing)
        finally:
            got, lerr = stop(listener)
    lines = [line.split(" ") for line in got.splitlines() if line]
    recorded_keys = {x.key for x in samples}                 # not the live hub's own health beats
    received = [tuple(x) for x in lines if x[0] != "token" and x[0] in recorded_keys]
    tokens = {x[1] for x in lines if x[0] == "token" and x[2] == "SampleKind.PUT"}
    replayed = list(records.read_samples(mcap, from_s=round(span[0], 3), to_s=round(span[1], 3)))
    expected = [(x.key, x.payload.hex()) for x in replayed if not x.is_liveliness]
    assert len(expected) > 100 and f"replay: {len(replayed)} messages" in out
    assert received == expected, (len(received), len(expected), lerr[-1000:])
    # the agents' tokens, recorded before the world started, are declared again from the whole
    # recording's start (--from skips data, not presence): the console sees its robots alive
    assert {keys.alive(opts.swarm, "agent", i) for i in range(6)} <= tokens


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
                if channel.topic == ros2.key_topic(keys.sim_frame(opts.swarm)):
                    ticks.append(records.from_cdr(message.data, records.wire_type("zenswarm_msgs/msg/Frame")).tick)
        except EndOfFile as exc:    # where the footer would be: every record before it whole (CRCs checked)
            error = exc
    assert error is not None and len(ticks) > 10
    assert ticks == list(range(ticks[0], ticks[0] + len(ticks)))      # no frame missing up to the cut
    assert sum(1 for s in records.read_samples(out) if s.key == keys.sim_frame(opts.swarm)) == len(ticks)


def test_ros2_topics_are_recorded_and_replayed_to_an_independent_ros2_participant(tmp_path):
    """``launch --ros2``: each ROS 2 topic recorded as published (rmw_zenoh's CDR; the attachment's
    sequence numbers 1, 2, 3 ... with none missing, one per k-th tick); replayed, a ROS 2 participant that shares no
    code with zenswarm (tests/ros2_peer.py) finds the topic in the graph and receives the samples."""
    import subprocess
    import sys

    from rosbags.highlevel import AnyReader

    path, opts = scenario(tmp_path, duration=2.0, swarm="rosrec")       # the secure default: the recorder
    summary, mcap = tmp_path / "run.json", tmp_path / "run.mcap"        # reads the domain as the viewer identity
    proc = zenswarm("launch", str(path), "--headless", "--quiet", "--lockstep", "--agents-per-process", "3", "--ros2",
                    "--record", str(mcap), "--summary", str(summary))
    _, err = proc.communicate(timeout=300)
    assert proc.returncode == 0, err[-3000:]
    s = json.loads(summary.read_text())
    sequences: dict[str, list[int]] = {}
    for x in records.read_samples(mcap):
        if not x.key.startswith("zenswarm/"):
            sequences.setdefault(records.topic_of(x.key)[0], []).append(x.sequence)
    from zenswarm.simworld.ros2_side import publish_every

    every = publish_every(0.05)                 # ROS 2 gets every k-th tick (at most 10 Hz)

    def published(ticks: int) -> list[int]:     # the sequence numbers of ticks 0, k, 2k, ... < ticks
        return list(range(1, len(range(0, ticks, every)) + 1))
    for i in range(6):
        assert sequences[f"/zenswarm/robot_{i}/pose"] == published(s["ticks"])
        assert sequences[f"/zenswarm/robot_{i}/cmd_vel"] == published(s["agents"][i]["ticks"])
    assert sequences["/tf"] == published(s["ticks"])
    with AnyReader([mcap], default_typestore=records.typestore()) as bag:
        poses = [bag.deserialize(raw, c.msgtype) for c, _, raw in bag.messages()
                 if c.topic == "/zenswarm/robot_3/pose"]
    assert len(poses) == len(published(s["ticks"])) and {p.header.frame_id for p in poses} == {"map"}

    # from the first pose on: a loaded machine's bring-up (health beats, tokens) takes tens of seconds,
    # four times as long at speed 0.25, and the peer gives up after 20 s
    first, _, _ = records.span_ns(mcap)
    at = next(x.log_time_ns for x in records.read_samples(mcap) if records.topic_of(x.key)[0] == "/zenswarm/robot_3/pose")
    live = SessionOptions(swarm=opts.swarm, endpoint=f"tcp/127.0.0.1:{free_port()}", insecure=True)   # the peer's plain tcp
    with hub(live):
        rep = zenswarm("replay", str(mcap), "--speed", "0.25", "--from", f"{(at - first) / 1e9:.3f}", *cli_session(live))
        try:
            assert "replay:" in rep.stderr.readline()       # its ROS 2 publishers are declared by then
            peer = subprocess.run([sys.executable, str(Path(__file__).with_name("ros2_peer.py")), "--connect",
                                   live.endpoint, "echo", "/zenswarm/robot_3/pose", "--count", "3"],
                                  capture_output=True, text=True, timeout=120)
        finally:
            stop(rep)
    assert peer.returncode == 0, peer.stderr[-2000:]
    got = json.loads(peer.stdout.strip().splitlines()[-1])["samples"]
    recorded = [(p.pose.position.x, p.pose.position.y) for p in poses]
    assert len(got) == 3 and all(g["attachment_bytes"] == 33 and g["frame"] == "map" for g in got)
    at = recorded.index((got[0]["x"], got[0]["y"]))                 # the recorded poses, in their order
    assert [(g["x"], g["y"]) for g in got] == recorded[at:at + 3]
