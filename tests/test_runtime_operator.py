"""Operator commands against a running swarm; refusals without one."""

import json
import signal

import numpy as np
import pytest
from runtime_helpers import cli_session, scenario, stop, wait_until, zenswarm

from zenswarm.core import keys, wire
from zenswarm.core.session import open_session, port_in_use
from zenswarm.operator.edits import edit_marks


def _op(opts, *args, timeout=60):
    p = zenswarm("operator", *cli_session(opts), *args)
    try:
        out, err = p.communicate(timeout=timeout)
    finally:
        stop(p)  # never leave an operator process behind
    return p.returncode, out, err


def test_bad_density_input_is_refused_before_sending(tmp_path):
    _, opts = scenario(tmp_path)
    code, out, err = _op(opts, "density", "add", "x", "--mean", "0.5", "--sigma", "0.1")
    assert code == 2 and "--mean must be X,Y" in err
    code, out, err = _op(opts, "density", "add", "x", "--mean", "0.5,0.5", "--sigma", "-0.1")
    assert code == 2 and "sigma must be > 0" in err


@pytest.mark.processes
def test_density_move_makes_the_swarm_follow_and_timelines_play(tmp_path):
    # Real time, long enough for every operator command however slowly it starts on a loaded machine
    # (Ctrl-C ends it once all is checked), and every step placed after the previous one's answer,
    # in sim time: with fixed times (a timeline at 4.5 s, an 8 s run) a slow 'density move' came
    # after the timeline's edit there, or the last 'status' after the end of the run.
    path, opts = scenario(tmp_path, duration=600.0, swarm="op")
    launch = zenswarm("launch", str(path), "--headless", "--realtime", "--summary", str(tmp_path / "op.json"))
    session = player = None
    try:
        assert wait_until(lambda: port_in_use(opts.endpoint), 60)
        session = open_session(opts)
        t = [0.0]
        session.declare_subscriber(keys.sim_clock(opts.swarm),
                                   lambda s: t.__setitem__(0, (wire.decode(s.payload, wire.Clock) or wire.Clock(tick=0, t_s=t[0], dt_s=0, mode="")).t_s))
        assert wait_until(lambda: t[0] >= 1.5, 90)
        code, out, err = _op(opts, "density", "move", "blob", "--to", "0.8,0.8", "--over", "1.0", "--json")
        assert code == 0, err
        reply = json.loads(out.splitlines()[0]) if out.count("\n") <= 1 else pytest.fail(out)
        assert reply["ok"] and reply["version"] == 1 and reply["t_effective_s"] >= 1.5
        t_move = reply["t_effective_s"]
        timeline = tmp_path / "timeline.toml"
        timeline.write_text(f'[[step]]\nat = {t_move + 3.0}\ndo = "density add extra --mean 0.2,0.8 --sigma 0.1 '
                            f'--weight 0.5"\n[[step]]\nat = {t_move + 3.5}\ndo = "density list"\n')
        player = zenswarm("operator", *cli_session(opts), "play", str(timeline))
        code, out, err = _op(opts, "density", "move", "nosuch", "--to", "0.8,0.8", "--over", "1.0")
        assert code == 2 and "no density component named 'nosuch'" in err
        # the same command as robot 2's agent: the hub drops the query, and the operator says so
        agent = ["--credentials", str(opts.credentials.parent / "agent-2")]
        code, out, err = _op(opts, *agent, "density", "add", "rogue", "--mean", "0.5,0.5", "--sigma", "0.1")
        assert code == 2 and "error: not authorised: identity 'agent-2'" in err, err
        out, err = player.communicate(timeout=120)
        assert player.returncode == 0, err
        assert "density v2" in out and "extra: weight 0.5" in out
        code, out, err = _op(opts, "status", "--json")
        assert code == 0 and len(json.loads(out)["alive"]["agent"]) == 6
        assert wait_until(lambda: t[0] >= t_move + 4.0, 120)  # the summary samples past the timeline
        launch.send_signal(signal.SIGINT)
        out, err = launch.communicate(timeout=120)
    finally:
        if session is not None:
            session.close()
        if launch.poll() is None:
            stop(launch)
        if player is not None:
            stop(player)
    assert launch.returncode == 130, err[-2000:]
    s = json.loads((tmp_path / "op.json").read_text())
    assert s["interrupted"]
    before = next(p for tt, p in zip(s["t"], s["mean_position"]) if tt >= t_move)
    later = next(p for tt, p in zip(s["t"], s["mean_position"]) if tt >= t_move + 2.5)  # before 'extra'
    moved = (later[0] - before[0]) + (later[1] - before[1])
    # toward (0.8, 0.8): 0.15-0.2 m on an idle machine; under load the real-time agents skip ticks
    # and follow more slowly, still far above a converged swarm's drift
    assert moved > 0.04, (before, later)
    assert max(s["density_version"]) == 2            # the move and the timeline's add; nothing from agent 2
    # the summary keeps what the report's map draws: every robot's track, the domain, each version
    rows = s["tracks"]["xy"]
    assert len(rows) >= len(s["t"]) and all(len(r) == 6 and None not in r for r in rows)
    j = max(j for j, alive in enumerate(s["alive"]) if alive == 6)   # Ctrl-C stops agents before the end
    k = s["tracks"]["t"].index(s["t"][j])
    assert np.allclose(np.mean(rows[k], axis=0), s["mean_position"][j], atol=1e-3)
    marks = edit_marks(s["density_states"], s["tracks"]["t"][-1])
    assert [(m["op"], m["name"], m["version"]) for m in marks] == [("change", "blob", 1), ("add", "extra", 2)]
    assert np.allclose(marks[0]["xy"], [0.8, 0.8], atol=1e-6) and np.allclose(marks[1]["xy"], [0.2, 0.8])
    assert marks[0]["t"] == pytest.approx(t_move)
    rep = zenswarm("report", str(tmp_path / "op.json"), "--png", str(tmp_path / "op.png"), "--json")
    out, err = rep.communicate(timeout=60)
    assert rep.returncode == 0 and json.loads(out)["kind"] == "coverage", err
    assert (tmp_path / "op.png").stat().st_size > 20_000


def test_console_reads_commands_from_stdin_and_reports_errors_inline(tmp_path):
    _, opts = scenario(tmp_path)
    p = zenswarm("operator", *cli_session(opts), stdin=-1,
                 env=dict(__import__("os").environ, HOME=str(tmp_path)))
    out, err = p.communicate("help\ndensity add x --mean 1 --sigma 0.1\nfrobnicate\nquit\n", timeout=60)
    assert p.returncode == 0, err
    assert "density" in out and "status" in out and "play" in out              # help lists the commands
    assert "error: --mean must be X,Y" in out and "No such command 'frobnicate'" in out
