"""MCAP records without processes: the wire types' ROS 2 schemas, CDR both ways (bytes exact, so
a replay sends what was sent), and a recording read back by rosbags and by mcap's reader."""

import math
import os
from pathlib import Path

import msgspec
import numpy as np
import pytest
from fuzzing.base import value_for
from hypothesis import given, reject, settings
from hypothesis import strategies as st

from zenswarm.core import ros2, wire
from zenswarm.core.ros2_types import Ros2Types
from zenswarm.runtime import records
from zenswarm.runtime.recorder import RecordWriter


def field_values(t):
    """A field's values: value_for's edges of its declared type, bytes as bytes (batch entries)."""
    base = t.__origin__ if hasattr(t, "__metadata__") else t
    return st.binary(max_size=3 * wire.ENTRY.itemsize) if base is bytes else value_for(t)


def _has_nan(v) -> bool:
    if isinstance(v, float):
        return math.isnan(v)
    if isinstance(v, dict):
        return any(_has_nan(x) for x in v.values())
    return isinstance(v, list | tuple) and any(_has_nan(x) for x in v)


@st.composite
def messages(draw):
    kind = draw(st.sampled_from(wire.MESSAGES))
    values = {f.name: draw(field_values(f.type)) for f in msgspec.structs.fields(kind)}
    if any(isinstance(v, int) and not -(2**63) <= v < 2**63 for v in values.values()):
        reject()   # msgpack carries wider ints than ROS 2's int64; no zenswarm field holds one
    if any(isinstance(v, dict) and _has_nan(v) for v in values.values()):
        reject()   # a density's JSON has one NaN, without sign (runtime/records.py, the table's note)
    try:
        return kind(**values)
    except ValueError:  # a frame's ragged lists: refused at construction as at decode
        reject()


@settings(max_examples=400, deadline=None)
@given(messages())
def test_every_wire_message_survives_cdr_byte_for_byte(msg):
    back = records.from_cdr(records.to_cdr(msg), type(msg))
    assert wire.encode(back) == wire.encode(msg)


def test_every_wire_type_has_a_ros2_schema_that_rosbags_parses_back():
    from rosbags.typesys import get_types_from_msg

    for kind in wire.MESSAGES:
        name = records.ros_type(kind)
        assert records.schema(name) == records.msg_definition(kind)      # flat: no nested types
        parsed = get_types_from_msg(records.schema(name), name)[name]
        assert [f[0] for f in parsed[1]] == list(kind.__struct_fields__)
    assert records.schema("geometry_msgs/msg/PoseStamped") == Ros2Types.of("jazzy").schema("geometry_msgs/msg/PoseStamped")


def _sample_run(path: Path) -> list[tuple[str, bytes]]:
    """A small recording: a frame, commands, a batch, a density and a ROS 2 pose with its attachment."""
    t = Ros2Types.of("jazzy")
    pose = t.new("geometry_msgs/msg/PoseStamped", header=t.header(12.5, "map"),
                 pose=t.new("geometry_msgs/msg/Pose", position=t.point(0.3, 0.4), orientation=t.yaw(0.5)))
    ros_key = ros2.data_key(0, "/zenswarm/robot_3/pose", ros2.dds_type_name("geometry_msgs/msg/PoseStamped"),
                            t.type_hash("geometry_msgs/msg/PoseStamped"))
    sent = [
        ("zenswarm/demo/sim/frame", wire.encode(wire.Frame(stamp=1.0, tick=0, t_s=0.0, ids=[0, 1], x_m=[0.1, 0.2],
                                                           y_m=[0.3, 0.4], theta_rad=[0.0, math.pi]))),
        ("zenswarm/demo/agent/1/cmd", wire.encode(wire.Command(stamp=1.01, tick=0, id=1, vx_m_s=0.1, vy_m_s=0.0))),
        ("zenswarm/demo/batch/0_0/0-1", wire.encode(wire.ExchangeBatch(stamp=1.02, tick=0, round=0, lo=0, hi=1,
                                                                       entries=wire.pack([0, 1], [0.1, 0.2], [0.3, 0.4], [0, 0])))),
        ("zenswarm/demo/density/state", wire.encode(wire.DensityState(stamp=1.03, version=1, t_effective_s=0.5, density={
            "floor": 0.2, "gaussians": [{"name": "blob", "weight": 1.0, "sigma": 0.2, "mean": [0.5, 0.5]}]}))),
        (ros_key, t.encode(pose)),
        ("zenswarm/demo/agent/1/cmd", wire.encode(wire.Command(stamp=1.05, tick=1, id=1, vx_m_s=0.2, vy_m_s=0.0))),
    ]
    w = RecordWriter(path, {"swarm": "demo", "domain": [[0, 0], [1, 0], [1, 1]]})
    for n, (key, payload) in enumerate(sent):
        att = ros2.attachment(7, 1_700_000_000_000_000_000, bytes(16)) if key == ros_key else None
        assert w.write(key, payload, 1_000_000_000 + n * 10_000_000, att)
    w.close()
    return sent


