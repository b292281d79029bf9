"""The ``zenswarm control`` contract: option names, JSON keys, one-line errors, plots."""

import json
import subprocess
import sys

import numpy as np
import pytest
from test_control_ddp import LQ as LQ_TEMPLATE

from zenswarm.cli.main import main

LQ = LQ_TEMPLATE.format(N=50, dt=0.02).lstrip()  # the same game as the library tests


def run_json(capsys, *args):
    code = main(list(args) + ["--json"])
    out = capsys.readouterr()
    assert code == 0, out.err
    return json.loads(out.out)


def test_gtddp_pendulum_json_contract_subprocess(tmp_path):
    png = tmp_path / "pendulum.png"
    out = subprocess.run([sys.executable, "-m", "zenswarm.cli.main", "control", "gtddp", "--problem", "pendulum",
                          "--json", "--plot", str(png)], capture_output=True, text=True)
    assert out.returncode == 0, out.stderr
    data = json.loads(out.stdout)
    assert {"cost", "iterations_to_converge", "final_state", "converged"} <= set(data)
    assert data["converged"] and len(data["final_state"]) == 2 and data["cost"][-1] < data["cost"][0]
    assert png.stat().st_size > 10_000


def test_gtddp_toml_reproduces_riccati(capsys, tmp_path):
    path = tmp_path / "game.toml"
    path.write_text(LQ)
    for mode in ("discrete", "continuous"):
        data = run_json(capsys, "control", "gtddp", "--problem", str(path), "--mode", mode, "--iterations", "10")
        assert data["converged"]
        if mode == "discrete":
            assert data["iterations_to_converge"] == 1
            assert data["cost"][-1] == pytest.approx(data["riccati_value"], rel=1e-10)
    disc = run_json(capsys, "control", "gtddp", "--problem", str(path), "--derivatives", "analytic")
    assert disc["cost"][-1] == pytest.approx(disc["riccati_value"], rel=1e-12)


@pytest.mark.parametrize("edit, message", [
    (lambda t: t.replace("R_v =", "R_w ="), r"game.toml:6: unknown key 'R_w' in the top level"),
    (lambda t: t.replace("dt = 0.02", "dt = 0.0"), r"game.toml:10: dt must be > 0"),
    (lambda t: t.replace("R_u = [[1.0]]", "R_u = [[nan]]"), r"game.toml:5: R_u must be finite"),
])
def test_gtddp_bad_toml_is_one_line_error(capsys, tmp_path, edit, message):
    path = tmp_path / "game.toml"
    path.write_text(edit(LQ))
    code = main(["control", "gtddp", "--problem", str(path), "--json"])
    err = capsys.readouterr().err.strip()
    assert code == 2 and len(err.splitlines()) == 1
    assert err.startswith("error: ") and __import__("re").search(message, err), err


def test_gtddp_unknown_problem(capsys):
    assert main(["control", "gtddp", "--problem", "cartpole"]) == 2
    assert "unknown problem 'cartpole'" in capsys.readouterr().err


def test_fbsde_linear_json_matches_riccati_and_is_seeded(capsys):
    args = ["control", "fbsde", "linear", "--a", "0.2", "--b", "1", "--c", "0.5", "--sigma", "0.5", "--R", "2",
            "--Q", "5", "--terminal-weight", "4", "--horizon", "1", "--x0", "1", "--paths", "4000", "--dt", "0.01",
            "--seed", "3", "--x0-spread", "0.5"]
    one, two = run_json(capsys, *args), run_json(capsys, *args, "--solver", "normal")
    one.pop("seconds"), two.pop("seconds")
    np.testing.assert_allclose(two["y_coefficients"], one["y_coefficients"], rtol=1e-7, atol=1e-8)
    assert run_json(capsys, *args)["value_at_x0"] == one["value_at_x0"]  # same seed, same answer
    assert {"value_at_x0", "y_coefficients"} <= set(one)
    assert len(one["y_coefficients"]) == 101 and len(one["y_coefficients"][0]) == 3
    # 4000 paths: per-run spread ~1 % here (tests/test_control_fbsde.py); 5 % is > 4 sd + bias
    assert one["value_at_x0"] == pytest.approx(one["riccati_value_at_x0"], rel=0.05)
    other = run_json(capsys, *args[:-4], "--seed", "4", "--x0-spread", "0.5")
    assert other["value_at_x0"] != one["value_at_x0"]


def test_fbsde_report_example_and_inf_q(capsys, tmp_path):
    base = ["control", "fbsde", "linear", "--state-dependent-adversary", "--paths", "1000", "--dt", "0.01"]
    big = run_json(capsys, *base, "--Q", "50000")
    inf = run_json(capsys, *base, "--Q", "inf")
    np.testing.assert_allclose(big["y_coefficients"], inf["y_coefficients"], rtol=1e-3, atol=0.04)  # 1e-3 of 40
    assert "riccati_value_at_x0" in inf and "lqr_y_coefficients" in big
    png = tmp_path / "nl.png"
    nl = run_json(capsys, "control", "fbsde", "nonlinear", "--paths", "500", "--dt", "0.01", "--plot", str(png))
    assert np.isfinite(nl["value_at_x0"]) and png.stat().st_size > 10_000
    two = run_json(capsys, "control", "fbsde", "nonlinear", "--paths", "2000", "--dt", "0.01", "--passes", "3")
    assert len(two["value_per_pass"]) == 3
    assert two["value_at_x0"] == pytest.approx(two["pde_value_at_x0"], rel=0.05)  # see test_control_fbsde


@pytest.mark.parametrize("flag, value, message", [
    ("--horizon", "0", "horizon must be finite and > 0"),
    ("--sigma", "nan", "sigma must be finite and > 0"),
    ("--paths", "1", "paths must be >= 2"),
])
def test_fbsde_bad_input_is_one_line_error(capsys, flag, value, message):
    args = {"--paths": "100", "--dt": "0.05"} | {flag: value}
    code = main(["control", "fbsde", "linear", *[w for kv in args.items() for w in kv]])
    err = capsys.readouterr().err.strip()
    assert code == 2 and err == f"error: {err[7:]}" and message in err, err
