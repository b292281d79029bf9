"""The live leader-follower loop as processes, started by ``zenswarm launch``: hub, simworld, five
agents (leader / distance-keeping followers), the operator's haptic feedback and the scripted device."""

import json
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


@pytest.mark.processes
@pytest.mark.parametrize("hosted", [[], ["--agents-per-process", "5"]], ids=["per-process", "hosted"])
def test_live_loop_reaches_both_marks_and_feels_the_force(tmp_path, hosted):
    from zenswarm.core.session import free_port

    summary_path = tmp_path / "summary.json"
    proc = subprocess.run(
        [sys.executable, "-m", "zenswarm.cli.main", "launch", str(ROOT / "scenarios" / "leader_follower.toml"),
         "--headless", "--quiet", "--summary", str(summary_path), "--swarm", "hsitest",
         "--endpoint", f"tls/127.0.0.1:{free_port()}", *hosted],
        capture_output=True, text=True, timeout=240)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    assert "hsi: marks at" in proc.stdout
    summary = json.loads(summary_path.read_text())
    op, dev = summary["hsi"]["feedback"], summary["hsi"]["device"]
    # the leader (a differential-drive robot in simworld) reaches both marks, in order
    assert op["reached_all"], op
    assert op["time_to_mark"][0] < op["time_to_mark"][1]
    # followers keep their distances from neighbours' messages alone
    assert op["max_edge_error_m"] < 0.08
    assert 0 <= op["M_min"] < op["M_max"] <= 4 + 1e-9
    # one force per control tick (25 s at 20 Hz) comes back to the device
    assert dev["inputs"] >= 499 and dev["forces"] >= 0.98 * dev["inputs"]
    assert dev["latency_ms_p50"] is not None and dev["latency_ms_p50"] > 0
    assert all(a.get("commands", 0) >= 499 for a in summary["agents"]), summary["agents"]
    # every robot hears its neighbours (or the device) and reports the ages of what it heard
    assert all(a["received"] > 0 and a["age_p99_ms"] >= a["age_p50_ms"] > 0 for a in summary["agents"]), summary["agents"]
    assert summary["age_ms"]["p50"] > 0
