"""``zenswarm coverage cells|run|bench``: the JSON keys are a contract; bad files are one-line errors."""

import json
import subprocess
import sys
from pathlib import Path

import pytest

from zenswarm.cli.main import main

ROOT = Path(__file__).resolve().parents[1]
SCENARIO = ROOT / "scenarios" / "coverage.toml"

SMALL = """[agents]
positions = [[0.2, 0.2], [0.8, 0.3], [0.5, 0.8], [0.3, 0.6]]
[[density.gaussian]]
name = "g"
mean = [0.4, 0.5]
sigma = 0.15
velocity = [0.05, 0.0]
[control]
law = "lloyd"
dt = 0.1
duration = 0.5
"""


def run_json(capsys, *args):
    assert main(list(args)) == 0
    return json.loads(capsys.readouterr().out)


def test_cells_json_keys(capsys):
    out = run_json(capsys, "coverage", "cells", str(SCENARIO), "--time", "1.5", "--json")
    assert out["time"] == 1.5 and len(out["agents"]) == 12
    a = out["agents"][0]
    assert set(a) == {"id", "position", "mass", "centroid", "dcdt", "neighbors"}
    assert all(i in range(12) for agent in out["agents"] for i in agent["neighbors"])
    assert sum(agent["mass"] for agent in out["agents"]) > 0


@pytest.mark.parametrize("law", ["lloyd", "tvd-c", "tvd-d1", "khop"])
def test_run_json_keys(capsys, tmp_path, law):
    path = tmp_path / "s.toml"
    path.write_text(SMALL)
    out = run_json(capsys, "coverage", "run", str(path), "--law", law, "--hops", "3", "--dt", "0.05", "--json")
    assert {"law", "t", "centroid_error", "cost", "final_positions"} <= set(out)
    assert out["law"] == law and len(out["t"]) == 11 and out["t"][-1] == pytest.approx(0.5)
    assert len(out["centroid_error"]) == len(out["cost"]) == 11 and len(out["final_positions"]) == 4
    assert out["centroid_error"][-1] < out["centroid_error"][0]
    assert len(out["law_steps"]) == 10 and sum(out["law_counts"].values()) == 10
    assert set(out["law_steps"]) <= ({"tvd-c", "guarded", "fallback"} if law == "tvd-c" else {law})
    assert (out["sigma_min"] is None) == (law != "tvd-c")


def test_run_writes_a_plot(tmp_path):
    path = tmp_path / "s.toml"
    path.write_text(SMALL)
    png = tmp_path / "out.png"
    assert main(["coverage", "run", str(path), "--duration", "0.2", "--plot", str(png)]) == 0
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_bad_scenario_key_is_a_one_line_error(tmp_path):
    path = tmp_path / "bad.toml"
    path.write_text(SMALL.replace("sigma = 0.15", "sigmaa = 0.15"))
    proc = subprocess.run([sys.executable, "-m", "zenswarm.cli.main", "coverage", "run", str(path)],
                          capture_output=True, text=True)
    assert proc.returncode == 2 and proc.stdout == ""
    assert proc.stderr.strip() == f"error: {path}:6: unknown key 'sigmaa' in [density.gaussian]"
    path.write_text(SMALL.replace("sigma = 0.15", "sigma = -0.15"))
    proc = subprocess.run([sys.executable, "-m", "zenswarm.cli.main", "coverage", "cells", str(path)],
                          capture_output=True, text=True)
    assert proc.returncode == 2 and "density.gaussian[0].sigma must be > 0, got -0.15" in proc.stderr


def test_bench_json_keys(capsys):
    out = run_json(capsys, "coverage", "bench", "--agents", "30", "--measured", "2", "--repeats", "1", "--no-startup",
                   "--json")
    assert {"numpy", "agents_measured", "neighbors_min", "load_avg"} <= set(out["conditions"])
    assert len(out["methods"]) == 5 and out["step_vs_monte_carlo"] > 0 and out["startup"] is None
    for row in out["methods"].values():
        assert set(row) == {"median_ms", "p90_ms", "median_centroid_error", "max_centroid_error"}


def test_warm_json_keys(capsys):
    out = run_json(capsys, "coverage", "warm", "--json")
    assert set(out) == {"compiled", "seconds", "cpu_s", "cache_dir", "kernels"} and isinstance(out["compiled"], bool)
    assert Path(out["cache_dir"]).is_dir() and out["seconds"] >= 0 and out["cpu_s"] >= 0
    assert out["kernels"] == ["clip_cell", "area_integrals", "face_integrals", "agent_step", "khop_row", "agents_among",
                              "khop_among", "khop_all"]   # a kernel's callees before it (compiled.DEPENDS)
    host = run_json(capsys, "coverage", "warm", "--use", "host", "--use", "monitor", "--json")
    assert host["kernels"] == ["agents_among", "khop_among"] and host["compiled"] is False   # cached above


def test_warm_names_an_unknown_use():
    proc = subprocess.run([sys.executable, "-m", "zenswarm.cli.main", "coverage", "warm", "--use", "robot"],
                          capture_output=True, text=True)
    assert proc.returncode == 2
    assert proc.stderr.strip() == "error: unknown kernel use 'robot' (expected host, monitor or stacked)"
