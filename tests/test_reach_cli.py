"""``zenswarm reach ttc``: JSON contract and one-line errors for bad problem files."""

import json
from pathlib import Path

import pytest

from zenswarm.cli.main import main

ROOT = Path(__file__).resolve().parents[1]

BASE = """
[domain]
x = [-6.0, 6.0]
y = [-6.0, 6.0]
grid = 41

[pursuer]
start = [-2.0, -1.0]
speed = 1.0

[evader]
start = [1.0, 1.0]
speed = 0.5

[wind]
kind = "uniform"
velocity = ["0.1*cos(t)", 0.05]
"""


def _run(capsys, tmp_path, text, *extra):
    f = tmp_path / "p.toml"
    f.write_text(text)
    code = main(["reach", "ttc", "--scenario", str(f), *extra])
    return code, capsys.readouterr()


def test_json_contract(capsys, tmp_path):
    code, out = _run(capsys, tmp_path, BASE, "--json", "--plot", str(tmp_path / "f.png"))
    assert code == 0
    data = json.loads(out.out)
    for key in ("time_to_capture", "capture_point", "pursuer_path", "evader_path", "grid", "timing", "captured",
                "analytic_time_to_capture", "upper_bound"):
        assert key in data
    assert data["time_to_capture"] == pytest.approx(data["analytic_time_to_capture"], abs=5e-3)
    assert data["pursuer_path"][-1][1:] == pytest.approx(data["capture_point"])
    assert data["evader_path"][0] == pytest.approx([0.0, 1.0, 1.0])
    assert data["grid"]["n"] == 41 and (tmp_path / "f.png").stat().st_size > 1000


def test_grid_option_overrides(capsys, tmp_path):
    code, out = _run(capsys, tmp_path, BASE, "--grid", "45", "--json")
    assert code == 0 and json.loads(out.out)["grid"]["n"] == 45


@pytest.mark.parametrize("edit,message", [
    (("speed = 0.5", "sped = 0.5"), "p.toml:13: unknown key 'sped' in [evader]"),
    (("start = [1.0, 1.0]", "start = [9.0, 1.0]"), "evader.start [9.0, 1.0] is outside the grid"),
    (('velocity = ["0.1*cos(t)", 0.05]', "velocity = [1.5, 0.0]"), "faster than both players"),
    (("[wind]", "[game]\ncapture_radius = 0.2\n[wind]"), "capture_radius = 0.2 is below 2 grid cells"),
    (('kind = "uniform"', 'kind = "tornado"'), "unknown kind 'tornado'"),
    (("[wind]", '[solver]\ndtype = "float16"\n[wind]'), "dtype must be 'float64' or 'float32'"),
])
def test_bad_problems_are_one_line_errors(capsys, tmp_path, edit, message):
    code, out = _run(capsys, tmp_path, BASE.replace(*edit))
    assert code == 2
    assert message in out.err and out.err.startswith("error: ") and out.err.count("\n") == 1


def test_float64_fronts_from_the_problem_file(capsys, tmp_path):
    """[solver] dtype = "float64": the same time to capture as float32, to well under the grid's error."""
    times = {}
    for dtype in ("float32", "float64"):
        code, out = _run(capsys, tmp_path, BASE.replace("[wind]", f'[solver]\ndtype = "{dtype}"\n[wind]'), "--json")
        assert code == 0
        times[dtype] = json.loads(out.out)["time_to_capture"]
    assert times["float64"] != times["float32"] and times["float64"] == pytest.approx(times["float32"], abs=1e-4)


def test_shipped_scenarios_validate():
    from zenswarm.reach.scenario import load_problem

    vortex = load_problem(ROOT / "scenarios" / "reach_vortex.toml")
    assert vortex.game.wind.to_dict()["vortices"][1]["center"] == [-3.0, 4.0]
    assert vortex.upper_bound() is not None  # Theorem 3 applies: max |w| < u - v
    uniform = load_problem(ROOT / "scenarios" / "reach_uniform.toml")
    assert uniform.analytic_ttc() == pytest.approx(12.806248, abs=1e-6)