def test_a_recording_reads_back_as_sent_through_ours_mcap_and_rosbags(tmp_path):
    from mcap.reader import make_reader
    from rosbags.highlevel import AnyReader

    path = tmp_path / "run.mcap"
    sent = _sample_run(path)
    assert [(s.key, s.payload) for s in records.read_samples(path)] == sent
    assert records.read_metadata(path)["domain"] == [[0, 0], [1, 0], [1, 1]]
    with path.open("rb") as f:
        reader = make_reader(f)
        summary = reader.get_summary()
        assert reader.get_header().profile == "ros2"
        assert {s.encoding for s in summary.schemas.values()} == {"ros2msg"}
        assert {c.message_encoding for c in summary.channels.values()} == {"cdr"}
        assert summary.statistics.message_count == len(sent) and summary.chunk_indexes
        topics = [c.topic for _, c, _ in reader.iter_messages(log_time_order=False)]
    assert topics[:2] == ["/zenswarm/demo/sim/frame", "/zenswarm/demo/agent/x1/cmd"]
    assert "/zenswarm/robot_3/pose" in topics
    # every channel a valid ROS 2 name (rcl's rules: ros2 bag play creates a publisher on each), whose
    # key also reads back from the name alone (a tool that rewrites the file may drop the metadata)
    assert all(ros2.topic_name_problem(t) is None for t in topics)
    assert {ros2.topic_key(t) for t in topics if not t.startswith("/zenswarm/robot_")} == \
        {k for k, _ in sent if not k[0].isdigit()}
    with AnyReader([path], default_typestore=records.typestore()) as bag:
        got = [(c.topic, bag.deserialize(raw, c.msgtype)) for c, _, raw in bag.messages()]
    assert len(got) == len(sent)
    frame = next(m for topic, m in got if topic == "/zenswarm/demo/sim/frame")
    assert frame.ids.tolist() == [0, 1] and frame.theta_rad[1] == math.pi
    pose = next(m for topic, m in got if topic == "/zenswarm/robot_3/pose")
    assert (pose.header.frame_id, pose.pose.position.x) == ("map", 0.3)
    batch = next(m for topic, m in got if topic == "/zenswarm/demo/batch/x0_5f0/x0_2d1")
    assert np.frombuffer(batch.entries.tobytes(), dtype=wire.ENTRY)["a"].tolist() == [0.1, 0.2]


def test_from_and_to_select_by_seconds_after_the_first_message(tmp_path):
    path = tmp_path / "run.mcap"
    sent = _sample_run(path)                        # one message every 10 ms
    assert [s.key for s in records.read_samples(path, from_s=0.015, to_s=0.035)] == [k for k, _ in sent[2:4]]


def test_a_recording_cut_after_a_flush_reads_up_to_it(tmp_path):
    path = tmp_path / "cut.mcap"
    w = RecordWriter(path)
    cmd = wire.Command(stamp=1.0, tick=0, id=1, vx_m_s=0.1, vy_m_s=0.0)
    for k in range(5):
        w.write("zenswarm/demo/agent/1/cmd", wire.encode(msgspec.structs.replace(cmd, tick=k)), 1000 + k)
    w.flush()
    for k in range(5, 9):                           # written after the last flush: in memory only
        w.write("zenswarm/demo/agent/1/cmd", wire.encode(msgspec.structs.replace(cmd, tick=k)), 1000 + k)
    size = os.path.getsize(path)
    os.close(w._stream._fd)                         # as a kill leaves it: no summary, no footer
    assert os.path.getsize(path) == size
    assert [s.message().tick for s in records.read_samples(path)] == [0, 1, 2, 3, 4]


