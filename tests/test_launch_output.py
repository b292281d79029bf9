"""What `zenswarm launch` prints for a leader-follower team: its law's name and its own figures,
never the coverage figures (centroid error, cost) that mean nothing there."""

import json
import subprocess
import sys
from pathlib import Path

import pytest

from zenswarm.cli.launch import result_line
from zenswarm.core.session import free_port

ROOT = Path(__file__).resolve().parents[1]


def _summary(law: str) -> dict:
    return {"law": law, "centroid_error": [0.4, 0.1], "cost": [0.05, 0.02], "t_end_s": 2.0, "run_wall_s": 2.0,
            "wall_s": 3.0, "ticks": 41, "agents": [{"dropped_malformed": 0}] * 3, "completed": True,
            "age_ms": {"p50": 1.0, "p99": 5.0}, "events": []}


def test_result_line_has_coverage_figures_only_for_coverage_laws():
    assert "centroid error 0.4000 -> 0.1000 (4.0x lower), cost 0.05000 -> 0.02000" in result_line(_summary("tvd-d1"))
    lf = result_line(_summary("leader-follower"))           # even without the hsi children's summaries
    assert "centroid error" not in lf and "cost" not in lf and lf.startswith("result: 3 agents, t = 2.00 s")


@pytest.mark.processes
def test_leader_follower_launch_prints_no_coverage_figures(tmp_path):
    summary_path = tmp_path / "lf.json"
    proc = subprocess.run(
        [sys.executable, "-m", "zenswarm.cli.main", "launch", str(ROOT / "scenarios" / "leader_follower.toml"),
         "--headless", "--realtime", "--duration", "3", "--summary", str(summary_path), "--swarm", "lfout",
         "--endpoint", f"tls/127.0.0.1:{free_port()}"], capture_output=True, text=True, timeout=240)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    lines = [ln for ln in proc.stdout.splitlines() if not ln.startswith("launch: credentials")]
    assert "law leader-follower" in lines[0], lines
    progress = [ln for ln in lines if ln.startswith("  t = ")]
    assert progress, proc.stdout                              # 3 s of real time: at least one progress line
    assert not any("centroid error" in ln or "cost" in ln for ln in lines), proc.stdout
    assert any(ln.startswith("result: 5 agents") for ln in lines) and any(ln.startswith("hsi: ") for ln in lines)
    assert json.loads(summary_path.read_text())["law"] == "leader-follower"
