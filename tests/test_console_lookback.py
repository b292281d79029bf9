"""The console's look back and its two operators, against real runs (HTTP, no browser: the pages
are tested in test_console_pages.py).

The look back is checked against an independent recorder: the launcher's own monitor samples
every frame into the run's summary (``tracks``), and every past scene the console returns must
hold the robots exactly where the summary has them at that sim time, and the density version
then in force."""

import getpass
import json
import math
import socket
import threading
from pathlib import Path

import pytest
from console_helpers import another_console, running_console
from runtime_helpers import wait_until

ME = f"operator:{getpass.getuser()}@{socket.gethostname()}"   # the console's default author


@pytest.mark.processes
def test_past_scenes_hold_the_robots_and_the_density_as_the_run_had_them(tmp_path):
    past = {}
    mcap = tmp_path / "run.mcap"
    with running_console(tmp_path, count=6, duration=40.0, swarm="lookback", sample_every_s=0.05,
                         record=mcap) as (c, summary):
        code, r = c.density(op="add", name="hot", mean=[0.8, 0.2], sigma=0.1, weight=5)
        assert r["accepted"], r
        t_edit = r["t"]
        assert wait_until(lambda: c.state()["t"] > t_edit + 3.0, 60)
        code, first = c.call("GET", "/api/scene?t=-100")        # before the history: its first moment
        assert code == 200 and first["state"]["t"] == first["timeline"]["from"]
        t0, t1 = first["timeline"]["from"], c.state()["t"]
        k = 0
        while t0 + 0.2 * k < t1:
            code, sc = c.call("GET", f"/api/scene?t={t0 + 0.2 * k}")
            assert code == 200, sc
            past[sc["state"]["t"]] = sc
            k += 1
        assert c.call("GET", "/api/scene?t=soon")[0] == 400
        assert c.call("GET", "/api/scene?t=nan")[0] == 400
        assert c.call("GET", "/api/scene?t=1", token=False)[0] == 401
    assert len(past) > 15, sorted(past)

    run = json.loads(summary.read_text())
    tracks = {round(t, 6): xy for t, xy in zip(run["tracks"]["t"], run["tracks"]["xy"])}
    found = 0
    for t, sc in sorted(past.items()):
        assert sc["timeline"]["at"] == t and not sc["timeline"]["replay"]
        before = t < t_edit - 1e-9
        names = [g["name"] for g in sc["state"]["density"]]
        assert sc["state"]["density_version"] == (0 if before else 1), (t, t_edit)
        assert ("hot" in names) != before, (t, names)
        assert sc["edits"] == ([] if before else [{"version": 1, "t": t_edit, "op": "add", "name": "hot", "author": ME}])
        if not before:
            assert next(g for g in sc["state"]["density"] if g["name"] == "hot")["by"] == ME
        assert len(sc["coverage"]["cells"]) == 6 and sc["coverage"]["centroid_error"] is not None
        row = tracks.get(round(t, 6))
        if row is None:
            continue
        found += 1
        for robot in sc["state"]["robots"]:
            x, y = row[robot["id"]]
            assert math.hypot(robot["x"] - x, robot["y"] - y) < 2e-4, (t, robot, row)
    assert found >= 0.9 * len(past), (found, len(past))   # the monitor sampled every frame
    # the edit's author, in the summary and in the holder's log
    assert run["density_states"][1]["author"] == ME and run["density_states"][1]["op"] == "add"
    log = [json.loads(line) for line in (Path(run["logs"]) / "density-log.jsonl").read_text().splitlines()]
    assert [(e["version"], e["author"], e["edit"]["name"]) for e in log] == [(1, ME, "hot")]

    # the same run replayed from its summary and from its MCAP recording: the same moments
    from zenswarm.operator.web.replay import Replay

    for source in (summary, mcap):
        replay = Replay.open(source)
        assert replay.replay and replay.past.span()[0] == 0.0
        matched = 0
        for t in sorted(past)[::3]:
            sc = replay.scene_at(t)
            assert sc["timeline"]["replay"] and sc["state"]["density_version"] == past[t]["state"]["density_version"]
            assert sc["edits"] == past[t]["edits"], (source, t)
            row = tracks.get(round(sc["state"]["t"], 6))
            if row is not None:
                matched += 1
                assert all(math.hypot(r["x"] - row[r["id"]][0], r["y"] - row[r["id"]][1]) < 2e-4
                           for r in sc["state"]["robots"]), (source, t)
        assert matched >= 0.9 * len(sorted(past)[::3]), (source, matched)


@pytest.mark.processes
def test_two_consoles_see_each_others_edits_and_agree_on_simultaneous_ones(tmp_path):
    ann, bo = "operator:ann@desk", "operator:bo@tablet"
    with running_console(tmp_path, count=4, swarm="twoops", name="ann@desk") as (a, summary), \
            another_console(a, "bo@tablet") as b:
        assert wait_until(lambda: b.state()["t"] is not None, 60)
        code, r = b.density(op="add", name="hot", mean=[0.8, 0.2], sigma=0.1, weight=3)
        assert r["accepted"] and r["version"] == 1, r
        # ann's console shows bo's edit, marked as bo's, in its state and in its scenes' edit log
        assert wait_until(lambda: any(g["name"] == "hot" and g["by"] == bo for g in a.state()["density"]), 20)
        assert wait_until(lambda: [e["author"] for e in a.scene()["edits"]] == [bo], 20)

        # both move "hot" at once: the holder orders them, each console ends at the later one's target
        replies = {}
        targets = {"a": [0.3, 0.3], "b": [0.6, 0.7]}

        def move(who, console):
            replies[who] = console.density(op="move", name="hot", mean=targets[who], over_s=0.5)[1]

        threads = [threading.Thread(target=move, args=(w, con)) for w, con in (("a", a), ("b", b))]
        for t in threads:
            t.start()
        for t in threads:
            t.join()
        assert all(r["accepted"] for r in replies.values()), replies
        assert sorted(r["version"] for r in replies.values()) == [2, 3], replies
        last = max(replies, key=lambda w: replies[w]["version"])
        t_done = max(r["t"] for r in replies.values()) + 0.6
        for con in (a, b):
            assert wait_until(lambda con=con: con.state()["t"] > t_done and con.state()["density_version"] == 3, 30)
            hot = next(g for g in con.state()["density"] if g["name"] == "hot")
            assert math.dist(hot["mean_now"], targets[last]) < 1e-6, (hot, targets[last])
            assert hot["by"] == (ann if last == "a" else bo)
            order = sorted(replies.values(), key=lambda r: r["version"])
            want = [(3, "move", ann if order[1] is replies["a"] else bo),
                    (2, "move", ann if order[0] is replies["a"] else bo), (1, "add", bo)]
            log = lambda con=con: [(e["version"], e["op"], e["author"]) for e in con.scene().get("edits", [])]  # noqa: E731
            assert wait_until(lambda: log() == want, 20), (log(), want)     # a scene may lag the state by one
    run = json.loads(summary.read_text())
    lines = (Path(run["logs"]) / "density-log.jsonl").read_text().splitlines()
    assert [json.loads(line)["author"] for line in lines][0] == bo
    assert sorted(json.loads(line)["author"] for line in lines[1:]) == [ann, bo]