def test_not_a_recording_is_one_line_error(tmp_path):
    from zenswarm.core.errors import ZenswarmError

    bad = tmp_path / "run.mcap"
    bad.write_text("{}")
    with pytest.raises(ZenswarmError, match="not an MCAP file"):
        list(records.read_samples(bad))


def test_the_writer_skips_what_has_no_cdr_form_and_keeps_going(tmp_path):
    path = tmp_path / "odd.mcap"
    w = RecordWriter(path)
    odd_stamp = msgspec.msgpack.encode({"type": "cmd", "v": 1, "stamp": float("nan"), "tick": 1, "id": 1,
                                        "vx_m_s": 0.0, "vy_m_s": 0.0})
    too_wide = msgspec.msgpack.encode({"type": "cmd", "v": 1, "stamp": 1.0, "tick": 2**64 - 1, "id": 1,
                                       "vx_m_s": 0.0, "vy_m_s": 0.0})
    ros_unknown = "0/x/some_msgs::msg::dds_::Thing_/RIHS01_00"
    assert w.write("zenswarm/demo/agent/1/cmd", odd_stamp, 5)                  # recorded, its publish time the log time
    assert not w.write("zenswarm/demo/agent/1/cmd", too_wide, 6)
    assert not w.write(ros_unknown, b"\x00\x01\x00\x00", 7)
    assert not w.write("0/zenswarm/robot_3/pose/geometry_msgs::msg::dds_::PoseStamped_/RIHS01_00", b"\x00\x01\x00\x00", 8)
    w.close()
    assert dict(w.skipped) == {"not representable in CDR": 1, "unknown ROS 2 type some_msgs/msg/Thing": 1,
                               "not a CDR geometry_msgs/msg/PoseStamped": 1}
    (only,) = records.read_samples(path)
    assert only.publish_time_ns == 5 and math.isnan(only.message().stamp)


def _cli(*args: str) -> tuple[int, str]:
    import subprocess
    import sys

    done = subprocess.run([sys.executable, "-m", "zenswarm.cli.main", *args], capture_output=True, text=True, timeout=120)
    return done.returncode, done.stderr.strip()


def test_bad_recordings_and_names_are_one_line_errors(tmp_path):
    not_mcap = tmp_path / "run.mcap"
    not_mcap.write_text("{}")
    assert _cli("report", str(not_mcap)) == (2, f"error: {not_mcap} is not an MCAP file")
    assert _cli("replay", str(not_mcap), "--insecure") == (2, f"error: {not_mcap} is not an MCAP file")
    code, err = _cli("record", str(tmp_path / "run.rrd"), "--insecure")
    assert code == 2 and err.startswith("error: zenswarm record writes MCAP") and len(err.splitlines()) == 1
    empty = tmp_path / "empty.mcap"
    RecordWriter(empty, {"swarm": "demo"}).close()
    assert _cli("replay", str(empty), "--insecure") == (2, f"error: {empty} holds no messages")
    assert _cli("report", str(empty)) == (2, f"error: {empty}: no zenswarm metadata (was it written by zenswarm record?)")


def test_the_replay_identity_may_publish_the_swarms_keys_and_tokens_and_nothing_more():
    """What ``zenswarm replay`` needs on the secure default (core/acl.py): its swarm's keys and the
    recorded processes' tokens, and no edit or serve right."""
    from test_security import permits

    from zenswarm.core import keys
    from zenswarm.core.acl import acl_config
    from zenswarm.core.identity import swarm_identities

    acl = acl_config("demo", swarm_identities([[0], [1]]))
    for key in (keys.sim_frame("demo"), keys.sim_pose("demo", 1), keys.agent_cmd("demo", 0), keys.cmd_batch("demo", 0, 1),
                keys.density_state("demo"), keys.agent_stats("demo", 1)):
        assert permits(acl, "replay", "ingress", "put", key)
    assert not permits(acl, "replay", "ingress", "put", "zenswarm/other/sim/frame")            # another swarm
    assert not permits(acl, "replay", "ingress", "query", keys.density_edit("demo"))
    assert not permits(acl, "replay", "ingress", "declare_queryable", keys.density_state("demo"))
    assert permits(acl, "replay", "ingress", "liveliness_token", keys.alive("demo", "agent", 1))   # as recorded
    assert not permits(acl, "replay", "ingress", "liveliness_token", keys.alive("other", "agent", 1))


