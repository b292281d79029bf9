"""benchmarks/reach_front.py --json: the JSON list that issue 16 spells out (hj_reachability not needed)."""

import json
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


@pytest.mark.processes
def test_json_contract_one_object_per_case_and_grid():
    out = subprocess.run([sys.executable, str(ROOT / "benchmarks" / "reach_front.py"), "--grids", "41,45",
                          "--cases", "uniform,vortex", "--reference-grid", "51", "--no-hj", "--no-compile-time",
                          "--json"], capture_output=True, text=True, timeout=240, cwd=ROOT)
    assert out.returncode == 0, out.stderr[-2000:]
    rows = json.loads(out.stdout)  # nothing but the list on stdout
    assert [(r["case"], r["grid"]) for r in rows] == [("uniform", 41), ("uniform", 45), ("vortex", 41), ("vortex", 45)]
    for r in rows:
        assert {"case", "grid", "zenswarm_wall_s", "hj_wall_s", "zenswarm_error", "hj_error", "load_avg"} <= set(r)
        assert r["zenswarm_wall_s"] > 0 and r["hj_wall_s"] is None and r["hj_error"] is None
    uniform, vortex = rows[1], rows[3]
    assert uniform["zenswarm_error"] < 0.05 and uniform["reference_grid"] is None  # analytic time to capture
    assert vortex["reference_grid"] == 51 and 0 < vortex["zenswarm_error"] < 0.5
    assert "load average before" in out.stderr
