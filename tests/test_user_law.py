"""User-written laws (agents/user_law.py): the loader's one-line errors, the input view, the offline
run against an analytic motion, and real launches (examples/spread.toml; a law that breaks)."""

import json
import sys
import textwrap
from pathlib import Path

import numpy as np
import pytest
from runtime_helpers import launch, scenario, stop, zenswarm

from zenswarm.agents.user_law import (
    LawInput,
    check_scenario_law,
    load_law,
    offline_velocities,
    velocity_from,
)
from zenswarm.core.density import Density
from zenswarm.core.errors import ZenswarmError
from zenswarm.core.scenario import convert_toml_text, load_scenario
from zenswarm.core.session import free_port

ROOT = Path(__file__).resolve().parents[1]
EXAMPLE = ROOT / "examples" / "spread.toml"


@pytest.fixture
def laws(tmp_path, monkeypatch):
    """A folder of law modules, importable by this test only (sys.path and the imported modules undone)."""
    monkeypatch.setattr(sys, "path", list(sys.path))
    before = set(sys.modules)

    def write(name: str, body: str) -> Path:
        (tmp_path / f"{name}.py").write_text(textwrap.dedent(body))
        return tmp_path

    yield write
    for name in set(sys.modules) - before:
        if name.startswith("ul_"):
            del sys.modules[name]


def test_a_law_beside_the_scenario_is_found_through_the_given_folder(laws):
    folder = laws("ul_const", "def go(inp):\n    return [0.1, -0.2]\n")
    fn = load_law("ul_const:go", folder)
    assert fn(None) == [0.1, -0.2]


@pytest.mark.parametrize("module, body, spec, message", [
    (None, None, "ul_nosuch_module:go", r"^law 'ul_nosuch_module:go': no module named 'ul_nosuch_module' \(searched "),
    ("ul_a", "x = 1\n", "ul_a:go", r"^law 'ul_a:go': module 'ul_a' has no attribute 'go'$"),
    ("ul_b", "go = 3.5\n", "ul_b:go", r"^law 'ul_b:go': ul_b.go is a float, not a function$"),
    ("ul_c", "import ul_missing_dependency\n", "ul_c:go",
     r"^law 'ul_c:go': no module named 'ul_missing_dependency' while importing 'ul_c'"),
    ("ul_d", "raise RuntimeError('bad\\nconfig')\n", "ul_d:go",
     r"^law 'ul_d:go': importing 'ul_d' raised RuntimeError: bad config$"),
    ("ul_e", "def go(inp)\n    return 0\n", "ul_e:go", r"^law 'ul_e:go': importing 'ul_e' raised SyntaxError: "),
])
def test_import_problems_are_one_line_errors_naming_the_law(laws, module, body, spec, message):
    folder = laws(module, body) if module else laws("ul_unused", "")
    with pytest.raises(ZenswarmError, match=message) as info:
        load_law(spec, folder)
    assert "\n" not in str(info.value)


@pytest.mark.parametrize("value, message", [
    (None, r"returned None: it must return a velocity \[vx, vy\] in m/s"),
    ([1.0, 2.0, 3.0], r"returned shape \(3,\): a velocity has shape \(2,\)"),
    (np.zeros((2, 1)), r"returned shape \(2, 1\)"),
    (3.0, r"returned shape \(\): a velocity has shape \(2,\)"),
    ([0.1, float("inf")], r"returned \[0.1, inf\]: a velocity must be finite"),
    (["left", "up"], r"returned \['left', 'up'\]: not convertible to a float velocity"),
    ({"vx": 1}, r"returned \{'vx': 1\}: not convertible"),
])
def test_bad_return_values_are_one_line_errors_naming_the_law(value, message):
    with pytest.raises(ZenswarmError, match=r"^law 'pkg.mod:f' " + message):
        velocity_from("pkg.mod:f", value)


@pytest.mark.parametrize("value", [(0.5, -1), [np.float32(0.5), -1], np.array([0.5, -1.0]), np.array([1, -2]) / 2])
def test_any_finite_pair_of_numbers_is_a_velocity(value):
    v = velocity_from("m:f", value)
    assert v.dtype == float and v.tolist() == [0.5, -1.0]


