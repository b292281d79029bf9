"""Durable run records: a SIGKILLed launcher leaves a summary that parses, a killed viewer leaves a
readable recording, and a restarted simworld carries on from the density edit log."""

import json
import os
import signal
import subprocess
import sys
from pathlib import Path

import pytest
from runtime_helpers import cli_session, scenario, stop, wait_until, zenswarm

from zenswarm.core.session import port_in_use


def _summary_t(path: Path) -> float:
    try:
        return json.loads(path.read_text())["t_end_s"]
    except (FileNotFoundError, json.JSONDecodeError, KeyError):  # not written yet (never half: it is atomic)
        return -1.0


def _child_pid(parent: int, word: str) -> int | None:
    for p in Path("/proc").iterdir():
        if p.name.isdigit():
            try:
                stat = (p / "stat").read_text().rsplit(")", 1)[1].split()
                cmd = (p / "cmdline").read_bytes().split(b"\0")
            except OSError:
                continue
            if int(stat[1]) == parent and word.encode() in cmd:
                return int(p.name)
    return None


@pytest.mark.processes
def test_sigkilled_launcher_leaves_its_last_checkpoint_and_the_viewer_its_recording(tmp_path):
    path, opts = scenario(tmp_path, duration=60.0, swarm="durable")
    summary, rrd = tmp_path / "s.json", tmp_path / "run.rrd"
    proc = zenswarm("launch", str(path), "--headless", "--realtime", "--quiet", "--summary", str(summary),
                    "--record", str(rrd))
    try:
        assert wait_until(lambda: _summary_t(summary) >= 1.0, 120), proc.poll()
        code, out, err = _op(opts, "density", "add", "extra", "--mean", "0.2,0.8", "--sigma", "0.1")
        assert code == 0 and "density v1" in out, err
        first = _summary_t(summary)
        assert wait_until(lambda: _summary_t(summary) >= first + 2.0, 60)   # checkpoints keep coming
        viz = _child_pid(proc.pid, "viz")
        assert viz is not None
        os.kill(viz, signal.SIGKILL)        # no chance to close its file: what it flushed must be readable
        before = _summary_t(summary)
        proc.kill()
        proc.communicate(timeout=30)
    finally:
        if proc.poll() is None:
            stop(proc)
    s = json.loads(summary.read_text())
    print(f"\ncheckpoint: sim time {s['t_end_s']:.2f} s in the summary left by the SIGKILLed launcher "
          f"(read {before:.2f} s just before the kill); load {os.getloadavg()[0]:.1f}")
    assert s["final"] is False and not s["completed"]
    assert s["t_end_s"] >= before and s["t"][-1] == s["t_end_s"]
    assert len(s["t"]) == len(s["centroid_error"]) == len(s["alive"]) > 5
    assert [a["id"] for a in s["agents"]] == list(range(6)) and all(a.get("ticks", 0) > 0 for a in s["agents"])
    assert s["centroid_error"][-1] < s["centroid_error"][0]
    edits = [json.loads(line) for line in (Path(s["logs"]) / "density-log.jsonl").read_text().splitlines()]
    assert [(e["version"], e["edit"]["name"]) for e in edits] == [(1, "extra")]   # the run folder keeps the edit
    rerun = Path(sys.executable).with_name("rerun")
    shown = subprocess.run([str(rerun), "rrd", "print", str(rrd)], capture_output=True, text=True, timeout=120)
    assert shown.returncode == 0, shown.stderr[-2000:]
    assert "world/robots" in shown.stdout and "metrics/centroid_error" in shown.stdout
    assert wait_until(lambda: not port_in_use(opts.endpoint), 15)   # the hub died with the launcher


def _op(opts, *args):
    p = zenswarm("operator", "--swarm", opts.swarm, "--endpoint", opts.endpoint, *args)
    try:
        out, err = p.communicate(timeout=60)
    finally:
        stop(p)
    return p.returncode, out, err


@pytest.mark.processes
def test_a_restarted_simworld_restores_the_latest_density_from_its_edit_log(tmp_path):
    path, opts = scenario(tmp_path, swarm="edits")
    log = tmp_path / "density-log.jsonl"

    def start_sim():
        # as typed by hand: alone, simworld hosts the hub and finds its own identity
        sim = zenswarm("sim", str(path), "--realtime", "--no-wait", "--density-log", str(log), *cli_session(opts))
        assert wait_until(lambda: port_in_use(opts.endpoint), 60), sim.poll()
        return sim

    sim = start_sim()
    try:
        code, out, err = _op(opts, "density", "add", "extra", "--mean", "0.2,0.8", "--sigma", "0.1")
        assert code == 0 and "density v1" in out, err
        code, out, err = _op(opts, "density", "move", "blob", "--to", "0.7,0.3", "--over", "0.5")
        assert code == 0 and "density v2" in out, err
        sim.kill()                           # no shutdown: only what is on disk survives
        sim.communicate(timeout=30)
        assert wait_until(lambda: not port_in_use(opts.endpoint), 15)
        sim = start_sim()
        code, out, err = _op(opts, "density", "list")
        assert code == 0, err
        assert out.startswith("density v2") and "extra: weight 1, mean (0.200, 0.800)" in out, out
        code, out, err = _op(opts, "density", "remove", "extra")   # versions carry on from the log
        assert code == 0 and "density v3" in out, err
    finally:
        stop(sim)
    assert [e["version"] for e in map(json.loads, log.read_text().splitlines())] == [1, 2, 3]
