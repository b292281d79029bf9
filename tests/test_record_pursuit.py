"""``report run.mcap`` of a pursuit run against ``report run.json`` of the same run (real processes:
vehicles, bridge, pursuers, evader/referee and the recorder, on the secure default, with ``--ros2``:
the fleet's UAV and target poses are recorded as ROS 2 topics).

The recording is fed through the referee again (runtime/record_pursuit.py). Who caught the target,
the chase start and the active sequence with its switch times (from the claims' own times) are the
run's exactly. The referee's path samples are taken at its ticks on its own clock, which the
recording knows only to within its delivery times: a sample near a 0.2 s boundary falls one tick
early or late, and the rest shift with it. So paths are compared in time: each of the run's samples
against the recording's path at the same chase time, within what a vehicle covers in one
telemetry interval and one referee tick, both as long as the recording shows them (a loaded
machine stretches both)."""

import json
from collections import defaultdict

import numpy as np
import pytest
from runtime_helpers import zenswarm
from test_pursuit_scenario import copy_scenario

from zenswarm.core import keys
from zenswarm.core.session import free_port
from zenswarm.runtime import records

pytestmark = pytest.mark.processes
TICK_S = 0.05           # the evader's period (evader.rate_hz = 20)
SPEED_M_S = 1.6         # a UAV's airspeed (1 m/s) and the wind (at most 0.5 m/s)
SWARM = "chase"


@pytest.fixture(scope="module")
def run(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("pursuit-mcap")
    path = copy_scenario(tmp)
    summary, mcap = tmp / "run.json", tmp / "run.mcap"
    proc = zenswarm("--endpoint", f"tls/127.0.0.1:{free_port()}", "--swarm", SWARM, "--credentials", str(tmp / "creds"),
                    "launch", str(path), "--ros2", "--record", str(mcap), "--summary", str(summary))
    out, err = proc.communicate(timeout=600)
    assert proc.returncode == 0, (out, err[-3000:])
    reports = {}
    for p in (summary, mcap):
        r = zenswarm("report", str(p), "--json")
        o, e = r.communicate(timeout=120)
        assert r.returncode == 0, e
        reports[p.suffix] = json.loads(o)
    return json.loads(summary.read_text()), mcap, reports


def test_report_of_a_pursuit_recording_gives_the_runs_outcome(run):
    s, _, reports = run
    got, want = reports[".mcap"], reports[".json"]
    assert s["captured"] and len(s["active_sequence"]) >= 1
    for k in ("kind", "pursuers", "captured", "captured_by", "active_sequence"):
        assert got[k] == want[k], k
    assert got["capture_time_s"] == pytest.approx(want["capture_time_s"], abs=2 * TICK_S)
    assert got["capture_point_m"] == pytest.approx(want["capture_point_m"], abs=2 * TICK_S * SPEED_M_S)


def _slowest_gaps_s(mcap, chase_start_wall_s: float) -> tuple[float, float]:
    """The longest wait between two states of one UAV, and between two referee ticks, in the chase."""
    times = defaultdict(list)
    for x in records.read_samples(mcap):
        if x.log_time_ns / 1e9 < chase_start_wall_s:
            continue
        if x.key == keys.target_command(SWARM) or x.key.endswith("/state") and "/uav/" in x.key:
            times[x.key].append(x.log_time_ns / 1e9)
    gap = {k: max(np.diff(v), default=0.0) for k, v in times.items()}
    return max(g for k, g in gap.items() if "/uav/" in k), gap[keys.target_command(SWARM)]


def _at(ts, track, t):
    """A path (None where unheard) at chase time t, linear between its samples."""
    pts = [(u, p) for u, p in zip(ts, track) if p is not None]
    u = [a for a, _ in pts]
    return [float(np.interp(t, u, [p[0] for _, p in pts])), float(np.interp(t, u, [p[1] for _, p in pts]))]


def test_the_recordings_referee_follows_the_runs_series_by_series(run):
    from zenswarm.runtime.record_summary import summary_from_recording

    s, mcap, _ = run
    r = summary_from_recording(mcap)
    assert r["chase_start_s"] == s["chase_start_s"] and r["end"] == s["end"]
    assert r["switch_times_s"] == s["switch_times_s"] and r["max_overlap_s"] == pytest.approx(s["max_overlap_s"], abs=TICK_S)
    ours, theirs = r["paths"], s["paths"]
    assert ours["t"][0] == theirs["t"][0] == 0.0 and len(theirs["t"]) > 5
    assert abs(len(ours["t"]) - len(theirs["t"])) <= 2
    assert ours["t"][-1] == pytest.approx(theirs["t"][-1], abs=2 * TICK_S)    # the tick after capture
    start = next(x for x in records.read_samples(mcap) if x.key == keys.pursuit_event(SWARM)).log_time_ns / 1e9
    state_gap, tick_gap = _slowest_gaps_s(mcap, start)
    near = SPEED_M_S * 2 * (state_gap + tick_gap) + 0.01
    for k, t in enumerate(theirs["t"]):
        assert _at(ours["t"], ours["target"], t) == pytest.approx(theirs["target"][k], abs=near), (k, t)
        for i, track in enumerate(theirs["pursuers"]):
            if track[k] is not None:
                assert _at(ours["t"], ours["pursuers"][i], t) == pytest.approx(track[k], abs=near), (k, i, near)


def test_launch_ros2_publishes_the_pursuits_poses_which_the_recording_holds(run):
    """``launch --ros2`` on a pursuit: the fleet publishes every UAV's and the target's pose in ROS 2
    (its ``fleet`` identity granted them by the hub), and the recorder, as the viewer, records them."""
    from rosbags.highlevel import AnyReader

    s, mcap, _ = run
    with AnyReader([mcap], default_typestore=records.typestore()) as bag:
        poses = defaultdict(list)
        for c, _, raw in bag.messages():
            if c.msgtype == "geometry_msgs/msg/PoseStamped":
                poses[c.topic].append(bag.deserialize(raw, c.msgtype))
    assert set(poses) == {f"/zenswarm/uav_{i}/pose" for i in range(s["pursuers"])} | {"/zenswarm/target/pose"}
    assert all(len(p) > 10 and {m.header.frame_id for m in p} == {"map"} for p in poses.values())
    end = poses["/zenswarm/target/pose"][-1].pose.position
    assert [end.x, end.y] == pytest.approx(s["target_world"]["position_m"], abs=0.2)   # where the world left it
