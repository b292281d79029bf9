"""The live leader-follower loop as processes: hub, simworld, five agents, feedback, scripted device."""

from pathlib import Path

import pytest

pytest.importorskip("zenswarm.simworld.process")

ROOT = Path(__file__).resolve().parents[1]


@pytest.mark.processes
def test_live_loop_reaches_both_marks_and_feels_the_force(tmp_path):
    from zenswarm.core.session import SessionOptions, free_port
    from zenswarm.operator.hsi_live import run_live

    opts = SessionOptions(swarm="hsitest", endpoint=f"tcp/127.0.0.1:{free_port()}")
    result = run_live(ROOT / "scenarios" / "leader_follower.toml", opts, rrd=tmp_path / "live.rrd", timeout_s=240)
    assert "failed" not in result, result.get("failed")
    op, dev = result["operator"], result["device"]
    # the leader (a differential-drive robot in simworld) reaches both marks, in order
    assert op["reached_all"], op
    assert op["time_to_mark"][0] < op["time_to_mark"][1]
    # followers keep their distances from neighbours' messages alone
    assert op["max_edge_error_m"] < 0.08
    assert 0 <= op["M_min"] < op["M_max"] <= 4 + 1e-9
    # one force per control tick (ticks 0..500 of 25 s at 20 Hz) comes back to the device
    assert dev["inputs"] == 501 and dev["forces"] >= 0.98 * dev["inputs"]
    assert dev["latency_ms_p50"] is not None and dev["latency_ms_p50"] > 0
    assert all(a["commands"] >= 500 for a in result["agents"])
    assert (tmp_path / "live.rrd").stat().st_size > 10_000
