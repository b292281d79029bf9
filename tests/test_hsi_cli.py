"""`zenswarm hsi ...`: the JSON keys of the issue are a contract; bad input is one line, exit 2."""

import json
import subprocess
import sys

import pytest
from click.testing import CliRunner

from zenswarm.cli.hsi import hsi


def run(*args):
    out = CliRunner().invoke(hsi, list(args), catch_exceptions=True)
    return out


def test_manipulability_json():
    out = run("manipulability", "--positions", "[[0,0],[1,0],[0.5,0.8]]", "--edges", "[[0,1],[1,2],[0,2]]",
              "--leaders", "2", "--velocity", "0,-1", "--json")
    assert out.exit_code == 0, out.output
    data = json.loads(out.output)
    assert {"M", "J", "best_direction", "worst_direction"} <= set(data)
    assert data["M"] == pytest.approx(2.0)
    assert len(data["J"]) == 4 and len(data["J"][0]) == 2
    assert data["best_direction"] == pytest.approx([0.0, 1.0], abs=1e-9)
    assert data["worst_direction"] == pytest.approx([1.0, 0.0], abs=1e-9)


def test_manipulability_against_the_running_law():
    out = run("manipulability", "--positions", "[[0,0],[1,0],[0.5,0.8]]", "--edges", "[[0,1],[1,2],[0,2]]",
              "--leaders", "2", "--velocity", "0.05,0", "--law-gain", "500", "--json")
    data = json.loads(out.output)
    assert data["M_exact"] == pytest.approx(data["M_at_settled"], rel=1e-3)
    assert data["M_exact"] == pytest.approx(data["M"], rel=1e-2)     # the team has barely turned


def test_force_json():
    out = run("force", "--M", "0", "--followers", "4", "--map", "linear", "--device", "-0.03,0.04", "--json")
    data = json.loads(out.output)
    assert data["magnitude"] == 1.0 and data["F"] == pytest.approx([0.03, 0.0, -0.04])
    out = run("force", "--M", "4", "--followers", "4", "--map", "exp", "--alpha", "-2", "--H", "2",
              "--device", "0.01,0.01", "--json")
    assert json.loads(out.output) == {"magnitude": pytest.approx(0.0, abs=1e-12), "F": [0.0, 0.0, 0.0]}


def test_achievable_json_both_ways():
    ok = json.loads(run("achievable", "--structure", "single-leader", "--graph", "path", "--n", "4",
                        "--leaders", "3", "--target", '{"point": [0, 1, 3, 6], "translate": true}',
                        "--time", "3", "--json").output)
    assert ok["achievable"] is True and ok["controllable_dim"] == 4 and ok["final_distance"] < 1e-6
    assert "reason" not in ok
    no = json.loads(run("achievable", "--structure", "single-leader", "--graph", "star", "--n", "4",
                        "--leaders", "0", "--target", '{"point": [0, 1, 2, 3], "translate": true}', "--json").output)
    assert no["achievable"] is False and no["controllable_dim"] == 2 and no["final_distance"] > 0.5
    assert "controllable subspace" in no["reason"]
    planar = json.loads(run("achievable", "--structure", "broadcast", "--graph", "[[0,1],[1,2],[2,0]]",
                            "--target", "[[1,2],[1,2],[1,2]]", "--json").output)
    assert planar["achievable"] is True and planar["controllable_dim"] == 2


@pytest.mark.parametrize("args, message", [
    (["manipulability", "--positions", "[[0,0],[1,0]]", "--edges", "[[0,1]]", "--leaders", "3",
      "--velocity", "1,0"], "leader id 3 is not an agent"),
    (["manipulability", "--positions", "[[0,0],[1,0],[2,0]]", "--edges", "[[0,1]]", "--leaders", "0",
      "--velocity", "1,0"], "disconnected"),
    (["manipulability", "--positions", "[[0,0],[1,0]]", "--edges", "[[0,1]]", "--leaders", "1",
      "--velocity", "0,0"], "leader velocity is zero"),
    (["manipulability", "--positions", "[[0,NaN],[1,0]]", "--edges", "[[0,1]]", "--leaders", "1",
      "--velocity", "1,0"], "finite"),
    (["manipulability", "--positions", "[[0,0],[1,0]", "--edges", "[[0,1]]", "--leaders", "1",
      "--velocity", "1,0"], "--positions is not valid JSON"),
    (["force", "--M", "inf", "--followers", "4", "--map", "linear", "--device", "1,0"], "finite"),
    (["force", "--M", "1", "--followers", "4", "--map", "linear", "--device", "1"], "--device must have 2"),
    (["achievable", "--structure", "single-leader", "--graph", "[[0,1],[2,3]]", "--leaders", "0",
      "--target", "[0,0,0,0]"], "disconnected"),
    (["achievable", "--structure", "single-leader", "--graph", "path", "--n", "3", "--leaders", "5",
      "--target", "[0,0,0]"], "leader id 5"),
    (["achievable", "--structure", "single-leader", "--graph", "path", "--leaders", "0",
      "--target", "[0,0,0]"], "--n must be"),
    (["achievable", "--structure", "single-leader", "--graph", "path", "--n", "3", "--leaders", "0",
      "--target", '{"pont": [0,0,0]}'], "unknown key"),
])
def test_bad_inputs_are_one_line_errors(args, message, capsys):
    from zenswarm.cli.main import main

    assert main(["hsi", *args]) == 2
    lines = capsys.readouterr().err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error: ") and message in lines[0], lines


def test_subprocess_entry_point():
    proc = subprocess.run([sys.executable, "-m", "zenswarm.cli.main", "hsi", "force", "--M", "1", "--followers",
                           "2", "--map", "linear", "--device", "0,0.5", "--json"], capture_output=True, text=True)
    assert proc.returncode == 0 and json.loads(proc.stdout)["F"] == pytest.approx([0.0, 0.0, -0.25])


@pytest.mark.processes
def test_keyboard_device_in_a_terminal():
    """The real-time keyboard shell: keys in through a pseudo-terminal, summary out."""
    import os
    import pty
    import select
    import time

    pid, fd = pty.fork()
    if pid == 0:  # pragma: no cover - child
        os.execv(sys.executable, [sys.executable, "-m", "zenswarm.cli.main", "hsi", "simulate", "--device",
                                  "keyboard", "--duration", "20", "--json"])
    out = b""

    def pump(until, timeout_s=60.0):
        """Read the terminal until ``until(text)`` holds (the machine may be loaded: no fixed sleeps)."""
        nonlocal out
        end = time.time() + timeout_s
        while time.time() < end and not until(out.decode(errors="replace")):
            ready, _, _ = select.select([fd], [], [], 0.05)
            if ready:
                try:
                    out += os.read(fd, 4096)
                except OSError:
                    return

    pump(lambda text: "M~" in text)                       # the loop is running
    os.write(fd, b"dd\x1b[A")
    pump(lambda text: text.count("M~") > 15 and "/4" in text.rsplit("M~", 1)[-1] and "-  /4" not in
         text.rsplit("M~", 1)[-1])                        # moving: M~ has a value again
    os.write(fd, b"q")
    pump(lambda text: text.rstrip().endswith("}"))
    _, status = os.waitpid(pid, 0)
    text = out.decode(errors="replace")
    assert os.waitstatus_to_exitcode(status) == 0, text
    assert "M~" in text and "resist" in text
    summary = json.loads(text[text.index("{"):text.rindex("}") + 1])
    assert summary["M_max"] is not None and summary["ticks"] > 5
