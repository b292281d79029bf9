"""``zenswarm games flow-bup`` / ``flow-barrier``: JSON contract and errors."""

import json

import pytest

from zenswarm.cli.main import main

CASE2 = ["--A", "1.4020,-1.0772,1.4770,0.7756", "--capture-radius", "0.1", "--pursuer-speed", "1",
         "--evader-speed", "0.9"]


def test_flow_bup_json(capsys):
    assert main(["games", "flow-bup", *CASE2, "--json"]) == 0
    data = json.loads(capsys.readouterr().out)
    assert set(data) >= {"sigma", "zeta", "theta", "usable", "bup"}
    assert data["usable"] == "partial"
    assert [round(s, 4) for s in data["bup"]] == [1.1901, 2.5196, 4.3317, 5.6612]  # sorted
    assert round(data["sigma"], 4) == 0.7431 and round(data["zeta"], 4) == -0.2390


def test_flow_barrier_json_and_plot(capsys, tmp_path):
    out = tmp_path / "b.png"
    assert main(["games", "flow-barrier", "--A", "1,2,2,1", "--tau-max", "1.0", "--points", "201", "--json",
                 "--plot", str(out)]) == 0
    data = json.loads(capsys.readouterr().out)
    assert len(data["barriers"]) == 4 and all(b["valid"] for b in data["barriers"])
    assert data["closed_form_vs_integrated"] < 1e-8
    assert out.stat().st_size > 1000


@pytest.mark.parametrize("args,message", [
    (["--A", "1,2,3"], "expected a11,a12,a21,a22"),
    (["--A", "1,x,3,4"], "four numbers"),
    (["--A", "0,1,1,0", "--evader-speed", "1.2"], "pursuer_speed > evader_speed"),
])
def test_errors(capsys, args, message):
    assert main(["games", "flow-bup", *args]) == 2
    assert message in capsys.readouterr().err
