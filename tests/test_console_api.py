"""The web console's HTTP API against a real run: the token, GET /api/state, and POST /api/density
answering with the density holder's own acceptance (in force from sim time t) or refusal."""

import json
import time

import pytest
from console_helpers import running_console
from runtime_helpers import wait_until, zenswarm


@pytest.mark.processes
def test_state_and_density_edits_through_the_http_api(tmp_path):
    with running_console(tmp_path, count=4, swarm="api") as (c, _):
        code, data = c.call("GET", "/api/state", token=False)
        assert code == 401 and "token" in data["error"]
        code, _ = c.call("GET", "/api/state?token=wrong", token=False)
        assert code == 401
        code, _ = c.call("GET", f"/api/state?token={c.token}", token=False)
        assert code == 200

        s = c.state()
        assert {"t", "robots", "density", "density_version"} <= set(s)
        assert [set(r) >= {"id", "x", "y"} for r in s["robots"]] == [True] * 4
        assert [g["name"] for g in s["density"]] == ["orbiting", "drifting"] and s["density_version"] == 0

        code, r = c.density(op="add", name="hot", mean=[0.8, 0.2], sigma=0.1, weight=3)
        assert code == 200 and r["accepted"] and r["version"] == 1 and r["t"] >= s["t"], r
        assert "in force from t =" in r["reason"]
        assert wait_until(lambda: c.state()["density_version"] == 1, 20)
        hot = next(g for g in c.state()["density"] if g["name"] == "hot")
        assert hot["mean_now"] == [0.8, 0.2] and hot["weight_now"] == 3.0

        # refusals: the holder's reason, and the CLI's own local checks, word for word
        code, r = c.density(op="add", name="hot", mean=[0.5, 0.5], sigma=0.1, weight=1)
        assert code == 200 and not r["accepted"] and r["reason"] == "a density component named 'hot' exists already"
        code, r = c.density(op="add", name="neg", mean=[0.5, 0.5], sigma=-0.1, weight=1)
        assert not r["accepted"] and r["reason"] == "density.gaussian[0].sigma must be > 0, got -0.1"
        code, r = c.density(op="move", name="nosuch", mean=[0.5, 0.5])
        assert not r["accepted"] and r["reason"] == "no density component named 'nosuch'"
        code, r = c.density(op="add", name="bad name!", mean=[0.5, 0.5], sigma=0.1, weight=1)
        assert not r["accepted"] and "component name" in r["reason"]

        code, moved = c.density(op="move", name="hot", mean=[0.3, 0.3], over_s=0.5)
        assert moved["accepted"] and moved["version"] == 2
        code, r = c.density(op="weight", name="hot", weight=0.5)
        assert r["accepted"] and r["version"] == 3
        assert wait_until(lambda: c.state()["density_version"] == 3 and c.state()["t"] > moved["t"] + 0.5, 20)
        hot = next(g for g in c.state()["density"] if g["name"] == "hot")
        assert hot["weight_now"] == 0.5 and hot["mean_now"] == [0.3, 0.3]  # re-weighting kept the move
        code, r = c.density(op="weight", name="hot", weight=-1)
        assert not r["accepted"] and r["reason"] == "--weight must be finite and >= 0, got -1.0"
        # the CLI sends the same edit to the same holder
        cli = zenswarm("operator", "--swarm", c.swarm, "--endpoint", c.endpoint, "density", "weight", "hot",
                       "--weight", "2", "--json")
        out, err = cli.communicate(timeout=60)
        assert cli.returncode == 0 and json.loads(out)["version"] == 4, err
        code, r = c.density(op="remove", name="hot")
        assert r["accepted"] and r["version"] == 5

        # not what the API takes: 400 with one line
        for body in (b"{", b"[1, 2]", b'{"op": "spin", "name": "x"}', b'{"op": "add", "name": "x", "mean": [1]}',
                     b'{"op": "add", "name": "x", "mean": [0.5, 0.5], "sigma": "wide"}'):
            code, r = c.call("POST", "/api/density", body)
            assert code == 400 and "\n" not in r["error"], (body, r)
        code, r = c.call("POST", "/api/leader", b'{"x": 0.5, "y": 0}')
        assert code == 409 and "leader-follower" in r["error"]
        code, r = c.call("GET", "/api/nosuch")
        assert code == 404


@pytest.mark.processes
def test_the_page_stick_drives_the_leader_and_hears_the_haptic_force(tmp_path):
    with running_console(tmp_path, count=5, swarm="lead", kind="leader_follower") as (c, _):
        code, r = c.density(op="add", name="x", mean=[0.5, 0.5], sigma=0.1)
        assert code == 200          # the density holder is there, even if nobody covers it
        leader = lambda: next(r for r in c.state()["robots"] if r["id"] == 4)  # noqa: E731
        start, t0 = leader(), c.state()["t"]
        # hold the stick right (+x, along the chain: the team follows, little force) for 2 s of wall
        # time, posting every 50 ms as the page does
        for _ in range(40):
            code, r = c.call("POST", "/api/leader", b'{"x": 1, "y": 0}')
            assert code == 200 and r["deflection_m"] == [0.03, 0.0], r
            time.sleep(0.05)
        scene = c.scene()["leader"]
        end = leader()
        h = scene["haptic"]
        assert scene["driven_here"] and h["moving"] and 0 <= h["m_tilde"] <= scene["followers"] + 1e-9
        assert h["force"][0] <= 0 <= h["magnitude"] <= 1           # the force opposes the push
        assert end["x"] - start["x"] > 0.15 and abs(end["y"] - start["y"]) < 0.5 * (end["x"] - start["x"]), (start, end)
        assert c.state()["alive"].get("device") == 1          # the console is the one device
        time.sleep(1.5)                                          # the page went quiet: the leader stops
        held = leader()
        time.sleep(1.0)
        assert abs(leader()["x"] - held["x"]) < 0.01
        code, r = c.call("POST", "/api/leader", b'{"x": "left"}')
        assert code == 400 and "x must be a number" in r["error"]
        assert c.state()["t"] > t0
