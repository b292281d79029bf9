"""The shared scenario schema: the shipped file loads; typos and bad values are one-line errors."""

from pathlib import Path

import numpy as np
import pytest

from zenswarm.core.config import convert_toml_text
from zenswarm.core.errors import ScenarioError
from zenswarm.core.geometry import inside_convex
from zenswarm.core.scenario import Scenario, load_scenario

ROOT = Path(__file__).resolve().parents[1]


def test_shipped_scenario_loads():
    s = load_scenario(ROOT / "scenarios" / "coverage.toml")
    p = s.initial_positions()
    assert p.shape == (12, 2) and inside_convex(s.domain_polygon(), p).all()
    assert np.array_equal(p, s.initial_positions())                        # seeded: deterministic
    d = s.density_field()
    assert [c.name for c in d.components] == ["orbiting", "drifting"] and d.floor == 0.05
    assert s.control.law == "tvd-d1"


def test_defaults_everywhere():
    s = convert_toml_text("[agents]\ncount = 2\n", Scenario)
    assert s.control.kappa == 1.0 and s.domain_polygon().shape == (4, 2) and s.density_field().components == ()


BASE = """[agents]
count = 4
[[density.gaussian]]
mean = [0.5, 0.5]
sigma = 0.1
{extra}
[control]
law = "lloyd"
"""


@pytest.mark.parametrize("extra, replace, message", [
    ("sigmaa = 2", None, r"^f.toml:6: unknown key 'sigmaa' in \[density.gaussian\]$"),
    ("", ('law = "lloyd"', 'law = "tvd"'), r"^f.toml: control.law must be one of lloyd, tvd-c, tvd-d1, khop or "
                                            r"'package.module:function' \(a law you write\), got 'tvd'$"),
    ("", ('law = "lloyd"', 'law = "my laws:go"'), r"^f.toml: control.law 'my laws:go': a user law is "
                                                  r"'package.module:function'"),
    ("", ('law = "lloyd"', 'kapa = 1'), r"^f.toml:8: unknown key 'kapa' in \[control\]$"),
    ("", ("sigma = 0.1", "sigma = -0.1"), r"density.gaussian\[0\].sigma must be > 0, got -0.1"),
    ("", ("count = 4", "count = 4\npositions = [[0.5, 0.5]]"), r"agents.count = 4 but 1 positions"),
    ("", ("count = 4", "positions = [[0.5, 0.5], [1.5, 0.5]]"), r"agents.positions\[1\] = \[1.5, 0.5\] is outside"),
    ("[domain]\npolygon = [[0, 0], [1, 0], [0.5, 0.2], [1, 1], [0, 1]]", None, r"domain.polygon must be strictly convex"),
    ("velocity = [1, 0]\norbit = {center = [0, 0], radius = 1, omega = 1}", None, "at most one motion"),
    ("[network]\nexchange = \"adressed\"", None, r"network.exchange: Invalid enum value 'adressed'"),
    ("[network]\nbroadcast_every = 0", None, r"network.broadcast_every must be >= 1, got 0"),
])
def test_bad_files_name_the_key(extra, replace, message):
    text = BASE.format(extra=extra)
    if replace:
        text = text.replace(*replace)
    with pytest.raises(ScenarioError, match=message):
        convert_toml_text(text, Scenario, "f.toml")
