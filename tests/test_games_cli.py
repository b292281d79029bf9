"""The `zenswarm games` commands: JSON keys are a contract; errors are one line naming the condition."""

import json

import pytest

from zenswarm.cli.main import main
from zenswarm.games.problems import DATA


def run(capsys, *args):
    rc = main(["games", *args])
    out = capsys.readouterr()
    return rc, out.out, out.err


def test_spdg_json(capsys):
    rc, out, _ = run(capsys, "spdg", "--evader-speed", "1", "--pursuer-speed", "0.6", "--turn-radius", "0.7",
                     "--capture-radius", "0.5", "--json")
    data = json.loads(out)
    assert rc == 0 and set(data) == {"s_bar", "tau_max", "barrier"}
    assert data["s_bar"] == pytest.approx(2.214297435588181) and data["tau_max"] == pytest.approx(1.09743797387)
    assert data["barrier"][0] == pytest.approx([-0.4, -0.3]) and data["barrier"][-1] == pytest.approx([0.4, -0.3])


def test_spdg_classify_json_and_plot(capsys, tmp_path):
    rc, out, _ = run(capsys, "spdg-classify", "--at", "0.3,1.0", "--json", "--plot", str(tmp_path / "c.png"))
    data = json.loads(out)
    assert rc == 0 and data["outcome"] == "capture" and data["time_to_capture"] == pytest.approx(0.40517, abs=1e-4)
    assert data["simulated_outcome"] == "capture" and (tmp_path / "c.png").stat().st_size > 10000
    rc, out, _ = run(capsys, "spdg-classify", "--at", "0.7,0.5", "--json", "--no-simulate")
    assert json.loads(out) == {"outcome": "escape", "time_to_capture": None}


def test_fast_boundary_json(capsys):
    rc, out, _ = run(capsys, "fast-boundary", "--alpha", "2", "--json")
    data = json.loads(out)
    assert rc == 0 and len(data["boundary"]) == 399 and data["boundary"][0] == pytest.approx([0, 0], abs=1e-12)


def test_multi_pursuer_json(capsys, tmp_path):
    f = tmp_path / "p.toml"
    f.write_text("pursuers = [[0.6, 1.2], [-1.5, 1.0], [2.0, 2.5]]\n")
    rc, out, _ = run(capsys, "multi-pursuer", "--speed", "1", "--turn-radius", "0.7", "--pursuers", str(f), "--json")
    data = json.loads(out)
    assert rc == 0 and data["tau_m"] == pytest.approx(3.14538662) and data["evader_escapes"] is False
    f.write_text("pursuers = [[0.6, 1.2]]\npursuer = 1\n")
    rc, _, err = run(capsys, "multi-pursuer", "--pursuers", str(f))
    assert rc == 2 and "pursuer" in err and err.count("\n") == 1


def test_relay_evasion_json(capsys, tmp_path):
    f = tmp_path / "r.toml"  # the figure-20-like case on a coarse grid (fast)
    f.write_text((DATA / "relay_fig20.toml").read_text().replace("nodes = 30", "nodes = 12"))
    rc, out, _ = run(capsys, "relay-evasion", "--pursuer-speed", "1", "--evader-speed", "0.7",
                     "--scenario", str(f), "--json")
    data = json.loads(out)
    assert rc == 0 and data["time_to_capture_optimal"] >= data["time_to_capture_suboptimal"] > 3.0


def test_zvd_json(capsys):
    rc, out, _ = run(capsys, "zvd", "--scenario", str(DATA / "zvd_report.toml"), "--json")
    data = json.loads(out)
    assert rc == 0 and data["active_sequence"] == [3, 4]
    assert data["switch_times"][0] == pytest.approx(2.6, abs=0.1) and data["capture_time"] == pytest.approx(5.0, abs=0.1)
    assert data["single_pursuer_capture_time"] == pytest.approx(7.5, abs=0.1)


@pytest.mark.parametrize("args, words", [
    (["spdg", "--pursuer-speed", "1.5"], "only for v_p <= v_e"),
    (["spdg", "--capture-radius", "-1"], "capture_radius must be >= 0"),
    (["fast-boundary", "--alpha", "0.5"], "alpha = v_p/v_e >= 1"),
    (["relay-evasion", "--pursuer-speed", "1", "--evader-speed", "0.3", "--scenario", str(DATA / "relay_fig20.toml")],
     "u > evader speed v > u/2"),
    (["spdg-classify", "--at", "nope"], "expected X,Y"),
])
def test_bad_parameters_are_one_line_errors(capsys, args, words):
    rc, _, err = run(capsys, *args)
    assert rc == 2 and words in err and err.strip().count("\n") == 0