def test_the_law_gets_a_read_only_view_of_what_the_agent_knows():
    density = Density(1.0)
    neighbours = {3: np.array([0.7, 0.2])}
    inp = LawInput.of(2, 1.5, 0.05, [0.1, 0.2], neighbours, density, [[0, 0], [1, 0], [1, 1], [0, 1]])
    assert (inp.id, inp.t, inp.dt, inp.position.tolist(), inp.domain.shape) == (2, 1.5, 0.05, [0.1, 0.2], (4, 2))
    assert inp.neighbours[3].tolist() == [0.7, 0.2] and inp.density is density
    with pytest.raises(ValueError):
        inp.position[0] = 9.0
    with pytest.raises(ValueError):
        inp.neighbours[3][0] = 9.0
    with pytest.raises(TypeError):
        inp.neighbours[4] = np.zeros(2)
    neighbours[3][0] = 9.0                            # the agent's own arrays are not shared either
    assert inp.neighbours[3][0] == 0.7
    with pytest.raises(AttributeError):
        inp.t = 2.0


def _scenario_text(law: str, extra: str = "") -> str:
    return (f'[agents]\npositions = [[0.2, 0.2], [0.4, 0.3], [0.3, 0.6]]\n[control]\nlaw = "{law}"\n'
            f'dt = 0.1\nduration = 2.0\nintegrator = "euler"\n{extra}')


def test_check_calls_the_law_once_as_robot_zero_and_names_what_it_raised(laws, tmp_path):
    laws("ul_seen", """
        import numpy as np
        SEEN = []
        def go(inp):
            SEEN.append((inp.id, inp.t, inp.dt, sorted(inp.neighbours), inp.position.tolist()))
            return np.zeros(2)
        def broken(inp):
            return {}[inp.id]
    """)
    scn = convert_toml_text(_scenario_text("ul_seen:go"), type(load_scenario(EXAMPLE)))
    fn = check_scenario_law(scn, tmp_path / "s.toml")
    assert sys.modules["ul_seen"].SEEN == [(0, 0.0, 0.1, [1, 2], [0.2, 0.2])] and fn is sys.modules["ul_seen"].go
    broken = convert_toml_text(_scenario_text("ul_seen:broken"), type(scn))
    with pytest.raises(ZenswarmError, match=r"^law 'ul_seen:broken' raised KeyError: 0 when called as robot 0 at t = 0$"):
        check_scenario_law(broken, tmp_path / "s.toml")


def test_offline_run_of_a_constant_velocity_law_matches_the_analytic_motion(laws, tmp_path):
    """p(T) = p(0) + v T for v inside vmax; each robot hears the two others."""
    from zenswarm.coverage.simulate import simulate_scenario

    laws("ul_drift", """
        def go(inp):
            assert len(inp.neighbours) == 2 and inp.id not in inp.neighbours
            return (0.1 * (1 + inp.id), 0.05)
    """)
    scn = convert_toml_text(_scenario_text("ul_drift:go", "vmax = 0.25\n"), type(load_scenario(EXAMPLE)))
    fn = check_scenario_law(scn, tmp_path / "s.toml")
    run = simulate_scenario(scn, user_velocities=offline_velocities("ul_drift:go", fn, scn, 0.1))
    v = np.array([[0.1, 0.05], [0.2, 0.05], [0.3, 0.05]])
    v[2] *= 0.25 / np.hypot(*v[2])                    # robot 2 is saturated to vmax
    assert np.allclose(run.positions[-1], scn.initial_positions() + 2.0 * v, atol=1e-12), run.positions[-1]


def test_cli_refuses_a_missing_law_before_starting_anything(tmp_path):
    path = tmp_path / "s.toml"
    path.write_text(_scenario_text("ul_not_there:go", f'[network]\nendpoint = "tcp/127.0.0.1:{free_port()}"\n'))
    for args in (["launch", str(path), "--headless"], ["coverage", "run", str(path)],
                 ["agent", "--id", "0", "--scenario", str(path)]):        # an agent started by hand, too
        proc = zenswarm(*args)
        out, err = proc.communicate(timeout=60)
        assert proc.returncode == 2, err
        assert err.startswith("error: law 'ul_not_there:go': no module named 'ul_not_there' (searched ")
        assert err.count("\n") == 1 and "launch:" not in out