@settings(max_examples=400, deadline=None)
@given(messages())
def test_the_packed_cdr_of_fixed_size_types_is_rosbags_own(msg):
    """The recorder's one-call CDR (``records.cdr_packer``) against rosbags serialising the same
    values itself: every type whose fields all have a fixed size, every edge value."""
    kind = type(msg)
    if records.cdr_packer(kind) is None:
        reject()
    store, name = records.typestore(), records.ros_type(kind)
    theirs = bytes(store.serialize_cdr(store.types[name](**msgspec.structs.asdict(msg)), name))
    assert records.to_cdr(msg) == theirs


def test_the_types_that_fill_a_recording_take_the_packed_cdr():
    packed = {k.__name__ for k in wire.MESSAGES if records.cdr_packer(k) is not None}
    assert {"Pose", "Command", "AgentState", "VehicleState", "HapticForce"} <= packed
    assert not packed & {"Frame", "Clock", "ExchangeBatch", "PursuerClaim"}


def test_batches_make_the_file_mcaps_writer_makes_of_the_messages_one_by_one(tmp_path):
    """The recorder's batched writer against the file mcap's own Writer makes when each message is
    added as it comes (its channel registered at its first message): the same bytes, for batches
    that open new channels mid-way, skip bad payloads, carry a ROS 2 sample and a clock that
    steps back, across a flush and a token change."""
    from mcap.writer import CompressionType, Writer

    from zenswarm.runtime import recorder

    ros = _sample_run(tmp_path / "sample.mcap")
    ros_key, ros_payload = ros[4]
    att = ros2.attachment(7, 1_700_000_000_000_000_000, bytes(16))
    rows = []
    for k in range(300):
        pose = wire.Pose(stamp=1.8e9 + k, tick=k // 10, t_s=k * 0.1, id=k % 10, x_m=k * 0.5, y_m=-k * 0.5, theta_rad=0.1)
        rows.append((keys_pose(k % 10), wire.encode(pose), 1_000_000 + k * 1_000 - (5_000 if k % 37 == 3 else 0), None))
        if k % 50 == 7:
            rows += [(ros_key, ros_payload, 1_000_000 + k * 1_000, att), ("zenswarm/demo/agent/1/cmd", b"bad", 1, None)]
    path = tmp_path / "ours.mcap"
    w = RecordWriter(path, {"swarm": "demo"})
    for i in range(0, len(rows), 64):
        if i == 128:
            w.flush()
            w.write_liveliness("zenswarm/demo/alive/agent/1", True, 0)
        w.write_many(rows[i:i + 64])
    w.close()

    out = tmp_path / "theirs.mcap"
    with out.open("wb") as f:
        m = Writer(f, chunk_size=recorder.CHUNK_BYTES, compression=CompressionType.LZ4)
        m.start(profile="ros2", library="zenswarm")
        m.add_metadata("zenswarm", {"swarm": '"demo"'})
        schemas, chans, seq, last = {}, {}, {}, 0

        def add(key, name, data, log, pub, sequence=None):
            nonlocal last
            last = log = max(log, last)
            if (key, name) not in chans:
                if name not in schemas:
                    schemas[name] = m.register_schema(name, "ros2msg", records.schema(name).encode())
                chans[(key, name)] = m.register_channel(records.topic_of(key)[0], "cdr", schemas[name], {"key": key})
            cid = chans[(key, name)]
            seq[cid] = seq.get(cid, 0) + 1
            m.add_message(cid, log_time=log, data=data, publish_time=pub, sequence=seq[cid] if sequence is None else sequence)

        for i, (key, payload, log, _) in enumerate(rows):
            if i == 128:
                m.flush()
                add("zenswarm/demo/alive/agent/1", records.LIVELINESS, records.liveliness_cdr(True), 0, max(0, last))
            if key == ros_key:
                add(key, "geometry_msgs/msg/PoseStamped", payload, log, 1_700_000_000_000_000_000, 7)
            elif payload != b"bad":
                msg = records.decode_any(payload)
                add(key, records.ros_type(type(msg)), records.to_cdr(msg), log, int(msg.stamp * 1e9))
        m.finish()
    assert w.skipped == {"not a wire message": 6} and w.written == len(rows) - 6 + 1
    assert path.read_bytes() == out.read_bytes()


def keys_pose(i: int) -> str:
    from zenswarm.core import keys

    return keys.sim_pose("demo", i)