def test_cli_offline_run_of_the_example_reports_the_law_and_converges():
    proc = zenswarm("coverage", "run", str(EXAMPLE), "--duration", "3", "--json", cwd="/")
    out, err = proc.communicate(timeout=120)
    assert proc.returncode == 0, err
    r = json.loads(out)
    assert r["law"] == "spread_law:spread" and r["centroid_error"][-1] < r["centroid_error"][0] / 4


@pytest.mark.processes
@pytest.mark.parametrize("per_process", ["1", "4"])
def test_example_law_launched_as_processes_does_what_it_says(tmp_path, per_process):
    """examples/spread.toml through `zenswarm launch`, run from another folder, one process per robot
    or two hosts of four: every robot runs Lloyd's rule by sampling, so the exact centroid error
    falls as in the offline run of the law."""
    from zenswarm.coverage.simulate import simulate_scenario

    summary = tmp_path / "run.json"
    proc = zenswarm("launch", str(EXAMPLE), "--headless", "--duration", "4", "--summary", str(summary),
                    "--endpoint", f"tls/127.0.0.1:{free_port()}", "--swarm", "spread",
                    "--agents-per-process", per_process, cwd=str(tmp_path))
    try:
        out, err = proc.communicate(timeout=150)
    finally:
        stop(proc)
    assert proc.returncode == 0, err[-2000:]
    s = json.loads(summary.read_text())
    assert "law spread_law:spread" in out and s["law"] == "spread_law:spread"
    assert [len(p["ids"]) for p in s["processes"]] == ([1] * 8 if per_process == "1" else [4, 4])
    assert s["completed"] and not s["events"] and [a["errors"] for a in s["agents"]] == [0] * 8
    scn = load_scenario(EXAMPLE)
    offline = simulate_scenario(scn, duration=4.0, user_velocities=offline_velocities(
        scn.control.law, check_scenario_law(scn, EXAMPLE), scn, scn.control.dt))
    err_series = s["centroid_error"]
    assert err_series[-1] < err_series[0] / 5, err_series
    assert err_series[-1] < 2.0 * offline.centroid_error[-1] + 0.02, (err_series[-1], offline.centroid_error[-1])
    hot = np.array([0.65, 0.6])                       # the team's mean moves toward the density's peak
    mean = np.array(s["mean_position"])
    assert np.linalg.norm(mean[-1] - hot) < np.linalg.norm(mean[0] - hot)
    # and along the offline run's path (measured here: within 0.015 m; the team moves 0.07 m)
    offline_mean = offline.positions.mean(axis=1)
    along = np.column_stack([np.interp(s["t"], offline.t, offline_mean[:, k]) for k in (0, 1)])
    assert np.hypot(*(mean - along).T).max() < 0.03


@pytest.mark.processes
def test_a_law_that_raises_at_run_time_is_contained_and_logged(tmp_path):
    """Robot 0's law raises from t = 0.3 s: its agent logs the traceback, counts the failures and
    holds still; the process keeps running, and the other robots move as their law says."""
    (tmp_path / "ul_flaky.py").write_text(textwrap.dedent("""
        def go(inp):
            if inp.id == 0 and inp.t >= 0.3:
                raise RuntimeError("robot 0 law broke")
            return (0.05, 0.0)
    """))
    path, _ = scenario(tmp_path, law="ul_flaky:go", duration=3.0, exchange="all")
    proc, out, err, s = launch(path, tmp_path / "run.json", "--quiet")
    assert proc.returncode == 0, err[-2000:]
    assert s["completed"] and not s["events"]              # no agent process exited
    errors = [a["errors"] for a in s["agents"]]
    assert errors[0] > 10 and errors[1:] == [0] * 5, errors
    log = (Path(s["logs"]) / "agent-0.log").read_text()
    assert "Traceback" in log and "RuntimeError: robot 0 law broke" in log and "holding still" in log
    assert log.count("Traceback") == 3                     # the first few failures; the rest are counted
    dx = s["mean_position"][-1][0] - s["mean_position"][0][0]
    expected = 0.05 * (5 * 3.0 + 0.3) / 6                   # five robots all along, robot 0 until t = 0.3 s
    assert 0.75 * expected < dx < 1.25 * expected, (dx, expected)
